"""A scripted (not learned) controller that solves the task through the action interface.

It shows that the task is solvable within 100 actions and gives the tests and the world's
calibration (paper/calibrate_world.py) a success rate to check. It plans in a noise-free model
of the table: a second
:class:`~domains.mediated.physics.TablePhysics` set to the configuration read from ``info`` (the
disc position, the hook's points and angle). The real episode advances only through
``env.step(action)``, with the environment's own action noise; a plan that noise derails is
replanned. The controller uses the environment's frame, so it works (better or worse) with any
action set.

A hand-written cost ranks configurations in three stages, each below the next:

1. the disc is within reach: its distance to the goal;
2. the disc is caught in the hook's pocket (against the short arm, on the long arm's side) and
   the long arm points at the goal: the disc's distance beyond the range (pull the hook in);
3. otherwise: how far the hook's points H, K, E are from a target pose. The hooked pose lays the
   long arm radially beside the disc, with the corner just beyond it and the short arm behind it;
   until the corner is beyond the disc the target is a staging pose shifted sideways, so that the
   short arm passes the disc.

In stage 3 (manoeuvring the hook, mostly by its end only, since the rest is out of reach) the
controller runs a best-first search over action sequences to the first configuration of stage 2,
and follows that plan; in stages 1 and 2 it takes the first action of a depth-4 beam search.
"""

from __future__ import annotations

import heapq
import math

from .frames import salient_points
from .physics import DISC, HOOK, TablePhysics

__all__ = ["ScriptedController", "run_episode"]


class ScriptedController:
    """Model-based planning control of a :class:`MediatedInteractionEnv` with a shaped cost.

    Parameters
    ----------
    env : MediatedInteractionEnv
        The environment to control; its frame and physics are copied into the model.
    depth, beam : int, default 4, 16
        Depth and width of the beam search used while the disc is in reach or hooked.
    max_expansions : int, default 3000
        Budget of the best-first search that plans the hook's manoeuvre.
    step_penalty : float, default 0.5
        Cost per action in that search (larger: shorter plans, less thorough search).

    Notes
    -----
    Each simulated action costs ~20 us; a decision costs 1-20 ms, a plan up to ~0.5 s.
    Deterministic: the same configurations give the same actions. Measured success within 100
    actions (action noise 0.1, seeds 100-139): ``fixpoint_fixpoint`` single 40/40, mediated
    35/40; ``world`` single 40/40, mediated ~9/20 (its fixed axes make the pull along a slanted
    hook awkward).

    Examples
    --------
    >>> from domains.mediated import MediatedInteractionEnv
    >>> env = MediatedInteractionEnv(frame="fixpoint_fixpoint", scenario="single")
    >>> success, steps = run_episode(env, ScriptedController(env), seed=0)
    >>> success
    True
    """

    def __init__(
        self,
        env,
        *,
        depth: int = 4,
        beam: int = 16,
        max_expansions: int = 3000,
        step_penalty: float = 0.5,
    ):
        env = env.unwrapped
        self.depth = int(depth)
        self.beam = int(beam)
        self.max_expansions = int(max_expansions)
        self.step_penalty = float(step_penalty)
        self._plan = []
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
        self.turns = [env._turns[a] for a in range(17)]  # None, or a turn's (hook point, sign)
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
        self.physics.set_pose((dx, dy), (hx, hy), angle)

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
        turn = self.turns[action]
        if turn is not None:  # a world with turn actions (v2): the same turn as the env's
            self.physics.turn(*turn)
        else:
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
        towards = ax * -ux + ay * -uy  # 1 when the long arm points from K to the goal
        nearest = min(math.hypot(*p) for p in (tip, corner, end))
        if nearest > self.reach:
            return 1e6  # every hook point out of reach: nothing could be picked again
        # Keep a hook point a push inside the range, so action noise cannot lose the hook.
        edge = 50.0 * max(0.0, nearest - self.reach + 0.15)
        caught = self.t / 2 + self.r - 0.03 <= side <= self.arm_short - 0.05
        if towards > 0.4 and caught and 0.0 <= along <= self.arm_long / 2:
            # Hooked: pull the short arm up to the disc, then the disc into reach, keeping the
            # long arm pointed at the goal so that the disc does not slip off.
            return 10.0 + 5.0 * (d - self.reach) + 0.5 * along + 3.0 * (1.0 - towards) + edge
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
        return stage + error + edge + (d - self.reach)

    def reset(self) -> None:
        """Forget the current plan (call at the start of an episode)."""
        self._plan = []

    def act(self, info) -> int:
        """The action to take in the configuration described by ``info``."""
        disc = (float(info["disc_position"][0]), float(info["disc_position"][1]))
        angle = float(info["hook_angle"])
        kx, ky = info["hook_points"][1]
        lx, ly = self.local[1]
        c, s = math.cos(angle), math.sin(angle)
        state = (disc, (kx - (c * lx - s * ly), ky - (s * lx + c * ly), angle))
        if self._cost(state) >= 20.0:
            return self._follow_plan(state)
        self._plan = []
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

    # -- manoeuvring the hook: best-first search over action sequences ----------------------
    def _key(self, state):
        (dx, dy), (x, y, angle) = state
        return (round(dx / 0.05), round(dy / 0.05), round(x / 0.05), round(y / 0.05),
                round(angle / 0.08))  # fmt: skip

    def _search(self, state):
        """Best-first search for a sequence that hooks the disc (or brings it within reach)."""
        start = self._cost(state)
        counter = 0
        queue = [(start, counter, state, [])]
        seen = {self._key(state)}
        best = (start, [], state)
        expansions = 0
        while queue and expansions < self.max_expansions:
            cost, _, node, path = heapq.heappop(queue)
            expansions += 1
            for action in range(1, 17):
                child = self._simulate(node, action)
                if child is None:
                    continue
                key = self._key(child)
                if key in seen:
                    continue
                seen.add(key)
                child_cost = self._cost(child)
                child_path = [*path, (action, child)]
                if child_cost < best[0]:
                    best = (child_cost, child_path, child)
                if child_cost < 20.0:
                    return child_path
                counter += 1
                priority = child_cost + self.step_penalty * len(child_path)
                heapq.heappush(queue, (priority, counter, child, child_path))
        return best[1]

    def _follow_plan(self, state):
        if self._plan:
            expected = self._plan[0][1]
            if _close(expected, state):
                self._plan.pop(0)
            else:
                self._plan = []  # noise (or a model mismatch) took us elsewhere: replan
        if not self._plan:
            self._plan = self._search(state)
            if not self._plan:
                return 0
        return self._plan[0][0]


def _close(a, b, tol=1e-3):
    (ax, ay), (ahx, ahy, aa) = a
    (bx, by), (bhx, bhy, ba) = b
    return max(abs(ax - bx), abs(ay - by), abs(ahx - bhx), abs(ahy - bhy), abs(aa - ba)) < tol


def run_episode(env, controller, *, seed=None, scenario=None):
    """Run one episode of ``env`` with ``controller``.

    Parameters
    ----------
    env : MediatedInteractionEnv or a wrapper of it
    controller : ScriptedController
    seed : int, optional
        Passed to ``env.reset``.
    scenario : str, optional
        Scenario of this episode (``reset`` option); the environment's own by default.

    Returns
    -------
    tuple
        ``(success, n_actions)``.
    """
    options = None if scenario is None else {"scenario": scenario}
    _, info = env.reset(seed=seed, options=options)
    controller.reset()
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(controller.act(info))
        steps += 1
        if terminated or truncated:
            return bool(terminated), steps
