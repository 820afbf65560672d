"""Reference controllers of the study's domains, for :func:`infocontrol.imitation`.

Each is a function ``reference(env) -> observation``: given a copy of a candidate action set's
environment at some state, the observation that a good controller with the domain's standard
actions produces next. They step the *unwrapped* base environment with its own standard
actions (the candidate's wrapper and table are bypassed), so the target is the same whatever the
candidate, and the copy they get is discarded afterwards.
``tests/test_baselines.py::test_references_solve_their_tasks`` checks, with the original action
tables and seeds 0-9, that each reaches its goal; the step counts below are those of its loops
(counted, not asserted):

- :func:`mountain_car_energy_pumping`: push with the velocity (force +-1 of MountainCar-v0);
  reaches the goal in 114-124 steps.
- :func:`acrobot_swing_up`: torque +-1 with the second joint's velocity, which maximises the
  rate tau * dtheta2 at which the torque adds energy; swings up in 65-122 steps.
- :func:`cartpole_linear`: push right (10 N) when 0.1 x + 0.5 x' + 10 theta + 2 theta' > 0;
  balances for the 500 steps.
- :func:`gridworld_shortest_path`: one of the four moves along a shortest path to the goal
  (rows first), noise-free.
- :func:`mediated_scripted_world` (needs pymunk): the scripted controller
  (:class:`domains.mediated.scripted.ScriptedController`) planning in the ``world`` frame.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "REFERENCES",
    "acrobot_swing_up",
    "cartpole_linear",
    "gridworld_shortest_path",
    "mediated_scripted_world",
    "mountain_car_energy_pumping",
]


def _base(env, cls_name: str, owner: str):
    base = getattr(env, "unwrapped", env)
    if type(base).__name__ != cls_name:
        raise TypeError(
            f"{owner} is the reference of a {cls_name}; the environment it got is "
            f"{type(base).__name__}."
        )
    return base


def mountain_car_energy_pumping(env) -> np.ndarray:
    """MountainCar-v0: push with the velocity (force 0.001, MountainCar-v0's own), which pumps
    energy into the car's swing until it climbs the hill.

    Parameters
    ----------
    env : gymnasium.Env
        A copy of an environment whose unwrapped base is gymnasium's ``MountainCarEnv`` (e.g.
        :func:`domains.classic.make_mountain_car`). It is stepped.

    Returns
    -------
    ndarray of shape (2,)
        The observation after the push.

    Raises
    ------
    TypeError
        Another environment.

    Examples
    --------
    >>> from domains.classic import make_mountain_car
    >>> from domains.references import mountain_car_energy_pumping
    >>> env = make_mountain_car([-0.5, 0.5])
    >>> _ = env.reset(seed=0)
    >>> mountain_car_energy_pumping(env).shape
    (2,)
    """
    base = _base(env, "MountainCarEnv", "mountain_car_energy_pumping")
    base.force = 0.001
    return np.asarray(base.step(2 if base.state[1] >= 0 else 0)[0], dtype=np.float64)


def acrobot_swing_up(env) -> np.ndarray:
    """Acrobot-v1: torque +1 or -1 with the sign of the second joint's velocity, the
    energy-based swing-up heuristic (the torque's power tau * dtheta2 is then maximal).

    Parameters
    ----------
    env : gymnasium.Env
        A copy of an environment whose unwrapped base is gymnasium's ``AcrobotEnv`` (e.g.
        :func:`domains.classic.make_acrobot`). It is stepped.

    Returns
    -------
    ndarray of shape (6,)
        The observation after the step.

    Raises
    ------
    TypeError
        Another environment.

    Examples
    --------
    >>> from domains.classic import make_acrobot
    >>> from domains.references import acrobot_swing_up
    >>> env = make_acrobot([-0.25, 0.0, 0.25])
    >>> _ = env.reset(seed=0)
    >>> acrobot_swing_up(env).shape
    (6,)
    """
    base = _base(env, "AcrobotEnv", "acrobot_swing_up")
    base.AVAIL_TORQUE = [-1.0, 0.0, +1.0]
    return np.asarray(base.step(2 if base.state[3] > 0 else 0)[0], dtype=np.float64)


def cartpole_linear(env) -> np.ndarray:
    """CartPole-v1: a linear controller, push right (10 N) when 0.1 x + 0.5 x' + 10 theta +
    2 theta' > 0, else left.

    Parameters
    ----------
    env : gymnasium.Env
        A copy of an environment whose unwrapped base is gymnasium's ``CartPoleEnv`` (e.g.
        :func:`domains.classic.make_cartpole`). It is stepped.

    Returns
    -------
    ndarray of shape (4,)
        The observation after the push.

    Raises
    ------
    TypeError
        Another environment.

    Examples
    --------
    >>> from domains.classic import make_cartpole
    >>> from domains.references import cartpole_linear
    >>> env = make_cartpole([-5.0, 5.0])
    >>> _ = env.reset(seed=0)
    >>> cartpole_linear(env).shape
    (4,)
    """
    base = _base(env, "CartPoleEnv", "cartpole_linear")
    x, x_dot, theta, theta_dot = base.state
    base.force_mag = 10.0
    push = 0.1 * x + 0.5 * x_dot + 10.0 * theta + 2.0 * theta_dot > 0
    return np.asarray(base.step(1 if push else 0)[0], dtype=np.float64)


def gridworld_shortest_path(env) -> np.ndarray:
    """:class:`infocontrol.testing.GridWorldEnv`: the next cell of a shortest four-move path to
    the goal (a row move first while the row differs), without slipping.

    Parameters
    ----------
    env : gymnasium.Env
        An environment whose unwrapped base is a ``GridWorldEnv``. It is not stepped.

    Returns
    -------
    ndarray of shape (2,)
        The observation (position) of that cell; the current one at the goal.

    Raises
    ------
    TypeError
        Another environment.

    Examples
    --------
    >>> from infocontrol.testing import GridWorldEnv
    >>> from domains.references import gridworld_shortest_path
    >>> env = GridWorldEnv(3, "8", start=(0, 0))
    >>> _ = env.reset(seed=0)
    >>> gridworld_shortest_path(env)    # one row south (spacing 10)
    array([10.,  0.])
    """
    base = _base(env, "GridWorldEnv", "gridworld_shortest_path")
    row, col = divmod(int(base.state), base.size)
    goal_row, goal_col = base.goal
    if row != goal_row:
        row += 1 if goal_row > row else -1
    elif col != goal_col:
        col += 1 if goal_col > col else -1
    return base.positions[row * base.size + col].copy()


def mediated_scripted_world(env) -> np.ndarray:
    """The mediated world: the scripted controller's next observation when it plans in the
    ``world`` frame (its fixed axes), from the same configuration.

    Parameters
    ----------
    env : gymnasium.Env
        A copy of a :class:`domains.mediated.MediatedInteractionEnv` (any frame). Its frame is
        set to ``world`` and it is stepped with the controller's action.

    Returns
    -------
    ndarray
        The observation after the step, in the environment's observation layout.

    Raises
    ------
    TypeError
        Another environment.

    Notes
    -----
    The controller (:class:`domains.mediated.scripted.ScriptedController`) is stateless
    between calls here (a fresh one per call, without its plan), so each call costs one
    decision (1-20 ms) or a plan (up to ~0.5 s). The observation (distances of the hook's
    points to the disc and the origin, and the pick) does not depend on the frame, so the
    target compares with every frame's next observations. The step keeps the environment's
    action noise.

    Examples
    --------
    >>> from domains.mediated import MediatedInteractionEnv
    >>> from domains.references import mediated_scripted_world
    >>> env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="single")
    >>> _ = env.reset(seed=0)
    >>> mediated_scripted_world(env).shape
    (11,)
    """
    from domains.mediated import FRAMES
    from domains.mediated.scripted import ScriptedController

    base = _base(env, "MediatedInteractionEnv", "mediated_scripted_world")
    base.frame = FRAMES["world"]
    info = base._info()
    action = ScriptedController(base).act(info)
    return np.asarray(base.step(action)[0], dtype=np.float64)


REFERENCES = {
    "mountain_car": mountain_car_energy_pumping,
    "acrobot": acrobot_swing_up,
    "cartpole": cartpole_linear,
    "gridworld": gridworld_shortest_path,
    "mediated": mediated_scripted_world,
}
"""Domain name (as in ``paper/study/protocol.json``) -> its reference controller."""
