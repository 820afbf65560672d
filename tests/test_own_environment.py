"""Issue 22 (items 1-4 and 6) and issue 23 (item 8): right answers on a user's own environment.

Discrete observations are labelled exactly; cell estimates state and check their resolution;
too many cells are capped with a note; nested discretizers get their seeds from the call's rng;
kNN results carry no cell quantities; action pairs are counted in memory linear in the samples.
"""

from __future__ import annotations

import functools
import json
import tracemalloc
import warnings

import gymnasium as gym
import numpy as np
import pytest
import xarray as xr
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.cluster import KMeans
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

import infocontrol as ic
from infocontrol.exceptions import ResolutionWarning, UndersampledWarning
from infocontrol.testing import FiniteMDPEnv
from tests import naive

_RUN = dict(executor="serial", progress=False)


class StepEnv(gym.Env):
    """A uniform state in the unit square, one step, truncated: action a moves it by
    ``moves[a]`` (deterministic), or with ``jump`` = k to a uniform point of the a-th of k
    vertical strips (control that any resolution sees)."""

    def __init__(self, moves=None, jump=0):
        self.moves = None if moves is None else np.asarray(moves, dtype=float)
        self.jump = jump
        self.action_space = gym.spaces.Discrete(jump if jump else len(self.moves))
        self.observation_space = gym.spaces.Box(-1.0, 2.0, (2,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._x = self.np_random.uniform(0, 1, 2)
        return self._x.copy(), {}

    def step(self, action):
        if self.jump:
            u = self.np_random.uniform(0, 1, 2)
            nxt = np.array([(action + u[0]) / self.jump, u[1]])
        else:
            nxt = self._x + self.moves[action]
        return nxt, 0.0, False, True, {}


SMALL_MOVES = 0.06 * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])


def small_moves():
    return StepEnv(SMALL_MOVES)


def two_strips():
    return StepEnv(jump=2)


def finite_mdp():
    return FiniteMDPEnv.random(6, 3, rng=5)


# --- item 1: discrete observations without cells -----------------------------------------------


def test_a_discrete_space_is_labelled_by_its_own_states():
    tr = ic.random_walk(gym.make("FrozenLake-v1"), 500, rng=0)
    s, s_next = tr.exact_labels()
    assert s.dtype == np.int64 and s_next.dtype == np.int64
    np.testing.assert_array_equal(s, tr.observations[:, 0].astype(np.int64))
    np.testing.assert_array_equal(s_next, tr.next_observations[:, 0].astype(np.int64))
    assert s.max() < 16


def test_multi_column_observations_get_one_label_per_distinct_row():
    obs = np.array([[0.0, 1.5], [-0.0, 1.5], [2.0, -1.0], [0.0, 1.5]])
    nxt = np.array([[2.0, -1.0], [3.0, 0.0], [0.0, 1.5], [2.0, -1.0]])
    tr = ic.Transitions(obs, np.zeros(4, np.int64), nxt, *[np.zeros(4, bool)] * 2,
                        np.zeros(4), np.zeros(4, np.int64), 1)  # fmt: skip
    s, s_next = tr.exact_labels()
    rows = np.vstack([obs, nxt]) + 0.0
    distinct = {tuple(r) for r in rows}
    assert len(set(s) | set(s_next)) == len(distinct) == 3
    assert s[0] == s[1] == s[3] == s_next[2]  # 0.0 and -0.0 are one value
    # Equal labels exactly for equal rows, in lexicographic order.
    codes = np.unique(rows, axis=0, return_inverse=True)[1].ravel()
    np.testing.assert_array_equal(np.concatenate([s, s_next]), codes)


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.float64])
def test_control_information_takes_a_single_column_of_labels(dtype):
    gen = np.random.default_rng(0)
    s = gen.integers(0, 20, 3000)
    a = gen.integers(0, 3, 3000)
    sp = (s + a * gen.integers(0, 2, 3000)) % 20
    flat = ic.control_information(s, a, sp)
    column = ic.control_information(
        s[:, None].astype(dtype), a[:, None].astype(dtype), sp[:, None].astype(dtype)
    )
    assert column.expected == flat.expected
    with pytest.raises(ValueError, match="'states' must be a 1-D array .*exact_labels"):
        ic.control_information(np.c_[s, s], a, sp)


def test_a_walk_of_a_discrete_space_goes_straight_into_control_information():
    tr = ic.random_walk(gym.make("Taxi-v4"), 3000, rng=1)
    direct = ic.control_information(tr.observations, tr.actions, tr.next_observations)
    labelled = ic.control_information(*_labelled(tr))
    assert direct.expected == labelled.expected > 0


def _labelled(tr):
    s, s_next = tr.exact_labels()
    return s, tr.actions, s_next


def test_auto_labels_a_discrete_space_exactly_without_n_cells():
    ds = ic.measure_control(lambda: gym.make("Taxi-v4"), n_transitions=3000, n_runs=2, rng=0,
                            **_RUN)  # fmt: skip
    assert ds.attrs["method"] == "exact" and "Discrete" in ds.attrs["method_choice"]
    assert "n_cells" not in ds and "coarse_expected_mutual_information" not in ds
    assert np.all(ds.n_states.values > 100)
    explicit = ic.measure_control(lambda: gym.make("Taxi-v4"), n_transitions=3000, n_runs=2,
                                  rng=0, method="exact", **_RUN)  # fmt: skip
    xr.testing.assert_equal(ds.expected_mutual_information, explicit.expected_mutual_information)
    # The same number as control_information on the exact labels of the run's own walk.
    walk_seed, _, est_seed = np.random.SeedSequence(0).spawn(2)[0].spawn(2)[0].spawn(3)
    tr = ic.random_walk(gym.make("Taxi-v4"), 3000, rng=walk_seed)
    ci = ic.control_information(*_labelled(tr), estimator="grassberger", n_actions=6,
                                rng=est_seed)  # fmt: skip
    assert float(ds.expected_mutual_information[0]) == ci.expected


def test_auto_labels_a_box_with_repeating_observations_exactly_and_converges():
    env = finite_mdp()
    ds = ic.measure_control(finite_mdp, n_transitions=20_000, n_runs=2, rng=0, **_RUN)
    assert ds.attrs["method"] == "exact" and "pilot" in ds.attrs["method_choice"]
    np.testing.assert_array_equal(ds.n_states.values, [6, 6])
    assert float(ds.mean_expected_mutual_information) == pytest.approx(
        env.exact_control_information(), abs=0.01
    )


def test_auto_cuts_continuous_states_into_cells_and_needs_n_cells():
    ds = ic.measure_control(small_moves, n_transitions=1000, n_cells=20, n_runs=1, rng=0,
                            check_resolution=False, **_RUN)  # fmt: skip
    assert ds.attrs["method"] == "cells" and "continuous" in ds.attrs["method_choice"]
    with pytest.raises(TypeError, match="'n_cells' parameter of measure_control .*cells"):
        ic.measure_control(small_moves, n_transitions=1000, n_runs=1, rng=0, **_RUN)
    # A discretizer asks for cells, whatever the observations.
    grid = ic.measure_control(finite_mdp, n_transitions=1000, n_runs=1, rng=0,
                              discretizer=ic.GridDiscretizer(3), **_RUN)  # fmt: skip
    assert grid.attrs["method"] == "cells" and "discretizer" in grid.attrs["method_choice"]


def test_exact_labels_of_continuous_observations_are_warned_about():
    with pytest.warns(UndersampledWarning, match="'action_set' rarely repeat .*method='knn'"):
        ds = ic.measure_control(small_moves, n_transitions=500, n_runs=1, method="exact", rng=0,
                                **_RUN)  # fmt: skip
    assert float(ds.mean_samples_per_state.max()) < 2


# --- item 2: resolution made explicit ----------------------------------------------------------


@pytest.mark.parametrize("tessellation", ["per_run", "shared"])
def test_every_cell_result_states_its_resolution(tessellation):
    ds = ic.rank_action_sets({"strips": two_strips}, n_transitions=2000, n_cells=40, n_runs=2,
                             tessellation=tessellation, rng=0, **_RUN)  # fmt: skip
    diameter = ds.cell_diameter.values
    assert np.all(np.isfinite(diameter)) and np.all(diameter > 0)
    assert ds.attrs["mean_cell_diameter"] == pytest.approx(diameter.mean())
    assert f"{diameter.mean():.3g}" in ds.attrs["resolution"]
    assert ("shared" if tessellation == "shared" else "per run") in ds.attrs["resolution"]
    # Coarser cells are larger: a quarter of the cells in the unit square, twice the diameter.
    ratio = ds.coarse_cell_diameter.values / diameter
    assert np.all((ratio > 1.5) & (ratio < 2.5))
    np.testing.assert_array_equal(ds.coarse_n_cells.values, 10)


def test_control_that_every_resolution_sees_gives_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = ic.measure_control(two_strips, n_transitions=3000, n_cells=64, n_runs=2, rng=0,
                                **_RUN)  # fmt: skip
    assert "kept" in ds.attrs["resolution_check"] and "within" in ds.attrs["resolution_check"]


def test_small_effects_warn_that_the_estimate_depends_on_the_resolution():
    with pytest.warns(ResolutionWarning, match="resolution") as record:
        ds = ic.measure_control(small_moves, n_transitions=3000, n_cells=64, n_runs=2, rng=0,
                                **_RUN)  # fmt: skip
    message = str(record[0].message)
    fine = float(ds.mean_expected_mutual_information)
    coarse = float(ds.coarse_expected_mutual_information.mean())
    assert abs(fine - coarse) > 0.25 * max(fine, coarse)
    # Both readings, each with what it is.
    assert f"{fine:.3f} nats at 64 cells" in message and f"{coarse:.3f} at 16 cells" in message
    assert "at the resolution of these cells" in message and "method='knn'" in message
    assert "warned" in ds.attrs["resolution_check"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet = ic.measure_control(small_moves, n_transitions=3000, n_cells=64, n_runs=2,
                                   rng=0, check_resolution=False, **_RUN)  # fmt: skip
    assert "coarse_expected_mutual_information" not in quiet
    np.testing.assert_array_equal(
        quiet.expected_mutual_information.values, ds.expected_mutual_information.values
    )


def test_a_ranking_that_the_resolution_reverses_is_warned_about():
    envs = {"small": small_moves, "strips": two_strips}
    with pytest.warns(ResolutionWarning, match="the ranking changes") as record:
        ds = ic.rank_action_sets(envs, n_transitions=4000, n_cells=300, n_runs=1, rng=0, **_RUN)
    fine = ds.mean_expected_mutual_information
    coarse = ds.coarse_expected_mutual_information.mean("run")
    assert float(fine.sel(action_set="small")) > float(fine.sel(action_set="strips"))
    assert float(coarse.sel(action_set="small")) < float(coarse.sel(action_set="strips"))
    assert "small" in str(record[0].message) and "at 75 cells" in str(record[0].message)


def test_the_docstrings_say_what_each_method_measures_with_the_pendulum_case():
    for function in (ic.measure_control, ic.rank_action_sets):
        doc = function.__doc__
        assert "control at the resolution of the cells" in doc
        assert "continuous M of the dynamics" in doc and "Pendulum-v1" in doc
        assert "weak_three" in doc and "ResolutionWarning" in doc


# --- item 3: cell counts checked before work ----------------------------------------------------


def test_more_cells_than_distinct_observations_are_capped_with_a_note():
    envs = {"six_states": finite_mdp, "strips": two_strips}
    ds = ic.rank_action_sets(envs, n_transitions=1000, n_cells=10, n_runs=2, method="cells",
                             check_resolution=False, rng=0, **_RUN)  # fmt: skip
    np.testing.assert_array_equal(ds.n_cells.sel(action_set="six_states").values, [6, 6])
    np.testing.assert_array_equal(ds.n_cells.sel(action_set="strips").values, [10, 10])
    note = ds.attrs["n_cells_note"]
    assert "'six_states' runs [0, 1]" in note and "strips" not in note and "capped" in note
    # Six cells for six points: the exact labels' estimate.
    exact = ic.rank_action_sets({"six_states": finite_mdp}, n_transitions=1000, n_runs=2,
                                method="exact", rng=0, **_RUN)  # fmt: skip
    np.testing.assert_allclose(
        ds.expected_mutual_information.sel(action_set="six_states").values,
        exact.expected_mutual_information.sel(action_set="six_states").values,
        rtol=1e-12,
    )


def test_a_shared_tessellation_is_capped_too():
    ds = ic.measure_control(finite_mdp, n_transitions=1000, n_cells=50, n_runs=2,
                            method="cells", tessellation="shared", rng=0, **_RUN)  # fmt: skip
    np.testing.assert_array_equal(ds.n_cells.values, [6, 6])
    assert "n_cells=50" in ds.attrs["n_cells_note"]


# --- item 4: seeds reach nested estimators ------------------------------------------------------


class BestOf(BaseEstimator, TransformerMixin):
    """A GridSearch-like meta-estimator: fits a clone of ``estimator`` per value of its
    parameter ``param`` in ``grid`` and keeps the one that uses the most distinct labels."""

    def __init__(self, estimator, param="n_cells", grid=(20, 30)):
        self.estimator = estimator
        self.param = param
        self.grid = grid

    def fit(self, X, y=None):
        fits = [clone(self.estimator).set_params(**{self.param: n}).fit(X) for n in self.grid]
        self.best_estimator_ = max(fits, key=lambda f: np.unique(f.predict(X)).size)
        return self

    def predict(self, X):
        return self.best_estimator_.predict(X)

    def transform(self, X):
        return self.predict(X)[:, None]


@pytest.mark.parametrize(
    "discretizer",
    [
        make_pipeline(StandardScaler(), ic.VoronoiDiscretizer(30, init="random")),
        BestOf(ic.VoronoiDiscretizer(init="random")),
        KMeans(n_clusters=30, n_init=1, init="random"),
    ],
    ids=["pipeline", "search", "plain"],
)
def test_the_same_rng_gives_the_same_result_through_any_discretizer(discretizer):
    kw = dict(n_transitions=1500, n_runs=2, discretizer=discretizer, rng=0, **_RUN)
    first = ic.measure_control(small_moves, **kw, check_resolution=False)
    second = ic.measure_control(small_moves, **kw, check_resolution=False)
    xr.testing.assert_identical(first, second)
    other = ic.measure_control(small_moves, **{**kw, "rng": 1}, check_resolution=False)
    assert not np.array_equal(
        first.expected_mutual_information.values, other.expected_mutual_information.values
    )


def test_every_nested_seed_is_set_from_the_run_seed():
    from infocontrol.experiments import _fit_discretizer

    template = make_pipeline(
        StandardScaler(),
        BestOf(
            make_pipeline(StandardScaler(), ic.VoronoiDiscretizer(init="random")),
            param="voronoidiscretizer__n_cells",
        ),
    )
    X = np.random.default_rng(0).uniform(size=(400, 2))
    seed = np.random.SeedSequence(7)
    fitted = _fit_discretizer(template, X, seed)
    params = fitted.get_params(deep=True)
    nested = params["bestof__estimator__voronoidiscretizer__rng"]
    assert isinstance(nested, np.random.SeedSequence) and nested.entropy == 7
    assert template.get_params(deep=True)["bestof__estimator__voronoidiscretizer__rng"] is None
    again = _fit_discretizer(template, X, np.random.SeedSequence(7))
    np.testing.assert_array_equal(fitted.predict(X), again.predict(X))
    # Two nested seeded estimators get different seeds.
    two = make_pipeline(KMeans(3, n_init=1), StandardScaler(), KMeans(3, n_init=1))
    seeds = _fit_discretizer(two, X, seed).get_params(deep=True)
    assert seeds["kmeans-1__random_state"] != seeds["kmeans-2__random_state"]


def test_the_resolution_check_reaches_a_nested_cell_count():
    pipeline = make_pipeline(StandardScaler(), ic.VoronoiDiscretizer(40))
    ds = ic.measure_control(two_strips, n_transitions=1500, n_runs=1, discretizer=pipeline,
                            rng=0, **_RUN)  # fmt: skip
    assert ds.n_cells.values.tolist() == [40] and ds.coarse_n_cells.values.tolist() == [10]


# --- item 6: kNN results that mean what they say -----------------------------------------------


def test_knn_results_carry_no_cell_quantities_and_say_what_the_error_bar_is():
    ds = ic.measure_control(small_moves, n_transitions=1000, n_runs=2,
                            method="knn", k=4, rng=0, **_RUN)  # fmt: skip
    for cell_quantity in ("n_cells", "empty_cell_fraction", "tessellation_inertia",
                          "n_states_visited", "mean_samples_per_state",
                          "mean_samples_per_state_action", "cell_diameter"):  # fmt: skip
        assert cell_quantity not in ds
    assert ds.attrs["k"] == 4 and ds.attrs["n_transitions"] == 1000
    assert "standard deviation" in ds.attrs["standardization"]
    assert "over runs" in ds.attrs["bias_note"] and "bias" in ds.attrs["bias_note"]
    assert ds.attrs["estimator"] == "knn" and ds.attrs["tessellation"] == "none"
    assert json.loads(ds.attrs["config"])["method"] == "knn"


# --- issue 23, item 8: action pairs counted in memory linear in the samples --------------------


def test_dense_large_labels_cost_memory_linear_in_the_samples():
    gen = np.random.default_rng(0)
    n = 6000
    s = gen.integers(0, 12_000, n)
    a = gen.integers(0, 12_000, n)
    sp = gen.integers(0, 12_000, n)
    ic.control_information(s[:50], a[:50], sp[:50])  # compile outside the measurement
    tracemalloc.start()
    try:
        ci = ic.control_information(s, a, sp)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # A table of (state, action) pairs would be 12,000**2 int64 = 1.15 GB.
    assert peak < 50e6
    expected, _, _ = naive.control_information(s, a, sp)
    assert ci.expected == pytest.approx(expected, abs=1e-12)
    assert ci.mean_samples_per_state_action == n / len(
        set(zip(s.tolist(), a.tolist(), strict=True))
    )


def test_the_pair_count_equals_the_set_of_pairs():
    from infocontrol.control import _n_action_pairs

    gen = np.random.default_rng(1)
    for size, top in ((1, 3), (50, 4), (3000, 40), (3000, 2**40)):
        s = gen.integers(0, top, size)
        a = gen.integers(0, top, size)
        assert _n_action_pairs(s, a) == len(set(zip(s.tolist(), a.tolist(), strict=True)))


def taxi(actions):
    return ic.DiscreteActionSet(gym.make("Taxi-v4"), actions)


def test_a_taxi_ranking_needs_no_n_cells():
    # The case: Taxi needed a guessed n_cells, and 500 failed after the walks.
    envs = {"all": functools.partial(taxi, [0, 1, 2, 3, 4, 5]),
            "moves": functools.partial(taxi, [0, 1, 2, 3])}  # fmt: skip
    ds = ic.rank_action_sets(envs, n_transitions=3000, n_runs=2, rng=0, **_RUN)
    assert ds.attrs["method"] == "exact" and "n_cells" not in ds
    assert np.all(ds.n_states.values <= 500) and np.all(ds.expected_mutual_information > 0)
    assert sorted(ds["rank"].values.tolist()) == [1.0, 2.0]


# --- the README's "Rank your own environment" -------------------------------------------------


def _readme_section() -> str:
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    start = text.index("\n## Rank your own environment\n")
    assert text.index("\n## Quick start\n") < start
    return text[start : text.index("\n## ", start + 1)]


def test_the_readme_walks_a_continuous_and_a_discrete_environment_compactly():
    section = _readme_section()
    assert len(section) <= 3000
    names = ["DiscreteActionSet", "rank_action_sets", "plot_ranking", "Pendulum-v1", "Taxi-v4"]
    for name in [*names, 'method="knn"', "ResolutionWarning", 'attrs["resolution"]']:
        assert name in section, name


@pytest.mark.slow
def test_the_readme_snippet_prints_the_numbers_its_comments_give(tmp_path):
    # Each print's comment quotes what it printed: every number there must appear, to the
    # same decimals, in that print's output line.
    import re
    import subprocess
    import sys
    from pathlib import Path

    code = re.search(r"```python\n(.*?)```", _readme_section(), flags=re.S).group(1)
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env={"PYTHONPATH": str(root), "PATH": ""},
                         check=True).stdout.splitlines()  # fmt: skip
    prints = [line for line in code.splitlines() if line.startswith("print(")]
    assert len(out) == len(prints)
    number = re.compile(r"-?\d+\.\d+")
    checked = 0
    for line, printed in zip(prints, out, strict=True):
        comment = line.partition("  # ")[2]
        values = [float(v) for v in number.findall(printed)]
        for quoted in number.findall(comment):
            decimals = len(quoted.split(".")[1])
            assert any(round(v, decimals) == float(quoted) for v in values), (quoted, printed)
            checked += 1
    assert checked >= 8


def _readings(fine, coarse):
    """A rank_action_sets-like dataset of one run per action set with these two readings."""
    names = [f"set{i}" for i in range(len(fine))]
    one = (("action_set", "run"), np.ones((len(fine), 1)))
    return xr.Dataset(
        {
            "expected_mutual_information": (("action_set", "run"), np.c_[fine]),
            "coarse_expected_mutual_information": (("action_set", "run"), np.c_[coarse]),
            "n_cells": (one[0], 400 * one[1]),
            "coarse_n_cells": (one[0], 100 * one[1]),
            "cell_diameter": one,
            "coarse_cell_diameter": (one[0], 2 * one[1]),
            "mean_step": one,
        },
        coords={"action_set": names},
    )


@pytest.mark.parametrize(
    ("fine", "coarse", "warns"),
    [
        ([0.001], [0.004], False),  # 75% of nothing: below the 0.01-nat floor
        ([1.092, 1.098], [1.097, 1.093], False),  # a near tie that swaps
        ([1.0, 0.5], [0.9, 0.45], False),  # 10% and the same order
        ([1.0, 0.5], [0.7, 0.45], True),  # 30%
        ([1.0, 0.9], [0.85, 0.88], True),  # the order reverses by more than the floor
    ],
)
def test_the_resolution_check_warns_on_findings_not_on_noise(fine, coarse, warns):
    from infocontrol.experiments import _check_resolution

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        finding = _check_resolution(_readings(fine, coarse), "per_run")
    assert [w.category for w in caught] == ([ResolutionWarning] if warns else [])
    assert ("warned" in finding) == warns


def test_the_pendulum_example_runs_and_its_truth_is_bounded_by_the_table(capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "pendulum_resolution.py"
    spec = importlib.util.spec_from_file_location("pendulum_resolution", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    obs = ic.random_walk(example.pendulum([0.0]), 2000, rng=0).observations
    # Distinct torques are told apart except where the speed limit merges them: M_s is at most
    # the entropy of the table, and close to it.
    for name, bound in [("five", np.log(5)), ("three", np.log(3)), ("bang_bang", np.log(2)),
                        ("three+noop_dup", 1.5 * np.log(2))]:  # fmt: skip
        m = example.continuous_m(obs, example.TABLES[name])
        assert 0.97 * bound < m <= bound + 1e-12, name
    example.main(["--n-transitions", "400", "--cells", "20", "--runs", "1"])
    out = capsys.readouterr().out
    assert out.count("\n| ") == 1 + len(example.TABLES) and "order by cells 20" in out
