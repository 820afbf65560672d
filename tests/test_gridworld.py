"""GridWorldEnv: the move sets, the episodes, and the exact control information of its walk."""

import functools
import math
import pickle

import cloudpickle
import numpy as np
import pytest

import infocontrol as ic
from infocontrol.testing import MOVE_SETS, FiniteMDPEnv, GridWorldEnv
from tests import naive
from tests.gym_check import check_gymnasium_contract


def _m(size, moves, **kw):
    return GridWorldEnv(size, moves, **kw).exact_control_information()


# --- the grid -------------------------------------------------------------------------------


@pytest.mark.parametrize("moves", list(MOVE_SETS))
def test_transitions_match_a_loop_over_cells_and_moves(moves):
    env = GridWorldEnv(4, moves, slip=0.3)
    np.testing.assert_allclose(
        env.transitions, naive.gridworld_transitions(4, MOVE_SETS[moves], 0.3), atol=1e-15
    )
    np.testing.assert_allclose(env.transitions.sum(axis=2), 1.0)
    assert env.n_states == 16 and env.n_actions == len(MOVE_SETS[moves])


def test_moves_go_where_they_say_and_the_border_is_a_wall():
    env = GridWorldEnv(3, "8+stay")
    # (1, 1) is the centre: every move lands on a different cell.
    centre = env.targets[4]
    assert sorted(centre.tolist()) == list(range(9))
    # N, E, S, W, NE, SE, SW, NW, stay from the corner (0, 0): N, W, NE, SW, NW are blocked.
    assert env.targets[0].tolist() == [0, 1, 3, 0, 0, 4, 0, 0, 0]
    np.testing.assert_array_equal(env.positions[5], [10.0, 20.0])  # spacing * (row, column)


def test_custom_moves_and_slip():
    env = GridWorldEnv(3, [(0, 1), (0, 1), (1, 0)], slip=0.5)
    assert env.move_set == "custom" and env.moves == ((0, 1), (0, 1), (1, 0))
    # From (0, 0): intended east w.p. 0.5, then a uniform move of the set (east 2/3, south 1/3).
    np.testing.assert_allclose(env.transitions[0, 0, [1, 3]], [0.5 + 0.5 * 2 / 3, 0.5 / 3])
    assert GridWorldEnv(3, "slippery4").slip == 0.2
    assert GridWorldEnv(3, "slippery4", slip=0.0).slip == 0.0


# --- episodes -------------------------------------------------------------------------------


def test_reward_is_minus_one_per_step_and_the_goal_terminates():
    env = GridWorldEnv(3, "4", start=(2, 1))
    obs, info = env.reset(seed=0)
    assert info["state"] == 7
    np.testing.assert_array_equal(obs, [20.0, 10.0])
    obs, reward, terminated, truncated, info = env.step(0)  # north, to (1, 1)
    assert (reward, terminated, truncated, info["state"]) == (-1.0, False, False, 4)
    obs, reward, terminated, truncated, info = env.step(1)  # east, to (1, 2)
    obs, reward, terminated, truncated, info = env.step(2)  # south, to the goal (2, 2)
    assert (reward, terminated, truncated, info["state"]) == (-1.0, True, False, 8)


def test_start_distribution_never_includes_the_goal_and_truncation_works():
    env = GridWorldEnv(3, "4+stay", goal=(0, 0), max_episode_steps=3)
    np.testing.assert_allclose(env.initial, np.r_[0.0, np.full(8, 1 / 8)])
    starts = {env.reset(seed=s)[1]["state"] for s in range(60)}
    assert 0 not in starts and len(starts) == 8
    env.reset(seed=0, options=None)
    env.state = 8  # far from the goal, staying put
    results = [env.step(4)[2:4] for _ in range(3)]
    assert results == [(False, False), (False, False), (False, True)]


def test_a_start_distribution_is_used_as_given():
    p = np.zeros(9)
    p[[3, 5]] = [0.25, 0.75]
    env = GridWorldEnv(3, "4", start=p)
    starts = [env.reset(seed=s)[1]["state"] for s in range(400)]
    assert set(starts) == {3, 5}
    assert 0.65 < starts.count(5) / 400 < 0.85


def test_passes_gymnasiums_checker_and_is_deterministic_after_pickling():
    check_gymnasium_contract(GridWorldEnv(4, "slippery4"))
    env = GridWorldEnv(4, "slippery4")
    env.reset(seed=3)
    for a in (0, 1, 2):
        env.step(a)
    copies = [pickle.loads(pickle.dumps(env)), cloudpickle.loads(cloudpickle.dumps(env))]
    reference = [env.step(i % 4)[4]["state"] for i in range(40)]
    for copy in copies:
        assert [copy.step(i % 4)[4]["state"] for i in range(40)] == reference
    one = [GridWorldEnv(4, "slippery4").reset(seed=s)[1]["state"] for s in range(5)]
    two = [GridWorldEnv(4, "slippery4").reset(seed=s)[1]["state"] for s in range(5)]
    assert one == two


# --- exact control information ----------------------------------------------------------------


def test_visit_distribution_is_the_reset_chains_stationary_distribution():
    for moves, kw in [("4", {}), ("slippery4", {}), ("knight", {"start": (0, 0)})]:
        env = GridWorldEnv(4, moves, **kw)
        ref = naive.reset_chain_visits(env.transitions, env.initial, env.goal_state)
        np.testing.assert_allclose(env.stationary_distribution(), ref, atol=1e-10)
        assert env.stationary_distribution()[env.goal_state] == 0.0
    pi = np.array([0.1, 0.2, 0.3, 0.4])
    env = GridWorldEnv(4, "4")
    ref = naive.reset_chain_visits(env.transitions, env.initial, env.goal_state, pi)
    np.testing.assert_allclose(env.stationary_distribution(pi), ref, atol=1e-10)


def test_visit_distribution_matches_the_states_random_walk_visits():
    for kw in ({}, {"max_episode_steps": 5}):
        env = GridWorldEnv(4, "8", **kw)
        tr = ic.random_walk(env, 20_000, rng=1)
        s = np.argmin(((tr.observations[:, None] - env.positions[None]) ** 2).sum(-1), axis=1)
        freq = np.bincount(s, minlength=16) / len(s)
        np.testing.assert_allclose(freq, env.stationary_distribution(), atol=0.005)
        assert freq[env.goal_state] == 0.0
        # The walk without resets (the goal's weight spread over the rest) is visibly off.
        no_resets = FiniteMDPEnv.stationary_distribution(env)
        no_resets[env.goal_state] = 0.0
        assert np.abs(freq - no_resets / no_resets.sum()).max() > 0.008


def test_per_state_control_is_log_of_the_distinct_cells_reached():
    env = GridWorldEnv(5, "8")
    m = env.per_state_control_information()
    for s in range(25):
        counts = np.bincount(env.targets[s], minlength=25)
        p = counts[counts > 0] / 8
        assert m[s] == pytest.approx(-(p * np.log(p)).sum(), abs=1e-12)
    assert m[12] == pytest.approx(math.log(8))  # the centre: all eight moves differ


@pytest.mark.parametrize("moves", list(MOVE_SETS))
@pytest.mark.parametrize("size", [2, 3, 6])
def test_control_lies_between_zero_and_log_n_actions(moves, size):
    env = GridWorldEnv(size, moves, max_episode_steps=50)
    for weights in ("visits", "uniform"):
        m = env.exact_control_information(state_weights=weights)
        if moves == "knight" and size == 2:  # no knight's move fits on a 2 x 2 board
            assert m == 0.0
        else:
            assert 0.0 < m < math.log(env.n_actions)


def test_redundant_moves_add_actions_but_no_control():
    for size in (3, 5):
        assert _m(size, "redundant") == pytest.approx(_m(size, "4"), abs=1e-12)
        assert _m(size, "king") == _m(size, "8")


def test_slipping_lowers_control_monotonically_to_zero():
    values = [_m(5, "4", slip=p) for p in (0.0, 0.1, 0.2, 0.5, 0.9, 1.0)]
    assert all(a > b for a, b in zip(values, values[1:], strict=False))
    assert values[-1] == pytest.approx(0.0, abs=1e-12)
    assert _m(5, "slippery4") == pytest.approx(values[2])


def test_a_deterministic_policy_has_no_control():
    env = GridWorldEnv(4, "4", max_episode_steps=20)
    assert env.exact_control_information(policy=[0, 1, 0, 0]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("size", range(2, 11))
def test_how_the_standard_move_sets_order(size):
    m = {k: _m(size, k) for k in ("4", "4+stay", "8", "8+stay")}
    # Per nat available (M / log A): 4 > 4+stay > 8 > 8+stay on every grid. The border costs a
    # set with "stay" more, as a blocked move then duplicates the stay action.
    per = [m[k] / math.log(a) for k, a in (("4", 4), ("4+stay", 5), ("8", 8), ("8+stay", 9))]
    assert per == sorted(per, reverse=True)
    # Absolute: 8 > 4 always; adding "stay" pays only once the interior dominates.
    assert m["8"] > m["4"]
    assert (m["4+stay"] > m["4"]) == (size >= 4)
    assert (m["8+stay"] > m["8"]) == (size >= 6)


def test_the_documented_value():
    assert _m(4, "4") == pytest.approx(1.3091, abs=1e-4)


def test_a_goal_the_walk_cannot_reach_is_an_error_without_a_time_limit():
    env = GridWorldEnv(3, "knight")  # the centre of a 3 x 3 board has no knight's move
    with pytest.raises(ValueError, match="max_episode_steps"):
        env.exact_control_information()
    env = GridWorldEnv(3, [(0, 1)], start=(0, 0))
    with pytest.raises(ValueError, match="goal cannot be reached"):
        env.stationary_distribution()
    limited = GridWorldEnv(3, [(0, 1), (1, 0)], start=(0, 0), max_episode_steps=2)
    visits = limited.stationary_distribution()
    np.testing.assert_allclose(visits[[0, 1, 3]], [0.5, 0.25, 0.25])


@pytest.mark.parametrize(
    ("moves", "kw", "weights"),
    [
        ("8", {}, "visits"),
        ("8", {}, "uniform"),
        ("slippery4", {}, "visits"),
        ("4+stay", {"max_episode_steps": 30}, "visits"),
    ],
)
def test_measure_control_converges_to_the_exact_value(moves, kw, weights):
    make = functools.partial(GridWorldEnv, 4, moves, **kw)
    exact = make().exact_control_information(state_weights=weights)
    ds = ic.measure_control(
        make,
        n_transitions=20_000,
        n_cells=16,
        n_runs=2,
        state_weights=weights,
        executor="serial",
        rng=0,
        progress=False,
    )
    # The goal is a next state, never a source: 15 of the 16 cells are visited as states.
    np.testing.assert_array_equal(ds.n_states_visited.values, [15, 15])
    assert float(ds.mean_expected_mutual_information) == pytest.approx(exact, abs=0.02)


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"size": 1}, ValueError, "'size' parameter of GridWorldEnv"),
        ({"size": 2.5}, TypeError, "'size' parameter of GridWorldEnv"),
        ({"moves": "hex"}, ValueError, "'moves' parameter of GridWorldEnv must be one of '4'"),
        ({"moves": []}, ValueError, "'moves' parameter of GridWorldEnv"),
        ({"moves": [(1,)]}, ValueError, "'moves' parameter"),
        ({"moves": [(0.5, 1)]}, ValueError, "'moves' parameter"),
        ({"moves": 4}, ValueError, "'moves' parameter"),
        ({"slip": 1.5}, ValueError, "'slip' parameter of GridWorldEnv"),
        ({"goal": (3, 3)}, ValueError, "'goal' parameter of GridWorldEnv"),
        ({"goal": "corner"}, ValueError, "'goal' parameter"),
        ({"start": (2, 2)}, ValueError, "'start' parameter of GridWorldEnv must not be the goal"),
        ({"start": np.full(9, 1 / 9)}, ValueError, "zero at the goal"),
        ({"start": [0.5, 0.5]}, ValueError, "'start' parameter"),
        ({"start": "centre"}, ValueError, "'start' parameter"),
        ({"start": [0.5, "x"] + [0.0] * 7}, ValueError, "'start' parameter"),
        ({"start": (1, 5)}, ValueError, "'start' parameter"),
        ({"max_episode_steps": 0}, ValueError, "'max_episode_steps'"),
        ({"spacing": 0.0}, ValueError, "'spacing' parameter of GridWorldEnv"),
    ],
)
def test_bad_arguments_name_the_parameter(kwargs, error, match):
    kwargs = {"size": 3, **kwargs}
    with pytest.raises(error, match=match):
        GridWorldEnv(**kwargs)


def test_bad_state_weights_policy_and_action():
    env = GridWorldEnv(3)
    with pytest.raises(ValueError, match="'state_weights' parameter of GridWorldEnv"):
        env.exact_control_information(state_weights="stationary")
    with pytest.raises(ValueError, match="'policy'"):
        env.exact_control_information(policy=[0.5, 0.5])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'action'"):
        env.step(4)
