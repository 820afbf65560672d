"""Environments with known answers, for tests, examples and checking an estimator end to end.

:class:`FiniteMDPEnv` is a finite MDP exposed as a Gymnasium environment whose states sit at
well-separated points of the plane: a Voronoi tessellation with one cell per state recovers the
states exactly, and the exact control information follows from the transition matrix.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from infocontrol._random import as_generator
from infocontrol._validation import check_float, check_int, check_option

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


# --- a gridworld whose move sets give exact control information ---------------------------------

_FOUR = ((-1, 0), (0, 1), (1, 0), (0, -1))  # N, E, S, W as (row, column) steps; north is row - 1
_DIAGONALS = ((-1, 1), (1, 1), (1, -1), (-1, -1))  # NE, SE, SW, NW
_STAY = ((0, 0),)

MOVE_SETS = {
    "4": _FOUR,
    "8": _FOUR + _DIAGONALS,
    "4+stay": _FOUR + _STAY,
    "8+stay": _FOUR + _DIAGONALS + _STAY,
    "king": _FOUR + _DIAGONALS,
    "slippery4": _FOUR,
    "redundant": _FOUR + _FOUR,
    "4+jump": _FOUR + tuple((2 * dr, 2 * dc) for dr, dc in _FOUR),
    "knight": ((-2, 1), (-1, 2), (1, 2), (2, 1), (2, -1), (1, -2), (-1, -2), (-2, -1)),
}
"""Named move sets of :class:`GridWorldEnv`: name -> (row, column) displacement per action.

``"king"`` is Sutton & Barto's name for the eight king's moves (the same table as ``"8"``);
``"slippery4"`` is ``"4"`` with ``slip=0.2`` unless ``slip`` is given; ``"redundant"`` repeats
each of the four moves (8 actions, the control of 4); ``"4+jump"`` adds moves of two cells N, E,
S or W to the four;
``"knight"`` makes the chess knight's eight jumps.
"""

_DEFAULT_SLIP = {"slippery4": 0.2}


def _check_cell(cell, name: str, size: int) -> tuple[int, int]:
    try:
        row, col = (int(v) for v in cell)
        ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in cell)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (0 <= row < size and 0 <= col < size):
        raise ValueError(
            f"The '{name}' parameter of GridWorldEnv must be a (row, column) pair of ints in "
            f"[0, {size}). Got {cell!r} instead."
        )
    return row, col


def _check_moves(moves) -> tuple[str, tuple[tuple[int, int], ...]]:
    if isinstance(moves, str):
        check_option(moves, "moves", tuple(MOVE_SETS), owner="GridWorldEnv")
        return moves, MOVE_SETS[moves]
    try:
        table = tuple(tuple(m) for m in moves)
    except TypeError:
        table = ()
    good = bool(table) and all(
        len(m) == 2 and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in m)
        for m in table
    )
    if not good:
        raise ValueError(
            "The 'moves' parameter of GridWorldEnv must be one of "
            f"{', '.join(repr(k) for k in MOVE_SETS)} or a non-empty sequence of (row, column) "
            f"int displacements. Got {moves!r} instead."
        )
    return "custom", tuple((int(dr), int(dc)) for dr, dc in table)


class GridWorldEnv(FiniteMDPEnv):
    """An n x n gridworld with a goal, whose move set is the action set and whose M is exact.

    Parameters
    ----------
    size : int, default=5
        Side of the grid (``size * size`` cells; state ``row * size + column``).
    moves : str or sequence of (int, int), default="4"
        A name of :data:`MOVE_SETS` (``"4"``, ``"8"``, ``"4+stay"``, ``"8+stay"``, ``"king"``,
        ``"slippery4"``, ``"redundant"``, ``"4+jump"``, ``"knight"``) or a list of (row, column)
        displacements, one per action. A move that would leave the grid leaves the agent where
        it is (the border is a wall; a diagonal move does not slide along it).
    slip : float in [0, 1], optional
        With this probability a uniformly random move of the set (possibly the intended one)
        executes instead of the intended one. Default 0.2 for ``"slippery4"``, else 0.
    goal : (int, int), optional
        The goal cell, ``(size - 1, size - 1)`` by default.
    start : (int, int) or array_like of shape (size * size,), optional
        The first cell of every episode, or a distribution over cells (zero at the goal);
        uniform over the cells other than the goal by default.
    max_episode_steps : int, optional
        Truncate episodes after this many steps; ``None`` ends them only at the goal.
    spacing : float, default=10.0
        Distance between neighbouring cells in the observation plane.

    Attributes
    ----------
    transitions : ndarray of shape (size * size, n_actions, size * size)
        P(s' | s, a), the goal's row included (the grid's moves; the walk never leaves the goal).
    positions : ndarray of shape (size * size, 2)
        The observation of each cell, ``spacing * (row, column)``.
    moves : tuple of (int, int)
        The displacement of each action.
    goal_state : int
        The goal's state index.

    Raises
    ------
    TypeError, ValueError
        Bad ``size``, ``moves``, ``slip``, ``goal``, ``start`` or ``max_episode_steps`` (the
        message names the parameter).

    Notes
    -----
    Reward -1 at every step, the step that enters the goal included; entering the goal
    terminates the episode. The return is minus the episode's length, as in MountainCar-v0 and
    Acrobot-v1: it counts time to the goal whatever the move set, without a discount factor
    that a +1-at-the-goal reward would need, and move sets that reach the goal in fewer steps
    score higher.

    The observation is the cell's position in the plane, so a Voronoi tessellation with
    ``size * size`` cells recovers the states. :meth:`exact_control_information` is what
    :func:`infocontrol.measure_control` converges to with ``n_cells = size * size``: the walk
    of :func:`infocontrol.random_walk` resets at every episode end, so the states it visits as
    a source follow the renewal process "start distribution, walk until the goal (or the time
    limit), restart" (see :meth:`stationary_distribution`); the goal is never a source.

    In a deterministic move set, M_s = log(number of distinct cells the moves reach from s)
    under the uniform policy, so M <= log(n_actions) with equality only away from the border;
    redundant moves add actions but no control; slipping lowers M.

    References
    ----------
    .. [1] S. Fleer and H. Ritter, "Comparing Action Sets: Mutual Information as a Measure of
       Control", ICANN 2017, eqs. (1)-(4).
    .. [2] R. S. Sutton and A. G. Barto, "Reinforcement Learning: An Introduction", 2nd ed.,
       2018, Example 6.5 and Exercise 6.9 (gridworlds with four and king's moves).

    Examples
    --------
    >>> from infocontrol.testing import GridWorldEnv
    >>> env = GridWorldEnv(4, "8")
    >>> env.transitions.shape
    (16, 8, 16)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(2)
    >>> reward
    -1.0
    >>> m4 = GridWorldEnv(4, "4").exact_control_information()
    >>> m8 = GridWorldEnv(4, "8").exact_control_information()
    >>> bool(m4 < m8 <= np.log(8)), round(m4, 3)
    (True, 1.309)
    """

    def __init__(
        self,
        size=5,
        moves="4",
        *,
        slip=None,
        goal=None,
        start=None,
        max_episode_steps=None,
        spacing=10.0,
    ):
        size = check_int(size, "size", low=2, owner="GridWorldEnv")
        move_set, table = _check_moves(moves)
        if slip is None:
            slip = _DEFAULT_SLIP.get(move_set, 0.0)
        slip = check_float(slip, "slip", low=0.0, high=1.0, owner="GridWorldEnv")
        spacing = check_float(spacing, "spacing", low=0.0, low_open=True, owner="GridWorldEnv")
        goal = (size - 1, size - 1) if goal is None else _check_cell(goal, "goal", size)
        n_states = size * size
        goal_state = goal[0] * size + goal[1]
        initial = self._start_distribution(start, size, goal_state)

        targets = np.empty((n_states, len(table)), dtype=np.int64)
        for r in range(size):
            for c in range(size):
                for a, (dr, dc) in enumerate(table):
                    rr, cc = r + dr, c + dc
                    inside = 0 <= rr < size and 0 <= cc < size
                    targets[r * size + c, a] = rr * size + cc if inside else r * size + c
        intended = np.zeros((n_states, len(table), n_states))
        np.put_along_axis(intended, targets[..., None], 1.0, axis=2)
        P = (1.0 - slip) * intended + slip * intended.mean(axis=1, keepdims=True)
        grid = np.stack(np.meshgrid(np.arange(size), np.arange(size), indexing="ij"), -1)
        super().__init__(
            P,
            spacing * grid.reshape(-1, 2).astype(np.float64),
            initial=initial,
            max_episode_steps=max_episode_steps,
        )
        self.size, self.move_set, self.moves, self.slip = size, move_set, table, slip
        self.goal, self.goal_state, self.targets = goal, goal_state, targets

    @staticmethod
    def _start_distribution(start, size: int, goal_state: int) -> np.ndarray:
        n_states = size * size
        if start is None:
            p = np.full(n_states, 1.0 / (n_states - 1))
            p[goal_state] = 0.0
            return p
        arr = np.asarray(start)
        if arr.shape == (2,):
            row, col = _check_cell(start, "start", size)
            if row * size + col == goal_state:
                raise ValueError(
                    "The 'start' parameter of GridWorldEnv must not be the goal cell. Got "
                    f"{start!r} instead."
                )
            p = np.zeros(n_states)
            p[row * size + col] = 1.0
            return p
        try:
            p = np.asarray(start, dtype=np.float64)
        except (TypeError, ValueError):
            p = np.full(1, np.nan)
        if (
            p.shape != (n_states,)
            or not np.all(np.isfinite(p))
            or np.any(p < 0)
            or not np.isclose(p.sum(), 1.0)
            or p[goal_state] != 0
        ):
            raise ValueError(
                "The 'start' parameter of GridWorldEnv must be a (row, column) cell or a "
                f"probability vector of length {n_states} that is zero at the goal (state "
                f"{goal_state}). Got {start!r} instead."
            )
        return p / p.sum()

    def step(self, action):
        obs, _, _, truncated, info = super().step(action)
        terminated = self.state == self.goal_state
        return obs, -1.0, bool(terminated), bool(truncated), info

    def _source_chain(self, policy) -> np.ndarray:
        """P(s' | s) of the walk with the transitions into the goal cut (they end an episode)."""
        chain = np.einsum("a,sat->st", self._policy(policy), self.transitions)
        chain[:, self.goal_state] = 0.0
        chain[self.goal_state, :] = 0.0
        return chain

    def _sources(self, chain: np.ndarray) -> np.ndarray:
        """The states a walk visits as a source with positive probability (a boolean mask)."""
        reach = self.initial > 0
        limit = self.n_states if self.max_episode_steps is None else self.max_episode_steps - 1
        for _ in range(limit):
            new = reach | ((reach.astype(float) @ chain) > 0)
            if np.array_equal(new, reach):
                break
            reach = new
        return reach

    def stationary_distribution(self, policy=None) -> np.ndarray:
        """Long-run fraction of the walk's steps taken from each state (episodes reset).

        By the renewal-reward theorem: the expected visits to each state in one episode
        (start distribution d0, sub-stochastic chain Q without the transitions into the goal,
        sum_{t < T} d0 Q^t, or d0 (I - Q)^-1 without a time limit), over the expected episode
        length. The goal's entry is 0.

        Raises
        ------
        ValueError
            Without ``max_episode_steps``, some state the walk reaches cannot reach the goal
            (episodes would not end, and the walk's visits would depend on where it is stuck).
        """
        chain = self._source_chain(policy)
        if self.max_episode_steps is None:
            sources = self._sources(chain)
            can_finish = np.zeros(self.n_states, dtype=bool)
            into_goal = np.einsum("a,sat->st", self._policy(policy), self.transitions)
            can_finish[:] = into_goal[:, self.goal_state] > 0
            can_finish[self.goal_state] = False
            for _ in range(self.n_states):
                new = can_finish | ((chain @ can_finish.astype(float)) > 0)
                if np.array_equal(new, can_finish):
                    break
                can_finish = new
            stuck = np.flatnonzero(sources & ~can_finish)
            if stuck.size:
                raise ValueError(
                    f"The walk can reach state {int(stuck[0])} (and {stuck.size - 1} more) from "
                    "which the goal cannot be reached, so its episodes need not end; set "
                    "'max_episode_steps' or change 'moves', 'goal' or 'start'."
                )
            visits = np.linalg.solve(np.eye(self.n_states) - chain.T, self.initial)
            visits = np.where(sources, np.clip(visits, 0.0, None), 0.0)
        else:
            visits = np.zeros(self.n_states)
            d = self.initial.copy()
            for _ in range(self.max_episode_steps):
                visits += d
                d = d @ chain
        return visits / visits.sum()

    def exact_control_information(self, policy=None, state_weights="visits") -> float:
        """Exact expected control information (nats) of the walk that :func:`random_walk` makes.

        Parameters
        ----------
        policy : array_like of shape (n_actions,), optional
            Action probabilities of the walk (the same at every state); uniform by default.
        state_weights : {"visits", "uniform"}, default="visits"
            ``"visits"`` weights M_s by the long-run fraction of steps taken from s
            (:meth:`stationary_distribution`, episode resets included); ``"uniform"`` weights
            every state the walk visits as a source equally (the goal never is one).

        Returns
        -------
        float
            sum_s w_s M_s, eq. (4) of Fleer & Ritter (2017), in nats.
        """
        check_option(state_weights, "state_weights", ("visits", "uniform"), owner="GridWorldEnv")
        m = self.per_state_control_information(policy)
        visits = self.stationary_distribution(policy)
        if state_weights == "uniform":
            return float(m[visits > 0].mean())
        return float(visits @ m)


__all__ += ["MOVE_SETS", "GridWorldEnv"]
