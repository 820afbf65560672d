"""Action sets as Gymnasium wrappers: a Discrete index mapped to a table of base actions.

An action set is what :func:`infocontrol.measure_control` ranks: the same world, driven through
a different table of actions. :class:`DiscreteActionSet` turns any environment with a Discrete or
Box action space into one with ``Discrete(len(actions))``, so a family of action sets (different
magnitudes, numbers of actions, redundant or no-op entries, actuation noise) is a family of
wrappers around the same base environment.
"""

from __future__ import annotations

import numbers

import gymnasium as gym
import numpy as np

from infocontrol._validation import check_float

__all__ = ["DiscreteActionSet"]

_OWNER = "DiscreteActionSet"


def _seeded_stream(seed) -> np.random.Generator:
    """The noise generator of a wrapper whose environment is reset with ``seed``.

    A spawned child of ``SeedSequence(seed)``: Gymnasium seeds the environment's own generator
    with ``SeedSequence(seed)`` itself, so the two streams are independent and the environment's
    draws (initial states, its own noise) are the same whatever the wrapper's noise draws.
    """
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(1)[0])


def _check_discrete_entry(value, i: int, space: gym.spaces.Discrete) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(
            f"The 'actions' parameter of {_OWNER} must hold actions of the base action space "
            f"{space}, i.e. ints; actions[{i}] is {value!r} of type {type(value).__name__}."
        )
    if not space.contains(int(value)):
        raise ValueError(
            f"The 'actions' parameter of {_OWNER} must hold actions of the base action space "
            f"{space}, i.e. ints in [{space.start}, {space.start + space.n}); actions[{i}] is "
            f"{value!r}."
        )
    return int(value)


def _check_box_entry(value, i: int, space: gym.spaces.Box) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(
            f"The 'actions' parameter of {_OWNER} must hold actions of the base action space "
            f"{space}, i.e. numeric arrays; actions[{i}] is {value!r}."
        ) from err
    if arr.size != int(np.prod(space.shape)):
        raise ValueError(
            f"The 'actions' parameter of {_OWNER} must hold actions of shape {space.shape} "
            f"(the base action space {space}); actions[{i}] has shape {arr.shape}."
        )
    arr = arr.reshape(space.shape)
    if not np.all(np.isfinite(arr)) or np.any(arr < space.low) or np.any(arr > space.high):
        raise ValueError(
            f"The 'actions' parameter of {_OWNER} must hold finite actions within the bounds of "
            f"the base action space {space} (low={space.low.tolist()}, "
            f"high={space.high.tolist()}); actions[{i}] is {arr.tolist()}."
        )
    out = arr.astype(space.dtype)
    out.flags.writeable = False
    return out


class DiscreteActionSet(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Drive an environment through a table of actions: Discrete index ``i`` -> ``actions[i]``.

    Parameters
    ----------
    env : gymnasium.Env
        The base environment, with a ``Discrete`` or ``Box`` action space.
    actions : sequence
        The action set, one base action per index: ints of the base ``Discrete`` space, or
        arrays (or scalars, for a one-dimensional ``Box``) within the base ``Box``. Repeated
        entries make redundant actions; a zero vector (or the base's idle action) is a no-op.
    noise : float in [0, 1], default=0.0
        Actuation noise: at every step, with this probability the wrapper executes a uniformly
        random action of this set (possibly the chosen one) instead of the chosen one.
    box_noise_std : float >= 0, default=0.0
        Gaussian actuation noise on ``Box`` actions: independent N(0, std^2) added to every
        component of the executed action, which is then clipped to the base space's bounds.
        Must be 0 for a ``Discrete`` base.
    name : str, optional
        A label for the action set (kept as ``name``); by default the table itself.

    Attributes
    ----------
    actions : tuple
        The validated base actions (ints, or read-only arrays of the base space's dtype).
    noise, box_noise_std : float
        The actuation noise.
    name : str
        The action set's label.

    Raises
    ------
    TypeError
        ``env`` has neither a Discrete nor a Box action space, or an entry of ``actions`` has the
        wrong type.
    ValueError
        ``actions`` is empty, an entry lies outside the base action space (the message names the
        entry), or ``noise`` / ``box_noise_std`` is out of range.

    Notes
    -----
    Keeps Gymnasium's contract: ``reset(seed=s)`` fixes the whole trajectory, noise included.
    The noise is drawn from the wrapper's own generator, a spawned child of
    ``SeedSequence(s)`` (Gymnasium seeds the base environment's ``np_random`` with
    ``SeedSequence(s)`` itself), re-seeded only when ``reset`` gets a seed. The base
    environment's own draws (initial states, its internal noise) are therefore the same for
    every noise level and action set: common random numbers across a family. With ``noise=0``
    and ``box_noise_std=0`` no number is drawn and the wrapper is exactly the base environment
    driven with ``actions[i]``.

    ``step`` adds two keys to ``info``: ``executed_action`` (the index executed after the
    noise) and ``base_action`` (what the base environment received). Cost: one table lookup
    (and, with noise, one or two draws) per step. The wrapper pickles with its environment.

    References
    ----------
    .. [1] S. Fleer and H. Ritter, "Comparing Action Sets: Mutual Information as a Measure of
       Control", ICANN 2017, LNCS 10613, pp. 68-75 (their learner executes a random action
       with probability 0.1 "to make the learned algorithm more stable": ``noise=0.1``).

    Examples
    --------
    >>> import gymnasium as gym
    >>> import infocontrol as ic
    >>> env = ic.DiscreteActionSet(gym.make("MountainCarContinuous-v0"), [-1.0, 0.0, 0.0, 1.0])
    >>> env.action_space
    Discrete(4)
    >>> env.action_meaning(3)
    array([1.], dtype=float32)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(0)
    >>> info["executed_action"], info["base_action"]
    (0, array([-1.], dtype=float32))
    """

    def __init__(self, env, actions, *, noise=0.0, box_noise_std=0.0, name=None):
        # Recorded in env.spec, so gymnasium can rebuild the wrapped environment (check_env does).
        gym.utils.RecordConstructorArgs.__init__(
            self, actions=actions, noise=noise, box_noise_std=box_noise_std, name=name
        )
        gym.ActionWrapper.__init__(self, env)
        self.actions = self._check_actions(actions)
        self.noise = check_float(noise, "noise", low=0.0, high=1.0, owner=type(self).__name__)
        self.box_noise_std = check_float(
            box_noise_std, "box_noise_std", low=0.0, owner=type(self).__name__
        )
        if self.box_noise_std > 0 and not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError(
                f"The 'box_noise_std' parameter of {type(self).__name__} must be 0 when the base "
                f"action space is not a Box (it is {env.action_space}). Got "
                f"{self.box_noise_std!r} instead; use 'noise' for Discrete actions."
            )
        if name is not None and not isinstance(name, str):
            raise TypeError(
                f"The 'name' parameter of {type(self).__name__} must be a str or None. Got "
                f"{name!r} of type {type(name).__name__} instead."
            )
        self.name = name if name is not None else self._default_name()
        self.action_space = gym.spaces.Discrete(len(self.actions))
        self._noise_rng: np.random.Generator | None = None

    # -- the table ------------------------------------------------------------------------------
    def _check_actions(self, actions) -> tuple:
        space = self.env.action_space
        if not isinstance(space, (gym.spaces.Discrete, gym.spaces.Box)):
            raise TypeError(
                f"The 'env' parameter of {_OWNER} must have a Discrete or Box action space. "
                f"Got {space!r} instead."
            )
        entries = _as_entries(actions, type(self).__name__)
        if isinstance(space, gym.spaces.Discrete):
            return tuple(_check_discrete_entry(v, i, space) for i, v in enumerate(entries))
        return tuple(_check_box_entry(v, i, space) for i, v in enumerate(entries))

    def _default_name(self) -> str:
        values = [
            (a.item() if a.size == 1 else a.tolist()) if isinstance(a, np.ndarray) else a
            for a in self.actions
        ]
        return str(values)

    @property
    def n_actions(self) -> int:
        """Number of actions of the set (``action_space.n``)."""
        return len(self.actions)

    def action_meaning(self, index):
        """The base action of index ``index`` (a copy), without noise."""
        index = self._check_index(index)
        value = self.actions[index]
        return value.copy() if isinstance(value, np.ndarray) else value

    # -- stepping -------------------------------------------------------------------------------
    def _check_index(self, action) -> int:
        if (
            isinstance(action, (bool, np.bool_))
            or not isinstance(action, numbers.Integral)
            or not 0 <= int(action) < len(self.actions)
        ):
            raise ValueError(
                f"The action of {type(self).__name__} must be an int in [0, {len(self.actions)}). "
                f"Got {action!r} instead."
            )
        return int(action)

    def _rng(self) -> np.random.Generator:
        if self._noise_rng is None:  # stepped before any reset: unseeded, as Gymnasium does
            self._noise_rng = _seeded_stream(None)
        return self._noise_rng

    def _executed_index(self, action) -> int:
        index = self._check_index(action)
        if self.noise > 0:
            rng = self._rng()
            if rng.random() < self.noise:
                index = int(rng.integers(len(self.actions)))
        return index

    def _base_action(self, index: int):
        value = self.actions[index]
        if self.box_noise_std > 0:
            space = self.env.action_space
            noisy = value + self._rng().normal(0.0, self.box_noise_std, size=value.shape)
            return np.clip(noisy, space.low, space.high).astype(space.dtype)
        return value.copy() if isinstance(value, np.ndarray) else value

    def _step_base(self, base_action):
        return self.env.step(base_action)

    def action(self, action):
        """The base action executed for ``action`` (draws the actuation noise, as ``step`` does)."""
        return self._base_action(self._executed_index(action))

    def reset(self, *, seed=None, options=None):
        """Reset the base environment; a ``seed`` also re-seeds the actuation noise."""
        if seed is not None or self._noise_rng is None:
            self._noise_rng = _seeded_stream(seed)
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        """Execute ``actions[action]`` (or a noisy replacement) on the base environment."""
        index = self._executed_index(action)
        base_action = self._base_action(index)
        obs, reward, terminated, truncated, info = self._step_base(base_action)
        info = dict(info, executed_action=index, base_action=base_action)
        return obs, reward, terminated, truncated, info


def _as_entries(actions, owner: str, name: str = "actions") -> list:
    if isinstance(actions, (str, bytes)) or not hasattr(actions, "__len__"):
        raise TypeError(
            f"The '{name}' parameter of {owner} must be a non-empty sequence. Got {actions!r} "
            f"of type {type(actions).__name__} instead."
        )
    entries = list(actions)
    if not entries:
        raise ValueError(
            f"The '{name}' parameter of {owner} must be a non-empty sequence. Got an empty "
            "sequence instead."
        )
    return entries
