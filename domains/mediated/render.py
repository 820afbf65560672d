"""rgb_array rendering of the mediated-interaction world with plain numpy (no matplotlib).

Each primitive is a boolean mask over the pixel centres; a 400 x 400 picture costs ~10 ms.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["draw_world"]

_TABLE = (236, 233, 224)
_WALL = (90, 90, 90)
_GOAL = (190, 225, 190)
_RANGE = (120, 120, 200)
_DISC = (220, 110, 40)
_HOOK = (60, 90, 170)
_LINE = (110, 110, 110)
_PICK = (0, 0, 0)
_CURRENT = (220, 30, 30)
_E1 = (200, 30, 30)
_E2 = (30, 130, 30)


class _Canvas:
    def __init__(self, size: int, half: float):
        self.size, self.half = size, half
        self.scale = size / (2.0 * half)  # pixels per metre
        centres = (np.arange(size) + 0.5) / self.scale
        self.x = (centres - half)[None, :]
        self.y = (half - centres)[:, None]
        self.image = np.empty((size, size, 3), dtype=np.uint8)
        self.image[:] = _TABLE

    def paint(self, mask, colour):
        self.image[mask] = colour

    def disc(self, centre, radius, colour):
        self.paint((self.x - centre[0]) ** 2 + (self.y - centre[1]) ** 2 <= radius**2, colour)

    def ring(self, centre, radius, width, colour):
        d = np.sqrt((self.x - centre[0]) ** 2 + (self.y - centre[1]) ** 2)
        self.paint(np.abs(d - radius) <= 0.5 * width, colour)

    def polygon(self, vertices, colour):
        """A convex polygon with counter-clockwise vertices."""
        inside = np.ones((self.size, self.size), dtype=bool)
        n = len(vertices)
        for i in range(n):
            (ax, ay), (bx, by) = vertices[i], vertices[(i + 1) % n]
            inside &= (bx - ax) * (self.y - ay) - (by - ay) * (self.x - ax) >= 0.0
        self.paint(inside, colour)

    def segment(self, a, b, width, colour, dash=None):
        abx, aby = b[0] - a[0], b[1] - a[1]
        length2 = abx * abx + aby * aby
        if length2 == 0.0:
            return
        t = np.clip(((self.x - a[0]) * abx + (self.y - a[1]) * aby) / length2, 0.0, 1.0)
        d2 = (self.x - a[0] - t * abx) ** 2 + (self.y - a[1] - t * aby) ** 2
        mask = d2 <= (0.5 * width) ** 2
        if dash is not None:
            mask &= np.floor(t * math.sqrt(length2) / dash) % 2 == 0
        self.paint(mask, colour)

    def arrow(self, start, direction, length, width, colour):
        end = (start[0] + length * direction[0], start[1] + length * direction[1])
        self.segment(start, end, width, colour)
        head = 0.3 * length
        for turn in (2.6, -2.6):
            c, s = math.cos(turn), math.sin(turn)
            tip = (c * direction[0] - s * direction[1], s * direction[0] + c * direction[1])
            self.segment(end, (end[0] + head * tip[0], end[1] + head * tip[1]), width, colour)


def draw_world(env, *, size: int = 400, distances: bool = True, frame_arrows: bool = False):
    """Picture of the current configuration like the paper's Fig. 1.

    Parameters
    ----------
    env : MediatedInteractionEnv
        An environment after ``reset``.
    size : int, default 400
        Side [px].
    distances : bool, default True
        Draw the six perceived distances as dashed lines.
    frame_arrows : bool, default False
        Draw the frame's e1 (red) and e2 (green) at every reachable pick.

    Returns
    -------
    numpy.ndarray
        uint8 array of shape (size, size, 3).
    """
    physics = env.physics
    cfg = physics.config
    canvas = _Canvas(int(size), cfg.wall_half_size + 0.3)
    px = 1.0 / canvas.scale  # one pixel in metres
    w = cfg.wall_half_size
    outside = (np.abs(canvas.x) > w) | (np.abs(canvas.y) > w)
    canvas.paint(outside, _WALL)
    canvas.disc((0.0, 0.0), env.goal_radius, _GOAL)
    canvas.ring((0.0, 0.0), env.interaction_radius, 1.5 * px, _RANGE)
    disc, tip, corner, end, centroid, angle = env._state
    if distances:
        for p in (tip, corner, end):
            canvas.segment(p, disc, 1.2 * px, _LINE, dash=6 * px)
            canvas.segment(p, (0.0, 0.0), 1.2 * px, _LINE, dash=6 * px)
    canvas.disc(disc, cfg.disc_radius, _DISC)
    c, s = math.cos(angle), math.sin(angle)
    for box in physics.hook_geometry.boxes:
        world = [(centroid[0] + c * x - s * y, centroid[1] + s * x + c * y) for x, y in box]
        canvas.polygon(world, _HOOK)
    picks = ((0.0, 0.0), disc, tip, corner, end)
    for k, p in enumerate(picks):
        canvas.disc(p, 3.5 * px, _PICK)
        if k == env._pick:
            canvas.ring(p, 6.0 * px, 1.5 * px, _CURRENT)
    if frame_arrows:
        R2 = env.interaction_radius**2
        for k in range(1, 5):
            p = picks[k]
            if p[0] ** 2 + p[1] ** 2 > R2:
                continue
            e1, e2 = env.frame_directions(k)
            canvas.arrow(p, e1, 0.45, 2 * px, _E1)
            canvas.arrow(p, e2, 0.45, 2 * px, _E2)
    return canvas.image
