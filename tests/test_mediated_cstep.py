"""The compiled push and turn step of the mediated environment (domains/mediated/_cstep.py):
CPython's hypot, bit for bit; the probe that guards it; learning runs identical with and
without it, also with episodes longer than its log and with copies taken mid-episode."""

import copy
import math
import pickle

import numpy as np
import pytest
from numba import cfunc, njit

from domains.mediated import MediatedInteractionEnv, _cstep
from domains.mediated import env as env_module
from domains.mediated.physics import _compiled_table
from infocontrol import _lean
from infocontrol._kernels.lean import _noop_step
from infocontrol.learning import RBF, QLambda, run_learning

needs_compiled = pytest.mark.skipif(
    _compiled_table() is None, reason="the compiled physics is not available on this platform"
)


@njit
def _hypot_many(x, y, out):
    for i in range(x.size):
        out[i] = _cstep.hypot(x[i], y[i])


def test_hypot_is_cpythons_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(size=20_000) * s for s in (1e-3, 1.0, 5.0, 1e200, 1e-200)])
    y = x * rng.choice([1e-9, 0.3, 1.0, 7.0], size=x.size) + rng.normal(size=x.size) * 1e-3
    special = [0.0, -0.0, 5e-324, 1e-310, 1e308, math.inf, -math.inf, math.nan, 3.0]
    x = np.concatenate([x, np.repeat(special, len(special))])
    y = np.concatenate([y, np.tile(special, len(special))])
    out = np.empty_like(x)
    _hypot_many(x, y, out)
    expected = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    assert out.view(np.int64).tolist() == expected.view(np.int64).tolist()


@needs_compiled
def test_the_probe_accepts_the_compiled_step():
    assert env_module._compiled_step() == _cstep.step.address
    assert env_module._probe_step(_cstep.step.address)


@cfunc(_cstep._SIGNATURE)
def _wrong_step(a, ftab, itab, obs):
    return 0  # claims a step it never made


@needs_compiled
def test_the_probe_rejects_a_step_that_differs():
    assert not env_module._probe_step(_wrong_step.address)


def _learn(world, frame, compiled, **kwargs):
    env = MediatedInteractionEnv(frame=frame, scenario="mixed", world=world, **kwargs)
    env.compiled_step = compiled
    n = env.observation_space.shape[0]
    rep = RBF(env.observation_space.low, env.observation_space.high, n_centers=30,
              categorical=list(range(6, 11)), rng=1)  # fmt: skip
    agent = QLambda(rep, 17, lam=0.9, gamma=0.95, epsilon=0.1, step_size="boyan", rng=1)
    ds = run_learning(env, agent, total_steps=6000, n_checkpoints=2, eval_episodes=5, rng=4,
                      progress=False)  # fmt: skip
    assert n in (11, 12)
    return ds.drop_attrs(), agent._fbuf.tobytes(), agent._ibuf.tobytes()


@needs_compiled
@pytest.mark.parametrize(
    ("world", "frame", "kwargs"),
    [
        ("v2", "disc_hook_fixpoint", {}),  # turns about the hook end
        ("v1", "centroid_fixpoint", {"include_goal_distance": True}),  # the disc's own angle
        ("v2", "fixpoint_fixpoint", {"max_steps": 300}),  # episodes longer than the log
    ],
)
def test_learning_is_identical_with_and_without_the_compiled_step(world, frame, kwargs):
    with_step = _learn(world, frame, True, **kwargs)
    without = _learn(world, frame, False, **kwargs)
    assert with_step[0].identical(without[0])
    assert with_step[1:] == without[1:]  # the learner's whole state


@needs_compiled
def test_a_copy_after_compiled_steps_continues_bit_for_bit():
    # The steps made in the kernel enter the physics history, which a copy replays.
    env = MediatedInteractionEnv(frame="goal_hook_fixpoint", scenario="mediated", world="v2")
    env.reset(seed=3)
    out = np.empty(11)
    made = 0
    for a in (14, 15, 16, 5, 9, 13, 15, 2, 3, 11):
        ftab, itab = env.noop_table()
        if _noop_step(a, ftab, itab, out) == 2:
            made += 1
        env.noop_commit()
    assert made >= 5
    clones = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    for clone in clones:
        assert clone._state == env._state
        assert clone.physics.read() == env.physics.read()
    out, other = np.empty(11), np.empty(11)
    for action in (13, 14, 15, 16, 4, 8):
        expected = env.step_into(action, out)
        for clone in clones:
            assert clone.step_into(action, other) == expected
            assert other.tobytes() == out.tobytes()
            assert clone._state == env._state


def test_the_table_offers_the_compiled_step_only_where_it_runs():
    slow = MediatedInteractionEnv(fast_physics=False)
    off = MediatedInteractionEnv()
    off.compiled_step = False
    on = MediatedInteractionEnv()
    for env in (slow, off, on):
        env.reset(seed=0)
    assert slow.noop_table()[1][_lean.I_STEP_FN] == 0
    assert off.noop_table()[1][_lean.I_STEP_FN] == 0
    expected = 0 if _compiled_table() is None else _cstep.step.address
    assert on.noop_table()[1][_lean.I_STEP_FN] == expected
