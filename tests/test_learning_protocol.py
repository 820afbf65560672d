"""run_learning: checkpoints, evaluation that leaves the learner alone, the Dataset, bad input."""

import json

import gymnasium as gym
import numpy as np
import pytest
import xarray as xr

from infocontrol.learning import FixedSparse, QLambda, run_learning
from infocontrol.learning.protocol import _evaluate
from tests.naive_learning import ChainEnv

N_STATES = 5


def make_agent(seed=0, n_actions=2):
    rep = FixedSparse([0.0], [N_STATES - 1.0], categorical=[0])
    return QLambda(rep, n_actions, lam=0.8, gamma=0.9, epsilon=0.3, step_size=0.2, rng=seed)


class RecordingChain(ChainEnv):
    """Notes the learner's step count whenever an evaluation starts (a seeded reset)."""

    def __init__(self, agent, log):
        super().__init__(n_states=N_STATES, max_steps=10)
        self.agent, self.log = agent, log

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.log.append((id(self), self.agent.n_steps_))
        return super().reset(seed=seed, options=options)


def test_checkpoints_are_at_step_zero_and_every_total_over_n_steps():
    agent, log = make_agent(), []
    ds = run_learning(lambda: RecordingChain(agent, log), agent, total_steps=1000,
                      n_checkpoints=4, eval_episodes=3, rng=0, progress=False)  # fmt: skip
    assert ds["step"].values.tolist() == [0, 250, 500, 750, 1000]
    assert ds.sizes["checkpoint"] == 5
    learn_env_id = log[0][0]  # the learning env is reset with a seed once, before step 0
    eval_log = [steps for env_id, steps in log if env_id != learn_env_id]
    assert eval_log == [0, 250, 500, 750, 1000]
    assert agent.n_steps_ == 1000
    assert int(ds["episode_end_step"][-1]) <= 1000
    assert int(ds["episode_length"].sum()) == int(ds["episode_end_step"][-1])


def test_uneven_division_rounds_checkpoints():
    ds = run_learning(ChainEnv, make_agent(), total_steps=100,
                      n_checkpoints=3, eval_episodes=1, rng=0, progress=False)  # fmt: skip
    assert ds["step"].values.tolist() == [0, 33, 67, 100]


def test_evaluation_does_not_change_the_learner():
    # Same seeds, very different amounts of evaluation: identical learning.
    runs = []
    for eval_episodes in (1, 7):
        agent = make_agent(seed=4)
        ds = run_learning(lambda: ChainEnv(N_STATES, max_steps=10), agent, total_steps=2000,
                          n_checkpoints=10, eval_episodes=eval_episodes, rng=5,
                          progress=False)  # fmt: skip
        runs.append((agent, ds))
    (a1, d1), (a2, d2) = runs
    np.testing.assert_array_equal(a1.weights_, a2.weights_)
    np.testing.assert_array_equal(d1["episode_return"], d2["episode_return"])
    np.testing.assert_array_equal(d1["episode_length"], d2["episode_length"])

    # And directly: an evaluation in the middle of an episode leaves every bit of state alone.
    agent = make_agent(seed=1)
    env = ChainEnv(N_STATES)
    obs, _ = env.reset(seed=0)
    a = agent.reset(obs)
    for _ in range(37):
        obs, r, te, tr, _ = env.step(a)
        a = agent.update(obs, r, te, tr)
        if a == -1:
            a = agent.reset(env.reset()[0])
    # Everything but the per-call scratch (features of s', Q(s', .)) must stay as it was.
    kept = ("_theta", "_trace", "_tlist", "_istate", "_fstate", "_uniforms", "_upos",
            "_cur_idx", "_cur_val")  # fmt: skip
    before = {k: getattr(agent, k).copy() for k in kept}
    rng_state = agent._rng.bit_generator.state
    _evaluate(agent, ChainEnv(N_STATES), 5, np.random.SeedSequence(3), None)
    _evaluate(agent, ChainEnv(N_STATES), 5, np.random.SeedSequence(4), 2)
    for key, value in before.items():
        np.testing.assert_array_equal(getattr(agent, key), value, err_msg=key)
    assert agent._rng.bit_generator.state == rng_state


def test_learning_shows_in_the_checkpoints_and_the_dataset_is_complete(tmp_path):
    env = ChainEnv(N_STATES, max_steps=10)
    ds = run_learning(env, make_agent(2), total_steps=3000, n_checkpoints=5, eval_episodes=20,
                      rng=1, progress=True)  # fmt: skip
    # The learned greedy policy walks right from anywhere: success, return 1, <= 5 steps.
    assert float(ds["success_rate"][-1]) == 1.0
    assert float(ds["mean_return"][-1]) == 1.0
    assert float(ds["std_return"][-1]) == 0.0
    assert float(ds["std_return"][0]) >= 0.0
    assert float(ds["mean_episode_length"][-1]) <= N_STATES
    assert set(ds.dims) == {"checkpoint", "episode"}
    for name in ("mean_return", "std_return", "success_rate", "mean_episode_length"):
        assert ds[name].dims == ("checkpoint",)
    for name in ("episode_return", "episode_length", "episode_end_step", "episode_terminated"):
        assert ds[name].dims == ("episode",)
    for var in ds.data_vars.values():
        assert var.attrs["units"] and var.attrs["long_name"]
    config = json.loads(ds.attrs["config"])
    assert config["agent"]["lam"] == 0.8
    assert config["agent"]["representation"]["representation"] == "FixedSparse"
    assert config["total_steps"] == 3000 and config["eval_env_source"] == "deepcopy"
    assert env.n_resets == ds.sizes["episode"] + 1  # evaluation ran on the copy, not on env
    path = tmp_path / "curve.nc"
    ds.to_netcdf(path)
    xr.testing.assert_identical(xr.load_dataset(path), ds)


def test_same_rng_same_dataset():
    dsets = [
        run_learning(lambda: ChainEnv(N_STATES, slip=0.1), make_agent(9), total_steps=500,
                     n_checkpoints=2, eval_episodes=4, rng=3, progress=False)
        for _ in range(2)
    ]  # fmt: skip
    xr.testing.assert_identical(*dsets)


def test_eval_episode_cap():
    agent = make_agent()
    agent.weights_[0] = 1.0  # greedy policy: always left, never reaches the goal
    ds = run_learning(lambda: ChainEnv(N_STATES, max_steps=10_000), agent, total_steps=10,
                      n_checkpoints=1, eval_episodes=2, rng=0, progress=False,
                      eval_max_episode_steps=25)  # fmt: skip
    assert float(ds["mean_episode_length"][0]) == 25
    assert float(ds["success_rate"][0]) == 0.0


def test_bad_input():
    agent = make_agent()
    kw = dict(total_steps=10, n_checkpoints=2, eval_episodes=1, rng=0, progress=False)
    with pytest.raises(TypeError, match="Discrete action space"):
        run_learning(gym.make("MountainCarContinuous-v0"), make_agent(), **kw)
    with pytest.raises(ValueError, match="n_actions=2"):
        run_learning(gym.make("MountainCar-v0"), agent, **kw)
    with pytest.raises(ValueError, match="observations have shape \\(2,\\)"):
        run_learning(gym.make("MountainCar-v0"), make_agent(n_actions=3), **kw)
    with pytest.raises(TypeError, match="'agent' parameter of run_learning"):
        run_learning(ChainEnv(), "agent", **kw)
    with pytest.raises(TypeError, match="'env' parameter of run_learning"):
        run_learning(42, agent, **kw)
    with pytest.raises(ValueError, match="'n_checkpoints' parameter of run_learning"):
        run_learning(ChainEnv(), agent, **{**kw, "n_checkpoints": 11})
    with pytest.raises(ValueError, match="'total_steps'"):
        run_learning(ChainEnv(), agent, **{**kw, "total_steps": 0})
    with pytest.raises(ValueError, match="'eval_episodes'"):
        run_learning(ChainEnv(), agent, **{**kw, "eval_episodes": 0})


class NanRewardChain(ChainEnv):
    def step(self, action):
        obs, _, term, trunc, info = super().step(action)
        return obs, float("nan"), term, trunc, info


def test_a_nan_reward_from_the_environment_is_reported():
    with pytest.raises(ValueError, match="reward.*finite"):
        run_learning(NanRewardChain(), make_agent(), total_steps=10, n_checkpoints=1,
                     eval_episodes=1, rng=0, progress=False)  # fmt: skip


class _StepOnly:
    """Hides ``step_into``: run_learning and random_walk must take Gymnasium's ``step``."""

    step_into = None


def _mediated_agent(env, seed):
    from infocontrol.learning import RBF

    rep = RBF(env.observation_space.low, env.observation_space.high, n_centers=30,
              categorical=list(range(6, 11)), rng=seed)  # fmt: skip
    return QLambda(rep, 17, lam=0.9, gamma=0.95, epsilon=0.1, step_size="boyan", rng=seed)


class _NoNoops:
    """Hides the no-op table: run_learning must make every step through ``step_into``."""

    noop_table = None


@pytest.mark.parametrize(
    ("source", "world", "eval_cut"), [("env", "v1", None), ("factory", "v1", 7), ("env", "v2", 30)]
)
def test_lean_paths_give_the_datasets_of_the_step_path(source, world, eval_cut):
    # Three paths, one transition: no-op steps inside the kernel (the default for this env),
    # every step through step_into, every step through Gymnasium's step.
    from domains.mediated import MediatedInteractionEnv

    class NoNoopsEnv(_NoNoops, MediatedInteractionEnv):
        pass

    class StepOnlyEnv(_StepOnly, MediatedInteractionEnv):
        pass

    out = []
    for cls in (MediatedInteractionEnv, NoNoopsEnv, StepOnlyEnv):
        def make(cls=cls):
            return cls(frame="disc_hook_goal", scenario="mixed", world=world)

        env = make() if source == "env" else make
        agent = _mediated_agent(make(), seed=2)
        out.append(run_learning(env, agent, total_steps=3000, n_checkpoints=3,
                                eval_episodes=4, rng=5, progress=False,
                                eval_max_episode_steps=eval_cut))  # fmt: skip
        out[-1].attrs.pop("config")  # holds the env's class name
    assert out[0].identical(out[1])
    assert out[0].identical(out[2])
    assert len(out[0]["episode"]) > 10  # several episodes ended, by success and by time


def test_evaluation_tie_blocks_ending_inside_no_op_runs(monkeypatch):
    # A block of tie-breaks used up in the middle of a run of no-op steps: evaluation goes on
    # from the no-op observation (a block of 7 steps puts many ends there).
    from domains.mediated import MediatedInteractionEnv
    from infocontrol.learning import protocol

    class NoNoopsEnv(_NoNoops, MediatedInteractionEnv):
        pass

    from infocontrol.learning import FixedSparse

    monkeypatch.setattr(protocol, "_TIE_BLOCK", 7)
    out = []
    for cls in (MediatedInteractionEnv, NoNoopsEnv):
        env = cls(frame="disc_hook_fixpoint", scenario="mixed", world="v2")
        rep = FixedSparse(env.observation_space.low, env.observation_space.high, bins=20,
                          categorical=list(range(6, 11)))  # fmt: skip
        agent = QLambda(rep, 17, lam=0.9, gamma=0.95, epsilon=0.1, step_size="boyan",
                        traces="capped", rng=0)  # fmt: skip
        ds = run_learning(env, agent, total_steps=20_000, n_checkpoints=1, eval_episodes=20,
                          rng=0, progress=False)  # fmt: skip
        out.append(ds.drop_attrs())
    assert out[0].identical(out[1])


def test_the_kernel_makes_the_no_op_steps_of_a_long_run():
    # 200,000 learning steps: learner refills (every ~1365 steps) and environment refills
    # (every ~1024 numbers) fall inside runs of no-op steps many times.
    from domains.mediated import MediatedInteractionEnv

    class NoNoopsEnv(_NoNoops, MediatedInteractionEnv):
        pass

    out = []
    for cls in (MediatedInteractionEnv, NoNoopsEnv):
        env = cls(frame="world", scenario="mediated", world="v1")
        agent = _mediated_agent(env, seed=3)
        ds = run_learning(env, agent, total_steps=200_000, n_checkpoints=2, eval_episodes=2,
                          rng=6, progress=False)  # fmt: skip
        out.append((ds.drop_attrs(), agent._fbuf.tobytes(), agent._ibuf.tobytes()))
    assert out[0][0].identical(out[1][0])
    assert out[0][1:] == out[1][1:]  # the learner's whole state, weights to random cursor


def test_evaluation_tie_breaks_in_blocks_are_the_per_step_stream():
    # _evaluate draws three tie-break numbers per step in blocks of 1024 steps; one more
    # generator draw per step (what it did before) gives the same numbers, hence the same run.
    from infocontrol.learning import protocol

    env = ChainEnv(N_STATES, max_steps=600)  # a greedy policy that never moves: long episodes
    agent = make_agent(seed=1)
    blocked = _evaluate(agent, env, 3, np.random.SeedSequence(8), None)
    old_block = protocol._TIE_BLOCK
    try:
        protocol._TIE_BLOCK = 1
        per_step = _evaluate(agent, env, 3, np.random.SeedSequence(8), None)
    finally:
        protocol._TIE_BLOCK = old_block
    assert blocked == per_step
