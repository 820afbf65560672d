"""Regenerate the validation study's tables and figures from its stored results.

    python paper/make_study.py                                  # paper/results/study -> STUDY.md
    python paper/make_study.py --results results/study-quick    # any other run: its study.md

Reads the results directory written by ``examples/validation_study.py`` (``predictors.nc`` and
``learning.nc``, or, while the run is still going, the finished units in ``units/``: a domain
enters the analysis only once every one of its units is stored, and the tables say which are
missing). Runs the pre-registered analysis (``paper/study/preregistration.md``): per domain
Spearman and Kendall between each predictor and the learning metric with bootstrap intervals
over runs and permutation p-values, Holm over domains for H2, the pooled mean Spearman with a
stratified permutation test (H1), and paired bootstrap differences against the primary (H3).
Those intervals resample runs only (measurement noise). Beside them, not pre-registered and
descriptive, a hierarchical bootstrap (``infocontrol.study.hierarchical_spearman``) resamples
a domain's action sets as well, then their runs: seeded from ``SeedSequence(2026,
spawn_key=(4, d))`` for domain d, the seeds of ``paper/make_explore.py``, so the primary's
interval is the one in ``paper/EXPLORATORY.md``; the pooled one is that of the mean of the
domains' replicates.
Writes ``study.md``, ``analysis.nc`` and the figures into the results directory; for
``paper/results/study`` it also replaces the generated block of ``paper/STUDY.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(PAPER))

import validation_study as vs  # noqa: E402
from _blocks import write_block  # noqa: E402

from infocontrol import study  # noqa: E402
from infocontrol.results import UnitStore  # noqa: E402

COMMITTED = PAPER / "results" / "study"
ANALYSIS = 2  # spawn key of the analysis' random numbers (0: MI units, 1: learning units)
SETS = 4  # spawn key of the set-resampling bootstrap (the exploratory analysis' seeds)


def load(results: Path):
    """(protocol, predictors, learning, missing domains) of a finished or running study."""
    if (results / "predictors.nc").exists() and (results / "learning.nc").exists():
        pred = xr.load_dataset(results / "predictors.nc")
        learn = xr.load_dataset(results / "learning.nc")
        return json.loads(pred.attrs["protocol"]), pred, learn, []
    runs = [json.loads(line) for line in (results / "runs.jsonl").read_text().splitlines()]
    protocol = vs.load_protocol()
    units = vs.build_units(protocol, vs.SCALES[runs[-1]["scale"]])
    store = UnitStore(results / "units")
    stored = [store.check(u) == "ok" for u in units]
    pending = {u["domain"] for u, ok in zip(units, stored, strict=True) if not ok}
    complete = [d for d in protocol["domains"] if d not in pending]
    if not complete:
        raise SystemExit(f"{results}: no domain has all its units yet.")
    keep = [u for u in units if u["domain"] in complete]
    pred, learn = vs.assemble(protocol, keep, [store.load(u) for u in keep])
    return protocol, pred, learn, [d for d in protocol["domains"] if d not in complete]


def analyse(protocol, pred, learn) -> dict:
    """Every correlation of the pre-registration, as nested dicts of floats."""
    a = protocol["analysis"]
    kw = dict(n_bootstrap=a["n_bootstrap"], n_permutations=a["n_permutations"])
    metric = vs.learning_metric(learn)
    domains = [d for d in protocol["domains"] if d in set(pred["domain"].values)]
    names = list(pred["predictor"].values) + ["exact"]
    per, arrays, hier = {}, {}, {}
    for d in domains:
        d_index = list(protocol["domains"]).index(d)
        sets = pred["domain"].values == d
        y = metric.isel(action_set=sets).transpose("action_set", "run").values
        for name in names:
            if name == "exact":
                x = pred["exact_control_information"].isel(action_set=sets).values
                if np.isnan(x).any():
                    continue
            else:
                x = pred["predictor_value"].sel(predictor=name).isel(action_set=sets).values
            arrays[d, name] = (x, y)
            try:  # the same seed for every predictor of a domain: paired bootstrap replicates
                rc = study.correlation_over_runs(
                    x, y, rng=study.unit_seed(protocol["root_seed"], ANALYSIS, d_index), **kw
                )
                per[d, name] = rc
            except ValueError:  # constant over the domain's action sets: undefined here
                per[d, name] = None
            if per[d, name] is not None and name != "exact":  # action sets resampled too
                sets_seed = study.unit_seed(protocol["root_seed"], SETS, d_index)
                hier[d, name] = study.hierarchical_spearman(
                    x, y, n_bootstrap=a["n_bootstrap"], rng=sets_seed
                )
    primary = {d: protocol["domains"][d]["primary"] for d in domains}
    # An undefined correlation (e.g. no action set ever reaches the goal) counts as p = 1.
    holm = study.holm([getattr(per[d, primary[d]], "p_greater", 1.0) for d in domains])
    pooled, diffs = {}, {}
    pooled_seed = study.unit_seed(protocol["root_seed"], ANALYSIS, len(protocol["domains"]))

    def pool(pairs):
        return study.pooled_spearman(pairs, rng=pooled_seed, **kw)

    def pool_sets(keys):  # the mean of the domains' set-resampled replicates
        reps = np.mean([hier[k].bootstrap for k in keys], axis=0)
        reps = reps[np.isfinite(reps)]
        ci = tuple(np.quantile(reps, [0.025, 0.975])) if reps.size else (np.nan, np.nan)
        return float(np.mean([hier[k].spearman for k in keys])), ci

    ok = [d for d in domains if per[d, primary[d]] is not None]
    pooled["primary"] = (pool([arrays[d, primary[d]] for d in ok]), ok)
    pooled_sets = {"primary": pool_sets([(d, primary[d]) for d in ok])}
    for name in names[:-1]:
        defined = [d for d in domains if per.get((d, name)) is not None]
        if defined:
            pooled[name] = (pool([arrays[d, name] for d in defined]), defined)
            pooled_sets[name] = pool_sets([(d, name) for d in defined])
            # H3: primary minus this predictor over the domains where both are defined,
            # paired (the same seeds, so the same resampled runs).
            defined = [d for d in defined if d in ok]
            base = pool([arrays[d, primary[d]] for d in defined])
            delta = base.bootstrap - pooled[name][0].bootstrap
            delta = delta[np.isfinite(delta)]
            diffs[name] = (base.mean - pooled[name][0].mean,
                           tuple(np.quantile(delta, [0.025, 0.975])), defined)  # fmt: skip
    # Which predictor ranks best per domain, and is it separated from the runner-up? (paired:
    # a domain's predictors share their bootstrap seed, so their replicates resample alike)
    winners = {}
    for d in domains:
        ranked = sorted((n for n in names[:-1] if per.get((d, n)) is not None),
                        key=lambda n: -per[d, n].spearman)  # fmt: skip
        if len(ranked) >= 2:
            best, second = per[d, ranked[0]], per[d, ranked[1]]
            delta = best.bootstrap - second.bootstrap
            delta = delta[np.isfinite(delta)]
            ci = tuple(np.quantile(delta, [0.025, 0.975])) if delta.size else (np.nan, np.nan)
            winners[d] = (ranked[0], ranked[1], best.spearman - second.spearman, ci)
    return dict(domains=domains, names=names, per=per, primary=primary, holm=holm, winners=winners,
                pooled=pooled, diffs=diffs, metric=metric, hier=hier,
                pooled_sets=pooled_sets)  # fmt: skip


def as_dataset(res) -> xr.Dataset:
    """The correlations as netCDF-ready arrays (NaN where undefined)."""
    doms, names = res["domains"], res["names"]
    fields = {"spearman": lambda r: r.spearman, "kendall": lambda r: r.kendall,
              "spearman_ci_low": lambda r: r.spearman_ci[0],
              "spearman_ci_high": lambda r: r.spearman_ci[1],
              "p_greater": lambda r: r.p_greater,
              "p_two_sided": lambda r: r.p_two_sided}  # fmt: skip
    ds = xr.Dataset(coords={"domain": doms, "predictor": names})
    for k, get in fields.items():
        ds[k] = (("domain", "predictor"), [[get(res["per"][d, n]) if res["per"].get((d, n))
                                            else np.nan for n in names] for d in doms])  # fmt: skip
    pooled = list(res["pooled"])
    ds = ds.assign_coords(pooled_predictor=pooled)
    ds["pooled_spearman"] = ("pooled_predictor", [res["pooled"][n][0].mean for n in pooled])
    ds["pooled_p_greater"] = ("pooled_predictor", [res["pooled"][n][0].p_greater for n in pooled])
    ds["holm_p_primary"] = ("domain", res["holm"])
    # The hierarchical bootstrap (action sets and runs resampled); NaN where undefined.
    for k, i in (("low", 0), ("high", 1)):
        ds[f"spearman_sets_ci_{k}"] = (("domain", "predictor"),
                                       [[res["hier"][d, n].ci[i] if (d, n) in res["hier"]
                                         else np.nan for n in names] for d in doms])  # fmt: skip
        ds[f"pooled_sets_ci_{k}"] = ("pooled_predictor",
                                     [res["pooled_sets"][n][1][i] for n in pooled])  # fmt: skip
    return ds


def cost(results: Path, pred, learn) -> str:
    """What the results cost: the wall time of every part in ``runs.jsonl`` (each invocation of
    the study script leaves a line) and the units' own times."""
    log = results / "runs.jsonl"
    parts = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    wall = sum(p["wall_seconds"] for p in parts)
    # A learning unit's `seconds` is one number, broadcast along its curve by the assembly:
    # count it once per unit, not once per checkpoint.
    secs = learn["seconds"]
    secs = secs.max([d for d in secs.dims if d not in ("action_set", "representation", "run")])
    core = float(pred["seconds"].sum()) + float(secs.sum())  # NaN-free: sum skips
    executors = sorted({p["executor"] for p in parts})
    return (f"Wall time: {wall / 3600:.2f} h in {len(parts)} part(s) of `runs.jsonl` "
            f"({', '.join(executors) or 'no record'}); the {pred.sizes['action_set']} action sets' "
            f"units took {core / 3600:.2f} h of worker time (the sum of their `seconds`: wall "
            "time per unit, which also counts the waits for a core of a busy machine).")


def _f(v, digits=2):
    return "–" if v is None or not np.isfinite(v) else f"{v:+.{digits}f}"


def _ci(ci):
    return f"[{_f(ci[0])}, {_f(ci[1])}]"


def _p(p):
    return "–" if p is None or not np.isfinite(p) else (f"{p:.4f}" if p >= 1e-4 else f"{p:.1e}")


def tables(protocol, pred, res, missing, command, spent="") -> str:
    """The generated markdown: H1-H3, per-domain correlations, per-action-set values."""
    lines = [f"Produced by `{command}`." + (f" {spent}" if spent else "")]
    if missing:
        which = f"domain {missing[0]} is" if len(missing) == 1 else \
            f"domains {', '.join(missing)} are"  # fmt: skip
        lines.append(f"\n**Partial:** {which} still running; the pooled results below are over "
                     "the finished domains only.")  # fmt: skip
    lines += ["", "**H1 and H3: pooled over domains** (mean of the within-domain Spearman rho; "
              "one-sided stratified permutation p; primary minus predictor, paired bootstrap "
              "95% interval, over the domains where both are defined; every [95% CI] is "
              "pre-registered and resamples only the runs of each action set, the action sets "
              "fixed: measurement noise; *sets and runs resampled*, not pre-registered and "
              "descriptive: a hierarchical bootstrap that also draws each domain's action sets "
              "with replacement, then their runs, pooled as the mean of the domains' "
              "replicates)", "",
              "| predictor | domains | mean rho [95% CI] | sets and runs resampled [95%] "
              "| p (rho > 0) | primary − predictor [95% CI] | verdict |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, (pl, doms) in res["pooled"].items():
        diff = verdict = ""
        if name in res["diffs"]:  # every predictor but the composite "primary" row
            d, ci, _ = res["diffs"][name]
            diff = f"{_f(d)} {_ci(ci)}"
            if all(res["primary"][x] == name for x in doms):
                diff, verdict = "(the primary itself)", ""
            elif ci[0] > 0:
                verdict = "primary higher"
            elif ci[1] < 0:
                verdict = "predictor higher"
            else:
                verdict = "not separated"
        label = "**primary** (" + ", ".join(sorted(set(res["primary"].values()))) + ")" \
            if name == "primary" else f"`{name}`"  # fmt: skip
        sets = _ci(res["pooled_sets"][name][1])
        lines.append(f"| {label} | {len(doms)} | {_f(pl.mean)} {_ci(pl.ci)} | {sets} "
                     f"| {_p(pl.p_greater)} | {diff} | {verdict} |")  # fmt: skip
    h1, alpha = res["pooled"]["primary"][0], protocol["analysis"]["alpha"]
    verdict = "supported" if h1.p_greater < alpha else "not supported"
    lines += ["", f"H1 (the primary's pooled mean rho > 0, one-sided, alpha {alpha}): "
              f"**{verdict}** (mean rho {_f(h1.mean)}, p = {_p(h1.p_greater)})."]  # fmt: skip
    lines += ["", "**Best predictor per domain** (highest rho; its difference to the runner-up "
              "with a paired bootstrap 95% interval)", "",
              "| domain | best | runner-up | difference [95% CI] | verdict |",
              "|---|---|---|---|---|"]  # fmt: skip
    for d, (best, second, diff, ci) in res["winners"].items():
        verdict = "best" if ci[0] > 0 else "not separated"
        lines.append(f"| {d} | `{best}` | `{second}` | {_f(diff)} {_ci(ci)} | {verdict} |")
    lines += ["", "**H2: per domain, the primary predictor** (one-sided permutation p, exact "
              "up to 9 action sets; Holm over the domains; [95% CI]: the runs resampled, the "
              "action sets fixed, as pre-registered; *sets and runs resampled*: the action sets "
              "drawn with replacement too, then their runs, descriptive)", "",
              "| domain | action sets | primary | rho [95% CI] | sets and runs resampled [95%] "
              "| p (rho > 0) | Holm p | at alpha 0.05 |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    alpha = protocol["analysis"]["alpha"]
    for d, h in zip(res["domains"], res["holm"], strict=True):
        rc = res["per"][d, res["primary"][d]]
        if rc is None:
            lines.append(f"| {d} | | `{res['primary'][d]}` | undefined (constant) | | | {_p(h)} "
                         "| not shown |")  # fmt: skip
            continue
        sets = _ci(res["hier"][d, res["primary"][d]].ci)
        lines.append(f"| {d} | {rc.n} | `{res['primary'][d]}` | {_f(rc.spearman)} "
                     f"{_ci(rc.spearman_ci)} | {sets} | {_p(rc.p_greater)} | {_p(h)} | "
                     f"{'positive' if h < alpha else 'not shown'} |")  # fmt: skip
    lines += ["", "**Every predictor in every domain** (descriptive; two-sided p)", "",
              "| domain | predictor | rho [95% CI] | tau [95% CI] | p (two-sided) |",
              "|---|---|---|---|---|"]  # fmt: skip
    for d in res["domains"]:
        for name in res["names"]:
            if (d, name) not in res["per"]:
                continue
            rc = res["per"][d, name]
            if rc is None:
                lines.append(f"| {d} | `{name}` | undefined (constant) | | |")
                continue
            lines.append(f"| {d} | `{name}` | {_f(rc.spearman)} {_ci(rc.spearman_ci)} | "
                         f"{_f(rc.kendall)} {_ci(rc.kendall_ci)} | "
                         f"{_p(rc.p_two_sided)} |")  # fmt: skip
    lines += ["", "**Per action set** (mean ± SEM over runs; M in nats; learning metric = area "
              "under the greedy-evaluation curve)", ""]  # fmt: skip
    names = list(pred["predictor"].values)
    lines += ["| action set | learning | " + " | ".join(names) + " | exact M |",
              "|---|---|" + "---|" * (len(names) + 1)]  # fmt: skip
    metric = res["metric"]
    for i, key in enumerate(pred["action_set"].values):
        m = metric.isel(action_set=i).values
        row = [f"{m.mean():.1f} ± {m.std(ddof=1) / np.sqrt(m.size):.1f}"]
        for name in names:
            v = pred["predictor_value"].sel(predictor=name).isel(action_set=i).values
            row.append(f"{v.mean():.3f} ± {v.std(ddof=1) / np.sqrt(v.size):.3f}")
        exact = float(pred["exact_control_information"].isel(action_set=i).mean())
        row.append("" if np.isnan(exact) else f"{exact:.3f}")
        lines.append(f"| {key} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def figures(out: Path, protocol, pred, res) -> list[Path]:
    """One figure per domain (every predictor against learning) and one summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from infocontrol.plotting import plot_control_vs_learning

    paths = []
    names = list(pred["predictor"].values)
    for d in res["domains"]:
        sets = pred["domain"].values == d
        m = res["metric"].isel(action_set=sets)
        lo, hi = float(m.mean("run").min()), float(m.mean("run").max())
        scale = (hi - lo) or 1.0
        y = np.c_[
            (m.mean("run") - lo) / scale, m.std("run", ddof=1) / np.sqrt(m.sizes["run"]) / scale
        ]
        labels = [k.split("/", 1)[1] for k in pred["action_set"].values[sets]]
        # Tall enough for one line of text per action set in every panel (labels never overlap).
        height = max(8.0, 0.6 * len(labels))
        fig, axes = plt.subplots(2, 4, figsize=(17, height), constrained_layout=True)
        for ax, name in zip(axes.flat, names, strict=False):
            v = pred["predictor_value"].sel(predictor=name).isel(action_set=sets)
            x = np.c_[v.mean("run"), v.std("run", ddof=1) / np.sqrt(v.sizes["run"])]
            plot_control_vs_learning(x, y, labels=labels, ax=ax)
            rc = res["per"].get((d, name))
            ax.set_title(f"{name}: rho {_f(rc.spearman) if rc else 'undefined'}")
            ax.set_xlabel(f"{name} [nats]" if name != "displacement" else "displacement [sd]")
            ax.set_ylabel("learning (normalised)")
        axes.flat[-1].axis("off")
        fig.suptitle(f"{d}: predictors vs learning ({sets.sum()} action sets)")
        paths.append(out / f"study_{d}.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    groups = res["domains"] + ["pooled"]
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        for g, d in enumerate(groups):
            if d == "pooled":
                entry = res["pooled"].get(name)
                rho, ci = (entry[0].mean, entry[0].ci) if entry else (np.nan, (np.nan, np.nan))
            else:
                rc = res["per"].get((d, name))
                rho, ci = (rc.spearman, rc.spearman_ci) if rc else (np.nan, (np.nan, np.nan))
            ax.errorbar(g + (j - len(names) / 2 + 0.5) * width, rho, fmt="o", color=f"C{j}",
                        yerr=np.clip([[rho - ci[0]], [ci[1] - rho]], 0, None), capsize=2,
                        label=name if g == 0 else None)  # fmt: skip
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylabel("Spearman rho with learning (95% CI)")
    ax.legend(ncol=4, fontsize="small")
    paths.append(out / "study_summary.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=COMMITTED)
    parser.add_argument("--no-figures", action="store_true", help="tables only")
    args = parser.parse_args(argv)
    results = args.results.resolve()
    protocol, pred, learn, missing = load(results)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # SEMs of single runs at tiny scales
        res = analyse(protocol, pred, learn)
    rel = results.relative_to(ROOT) if results.is_relative_to(ROOT) else results
    text = tables(protocol, pred, res, missing, f"python paper/make_study.py --results {rel}",
                  cost(results, pred, learn))  # fmt: skip
    (results / "study.md").write_text(text)
    as_dataset(res).to_netcdf(results / "analysis.nc")
    if not args.no_figures:
        figures(results, protocol, pred, res)
    if results == COMMITTED.resolve():
        write_block(PAPER / "STUDY.md", "study", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
