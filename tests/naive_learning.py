"""Slow, obviously-correct references for infocontrol.learning (plain numpy, dense vectors).

Everything here is written from the formulas, not from the kernels: dense feature vectors,
dense (n_actions, n_features) weights and traces, whole-array updates. The random numbers are
consumed in the documented order (tie-break only when there is a tie, then the epsilon coin
when epsilon > 0, then the random action), so a reference fed the same uniforms must take the
same actions as the kernel.
"""

from __future__ import annotations

import math

import numpy as np


def rbf_phi(rep, x):
    """Dense RBF features: Gaussians on continuous columns, categorical indicators, bias."""
    x = np.clip(np.asarray(x, dtype=float), rep.low, rep.high)
    cont = np.flatnonzero(~np.isin(np.arange(x.size), rep.categorical))
    g = np.array(
        [
            math.exp(-0.5 * sum(((x[d] - mu[j]) / sd[j]) ** 2 for j, d in enumerate(cont)))
            for mu, sd in zip(rep.centers_, rep.widths_, strict=True)
        ]
    )
    if rep.normalize and g.sum() > 0:
        g = g / g.sum()
    parts = [g]
    for c in rep.categorical:
        n_values = int(rep.high[c] - rep.low[c]) + 1
        onehot = np.zeros(n_values)
        onehot[int(np.clip(np.floor(x[c] - rep.low[c] + 0.5), 0, n_values - 1))] = 1.0
        parts.append(onehot)
    if rep.bias:
        parts.append(np.ones(1))
    return np.concatenate(parts)


def sparse_phi(rep, x):
    """Dense one-hot bins per column (IndependentDiscretization)."""
    x = np.asarray(x, dtype=float)
    parts = []
    for j in range(x.size):
        onehot = np.zeros(int(rep.bins_[j]))
        if j in rep.categorical:
            b = int(np.clip(np.floor(x[j] - rep.low[j] + 0.5), 0, rep.bins_[j] - 1))
        else:
            u = (np.clip(x[j], rep.low[j], rep.high[j]) - rep.low[j]) / (rep.high[j] - rep.low[j])
            b = min(int(np.floor(u * rep.bins_[j])), int(rep.bins_[j]) - 1)
        onehot[b] = 1.0
        parts.append(onehot)
    return np.concatenate(parts)


def tile_phi(rep, x):
    """Dense tile coding without hashing: one tile per tiling in a (tiles + 1)^d grid."""
    x = np.clip(np.asarray(x, dtype=float), rep.low, rep.high)
    side = rep.tiles_per_dim + 1
    grid = np.zeros((rep.n_tilings, *side.tolist()))
    u = (x - rep.low) / (rep.high - rep.low) * rep.tiles_per_dim
    for t in range(rep.n_tilings):
        coords = np.minimum(np.floor(u + rep.offsets_[t]).astype(int), rep.tiles_per_dim)
        grid[(t, *coords.tolist())] = 1.0
    return grid.reshape(-1)


def phi_of(rep):
    name = type(rep).__name__
    return {"RBF": rbf_phi, "FixedSparse": sparse_phi, "TileCoding": tile_phi}[name]


def seqsum(v):
    """Left-to-right sum (the kernels' order, so exact ties stay exact ties)."""
    return float(np.add.accumulate(v)[-1]) if len(v) else 0.0


class NaiveQLambda:
    """Dense numpy Q(lambda) with the same options as infocontrol.learning.QLambda."""

    def __init__(self, rep, n_actions, *, lam, gamma, epsilon, step_size, traces, watkins,
                 uniforms, a0=None, boyan_n0=1000.0):  # fmt: skip
        self.rep, self.phi = rep, phi_of(rep)
        self.n_actions = n_actions
        self.lam, self.gamma, self.epsilon = lam, gamma, epsilon
        self.traces, self.watkins = traces, watkins
        self.mode = step_size if isinstance(step_size, str) else "constant"
        default = {"constant": step_size, "boyan": 0.1, "dabney": 1.0}[self.mode]
        self.a0 = default if a0 is None else a0
        self.alpha = self.a0
        self.n0 = boyan_n0
        self.W = np.zeros((n_actions, rep.n_features))
        self.E = np.zeros_like(self.W)
        self.u = iter(uniforms)
        self.episodes = 0

    def q(self, phi):
        return np.array([seqsum(self.W[b] * phi) for b in range(self.n_actions)])

    def greedy(self, q):
        ties = np.flatnonzero(q == q.max())
        if len(ties) == 1:
            return int(ties[0])
        return int(ties[min(int(next(self.u) * len(ties)), len(ties) - 1)])

    def eps_greedy(self, q):
        g = self.greedy(q)
        if self.epsilon > 0 and next(self.u) < self.epsilon:
            return min(int(next(self.u) * self.n_actions), self.n_actions - 1), g
        return g, g

    def reset(self, obs):
        self.E[:] = 0.0
        self.phi_s = self.phi(self.rep, obs)
        self.a, _ = self.eps_greedy(self.q(self.phi_s))
        return self.a

    def update(self, obs, r, terminated, truncated):
        phi_s, a = self.phi_s, self.a
        q_sa = seqsum(self.W[a] * phi_s)
        if terminated:
            target = r
        else:
            phi_n = self.phi(self.rep, obs)
            q = self.q(phi_n)
            if truncated:
                a_next = g = self.greedy(q)
            else:
                a_next, g = self.eps_greedy(q)
            target = r + self.gamma * q[g]
        delta = target - q_sa

        self.E *= self.gamma * self.lam
        if self.traces == "replacing":
            self.E[a] = np.maximum(self.E[a], phi_s)
        elif self.traces == "accumulating":
            self.E[a] = self.E[a] + phi_s
        else:
            self.E[a] = np.minimum(self.E[a] + phi_s, 1.0)

        l1 = seqsum(np.abs(phi_s))
        if self.mode == "constant":
            alpha = self.a0
        elif self.mode == "boyan":
            alpha = self.a0 * (self.n0 + 1.0) / (self.n0 + (self.episodes + 1.0) ** 1.1)
            alpha = alpha / l1 if l1 > 0 else 0.0
        else:
            alpha = self.alpha
            if not terminated:
                d = abs(self.gamma * (self.E[g] @ phi_n) - self.E[a] @ phi_s)
                if d > 0:
                    alpha = min(alpha, 1.0 / d)
        self.alpha = alpha
        if l1 > 0:
            self.W += (alpha * delta) * self.E

        if terminated or truncated:
            self.E[:] = 0.0
            self.episodes += 1
            return -1
        if self.watkins and q[a_next] < q[g]:
            self.E[:] = 0.0
        self.phi_s, self.a = phi_n, a_next
        return a_next


def chain_q_star(n_states, gamma, slip=0.0):
    """Exact Q* of the chain MDP in tests: states 0..n-1, actions 0 = left, 1 = right.

    Moving right from the last state terminates with reward 1; every other step gives 0.
    With probability ``slip`` the other action's move happens instead.
    """
    q = np.zeros((n_states, 2))
    for _ in range(10_000):
        v = q.max(axis=1)
        new = np.zeros_like(q)
        for s in range(n_states):
            for a in range(2):
                total = 0.0
                for move, p in ((a, 1.0 - slip), (1 - a, slip)):
                    if move == 1 and s == n_states - 1:
                        total += p * 1.0
                    else:
                        s2 = min(s + 1, n_states - 1) if move == 1 else max(s - 1, 0)
                        total += p * gamma * v[s2]
                new[s, a] = total
        if np.max(np.abs(new - q)) < 1e-14:
            return new
        q = new
    return q


class ChainEnv:
    """A small Gymnasium-style chain: observation = [state], actions 0 = left, 1 = right.

    Starts in a uniformly random state; moving right from the last state terminates with
    reward 1; ``max_steps`` truncates (so learners must bootstrap there). ``slip`` flips the
    move with that probability.
    """

    def __init__(self, n_states=5, max_steps=20, slip=0.0):
        import gymnasium as gym

        self.n_states, self.max_steps, self.slip = n_states, max_steps, slip
        self.action_space = gym.spaces.Discrete(2)
        self.observation_space = gym.spaces.Box(0.0, n_states - 1.0, shape=(1,))
        self.np_random = np.random.default_rng()
        self.n_resets = 0

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.n_resets += 1
        self.s = int(self.np_random.integers(self.n_states))
        self.t = 0
        return np.array([float(self.s)]), {}

    def step(self, action):
        assert action in (0, 1), action
        move = action if self.np_random.random() >= self.slip else 1 - action
        self.t += 1
        if move == 1 and self.s == self.n_states - 1:
            return np.array([float(self.s)]), 1.0, True, False, {}
        self.s = min(self.s + 1, self.n_states - 1) if move == 1 else max(self.s - 1, 0)
        return np.array([float(self.s)]), 0.0, False, self.t >= self.max_steps, {}
