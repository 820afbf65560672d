"""domains.classic: force and torque tables on the classic-control envs, and the registry."""

import functools
import hashlib
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest

from domains import classic
from domains.classic import (
    ACTION_SET_FAMILIES,
    action_set_factories,
    action_set_factory,
    make_acrobot,
    make_cartpole,
    make_mountain_car,
    make_mountain_car_continuous,
)
from tests.gym_check import check_gymnasium_contract


def trajectory(env, actions, seed, to_base=lambda a: a):
    """(obs, reward, terminated, truncated) of every step of a fixed sequence; resets at ends."""
    obs, _ = env.reset(seed=seed)
    out = [(obs, None, None, None)]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(to_base(int(a)))
        out.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            out.append((env.reset()[0], None, None, None))
    return out


def assert_identical(ours, theirs):
    assert len(ours) == len(theirs)
    for (o1, *r1), (o2, *r2) in zip(ours, theirs, strict=True):
        assert o1.dtype == o2.dtype and np.array_equal(o1, o2)
        assert r1 == r2


# --- the standard tables are the original environments, bit for bit ---------------------------


@pytest.mark.parametrize(
    ("make", "env_id", "steps"),
    [
        (functools.partial(make_cartpole, (-10.0, 10.0), max_episode_steps=40), "CartPole-v1",
         1500),
        (functools.partial(make_acrobot, (-1.0, 0.0, 1.0), max_episode_steps=60), "Acrobot-v1",
         400),
        (functools.partial(make_mountain_car, (-1.0, 0.0, 1.0), max_episode_steps=150),
         "MountainCar-v0", 1500),
    ],
)  # fmt: skip
def test_the_standard_table_reproduces_the_original_env(make, env_id, steps):
    env = make()
    actions = np.random.default_rng(7).integers(env.action_space.n, size=steps)
    ours = trajectory(env, actions, seed=123)
    limit = env.spec.max_episode_steps
    theirs = trajectory(gym.make(env_id, max_episode_steps=limit), actions, seed=123)
    assert_identical(ours, theirs)
    assert sum(1 for o in ours if o[1] is None) > 3  # several episodes, resets included


def test_the_standard_continuous_table_reproduces_mountain_car_continuous():
    forces = (-1.0, 0.0, 1.0)
    actions = np.random.default_rng(3).integers(3, size=1200)
    to_base = lambda a: np.array([forces[a]], dtype=np.float32)  # noqa: E731
    for reward in ("original", "time"):
        env = make_mountain_car_continuous(forces, reward=reward, max_episode_steps=300)
        ours = trajectory(env, actions, seed=5)
        base = gym.make("MountainCarContinuous-v0", max_episode_steps=300)
        theirs = trajectory(base, actions, seed=5, to_base=to_base)
        if reward == "original":
            assert_identical(ours, theirs)
        else:  # the same states; -1 per step instead of the energy cost and the goal's +100
            assert_identical(
                [(o, None if r is None else -1.0, te, tr) for o, r, te, tr in ours],
                [(o, None if r is None else -1.0, te, tr) for o, r, te, tr in theirs],
            )
            assert {r for _, r, _, _ in ours if r is not None} == {-1.0}


# --- other tables apply the force or torque they say --------------------------------------------


def _cartpole_after_one_step_from_rest(force):
    """CartPole's equations (Florian 2007, Euler step) from the upright state at rest."""
    mc, mp, l, g, tau = 1.0, 0.1, 0.5, 9.8, 0.02
    temp = force / (mc + mp)
    thetaacc = (g * 0.0 - temp) / (l * (4.0 / 3.0 - mp / (mc + mp)))
    xacc = temp - mp * l * thetaacc / (mc + mp)
    return np.array([0.0, tau * xacc, 0.0, tau * thetaacc], dtype=np.float32)


@pytest.mark.parametrize("force", [-7.5, 0.0, 3.0, 25.0])
def test_cartpole_applies_any_signed_force(force):
    env = make_cartpole([10.0, force])
    env.reset(seed=0, options={"low": 0.0, "high": 0.0})
    obs = env.step(1)[0]
    np.testing.assert_allclose(obs, _cartpole_after_one_step_from_rest(force), atol=1e-7)
    assert env.unwrapped.force_mag == 10.0  # restored after the step


def test_acrobot_applies_the_torque_and_mirrors_its_sign():
    env, rest = make_acrobot([0.0, 0.7, -0.7]), {"low": 0.0, "high": 0.0}
    start = env.reset(seed=0, options=rest)[0]
    np.testing.assert_allclose(env.step(0)[0], start, atol=1e-12)  # no torque: it stays at rest
    env.reset(seed=0, options=rest)
    plus = env.step(1)[0]
    env.reset(seed=0, options=rest)
    minus = env.step(2)[0]
    mirror = np.array([1, -1, 1, -1, -1, -1], dtype=np.float32)
    np.testing.assert_allclose(minus, mirror * plus, atol=1e-7)
    assert plus[5] > 0  # a positive torque speeds up the second joint
    assert "AVAIL_TORQUE" not in vars(env.unwrapped)  # the class's table is uncovered again


def test_acrobot_torque_noise_is_its_own():
    env = make_acrobot([0.0], torque_noise_max=0.5)
    assert env.unwrapped.torque_noise_max == 0.5
    rest = {"low": 0.0, "high": 0.0}
    env.reset(seed=1, options=rest)
    assert not np.array_equal(env.step(0)[0], env.reset(seed=1, options=rest)[0])
    again = make_acrobot([0.0], torque_noise_max=0.5)
    again.reset(seed=1, options=rest)
    env.reset(seed=1, options=rest)
    assert np.array_equal(env.step(0)[0], again.step(0)[0])


@pytest.mark.parametrize("force", [-2.0, 0.25, 1.0])
def test_mountain_car_forces_are_in_units_of_its_force(force):
    env = make_mountain_car([force])
    env.reset(seed=4)
    x, v = env.unwrapped.state
    expected = v + force * 0.001 - 0.0025 * math.cos(3 * x)
    env.step(0)
    assert env.unwrapped.state[1] == pytest.approx(expected, abs=1e-15)
    assert env.unwrapped.force == 0.001


# --- the registry -----------------------------------------------------------------------------


def test_every_domain_proposes_at_least_six_action_sets_including_the_standard():
    assert set(ACTION_SET_FAMILIES) == set(classic.FACTORIES)
    for family in ACTION_SET_FAMILIES.values():
        assert len(family) >= 6 and "standard" in family
    assert sum(len(f) for f in ACTION_SET_FAMILIES.values()) >= 30


@pytest.mark.parametrize(
    ("domain", "name"),
    [(d, n) for d, family in ACTION_SET_FAMILIES.items() for n in family],
)
def test_every_registered_action_set_builds_a_valid_env(domain, name):
    factory = action_set_factory(domain, name)
    factory = pickle.loads(pickle.dumps(factory))  # factories cross processes
    env = factory()
    kwargs = ACTION_SET_FAMILIES[domain][name]
    table = kwargs.get("forces", kwargs.get("torques"))
    assert env.name == name and env.action_space.n == len(table)
    meanings = [env.action_meaning(i) for i in range(len(table))]
    assert [float(np.ravel(m)[0]) for m in meanings] == list(table)
    assert env.noise == kwargs.get("noise", 0.0)
    check_gymnasium_contract(env)


def test_action_set_factories_keep_the_order_asked_for():
    factories = action_set_factories("cartpole", ["noisy", "standard"])
    assert list(factories) == ["noisy", "standard"]
    assert list(action_set_factories("acrobot")) == list(ACTION_SET_FAMILIES["acrobot"])


# --- determinism and pickling -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("domain", "name"),
    [("cartpole", "noisy"), ("acrobot", "torque_noise"), ("mountain_car", "noisy"),
     ("mountain_car_continuous", "gaussian_noise")],
)  # fmt: skip
def test_same_seed_same_trajectory_also_after_pickling(domain, name):
    make = action_set_factory(domain, name)
    actions = np.random.default_rng(0).integers(make().action_space.n, size=300)
    first = trajectory(make(), actions, seed=8)
    assert_identical(first, trajectory(make(), actions, seed=8))
    assert_identical(first, trajectory(cloudpickle.loads(cloudpickle.dumps(make))(), actions, 8))
    # Mid-episode: a pickled copy continues exactly as the original does.
    env = make()
    env.reset(seed=8)
    for a in actions[:5]:
        env.step(int(a))
    copy = pickle.loads(pickle.dumps(env))
    for a in actions[5:200]:
        x, y = env.step(int(a)), copy.step(int(a))
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4]
        if x[2] or x[3]:
            assert np.array_equal(env.reset()[0], copy.reset()[0])


def _fingerprint(domain, name, seed=8, steps=300):
    """A digest of a noisy trajectory, to compare across processes."""
    make = action_set_factory(domain, name)
    actions = np.random.default_rng(0).integers(make().action_space.n, size=steps)
    obs = [o for o, *_ in trajectory(make(), actions, seed=seed)]
    return hashlib.sha256(np.concatenate(obs).tobytes()).hexdigest()


def test_the_core_does_not_import_the_domains_and_a_fresh_process_gives_the_same_trajectory():
    code = (
        "import sys, infocontrol; print('domains.classic' in sys.modules); "
        "from tests.test_classic_domains import _fingerprint; "
        "print(_fingerprint('cartpole', 'noisy'), _fingerprint('mountain_car_continuous', "
        "'gaussian_noise'))"
    )
    root = str(Path(__file__).resolve().parents[1])
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root,
        env={**os.environ, "PYTHONPATH": root, "PYTHONHASHSEED": "random"},
    )  # fmt: skip
    imported, *digests = out.stdout.split()
    assert imported == "False"
    here = [_fingerprint("cartpole", "noisy"), _fingerprint("mountain_car_continuous",
                                                             "gaussian_noise")]  # fmt: skip
    assert digests == here


# --- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: make_cartpole([]), ValueError, "'forces' parameter of make_cartpole"),
        (lambda: make_cartpole(10.0), TypeError, "'forces' parameter of make_cartpole"),
        (lambda: make_cartpole([1.0, "x"]), TypeError, r"forces\[1\]"),
        (lambda: make_cartpole([np.inf]), ValueError, r"finite.*forces\[0\]"),
        (lambda: make_cartpole([1.0], noise=-0.1), ValueError,
         "'noise' parameter of make_cartpole"),
        (lambda: make_cartpole([1.0], max_episode_steps=0), ValueError,
         "'max_episode_steps' parameter of make_cartpole"),
        (lambda: make_acrobot([True]), TypeError, "'torques' parameter of make_acrobot"),
        (lambda: make_acrobot([1.0], torque_noise_max=-1), ValueError,
         "'torque_noise_max' parameter of make_acrobot"),
        (lambda: make_mountain_car([]), ValueError, "'forces' parameter of make_mountain_car"),
        (lambda: make_mountain_car_continuous([0.0, 2.0]), ValueError,
         r"'forces' parameter of make_mountain_car_continuous.*in \[-1.0, 1.0\].*forces\[1\]"),
        (lambda: make_mountain_car_continuous([0.0], reward="energy"), ValueError,
         "'reward' parameter of make_mountain_car_continuous"),
        (lambda: action_set_factory("pendulum", "standard"), ValueError,
         "'domain' parameter of action_set_factory must be one of 'cartpole'"),
        (lambda: action_set_factory("cartpole", "huge"), ValueError,
         "'name' parameter of action_set_factory must be one of 'standard'"),
        (lambda: action_set_factories("acrobot", ["standard", "nope"]), ValueError, "'name'"),
        (lambda: classic.ParameterActionSet(gym.make("CartPole-v1"), [1.0], attribute="force",
                                            base_action=1), ValueError, "'attribute' parameter"),
        (lambda: classic.ParameterActionSet(gym.make("CartPole-v1"), [1.0],
                                            attribute="force_mag", base_action=2), ValueError,
         "'base_action' parameter"),
        (lambda: classic.ParameterActionSet(gym.make("CartPole-v1"), [1.0],
                                            attribute="force_mag", base_action=1, encode=3),
         TypeError, "'encode' parameter"),
        (lambda: classic.ParameterActionSet(gym.make("CartPole-v1"), [1.0],
                                            attribute="force_mag", base_action=1,
                                            settings={"mass": 2.0}), ValueError,
         "'settings' parameter"),
    ],
)  # fmt: skip
def test_bad_input_names_the_parameter(call, error, match):
    with pytest.raises(error, match=match):
        call()
