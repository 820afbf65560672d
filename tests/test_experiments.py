"""measure_control / rank_action_sets end to end, against a finite MDP with known control."""

import concurrent.futures as cf
import functools
import json

import gymnasium as gym
import numpy as np
import pytest
import xarray as xr

import infocontrol as ic
from infocontrol.testing import FiniteMDPEnv

N_STATES, N_ACTIONS = 6, 3


def make_mdp(controllable=True, seed=3):
    return FiniteMDPEnv.random(N_STATES, N_ACTIONS, controllable=controllable, rng=seed)


def small_ranking(executor, **kw):
    # Cells on purpose (the positions would otherwise be labelled exactly): the machinery under
    # test is the tessellation's, per run and shared.
    kw.setdefault("method", "cells")
    envs = {
        "good": lambda: make_mdp(True),
        "dull": functools.partial(make_mdp, False),
    }
    return ic.rank_action_sets(
        envs,
        n_transitions=1500,
        n_cells=N_STATES,
        n_runs=3,
        executor=executor,
        rng=11,
        progress=False,
        **kw,
    )


def test_voronoi_cells_recover_the_states_of_the_walk():
    env = make_mdp()
    tr = ic.random_walk(env, 3000, rng=0)
    labels = ic.VoronoiDiscretizer(N_STATES, rng=0).fit_predict(tr.observations)
    truth = np.argmin(((tr.observations[:, None] - env.positions[None]) ** 2).sum(-1), axis=1)
    assert len(set(zip(labels.tolist(), truth.tolist(), strict=True))) == N_STATES


@pytest.mark.parametrize("state_weights", ["visits", "uniform"])
def test_measure_control_converges_to_the_exact_expected_mi(state_weights):
    env_seed = 5
    exact = make_mdp(seed=env_seed).exact_control_information(state_weights=state_weights)
    assert exact > 0.05  # a non-trivial amount of control
    ds = ic.measure_control(
        lambda: make_mdp(seed=env_seed),
        n_transitions=30_000,
        n_cells=N_STATES,
        method="cells",  # the default would label the 6 positions exactly (test_own_environment)
        n_runs=2,
        state_weights=state_weights,
        executor="serial",
        rng=0,
        progress=False,
    )
    assert ds.sizes == {"run": 2}
    assert float(ds.empty_cell_fraction.max()) == 0.0
    np.testing.assert_array_equal(ds.n_samples.values, [30_000, 30_000])
    assert float(ds.mean_expected_mutual_information) == pytest.approx(exact, abs=0.01)
    assert 0 < float(ds.sem_expected_mutual_information) < 0.01
    np.testing.assert_allclose(ds.mean_samples_per_state, 30_000 / N_STATES)


def test_uncontrollable_action_set_has_no_control_and_ranks_last():
    ds = ic.rank_action_sets(
        {"dull": lambda: make_mdp(False), "good": lambda: make_mdp(True)},
        n_transitions=20_000,
        n_cells=N_STATES,
        n_runs=3,
        correction="shuffle",
        executor="serial",
        rng=2,
        progress=False,
    )
    assert ds["expected_mutual_information"].dims == ("action_set", "run")
    mean = ds.mean_expected_mutual_information
    assert abs(float(mean.sel(action_set="dull"))) < 0.005
    assert float(mean.sel(action_set="good")) > 0.05
    assert ds["rank"].to_series().to_dict() == {"dull": 2.0, "good": 1.0}
    assert float(ds.probability_beats.sel(action_set="good", versus="dull")) == 1.0
    assert float(ds.probability_beats.sel(action_set="dull", versus="good")) == 0.0
    beats = ds.probability_beats.values
    np.testing.assert_allclose(beats + beats.T, 1.0)


def test_measure_control_equals_a_one_set_ranking():
    kw = dict(
        n_transitions=1000, n_cells=N_STATES, n_runs=2, executor="serial", rng=4, progress=False
    )
    single = ic.measure_control(make_mdp, **kw)
    ranked = ic.rank_action_sets({"only": make_mdp}, **kw)
    np.testing.assert_array_equal(
        single.expected_mutual_information.values,
        ranked.expected_mutual_information.sel(action_set="only").values,
    )


def test_results_carry_units_names_and_configuration():
    ds = small_ranking("serial")
    for name, var in ds.data_vars.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    config = json.loads(ds.attrs["config"])
    assert config["n_cells"] == N_STATES and config["action_sets"] == ["good", "dull"]
    for value in ds.attrs.values():
        assert isinstance(value, (str, int, float))


def test_same_rng_same_numbers_serially_and_in_a_two_process_pool():
    serial = small_ranking("serial")
    with cf.ProcessPoolExecutor(2) as pool:
        pooled = small_ranking(pool)
    xr.testing.assert_identical(serial, pooled)
    other = ic.rank_action_sets(
        {"good": lambda: make_mdp(True)},
        n_transitions=1500,
        n_cells=N_STATES,
        n_runs=3,
        executor="serial",
        rng=12,
        progress=False,
    )
    assert not np.array_equal(
        other.expected_mutual_information.values[0],
        serial.expected_mutual_information.sel(action_set="good").values,
    )


@pytest.fixture(scope="module")
def dask_executor():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            yield client.get_executor()


def test_same_numbers_on_a_local_dask_cluster(dask_executor):
    xr.testing.assert_identical(small_ranking("serial"), small_ranking(dask_executor))


def test_shared_tessellation_measures_every_set_in_the_same_cells():
    ds = small_ranking("serial", tessellation="shared")
    assert ds.attrs["tessellation"] == "shared"
    assert set(np.unique(ds.n_cells.values)) == {N_STATES}
    # Same tessellation for every run: the inertia is that of one fixed set of centres.
    assert float(ds.tessellation_inertia.max()) < 1e-20


CALLS = []


def counting_factory():
    CALLS.append(1)
    return make_mdp()


def test_store_makes_a_rerun_skip_finished_runs(tmp_path):
    # A module-level factory pickles by reference, so its hash does not change with CALLS.
    calls, factory = CALLS, counting_factory
    calls.clear()
    kw = dict(
        n_transitions=800,
        n_cells=N_STATES,
        method="cells",  # "auto" makes one more environment, for its pilot walk
        n_runs=3,
        executor="serial",
        rng=9,
        progress=False,
        store=tmp_path / "runs",
    )
    first = ic.measure_control(factory, **kw)
    assert len(calls) == 3 and len(ic.UnitStore(tmp_path / "runs")) == 3
    second = ic.measure_control(factory, **kw)
    assert len(calls) == 3
    xr.testing.assert_identical(first, second)
    # Threads change only the time, so runs stored with one thread are reused with two.
    threaded = ic.VoronoiDiscretizer(N_STATES, n_jobs=2)
    xr.testing.assert_identical(first, ic.measure_control(factory, **kw, discretizer=threaded))
    assert len(calls) == 3
    ic.measure_control(factory, **dict(kw, n_transitions=900))
    assert len(calls) == 6


def test_gymnasium_env_with_a_grid_discretizer():
    ds = ic.measure_control(
        lambda: gym.make("CartPole-v1"),
        n_transitions=2000,
        n_cells=16,
        n_runs=2,
        discretizer=ic.GridDiscretizer(n_bins=2),
        executor="serial",
        rng=0,
        progress=False,
    )
    assert set(ds.n_cells.values.tolist()) == {16}
    assert np.all(ds.expected_mutual_information.values > 0)


def test_bad_input_is_named():
    kw = dict(
        n_transitions=500, n_cells=N_STATES, n_runs=1, executor="serial", progress=False, rng=0
    )
    with pytest.raises(TypeError, match="'envs'"):
        ic.rank_action_sets({}, **kw)
    with pytest.raises(TypeError, match="must be callable"):
        ic.rank_action_sets({"x": make_mdp()}, **kw)
    with pytest.raises(ValueError, match="'tessellation'"):
        ic.measure_control(make_mdp, tessellation="global", **kw)
    with pytest.raises(TypeError, match="Discrete"):
        ic.measure_control(lambda: gym.make("Pendulum-v1"), **kw)
    with pytest.raises(ValueError, match="'n_runs' parameter of measure_control"):
        ic.measure_control(make_mdp, **dict(kw, n_runs=0))
    with pytest.raises(TypeError, match="'discretizer'"):
        ic.measure_control(make_mdp, discretizer=object(), **kw)


# --- issue 10, items 10 and 14 -----------------------------------------------------------------


_KW = dict(n_transitions=300, n_cells=N_STATES, n_runs=1, executor="serial", progress=False, rng=0)


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(estimator="grasberger"), "'estimator' parameter of measure_control"),
        (dict(correction="shufle"), "'correction' parameter of measure_control"),
        (dict(state_weights="visit"), "'state_weights' parameter of measure_control"),
        (dict(estimator="nsb", correction="panzeri_treves"), "needs estimator='plugin'"),
        (dict(rng=-1), "'rng' parameter of measure_control"),
    ],
)
def test_measure_control_checks_its_options_before_any_walk(options, match):
    calls = []

    def factory():
        calls.append(1)
        return make_mdp()

    with pytest.raises((ValueError, TypeError), match=match):
        ic.measure_control(factory, **{**_KW, **options})
    assert calls == []  # no environment was made, so no walk ran


@pytest.mark.parametrize("returned", [None, 3, "env"])
@pytest.mark.parametrize("tessellation", ["per_run", "shared"])
def test_a_factory_that_returns_no_env_is_named(returned, tessellation):
    with pytest.raises(TypeError, match="'make_env' parameter of measure_control must return a"):
        ic.measure_control(lambda: returned, tessellation=tessellation, **_KW)
    with pytest.raises(TypeError, match="action set 'b' in the 'envs' parameter of rank_action"):
        ic.rank_action_sets(
            {"a": make_mdp, "b": lambda: returned}, tessellation=tessellation, **_KW
        )


def test_default_estimator_is_grassberger_and_stated_in_the_config():
    ds = ic.measure_control(make_mdp, **_KW)
    assert ds.attrs["estimator"] == "grassberger"
    explicit = ic.measure_control(make_mdp, estimator="grassberger", **_KW)
    xr.testing.assert_identical(ds, explicit)
    plugin = ic.measure_control(make_mdp, estimator="plugin", **_KW)
    assert json.loads(plugin.attrs["config"])["estimator"] == "plugin"
    ranked = ic.rank_action_sets({"a": make_mdp}, **_KW)
    assert ranked.attrs["estimator"] == "grassberger"
