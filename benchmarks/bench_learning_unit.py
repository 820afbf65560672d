"""Learning-unit throughput (env steps per core-second) of this tree against an earlier commit.

    python benchmarks/bench_learning_unit.py [--base 57ae47a] [--steps 50000] [--evals 5]
        [--eval-episodes 20] [--repeats 2] [--frames world disc_hook_goal] [--mi] [--floor]

The peer is the same code before issue 11 (``--base``, checked out into a temporary
``git worktree`` under /tmp). Both trees run the very same learning units of the paper-scale
grid (every scenario x both representations x ``--frames``, run 0), shortened to ``--steps``
learning steps and ``--evals`` evaluations of ``--eval-episodes`` greedy episodes, each tree in a
subprocess of its own with ``PYTHONPATH`` set to it, alternating base / current ``--repeats``
times so that both see the same machine load. Throughput = (learning steps + evaluation steps)
/ process CPU time (core-seconds), summed over the units; the best repeat of each tree counts.
The script prints it per tree and per unit, the ratio (goal >= 2), and checks that both trees
produce identical results on every unit.

It then projects the paper-scale grid of ``reproduce_table1.py --scale paper`` (720 learning
units, 120 MI units with the default estimates; the kNN units are an extra run): each committed
learning unit's steps (500,000 plus its 26 x 100 evaluation episodes at their stored mean
length) over this tree's measured rate for its scenario and representation, plus the MI units
(their committed ``seconds``, or with ``--mi`` one MI unit timed in each tree, scaled), divided
by 2 cores. The same projection made with the base tree's rates is printed next to the sum of
the committed units' ``seconds`` (measured by that code), as a check of the method, and the
committed total scaled by the ratio of the two projections (which cancels the machine's load).

``--floor`` reruns each unit of the current tree with its compiled work timed (``CompiledTime``:
the learner's kernels, the compiled pushes and turns, the cffi calls that build each space) and
projects the grid once more at that CPU time: what the learning units would cost if no Python ran
around the compiled work, a bound on what any further work on the Python side can gain.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
UNITS = ROOT / "paper" / "results" / "paper" / "units"


def worker(args) -> None:
    """Run the units with the code on PYTHONPATH and print one JSON line per unit."""
    root = Path(os.environ["PYTHONPATH"].split(os.pathsep)[0])
    sys.path.insert(0, str(root / "examples"))
    import reproduce_table1 as rt

    try:  # the units' home since the study engine (issue 14); older trees keep them in the script
        from domains.mediated.units import learning_unit, mi_unit
    except ImportError:
        learning_unit, mi_unit = rt.learning_unit, rt.mi_unit
    from domains.mediated import SCENARIOS

    smoke = rt.science(rt.make_config("smoke"))
    for rep in ("rbf", "fsr"):  # compile (or load the numba cache) outside the timing
        learning_unit(smoke, "world", "mixed", rep, 0)
    floor = CompiledTime() if args.floor else None
    cfg = rt.science(rt.make_config("paper", learn_steps=args.steps, n_checkpoints=args.evals - 1,
                                    eval_episodes=args.eval_episodes))  # fmt: skip
    for frame in args.frames:
        for scenario in SCENARIOS:
            for rep in ("rbf", "fsr"):
                t0 = time.process_time()
                ds = learning_unit(cfg, frame, scenario, rep, 0)
                cpu = time.process_time() - t0
                eval_steps = float(ds["mean_episode_length"].sum()) * args.eval_episodes
                compiled = (
                    floor.measure(learning_unit, cfg, frame, scenario, rep) if floor else None
                )
                digest = hashlib.sha256()
                for var in ("mean_return", "success_rate", "mean_episode_length"):
                    digest.update(ds[var].values.tobytes())
                print(json.dumps({"unit": f"{frame} {scenario} {rep}", "cpu": cpu,
                                  "steps": args.steps + eval_steps,
                                  "digest": digest.hexdigest(), "compiled": compiled}),
                      flush=True)  # fmt: skip
    if args.mi:
        mi_unit(rt.science(rt.make_config("smoke")), "world", 0)  # compile
        t0 = time.process_time()
        mi_unit(rt.science(rt.make_config("paper")), "disc_hook_goal", 0)
        print(json.dumps({"unit": "mi", "cpu": time.process_time() - t0}), flush=True)


class CompiledTime:
    """CPU time a unit spends in compiled work: the learner's numba kernels, the compiled
    pushes and turns, and Chipmunk's C functions still called through cffi (building a space).

    Each of those calls is wrapped in a timer while the unit runs a second time; from every call
    the cost of a wrapped call that does no work (a trivial numba function with as many
    arguments, or the cheapest cffi call) is subtracted, so what is left is a lower bound on
    the C and numba work itself: the unit's time if every line of Python around it, and every
    crossing into it, cost nothing. Current tree only (it needs the compiled physics).
    """

    def __init__(self):
        import numpy as np
        from numba import njit

        import domains.mediated.physics as physics
        from domains.mediated import _ccall
        from infocontrol._kernels import lean, qlambda

        self.physics = physics
        self.targets = [(lean, "learn"), (lean, "greedy"), (qlambda, "agent"), (_ccall, "push"),
                        (_ccall, "turn")]  # fmt: skip
        self.kernel_seconds = self.c_seconds = 0.0
        self.kernel_calls = self.c_calls = 0

        @njit
        def nothing(a, b, c, d, e, f, g, h, i):
            return 0

        a = np.zeros(4)
        nothing(a, a, a, 0.0, 0, 0, a, a, 0)
        self.kernel_overhead = self._per_call(lambda: nothing(a, a, a, 0.0, 0, 0, a, a, 0), True)
        probe = physics.TablePhysics(compiled=False)
        probe.place((1.0, 0.0), (-1.0, 0.0), 0.0)
        get, hook = physics._lib.cpBodyGetAngle, probe.bodies[1]
        self.c_overhead = self._per_call(lambda: get(hook), False)

    def _per_call(self, fn, kernel, n=100_000):
        wrapped = self._wrap(fn, kernel)
        self.kernel_seconds = self.c_seconds = 0.0
        for _ in range(n):
            wrapped()
        seconds = self.kernel_seconds if kernel else self.c_seconds
        self.kernel_seconds = self.c_seconds = 0.0
        return seconds / n

    def _wrap(self, fn, kernel):
        clock = time.perf_counter

        def timed(*args):
            t0 = clock()
            out = fn(*args)
            if kernel:
                self.kernel_seconds += clock() - t0
                self.kernel_calls += 1
            else:
                self.c_seconds += clock() - t0
                self.c_calls += 1
            return out

        return timed

    def measure(self, learning_unit, cfg, frame, scenario, rep) -> float:
        """Lower bound of the unit's compiled CPU seconds (one instrumented rerun)."""
        saved = [(m, n, getattr(m, n)) for m, n in self.targets]
        lib, calls = self.physics._lib, self.physics._PUSH_CALLS
        wrap = self._wrap

        class Lib:  # every cffi function the physics looks up, timed
            def __getattr__(_, name):
                value = getattr(lib, name)
                return wrap(value, False) if callable(value) else value

        self.kernel_seconds = self.c_seconds = 0.0
        self.kernel_calls = self.c_calls = 0
        try:
            for module, name, fn in saved:
                setattr(module, name, wrap(fn, True))
            self.physics._lib = Lib()
            self.physics._PUSH_CALLS = tuple(wrap(f, False) for f in calls)
            learning_unit(cfg, frame, scenario, rep, 0)
        finally:
            for module, name, fn in saved:
                setattr(module, name, fn)
            self.physics._lib, self.physics._PUSH_CALLS = lib, calls
        kernel = self.kernel_seconds - self.kernel_calls * self.kernel_overhead
        c = self.c_seconds - self.c_calls * self.c_overhead
        return max(kernel, 0.0) + max(c, 0.0)


def run_tree(tree: Path, args) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--steps", str(args.steps),
           "--evals", str(args.evals), "--eval-episodes", str(args.eval_episodes),
           "--frames", *args.frames] + (["--mi"] if args.mi else [])  # fmt: skip
    if args.floor and tree == ROOT:
        cmd.append("--floor")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return {row["unit"]: row for row in map(json.loads, out.stdout.split("\n")[:-1])}


def base_tree(commit: str) -> Path:
    tree = Path("/tmp") / f"infocontrol-base-{commit}"
    if not tree.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit],
                       check=True, capture_output=True)  # fmt: skip
    return tree


def rate(rows: dict, keep) -> float:
    units = [r for u, r in rows.items() if u != "mi" and keep(u)]
    return sum(r["steps"] for r in units) / sum(r["cpu"] for r in units)


def project(rows: dict, mi_seconds: float, n_mi: int, learn_units) -> float:
    """Core-seconds of the paper-scale grid at the per-(scenario, representation) rates."""
    total = n_mi * mi_seconds
    for scenario, rep, steps in learn_units:
        total += steps / rate(rows, lambda u, s=scenario, r=rep: u.split()[1:] == [s, r])
    return total


def committed_grid():
    import xarray as xr

    learn, mi_seconds, learn_seconds = [], [], 0.0
    for path in sorted(UNITS.glob("*.nc")):
        ds = xr.load_dataset(path)
        if "scenario" not in ds.dims:
            # the reproduction's default estimates only: the kNN units are an extra run
            if "knn" not in ds["estimate"].values:
                mi_seconds.append(float(ds["seconds"].sum()))
            continue
        steps = 500_000 + float(ds["mean_episode_length"].sum()) * 100
        learn.append((str(ds.scenario.values[0]), str(ds.representation.values[0]), steps))
        learn_seconds += float(ds["seconds"].sum())
    return learn, mi_seconds, learn_seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="57ae47a", help="commit to compare against")
    parser.add_argument("--steps", type=int, default=50_000, help="learning steps per unit")
    parser.add_argument("--evals", type=int, default=5, help="evaluations per unit")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--frames", nargs="+", default=["world", "disc_hook_goal"])
    parser.add_argument("--mi", action="store_true", help="also time one paper-scale MI unit")
    parser.add_argument("--floor", action="store_true",
                        help="also time the current tree's compiled work")  # fmt: skip
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args)
        return 0

    trees = {"base": base_tree(args.base), "current": ROOT}
    best: dict[str, dict] = {}
    for _ in range(args.repeats):
        for name, tree in trees.items():
            rows = run_tree(tree, args)
            if name not in best or rate(rows, bool) > rate(best[name], bool):
                best[name] = rows
    base, cur = best["base"], best["current"]
    print(f"learning units: {args.steps:,} steps + {args.evals} x {args.eval_episodes} greedy "
          f"episodes each, frames {', '.join(args.frames)} x 3 scenarios x 2 representations; "
          f"best of {args.repeats} per tree, CPU time of one process")  # fmt: skip
    print(f"  {'unit':34s} {'base steps/s':>13s} {'current':>10s} {'ratio':>6s}  result")
    for unit in cur:
        if unit == "mi":
            continue
        b, c = base[unit], cur[unit]
        same = "identical" if b["digest"] == c["digest"] else "DIFFERENT"
        rb, rc = b["steps"] / b["cpu"], c["steps"] / c["cpu"]
        print(f"  {unit:34s} {rb:13,.0f} {rc:10,.0f} {rc / rb:6.2f}  {same}")
    rb, rc = rate(base, bool), rate(cur, bool)
    for label, keep in (("rbf", lambda u: u.endswith("rbf")), ("fsr", lambda u: u.endswith("fsr"))):
        print(f"  all {label} units: {rate(base, keep):,.0f} -> {rate(cur, keep):,.0f} steps per "
              f"core-second, ratio {rate(cur, keep) / rate(base, keep):.2f}")  # fmt: skip
    print(f"throughput: base ({args.base}) {rb:,.0f}, current {rc:,.0f} steps per core-second; "
          f"ratio {rc / rb:.2f} (goal >= 2)")  # fmt: skip
    identical = all(base[u].get("digest") == cur[u].get("digest") for u in cur)
    print(f"results identical on every unit: {identical}")

    learn_units, mi_seconds, learn_seconds = committed_grid()
    if not learn_units:
        return 0 if identical else 1
    mi_old = sum(mi_seconds) / len(mi_seconds)
    mi_new = mi_old * (cur["mi"]["cpu"] / base["mi"]["cpu"] if args.mi else 1.0)
    n_mi = len(mi_seconds)
    grid_base = project(base, mi_old, n_mi, learn_units)
    grid_cur = project(cur, mi_new, n_mi, learn_units)
    print(f"paper-scale grid ({len(learn_units)} learning + {n_mi} MI units): committed units' "
          f"seconds sum to {learn_seconds + sum(mi_seconds):,.0f} core-s; projected from this "
          f"run's rates: base {grid_base:,.0f} core-s, current {grid_cur:,.0f} core-s")  # fmt: skip
    mi_note = "scaled by the measured MI ratio" if args.mi else "at their committed seconds"
    print(f"projected wall time of the grid on 2 cores: {grid_cur / 2 / 3600:.2f} h "
          f"(goal <= 1 h; MI units {mi_note})")  # fmt: skip
    # The machine's load differs between this run and the committed one: scale the committed
    # total by this run's current / base projection instead.
    scaled = (learn_seconds + sum(mi_seconds)) * grid_cur / grid_base
    print(f"committed seconds x (current / base projection): {scaled:,.0f} core-s, "
          f"{scaled / 2 / 3600:.2f} h on 2 cores")  # fmt: skip
    if args.floor:
        # The same projection with each unit's CPU time cut to its compiled work.
        floor = {u: {**r, "cpu": r["compiled"]} for u, r in cur.items() if u != "mi"}
        share = sum(r["compiled"] for r in floor.values()) / sum(cur[u]["cpu"] for u in floor)
        learn_cur = grid_cur - n_mi * mi_new
        learn_floor = project(floor, 0.0, 0, learn_units)
        print(f"compiled work (learner kernels, compiled actions, Chipmunk through cffi): "
              f"{share:.0%} of the current units' CPU time")  # fmt: skip
        print(f"learning units: {learn_cur:,.0f} core-s projected now, {learn_floor:,.0f} "
              f"core-s if no Python ran around the compiled work; with the MI units "
              f"({n_mi * mi_new:,.0f} core-s): {(learn_floor + n_mi * mi_new) / 7200:.2f} h "
              f"on 2 cores")  # fmt: skip
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
