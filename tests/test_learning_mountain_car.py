"""Mountain Car at Sutton & Barto's level, and the example script's smoke test.

S&B (2nd ed., Fig. 12.10): Sarsa(lambda), replacing traces, 8 tilings of 8x8, epsilon 0, gamma 1,
steps per episode averaged over the first 50 episodes: ~180-230 (lambda 0.9, alpha 0.5/8 lies
near 210). With epsilon 0, QLambda's naive Q(lambda) is that algorithm. The full version (10 runs
and an alpha x lambda sweep) is examples/mountain_car.py.
"""

import importlib.util
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from infocontrol.learning import QLambda, TileCoding

SB_RANGE = (180.0, 230.0)


def first_50_mean(seed):
    env = gym.make("MountainCar-v0", max_episode_steps=10_000)
    rep = TileCoding([-1.2, -0.07], [0.5, 0.07], n_tilings=8, tiles_per_dim=8)
    agent = QLambda(rep, 3, lam=0.9, gamma=1.0, epsilon=0.0, step_size=0.5 / 8,
                    traces="replacing", rng=seed)  # fmt: skip
    obs, _ = env.reset(seed=seed)
    lengths = []
    for _ in range(50):
        a, n = agent.reset(obs), 0
        while a >= 0:
            obs, r, terminated, truncated, _ = env.step(a)
            a = agent.update(obs, r, terminated, truncated)
            n += 1
        assert terminated, "an episode hit the 10,000-step limit"
        lengths.append(n)
        obs, _ = env.reset()
    return np.mean(lengths), lengths


def test_mountain_car_first_50_episodes_at_sutton_barto_level():
    results = [first_50_mean(seed) for seed in (11, 12)]
    mean = np.mean([m for m, _ in results])
    assert SB_RANGE[0] <= mean <= SB_RANGE[1], mean
    for _, lengths in results:  # and it is learning, not luck: late episodes are short
        assert np.mean(lengths[-10:]) < np.mean(lengths[:5]) / 3


def test_mountain_car_example_runs(tmp_path):
    pytest.importorskip("matplotlib")
    path = Path(__file__).parents[1] / "examples" / "mountain_car.py"
    spec = importlib.util.spec_from_file_location("mountain_car_example", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    out = tmp_path / "mc.png"
    first = module.main(["--quick", "--out", str(out)])
    assert out.stat().st_size > 10_000
    assert 100 < first < 10_000  # three early episodes: long but finished


def test_a_quick_run_never_overwrites_the_readme_figure(tmp_path, monkeypatch):
    # The README's figure is Config.out; a --quick run without --out must write elsewhere.
    pytest.importorskip("matplotlib")
    path = Path(__file__).parents[1] / "examples" / "mountain_car.py"
    spec = importlib.util.spec_from_file_location("mountain_car_example", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    readme_figure, quick = tmp_path / "readme" / "mountain_car.png", tmp_path / "quick.png"
    monkeypatch.setattr(module.Config, "out", readme_figure)
    monkeypatch.setattr(module, "QUICK_OUT", quick)
    module.main(["--quick"])
    assert not readme_figure.exists() and quick.stat().st_size > 10_000
