"""Which candidate frames are degenerate or duplicates? Geometry only: no M, no learning.

    .venv/bin/python paper/study/check_frames.py [--configurations 2000] [--seed 0]

For configurations of the default world's `mixed` resets and every pick, each candidate frame's
directions are computed. A frame is *degenerate* at a (configuration, pick) when a fallback
decides a direction (x or y within 1e-6 of the origin, or e2 parallel to e1); it is a
*duplicate* of another when its four push directions {+e1, -e1, +e2, -e2} equal the other's as a
set at every configuration and pick (the same action set up to relabelling). The
pre-registration (paper/study/preregistration.md) lists the frames this keeps.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from domains.mediated import FRAMES, Frame, MediatedInteractionEnv
from domains.mediated.frames import salient_points

# The paper's six frames, then candidates built from the named salient points.
CANDIDATES = {
    **FRAMES,
    "disc_goal": Frame("disc", "goal"),
    "goal_disc": Frame("goal", "disc"),
    "fixpoint_goal": Frame("fixpoint", "goal"),
    "fixpoint_disc": Frame("fixpoint", "disc"),
    "centroid_goal": Frame("centroid", "goal"),
    "centroid_disc": Frame("centroid", "disc"),
    "disc_hook_end_goal": Frame("disc", "hook_end", "goal"),
    "disc_corner_goal": Frame("disc", "corner", "goal"),
    "fixpoint_goal_disc": Frame("fixpoint", "goal", "disc"),
    "hook_frame": Frame("corner", "hook_end", "hook_tip"),
    "fixpoint_next_goal": Frame("fixpoint", "next_fixpoint", "goal"),
    "centroid_fixpoint_goal": Frame("centroid", "fixpoint", "goal"),
    "goal_disc_fixpoint": Frame("goal", "disc", "fixpoint"),
    "hook_tip_disc": Frame("hook_tip", "disc"),
    "corner_disc": Frame("corner", "disc"),
    "hook_end_disc": Frame("hook_end", "disc"),
    "goal_fixpoint": Frame("goal", "fixpoint"),
    "goal_fixpoint_disc": Frame("goal", "fixpoint", "disc"),
    "disc_fixpoint_goal": Frame("disc", "fixpoint", "goal"),
}


def degenerate(frame: Frame, points) -> bool:
    """Whether a fallback decides one of the frame's directions at these points."""
    o, x = points[frame._io], points[frame._ix]
    ax, ay = x[0] - o[0], x[1] - o[1]
    if math.hypot(ax, ay) < 1e-6:
        return True
    if frame._iy is None:
        return False
    y = points[frame._iy]
    bx, by = y[0] - o[0], y[1] - o[1]
    nb = math.hypot(bx, by)
    return nb < 1e-6 or abs(ax * by - ay * bx) / (math.hypot(ax, ay) * nb) < 1e-6


def push_set(frame: Frame, points, angle: float) -> np.ndarray:
    """The four push directions, rounded and sorted: equal arrays mean the same action set."""
    e1x, e1y, e2x, e2y = frame.directions(points, angle)
    d = np.array([[e1x, e1y], [-e1x, -e1y], [e2x, e2y], [-e2x, -e2y]])
    d = np.round(d, 9) + 0.0
    return d[np.lexsort(d.T[::-1])]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configurations", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = MediatedInteractionEnv(scenario="mixed")
    names = list(CANDIDATES)
    degenerate_count = dict.fromkeys(names, 0)
    same = np.ones((len(names), len(names)), dtype=bool)
    n = 0
    for seed in np.random.SeedSequence(args.seed).generate_state(args.configurations):
        env.reset(seed=int(seed))
        disc, tip, corner, end, centroid, angle = env.unwrapped._state
        for pick in range(1, 5):
            points = salient_points(disc, tip, corner, end, centroid, pick)
            body_angle = env.unwrapped.physics.disc_angle() if pick == 1 else angle
            sets = [push_set(CANDIDATES[k], points, body_angle) for k in names]
            for i, k in enumerate(names):
                degenerate_count[k] += degenerate(CANDIDATES[k], points)
                for j in range(i + 1, len(names)):
                    same[i, j] &= np.array_equal(sets[i], sets[j])
            n += 1
    print(f"{args.configurations} configurations x 4 picks = {n} cases, seed {args.seed}")
    print(f"{'frame':24s} {'definition':36s} degenerate  duplicate of")
    for i, k in enumerate(names):
        dup = [names[j] for j in range(i) if same[j, i]]
        print(f"{k:24s} {CANDIDATES[k]!r:36s} {degenerate_count[k] / n:10.3f}  {', '.join(dup)}")


if __name__ == "__main__":
    main()
