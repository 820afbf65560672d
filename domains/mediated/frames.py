"""Coordinate frames built from named salient points: the action sets of the domain.

A frame gives two unit directions (e1, e2), recomputed from the current configuration at every
step; an action pushes the picked location along one of +e1, -e1, +e2, -e2. A frame is written
``origin-x-y``: ``e1 = unit(x - origin)`` and ``e2 = unit(y - origin)``; with only two points,
``e2`` is ``e1`` rotated by +90 degrees. Frames need not be orthogonal.

Salient points (:data:`POINTS`):

============== ===== ====================================================================
name            sym   meaning
============== ===== ====================================================================
goal            O     the domain origin, centre of the goal area (alias ``origin``)
disc            D     centre of the disc
hook_tip        H     free end of the hook's short arm
corner          K     where the hook's arms meet
hook_end        E     free end of the hook's long arm
centroid        C     centre of mass of the picked object (D for the disc)
fixpoint        P     the picked location
next_fixpoint   Q     the next picking location on the same object, cyclic E -> K -> H -> E
                      (the disc has one location, so Q = D)
unit_x, unit_y        the fixed world points (1, 0) and (0, 1): ``Frame("goal", "unit_x",
                      "unit_y")`` is the world frame
============== ===== ====================================================================

Degenerate cases: if ``x`` lies within 1e-6 of ``origin`` (e.g. P = C for the disc), e1 is the
picked body's own orientation (the world x axis for ``center``); if ``y`` lies within 1e-6 of
``origin`` or e2 is parallel to e1, e2 = rot90(e1).
"""

from __future__ import annotations

import math
from types import MappingProxyType

__all__ = ["Frame", "FRAMES", "POINTS", "PICKS", "push_vector"]

#: The five picking locations, in the order of the observation's one-hot and of the actions.
PICKS = ("center", "disc", "hook_tip", "corner", "hook_end")

#: Names of the salient points a :class:`Frame` may be built from, in the order of the point
#: tuple that :func:`salient_points` returns.
POINTS = (
    "goal",
    "disc",
    "hook_tip",
    "corner",
    "hook_end",
    "centroid",
    "fixpoint",
    "next_fixpoint",
    "unit_x",
    "unit_y",
)
_ALIASES = {"origin": "goal"}
_INDEX = {name: i for i, name in enumerate(POINTS)}

_EPS = 1e-6
_FIXED = (0, 8, 9)  # goal, unit_x, unit_y: the same world points in every configuration
# For picks disc, hook_tip, corner, hook_end: index in the point tuple of P and of Q.
_P_INDEX = (0, 1, 2, 3, 4)
_Q_INDEX = (0, 1, 4, 2, 3)  # H -> E, K -> H, E -> K: the cycle E -> K -> H -> E


def salient_points(disc, hook_tip, corner, hook_end, hook_centroid, pick):
    """The tuple of salient points (each an (x, y) tuple of floats) for one pick.

    Parameters
    ----------
    disc, hook_tip, corner, hook_end, hook_centroid : tuple of float
        World positions [m] of D, H, K, E and the hook's centre of mass.
    pick : int
        Index into :data:`PICKS` of the picked location.

    Returns
    -------
    tuple
        Points in the order of :data:`POINTS`.
    """
    base = ((0.0, 0.0), disc, hook_tip, corner, hook_end)
    if pick == 0:
        centroid = (0.0, 0.0)
    elif pick == 1:
        centroid = disc
    else:
        centroid = hook_centroid
    return base + (centroid, base[_P_INDEX[pick]], base[_Q_INDEX[pick]], (1.0, 0.0), (0.0, 1.0))


class Frame:
    """An action set: a coordinate frame ``origin-x-y`` of named salient points.

    Parameters
    ----------
    origin, x : str
        Names from :data:`POINTS` (or ``"origin"`` for ``"goal"``): ``e1 = unit(x - origin)``.
    y : str, optional
        ``e2 = unit(y - origin)``; if omitted, ``e2`` is ``e1`` rotated by +90 degrees.
    name : str, optional
        Label of the frame; defaults to the point names joined by ``-``.

    Raises
    ------
    ValueError
        If a point name is unknown, or ``x`` or ``y`` equals ``origin``.

    Notes
    -----
    :meth:`directions` costs about a microsecond (plain floats, no numpy): it runs once per
    environment step. Equality and hashing use the three point names only.

    Examples
    --------
    >>> frame = Frame("disc", "hook_tip", "goal")
    >>> frame
    Frame('disc', 'hook_tip', 'goal')
    >>> points = salient_points((1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 2.0), (0.5, 1.5), 1)
    >>> frame.directions(points)
    (0.0, 1.0, -1.0, 0.0)
    """

    __slots__ = ("origin", "x", "y", "name", "_io", "_ix", "_iy", "fixed")

    def __init__(self, origin: str, x: str, y: str | None = None, *, name: str | None = None):
        names = {"origin": origin, "x": x, "y": y}
        for role, value in names.items():
            if value is None and role == "y":
                continue
            if not isinstance(value, str):
                raise TypeError(
                    f"The '{role}' parameter of Frame must be a str, one of {POINTS}. "
                    f"Got {value!r} instead."
                )
            if _ALIASES.get(value, value) not in _INDEX:
                raise ValueError(
                    f"The '{role}' parameter of Frame must be one of {POINTS} (or 'origin'). "
                    f"Got {value!r} instead."
                )
        self.origin = _ALIASES.get(origin, origin)
        self.x = _ALIASES.get(x, x)
        self.y = None if y is None else _ALIASES.get(y, y)
        for role in ("x", "y"):
            if getattr(self, role) == self.origin:
                raise ValueError(
                    f"The '{role}' parameter of Frame must differ from 'origin' "
                    f"({self.origin!r}): the direction would always be zero."
                )
        self._io = _INDEX[self.origin]
        self._ix = _INDEX[self.x]
        self._iy = None if self.y is None else _INDEX[self.y]
        if name is None:
            name = "-".join(p for p in (self.origin, self.x, self.y) if p is not None)
        self.name = str(name)
        #: The directions, computed once, of a frame made of fixed world points only (the
        #: world frame), else None: they never change, and computing them is most of a step.
        self.fixed = None
        if all(i in _FIXED for i in (self._io, self._ix, self._iy) if i is not None):
            fixed = salient_points((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0)
            self.fixed = self.directions(fixed)

    def __repr__(self):
        args = ", ".join(repr(p) for p in (self.origin, self.x, self.y) if p is not None)
        return f"Frame({args})"

    def __eq__(self, other):
        if not isinstance(other, Frame):
            return NotImplemented
        return (self.origin, self.x, self.y) == (other.origin, other.x, other.y)

    def __hash__(self):
        return hash((Frame, self.origin, self.x, self.y))

    def __reduce__(self):
        return (_rebuild_frame, (self.origin, self.x, self.y, self.name))

    def directions(self, points, body_angle: float = 0.0):
        """The unit directions e1 and e2 as a flat tuple ``(e1x, e1y, e2x, e2y)``.

        Parameters
        ----------
        points : tuple
            Salient points from :func:`salient_points`.
        body_angle : float, default 0.0
            Orientation [rad] of the picked body, used when e1 is degenerate.

        Returns
        -------
        tuple of float
            ``(e1x, e1y, e2x, e2y)``, both unit vectors.
        """
        ox, oy = points[self._io]
        px, py = points[self._ix]
        ax, ay = px - ox, py - oy
        norm = math.hypot(ax, ay)
        if norm < _EPS:
            ax, ay = math.cos(body_angle), math.sin(body_angle)
        else:
            ax, ay = ax / norm, ay / norm
        if self._iy is not None:
            qx, qy = points[self._iy]
            bx, by = qx - ox, qy - oy
            norm = math.hypot(bx, by)
            if norm >= _EPS:
                bx, by = bx / norm, by / norm
                if abs(ax * by - ay * bx) >= _EPS:
                    return ax, ay, bx, by
        return ax, ay, -ay, ax


def push_vector(force, j, e1x, e1y, e2x, e2y):
    """The force [N] of a push of magnitude ``force`` along direction ``j`` of a frame
    (0 +e1, 1 -e1, 2 +e2, 3 -e2), as ``(fx, fy)``; also compiled, for ``_cstep``.

    Examples
    --------
    >>> push_vector(2.0, 3, 1.0, 0.0, 0.0, 1.0)
    (-0.0, -2.0)
    """
    if j == 0:
        return force * e1x, force * e1y
    if j == 1:
        return -force * e1x, -force * e1y
    if j == 2:
        return force * e2x, force * e2y
    return -force * e2x, -force * e2y


def _rebuild_frame(origin, x, y, name):
    return Frame(origin, x, y, name=name)


#: The paper's six action sets (Fig. 2a-2f), in the paper's order.
FRAMES = MappingProxyType(
    {
        "world": Frame("goal", "unit_x", "unit_y", name="world"),
        "centroid_fixpoint": Frame("centroid", "fixpoint", name="centroid_fixpoint"),
        "fixpoint_fixpoint": Frame("fixpoint", "next_fixpoint", name="fixpoint_fixpoint"),
        "disc_hook_goal": Frame("disc", "hook_tip", "goal", name="disc_hook_goal"),
        "disc_hook_fixpoint": Frame("disc", "hook_tip", "fixpoint", name="disc_hook_fixpoint"),
        "goal_hook_fixpoint": Frame("goal", "hook_tip", "fixpoint", name="goal_hook_fixpoint"),
    }
)
