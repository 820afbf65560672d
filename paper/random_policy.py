"""How often does a uniformly random policy solve each scenario, and reach the disc at all?

    python paper/random_policy.py [--episodes 300] [--seed 0]

In world v1 (the world of the committed results; ``paper/calibrate_world.py`` measures v2 and the
other candidate worlds). For every frame and scenario: the fraction of episodes (100 actions at
most, action noise 0.1) in which uniformly random actions bring the disc into the goal, and, for
``mediated``, the fraction in which the disc ever enters the interaction range (the hook was used).
An epsilon-greedy learner that starts from zero values needs such successes to learn anything.
Writes ``paper/results/random_policy.nc`` and the markdown table into the ``random-policy`` block
of ``paper/README.md``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
sys.path.insert(0, str(PAPER.parent))

from domains.mediated import FRAMES, SCENARIOS, MediatedInteractionEnv  # noqa: E402


def random_episodes(frame, scenario, n_episodes, seed):
    env = MediatedInteractionEnv(frame=frame, scenario=scenario, world="v1")  # the v1 table
    walk_seed, env_seed = np.random.SeedSequence(seed).spawn(2)
    rng = np.random.default_rng(walk_seed)
    env.reset(seed=int(env_seed.generate_state(1)[0]))
    success = reached = 0
    for k in range(n_episodes):
        if k:
            env.reset()
        in_range = False
        for _ in range(env.max_steps):
            _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
            in_range |= math.hypot(*info["disc_position"]) <= env.interaction_radius
            if terminated or truncated:
                break
        success += bool(terminated)
        reached += in_range
    return success / n_episodes, reached / n_episodes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    shape = (len(FRAMES), len(SCENARIOS))
    success, reached = np.zeros(shape), np.zeros(shape)
    for i, frame in enumerate(FRAMES):
        for j, scenario in enumerate(SCENARIOS):
            success[i, j], reached[i, j] = random_episodes(frame, scenario, args.episodes,
                                                           args.seed)  # fmt: skip
    ds = xr.Dataset(
        {
            "success_rate": (("frame", "scenario"), success,
                             {"units": "1", "long_name": "episodes solved by random actions"}),
            "disc_in_range_rate": (("frame", "scenario"), reached,
                                   {"units": "1",
                                    "long_name": "episodes in which the disc was in range"}),
        },
        coords={"frame": list(FRAMES), "scenario": list(SCENARIOS)},
        attrs={"episodes": args.episodes, "seed": args.seed},
    )  # fmt: skip
    (PAPER / "results").mkdir(exist_ok=True)
    ds.to_netcdf(PAPER / "results" / "random_policy.nc")

    lines = [f"Produced by `.venv/bin/python paper/random_policy.py --episodes {args.episodes} "
             f"--seed {args.seed}`: fraction of {args.episodes} episodes of uniformly random "
             "actions that reach the goal (and, for `mediated`, that ever bring the disc into "
             "the interaction range).", "",
             "| frame | single | mediated | mixed | mediated: disc in range |",
             "|---|---|---|---|---|"]  # fmt: skip
    for i, frame in enumerate(FRAMES):
        cells = " | ".join(f"{success[i, j]:.3f}" for j in range(len(SCENARIOS)))
        lines.append(f"| {frame} | {cells} | {reached[i, SCENARIOS.index('mediated')]:.3f} |")
    table = "\n".join(lines) + "\n"
    print(table)
    sys.path.insert(0, str(PAPER))
    from make_paper import replace_block

    readme = PAPER / "README.md"
    readme.write_text(replace_block(readme.read_text(), "random-policy", table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
