"""Random-policy return and imitation of a reference controller: known values, invariances,
the references themselves, bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import infocontrol as ic
from domains.classic import make_acrobot, make_cartpole, make_mountain_car
from domains.references import (
    acrobot_swing_up,
    cartpole_linear,
    gridworld_shortest_path,
    mountain_car_energy_pumping,
)
from infocontrol.testing import GridWorldEnv


# --- random_policy_return ------------------------------------------------------------------------
def test_random_policy_success_rate_is_the_chance_of_the_one_winning_move():
    # From (0, 0) of a 2x2 grid in one step, only the diagonal SE of the eight moves wins.
    make = lambda: GridWorldEnv(2, "8", start=(0, 0), max_episode_steps=1)  # noqa: E731
    res = ic.random_policy_return(make, n_episodes=4000, rng=0)
    assert res.mean == -1.0 and res.sem == 0.0 and res.expected == res.mean
    se = math.sqrt(1 / 8 * 7 / 8 / 4000)
    assert abs(res.success_rate - 1 / 8) < 4 * se
    assert res.terminated.sum() == round(res.success_rate * 4000)


def test_random_policy_return_mean_and_sem():
    make = lambda: GridWorldEnv(3, "4", max_episode_steps=20)  # noqa: E731
    res = ic.random_policy_return(make, n_episodes=300, rng=1)
    assert res.mean == pytest.approx(res.returns.mean())
    assert res.sem == pytest.approx(res.returns.std(ddof=1) / math.sqrt(300))
    np.testing.assert_array_equal(res.returns, -res.lengths)  # -1 per step
    assert np.all(res.lengths[~res.terminated] == 20)  # truncated ones ran the time limit
    assert 0 < res.success_rate < 1
    again = ic.random_policy_return(make, n_episodes=300, rng=1)
    np.testing.assert_array_equal(again.returns, res.returns)


def test_success_can_be_lasting_to_the_time_limit_where_termination_is_failure():
    # The same episodes: "truncated" counts the complement of "terminated".
    make = lambda: GridWorldEnv(3, "4", max_episode_steps=6)  # noqa: E731
    goal = ic.random_policy_return(make, n_episodes=200, rng=4)
    last = ic.random_policy_return(make, n_episodes=200, rng=4, success="truncated")
    np.testing.assert_array_equal(goal.returns, last.returns)
    assert 0 < goal.success_rate < 1
    assert last.success_rate == pytest.approx(1 - goal.success_rate)
    assert last.success_rate == np.mean(~last.terminated)


def test_stronger_action_sets_succeed_more_often_at_random():
    weak = ic.random_policy_return(lambda: GridWorldEnv(5, "4", max_episode_steps=30),
                                   n_episodes=300, rng=2)  # fmt: skip
    strong = ic.random_policy_return(lambda: GridWorldEnv(5, "4+jump", max_episode_steps=30),
                                     n_episodes=300, rng=2)  # fmt: skip
    assert strong.success_rate > weak.success_rate


# --- imitation -----------------------------------------------------------------------------------
def test_imitation_of_the_shortest_path():
    kw = dict(n_states=30, rng=3)
    four = ic.imitation(lambda: GridWorldEnv(5, "4", max_episode_steps=40),
                        gridworld_shortest_path, **kw)  # fmt: skip
    stay = ic.imitation(lambda: GridWorldEnv(5, [(0, 0)], max_episode_steps=40),
                        gridworld_shortest_path, **kw)  # fmt: skip
    knight = ic.imitation(lambda: GridWorldEnv(5, "knight", max_episode_steps=40),
                          gridworld_shortest_path, **kw)  # fmt: skip
    assert four.fidelity == 0.0 and four.expected == 0.0
    assert stay.fidelity == pytest.approx(1.0) and stay.policy_entropy == 0.0
    assert 0.0 < knight.fidelity
    # the path goes south, then east: two actions, never north or west
    used = set(four.per_state.best_action.values.tolist())
    assert used <= {1, 2} and 0 < four.policy_entropy <= math.log(2) + 1e-12
    assert four.policy_entropy_grassberger >= four.policy_entropy


def test_redundant_actions_add_no_policy_complexity():
    kw = dict(n_states=25, rng=4)
    four = ic.imitation(lambda: GridWorldEnv(5, "4", max_episode_steps=40),
                        gridworld_shortest_path, **kw)  # fmt: skip
    redundant = ic.imitation(lambda: GridWorldEnv(5, "redundant", max_episode_steps=40),
                             gridworld_shortest_path, **kw)  # fmt: skip
    assert redundant.fidelity == four.fidelity
    assert redundant.policy_entropy == pytest.approx(four.policy_entropy)


@settings(max_examples=8)
@given(perm=st.permutations(range(8)))
def test_relabelling_actions_changes_neither_fidelity_nor_complexity(perm):
    moves = np.array(GridWorldEnv(4, "knight").moves)
    # one fixed start and one-step episodes: the sampled states do not depend on the labels
    base = ic.imitation(lambda: GridWorldEnv(4, "knight", start=(1, 1), max_episode_steps=1),
                        gridworld_shortest_path, n_states=3, rng=5)  # fmt: skip
    permuted = ic.imitation(
        lambda: GridWorldEnv(4, [tuple(m) for m in moves[list(perm)]], start=(1, 1),
                             max_episode_steps=1), gridworld_shortest_path, n_states=3, rng=5,
    )  # fmt: skip
    assert permuted.fidelity == pytest.approx(base.fidelity)
    assert permuted.policy_entropy == pytest.approx(base.policy_entropy)


def test_stronger_forces_imitate_energy_pumping_better():
    kw = dict(n_states=20, rng=6)
    quarter = ic.imitation(lambda: make_mountain_car([-0.25, 0.0, 0.25]),
                           mountain_car_energy_pumping, **kw)  # fmt: skip
    standard = ic.imitation(lambda: make_mountain_car([-1.0, 0.0, 1.0]),
                            mountain_car_energy_pumping, **kw)  # fmt: skip
    assert standard.fidelity < 1e-9 < quarter.fidelity
    assert quarter.fidelity_stderr > 0


# --- the references reach their goals ------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_references_solve_their_tasks(seed):
    env = make_mountain_car([-1.0, 0.0, 1.0])
    env.reset(seed=seed)
    steps = 0
    while env.unwrapped.state[0] < 0.5 and steps < 200:
        mountain_car_energy_pumping(env)
        steps += 1
    assert steps < 200

    env = make_acrobot([-1.0, 0.0, 1.0])
    env.reset(seed=seed)
    steps = 0
    while not env.unwrapped._terminal() and steps < 500:
        acrobot_swing_up(env)
        steps += 1
    assert steps < 500

    env = make_cartpole([-10.0, 10.0])
    env.reset(seed=seed)
    for _ in range(500):
        obs = cartpole_linear(env)
        assert abs(obs[2]) < env.unwrapped.theta_threshold_radians and abs(obs[0]) < 2.4

    grid = GridWorldEnv(6, "4", start=(0, 0))
    grid.reset(seed=seed)
    for _ in range(10):
        grid.state = int(np.flatnonzero((grid.positions == gridworld_shortest_path(grid))
                                        .all(axis=1))[0])  # fmt: skip
    assert grid.state == grid.goal_state


# --- bad input -----------------------------------------------------------------------------------
def _grid():
    return GridWorldEnv(3, "4", max_episode_steps=10)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"n_episodes": 0, "rng": 0}, ValueError, "'n_episodes' parameter of random_policy_return"),
        ({"n_episodes": 2.0, "rng": 0}, TypeError, "'n_episodes'"),
        ({"n_episodes": 2, "rng": "x"}, TypeError, "'rng'"),
        ({"n_episodes": 2, "rng": 0, "max_steps": 0}, ValueError, "'max_steps'"),
        ({"n_episodes": 2, "rng": 0, "success": "goal"}, ValueError, "'success' parameter"),
    ],
)
def test_random_policy_return_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        ic.random_policy_return(_grid, **kwargs)


def test_random_policy_return_bad_environment():
    with pytest.raises(TypeError, match="'make_env' parameter of random_policy_return"):
        ic.random_policy_return(_grid(), n_episodes=2, rng=0)
    with pytest.raises(TypeError, match="Discrete action space"):
        ic.random_policy_return(lambda: gym.make("MountainCarContinuous-v0"), n_episodes=2,
                                rng=0)  # fmt: skip


@pytest.mark.parametrize(
    "args, kwargs, error, match",
    [
        ((_grid, "path"), {"n_states": 2, "rng": 0}, TypeError, "'reference' parameter"),
        ((_grid, gridworld_shortest_path), {"n_states": 0, "rng": 0}, ValueError,
         "'n_states' parameter of imitation"),
        ((_grid, gridworld_shortest_path), {"n_states": 5, "rng": 0, "n_transitions": 2},
         ValueError, "'n_transitions'"),
        ((_grid, gridworld_shortest_path), {"n_states": 2, "rng": -3}, ValueError, "'rng'"),
        ((_grid, lambda env: np.zeros(3)), {"n_states": 2, "rng": 0}, ValueError,
         "returned an observation of 3 values"),
        ((_grid, lambda env: "north"), {"n_states": 2, "rng": 0}, TypeError, "not numeric"),
        ((_grid, lambda env: np.array([np.nan, 0.0])), {"n_states": 2, "rng": 0}, ValueError,
         "NaN"),
        ((_grid(), gridworld_shortest_path), {"n_states": 2, "rng": 0}, TypeError,
         "'make_env' parameter of imitation"),
        ((_grid, gridworld_shortest_path), {"n_states": 2, "rng": 0, "scale": [1.0]},
         ValueError, "'scale' parameter of imitation"),
    ],
)  # fmt: skip
def test_imitation_bad_input(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        ic.imitation(*args, **kwargs)


def test_a_reference_of_another_domain_says_so():
    with pytest.raises(TypeError, match="reference of a MountainCarEnv"):
        ic.imitation(_grid, mountain_car_energy_pumping, n_states=2, rng=0)


def test_the_mediated_reference_steps_as_the_world_frame_does():
    """The reference swaps a copy's frame to ``world``: a push then moves as in a world env."""
    import copy

    from domains.mediated import FRAMES, MediatedInteractionEnv
    from domains.references import mediated_scripted_world

    for action in (1, 6, 11):
        kw = dict(action_noise=0.0, scenario="single")
        other = MediatedInteractionEnv(frame="disc_hook_goal", **kw)
        world = MediatedInteractionEnv(frame="world", **kw)
        other.reset(seed=3)
        world.reset(seed=3)
        swapped = copy.deepcopy(other)
        swapped.frame = FRAMES["world"]
        np.testing.assert_array_equal(swapped.step(action)[0], world.step(action)[0])
    obs = mediated_scripted_world(copy.deepcopy(other))
    assert obs.shape == other.observation_space.shape
