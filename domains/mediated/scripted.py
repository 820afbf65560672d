"""A scripted (not learned) controller that solves the task through the action interface.

It shows that the task is solvable within 100 actions and gives the tests a success rate to
check. Each decision is a two-action exhaustive look-ahead (16 x 16 action pairs, ~6 ms) in a
noise-free model of the table, scored by a hand-written cost; the first action of the best pair is
sent to ``env.step``. The model is a second :class:`~domains.mediated.physics.TablePhysics` set to
the configuration read from ``info``: the real episode advances only through actions, with the
environment's own action noise.

The cost has three stages, each ranked above the next:

1. the disc is within reach: its distance to the goal;
2. the disc sits in the hook's pocket (against the short arm, on the long arm's side): its
   distance beyond the range, so the hook is pulled in;
3. otherwise: how far the hook's points H, K, E are from a target pose. The hooked pose lays the
   long arm radially beside the disc with the corner just beyond it and the short arm behind it;
   until the corner is beyond the disc the target is a staging pose shifted sideways, so that the
   short arm passes the disc.
"""

from __future__ import annotations

import math

from .frames import salient_points
from .physics import DISC, HOOK, TablePhysics

__all__ = ["ScriptedController", "run_episode"]


class ScriptedController:
    """Two-step look-ahead control of a :class:`MediatedInteractionEnv` with a shaped cost.

    Parameters
    ----------
    env : MediatedInteractionEnv
        The environment to control; its frame and physics are copied into the model.

    Notes
    -----
    Cost: 272 simulated actions (~20 us each) per decision, ~6 ms. Deterministic: the same
    ``info`` gives the same action.

    Examples
    --------
    >>> from domains.mediated import MediatedInteractionEnv
    >>> env = MediatedInteractionEnv(scenario="single")
    >>> success, steps = run_episode(env, ScriptedController(env), seed=0)
    >>> success
    True
    """

    def __init__(self, env, *, depth: int = 4, beam: int = 16):
        env = env.unwrapped
        self.depth = int(depth)
        self.beam = int(beam)
        # Pose targets [m]: the gap between disc and short arm, and the long arm's distance from
        # the line through the goal and the disc when hooked and while passing the disc.
        self.clearance = 0.1
        self.hooked_offset = 0.25
        self.staging_offset = 0.85
        self.env = env
        self.frame = env.frame
        self.reach = env.interaction_radius
        self.physics = TablePhysics(env.physics.config, fast=env.physics.fast)
        self.physics.place((0.0, 0.0), (0.0, 1.0), 0.0)
        self.force = self.physics.push_force
        cfg = self.physics.config
        geometry = self.physics.hook_geometry
        self.local = geometry.points  # H, K, E
        (hx, hy), (kx, ky), (ex, ey) = geometry.points
        self.r = cfg.disc_radius
        self.t = cfg.hook_thickness
        self.arm_long = math.dist((kx, ky), (ex, ey))
        self.arm_short = math.dist((kx, ky), (hx, hy))

    # -- model ----------------------------------------------------------------------------
    def _set(self, state):
        (dx, dy), (hx, hy, angle) = state
        disc, hook = self.physics.bodies
        disc.angle = 0.0
        disc.position = (dx, dy)
        disc.velocity = (0.0, 0.0)
        disc.angular_velocity = 0.0
        hook.angle = angle
        hook.position = (hx, hy)
        hook.velocity = (0.0, 0.0)
        hook.angular_velocity = 0.0
        space = self.physics.space
        space.reindex_shapes_for_body(disc)
        space.reindex_shapes_for_body(hook)

    def _points(self, state):
        (dx, dy), (x, y, angle) = state
        c, s = math.cos(angle), math.sin(angle)
        return [(x + c * lx - s * ly, y + s * lx + c * ly) for lx, ly in self.local]

    def _simulate(self, state, action):
        """The configuration after ``action`` (no noise), or None if it does nothing."""
        k = 1 + (action - 1) // 4
        disc = state[0]
        tip, corner, end = self._points(state)
        target = (None, disc, tip, corner, end)[k]
        if math.hypot(*target) > self.reach:
            return None
        points = salient_points(disc, tip, corner, end, state[1][:2], k)
        e1x, e1y, e2x, e2y = self.frame.directions(points, 0.0 if k == 1 else state[1][2])
        j = (action - 1) % 4
        sign = 1.0 if j % 2 == 0 else -1.0
        ux, uy = (e1x, e1y) if j < 2 else (e2x, e2y)
        self._set(state)
        local = (0.0, 0.0) if k == 1 else self.local[k - 2]
        self.physics.push(
            DISC if k == 1 else HOOK, local, sign * self.force * ux, sign * self.force * uy
        )
        return self.physics.disc_position(), self.physics.hook_pose()

    # -- cost -----------------------------------------------------------------------------
    def _cost(self, state):
        disc = state[0]
        d = math.hypot(*disc)
        if d <= self.reach - 0.02:
            return d
        ux, uy = disc[0] / d, disc[1] / d
        tip, corner, end = self._points(state)
        angle = state[1][2]
        # The hook's own axes: a along the long arm (K -> E), b along the short arm (K -> H).
        ax, ay = math.cos(angle), math.sin(angle)
        bx, by = -ay, ax
        rx, ry = disc[0] - corner[0], disc[1] - corner[1]
        along, side = rx * ax + ry * ay, rx * bx + ry * by
        pulling = ax * -ux + ay * -uy > 0.7  # E points to the goal
        if min(math.hypot(*p) for p in (tip, corner, end)) > self.reach:
            return 1e6
        caught = self.t / 2 + self.r - 0.03 <= side <= self.arm_short - 0.05
        if pulling and caught and 0.0 <= along <= self.arm_long / 2:
            # Hooked: pull the short arm up to the disc, then the disc into reach.
            return 10.0 + 5.0 * (d - self.reach) + 0.5 * along
        # Target poses: long arm radial (E towards the goal), short arm across the disc's line.
        wx, wy = uy, -ux  # the direction the short arm points when K -> E is -u
        margin = self.r + self.t / 2 + self.clearance
        beyond = (corner[0] * ux + corner[1] * uy) - d
        lateral = self.hooked_offset if beyond >= margin - 0.08 else self.staging_offset
        kx = disc[0] + margin * ux - lateral * wx
        ky = disc[1] + margin * uy - lateral * wy
        targets = (
            (kx + self.arm_short * wx, ky + self.arm_short * wy),
            (kx, ky),
            (kx - self.arm_long * ux, ky - self.arm_long * uy),
        )
        error = sum(
            (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2
            for p, q in zip((tip, corner, end), targets, strict=True)
        )
        stage = 20.0 if lateral < 0.5 else 40.0
        # Losing every hook point out of reach is fatal: nothing could be picked again.
        nearest = min(math.hypot(*p) for p in (tip, corner, end))
        if nearest > self.reach:
            return 1e6
        return stage + error + 50.0 * max(0.0, nearest - self.reach + 0.05) + (d - self.reach)

    def act(self, info) -> int:
        """The action to take in the configuration described by ``info``."""
        disc = (float(info["disc_position"][0]), float(info["disc_position"][1]))
        angle = float(info["hook_angle"])
        kx, ky = info["hook_points"][1]
        lx, ly = self.local[1]
        c, s = math.cos(angle), math.sin(angle)
        state = (disc, (kx - (c * lx - s * ly), ky - (s * lx + c * ly), angle))
        # Beam search: every first action, then the `beam` cheapest descendants per level; a
        # first action is worth the cheapest configuration reachable through it.
        here = self._cost(state)
        frontier = []
        for first in range(1, 17):
            after = self._simulate(state, first)
            if after is not None:
                frontier.append((self._cost(after), first, after))
        best = {first: cost for cost, first, _ in frontier}
        for _ in range(self.depth - 1):
            frontier.sort(key=lambda node: node[0])
            children = []
            for _, first, node in frontier[: self.beam]:
                for action in range(1, 17):
                    child = self._simulate(node, action)
                    if child is not None:
                        cost = self._cost(child)
                        children.append((cost, first, child))
                        if cost < best[first]:
                            best[first] = cost
            frontier = children
            if min(best.values(), default=here) < here - 0.05:
                break  # a clear improvement is in sight: no need to look deeper
        if not best:
            return 0
        first = min(best, key=lambda a: (best[a], a))
        return first if best[first] < here - 1e-9 else 0


def run_episode(env, controller, *, seed=None, scenario=None):
    """Run one episode of ``env`` with ``controller``; return ``(success, n_actions)``."""
    options = None if scenario is None else {"scenario": scenario}
    _, info = env.reset(seed=seed, options=options)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(controller.act(info))
        steps += 1
        if terminated or truncated:
            return bool(terminated), steps
