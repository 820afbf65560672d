"""Families of action sets on Gymnasium's classic-control environments.

Each factory returns a fresh environment whose ``Discrete`` action ``i`` applies the ``i``-th
entry of a table of forces or torques: CartPole-v1 (signed forces, N), Acrobot-v1 (torques on the
second joint, N m), MountainCar-v0 (forces in units of its own 0.001) and
MountainCarContinuous-v0 (through :class:`infocontrol.DiscreteActionSet`, forces in its action
units). The standard table of each reproduces the original environment bit for bit.

:data:`ACTION_SET_FAMILIES` proposes action sets per domain that differ in magnitude, number of
actions, redundant or no-op actions and actuation noise; :func:`action_set_factories` turns a
domain's family into the picklable factories :func:`infocontrol.rank_action_sets` takes. The core
``infocontrol`` package never imports this module.
"""

from __future__ import annotations

import functools
import numbers

import gymnasium as gym
import numpy as np

from infocontrol._validation import check_float, check_int, check_option
from infocontrol.action_sets import DiscreteActionSet, _as_entries

__all__ = [
    "ACTION_SET_FAMILIES",
    "FACTORIES",
    "ParameterActionSet",
    "TimeCost",
    "action_set_factories",
    "action_set_factory",
    "make_acrobot",
    "make_cartpole",
    "make_mountain_car",
    "make_mountain_car_continuous",
]

_MISSING = object()


def _identity(value):
    return value


def _single_entry_list(value):
    """Acrobot reads ``AVAIL_TORQUE[a]``: a one-entry table and base action 0 apply ``value``."""
    return [value]


def _mountain_car_force(value):
    """MountainCar-v0 applies ``(action - 1) * force`` with force 0.001: ``value`` in its units."""
    return value * 0.001


def _check_values(values, name: str, owner: str, *, low=None, high=None) -> tuple[float, ...]:
    """A non-empty table of finite numbers (in [low, high] if given), as a tuple of floats."""
    bounds = "" if low is None else f" in [{low}, {high}]"
    out = []
    for i, value in enumerate(_as_entries(values, owner, name=name)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise TypeError(
                f"The '{name}' parameter of {owner} must be a sequence of numbers{bounds}; "
                f"{name}[{i}] is {value!r} of type {type(value).__name__}."
            )
        if not np.isfinite(value) or (low is not None and not low <= value <= high):
            raise ValueError(
                f"The '{name}' parameter of {owner} must be a sequence of finite numbers"
                f"{bounds}; {name}[{i}] is {value!r}."
            )
        out.append(float(value))
    return tuple(out)


class ParameterActionSet(DiscreteActionSet):
    """Action ``i`` sets an attribute of the unwrapped environment, then steps one base action.

    For environments whose physics reads a parameter at every step (CartPole's ``force_mag``,
    Acrobot's ``AVAIL_TORQUE``, MountainCar's ``force``) but whose action space offers only a
    few fixed choices: before each step the wrapper sets ``env.unwrapped.<attribute> =
    encode(values[i])``, steps ``base_action``, and restores the attribute afterwards, so the base
    environment is left as it was between steps.

    Parameters
    ----------
    env : gymnasium.Env
        The base environment.
    values : sequence of float
        One physical value (force, torque, ...) per action; repeated values are redundant
        actions, a 0 is a no-op.
    attribute : str
        The attribute of ``env.unwrapped`` the physics reads.
    base_action : int
        The base action that makes the physics apply the attribute as it is.
    encode : callable, optional
        Maps a value to what is stored in the attribute (a module-level function, so the wrapper
        pickles); identity by default.
    settings : dict, optional
        Attributes of ``env.unwrapped`` set once at construction (e.g. Acrobot's
        ``torque_noise_max``); recorded in ``env.spec`` with the other arguments.
    noise : float in [0, 1], default=0.0
        Probability of executing a uniformly random action of this set instead of the chosen one
        (see :class:`infocontrol.DiscreteActionSet`).
    name : str, optional
        The action set's label.

    Raises
    ------
    TypeError, ValueError
        ``values`` is not a non-empty sequence of finite numbers, ``attribute`` is not an
        attribute of the unwrapped environment, ``base_action`` is not in its action space, or
        ``noise`` is out of range; each message names the parameter.

    Notes
    -----
    ``action_meaning(i)`` and ``info["base_action"]`` give the physical value, not the base
    action (which is always ``base_action``). The attribute is set and restored inside
    ``step`` (try/finally), so stepping the base environment directly still behaves as the
    original (``settings``, by contrast, stay set).

    Examples
    --------
    >>> import gymnasium as gym
    >>> from domains.classic import ParameterActionSet
    >>> env = ParameterActionSet(gym.make("CartPole-v1"), [-10.0, 0.0, 10.0],
    ...                          attribute="force_mag", base_action=1)
    >>> env.action_space, env.action_meaning(1)
    (Discrete(3), 0.0)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(1)  # no push at all
    >>> env.unwrapped.force_mag  # restored after the step
    10.0
    """

    def __init__(
        self,
        env,
        values,
        *,
        attribute,
        base_action,
        encode=None,
        settings=None,
        noise=0.0,
        name=None,
    ):
        # Recorded first, so env.spec holds this class's arguments (the first record wins).
        gym.utils.RecordConstructorArgs.__init__(
            self, values=values, attribute=attribute, base_action=base_action, encode=encode,
            settings=settings, noise=noise, name=name,
        )  # fmt: skip
        owner = type(self).__name__
        if not isinstance(attribute, str) or not hasattr(env.unwrapped, attribute):
            raise ValueError(
                f"The 'attribute' parameter of {owner} must name an attribute of the unwrapped "
                f"environment {env.unwrapped}. Got {attribute!r} instead."
            )
        if not env.action_space.contains(base_action):
            raise ValueError(
                f"The 'base_action' parameter of {owner} must be in the base action space "
                f"{env.action_space}. Got {base_action!r} instead."
            )
        if encode is not None and not callable(encode):
            raise TypeError(
                f"The 'encode' parameter of {owner} must be callable or None. Got "
                f"{type(encode).__name__} instead."
            )
        settings = {} if settings is None else dict(settings)
        for key in settings:
            if not isinstance(key, str) or not hasattr(env.unwrapped, key):
                raise ValueError(
                    f"The 'settings' parameter of {owner} must map attributes of the unwrapped "
                    f"environment {env.unwrapped} to values. Got the key {key!r} instead."
                )
        self.attribute = attribute
        self.base_action = base_action
        self.encode = _identity if encode is None else encode
        self.settings = settings
        super().__init__(env, values, noise=noise, name=name)
        for key, value in settings.items():
            setattr(env.unwrapped, key, value)

    def _check_actions(self, actions) -> tuple:
        return _check_values(actions, "values", type(self).__name__)

    def _step_base(self, base_action):
        unwrapped = self.env.unwrapped
        saved = unwrapped.__dict__.get(self.attribute, _MISSING)
        setattr(unwrapped, self.attribute, self.encode(base_action))
        try:
            return self.env.step(self.base_action)
        finally:
            if saved is _MISSING:  # it was a class attribute: uncover it again
                delattr(unwrapped, self.attribute)
            else:
                setattr(unwrapped, self.attribute, saved)


class TimeCost(gym.RewardWrapper, gym.utils.RecordConstructorArgs):
    """Reward -1 at every step, the step that reaches the goal included (as MountainCar-v0).

    The return is then minus the episode's length, whatever the actions cost: returns compare
    across action sets whose energy costs differ (MountainCarContinuous-v0 charges
    0.1 * force^2 per step and pays +100 at the goal, which would favour weak action sets).

    Examples
    --------
    >>> import gymnasium as gym
    >>> from domains.classic import TimeCost
    >>> env = TimeCost(gym.make("MountainCarContinuous-v0"))
    >>> _ = env.reset(seed=0)
    >>> float(env.step(np.array([1.0], dtype=np.float32))[1])
    -1.0
    """

    def __init__(self, env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.RewardWrapper.__init__(self, env)

    def reward(self, reward):
        """-1.0, whatever the base reward."""
        return -1.0


_SHARED_DOC = {
    "noise": "noise : float in [0, 1], default=0.0\n        Probability of executing a uniformly "
    "random action of the set instead of the chosen one\n        (see "
    ":class:`infocontrol.DiscreteActionSet`).",
    "name": "name : str, optional\n        Label of the action set (the env's ``name``).",
}


def _shared_doc(func):
    """Fill in the parameters every factory shares, written once."""
    for key, text in _SHARED_DOC.items():
        func.__doc__ = func.__doc__.replace("{" + key + "}", text)
    return func


def _make(env_id: str, max_episode_steps, owner: str, noise):
    check_float(noise, "noise", low=0.0, high=1.0, owner=owner)
    max_episode_steps = check_int(max_episode_steps, "max_episode_steps", low=1, owner=owner)
    return gym.make(env_id, max_episode_steps=max_episode_steps)


@_shared_doc
def make_cartpole(forces, *, noise=0.0, max_episode_steps=500, name=None) -> ParameterActionSet:
    """CartPole-v1 with a table of signed forces on the cart.

    Parameters
    ----------
    forces : sequence of float
        Force of each action in N (positive pushes right); CartPole-v1 is ``(-10.0, 10.0)``.
        A 0 is a no-op, repeated entries are redundant actions.
    {noise}
    max_episode_steps : int, default=500
        Time limit (CartPole-v1's).
    {name}

    Returns
    -------
    ParameterActionSet
        A fresh environment with ``Discrete(len(forces))`` actions.

    Raises
    ------
    TypeError, ValueError
        Bad ``forces``, ``noise`` or ``max_episode_steps`` (the message names it).

    Notes
    -----
    CartPole computes ``force = force_mag if action == 1 else -force_mag``: the wrapper sets
    ``force_mag = forces[i]`` and steps action 1, so any signed force (zero included) is applied
    through CartPole's own equations. Rewards (+1 per step), termination and observations are
    CartPole-v1's; ``(-10.0, 10.0)`` reproduces it bit for bit.

    Examples
    --------
    >>> from domains.classic import make_cartpole
    >>> env = make_cartpole([-10.0, 0.0, 10.0])
    >>> env.action_space
    Discrete(3)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (4,)
    """
    forces = _check_values(forces, "forces", "make_cartpole")
    env = _make("CartPole-v1", max_episode_steps, "make_cartpole", noise)
    return ParameterActionSet(
        env, forces, attribute="force_mag", base_action=1, noise=noise, name=name
    )


@_shared_doc
def make_acrobot(
    torques, *, noise=0.0, torque_noise_max=0.0, max_episode_steps=500, name=None
) -> ParameterActionSet:
    """Acrobot-v1 with a table of torques on the joint between the links.

    Parameters
    ----------
    torques : sequence of float
        Torque of each action in N m; Acrobot-v1 is ``(-1.0, 0.0, 1.0)``.
    {noise}
    torque_noise_max : float >= 0, default=0.0
        Acrobot's own actuation noise: uniform noise in [-max, max] added to every torque.
    max_episode_steps : int, default=500
        Time limit (Acrobot-v1's).
    {name}

    Returns
    -------
    ParameterActionSet
        A fresh environment with ``Discrete(len(torques))`` actions.

    Raises
    ------
    TypeError, ValueError
        Bad ``torques``, ``noise``, ``torque_noise_max`` or ``max_episode_steps``.

    Notes
    -----
    Acrobot applies ``AVAIL_TORQUE[a]``; the wrapper sets the instance's ``AVAIL_TORQUE`` to the
    one-entry table ``[torques[i]]`` and steps action 0. Rewards (-1 per step, 0 at the goal) and
    observations are Acrobot-v1's; ``(-1.0, 0.0, 1.0)`` reproduces it bit for bit. Acrobot's
    ``torque_noise_max`` draws from the environment's ``np_random``.

    Examples
    --------
    >>> from domains.classic import make_acrobot
    >>> env = make_acrobot([-1.0, 1.0])
    >>> env.action_space, env.action_meaning(1)
    (Discrete(2), 1.0)
    """
    torques = _check_values(torques, "torques", "make_acrobot")
    torque_noise_max = check_float(
        torque_noise_max, "torque_noise_max", low=0.0, owner="make_acrobot"
    )
    env = _make("Acrobot-v1", max_episode_steps, "make_acrobot", noise)
    settings = {"torque_noise_max": torque_noise_max} if torque_noise_max > 0 else None
    return ParameterActionSet(
        env,
        torques,
        attribute="AVAIL_TORQUE",
        base_action=0,
        encode=_single_entry_list,
        settings=settings,
        noise=noise,
        name=name,
    )


@_shared_doc
def make_mountain_car(forces, *, noise=0.0, max_episode_steps=200, name=None):
    """MountainCar-v0 with a table of forces, in units of its force (0.001).

    Parameters
    ----------
    forces : sequence of float
        Force of each action as a multiple of MountainCar-v0's 0.001 (positive pushes right);
        MountainCar-v0 is ``(-1.0, 0.0, 1.0)``.
    {noise}
    max_episode_steps : int, default=200
        Time limit (MountainCar-v0's; Sutton & Barto's experiments use a much longer one).
    {name}

    Returns
    -------
    ParameterActionSet
        A fresh environment with ``Discrete(len(forces))`` actions.

    Raises
    ------
    TypeError, ValueError
        Bad ``forces``, ``noise`` or ``max_episode_steps``.

    Notes
    -----
    MountainCar-v0 adds ``(action - 1) * force`` to the velocity; the wrapper sets ``force =
    0.001 * forces[i]`` and steps action 2. Rewards (-1 per step), goal (0.5) and observations are
    MountainCar-v0's, for every table, so returns compare across action sets and Sutton &
    Barto's learner settings apply; ``(-1.0, 0.0, 1.0)`` reproduces it bit for bit.

    Examples
    --------
    >>> from domains.classic import make_mountain_car
    >>> env = make_mountain_car([-1.0, 0.0, 0.0, 0.0, 1.0])
    >>> env.action_space
    Discrete(5)
    """
    forces = _check_values(forces, "forces", "make_mountain_car")
    env = _make("MountainCar-v0", max_episode_steps, "make_mountain_car", noise)
    return ParameterActionSet(
        env, forces, attribute="force", base_action=2, encode=_mountain_car_force, noise=noise,
        name=name,
    )  # fmt: skip


@_shared_doc
def make_mountain_car_continuous(
    forces,
    *,
    noise=0.0,
    box_noise_std=0.0,
    reward="time",
    max_episode_steps=999,
    name=None,
) -> DiscreteActionSet:
    """MountainCarContinuous-v0 through a table of forces in its action units, [-1, 1].

    Parameters
    ----------
    forces : sequence of float
        Force of each action (the continuous env's action; it multiplies ``power = 0.0015``).
    {noise}
    box_noise_std : float >= 0, default=0.0
        Gaussian noise on the executed force, clipped to [-1, 1].
    reward : {"time", "original"}, default="time"
        ``"time"``: -1 per step as in MountainCar-v0 (:class:`TimeCost`), so returns (minus
        the episode length) compare across action sets whose energy costs differ.
        ``"original"``: the continuous env's +100 at the goal minus 0.1 * force^2 per step.
    max_episode_steps : int, default=999
        Time limit (MountainCarContinuous-v0's).
    {name}

    Returns
    -------
    DiscreteActionSet
        A fresh environment with ``Discrete(len(forces))`` actions.

    Raises
    ------
    TypeError, ValueError
        Bad ``forces`` (outside [-1, 1]), ``noise``, ``box_noise_std``, ``reward`` or
        ``max_episode_steps``.

    Notes
    -----
    The dynamics are the continuous env's (``power`` 0.0015, goal at 0.45, state rounded to
    float32 every step), not MountainCar-v0's; see :func:`make_mountain_car` for those. The
    observations of ``(-1.0, 0.0, 1.0)`` are the continuous env's driven with those actions,
    bit for bit.

    Examples
    --------
    >>> from domains.classic import make_mountain_car_continuous
    >>> env = make_mountain_car_continuous([-0.5, 0.0, 0.5])
    >>> obs, info = env.reset(seed=0)
    >>> float(env.step(2)[1])
    -1.0
    """
    owner = "make_mountain_car_continuous"
    forces = _check_values(forces, "forces", owner, low=-1.0, high=1.0)
    check_option(reward, "reward", ("time", "original"), owner=owner)
    env = _make("MountainCarContinuous-v0", max_episode_steps, owner, noise)
    if reward == "time":
        env = TimeCost(env)
    return DiscreteActionSet(env, forces, noise=noise, box_noise_std=box_noise_std, name=name)


FACTORIES = {
    "cartpole": make_cartpole,
    "acrobot": make_acrobot,
    "mountain_car": make_mountain_car,
    "mountain_car_continuous": make_mountain_car_continuous,
}
"""Domain name -> factory of :data:`ACTION_SET_FAMILIES`."""

_MC_FAMILY = {
    "standard": {"forces": (-1.0, 0.0, 1.0)},
    "bang_bang": {"forces": (-1.0, 1.0)},
    "half": {"forces": (-0.5, 0.0, 0.5)},
    "quarter": {"forces": (-0.25, 0.0, 0.25)},
    "five": {"forces": (-1.0, -0.5, 0.0, 0.5, 1.0)},
    "idle_heavy": {"forces": (-1.0, 0.0, 0.0, 0.0, 1.0)},
    "redundant": {"forces": (-1.0, -1.0, 0.0, 1.0, 1.0)},
    "noisy": {"forces": (-1.0, 0.0, 1.0), "noise": 0.3},
    "left_only": {"forces": (-1.0, 0.0)},
}

ACTION_SET_FAMILIES = {
    "cartpole": {
        "standard": {"forces": (-10.0, 10.0)},
        "with_zero": {"forces": (-10.0, 0.0, 10.0)},
        "weak": {"forces": (-5.0, 5.0)},
        "weakest": {"forces": (-2.5, 2.5)},
        "strong": {"forces": (-20.0, 20.0)},
        "five": {"forces": (-10.0, -5.0, 0.0, 5.0, 10.0)},
        "idle_heavy": {"forces": (-10.0, 0.0, 0.0, 0.0, 10.0)},
        "redundant": {"forces": (-10.0, -10.0, 10.0, 10.0)},
        "noisy": {"forces": (-10.0, 10.0), "noise": 0.3},
        "left_only": {"forces": (-10.0, 0.0)},
    },
    "acrobot": {
        "standard": {"torques": (-1.0, 0.0, 1.0)},
        "bang_bang": {"torques": (-1.0, 1.0)},
        "half": {"torques": (-0.5, 0.0, 0.5)},
        "quarter": {"torques": (-0.25, 0.0, 0.25)},
        "strong": {"torques": (-2.0, 0.0, 2.0)},
        "five": {"torques": (-1.0, -0.5, 0.0, 0.5, 1.0)},
        "idle_heavy": {"torques": (-1.0, 0.0, 0.0, 0.0, 1.0)},
        "redundant": {"torques": (-1.0, -1.0, 0.0, 1.0, 1.0)},
        "noisy": {"torques": (-1.0, 0.0, 1.0), "noise": 0.3},
        "torque_noise": {"torques": (-1.0, 0.0, 1.0), "torque_noise_max": 0.5},
    },
    "mountain_car": dict(_MC_FAMILY),
    "mountain_car_continuous": {
        **_MC_FAMILY,
        "gaussian_noise": {"forces": (-1.0, 0.0, 1.0), "box_noise_std": 0.5},
    },
}
"""Proposed action sets: domain -> action-set name -> keyword arguments of its factory.

A proposal, not the study's list (the pre-registration fixes that). Every domain has its
original table as ``"standard"``; the others vary the magnitude (``weak``, ``half``,
``quarter``, ``strong``), the number of actions (``bang_bang``, ``with_zero``, ``five``),
redundant and no-op actions (``redundant``, ``idle_heavy``), actuation noise (``noisy``: a
uniformly random action of the set 30% of the time; ``torque_noise``, ``gaussian_noise``: noise
on the value itself) and one-sided control (``left_only``, which no magnitude fixes).
"""


def action_set_factory(domain, name):
    """A picklable factory (``functools.partial``) of one action set of the registry.

    Parameters
    ----------
    domain : str
        A key of :data:`ACTION_SET_FAMILIES` (``"cartpole"``, ``"acrobot"``,
        ``"mountain_car"``, ``"mountain_car_continuous"``).
    name : str
        An action set of that domain.

    Returns
    -------
    functools.partial
        Calls the domain's factory with the registered keyword arguments and ``name``.

    Raises
    ------
    ValueError
        An unknown domain or action set (the message lists the valid ones).

    Examples
    --------
    >>> from domains.classic import action_set_factory
    >>> env = action_set_factory("mountain_car", "bang_bang")()
    >>> env.name, env.action_space
    ('bang_bang', Discrete(2))
    """
    check_option(domain, "domain", tuple(ACTION_SET_FAMILIES), owner="action_set_factory")
    family = ACTION_SET_FAMILIES[domain]
    check_option(name, "name", tuple(family), owner="action_set_factory")
    return functools.partial(FACTORIES[domain], **family[name], name=name)


def action_set_factories(domain, names=None) -> dict:
    """Factories of a domain's action sets, ready for :func:`infocontrol.rank_action_sets`.

    Parameters
    ----------
    domain : str
        A key of :data:`ACTION_SET_FAMILIES`.
    names : sequence of str, optional
        The action sets to include, in this order; all of the domain's by default.

    Returns
    -------
    dict
        Action-set name -> picklable factory (see :func:`action_set_factory`).

    Raises
    ------
    ValueError
        An unknown domain or action-set name.

    Examples
    --------
    >>> from domains.classic import action_set_factories
    >>> sorted(action_set_factories("acrobot", ["standard", "bang_bang"]))
    ['bang_bang', 'standard']
    """
    check_option(domain, "domain", tuple(ACTION_SET_FAMILIES), owner="action_set_factories")
    names = list(ACTION_SET_FAMILIES[domain]) if names is None else list(names)
    return {name: action_set_factory(domain, name) for name in names}
