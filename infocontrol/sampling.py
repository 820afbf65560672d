"""Collect (s, a, s') transitions from any Gymnasium environment with a Discrete action space."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from infocontrol._random import as_generator
from infocontrol._validation import check_int

__all__ = ["Transitions", "random_walk"]


@dataclass(frozen=True)
class Transitions:
    """Transitions collected by :func:`random_walk`, one row per step.

    Attributes
    ----------
    observations : ndarray of shape (n_transitions, n_features), float64
        Flattened observation before each step.
    actions : ndarray of shape (n_transitions,), int64
        Action index in [0, n_actions) (``action_space.start`` subtracted).
    next_observations : ndarray of shape (n_transitions, n_features), float64
        Observation returned by the step (at an episode's end: its final observation, before
        the reset).
    terminated, truncated : ndarray of shape (n_transitions,), bool
        Gymnasium's episode-end flags of each step.
    rewards : ndarray of shape (n_transitions,), float64
        Reward of each step.
    episodes : ndarray of shape (n_transitions,), int64
        Episode index of each step (0, 1, ...).
    n_actions : int
        Size of the Discrete action space.
    """

    observations: np.ndarray
    actions: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    rewards: np.ndarray
    episodes: np.ndarray
    n_actions: int

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def n_episodes(self) -> int:
        """Number of episodes begun (the last one may be unfinished)."""
        return int(self.episodes[-1]) + 1 if len(self) else 0

    def exact_labels(self) -> tuple[np.ndarray, np.ndarray]:
        """Integer state labels of the observations, one label per distinct observation.

        For discrete observations (a ``Discrete`` or ``MultiDiscrete`` space, or a grid world
        whose Box observations repeat), these are the states themselves: no tessellation and
        no ``n_cells`` to choose. They go straight into :func:`infocontrol.control_information`.

        Returns
        -------
        states, next_states : ndarray of shape (n_transitions,), int64
            Labels of ``observations`` and ``next_observations``, on one scale.

        Notes
        -----
        The rule: a single column of whole numbers in [0, 2**62) (a ``Discrete`` space's
        observations, with ``start`` 0) is its own label, so that label ``s`` is the
        environment's state ``s``. Otherwise (several columns, negative or fractional values)
        the label of a row is its index among the distinct rows of ``observations`` and
        ``next_observations`` together, in lexicographic order (0.0 and -0.0 are one value).
        Cost O(N log N) for N transitions; memory O(N x n_features).

        Examples
        --------
        >>> import gymnasium as gym
        >>> import infocontrol as ic
        >>> tr = ic.random_walk(gym.make("FrozenLake-v1"), 200, rng=0)
        >>> s, s_next = tr.exact_labels()    # FrozenLake's 16 cells, as they are
        >>> s.dtype.name, bool(s.max() < 16), bool((s[1:] == s_next[:-1]).mean() > 0.5)
        ('int64', True, True)
        """
        return _exact_labels(self.observations, self.next_observations)


def _exact_labels(observations, next_observations) -> tuple[np.ndarray, np.ndarray]:
    """Integer labels of two arrays of observation rows (see :meth:`Transitions.exact_labels`)."""
    obs = np.asarray(observations, dtype=np.float64)
    nxt = np.asarray(next_observations, dtype=np.float64)
    n = obs.shape[0]
    rows = np.vstack([obs.reshape(n, -1), nxt.reshape(nxt.shape[0], -1)]) + 0.0  # -0.0 -> 0.0
    if rows.shape[1] == 1:
        column = rows[:, 0]
        if column.size and column.min() >= 0 and column.max() < 2.0**62:
            if np.all(column == np.floor(column)):
                labels = column.astype(np.int64)
                return np.ascontiguousarray(labels[:n]), np.ascontiguousarray(labels[n:])
    codes = np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)
    return np.ascontiguousarray(codes[:n]), np.ascontiguousarray(codes[n:])


def _n_distinct_rows(rows: np.ndarray) -> int:
    """Number of distinct rows of a 2-D float array (0.0 and -0.0 are one value)."""
    rows = np.ascontiguousarray(np.asarray(rows, dtype=np.float64) + 0.0)
    if rows.shape[0] == 0:
        return 0
    view = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1])))
    return int(np.unique(view).size)


def _discrete_size(env) -> tuple[int, int]:
    from gymnasium.spaces import Discrete

    space = getattr(env, "action_space", None)
    if not isinstance(space, Discrete):
        raise TypeError(
            "'env' must have a gymnasium.spaces.Discrete action space; got "
            f"{type(space).__name__ if space is not None else 'no action_space'} "
            f"({space!r}). Wrap continuous actions in a discrete set first."
        )
    return int(space.n), int(space.start)


def _check_policy(policy, n_actions: int) -> np.ndarray | None:
    if policy is None:
        return None
    p = np.asarray(policy, dtype=np.float64)
    if p.shape != (n_actions,):
        raise ValueError(
            f"'policy' must be a probability vector of length n_actions={n_actions}; got shape "
            f"{p.shape}."
        )
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise ValueError("'policy' must hold finite, non-negative probabilities.")
    if not np.isclose(p.sum(), 1.0, rtol=0, atol=1e-9):
        raise ValueError(f"'policy' must sum to 1; it sums to {p.sum()!r}.")
    return p / p.sum()


def _flat(obs, step: int | None = None, *, owner: str | None = None) -> np.ndarray:
    """``obs`` as a flat float64 array; a non-numeric or non-finite observation is refused,
    naming the step of the walk or the function (``owner``) that met it."""
    who = f"The environment of {owner}" if owner else "The environment"
    at = "" if step is None else f" at step {step}"
    try:
        arr = np.asarray(obs, dtype=np.float64).ravel()
    except (TypeError, ValueError) as err:
        raise TypeError(
            f"{who} returned an observation that is not numeric{at}: {obs!r}. Flatten "
            "dict/tuple observations with gymnasium.wrappers.FlattenObservation."
        ) from err
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{who} returned a NaN or infinite observation{at}: {arr}.")
    return arr


def lean_step_into(env, n_obs: int):
    """The environment's ``step_into(action, out) -> (reward, terminated, truncated)`` if it
    offers one for flat observations of ``n_obs`` values, else None (use ``step``).

    ``step_into`` is :meth:`step` without the info dict, writing the observation into a
    preallocated float64 array (``domains.mediated.MediatedInteractionEnv`` has one). It is
    used only on an unwrapped environment: a wrapper (time limit, observation transform) that
    forwarded the attribute would otherwise be bypassed.
    """
    step_into = getattr(env, "step_into", None)
    shape = getattr(getattr(env, "observation_space", None), "shape", None)
    if not callable(step_into) or getattr(env, "unwrapped", env) is not env:
        return None
    return step_into if shape is not None and tuple(shape) == (n_obs,) else None


def lean_noops(env, n_obs: int):
    """The environment's ``(noop_table, noop_commit)`` if it offers the no-op table
    (``infocontrol._lean``) on top of a lean ``step_into`` (:func:`lean_step_into`), else None.

    With it, the learner's compiled loop and :func:`random_walk`'s make the environment's
    table steps themselves (``infocontrol._kernels.lean``: no-ops, and the environment's
    compiled step if it has one); ``domains.mediated.MediatedInteractionEnv`` offers it.
    """
    if lean_step_into(env, n_obs) is None:
        return None
    table, commit = getattr(env, "noop_table", None), getattr(env, "noop_commit", None)
    return (table, commit) if callable(table) and callable(commit) else None


def random_walk(env, n_transitions, *, policy=None, rng=None, progress=False) -> Transitions:
    """Walk a Gymnasium environment with random actions and record every transition.

    Parameters
    ----------
    env : gymnasium.Env
        Any environment with the Gymnasium ``reset``/``step`` contract and a ``Discrete``
        action space. Observations are flattened to float64 vectors.
    n_transitions : int
        Number of (s, a, s') transitions to record (steps, over as many episodes as needed).
    policy : array_like of shape (n_actions,), optional
        Probability of each action at every step; uniform by default.
    rng : None, int, SeedSequence or Generator, optional
        Draws the actions and the seed of the first ``reset`` (later resets continue the
        environment's own generator, as Gymnasium intends), so a seed fixes the whole walk.
    progress : bool, default=False
        Show a tqdm progress bar over the steps.

    Returns
    -------
    Transitions
        ``observations``, ``actions``, ``next_observations``, ``terminated``, ``truncated``,
        plus ``rewards`` and ``episodes``; :meth:`Transitions.exact_labels` gives integer
        state labels for discrete observations (``Discrete``: the states themselves).

    Raises
    ------
    TypeError
        A non-Discrete action space, or non-numeric observations.
    ValueError
        NaN or infinite observations (naming the step), a bad ``n_transitions`` or ``policy``.

    Notes
    -----
    The environment is reset whenever a step terminates or truncates; the transition into the
    final state is kept (its ``next_observations`` row is the final observation). Cost: one
    ``env.step`` per transition plus O(n_features) copying; memory 2 x n_transitions x
    n_features float64. The environment is not closed. An unwrapped environment with a lean
    ``step_into`` (``lean_step_into``) is stepped through it; one that also offers the step
    table (``lean_noops``, ``infocontrol._lean``) has its runs of table steps made in a
    compiled loop (``infocontrol._kernels.lean.walk``): the same transitions, bit for bit.

    Examples
    --------
    >>> import gymnasium as gym
    >>> import infocontrol as ic
    >>> tr = ic.random_walk(gym.make("CartPole-v1"), 500, rng=0)
    >>> tr.observations.shape, tr.actions.dtype.name, len(tr)
    ((500, 4), 'int64', 500)
    >>> bool(tr.terminated.any())
    True

    Discrete observations are labelled exactly, ready for :func:`infocontrol.control_information`:

    >>> import numpy as np
    >>> taxi = ic.random_walk(gym.make("Taxi-v4"), 2000, rng=0)
    >>> s, s_next = taxi.exact_labels()
    >>> ci = ic.control_information(s, taxi.actions, s_next)
    >>> bool(0 < ci.expected < np.log(6)), ci.n_states_visited <= 500
    (True, True)
    """
    n = check_int(n_transitions, "n_transitions", low=1)
    n_actions, start = _discrete_size(env)
    p = _check_policy(policy, n_actions)
    gen = as_generator(rng, "random_walk")
    reset_seed = int(gen.integers(2**32))
    actions = gen.choice(n_actions, size=n, p=p).astype(np.int64)

    obs, _ = env.reset(seed=reset_seed)
    obs = _flat(obs, 0)
    observations = np.empty((n, obs.size))
    next_observations = np.empty((n, obs.size))
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    rewards = np.zeros(n)
    episodes = np.zeros(n, dtype=np.int64)
    episode = 0
    # The lean path writes each next observation straight into its row (checked like any);
    # with the environment's step table, runs of steps are made in the compiled walk.
    step_into = lean_step_into(env, obs.size)
    table = lean_noops(env, obs.size)
    if table is not None:
        from infocontrol._kernels.lean import walk

        flags = np.zeros(n, dtype=np.int64)
    with tqdm(total=n, disable=not progress, desc="random walk", leave=False) as bar:
        t, in_kernel = 0, table is not None
        while t < n:
            observations[t] = obs
            if in_kernel:
                ftab, itab = table[0]()
                stop = walk(actions, start, t, n, ftab, itab, observations, next_observations,
                            rewards, flags)  # fmt: skip
                table[1]()
                if stop > t:
                    bad = ~np.isfinite(next_observations[t:stop]).all(axis=1)
                    if bad.any():
                        first = t + int(np.argmax(bad))
                        _flat(next_observations[first], first + 1)
                    terminated[t:stop] = flags[t:stop] & 1 != 0
                    truncated[t:stop] = flags[t:stop] & 2 != 0
                    episodes[t:stop] = episode
                    bar.update(stop - t)
                    t = stop
                    if flags[t - 1]:
                        episode += 1
                        obs = _flat(env.reset()[0], t)
                    else:  # the next step is one for the environment's Python
                        obs, in_kernel = next_observations[t - 1], False
                    continue
            in_kernel = table is not None
            if step_into is not None:
                nxt = next_observations[t]
                reward, term, trunc = step_into(start + int(actions[t]), nxt)
                nxt = _flat(nxt, t + 1)
            else:
                nxt, reward, term, trunc, _ = env.step(start + int(actions[t]))
                nxt = _flat(nxt, t + 1)
            if nxt.size != obs.size:
                raise ValueError(
                    f"The environment's observation changed size from {obs.size} to {nxt.size} at "
                    f"step {t + 1}."
                )
            next_observations[t] = nxt
            rewards[t] = float(reward)
            terminated[t] = bool(term)
            truncated[t] = bool(trunc)
            episodes[t] = episode
            if term or trunc:
                episode += 1
                nxt, _ = env.reset()
                nxt = _flat(nxt, t + 1)
            obs = nxt
            t += 1
            bar.update(1)
    return Transitions(
        observations=observations,
        actions=actions,
        next_observations=next_observations,
        terminated=terminated,
        truncated=truncated,
        rewards=rewards,
        episodes=episodes,
        n_actions=n_actions,
    )
