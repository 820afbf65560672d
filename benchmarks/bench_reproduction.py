"""Project the wall time of the paper-scale reproduction from measured throughput.

    python benchmarks/bench_reproduction.py [--jobs 2] [--learn-steps 40000]

Measures, in this process (one core), the three kinds of work the paper-scale grid consists of:
learning steps (environment + Q(lambda) update), greedy evaluation steps, and one MI unit
(random walk + Voronoi tessellation + every M estimate) at the paper's size. It then projects
the grid of ``--scale paper`` (6 frames x 20 MI runs; 6 frames x 3 scenarios x 2
representations x 20 learning runs of 500,000 steps, 26 evaluations x 100 episodes) onto
``--jobs`` cores and prints the projection as a ratio to the 3-hour goal. Evaluation episodes
are charged at their measured mean length and, as an upper bound, at the full 100 steps.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))

import reproduce_table1 as rt  # noqa: E402

from domains.mediated.units import learning_unit, mi_unit  # noqa: E402

GOAL_HOURS = 3.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=2, help="cores of the target machine")
    parser.add_argument("--learn-steps", type=int, default=40_000,
                        help="learning steps per measured unit")  # fmt: skip
    args = parser.parse_args(argv)
    paper = rt.make_config("paper")
    sci = rt.science(paper)

    # Learning: a sample of the grid (both representations, every scenario, two frames).
    sample = rt.science(rt.make_config("paper", learn_steps=args.learn_steps, n_checkpoints=4,
                                       eval_episodes=10))  # fmt: skip
    learning_unit(sample, "world", "single", "fsr", 0)  # compile outside the timing
    learning_unit(sample, "world", "single", "rbf", 0)
    learn_time = eval_steps = 0.0
    n_units = 0
    for frame in ("world", "disc_hook_goal"):
        for scenario in paper.scenarios:
            for rep in paper.representations:
                t0 = time.perf_counter()
                ds = learning_unit(sample, frame, scenario, rep, 0)
                learn_time += time.perf_counter() - t0
                eval_steps += float(ds["mean_episode_length"].sum()) * sample["eval_episodes"]
                n_units += 1
    total_steps = n_units * args.learn_steps + eval_steps
    rate = total_steps / learn_time
    mean_eval_len = eval_steps / (n_units * (sample["n_checkpoints"] + 1) * sample["eval_episodes"])

    # One MI unit at the paper's size.
    mi_unit(rt.science(rt.make_config("smoke")), "world", 0)  # compile
    t0 = time.perf_counter()
    mi_unit(sci, "disc_hook_goal", 0)
    mi_time = time.perf_counter() - t0

    n_learn = len(paper.frames) * len(paper.scenarios) * len(paper.representations) * 20
    n_mi = len(paper.frames) * paper.mi_runs
    evals = (paper.n_checkpoints + 1) * paper.eval_episodes
    per_unit = paper.learn_steps + evals * mean_eval_len
    per_unit_max = paper.learn_steps + evals * paper.max_steps
    core_s = n_learn * per_unit / rate + n_mi * mi_time
    core_s_max = n_learn * per_unit_max / rate + n_mi * mi_time
    hours = core_s / args.jobs / 3600
    hours_max = core_s_max / args.jobs / 3600
    print(
        f"learning + evaluation: {rate:,.0f} steps/s per core "
        f"(measured over {total_steps:,.0f} steps; mean evaluation episode {mean_eval_len:.0f})"
    )
    print(
        f"one MI unit (200,000 tuples, 10,000 cells, {len(sci['estimates'])} estimates): "
        f"{mi_time:.1f} s"
    )
    print(f"paper-scale grid: {n_learn} learning units + {n_mi} MI units")
    print(
        f"projected wall time on {args.jobs} cores: {hours:.2f} h "
        f"(upper bound with 100-step evaluation episodes: {hours_max:.2f} h)"
    )
    print(
        f"ratio to the {GOAL_HOURS:.0f} h goal: {hours / GOAL_HOURS:.2f} "
        f"(upper bound {hours_max / GOAL_HOURS:.2f}); below 1 meets it"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
