"""EXPLORATORY: tabulate the new predictors of issue 24 against the first study's learning.

    python paper/make_explore.py                                   # -> paper/EXPLORATORY.md
    python paper/make_explore.py --results /tmp/explore --out /tmp/explore/EXPLORATORY.md

Reads the units of ``paper/explore_predictors.py`` (a domain enters once all its units are
stored; the text says which are missing), the first study's committed learning metric and its
primary M (``paper/results/study``: ``learning.nc``, ``predictors.nc``; nothing there is
written), and computes, per domain and predictor, the Spearman correlation of the action sets'
mean predictor with their mean learning metric and a 95% interval from a hierarchical bootstrap
(``infocontrol.study.hierarchical_spearman``): the action sets are resampled with replacement,
then within every drawn set its predictor runs and its learning runs (independently), so that
the interval says how much the correlation moves with other action sets of the same kind as
well as with other runs. This analysis was committed (cd34d6c) while the first units were
running, before any was read: the bootstrap has 2,000 replicates seeded from
``SeedSequence(2026, spawn_key=(4, d))`` for domain d (the same for every predictor of a
domain: the replicates are paired), and the pooled figure is the mean of the within-domain
correlations over the domains where a predictor is defined, its interval from the mean of the
domains' replicates. It is descriptive: no test, no p-value.

The generated block of ``paper/EXPLORATORY.md`` (between its ``generated:explore`` markers)
is replaced; the text around it is kept (a file without the markers gets a short header and
the block).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
for _p in (ROOT, ROOT / "examples", PAPER):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import explore_predictors as ep  # noqa: E402
import validation_study as vs  # noqa: E402
from _blocks import block_body, write_block  # noqa: E402

from infocontrol import study  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402
from infocontrol.study import hierarchical_spearman  # noqa: E402 (study2 uses it here)

STUDY = PAPER / "results" / "study"
DOC = PAPER / "EXPLORATORY.md"
ANALYSIS = 4  # spawn key of the bootstrap (explore units: 3; the first study: 0-2)
N_BOOTSTRAP = 2000
STUDY_M = "study_M"  # the first study's primary M, read from its committed units
LABELS = {
    STUDY_M: "M, first study's primary",
    "M_1": "M_1 (σ 0.1)",
    "M_4": "M_4 (σ 0.1)",
    "random_return": "random-policy return",
    "success_rate": "random-policy success rate",
    "imitation": "imitation fidelity (0 = perfect)",
    "policy_complexity": "H(A*) plug-in",
    "policy_complexity_grassberger": "H(A*) Grassberger",
}


def load(results: Path):
    """(explore dataset of the complete domains, missing domains, scale, runs.jsonl records)."""
    runs = [json.loads(line) for line in (results / "runs.jsonl").read_text().splitlines()]
    scale = runs[-1]["scale"]
    units = ep.build_units(ep.SCALES[scale])
    store = UnitStore(results / "units")
    ok = [store.check(u) == "ok" for u in units]
    pending = {u["domain"] for u, good in zip(units, ok, strict=True) if not good}
    keep = [u for u in units if u["domain"] not in pending]
    ds = ep.assemble(keep, [store.load(u) for u in keep]) if keep else None
    missing = [d for d in ep.ORDER if d in pending]
    return ds, missing, scale, runs


def analyse(ds, study_dir: Path = STUDY) -> dict:
    """Per domain and predictor: (rho, ci, replicates, n sets) or None where undefined."""
    protocol = vs.load_protocol()
    spred = xr.load_dataset(study_dir / "predictors.nc")
    metric = vs.learning_metric(xr.load_dataset(study_dir / "learning.nc"))
    names = [STUDY_M, *ep.PREDICTORS]
    domains = [d for d in ep.ORDER if d in set(ds["domain"].values)]
    per, table = {}, {}
    for d in domains:
        keys = list(ds["action_set"].values[ds["domain"].values == d])
        y = metric.sel(action_set=keys).transpose("action_set", "run").values
        primary = protocol["domains"][d]["primary"]
        xs = {STUDY_M: spred["predictor_value"].sel(predictor=primary, action_set=keys)
              .transpose("action_set", "run").values}  # fmt: skip
        for name in ep.PREDICTORS:
            xs[name] = ds["predictor_value"].sel(predictor=name, action_set=keys) \
                .transpose("action_set", "run").values  # fmt: skip
        seed = study.unit_seed(protocol["root_seed"], ANALYSIS, list(protocol["domains"]).index(d))
        for name in names:
            x = xs[name]
            m = x.mean(1)
            if not np.all(np.isfinite(x)) or np.all(m == m[0]):
                per[d, name] = None
                continue
            per[d, name] = (
                *hierarchical_spearman(x, y, n_bootstrap=N_BOOTSTRAP, rng=seed),
                len(keys),
            )
        table[d] = (keys, y, xs, primary)
    pooled = {}
    for name in names:
        defined = [d for d in domains if per[d, name] is not None]
        if defined:
            reps = np.mean([per[d, name][2] for d in defined], axis=0)
            ok = reps[np.isfinite(reps)]
            ci = tuple(np.quantile(ok, [0.025, 0.975])) if ok.size else (np.nan,) * 2
            pooled[name] = (float(np.mean([per[d, name][0] for d in defined])), ci, defined)
    return {"domains": domains, "names": names, "per": per, "pooled": pooled, "table": table}


def _f(v):
    return "–" if v is None or not np.isfinite(v) else f"{v:+.2f}"


def _ci(ci):
    return f"[{_f(ci[0])}, {_f(ci[1])}]"


def _ms(v):
    v = v[np.isfinite(v)]
    if not v.size:
        return "–"
    sem = v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else np.nan
    digits = 1 if np.abs(v).max() >= 10 else 3
    return f"{v.mean():.{digits}f} ± {sem:.{digits}f}"


def render(results: Path, study_dir: Path = STUDY) -> str:
    """The generated markdown of a results directory."""
    ds, missing, scale, runs = load(results)
    rel = results.relative_to(ROOT) if results.is_relative_to(ROOT) else results
    wall = sum(r.get("wall_seconds", 0.0) for r in runs)
    lines = [f"Produced by `python paper/make_explore.py --results {rel}` from the units of "
             f"`python paper/explore_predictors.py --scale {scale}` (wall time {wall / 60:.1f} "
             f"min in {len(runs)} part(s) of `runs.jsonl`).", ""]  # fmt: skip
    if ds is None:
        return "\n".join(lines + ["**No domain has all its units yet.**", ""])
    secs = float(ds["seconds"].sum())
    n_runs = ds.sizes["run"]
    lines[0] = lines[0][:-2] + f"; the units' own times sum to {secs / 60:.1f} min)."
    if missing:
        lines += [f"**Partial:** {', '.join(missing)} not finished; the tables cover "
                  f"{', '.join(d for d in ep.ORDER if d not in missing)} only.", ""]  # fmt: skip
    res = analyse(ds, study_dir)
    learn_runs = "/".join(str(n) for n in sorted({res["table"][d][1].shape[1]
                                                 for d in res["domains"]}))  # fmt: skip
    lines += [
        "**Exploratory: within-domain Spearman rho of each predictor with the first study's "
        "learning metric** (action-set means; 95% interval of a hierarchical bootstrap that "
        f"resamples the action sets, then the runs within each: {n_runs} predictor runs and "
        f"{learn_runs} learning runs per set; {N_BOOTSTRAP:,} replicates). A larger value of a "
        "predictor predicts better learning when rho > 0; for imitation fidelity (0 = perfect) "
        "and H(A*), agreement with learning is rho < 0.",
        "",
        "| predictor | " + " | ".join(f"{d} ({res['table'][d][1].shape[0]})"
                                      for d in res["domains"]) + " | pooled mean |",
        "|---|" + "---|" * (len(res["domains"]) + 1),
    ]  # fmt: skip
    for name in res["names"]:
        cells = []
        for d in res["domains"]:
            r = res["per"][d, name]
            cells.append("undefined (constant)" if r is None else f"{_f(r[0])} {_ci(r[1])}")
        pool = res["pooled"].get(name)
        cells.append("–" if pool is None else f"{_f(pool[0])} {_ci(pool[1])} ({len(pool[2])})")
        lines.append(f"| {LABELS[name]} | " + " | ".join(cells) + " |")
    lines += ["", "The pooled mean is over the domains where the predictor is defined (their "
              "number in parentheses); its interval is that of the mean of the domains' "
              "bootstrap replicates. The first study's primary M is `knn` except in the "
              "gridworld (`grassberger`), as pre-registered.", ""]  # fmt: skip
    lines += ["**Exploratory: per action set** (mean ± SEM over runs; learning = the first "
              f"study's area under the greedy-evaluation curve, {learn_runs} runs; M in nats)", "",
              "| action set | learning | " + " | ".join(LABELS[n] for n in res["names"]) + " |",
              "|---|---|" + "---|" * len(res["names"])]  # fmt: skip
    for d in res["domains"]:
        keys, y, xs, _ = res["table"][d]
        for i, key in enumerate(keys):
            row = [_ms(y[i])] + [_ms(xs[n][i]) for n in res["names"]]
            lines.append(f"| {key} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


HEADER = """# EXPLORATORY: the new predictors of issue 24 on the first study's 49 action sets

**This analysis is exploratory** (issue 24, item 5). It looks for candidate primary predictors
of a second study; it is not evidence by itself, and it tests no hypothesis.

"""


def write(text: str, doc: Path) -> None:
    """Replace the generated block of ``doc`` with ``text`` (a file without it gets a header)."""
    write_block(doc, "explore", text, HEADER)


def generated_block(doc: Path) -> str:
    """The text between the markers of ``doc`` (what :func:`render` wrote there)."""
    return block_body(doc.read_text(), "explore")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=ep.OUT)
    parser.add_argument("--out", type=Path, default=DOC, help="the markdown file to write")
    args = parser.parse_args(argv)
    results = args.results.resolve()
    if not (results / "runs.jsonl").exists():
        parser.error(f"argument --results: {results} holds no runs.jsonl of "
                     "paper/explore_predictors.py")  # fmt: skip
    text = render(results)
    write(text, args.out)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
