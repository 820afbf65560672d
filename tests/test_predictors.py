"""compare_predictors: one call for every predictor, with rank_action_sets' uncertainty columns."""

from __future__ import annotations

import math

import numpy as np
import pytest

import infocontrol as ic
from domains.references import gridworld_shortest_path
from infocontrol.testing import GridWorldEnv


def _sets():
    return {
        "4": lambda: GridWorldEnv(4, "4", max_episode_steps=30),
        "redundant": lambda: GridWorldEnv(4, "redundant", max_episode_steps=30),
        "stay": lambda: GridWorldEnv(4, [(0, 0), (0, 1)], max_episode_steps=30),
    }


@pytest.fixture(scope="module")
def ds():
    return ic.compare_predictors(
        _sets(), predictors=["log_actions", "reach", "imitation", "policy_complexity",
                             "random_return", "success_rate", "displacement"],
        reference=gridworld_shortest_path, resolution=None, horizon=2, n_starts=6,
        n_episodes=30, n_states=15, n_transitions=400, n_runs=2, rng=0,
    )  # fmt: skip


def test_values_match_the_known_ones(ds):
    log_actions = ds["mean"].sel(predictor="log_actions")
    # redundant repeats the four moves: no more distinct actions
    assert log_actions.values.tolist() == pytest.approx([math.log(4), math.log(4), math.log(2)])
    assert float(ds["sem"].sel(predictor="log_actions", action_set="4")) == 0.0
    fidelity = ds["value"].sel(predictor="imitation")
    assert np.all(fidelity.sel(action_set=["4", "redundant"]) == 0.0)
    assert np.all(fidelity.sel(action_set="stay") > 0.0)
    # the two sets of four moves have the same control; staying or going east has less
    reach = ds["mean"].sel(predictor="reach")
    assert float(reach.sel(action_set="4")) == pytest.approx(
        float(reach.sel(action_set="redundant")), rel=0.1
    )
    assert float(reach.sel(action_set="stay")) < float(reach.sel(action_set="4"))


def test_rank_follows_the_direction_of_each_predictor(ds):
    assert bool(ds.higher_is_better.sel(predictor="reach"))
    assert not bool(ds.higher_is_better.sel(predictor="imitation"))
    rank = ds["rank"].sel(predictor="imitation")
    assert float(rank.sel(action_set="stay")) == 3.0  # the worst imitation ranks last
    assert float(ds["rank"].sel(predictor="reach", action_set="stay")) == 3.0


def test_probability_beats_is_a_probability_of_the_pairs(ds):
    p = ds["probability_beats"]
    np.testing.assert_allclose(p + p.transpose("versus", "action_set", "predictor").values, 1.0)
    np.testing.assert_allclose(np.diagonal(p.values, axis1=0, axis2=1), 0.5)
    assert float(p.sel(action_set="4", versus="stay", predictor="imitation")) == 1.0


def test_uncertainty_columns_and_units(ds):
    assert set(ds.data_vars) == {"value", "value_stderr", "mean", "sem", "rank",
                                 "probability_beats"}  # fmt: skip
    assert ds["value"].dims == ("action_set", "predictor", "run")
    np.testing.assert_allclose(ds["mean"], ds["value"].mean("run"))
    np.testing.assert_allclose(ds["sem"], ds["value"].std("run", ddof=1) / math.sqrt(2))
    se = ds["value_stderr"].sel(predictor="random_return")
    assert np.all(np.isfinite(se)) and np.all(
        np.isnan(ds["value_stderr"].sel(predictor="log_actions"))
    )
    assert ds.predictor_units.sel(predictor="reach") == "nats"


def test_same_seed_same_result_and_one_set_is_its_own_call():
    kw = dict(predictors=["displacement", "success_rate"], n_transitions=300, n_episodes=10,
              n_runs=2, rng=3)  # fmt: skip
    a = ic.compare_predictors(_sets(), **kw)
    b = ic.compare_predictors({"4": _sets()["4"]}, **kw)
    np.testing.assert_array_equal(a["value"].sel(action_set="4"), b["value"].sel(action_set="4"))


def test_control_information_and_knn_columns():
    ds = ic.compare_predictors(
        {"4": lambda: GridWorldEnv(4, "4"), "8": lambda: GridWorldEnv(4, "8")},
        predictors=["control_information", "knn"], n_transitions=3000, n_cells=16, n_runs=1,
        rng=1,
    )  # fmt: skip
    m = ds["mean"].sel(predictor="control_information")
    exact = [GridWorldEnv(4, name).exact_control_information() for name in ("4", "8")]
    np.testing.assert_allclose(m, exact, rtol=0.1)
    assert np.all(np.isnan(ds["sem"]))  # one run


@pytest.mark.parametrize(
    "args, kwargs, error, match",
    [
        (({},), {}, TypeError, "'action_sets' parameter of compare_predictors"),
        (({"a": 3},), {}, TypeError, "'action_sets'"),
        (({"a": _sets()["4"]},), {"predictors": "reach"}, TypeError, "'predictors'"),
        (({"a": _sets()["4"]},), {"predictors": ["magic"]}, ValueError, "'predictors'"),
        (({"a": _sets()["4"]},), {"predictors": ["reach", "reach"]}, ValueError, "distinct"),
        (({"a": _sets()["4"]},), {"predictors": ["imitation"]}, ValueError, "'reference'"),
        (({"a": _sets()["4"]},), {"n_runs": 0}, ValueError, "'n_runs'"),
        (({"a": _sets()["4"]},), {"resolution": -1.0}, ValueError, "'resolution'"),
        (({"a": _sets()["4"]},), {"n_episodes": 0}, ValueError, "'n_episodes'"),
        (({"a": _sets()["4"]},), {"success": "won"}, ValueError, "'success'"),
        (({"a": _sets()["4"]},), {"progress": "yes"}, TypeError, "'progress'"),
        (({"a": _sets()["4"]},), {"rng": -1}, ValueError, "'rng'"),
        (({"a": _sets()["4"]},), {"predictors": ["reach"], "scale": [1.0, -1.0]}, ValueError,
         "'scale'"),
    ],
)
def test_bad_input_is_named(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        ic.compare_predictors(*args, **kwargs)


def test_success_rate_counts_what_success_says():
    kw = dict(predictors=["success_rate"], n_episodes=30, n_runs=1, rng=3)
    goal = ic.compare_predictors(_sets(), **kw)["mean"].sel(predictor="success_rate")
    last = ic.compare_predictors(_sets(), success="truncated", **kw)["mean"].sel(
        predictor="success_rate")
    np.testing.assert_allclose(goal.values + last.values, 1.0)  # the same episodes
