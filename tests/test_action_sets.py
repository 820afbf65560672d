"""DiscreteActionSet: the table, the actuation noise, Gymnasium's contract, pickling, bad input."""

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest

import infocontrol as ic
from tests.gym_check import check_gymnasium_contract


def cartpole(actions=(1, 0, 1), **kw):
    return ic.DiscreteActionSet(gym.make("CartPole-v1"), actions, **kw)


def mountain_car(actions=(-1.0, 0.5, 1.0), **kw):
    return ic.DiscreteActionSet(gym.make("MountainCarContinuous-v0"), actions, **kw)


def rollout(env, actions, seed):
    """Observations, rewards and executed actions of a fixed action sequence (resets at ends)."""
    obs, _ = env.reset(seed=seed)
    out, executed = [obs], []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append(np.append(obs, reward))
        executed.append(info["executed_action"])
        if terminated or truncated:
            out.append(env.reset()[0])
    return out, executed


def same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


# --- the table --------------------------------------------------------------------------------


def test_discrete_base_index_i_executes_actions_i():
    table = (1, 0, 0, 1)
    env, base = cartpole(table), gym.make("CartPole-v1")
    assert env.action_space == gym.spaces.Discrete(4) and env.n_actions == 4
    choices = np.random.default_rng(0).integers(4, size=300)
    ours, executed = rollout(env, choices, seed=5)
    theirs, _ = rollout(ic.DiscreteActionSet(base, [0, 1]), [table[i] for i in choices], seed=5)
    assert same(ours, theirs)
    assert executed == choices.tolist()  # no noise: the chosen action is executed


def test_box_base_index_i_executes_actions_i():
    env = mountain_car()
    base = gym.make("MountainCarContinuous-v0")
    obs, _ = env.reset(seed=2)
    ref, _ = base.reset(seed=2)
    for i in [0, 2, 1, 2, 2, 0, 1] * 20:
        obs, r, *_, info = env.step(i)
        vec = np.array([(-1.0, 0.5, 1.0)[i]], dtype=np.float32)
        ref, rr, *_ = base.step(vec)
        assert np.array_equal(obs, ref) and r == rr
        np.testing.assert_array_equal(info["base_action"], vec)


def test_box_entries_take_scalars_or_vectors_and_the_space_dtype():
    env = mountain_car([0.25, [-0.5], np.array([1.0])])
    assert [a.dtype for a in env.actions] == [np.float32] * 3
    np.testing.assert_array_equal(env.action_meaning(1), [-0.5])
    env.action_meaning(1)[0] = 9.0  # a copy: the table stays as it is
    np.testing.assert_array_equal(env.action_meaning(1), [-0.5])
    assert env.name == "[0.25, -0.5, 1.0]"
    assert cartpole(name="push").name == "push" and cartpole().name == "[1, 0, 1]"
    assert cartpole().action_meaning(0) == 1


def test_a_discrete_base_with_an_offset_takes_its_own_actions():
    class Offset(gym.Env):
        action_space = gym.spaces.Discrete(3, start=-1)
        observation_space = gym.spaces.Box(-1.0, 1.0, shape=(1,))

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(1, dtype=np.float32), {}

        def step(self, action):
            return np.full(1, action, dtype=np.float32), 0.0, False, False, {}

    env = ic.DiscreteActionSet(Offset(), [1, -1])
    env.reset(seed=0)
    assert env.step(1)[0][0] == -1.0 and env.step(0)[0][0] == 1.0
    with pytest.raises(ValueError, match=r"ints in \[-1, 2\); actions\[0\] is 2"):
        ic.DiscreteActionSet(Offset(), [2])


def test_the_spec_records_the_action_set():
    env = mountain_car(noise=0.1)
    wrapper = env.spec.additional_wrappers[-1]
    assert wrapper.name == "DiscreteActionSet"
    assert wrapper.kwargs["actions"] == (-1.0, 0.5, 1.0) and wrapper.kwargs["noise"] == 0.1


@pytest.mark.parametrize(
    "make", [cartpole, mountain_car, lambda: mountain_car(noise=0.3, box_noise_std=0.2)]
)
def test_passes_gymnasiums_checker(make):
    check_gymnasium_contract(make())


def test_random_walk_drives_it():
    tr = ic.random_walk(cartpole(noise=0.2), 300, rng=0)
    assert tr.n_actions == 3 and set(tr.actions.tolist()) == {0, 1, 2}


# --- actuation noise --------------------------------------------------------------------------


def test_noise_executes_a_uniform_action_of_the_set_with_the_given_probability():
    n = 20_000
    env = cartpole((0, 1, 1, 0, 1), noise=0.3)
    env.reset(seed=0)
    executed = []
    for _ in range(n):
        terminated, truncated, info = env.step(0)[2:]
        executed.append(info["executed_action"])
        if terminated or truncated:
            env.reset()
    executed = np.asarray(executed)
    # Replaced w.p. 0.3 by a uniform index, which is 0 w.p. 1/5: not 0 w.p. 0.3 * 4/5 = 0.24.
    assert np.mean(executed != 0) == pytest.approx(0.24, abs=0.012)
    counts = np.bincount(executed[executed != 0], minlength=5)[1:]
    assert np.all(np.abs(counts / counts.sum() - 0.25) < 0.02)


def test_full_noise_makes_the_choice_irrelevant():
    a, b = cartpole(noise=1.0), cartpole(noise=1.0)
    ours, ex_a = rollout(a, np.zeros(200, int), seed=4)
    theirs, ex_b = rollout(b, np.full(200, 2), seed=4)
    assert same(ours, theirs) and ex_a == ex_b


def test_noise_leaves_the_environments_own_draws_alone():
    # The episodes' initial states come from the base env's np_random: the same with or without
    # noise (common random numbers), as the noise has its own stream.
    def starts(noise):
        env = cartpole(noise=noise)
        firsts = [env.reset(seed=9)[0]]
        while len(firsts) < 6:
            terminated, truncated = env.step(0)[2:4]
            if terminated or truncated:
                firsts.append(env.reset()[0])
        return firsts

    assert same(starts(0.0), starts(0.5))


def test_box_noise_is_gaussian_and_clipped():
    env = mountain_car([0.0, 1.0], box_noise_std=0.2)
    env.reset(seed=1)
    zero = np.array([env.step(0)[4]["base_action"][0] for _ in range(3000)])
    assert zero.mean() == pytest.approx(0.0, abs=0.02)
    assert zero.std() == pytest.approx(0.2, rel=0.05)
    one = np.array([env.step(1)[4]["base_action"][0] for _ in range(500)])
    assert one.max() == 1.0 and one.min() < 0.9  # clipped to the Box


# --- determinism and pickling -----------------------------------------------------------------


@pytest.mark.parametrize("make", [lambda: cartpole(noise=0.4), lambda: mountain_car(noise=0.4,
                                  box_noise_std=0.3)])  # fmt: skip
def test_same_seed_same_trajectory_and_another_seed_another(make):
    choices = np.random.default_rng(1).integers(3, size=400)
    first, ex1 = rollout(make(), choices, seed=11)
    again, ex2 = rollout(make(), choices, seed=11)
    other, ex3 = rollout(make(), choices, seed=12)
    assert same(first, again) and ex1 == ex2
    assert ex1 != ex3


@pytest.mark.parametrize("dumps,loads", [(pickle.dumps, pickle.loads),
                                         (cloudpickle.dumps, cloudpickle.loads)])  # fmt: skip
def test_a_pickled_copy_continues_the_same_trajectory(dumps, loads):
    env = mountain_car(noise=0.5, box_noise_std=0.1)
    env.reset(seed=3)
    for i in (0, 1, 2, 1):
        env.step(i)
    copy = loads(dumps(env))
    for i in [2, 0, 1] * 30:
        a, b = env.step(i), copy.step(i)
        assert np.array_equal(a[0], b[0]) and a[1] == b[1]
        assert a[4]["executed_action"] == b[4]["executed_action"]


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: cartpole([]), ValueError, "'actions' parameter of DiscreteActionSet must be a "
                                           "non-empty"),
        (lambda: cartpole(3), TypeError, "'actions' parameter"),
        (lambda: cartpole("01"), TypeError, "'actions' parameter"),
        (lambda: cartpole([0, 2]), ValueError, r"actions\[1\] is 2"),
        (lambda: cartpole([0, 1.0]), TypeError, r"actions\[1\] is 1.0"),
        (lambda: cartpole([True]), TypeError, r"actions\[0\]"),
        (lambda: mountain_car([0.0, 1.5]), ValueError, r"within the bounds.*actions\[1\]"),
        (lambda: mountain_car([np.nan]), ValueError, r"finite.*actions\[0\]"),
        (lambda: mountain_car([[0.0, 0.0]]), ValueError, r"shape \(1,\).*actions\[0\]"),
        (lambda: mountain_car(["left"]), TypeError, r"actions\[0\]"),
        (lambda: cartpole(noise=1.5), ValueError, "'noise' parameter of DiscreteActionSet"),
        (lambda: cartpole(noise="a"), TypeError, "'noise' parameter"),
        (lambda: mountain_car(box_noise_std=-1.0), ValueError, "'box_noise_std' parameter"),
        (lambda: cartpole(box_noise_std=0.1), ValueError, "'box_noise_std'.*not a Box"),
        (lambda: cartpole(name=3), TypeError, "'name' parameter"),
        (
            lambda: ic.DiscreteActionSet(_MultiDiscreteEnv(), [0]),
            TypeError,
            "'env' parameter of DiscreteActionSet must have a Discrete or Box",
        ),
    ],
)  # fmt: skip
def test_bad_input_names_the_parameter(make, error, match):
    with pytest.raises(error, match=match):
        make()


class _MultiDiscreteEnv(gym.Env):
    action_space = gym.spaces.MultiDiscrete([2, 2])
    observation_space = gym.spaces.Box(-1.0, 1.0, shape=(1,))


@pytest.mark.parametrize("action", [3, -1, 1.0, True, "0"])
def test_an_action_outside_the_set_is_rejected(action):
    env = cartpole()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"must be an int in \[0, 3\)"):
        env.step(action)
    with pytest.raises(ValueError, match=r"must be an int in \[0, 3\)"):
        env.action_meaning(action)
