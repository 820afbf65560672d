"""Recompute stored units of a Table 1 run with the current code and compare them, value by value.

    python paper/verify_units.py [--scale paper] [--kind mi] [--first 0] [--count N]
    python paper/verify_units.py --results paper/results/paper-v2 --kind learn --count 2
    python paper/verify_units.py --study [--domain gridworld] --kind learn --count 2
    python paper/verify_units.py --knn --count 2      # the MI units with the kNN estimate
    python paper/verify_units.py --study2 --kind explore --count 2    # the second study's
    python paper/verify_units.py --explore --domain gridworld --count 2  # issue 24's exploratory
    python paper/verify_units.py --kind all --against results/rerun   # a rerun's units instead

Each selected unit of the grid of ``examples/reproduce_table1.py`` is run again from its
configuration alone (``domains.mediated.units.run_unit``, in this process) and compared with the
unit stored under ``paper/results/<scale>/units`` (committed for the paper scale), or under
``--results DIR`` (a directory named like the grid: ``paper-v2`` is world v2 at the paper scale);
every variable but the timings must be identical, and the stored file must match its digest.
With ``--study`` the units are those of the validation study (``examples/validation_study.py``,
its grid at the scale its ``runs.jsonl`` records) under ``paper/results/study`` or ``--results``;
with ``--study2`` those of the second study (``paper/run_study2.py``, ``paper/results/study2``),
with ``--explore`` those of the exploratory analysis (``paper/explore_predictors.py``,
``paper/results/explore``).
Use it after changing a kernel that should not change results (a faster algorithm, threads), or
on a new machine. ``--against DIR`` recomputes nothing: it compares the stored units with those
another run of the same grid wrote to ``DIR/units`` (``reproduce_table1.py --out DIR``, e.g. a
fresh paper-scale run), each of them verified against its digest first. At the paper scale an
MI unit takes ~7 s, a learning unit ~10-15 s. Exits 1 if any unit differs or is missing.

This is what a unit's code digest cannot see (``infocontrol.study.code_digest`` hashes the unit
function and its module's helpers, not the library they call): a library change that alters a
number shows here. The script also counts the checked units whose sidecar records another code
digest than today's (``run_study`` would recompute them); once they verify identical,
``paper/stamp_units.py`` gives them today's digest.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

PAPER = Path(__file__).resolve().parent
sys.path.insert(0, str(PAPER.parent))
sys.path.insert(0, str(PAPER.parent / "examples"))
sys.path.insert(0, str(PAPER))

import reproduce_table1 as rt1  # noqa: E402
import validation_study as vs  # noqa: E402

from domains.mediated.units import run_unit  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402
from infocontrol.study import code_digest  # noqa: E402


def differing(new, old) -> list[str]:
    """Variables (timings aside) whose values differ between two unit datasets."""
    names = [v for v in old.data_vars if "second" not in v and "time" not in v]
    return [v for v in names if v not in new or not new[v].equals(old[v])]


def _study_grid(name: str) -> dict:
    """The domains, scales, grid (scale, domains -> units) and unit function of a study."""
    if name == "study":
        protocol = vs.load_protocol()
        return {"domains": list(protocol["domains"]), "scales": vs.SCALES,
                "units": lambda scale, d: vs.build_units(protocol, scale, domains=d),
                "compute": vs.run_unit}  # fmt: skip
    if name == "study2":
        import run_study2 as rs

        protocol = rs.load_protocol()
        return {"domains": list(protocol["domains"]), "scales": rs.SCALES,
                "units": lambda scale, d: rs.build_units(protocol, scale, domains=d),
                "compute": rs.run_unit}  # fmt: skip
    import explore_predictors as ep

    return {"domains": list(ep.ORDER), "scales": ep.SCALES,
            "units": lambda scale, d: ep.build_units(scale, domains=d),
            "compute": ep.explore_unit}  # fmt: skip


def int_at_least(low: int):
    """An argparse type: an int >= ``low`` (a usage error otherwise)."""

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an int >= {low}; got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an int >= {low}; got {value}")
        return value

    return convert


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.splitlines()[0])
    parser.add_argument("--scale", default="paper", help="paper/results/<scale> to check (paper)")
    parser.add_argument("--results", type=Path, default=None,
                        help="directory to check instead, named <scale>[-<world>]")  # fmt: skip
    parser.add_argument("--study", action="store_true",
                        help="the validation study's units (default paper/results/study)")
    parser.add_argument("--study2", action="store_true",
                        help="the second study's units (default paper/results/study2)")
    parser.add_argument("--explore", action="store_true",
                        help="the exploratory units of issue 24 (default paper/results/explore)")
    parser.add_argument("--domain", default=None,
                        help="with --study, --study2 or --explore: one domain's units only")
    parser.add_argument("--knn", action="store_true",
                        help="the grid's MI units with the kNN estimate added (issue 13)")
    parser.add_argument("--kind", default="mi", choices=["mi", "explore", "learn", "all"],
                        help="explore: the second study's units of the issue-24 predictors")
    parser.add_argument("--first", type=int_at_least(0), default=0,
                        help="index of the first unit (0)")  # fmt: skip
    parser.add_argument("--count", type=int_at_least(1), default=None,
                        help="units to check from --first (all the rest)")  # fmt: skip
    parser.add_argument("--against", type=Path, default=None,
                        help="compare with another run's --out DIR instead")  # fmt: skip
    args = parser.parse_args(argv)
    studies = [name for name in ("study", "study2", "explore") if getattr(args, name)]
    if len(studies) > 1:
        parser.error(f"--{' and --'.join(studies)} are alternatives (one study's units at a time)")
    study_name = studies[0] if studies else None
    if args.domain is not None and not study_name:
        parser.error("--domain needs --study, --study2 or --explore")
    if args.knn and study_name:
        parser.error("--knn is for a Table 1 grid (the study's units hold their kNN estimate)")
    if args.kind == "explore" and study_name not in ("study2", "explore"):
        parser.error("--kind explore needs --study2 or --explore (only they have such units)")
    default = study_name or args.scale
    results = args.results or PAPER / "results" / default
    directory = results / "units"
    if not directory.is_dir():  # UnitStore would create it, and make_paper.py then sees a grid
        print(f"{directory}: no stored units to verify")
        return 1
    store = UnitStore(directory)
    other = None
    if args.against is not None:
        if not (args.against / "units").is_dir():
            print(f"{args.against / 'units'}: no units to compare with")
            return 1
        other = UnitStore(args.against / "units")
    if study_name:
        grid = _study_grid(study_name)
        if args.domain is not None and args.domain not in grid["domains"]:
            parser.error(f"--domain must be one of {', '.join(grid['domains'])}; "
                         f"got {args.domain!r}")  # fmt: skip
        log = (results / "runs.jsonl").read_text().splitlines()
        scale = grid["scales"][json.loads(log[-1])["scale"]]
        units = grid["units"](scale, (args.domain,) if args.domain else ())
        compute = grid["compute"]
        if study_name == "explore" and args.kind == "mi":  # its only kind
            args.kind = "explore"
    else:
        cfg = rt1.results_config(results)
        if args.knn:  # extra MI units, keyed apart by their estimate list (as make_paper finds)
            cfg = dataclasses.replace(cfg, estimates=(*cfg.estimates, "knn"))
        units = rt1.build_units(cfg)
        compute = run_unit
    if args.kind != "all":
        # "mi": every unit that is not learning (a Table 1 grid's shared-cells units too)
        units = [u for u in units if u["kind"] == args.kind
                 or (args.kind == "mi" and u["kind"] not in ("learn", "explore"))]  # fmt: skip
    if args.first >= len(units):  # else "0 of 0 units identical" would pass
        parser.error(f"argument --first: must be below the {len(units)} selected units; "
                     f"got {args.first}")  # fmt: skip
    left = len(units) - args.first
    if args.count is not None and args.count > left:
        parser.error(f"argument --count: {left} units from --first {args.first} on; "
                     f"got {args.count}")  # fmt: skip
    units = units[args.first : None if args.count is None else args.first + args.count]
    bad, stale = 0, 0
    today = UnitStore(directory, code=code_digest(compute))  # run_study's view of the store
    for unit in units:
        name = " ".join(
            ",".join(unit[k]) if isinstance(unit.get(k), dict) else str(unit.get(k))
            for k in ("kind", "domain", "action_set", "frame", "scenario", "representation",
                      "run")  # fmt: skip
            if k in unit
        )
        status = store.check(unit)  # the stored bytes against their digest
        if status != "ok":
            hint, estimates = "", unit.get("estimates")  # learning units have none
            if status == "missing" and not args.knn and estimates and "knn" not in estimates:
                with_knn = dict(unit, estimates=[*estimates, "knn"])
                if store.check(with_knn) == "ok":  # this grid's MI units carry the kNN estimate
                    hint = " (its MI units are stored with the kNN estimate: add --knn)"
            print(f"{name}: {'not stored' if status == 'missing' else status}{hint}", flush=True)
            bad += 1
            continue
        stale += today.check(unit) != "ok"  # verified bytes, but another code's digest
        t = time.perf_counter()
        if other is not None:
            status = other.check(unit)
            if status != "ok":
                print(f"{name}: {'not in ' + str(args.against) if status == 'missing' else status}",
                      flush=True)  # fmt: skip
                bad += 1
                continue
        diff = differing(compute(unit) if other is None else other.load(unit), store.load(unit))
        bad += bool(diff)
        verdict = f"differs in {', '.join(diff)}" if diff else "identical"
        print(f"{name}: {verdict} ({time.perf_counter() - t:.1f} s)", flush=True)
    print(f"{len(units) - bad} of {len(units)} units identical to the stored ones")
    if stale:
        print(f"{stale} of them carry another code digest than today's {today.code} (run_study "
              "recomputes them): once they verify, paper/stamp_units.py gives them today's")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
