"""Time of ``import infocontrol`` now against the commit before the lazy submodules.

Since issue 26, ``infocontrol.study``, ``.learning``, ``.testing`` and ``.plotting`` are attributes
of the package, imported on first access (PEP 562). This checks that the plain import did not get
slower: each side runs in fresh interpreters, alternately (before, now, before, now, ...) so that
both see the same load on a shared machine, from a directory outside the checkout with only its
own source tree on ``PYTHONPATH``. Three measures, each the median over the runs:

- ``-X importtime``: the cumulative time of the ``infocontrol`` import inside the interpreter;
- wall clock of the whole ``python -c "import infocontrol"`` process (interpreter start included);
- CPU time (user + system) of that process, the least sensitive to other work on the machine.

The previous code is ``git archive REV`` of the package (default: f5c1db5, where this session
started); "now" is the working tree, or ``git archive`` of ``--now REV`` (to leave out other
uncommitted work). A last row times what a user of the study engine pays:
``import infocontrol, infocontrol.study`` before against ``import infocontrol; infocontrol.study``
now.

    python benchmarks/bench_import.py [--runs 10] [--before f5c1db5] [--now REV]
"""

from __future__ import annotations

import argparse
import io
import os
import re
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract(rev: str, into: Path) -> Path:
    """The package ``infocontrol`` as it was at ``rev``, in a directory of its own."""
    archive = subprocess.run(
        ["git", "archive", "--format=tar", rev, "infocontrol"],
        cwd=ROOT, capture_output=True, check=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return into


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(tree: Path, code: str, cwd: Path) -> tuple[float, float, float]:
    """One fresh interpreter: cumulative import time of infocontrol, wall and CPU time, in s."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cpu = _children_cpu()
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", code],
        cwd=cwd, env=env, capture_output=True, text=True, check=True,
    )
    wall = time.perf_counter() - start
    cpu = _children_cpu() - cpu
    # The line of the top-level package: "import time: self | cumulative | infocontrol".
    (cumulative,) = re.findall(r"^import time:\s*\d+ \|\s*(\d+) \| infocontrol$", out.stderr, re.M)
    return int(cumulative) * 1e-6, wall, cpu


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="fresh interpreters per side")
    parser.add_argument("--before", default="f5c1db5", help="git revision of the previous code")
    parser.add_argument("--now", default=None, help="git revision to time (default: working tree)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs must be an int >= 1. Got {args.runs} instead.")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        before = extract(args.before, tmp / "before")
        now = ROOT if args.now is None else extract(args.now, tmp / "now")
        check = "import infocontrol, sys; print(infocontrol.__file__)"
        for tree in (before, now):
            # Untimed: writes the bytecode caches, and checks which tree is imported.
            out = subprocess.run(
                [sys.executable, "-c", check], cwd=tmp, capture_output=True, text=True, check=True,
                env={**os.environ, "PYTHONPATH": str(tree)},
            ).stdout
            assert Path(out.strip()).is_relative_to(tree), out
        cases = [
            ("import infocontrol", "import infocontrol", "import infocontrol"),
            ("... and infocontrol.study", "import infocontrol, infocontrol.study",
             "import infocontrol; infocontrol.study"),
        ]
        print(f"{args.runs} fresh interpreters per side, alternating; medians. "
              f"before = {args.before}, now = {args.now or 'working tree'}")
        print(f"{'':28s} {'before':>9s} {'now':>9s} {'now/before':>11s}   measure")
        for label, code_before, code_now in cases:
            times = {"before": [], "now": []}
            for _ in range(args.runs):
                times["before"].append(run(before, code_before, tmp))
                times["now"].append(run(now, code_now, tmp))
            measures = ("-X importtime, cumulative", "process wall clock", "process CPU time")
            for i, measure in enumerate(measures):
                b = statistics.median(t[i] for t in times["before"])
                n = statistics.median(t[i] for t in times["now"])
                print(f"{label:28s} {b:8.3f}s {n:8.3f}s {n / b:10.2f}x   {measure}")


if __name__ == "__main__":
    main()
