"""The command line of the paper's study scripts (``explore_predictors.py``, ``run_study2.py``):
one parser and one way to end, so that every script resumes, reports and exits alike."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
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
