"""Cost and accuracy of the predictors of issue 24, measured in one run.

1. Cost per action set (one run) of every predictor of ``compare_predictors`` at its defaults,
   on Mountain Car's standard forces.
2. ``reach_control_information`` at its defaults against a naive reference written the obvious
   way in the same run (a ``copy.deepcopy`` per rollout, the Monte Carlo one draw at a time):
   the ratio of times, and both values.
3. ``--accuracy``: the Gaussian methods against the truth of a linear system (Monte Carlo of the
   exact mixture densities, 10^6 draws): Monte Carlo (1024 draws per start) and the midpoint of
   the Kolchinsky-Tracey pairwise bounds, relative errors (the figures reach.py's Notes quote).
4. ``--sweep``: M_n at resolutions 0.03 and 0.3, horizons 1 and 8, for Mountain Car's nine
   study sets (does M_n separate ``quarter`` from ``standard``?), at a small size.

Run: python benchmarks/bench_predictors.py [--quick] [--accuracy] [--sweep]
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import infocontrol as ic  # noqa: E402
from domains.classic import action_set_factories, make_mountain_car  # noqa: E402
from domains.references import mountain_car_energy_pumping  # noqa: E402
from infocontrol.reach import _codes, _reseed, _sequences, _walk  # noqa: E402


def naive_reach(make_env, horizon, resolution, n_starts=32, n_sequences=128, n_mc=1024, rng=0):
    """M_n written the obvious way: deep copies, one Monte Carlo draw at a time (deterministic
    environments; the same walk and starts as the library's)."""
    walk_seed, _, start_seed = np.random.SeedSequence(rng).spawn(3)
    walk = _walk(make_env, n_starts, max(5000, 20 * n_starts), walk_seed, "naive")
    values = []
    for snap, seed in zip(walk.snapshots, start_seed.spawn(n_starts), strict=True):
        gen = np.random.default_rng(seed)
        seqs, _ = _sequences(walk.n_actions, horizon, n_sequences, gen)
        template = snap.copy()
        finals = []
        for seq in seqs:
            env = copy.deepcopy(template)
            _reseed(env, gen)
            for a in seq:
                obs, _, terminated, _, _ = env.step(walk.start + int(a))
                if terminated:
                    break
            finals.append(np.asarray(obs, dtype=float) / walk.scale)
        mu = np.array(finals)
        groups = _codes(seqs)
        total = 0.0
        for _ in range(n_mc):
            c = int(gen.integers(len(mu)))
            y = mu[c] + resolution * gen.standard_normal(mu.shape[1])
            dens = np.exp(-((y - mu) ** 2).sum(axis=1) / (2 * resolution**2))
            total += math.log(dens[groups == groups[c]].mean() / dens.mean())
        values.append(total / n_mc)
    return float(np.mean(values))


class LinearSystem(gym.Env):
    """x' = x + 0.1 * gains[a] (one dimension, no noise), reset uniform in [-1, 1]."""

    action_space = gym.spaces.Discrete(3)
    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.0, 1.0, 1)
        return self.x.copy(), {}

    def step(self, a):
        self.x = self.x + 0.1 * (int(a) - 1)
        return self.x.copy(), 0.0, False, False, {}


def linear_truth(n, scale, resolution, n_mc=10**6, seed=0):
    """I of the sum of n uniform {-1, 0, 1} steps of 0.1 read through N(0, resolution^2)."""
    w = np.array([1.0])
    for _ in range(n):
        w = np.convolve(w, np.ones(3) / 3)
    mu = 0.1 * (np.arange(w.size) - n) / scale
    gen = np.random.default_rng(seed)
    c = gen.choice(w.size, size=n_mc, p=w)
    y = mu[c] + resolution * gen.standard_normal(n_mc)
    L = -((y[:, None] - mu[None]) ** 2) / (2 * resolution**2)
    top = L.max(axis=1)
    return float(np.mean(L[np.arange(n_mc), c] - top - np.log(np.exp(L - top[:, None]) @ w)))


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cost_per_action_set(quick):
    make = lambda: make_mountain_car([-1.0, 0.0, 1.0])  # noqa: E731
    print("1. Cost per action set and run at compare_predictors' defaults (Mountain Car standard)")
    for name in ic.PREDICTORS:
        kw = {"reference": mountain_car_energy_pumping} if name in ("imitation",
                                                                    "policy_complexity") else {}
        if quick and name == "knn":
            continue
        seconds, ds = timed(lambda: ic.compare_predictors(
            {"standard": make}, predictors=[name], n_runs=1, rng=0, **kw))  # noqa: B023
        value = float(ds["mean"].squeeze())
        print(f"   {name:20s} {seconds:7.2f} s   value {value:.4f}")


def against_naive(quick):
    make = lambda: make_mountain_car([-1.0, 0.0, 1.0])  # noqa: E731
    kw = dict(horizon=4, resolution=0.1, n_starts=8 if quick else 32)
    t_lib, lib = timed(lambda: ic.reach_control_information(make, rng=0, **kw))
    t_naive, naive = timed(lambda: naive_reach(make, rng=0, **kw))
    print(f"2. reach_control_information (horizon 4, resolution 0.1, n_starts {kw['n_starts']}, "
          f"128 sequences): {t_lib:.2f} s, M_4 = {lib.expected:.4f} +- {lib.stderr:.4f}; naive "
          f"(deepcopy, draw by draw) {t_naive:.2f} s, M_4 = {naive:.4f}; ratio "
          f"{t_naive / t_lib:.2f}x")  # fmt: skip


def accuracy():
    print("3. Gaussian methods against the linear system's truth (relative error)")
    print("   | resolution | horizon | truth | monte_carlo | pairwise midpoint |")
    print("   |---|---|---|---|---|")
    for resolution in (0.01, 0.03, 0.1, 0.3):
        for horizon in (1, 3):
            out = {}
            for method in ("monte_carlo", "pairwise"):
                res = ic.reach_control_information(LinearSystem, horizon=horizon,
                                                   resolution=resolution, n_starts=8,
                                                   method=method, rng=1)  # fmt: skip
                out[method] = res.expected
            truth = linear_truth(horizon, res.scale[0], resolution)
            err = {m: 100 * (v / truth - 1) for m, v in out.items()}
            print(f"   | {resolution} | {horizon} | {truth:.4f} | {err['monte_carlo']:+.1f}% | "
                  f"{err['pairwise']:+.1f}% |")  # fmt: skip


def sweep():
    print("4. M_n of Mountain Car's nine study sets (n_starts 16, 128 sequences), nats")
    cols = [(h, r) for h in (1, 8) for r in (0.03, 0.3)]
    print("   | set | " + " | ".join(f"n={h}, sigma={r}" for h, r in cols) + " |")
    print("   |---|" + "---|" * len(cols))
    for name, make in action_set_factories("mountain_car").items():
        cells = []
        for h, r in cols:
            res = ic.reach_control_information(make, horizon=h, resolution=r, n_starts=16, rng=0)
            cells.append(f"{res.expected:.3f} +- {res.stderr:.3f}")
        print(f"   | {name} | " + " | ".join(cells) + " |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer starts, no kNN")
    parser.add_argument("--accuracy", action="store_true", help="also the accuracy table")
    parser.add_argument("--sweep", action="store_true", help="also the Mountain Car sweep")
    args = parser.parse_args()
    cost_per_action_set(args.quick)
    against_naive(args.quick)
    if args.accuracy:
        accuracy()
    if args.sweep:
        sweep()


if __name__ == "__main__":
    main()
