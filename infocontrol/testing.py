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

__all__ = ["FiniteMDPEnv"]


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
        gen = as_generator(rng, "FiniteMDPEnv.random")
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
