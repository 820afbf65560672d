"""The task is solvable: a scripted controller reaches the goal through env.step only."""

import numpy as np
import pytest

from domains.mediated import MediatedInteractionEnv
from domains.mediated.scripted import ScriptedController, run_episode

SEEDS = range(100, 112)


def _rate(scenario, frame="fixpoint_fixpoint"):
    env = MediatedInteractionEnv(frame=frame, scenario=scenario)  # action noise 0.1
    controller = ScriptedController(env)
    calls = []
    step = env.step

    def counting_step(action):  # the controller acts only through this
        calls.append(action)
        return step(action)

    env.step = counting_step
    results = [run_episode(env, controller, seed=seed) for seed in SEEDS]
    assert len(calls) == sum(n for _, n in results)
    assert all(n <= 100 for _, n in results)
    return np.mean([ok for ok, _ in results])


def test_scripted_controller_solves_single():
    # Measured on these seeds: 12/12 (and 40/40 on seeds 100-139).
    assert _rate("single") >= 0.9


@pytest.mark.slow
def test_scripted_controller_solves_mediated():
    # Measured on these seeds: 11/12 (and 35/40 on seeds 100-139), within 100 actions.
    assert _rate("mediated") >= 0.6


def test_random_actions_rarely_solve_mediated():
    """The controller's rate is earned: uniform random actions almost never succeed."""
    env = MediatedInteractionEnv(frame="fixpoint_fixpoint", scenario="mediated")
    rng = np.random.default_rng(0)
    wins = 0
    for seed in SEEDS:
        env.reset(seed=seed)
        for _ in range(100):
            _, _, terminated, truncated, _ = env.step(int(rng.integers(17)))
            if terminated or truncated:
                wins += terminated
                break
    assert wins <= 2
