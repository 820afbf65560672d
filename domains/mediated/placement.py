"""Where an episode of the mediated task starts: sampled placements and the checks of given ones.

:class:`PlacementMixin` holds the placement methods of
:class:`~domains.mediated.env.MediatedInteractionEnv` (the environment inherits them); they
read the environment's ``physics``, ``interaction_radius``, ``goal_radius``, ``mediated_band``,
``placement_clearance``, ``_hook_local`` and draw from its ``_uniform()``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PlacementMixin"]


class PlacementMixin:
    """The sampling of a start configuration and the checks of an explicit one (see the module)."""

    def _hook_points(self, x, y, angle):
        c, s = math.cos(angle), math.sin(angle)
        return tuple((x + c * lx - s * ly, y + s * lx + c * ly) for lx, ly in self._hook_local)

    def _disc_clear_of_hook(self, disc, hook_xy, angle) -> bool:
        c, s = math.cos(angle), math.sin(angle)
        limit = self.physics.config.disc_radius + self.placement_clearance
        for (ax, ay), (bx, by), radius in self.physics.hook_geometry.capsules:
            a = (hook_xy[0] + c * ax - s * ay, hook_xy[1] + s * ax + c * ay)
            b = (hook_xy[0] + c * bx - s * by, hook_xy[1] + s * bx + c * by)
            if _point_segment_distance(disc, a, b) < limit + radius:
                return False
        return True

    def _sample_hook(self):
        R = self.interaction_radius
        for _ in range(10_000):
            angle = math.tau * self._uniform() - math.pi
            radius = R * math.sqrt(self._uniform())
            phi = math.tau * self._uniform()
            xy = (radius * math.cos(phi), radius * math.sin(phi))
            if all(math.hypot(*p) <= R for p in self._hook_points(xy[0], xy[1], angle)):
                return xy, angle
        raise RuntimeError(  # pragma: no cover - only for absurd geometries
            "Could not place the hook inside the interaction range; is it longer than the range?"
        )

    def _sample_disc(self, hook_xy, angle, r_low, r_high):
        for _ in range(10_000):
            radius = math.sqrt(r_low**2 + (r_high**2 - r_low**2) * self._uniform())
            phi = math.tau * self._uniform()
            disc = (radius * math.cos(phi), radius * math.sin(phi))
            if radius > r_low and self._disc_clear_of_hook(disc, hook_xy, angle):
                return disc
        return None

    def _place(self, scenario):
        R = self.interaction_radius
        while True:
            hook_xy, angle = self._sample_hook()
            if scenario == "single":
                disc = self._sample_disc(hook_xy, angle, self.goal_radius, R)
            else:
                disc = self._sample_disc(hook_xy, angle, R, R + self.mediated_band)
            if disc is not None:
                return disc, hook_xy, angle

    def _check_placement(self, disc, hook_xy, angle):
        """Validate the explicit placement options of :meth:`reset` (finite, inside walls)."""
        disc = _check_point(disc, "disc_position")
        hook_xy = _check_point(hook_xy, "hook_position")
        angle = _check_option_float(angle, "hook_angle")
        cfg = self.physics.config
        w = cfg.wall_half_size
        if max(abs(disc[0]), abs(disc[1])) > w - cfg.disc_radius:
            raise ValueError(
                "The 'disc_position' option of MediatedInteractionEnv.reset must keep the disc "
                f"inside the walls (|x|, |y| <= {w - cfg.disc_radius:g} m). Got {disc} instead."
            )
        c, s = math.cos(angle), math.sin(angle)
        for box in self.physics.hook_geometry.boxes:
            for lx, ly in box:
                x, y = hook_xy[0] + c * lx - s * ly, hook_xy[1] + s * lx + c * ly
                if max(abs(x), abs(y)) > w:
                    raise ValueError(
                        "The 'hook_position' and 'hook_angle' options of "
                        "MediatedInteractionEnv.reset must keep the hook inside the walls "
                        f"(|x|, |y| <= {w:g} m). Got hook_position={hook_xy}, "
                        f"hook_angle={angle} instead."
                    )
        return disc, hook_xy, angle


def _check_option_float(value, name) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a finite float. "
            f"Got {value!r} instead."
        )
    if not math.isfinite(value):
        raise ValueError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a finite float. "
            f"Got {value!r} instead."
        )
    return float(value)


def _check_point(value, name) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise TypeError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a pair (x, y) of "
            f"finite floats [m]. Got {value!r} instead."
        ) from None
    try:
        return _check_option_float(x, name), _check_option_float(y, name)
    except (TypeError, ValueError) as exc:
        raise type(exc)(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a pair (x, y) of "
            f"finite floats [m]. Got {value!r} instead."
        ) from None


def _point_segment_distance(p, a, b):
    abx, aby = b[0] - a[0], b[1] - a[1]
    apx, apy = p[0] - a[0], p[1] - a[1]
    length2 = abx * abx + aby * aby
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, (apx * abx + apy * aby) / length2))
    return math.hypot(apx - t * abx, apy - t * aby)
