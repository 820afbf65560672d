"""The command line of the paper's study scripts (``explore_predictors.py``, ``run_study2.py``):
one parser and one way to end, so that every script resumes, reports and exits alike."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path

from infocontrol import study


def study_parser(prog: str, description: str, *, scales, domains, default_scale: str,
                 committed: Path) -> argparse.ArgumentParser:  # fmt: skip
    """``--scale``, ``--out``, ``--jobs``, ``--domains``, ``--no-progress``; ``committed`` is
    the default ``--out`` of the full scale (the results in the repository)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--scale", choices=tuple(scales), default=default_scale)
    parser.add_argument("--out", type=study.writable_directory, default=None,
                        help=f"results directory (default for full: {committed})")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (1: this one)")
    parser.add_argument("--domains", nargs="+", choices=tuple(domains), default=())
    parser.add_argument("--no-progress", action="store_true")
    return parser


def parse(parser: argparse.ArgumentParser, argv, committed: Path) -> tuple:
    """The arguments and the results directory; a bad combination is a usage error (exit 2)."""
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"argument --jobs: must be an int in the range [1, inf). Got {args.jobs}.")
    if args.out is None and args.scale != "full":
        parser.error("argument --out: required for a scale other than full (the committed "
                     "results are the full scale's)")  # fmt: skip
    return args, Path(args.out) if args.out else committed


def report(done, out: Path, tables: str) -> None:
    """One line: how many units are stored, what this run did, where the tables come from."""
    total = len(done.results)
    print(f"{total - done.missing} of {total} units in {out}/units ({done.computed} computed, "
          f"{done.reused} reused, {done.wall_time:.0f} s wall); tables: {tables}")  # fmt: skip


def run_main(body: Callable[[], int], prog: str) -> int:
    """``body()`` with SIGTERM handled as Ctrl-C is: 0 done (or a part), 1 a unit or an output
    could not be written (the message names the cause), 130 interrupted, 143 terminated
    (finished units are kept, and ``runs.jsonl`` records the stop)."""
    from infocontrol._longrun import raise_on_sigterm
    from infocontrol.results import StoreWriteError

    try:
        with raise_on_sigterm():
            return body()
    except KeyboardInterrupt as exc:
        sigterm = "SIGTERM" in str(exc)
        print(f"{'terminated (SIGTERM)' if sigterm else 'interrupted'}; finished units are kept: "
              "run the same command to resume.", file=sys.stderr)  # fmt: skip
        return 143 if sigterm else 130
    except StoreWriteError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1


def exit_with(code: int) -> None:
    """End the script; after an interruption, within 30 s even if a process pool's teardown
    hangs (everything is recorded by then)."""
    if code in (130, 143):
        from infocontrol._longrun import exit_within

        exit_within(30, code)
    raise SystemExit(code)


def run_units(fn, units, out, *, jobs: int, finish, progress: bool, log: dict, warm_up=None):
    """:func:`infocontrol.study.run_study` on ``jobs`` local processes (1: this one)."""
    where = {"jobs": jobs}
    with warnings.catch_warnings():
        # A state where M_n's Monte Carlo has one draw per component, or a tiny smoke walk.
        warnings.simplefilter("ignore", RuntimeWarning)
        return study.run_study(
            fn, units, out, executor=partial(study.make_executor, **where),
            n_jobs=jobs if jobs > 1 else None, finish=finish, progress=progress,
            log={**log, "executor": study.executor_name(**where)}, warm_up=warm_up,
        )  # fmt: skip


def main(argv, *, run: Callable, script: str, doc: str, scales, domains, default_scale: str,
         committed: Path, root: Path, tables: str) -> int:  # fmt: skip
    """The whole command line of a study script: parse, ``run(scale, out=, jobs=, domains=,
    progress=)``, report (``tables``: the script that tabulates ``--results``), exit code."""
    prog = Path(script).name
    parser = study_parser(prog, doc.split("\n")[0], scales=scales, domains=domains,
                          default_scale=default_scale,
                          committed=committed.relative_to(root))  # fmt: skip
    args, out = parse(parser, argv, committed)

    def body() -> int:
        done = run(args.scale, out=out, jobs=args.jobs, domains=tuple(args.domains),
                   progress=not args.no_progress)  # fmt: skip
        report(done, out, f"python {tables} --results {out}")
        return 0

    return run_main(body, prog)
