"""Environments with known answers, for tests, examples and checking an estimator end to end.

:class:`FiniteMDPEnv` is a finite MDP exposed as a Gymnasium environment whose states sit at
well-separated points of the plane: a Voronoi tessellation with one cell per state recovers the
states exactly, and the exact control information follows from the transition matrix.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from infocontrol._random import as_generator
from infocontrol._validation import check_int, check_option

__all__ = ["DisplacementSystem", "FiniteMDPEnv", "axis_moves"]


def _plogp_rows(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(axis=-1)


class FiniteMDPEnv(gym.Env):
    """A finite MDP whose observation is the position of its state in the plane.

    Parameters
    ----------
    transitions : array_like of shape (n_states, n_actions, n_states)
        P(s' | s, a); every row must sum to 1.
    positions : array_like of shape (n_states, 2), optional
        Observation of each state; by default a square grid with ``spacing`` between points.
    initial : array_like of shape (n_states,), optional
        Distribution of the first state of an episode; uniform by default.
    max_episode_steps : int, optional
        Truncate episodes after this many steps; ``None`` never ends an episode, so a random
        walk's state frequencies converge to the stationary distribution.
    spacing : float, default=10.0
        Distance between neighbouring grid points of the default positions.

    Notes
    -----
    :meth:`exact_control_information` gives the truth that
    :func:`infocontrol.measure_control` must converge to with ``n_cells = n_states``: the
    per-state mutual information M_s = H(sum_a pi_a P(.|s, a)) - sum_a pi_a H(P(.|s, a))
    (nats), averaged with the stationary distribution of the walk ("visits") or uniformly.

    Examples
    --------
    >>> from infocontrol.testing import FiniteMDPEnv
    >>> env = FiniteMDPEnv.random(n_states=4, n_actions=3, rng=0)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, int(env.action_space.n)
    ((2,), 3)
    >>> 0.0 <= env.exact_control_information() <= float(np.log(3))
    True
    """

    metadata = {"render_modes": []}

    def __init__(
        self, transitions, positions=None, *, initial=None, max_episode_steps=None, spacing=10.0
    ):
        P = np.asarray(transitions, dtype=np.float64)
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(
                f"'transitions' must have shape (n_states, n_actions, n_states); got {P.shape}."
            )
        if np.any(P < 0) or not np.allclose(P.sum(axis=2), 1.0):
            raise ValueError("'transitions' must hold probabilities with rows summing to 1.")
        n_states, n_actions = P.shape[:2]
        if positions is None:
            side = int(np.ceil(np.sqrt(n_states)))
            grid = np.stack(np.meshgrid(np.arange(side), np.arange(side), indexing="ij"), -1)
            positions = float(spacing) * grid.reshape(-1, 2)[:n_states]
        positions = np.asarray(positions, dtype=np.float64)
        if positions.shape != (n_states, 2):
            raise ValueError(f"'positions' must have shape ({n_states}, 2); got {positions.shape}.")
        init = np.full(n_states, 1.0 / n_states) if initial is None else np.asarray(initial, float)
        if init.shape != (n_states,) or np.any(init < 0) or not np.isclose(init.sum(), 1.0):
            raise ValueError(f"'initial' must be a probability vector of length {n_states}.")
        if max_episode_steps is not None:
            max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1)
        self.transitions = P
        self.positions = positions
        self.initial = init
        self.max_episode_steps = max_episode_steps
        self._cumulative = np.cumsum(P, axis=2)
        self._cumulative[..., -1] = 1.0
        self.n_states, self.n_actions = n_states, n_actions
        lo, hi = positions.min(axis=0) - 1.0, positions.max(axis=0) + 1.0
        self.observation_space = gym.spaces.Box(lo, hi, shape=(2,), dtype=np.float64)
        self.action_space = gym.spaces.Discrete(n_actions)
        self.state = 0
        self._steps = 0

    @classmethod
    def random(
        cls, n_states=5, n_actions=3, *, n_next=3, controllable=True, rng=None, **kwargs
    ) -> FiniteMDPEnv:
        """A random MDP: each (s, a) leads to ``n_next`` random states with Dirichlet weights.

        With ``controllable=False`` every action of a state has the same next-state
        distribution (the mixture of the controllable one), so the true control is 0.
        """
        n_states = check_int(n_states, "n_states", low=1)
        n_actions = check_int(n_actions, "n_actions", low=1)
        n_next = check_int(n_next, "n_next", low=1, high=n_states)
        gen = as_generator(rng)
        P = np.zeros((n_states, n_actions, n_states))
        for s in range(n_states):
            for a in range(n_actions):
                support = gen.choice(n_states, size=n_next, replace=False)
                P[s, a, support] = gen.dirichlet(np.ones(n_next))
        # A little mass everywhere keeps the chain irreducible and aperiodic.
        P = 0.95 * P + 0.05 / n_states
        if not controllable:
            P[:] = P.mean(axis=1, keepdims=True)
        return cls(P, **kwargs)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = int(self.np_random.choice(self.n_states, p=self.initial))
        self._steps = 0
        return self.positions[self.state].copy(), {"state": self.state}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"'action' must be in [0, {self.n_actions}); got {action!r}.")
        u = self.np_random.random()
        row = self._cumulative[self.state, int(action)]
        self.state = int(min(np.searchsorted(row, u, side="right"), self.n_states - 1))
        self._steps += 1
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        return self.positions[self.state].copy(), 0.0, False, truncated, {"state": self.state}

    def _policy(self, policy) -> np.ndarray:
        if policy is None:
            return np.full(self.n_actions, 1.0 / self.n_actions)
        p = np.asarray(policy, dtype=np.float64)
        if p.shape != (self.n_actions,) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
            raise ValueError(f"'policy' must be a probability vector of length {self.n_actions}.")
        return p

    def per_state_control_information(self, policy=None) -> np.ndarray:
        """Exact M_s (nats) of every state under ``policy`` (uniform by default)."""
        pi = self._policy(policy)
        mixture = np.einsum("a,sat->st", pi, self.transitions)
        return _plogp_rows(mixture) - _plogp_rows(self.transitions) @ pi

    def stationary_distribution(self, policy=None) -> np.ndarray:
        """Stationary state distribution of the walk under ``policy`` (uniform by default)."""
        pi = self._policy(policy)
        chain = np.einsum("a,sat->st", pi, self.transitions)
        values, vectors = np.linalg.eig(chain.T)
        v = np.real(vectors[:, np.argmin(np.abs(values - 1.0))])
        return v / v.sum()

    def exact_control_information(self, policy=None, state_weights="visits") -> float:
        """Exact expected control information, eq. (4) of Fleer & Ritter (2017), in nats.

        ``state_weights="visits"`` weights states by the stationary distribution (what a long
        random walk without episode ends visits); ``"uniform"`` weights them equally.
        """
        check_option(state_weights, "state_weights", ("visits", "uniform"))
        m = self.per_state_control_information(policy)
        if state_weights == "uniform":
            return float(m.mean())
        return float(self.stationary_distribution(policy) @ m)


def axis_moves(d, step):
    """Displacements of 2 d + 1 actions in d dimensions: rest, then +-step along each axis."""
    return np.vstack([np.zeros(d), step * np.eye(d), -step * np.eye(d)])


class DisplacementSystem:
    """A continuous controlled system with known control information: s' = s + b(s) D[c, a] + noise.

    The state is x, uniform in [-1, 1]^d, and optionally a category c (observed as a one-hot
    block after the d continuous columns). Action a moves x by ``b(x) * displacements[c, a]``
    and sets the category to ``next_category[c, a]``; isotropic Gaussian noise of standard
    deviation ``noise`` is added to x. States, categories and actions are drawn independently
    and uniformly, so M = I(A; S' | S) = ln K - E[H(A | s, s')], with the posterior over
    actions a ratio of Gaussian densities: :meth:`exact_control_information` computes it by
    Monte Carlo, averaging the exact posterior entropy (no sampled action in the average).

    Parameters
    ----------
    displacements : array_like of shape (n_actions, d) or (n_categories, n_actions, d)
        Displacement of each action (per category).
    noise : float
        Standard deviation of the Gaussian noise on each continuous column.
    next_category : array_like of int, shape (n_categories, n_actions), optional
        The category after each action; default: unchanged.
    scale : callable, optional
        b(x): array (n, d) -> array (n,), a state-dependent factor of the displacements
        (default 1).

    Examples
    --------
    >>> from infocontrol.testing import DisplacementSystem, axis_moves
    >>> system = DisplacementSystem(axis_moves(2, 0.1), noise=0.06)   # rest or +-0.1 per axis
    >>> m, se = system.exact_control_information(10**5, rng=0)
    >>> round(m, 2), se < 0.002
    (0.73, True)
    >>> obs, actions, next_obs = system.sample(1000, rng=0)
    >>> obs.shape, int(actions.max())
    ((1000, 2), 4)
    """

    def __init__(self, displacements, noise, *, next_category=None, scale=None):
        D = np.asarray(displacements, dtype=np.float64)
        self.displacements = D[None] if D.ndim == 2 else D
        self.n_categories, self.n_actions, self.dim = self.displacements.shape
        self.noise = float(noise)
        if next_category is None:
            next_category = np.repeat(np.arange(self.n_categories)[:, None], self.n_actions, 1)
        self.next_category = np.asarray(next_category, dtype=np.int64)
        self.scale = scale

    @classmethod
    def paper_like(cls, noise=0.02):
        """Like the reference paper's observations: 6 continuous columns and a 5-value one-hot
        pick; 17 actions: 0 rests, 1 + 2j and 2 + 2j move column j by +-step(c, j) (a step
        that depends on the pick c, and is 0 on one column per pick, so that those actions do
        nothing), 13-16 switch the pick to (c + 1..4) mod 5."""
        n_cat, d = 5, 6
        D = np.zeros((n_cat, 17, d))
        nxt = np.repeat(np.arange(n_cat)[:, None], 17, axis=1)
        for c in range(n_cat):
            for j in range(d):
                step = 0.0 if (c + j) % 5 == 0 else 0.05 + 0.05 * ((c + 2 * j) % 4)
                D[c, 1 + 2 * j, j], D[c, 2 + 2 * j, j] = step, -step
            nxt[c, 13:] = (c + 1 + np.arange(4)) % n_cat
        return cls(D, noise, next_category=nxt)

    @property
    def categorical(self) -> list[int]:
        """Observation columns of the one-hot category (empty without categories)."""
        if self.n_categories == 1:
            return []
        return list(range(self.dim, self.dim + self.n_categories))

    def _draw(self, n, gen):
        x = gen.uniform(-1.0, 1.0, size=(n, self.dim))
        c = gen.integers(0, self.n_categories, size=n)
        a = gen.integers(0, self.n_actions, size=n)
        b = np.ones(n) if self.scale is None else np.asarray(self.scale(x), dtype=np.float64)
        delta = b[:, None] * self.displacements[c, a] + self.noise * gen.standard_normal(x.shape)
        return x, c, a, b, delta

    def sample(self, n, *, rng=None):
        """(observations, actions, next_observations) of ``n`` independent transitions."""
        gen = as_generator(rng)
        x, c, a, _, delta = self._draw(int(n), gen)
        if self.n_categories == 1:
            return x, a, x + delta
        eye = np.eye(self.n_categories)
        obs = np.hstack([x, eye[c]])
        nxt = np.hstack([x + delta, eye[self.next_category[c, a]]])
        return obs, a, nxt

    def exact_control_information(self, n_monte_carlo=10**7, *, rng=0, chunk=200_000):
        """(M, standard error) in nats: Monte Carlo over (x, c, a, noise) of the exact
        posterior entropy of the action."""
        gen = as_generator(rng)
        total = total_sq = 0.0
        done = 0
        while done < n_monte_carlo:
            n = min(chunk, n_monte_carlo - done)
            x, c, a, b, delta = self._draw(n, gen)
            means = b[:, None, None] * self.displacements[c]  # (n, K, d)
            logp = -((delta[:, None, :] - means) ** 2).sum(axis=2) / (2.0 * self.noise**2)
            same = self.next_category[c] == self.next_category[c, a][:, None]
            logp = np.where(same, logp, -np.inf)
            logp -= logp.max(axis=1, keepdims=True)
            p = np.exp(logp)
            p /= p.sum(axis=1, keepdims=True)
            h = _plogp_rows(p)
            total += h.sum()
            total_sq += (h**2).sum()
            done += n
        mean_h = total / done
        se = float(np.sqrt(max(total_sq / done - mean_h**2, 0.0) / done))
        return float(np.log(self.n_actions) - mean_h), se
