"""The second study's analysis (issue 25): tables, figures and tests from the committed units.

    python paper/make_study2.py                                   # -> paper/STUDY2.md
    python paper/make_study2.py --results /tmp/s2q --out /tmp/s2q/STUDY2.md

Reads the units of ``paper/run_study2.py`` (a domain enters once all its units are stored; the
text says which are missing; the confirmatory tests wait for all five) and computes what the
pre-registration (``paper/study2/preregistration.md``, section "Analysis") declares:

- per domain and predictor: Spearman's rho and Kendall's tau-b between the action sets' mean
  predictor and their *learning* (the mean over the domain's two learners of the z-score of
  each set's mean metric), a 95% interval from a hierarchical bootstrap (the sets resampled,
  then within each drawn set its predictor runs and each learner's runs; the learning
  recomputed from the resampled means), and the one-sided permutation p in the predicted
  direction;
- pooled: the mean over the domains, its interval, the stratified permutation test; Holm over
  the three confirmatory hypotheses;
- the ceiling of each domain (the two learners' agreement, their split-half reliabilities),
  partial correlations holding the action count and the largest magnitude fixed, the
  gridworld's strata, and the held-out choice of primaries.

Seeds: domain d's bootstrap, permutations and splits draw from ``SeedSequence(2027,
spawn_key=(4, d))``, in that order; every predictor of a domain shares them (paired). The
generated block of ``paper/STUDY2.md`` (between its ``generated:study2`` markers) is replaced,
the text around it kept; the figures and ``analysis.nc`` go to the results directory.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr
from scipy import stats

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
for _p in (ROOT, ROOT / "examples", PAPER):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import run_study2 as rs  # noqa: E402
from _blocks import block_body, write_block  # noqa: E402

from infocontrol import study  # noqa: E402
from infocontrol.ranking import _kendall_rows, _spearman_rows, permutation_rows  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402

DOC = PAPER / "STUDY2.md"
FIGURES = ("study2_scatter.png", "study2_summary.png")
ANALYSIS = 4  # spawn key of the analysis' random numbers (units: 0, 1 and 3)
PREDICTORS = ("M_paper", "M_1", "M_4", "random_return", "success_rate", "imitation",
              "policy_complexity", "policy_complexity_grassberger", "grassberger", "plugin",
              "plugin+shuffle", "empowerment", "log_actions", "displacement")  # fmt: skip
LABELS = {
    "M_paper": "M, the paper's (first study's estimator)",
    "M_1": "M_1 (σ 0.1)",
    "M_4": "M_4 (σ 0.1)",
    "random_return": "random-policy return",
    "success_rate": "random-policy success rate",
    "imitation": "imitation fidelity (0 = perfect)",
    "policy_complexity": "H(A*) plug-in",
    "policy_complexity_grassberger": "H(A*) Grassberger",
    "grassberger": "M on cells, Grassberger",
    "plugin": "M on cells, plug-in",
    "plugin+shuffle": "M on cells, plug-in - shuffle",
    "empowerment": "empowerment",
    "log_actions": "log distinct actions",
    "displacement": "displacement",
}


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
def load(results: Path):
    """(predictors, learning) of the complete domains, the missing domains, the runs log."""
    runs = [json.loads(line) for line in (results / "runs.jsonl").read_text().splitlines()]
    scale = next(r["scale"] for r in reversed(runs) if "scale" in r)
    protocol = rs.load_protocol()
    units = rs.build_units(protocol, rs.SCALES[scale])
    store = UnitStore(results / "units")
    pending = {u["domain"] for u in units if store.check(u) != "ok"}
    keep = [u for u in units if u["domain"] not in pending]
    missing = [d for d in rs.ORDER if d in pending]
    if not keep:
        return None, None, missing, runs, scale
    pred, learn = rs.assemble(keep, [store.load(u) for u in keep])
    return pred, learn, missing, runs, scale


def learning_metric(learn: xr.Dataset) -> xr.DataArray:
    """Area under the greedy-evaluation curve per (action set, learner, run)."""
    return learn["mean_return"].isel(checkpoint=slice(1, None)).sum("checkpoint")


def combined(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The learning of each set: the mean of the two learners' z-scores over the sets (last
    axis); a learner constant over the sets contributes 0."""

    def z(v):
        sd = v.std(axis=-1, keepdims=True)
        return np.where(sd > 0, (v - v.mean(axis=-1, keepdims=True)) / np.where(sd > 0, sd, 1), 0)

    return (z(a) + z(b)) / 2


# --------------------------------------------------------------------------------------------
# Per domain
# --------------------------------------------------------------------------------------------
def _ci(reps):
    ok = reps[np.isfinite(reps)]
    return tuple(float(q) for q in np.quantile(ok, [0.025, 0.975])) if ok.size else (np.nan,) * 2


def _centred_ranks(v):
    r = stats.rankdata(v, axis=-1)
    return r - r.mean(axis=-1, keepdims=True)


def _partial(x, y, covariates):
    """Spearman's partial correlation: Pearson's of the ranks' residuals on the covariates'."""
    design = np.column_stack([np.ones(len(x)), *(stats.rankdata(c) for c in covariates)])
    res = [r - design @ np.linalg.lstsq(design, r, rcond=None)[0]
           for r in (stats.rankdata(x), stats.rankdata(y))]  # fmt: skip
    den = math.sqrt((res[0] @ res[0]) * (res[1] @ res[1]))
    return float(res[0] @ res[1] / den) if den > 1e-12 else math.nan


def covariates(protocol: dict, domain: str, names: list[str]) -> dict:
    """The action count and the largest magnitude of each set, where they vary."""
    specs = [protocol["domains"][domain]["action_sets"][n] for n in names]
    if domain == "mediated":  # 17 actions of the same push in every frame
        return {}
    if domain == "gridworld":
        values = [np.array(s["moves"], dtype=float) for s in specs]
        size = [np.linalg.norm(v, axis=1).max() for v in values]
    else:
        key = next(iter(specs[0]))
        values = [np.array(s[key]) for s in specs]
        size = [np.abs(v).max() for v in values]
    out = {"action count": np.array([len(v) for v in values], float),
           "largest magnitude": np.array(size, float)}  # fmt: skip
    return {k: v for k, v in out.items() if np.ptp(v) > 0}


def analyse_domain(protocol: dict, domain: str, pred: xr.Dataset, metric: xr.DataArray) -> dict:
    """Every per-domain quantity of the pre-registration for one domain."""
    cfg = protocol["analysis"]
    keys = [str(k) for k in pred["action_set"].values[pred["domain"].values == domain]]
    names = [k.split("/", 1)[1] for k in keys]
    spec = protocol["domains"][domain]
    ya = metric.sel(action_set=keys, learner="A").transpose("action_set", "run").values
    yb = metric.sel(action_set=keys, learner="B").transpose("action_set", "run").values
    value = pred["predictor_value"].sel(action_set=keys)
    xs = {}
    for p in PREDICTORS:
        source = spec["M_paper"] if p == "M_paper" else p
        xs[p] = value.sel(predictor=source).transpose("action_set", "run").values
    n = len(keys)
    d_index = list(protocol["domains"]).index(domain)
    gen = np.random.default_rng(study.unit_seed(protocol["root_seed"], ANALYSIS, d_index))
    # the bootstrap: sets, then each learner's runs, then the predictor runs (one draw for all
    # predictors: a run's predictors come from the same units)
    nb = cfg["n_bootstrap"]
    items = gen.integers(n, size=(nb, n))
    ra = gen.integers(ya.shape[1], size=(nb, n, ya.shape[1]))
    rb = gen.integers(yb.shape[1], size=(nb, n, yb.shape[1]))
    rx = gen.integers(xs["M_4"].shape[1], size=(nb, n, xs["M_4"].shape[1]))
    ba = ya[items[..., None], ra].mean(-1)
    bb = yb[items[..., None], rb].mean(-1)
    learning = combined(ya.mean(1), yb.mean(1))
    blearning = combined(ba, bb)
    exact, perms = permutation_rows(n, cfg["n_permutations"], gen)
    null_y = _centred_ranks(learning)[perms]  # (n_permutations, n)
    out = {"keys": keys, "learning": learning, "ya": ya, "yb": yb, "xs": xs, "null": {},
           "per": {}, "partial": {}, "strata": {}, "exact": exact}  # fmt: skip
    signs = protocol["predicted_signs"][domain]
    cov = covariates(protocol, domain, names)  # the same for every predictor
    strata = ([len(spec["action_sets"][k]["moves"]) for k in names]
              if domain == "gridworld" else [])  # fmt: skip
    for p in PREDICTORS:
        x = xs[p]
        m = x.mean(1)
        if not np.all(np.isfinite(x)) or np.ptp(m) == 0 or np.ptp(learning) == 0:
            out["per"][p] = None
            continue
        rho = float(stats.spearmanr(m, learning).statistic)
        tau = float(stats.kendalltau(m, learning).statistic)
        bx = x[items[..., None], rx].mean(-1)
        reps = _spearman_rows(stats.rankdata(bx, axis=1), stats.rankdata(blearning, axis=1))
        taus = _kendall_rows(bx[:200], blearning[:200])  # tau's interval from 200 replicates
        cx = _centred_ranks(m)
        null = null_y @ cx / math.sqrt((cx @ cx) * (null_y[0] @ null_y[0]))
        sign = signs[p]
        extreme = np.sum(sign * null >= sign * rho - 1e-12)
        p_dir = float(extreme / len(null)) if exact else float((extreme + 1) / (len(null) + 1))
        out["null"][p] = null
        out["per"][p] = {"rho": rho, "ci": _ci(reps), "reps": reps, "tau": tau,
                         "tau_ci": _ci(taus), "p": p_dir, "sign": sign}  # fmt: skip
        if cov:
            out["partial"][p] = (_partial(m, learning, cov.values()), list(cov))
        if strata:
            rhos = []
            for k in sorted(set(strata)):
                sel = np.array(strata) == k
                if np.ptp(m[sel]) > 0 and np.ptp(learning[sel]) > 0:
                    rhos.append(stats.spearmanr(m[sel], learning[sel]).statistic)
            out["strata"][p] = (float(np.mean(rhos)), len(rhos)) if rhos else (math.nan, 0)
    # the ceiling: the learners' agreement, each learner's split-half reliability
    ma, mb = ya.mean(1), yb.mean(1)
    agree = float(stats.spearmanr(ma, mb).statistic) if np.ptp(ma) * np.ptp(mb) > 0 else np.nan
    agree_reps = _spearman_rows(stats.rankdata(ba, axis=1), stats.rankdata(bb, axis=1))
    halves = {name: study.split_half_reliability(y, n_splits=cfg["split_halves"],
                                                 rng=gen).reliability
              for name, y in (("A", ya), ("B", yb))}  # fmt: skip
    out["ceiling"] = {"agreement": agree, "ci": _ci(agree_reps), "split_half": halves}
    return out


# --------------------------------------------------------------------------------------------
# Pooled and confirmatory
# --------------------------------------------------------------------------------------------
def pooled(res: dict, predictor: str, sign: int = 1) -> dict | None:
    """Mean rho over the domains where ``predictor`` is defined, its interval, and the
    stratified permutation p in direction ``sign`` (row i of every domain's null, averaged)."""
    defined = [d for d, r in res.items() if r["per"][predictor] is not None]
    if not defined:
        return None
    mean = float(np.mean([res[d]["per"][predictor]["rho"] for d in defined]))
    reps = np.mean([res[d]["per"][predictor]["reps"] for d in defined], axis=0)
    null = np.mean([res[d]["null"][predictor] for d in defined], axis=0)
    extreme = np.sum(sign * null >= sign * mean - 1e-12)
    return {"mean": mean, "ci": _ci(reps), "p": float((extreme + 1) / (len(null) + 1)),
            "domains": defined}  # fmt: skip


def confirmatory(protocol: dict, res: dict) -> list[dict]:
    """H1a, H1b (a primary's pooled mean > 0) and H2 (M_paper < 0 in the mediated world), with
    Holm's adjustment over the three."""
    rows = []
    for label, p in zip(("H1a", "H1b"), protocol["primaries"], strict=True):
        pool = pooled(res, p, +1)
        rows.append({"id": label, "claim": f"pooled mean Spearman of {p} > 0",
                     "value": pool and pool["mean"], "ci": pool and pool["ci"],
                     "p": pool["p"] if pool else 1.0})  # fmt: skip
    med = res["mediated"]["per"]["M_paper"]
    p_med = 1.0 if med is None else one_sided(res["mediated"], "M_paper", -1)
    rows.append({"id": "H2", "claim": "Spearman of M_paper < 0 over the new mediated frames",
                 "value": med and med["rho"], "ci": med and med["ci"], "p": p_med})  # fmt: skip
    adjusted = study.holm([r["p"] for r in rows])
    for r, a in zip(rows, adjusted, strict=True):
        r["p_holm"] = float(a)
        r["verdict"] = "supported" if a < protocol["analysis"]["alpha"] else "not supported"
    return rows


def one_sided(dom: dict, predictor: str, sign: int) -> float:
    """The permutation p of ``predictor``'s rho in direction ``sign``."""
    rho, null = dom["per"][predictor]["rho"], dom["null"][predictor]
    extreme = np.sum(sign * null >= sign * rho - 1e-12)
    return float(extreme / len(null)) if dom["exact"] else float((extreme + 1) / (len(null) + 1))


# --------------------------------------------------------------------------------------------
# Text and figures
# --------------------------------------------------------------------------------------------
def _f(v, digits=2):
    return "–" if v is None or not np.isfinite(v) else f"{v:+.{digits}f}"


def _interval(ci):
    return f"[{_f(ci[0])}, {_f(ci[1])}]"


def _p(p):
    return "–" if p is None or not np.isfinite(p) else (f"{p:.4f}" if p >= 1e-4 else "< 0.0001")


def _ms(v):
    v = v[np.isfinite(v)]
    if not v.size:
        return "–"
    sem = v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else np.nan
    digits = 1 if np.abs(v).max() >= 10 else 3
    return f"{v.mean():.{digits}f} ± {sem:.{digits}f}"


def core_seconds(pred: xr.Dataset, learn: xr.Dataset) -> float:
    """The sum of the units' own times (each unit's ``seconds``)."""
    # A learning unit's `seconds` is one number, broadcast along its curve by the assembly:
    # count it once per unit, not once per checkpoint.
    secs = learn["seconds"]
    learn_secs = secs.max([d for d in secs.dims if d not in ("action_set", "learner", "run")])
    return float(pred["mi_seconds"].sum() + pred["explore_seconds"].sum() + learn_secs.sum())


def render(results: Path, figures: bool = True) -> tuple[str, xr.Dataset | None]:
    """The generated markdown of a results directory, and the numbers as a dataset."""
    protocol = rs.load_protocol()
    pred, learn, missing, runs, scale = load(results)
    rel = results.relative_to(ROOT) if results.is_relative_to(ROOT) else results
    wall = sum(r.get("wall_seconds", 0.0) for r in runs)
    lines = [f"Produced by `python paper/make_study2.py --results {rel}` from the units of "
             f"`python paper/run_study2.py --scale {scale}` (wall time {wall / 3600:.2f} h in "
             f"{len(runs)} part(s) of `runs.jsonl`).", ""]  # fmt: skip
    if pred is None:
        return "\n".join(lines + ["**No domain has all its units yet.**", ""]), None
    secs = core_seconds(pred, learn)
    lines[0] = lines[0][:-2] + f"; the units' own times sum to {secs / 3600:.2f} core-hours)."
    metric = learning_metric(learn)
    domains = [d for d in rs.ORDER if d not in missing]
    res = {d: analyse_domain(protocol, d, pred, metric) for d in domains}
    if missing:
        lines += [f"**Partial:** {', '.join(missing)} not finished; the tables cover "
                  f"{', '.join(domains)} only, and the confirmatory tests wait for all five "
                  "domains.", ""]  # fmt: skip
    n_sets = {d: len(res[d]["keys"]) for d in domains}
    head = "| predictor | " + " | ".join(f"{d} ({n_sets[d]})" for d in domains)
    rule = "|---|" + "---|" * len(domains)
    # -- confirmatory
    if not missing:
        lines += ["**Confirmatory hypotheses** (one-sided permutation tests, 100,000 "
                  "permutations; Holm over the three, alpha 0.05)", "",
                  "| hypothesis | claim | estimate [95% interval] | p | Holm p | verdict |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for r in confirmatory(protocol, res):
            est = "undefined" if r["value"] is None else f"{_f(r['value'])} {_interval(r['ci'])}"
            lines.append(f"| {r['id']} | {r['claim']} | {est} | {_p(r['p'])} | "
                         f"{_p(r['p_holm'])} | {r['verdict']} |")  # fmt: skip
        lines.append("")
    # -- every predictor, per domain and pooled
    lines += ["**Spearman rho of each predictor with learning, per domain** (action-set means; "
              "95% interval of the hierarchical bootstrap, 2,000 replicates; learning = the mean "
              "of the two learners' z-scores). Agreement with learning is rho > 0, except for "
              "imitation fidelity and H(A*) (rho < 0).", "",
              head + " | pooled mean |", rule + "---|"]  # fmt: skip
    for p in PREDICTORS:
        cells = []
        for d in domains:
            r = res[d]["per"][p]
            cells.append("undefined (constant)" if r is None else f"{_f(r['rho'])} "
                         f"{_interval(r['ci'])}")  # fmt: skip
        pool = pooled(res, p)
        n_def = 0 if pool is None else len(pool["domains"])
        cells.append("–" if pool is None else
                     f"{_f(pool['mean'])} {_interval(pool['ci'])} ({n_def})")  # fmt: skip
        lines.append(f"| {LABELS[p]} | " + " | ".join(cells) + " |")
    lines += ["", "The pooled mean is over the domains where the predictor is defined (their "
              "number in parentheses); its interval is that of the mean of the domains' "
              "bootstrap replicates.", ""]  # fmt: skip
    # -- Kendall's tau-b, per domain and pooled
    lines += ["**Kendall tau-b of each predictor with learning, per domain** (action-set means; "
              "95% interval from the first 200 bootstrap replicates; pooled: the mean over the "
              "domains where it is defined)", "",
              head + " | pooled mean |", rule + "---|"]  # fmt: skip
    for p in PREDICTORS:
        cells, taus = [], []
        for d in domains:
            r = res[d]["per"][p]
            if r is None:
                cells.append("undefined (constant)")
                continue
            taus.append(r["tau"])
            cells.append(f"{_f(r['tau'])} {_interval(r['tau_ci'])}")
        cells.append(f"{_f(float(np.mean(taus)))} ({len(taus)})" if taus else "–")
        lines.append(f"| {LABELS[p]} | " + " | ".join(cells) + " |")
    lines.append("")
    # -- the ceiling
    lines += ["**The ceiling: how well one learner's ranking predicts the other's** (Spearman "
              "between the learners' set means, with its bootstrap interval; split-half "
              "reliability of each learner, Spearman-Brown corrected, mean of 200 random "
              "5 + 5 splits) and each primary as a fraction of the learners' agreement", "",
              "| domain | learner A | learner B | A vs B | split-half A | split-half B | "
              + " | ".join(f"{p} / (A vs B)" for p in (*protocol["primaries"], "M_paper")) + " |",
              "|---|---|---|---|---|---|" + "---|" * (len(protocol["primaries"]) + 1)]  # fmt: skip
    for d in domains:
        c = res[d]["ceiling"]
        la, lb = protocol["domains"][d]["learners"]
        frac = []
        for p in (*protocol["primaries"], "M_paper"):
            r = res[d]["per"][p]
            ok = r is not None and np.isfinite(c["agreement"]) and abs(c["agreement"]) > 1e-9
            frac.append(f"{r['rho'] / c['agreement']:+.2f}" if ok else "–")
        lines.append(f"| {d} | {la} | {lb} | {_f(c['agreement'])} {_interval(c['ci'])} | "
                     f"{_f(c['split_half']['A'])} | {_f(c['split_half']['B'])} | "
                     + " | ".join(frac) + " |")  # fmt: skip
    lines.append("")
    # -- every predictor as a fraction of its domain's ceiling
    lines += ["**Every predictor as a fraction of its domain's ceiling** (its rho with learning "
              "divided by the learners' agreement, A vs B)", "", head + " |", rule]  # fmt: skip
    for p in PREDICTORS:
        cells = []
        for d in domains:
            r, agree = res[d]["per"][p], res[d]["ceiling"]["agreement"]
            ok = r is not None and np.isfinite(agree) and abs(agree) > 1e-9
            cells.append(f"{r['rho'] / agree:+.2f}" if ok else "–")
        lines.append(f"| {LABELS[p]} | " + " | ".join(cells) + " |")
    lines.append("")
    # -- predicted signs
    lines += ["**Secondary: each predictor's predicted sign** (from `protocol.json`; "
              "✓ as predicted, ✗ opposite; one-sided permutation p in the predicted direction, "
              "uncorrected)", "", head + " |", rule]  # fmt: skip
    for p in PREDICTORS:
        cells = []
        for d in domains:
            r = res[d]["per"][p]
            sign = "+" if protocol["predicted_signs"][d][p] > 0 else "−"
            if r is None:
                cells.append(f"{sign}: undefined")
            else:
                mark = "✓" if r["rho"] * r["sign"] > 0 else "✗"
                cells.append(f"{sign}: {mark} p {_p(r['p'])}")
        lines.append(f"| {LABELS[p]} | " + " | ".join(cells) + " |")
    lines.append("")
    # -- partial correlations and strata
    with_cov = [d for d in domains if res[d]["partial"]]
    if with_cov:
        cov_names = {d: res[d]["partial"][next(iter(res[d]["partial"]))][1] for d in with_cov}
        lines += ["**Partial Spearman, holding fixed** "
                  + "; ".join(f"{d}: {', '.join(cov_names[d])}" for d in with_cov)
                  + (" (the gridworld's last column: the mean within-stratum Spearman over its "
                     "4 strata of equal move counts)" if "gridworld" in domains else "")
                  + "".join(f"; {d}: none, both are the same for all its sets"
                            for d in domains if d not in with_cov), "",
                  "| predictor | " + " | ".join(with_cov)
                  + (" | gridworld strata |" if "gridworld" in domains else " |"),
                  "|---|" + "---|" * (len(with_cov) + ("gridworld" in domains))]  # fmt: skip
        for p in PREDICTORS:
            cells = [_f(res[d]["partial"][p][0]) if p in res[d]["partial"] else "–"
                     for d in with_cov]  # fmt: skip
            if "gridworld" in domains:
                s = res["gridworld"]["strata"].get(p)
                cells.append("–" if s is None else f"{_f(s[0])} ({s[1]})")
            lines.append(f"| {LABELS[p]} | " + " | ".join(cells) + " |")
        lines.append("")
    # -- generalisation
    lines += ["**Generalisation: primaries chosen without a domain's exploratory data** "
              "(the rule on the other domains only) and their correlation there", "",
              "| domain | held-out choice | its rho there | the primaries' rho there |",
              "|---|---|---|---|"]  # fmt: skip
    for d in domains:
        held = protocol["held_out_primaries"][d]

        def rho_of(p, d=d):
            r = res[d]["per"][p]
            return f"{p} {_f(r['rho'])}" if r else f"{p} undefined"

        lines.append(f"| {d} | {', '.join(held) or 'none passes'} | "
                     f"{'; '.join(rho_of(p) for p in held) or '–'} | "
                     f"{'; '.join(rho_of(p) for p in protocol['primaries'])} |")  # fmt: skip
    lines.append("")
    if "mediated" in domains:
        lines += posthoc_mediated(protocol, res["mediated"])
    # -- per action set
    show = ("M_paper", "M_1", "M_4", "success_rate", "random_return", "log_actions")
    lines += ["**Per action set** (mean ± SEM over runs; learning A and B: area under the "
              "greedy-evaluation curve, 10 runs each; M in nats)", "",
              "| action set | learning A | learning B | learning (z) | "
              + " | ".join(LABELS[p] for p in show) + " |",
              "|---|---|---|---|" + "---|" * len(show)]  # fmt: skip
    for d in domains:
        r = res[d]
        for i, key in enumerate(r["keys"]):
            row = [_ms(r["ya"][i]), _ms(r["yb"][i]), f"{r['learning'][i]:+.2f}"]
            row += [_ms(r["xs"][p][i]) for p in show]
            lines.append(f"| {key} | " + " | ".join(row) + " |")
    lines.append("")
    if figures:
        plot(results, protocol, res)
    lines += ["Figures: " + ", ".join(f"`{rel}/{n}`" for n in FIGURES) + ".", ""]
    return "\n".join(lines), dataset(res, protocol, missing)


WORLD_AXES = ("unit_x", "unit_y")
POSTHOC = 5  # spawn key of the post-hoc analysis' random numbers


def posthoc_mediated(protocol: dict, med: dict) -> list[str]:
    """Post hoc (written after H2 came out opposite to the first study): the mediated frames
    split by whether a point of the frame is a world axis, which the first study's frames
    almost never had. Descriptive: no test of it is claimed."""
    from infocontrol import rank_correlation

    frames = protocol["domains"]["mediated"]["action_sets"]
    names = [k.split("/", 1)[1] for k in med["keys"]]
    axis = np.array([any(p in WORLD_AXES for p in frames[n]) for n in names])
    first = json.loads((PAPER / "study" / "protocol.json").read_text())
    first_frames = first["domains"]["mediated"]["action_sets"].values()
    first_axis = sum(any(p in WORLD_AXES for p in f) for f in first_frames)
    seed = study.unit_seed(protocol["root_seed"], POSTHOC)
    lines = ["**Post hoc, not pre-registered: the mediated frames with and without a world "
             "axis** (written after H2 was read; descriptive: its p-values test no "
             "prediction). A frame "
             f"\"with a world axis\" has `unit_x` or `unit_y` among its points: {axis.sum()} of "
             f"the {len(names)} generated frames, {first_axis} of the first study's "
             f"{len(first_frames)}. Spearman with learning (z), 95% interval resampling the "
             "frames (2,000 replicates), two-sided permutation p (20,000)", "",
             "| frames | n | mean M, the paper's | mean learning (z) | "
             + " | ".join(f"rho {LABELS[p]}" for p in ("M_paper", "M_4", "success_rate"))
             + " |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    means = {p: med["xs"][p].mean(1) for p in ("M_paper", "M_4", "success_rate")}
    for label, sel in (("all", np.ones_like(axis)), ("with a world axis", axis),
                       ("without", ~axis)):  # fmt: skip
        cells = [label, str(sel.sum()), f"{means['M_paper'][sel].mean():.3f}",
                 f"{med['learning'][sel].mean():+.2f}"]  # fmt: skip
        for x_all in means.values():
            x, y = x_all[sel], med["learning"][sel]
            if sel.sum() < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:  # the smoke scale's few sets
                cells.append("–")
                continue
            r = rank_correlation(x, y, n_bootstrap=2000, n_permutations=20_000, rng=seed)
            cells.append(f"{_f(r.spearman)} {_interval(r.spearman_ci)} p {_p(r.p_value)}")
        lines.append("| " + " | ".join(cells) + " |")
    m = means["M_paper"]
    rho_a, rho_b = (stats.spearmanr(m, y.mean(1)).statistic
                    if np.ptp(m) > 0 and np.ptp(y.mean(1)) > 0 else math.nan
                    for y in (med["ya"], med["yb"]))  # fmt: skip
    lines += [
        "",
        f"Each learner alone, over all {len(names)} frames: rho of M, the paper's, "
        f"{_f(rho_a)} (A) and {_f(rho_b)} (B).",
        "",
    ]
    return lines


def dataset(res: dict, protocol: dict, missing) -> xr.Dataset:
    """The per-domain numbers as one dataset (``analysis.nc``)."""
    domains = list(res)
    get = {k: np.full((len(domains), len(PREDICTORS)), np.nan) for k in ("spearman", "kendall",
           "spearman_ci_low", "spearman_ci_high", "p_predicted")}  # fmt: skip
    for i, d in enumerate(domains):
        for j, p in enumerate(PREDICTORS):
            r = res[d]["per"][p]
            if r is not None:
                get["spearman"][i, j], get["kendall"][i, j] = r["rho"], r["tau"]
                get["spearman_ci_low"][i, j], get["spearman_ci_high"][i, j] = r["ci"]
                get["p_predicted"][i, j] = r["p"]
    ds = xr.Dataset({k: (("domain", "predictor"), v) for k, v in get.items()},
                    coords={"domain": domains, "predictor": list(PREDICTORS)})  # fmt: skip
    ds["learner_agreement"] = ("domain", [res[d]["ceiling"]["agreement"] for d in domains])
    for h in "AB":
        ds[f"split_half_{h}"] = ("domain", [res[d]["ceiling"]["split_half"][h] for d in domains])
    pools = [pooled(res, p, +1) for p in PREDICTORS]
    for k, get_k in (("pooled_spearman", lambda q: q["mean"]),
                     ("pooled_ci_low", lambda q: q["ci"][0]),
                     ("pooled_ci_high", lambda q: q["ci"][1])):  # fmt: skip
        ds[k] = ("predictor", [np.nan if q is None else get_k(q) for q in pools])
    if not missing:  # the confirmatory tests exist only for the complete study
        rows = confirmatory(protocol, res)
        ds = ds.assign_coords(hypothesis=[r["id"] for r in rows])
        for k in ("value", "p", "p_holm"):
            ds[f"hypothesis_{k}"] = ("hypothesis", [np.nan if r[k] is None else r[k] for r in rows])
        cis = [(np.nan, np.nan) if r["ci"] is None else r["ci"] for r in rows]
        ds["hypothesis_ci_low"] = ("hypothesis", [c[0] for c in cis])
        ds["hypothesis_ci_high"] = ("hypothesis", [c[1] for c in cis])
    ds.attrs = {"partial": int(bool(missing)), "primaries": ",".join(protocol["primaries"])}
    return ds


def plot(results: Path, protocol: dict, res: dict) -> None:
    """Per domain, the primaries and M against learning; and the summary of every rho."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    show = (*protocol["primaries"], "M_paper")
    domains = list(res)
    fig, axes = plt.subplots(len(domains), len(show), figsize=(3.2 * len(show), 2.6 * len(domains)),
                             squeeze=False)  # fmt: skip
    for i, d in enumerate(domains):
        r = res[d]
        for j, p in enumerate(show):
            ax = axes[i, j]
            x = r["xs"][p]
            sem = x.std(1, ddof=1) / math.sqrt(x.shape[1]) if x.shape[1] > 1 else None
            ax.errorbar(x.mean(1), r["learning"], xerr=sem, fmt="o", ms=3, lw=0.8)
            rho = r["per"][p]["rho"] if r["per"][p] else math.nan
            ax.set_title(f"{d}: {p} (rho {_f(rho)})", fontsize=8)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel("learning (z)", fontsize=8)
    fig.tight_layout()
    names = FIGURES
    fig.savefig(results / names[0], dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    width = 0.8 / len(domains)
    for i, d in enumerate(domains):
        # the predictors, then the ceiling (the learners' agreement) in the last column
        per, c = [res[d]["per"][p] for p in PREDICTORS], res[d]["ceiling"]
        rhos = [r["rho"] if r else np.nan for r in per] + [c["agreement"]]
        lo = [r["ci"][0] if r else np.nan for r in per] + [c["ci"][0]]
        hi = [r["ci"][1] if r else np.nan for r in per] + [c["ci"][1]]
        pos = np.arange(len(PREDICTORS) + 1) + (i - (len(domains) - 1) / 2) * width
        ax.errorbar(pos, rhos, yerr=[np.subtract(rhos, lo), np.subtract(hi, rhos)], fmt="o",
                    ms=3, lw=0.8, label=d)  # fmt: skip
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(len(PREDICTORS) - 0.5, color="k", lw=0.5, ls=":")
    ax.set_xticks(range(len(PREDICTORS) + 1), [*PREDICTORS, "ceiling: A vs B"], rotation=45,
                  ha="right", fontsize=8)  # fmt: skip
    ax.set_ylabel("Spearman rho with learning")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(results / names[1], dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# The document
# --------------------------------------------------------------------------------------------
HEADER = "# STUDY2: what predicts learning? (issue 25)\n\n"


def write(text: str, doc: Path) -> None:
    """Replace the generated block of ``doc`` with ``text`` (a file without it gets a header)."""
    write_block(doc, "study2", text, HEADER)


def generated_block(doc: Path) -> str:
    """The text between the markers of ``doc`` (what :func:`render` wrote there)."""
    return block_body(doc.read_text(), "study2")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=rs.OUT)
    parser.add_argument("--out", type=Path, default=DOC, help="the markdown file to write")
    parser.add_argument("--no-figures", action="store_true")
    args = parser.parse_args(argv)
    results = args.results.resolve()
    if not (results / "runs.jsonl").exists():
        parser.error(f"argument --results: {results} holds no runs.jsonl of "
                     "paper/run_study2.py")  # fmt: skip
    text, ds = render(results, figures=not args.no_figures)
    if ds is not None:
        from infocontrol.results import atomic_write

        with atomic_write(results / "analysis.nc") as tmp:
            ds.to_netcdf(tmp)
    write(text, args.out)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
