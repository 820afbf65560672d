"""Learner cost per step: infocontrol's numba Q(lambda) against plain numpy, same update, same run.

The environment is trivial (pre-drawn observations in the box, random rewards, 100-step
episodes ending in truncation, like the reproduction's), so only the learner is timed:
features of s', Q(s', .), epsilon-greedy choice with random tie-breaking, trace decay and the
weight update. "infocontrol" times the call run_learning makes per step (``agent._step``) and
the public ``agent.update``; "numpy" is a vectorised dense implementation of the same update
(dense feature vector, dense (n_actions, n_features) traces -- the usual way to write it).

Goal (issue 5): <= 10 us per step with 200 RBF centres in 11 dimensions and 17 actions.

Run: .venv/bin/python benchmarks/bench_learning.py   (~30 s; absolute times move with the
machine's load, the ratios much less)
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from infocontrol.learning import RBF, FixedSparse, QLambda, TileCoding

N_ACTIONS = 17
EPISODE = 100
HYPER = dict(lam=0.9, gamma=0.95, epsilon=0.1, step_size=0.01, traces="replacing")


class NumpyQLambda:
    """Dense numpy naive Q(lambda) (replacing traces, constant step size)."""

    def __init__(self, phi, n_features, n_actions, rng):
        self.phi, self.n_actions = phi, n_actions
        self.W = np.zeros((n_actions, n_features))
        self.E = np.zeros_like(self.W)
        self.rng = np.random.default_rng(rng)

    def choose(self, q):
        ties = np.flatnonzero(q == q.max())
        greedy = ties[self.rng.integers(len(ties))] if len(ties) > 1 else ties[0]
        if self.rng.random() < HYPER["epsilon"]:
            return int(self.rng.integers(self.n_actions)), greedy
        return int(greedy), greedy

    def reset(self, obs):
        self.E[:] = 0.0
        self.f = self.phi(obs)
        self.a, _ = self.choose(self.W @ self.f)
        return self.a

    def update(self, obs, r, terminated, truncated):
        f_next = self.phi(obs)
        q = self.W @ f_next
        a_next, greedy = self.choose(q)
        delta = r + (0.0 if terminated else HYPER["gamma"] * q[greedy]) - self.W[self.a] @ self.f
        self.E *= HYPER["gamma"] * HYPER["lam"]
        np.maximum(self.E[self.a], self.f, out=self.E[self.a])
        self.W += (HYPER["step_size"] * delta) * self.E
        if terminated or truncated:
            self.E[:] = 0.0
            return -1
        self.f, self.a = f_next, a_next
        return a_next


def numpy_rbf(rep):
    cont, mu, inv = rep.cont_cols, rep.centers_, 1.0 / rep.widths_
    cat = rep.categorical
    cat_n = (rep.high[cat] - rep.low[cat] + 1).astype(int)
    cat_off = rep.n_centers + np.r_[0, np.cumsum(cat_n)[:-1]].astype(int)

    def phi(x):
        x = np.clip(x, rep.low, rep.high)
        f = np.zeros(rep.n_features)
        f[: rep.n_centers] = np.exp(-0.5 * (((x[cont] - mu) * inv) ** 2).sum(axis=1))
        if cat.size:
            f[cat_off + np.rint(x[cat] - rep.low[cat]).astype(int)] = 1.0
        if rep.bias:
            f[-1] = 1.0
        return f

    return phi


def numpy_sparse(rep):
    offset = np.r_[0, np.cumsum(rep.bins_)[:-1]]
    is_cat = np.isin(np.arange(rep.n_dims), rep.categorical)

    def phi(x):
        x = np.clip(x, rep.low, rep.high)
        u = (x - rep.low) / np.where(is_cat, 1.0, rep.high - rep.low)
        b = np.where(is_cat, np.rint(x - rep.low), np.floor(u * rep.bins_)).astype(int)
        f = np.zeros(rep.n_features)
        f[offset + np.minimum(b, rep.bins_ - 1)] = 1.0
        return f

    return phi


def numpy_tiles(rep):
    side = rep.tiles_per_dim + 1
    strides = np.r_[np.cumprod(side[::-1])[::-1][1:], 1]
    per_tiling = int(np.prod(side))

    def phi(x):
        u = (np.clip(x, rep.low, rep.high) - rep.low) / (rep.high - rep.low) * rep.tiles_per_dim
        coords = np.minimum(np.floor(u + rep.offsets_).astype(int), rep.tiles_per_dim)
        f = np.zeros(rep.n_features)
        f[np.arange(rep.n_tilings) * per_tiling + coords @ strides] = 1.0
        return f

    return phi


def drive(agent, obs, rewards, step):
    """us per learning step over the pre-drawn transitions."""
    a = agent.reset(obs[0]) if step is None else agent._begin(obs[0])
    t0 = time.perf_counter()
    for t in range(1, len(obs)):
        trunc = t % EPISODE == 0
        if step is None:
            a = agent.update(obs[t], rewards[t], False, trunc)
        else:
            a = step(obs[t], rewards[t], False, trunc)
        if a == -1:
            a = agent.reset(obs[t]) if step is None else agent._begin(obs[t])
    return (time.perf_counter() - t0) / (len(obs) - 1) * 1e6


def case(name, rep, phi, n_actions, n_fast=30_000, n_numpy=3_000):
    rng = np.random.default_rng(0)
    obs = rng.uniform(rep.low, rep.high, size=(n_fast + 1, rep.n_dims))
    for c in getattr(rep, "categorical", []):  # categorical columns take whole values
        obs[:, c] = np.rint(obs[:, c])
    rewards = rng.normal(size=n_fast + 1)
    agent = QLambda(rep, n_actions, rng=1, **HYPER)
    drive(agent, obs[:300], rewards, agent._step)  # compile / warm up
    # The machine is shared: the minimum over repeats is the least disturbed measurement.
    fast = min(drive(agent, obs, rewards, agent._step) for _ in range(5))
    public = min(drive(agent, obs[: n_fast // 3], rewards, None) for _ in range(3))
    peer = NumpyQLambda(phi, rep.n_features, n_actions, rng=1)
    slow = min(drive(peer, obs[:n_numpy], rewards, None) for _ in range(3))
    print(f"{name:<44} {rep.n_features:>6} {fast:>8.2f} {public:>8.2f} {slow:>8.1f} "
          f"{slow / fast:>7.1f}x")  # fmt: skip
    return fast


def main():
    low11, high11 = np.zeros(11), np.ones(11)
    onehot = [6, 7, 8, 9, 10]
    print("learner cost per step, us (lower is better); ratio = numpy / infocontrol._step")
    print(f"{'representation (actions)':<44} {'feats':>6} {'_step':>8} {'update':>8} "
          f"{'numpy':>8} {'ratio':>8}")  # fmt: skip
    rep = RBF(low11, high11, n_centers=200, rng=0)
    goal = case("RBF 200 centres, 11 continuous dims (17)", rep, numpy_rbf(rep), N_ACTIONS)
    rep = RBF(low11, high11, n_centers=200, categorical=onehot, rng=0)
    case("RBF 200 centres, 6 dims + one-hot pick (17)", rep, numpy_rbf(rep), N_ACTIONS)
    rep = FixedSparse(low11, high11, bins=20, categorical=onehot)
    case("FixedSparse 20 bins, 6 dims + pick (17)", rep, numpy_sparse(rep), N_ACTIONS)
    rep = TileCoding([-1.2, -0.07], [0.5, 0.07], n_tilings=8, tiles_per_dim=8)
    case("TileCoding 8 x 8x8, Mountain Car box (3)", rep, numpy_tiles(rep), 3)
    rep = TileCoding(low11[:6], high11[:6], n_tilings=8, tiles_per_dim=3)
    case("TileCoding 8 x 3^6 (4^6 tiles), 6 dims (17)", rep, numpy_tiles(rep), N_ACTIONS)
    verdict = "meets" if goal <= 10.0 else "MISSES"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"goal <= 10 us/step (RBF 200 x 11 dims, 17 actions): {goal:.2f} us -> {verdict} "
          f"(1-min load average {load:.1f} on {os.cpu_count()} cores)")  # fmt: skip


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
