"""A scripted (not learned) controller that solves the task through the action interface.

It shows the task is solvable within 100 actions, and gives the tests a success rate to check.
Each decision is random-shooting model-predictive control: from the current configuration (read
from ``info``), a noise-free copy of the environment simulates a few short random action
sequences, each is scored by a hand-written cost, and the first action of the best sequence is sent
to ``env.step``. The copy is a model of the world, never the world: the real episode advances only
through actions, with the environment's own action noise.

The cost is a shaping written by hand: the disc's distance to the goal, a large penalty while the
disc is out of reach, and, while it is, the distance between the disc and the hook's pocket (the
inside of the L, next to the short arm), so that the hook is brought around the disc and then
pulled in.
"""

from __future__ import annotations

import math

import numpy as np

from .env import N_ACTIONS, MediatedInteractionEnv

__all__ = ["ScriptedController", "run_episode"]


class ScriptedController:
    """Random-shooting MPC on a noise-free copy of a :class:`MediatedInteractionEnv`.

    Parameters
    ----------
    env : MediatedInteractionEnv
        The environment to control (its parameters, frame included, are copied into the model).
    horizon : int, default 4
        Length of each simulated action sequence.
    n_sequences : int, default 32
        Random continuations tried after each of the 16 possible first actions (plus the rest of
        the previous best plan).
    rng : None, int, numpy.random.Generator
        Seed of the sequence sampler.

    Notes
    -----
    Cost: ``16 * n_sequences * horizon`` simulated actions (~15 us each) per decision, ~4 ms.

    Examples
    --------
    >>> env = MediatedInteractionEnv(scenario="single")
    >>> success, steps = run_episode(env, ScriptedController(env, rng=0), seed=0)
    >>> success
    True
    """

    def __init__(self, env, *, horizon: int = 4, n_sequences: int = 4, rng=None):
        env = env.unwrapped
        self.env = env
        self.horizon = int(horizon)
        self.n_sequences = int(n_sequences)
        self.rng = np.random.default_rng(rng)
        physics = env.physics.config
        self.model = MediatedInteractionEnv(
            env.frame,
            "single",
            action_noise=0.0,
            max_steps=10**9,
            interaction_radius=env.interaction_radius,
            goal_radius=env.goal_radius,
            mediated_band=env.mediated_band,
            dt=physics.dt,
            n_push=physics.n_push,
            n_settle=physics.n_settle,
            linear_damping=physics.linear_damping,
            push_distance=physics.push_distance,
            wall_half_size=physics.wall_half_size,
            disc_radius=physics.disc_radius,
            hook_long=physics.hook_long,
            hook_short=physics.hook_short,
            hook_thickness=physics.hook_thickness,
            density=physics.density,
            collision_slop=physics.collision_slop,
            solver_iterations=physics.iterations,
        )
        geometry = env.physics.hook_geometry
        (hx, hy), (kx, ky), (ex, ey) = geometry.points
        t = physics.hook_thickness
        # The pocket: where the disc should sit, against the short arm, beside the long arm.
        along = (ex - kx, ey - ky)
        n = math.hypot(*along)
        along = (along[0] / n, along[1] / n)
        side = (hx - kx, hy - ky)
        n = math.hypot(*side)
        side = (side[0] / n, side[1] / n)
        gap = physics.disc_radius + 0.5 * t + 0.02
        self._pocket_local = (
            kx + gap * along[0] + gap * side[0],
            ky + gap * along[1] + gap * side[1],
        )
        self._corner_local = (kx, ky)
        self._plan: list[int] = []

    def _cost(self, info) -> float:
        disc = info["disc_position"]
        reach = self.env.interaction_radius
        d = math.hypot(disc[0], disc[1])
        cost = d
        if d > reach - 0.05:
            (kx, ky) = info["hook_points"][1]
            angle = info["hook_angle"]
            c, s = math.cos(angle), math.sin(angle)
            lx, ly = self._corner_local
            cx, cy = kx - (c * lx - s * ly), ky - (s * lx + c * ly)
            px, py = self._pocket_local
            pocket = (cx + c * px - s * py, cy + s * px + c * py)
            # Keep a hook point within reach, or the hook is lost for good.
            nearest = min(math.hypot(x, y) for x, y in info["hook_points"])
            cost += (
                5.0 * (d - reach + 0.05)
                + 2.0 * math.hypot(disc[0] - pocket[0], disc[1] - pocket[1])
                + 20.0 * max(0.0, nearest - reach + 0.15)
            )
        return cost

    def act(self, info) -> int:
        """The action to take in the configuration described by ``info``."""
        disc = tuple(info["disc_position"])
        (kx, ky) = info["hook_points"][1]
        angle = float(info["hook_angle"])
        c, s = math.cos(angle), math.sin(angle)
        lx, ly = self._corner_local
        hook_xy = (kx - (c * lx - s * ly), ky - (s * lx + c * ly))
        options = {"disc_position": disc, "hook_position": hook_xy, "hook_angle": angle}
        # Every first action, each followed by a few random continuations (and by the rest of
        # the previous plan): the first action is then chosen exhaustively.
        tails = self.rng.integers(1, N_ACTIONS, size=(self.n_sequences, self.horizon - 1)).tolist()
        if len(self._plan) > 2:
            tails.append(self._plan[2:] + [int(self.rng.integers(1, N_ACTIONS))])
        best, best_cost = None, math.inf
        model = self.model
        for first in range(1, N_ACTIONS):
            for tail in tails:
                sequence = [first, *tail]
                model.reset(options=options)
                cost = 0.0
                for depth, a in enumerate(sequence):
                    _, _, terminated, _, step_info = model.step(a)
                    if terminated:
                        cost = -100.0 + depth  # reaching the goal sooner is better
                        break
                    cost = self._cost(step_info)
                if cost < best_cost:
                    best, best_cost = sequence, cost
        self._plan = list(best)
        return best[0]


def run_episode(env, controller, *, seed=None, scenario=None, max_steps: int | None = None):
    """Run one episode with ``controller``; return ``(success, n_actions)``."""
    options = None if scenario is None else {"scenario": scenario}
    _, info = env.reset(seed=seed, options=options)
    controller._plan = []
    limit = env.unwrapped.max_steps if max_steps is None else max_steps
    for step in range(1, limit + 1):
        _, _, terminated, truncated, info = env.step(controller.act(info))
        if terminated:
            return True, step
        if truncated:
            break
    return False, limit
