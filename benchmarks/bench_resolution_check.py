"""Cost of measure_control's resolution check, as a ratio against the same call without it.

The check fits a second tessellation with n_cells // 4 cells to each run's walk and estimates M
in it (issue 22: at most 2x the cost). Both calls run serially in this process on the same
seeds (Pendulum-v1 with five torques), alternated; CPU time of the process, the best of
``--repeat`` calls each.

Run: python benchmarks/bench_resolution_check.py [--n-transitions 50000] [--n-cells 1000]
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium as gym

import infocontrol as ic
from infocontrol.exceptions import ResolutionWarning


def pendulum():
    return ic.DiscreteActionSet(gym.make("Pendulum-v1"), [-2.0, -1.0, 0.0, 1.0, 2.0])


def cpu_time(check: bool, args) -> float:
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResolutionWarning)
        ic.measure_control(pendulum, n_transitions=args.n_transitions, n_cells=args.n_cells,
                           n_runs=args.runs, method="cells", check_resolution=check,
                           executor="serial", rng=0, progress=False)  # fmt: skip
    return time.process_time() - t0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-transitions", type=int, default=50_000)
    parser.add_argument("--n-cells", type=int, default=1000)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    if args.n_transitions < 2 or args.n_cells < 8 or args.runs < 1 or args.repeat < 1:
        parser.error("--n-transitions >= 2, --n-cells >= 8, --runs and --repeat >= 1")
    cpu_time(True, argparse.Namespace(**{**vars(args), "n_transitions": 200, "n_cells": 8}))
    # Alternated, the best of each: the load of a shared machine drifts between calls.
    pairs = [(cpu_time(True, args), cpu_time(False, args)) for _ in range(args.repeat)]
    with_check, without = min(p[0] for p in pairs), min(p[1] for p in pairs)
    print(f"N = {args.n_transitions}, n_cells = {args.n_cells}, {args.runs} runs, serial")
    print(f"without the check: {without:.2f} s CPU; with it: {with_check:.2f} s CPU")
    print(f"ratio: {with_check / without:.2f}x (goal: <= 2x)")


if __name__ == "__main__":
    main()
