"""random_walk on the classic-control environments that ship with Gymnasium."""

import gymnasium as gym
import numpy as np
import pytest

from infocontrol import Transitions, random_walk


@pytest.mark.parametrize(
    "env_id, n_features, n_actions",
    [("CartPole-v1", 4, 2), ("MountainCar-v0", 2, 3), ("Acrobot-v1", 6, 3)],
)
def test_walk_records_consistent_transitions(env_id, n_features, n_actions):
    n = 1200
    tr = random_walk(gym.make(env_id), n, rng=0)
    assert isinstance(tr, Transitions) and len(tr) == n
    assert tr.observations.shape == tr.next_observations.shape == (n, n_features)
    assert tr.actions.dtype == np.int64 and set(np.unique(tr.actions)) == set(range(n_actions))
    assert tr.n_actions == n_actions
    ends = tr.terminated | tr.truncated
    # Within an episode the next observation is the following row's observation; after an
    # episode's end the following row starts a fresh episode.
    cont = np.flatnonzero(~ends[:-1])
    np.testing.assert_array_equal(tr.observations[cont + 1], tr.next_observations[cont])
    assert tr.n_episodes == 1 + int(ends[:-1].sum())
    np.testing.assert_array_equal(np.diff(tr.episodes), ends[:-1].astype(np.int64))
    if env_id == "MountainCar-v0":  # random actions never reach the goal: 200-step truncation
        assert tr.truncated.sum() == n // 200 and not tr.terminated.any()
    if env_id == "CartPole-v1":  # the pole falls within a few dozen random steps
        assert tr.terminated.sum() > 10


def test_same_rng_same_walk_and_different_rng_different_walk():
    a = random_walk(gym.make("CartPole-v1"), 300, rng=5)
    b = random_walk(gym.make("CartPole-v1"), 300, rng=5)
    c = random_walk(gym.make("CartPole-v1"), 300, rng=6)
    np.testing.assert_array_equal(a.observations, b.observations)
    np.testing.assert_array_equal(a.actions, b.actions)
    assert not np.array_equal(a.actions, c.actions)


def test_policy_vector_is_followed():
    tr = random_walk(gym.make("MountainCar-v0"), 3000, policy=[0.7, 0.0, 0.3], rng=1)
    freq = np.bincount(tr.actions, minlength=3) / len(tr)
    assert freq[1] == 0.0
    assert abs(freq[0] - 0.7) < 0.03
    with pytest.raises(ValueError, match="'policy'.*length n_actions=3"):
        random_walk(gym.make("MountainCar-v0"), 10, policy=[0.5, 0.5])
    with pytest.raises(ValueError, match="'policy' must sum to 1"):
        random_walk(gym.make("MountainCar-v0"), 10, policy=[0.5, 0.2, 0.2])


def test_discrete_space_with_offset_start_is_respected():
    class Shifted(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, shape=(1,))
        action_space = gym.spaces.Discrete(2, start=5)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return np.zeros(1), {}

        def step(self, action):
            assert action in (5, 6)
            return np.array([action - 5.0]), 0.0, False, False, {}

    tr = random_walk(Shifted(), 50, rng=0)
    np.testing.assert_array_equal(tr.next_observations[:, 0], tr.actions)


def test_bad_environments_are_named():
    with pytest.raises(TypeError, match="'env' must have a gymnasium.spaces.Discrete"):
        random_walk(gym.make("Pendulum-v1"), 10)

    class NaNEnv(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, shape=(2,))
        action_space = gym.spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            return np.zeros(2), {}

        def step(self, action):
            return np.array([np.nan, 0.0]), 0.0, False, False, {}

    with pytest.raises(ValueError, match="NaN or infinite observation at step 1"):
        random_walk(NaNEnv(), 10)
    with pytest.raises(ValueError, match="'n_transitions'"):
        random_walk(gym.make("CartPole-v1"), 0)


@pytest.mark.parametrize(("world", "scenario"), [("v1", "mixed"), ("v2", "single")])
def test_lean_walks_equal_the_step_walk(world, scenario):
    # Four paths, one walk: the table with the compiled step (the default), the table with
    # no-ops only, step_into for every step, Gymnasium's step for every step.
    from domains.mediated import MediatedInteractionEnv

    class NoTableEnv(MediatedInteractionEnv):
        noop_table = None

    class StepOnlyEnv(MediatedInteractionEnv):
        step_into = None

    def make(cls, compiled=True):
        env = cls(frame="fixpoint_fixpoint", world=world, scenario=scenario)
        env.compiled_step = compiled
        return env

    walks = [random_walk(env, 3000, rng=4) for env in (make(MediatedInteractionEnv),
             make(MediatedInteractionEnv, False), make(NoTableEnv), make(StepOnlyEnv))]  # fmt: skip
    for other in walks[1:]:
        for field in ("observations", "actions", "next_observations", "terminated",
                      "truncated", "rewards", "episodes"):  # fmt: skip
            assert getattr(walks[0], field).tobytes() == getattr(other, field).tobytes(), field
    assert walks[0].n_episodes > 20
    assert walks[0].terminated.sum() >= (3 if scenario == "single" else 0)  # successes too


def test_a_wrapped_environment_is_stepped_through_its_wrappers():
    import gymnasium

    import domains.mediated  # noqa: F401  (registers the id)
    from infocontrol.sampling import lean_step_into

    env = gymnasium.make("infocontrol/MediatedInteraction-v0", max_episode_steps=7)
    assert lean_step_into(env, 11) is None and lean_step_into(env.unwrapped, 11) is not None
    tr = random_walk(env, 100, rng=0)
    assert tr.truncated.sum() >= 100 // 7 - 1  # the TimeLimit of 7 steps was applied
