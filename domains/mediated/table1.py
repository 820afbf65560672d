"""Table 1 of Fleer & Ritter (ICANN 2017): its summary, its markdown table and its figures.

The reproduction (``examples/reproduce_table1.py``) runs the units of
:mod:`domains.mediated.units` on :func:`infocontrol.study.run_study` and assembles them into two
datasets, ``mi`` (M over run x frame x estimate) and ``learn`` (<R> over frame x scenario x
representation x run x checkpoint). This module turns them into the paper's Table 1:

- :func:`r_global` and :func:`summarize`: R_global and M per frame (mean, SEM, ranks, ties within
  one SEM) and the rank correlations of each M estimate with R_global;
- :func:`table1_markdown` and :func:`reading`: our table next to the paper's (:data:`PAPER_TABLE1`),
  and what it says, in words generated from its numbers;
- :func:`learning_figure`, :func:`control_figure`, :func:`write_figures`: Fig. 3 and M against
  R_global.

``paper/make_paper.py`` regenerates the committed tables and figures with these functions.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

import infocontrol as ic
from infocontrol.ranking import ranks_within_error
from infocontrol.study import ranks, sem, unit_seed

__all__ = [
    "PAPER_FIGURE",
    "PAPER_TABLE1",
    "control_figure",
    "learning_figure",
    "r_global",
    "reading",
    "summarize",
    "table1_markdown",
    "write_figures",
]

PAPER_TABLE1 = {
    "disc_hook_goal": ((1183.25, 36.3358), (1.8147, 0.0020)),
    "disc_hook_fixpoint": ((650.54, 38.2204), (1.7786, 0.0028)),
    "fixpoint_fixpoint": ((547.015, 50.0568), (1.7581, 0.0029)),
    "goal_hook_fixpoint": ((471.995, 41.7003), (1.8038, 0.0015)),
    "centroid_fixpoint": ((235.925, 23.3319), (1.7645, 0.0032)),
    "world": ((135.96, 9.23605), (1.7364, 0.0028)),
}
"""The paper's Table 1: frame -> ((R_global, its SEM), (M plug-in [nats], its SEM))."""
PAPER_FIGURE = {
    "world": "2a",
    "centroid_fixpoint": "2b",
    "fixpoint_fixpoint": "2c",
    "disc_hook_goal": "2d",
    "disc_hook_fixpoint": "2e",
    "goal_hook_fixpoint": "2f",
}
"""The paper's figure of each frame (Fig. 2a-2f)."""


def r_global(learn: xr.Dataset) -> xr.DataArray:
    """R_global of each frame and run: <R> summed over scenarios, representations and the
    checkpoints after step 0.

    Parameters
    ----------
    learn : xarray.Dataset
        With ``mean_return`` over frame x scenario x representation x run x checkpoint.

    Returns
    -------
    xarray.DataArray
        Over frame x run; at most 10 x n_scenarios x n_representations x n_checkpoints (the
        only reward is +10 on success). NaN where a unit is missing (never counted as 0).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> from domains.mediated.table1 import r_global
    >>> ret = np.ones((1, 2, 1, 1, 3))  # frame, scenario, representation, run, checkpoint
    >>> dims = ("frame", "scenario", "representation", "run", "checkpoint")
    >>> float(r_global(xr.Dataset({"mean_return": (dims, ret)})).item())
    4.0
    """
    after_start = learn["mean_return"].isel(checkpoint=slice(1, None))
    return after_start.sum(("scenario", "representation", "checkpoint"), skipna=False)


class _UNDEFINED_CORRELATION:  # noqa: N801 - a constant with the fields of RankCorrelation
    spearman = kendall = p_value = float("nan")
    spearman_ci = kendall_ci = (float("nan"), float("nan"))


def summarize(mi: xr.Dataset, learn: xr.Dataset, *, seed: int, n_bootstrap=2000) -> xr.Dataset:
    """Table 1 as a Dataset over ``frame``: R_global and M (per estimate), and their agreement.

    Parameters
    ----------
    mi : xarray.Dataset
        The assembled MI units: ``expected_mutual_information`` (run x frame x estimate) and the
        sampling diagnostics; its ``attrs`` (the config) are kept.
    learn : xarray.Dataset
        The assembled learning units (see :func:`r_global`).
    seed : int
        The study's root seed; the bootstrap of estimate k uses child k of
        ``unit_seed(seed, 2)`` (keys 0 and 1 are the MI and learning units).
    n_bootstrap : int, default=2000
        Replicates of the correlations' intervals (0: none).

    Returns
    -------
    xarray.Dataset
        ``r_global``, ``mutual_information`` (mean over runs), their ``_sem`` and ``_rank``
        (1 = largest), ``r_global_tied_rank`` (frames within one SEM share a rank),
        ``r_scenario`` (each scenario's share), sampling diagnostics, and per estimate the
        Spearman and Kendall correlations with R_global, their bootstrap intervals, exact
        permutation p-values, and the same against the tied ranks. Correlations that are
        undefined (e.g. every frame at the same R_global) are NaN.

    Notes
    -----
    The intervals are those of :func:`infocontrol.rank_correlation` over the six frame means;
    they resample frames, not runs.
    """
    R = r_global(learn)
    M = mi["expected_mutual_information"]
    ds = xr.Dataset(
        {
            "r_global": R.mean("run").assign_attrs(long_name="R_global (mean over runs)"),
            "r_global_sem": sem(R).assign_attrs(long_name="R_global SEM"),
            "mutual_information": M.mean("run").assign_attrs(
                units="nats", long_name="M (mean over runs)"
            ),
            "mutual_information_sem": sem(M).assign_attrs(units="nats", long_name="M SEM"),
            "samples_per_state": mi["mean_samples_per_state"].mean("run"),
            "samples_per_state_action": mi["mean_samples_per_state_action"].mean("run"),
            "empty_cell_fraction": mi["empty_cell_fraction"].mean("run"),
        }
    )
    ds["r_global_rank"] = ("frame", ranks(ds["r_global"].values))
    # Frames within one SEM of each other share a rank: the runs cannot order them.
    tied, _ = ranks_within_error(ds["r_global"].values, ds["r_global_sem"].values)
    ds["r_global_tied_rank"] = ("frame", tied, {"long_name": "R_global rank, 1-SEM ties"})
    # Each scenario's share of R_global: a scenario no frame ever scores in shows as all 0.
    ds["r_scenario"] = (
        learn["mean_return"].isel(checkpoint=slice(1, None))
        .sum(("representation", "checkpoint"), skipna=False).mean("run")
        .assign_attrs(long_name="R_global's part from each scenario (mean over runs)")
    )  # fmt: skip
    ds["mutual_information_rank"] = (
        ("frame", "estimate"),
        np.stack(
            [ranks(ds["mutual_information"].sel(estimate=e).values) for e in ds.estimate.values],
            axis=1,
        ),
    )
    rho, tau, rho_lo, rho_hi, tau_lo, tau_hi, p, rho_t, tau_t, p_t = ([] for _ in range(10))
    seeds = unit_seed(seed, 2).spawn(len(ds.estimate))
    for k, e in enumerate(ds.estimate.values):
        try:
            rc = ic.rank_correlation(
                ds["mutual_information"].sel(estimate=e).values,
                ds["r_global"].values,
                n_bootstrap=n_bootstrap,
                rng=seeds[k],
            )
        except ValueError:  # e.g. every frame at the same R_global in a tiny run: undefined
            rc = _UNDEFINED_CORRELATION
        try:  # against the tied ranks (negated: rank 1 is the highest score)
            rt = ic.rank_correlation(
                ds["mutual_information"].sel(estimate=e).values, -tied, n_bootstrap=0
            )
        except ValueError:
            rt = _UNDEFINED_CORRELATION
        rho_t.append(rt.spearman)
        tau_t.append(rt.kendall)
        p_t.append(rt.p_value)
        rho.append(rc.spearman)
        tau.append(rc.kendall)
        rho_lo.append(rc.spearman_ci[0])
        rho_hi.append(rc.spearman_ci[1])
        tau_lo.append(rc.kendall_ci[0])
        tau_hi.append(rc.kendall_ci[1])
        p.append(rc.p_value)
    for name, vals in [
        ("spearman", rho),
        ("kendall", tau),
        ("spearman_ci_low", rho_lo),
        ("spearman_ci_high", rho_hi),
        ("kendall_ci_low", tau_lo),
        ("kendall_ci_high", tau_hi),
        ("p_value", p),
        ("spearman_tied", rho_t),
        ("kendall_tied", tau_t),
        ("p_value_tied", p_t),
    ]:
        ds[name] = ("estimate", np.asarray(vals, dtype=float))
    ds.attrs = dict(mi.attrs)
    return ds


def _paper_ranks():
    frames = list(PAPER_TABLE1)
    return (
        dict(zip(frames, ranks([PAPER_TABLE1[f][0][0] for f in frames]), strict=True)),
        dict(zip(frames, ranks([PAPER_TABLE1[f][1][0] for f in frames]), strict=True)),
    )


def table1_markdown(summary: xr.Dataset, *, command: str = "") -> str:
    """Our Table 1 next to the paper's, ordered by our R_global, and the rank correlations.

    Parameters
    ----------
    summary : xarray.Dataset
        From :func:`summarize`; ``attrs["config"]`` (JSON) gives the scale line.
    command : str
        The command that produced the table, written first (quoted unless it quotes itself).

    Returns
    -------
    str
        Markdown: the main table (R_global and the first estimate's M, ours and the paper's,
        with ranks), M with every estimator and the sampling diagnostics, the rank
        correlations, and :func:`reading`.
    """
    est = [str(e) for e in summary.estimate.values]
    paper_r_rank, paper_m_rank = _paper_ranks()
    order = np.argsort(-summary["r_global"].values, kind="stable")
    cfg = json.loads(summary.attrs["config"])
    head = [
        "frame",
        "R_global (ours)",
        "rank",
        "R_global (paper)",
        "rank",
        f"M {est[0]} (ours) [nats]",
        "rank",
        "M (paper) [nats]",
        "rank",
    ]
    lines = []
    if command:  # a bare command is quoted; a sentence with its own quoting is kept
        lines += [f"Produced by {command if '`' in command else f'`{command}`'}.", ""]
    r_max = 10 * len(cfg["scenarios"]) * len(cfg["representations"]) * cfg["n_checkpoints"]
    lines += [
        f"Scale: {cfg['mi_runs']} MI runs x {cfg['mi_transitions']:,} random-walk tuples, "
        f"{cfg['mi_cells']:,} Voronoi cells ({cfg['tessellation']} tessellation); "
        f"{cfg['learn_runs']} learning runs x {cfg['learn_steps']:,} steps, "
        f"{cfg['n_checkpoints']} checkpoints x {cfg['eval_episodes']} greedy episodes, "
        f"{len(cfg['scenarios'])} scenarios x {len(cfg['representations'])} representations. "
        f"R_global is at most {r_max} here (paper: 1500). "
        "Errors are standard errors of the mean over runs.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for i in order:
        f = str(summary.frame.values[i])
        (pr, pr_e), (pm, pm_e) = PAPER_TABLE1.get(f, ((np.nan, np.nan), (np.nan, np.nan)))
        lines.append(
            f"| {f} ({PAPER_FIGURE.get(f, '-')}) "
            f"| {summary.r_global.values[i]:.2f} ± {summary.r_global_sem.values[i]:.2f} "
            f"| {_tied_label(summary.r_global_tied_rank.values, i)} | {pr:.2f} ± {pr_e:.2f} "
            f"| {paper_r_rank.get(f, '-')} "
            f"| {summary.mutual_information.values[i, 0]:.4f} ± "
            f"{summary.mutual_information_sem.values[i, 0]:.4f} "
            f"| {summary.mutual_information_rank.values[i, 0]} | {pm:.4f} ± {pm_e:.4f} "
            f"| {paper_m_rank.get(f, '-')} |"
        )
    lines += ["", "### M with every estimator, and how well each estimate was sampled", ""]
    head = (
        ["frame"]
        + [f"M {e}" for e in est]
        + ["samples / state", "samples / (state, action)", "empty cells"]
    )
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i in order:
        cells = [
            f"{summary.mutual_information.values[i, k]:.4f} ± "
            f"{summary.mutual_information_sem.values[i, k]:.4f} "
            f"(#{summary.mutual_information_rank.values[i, k]})"
            for k in range(len(est))
        ]
        lines.append(
            f"| {summary.frame.values[i]} | "
            + " | ".join(cells)
            + f" | {summary.samples_per_state.values[i]:.1f}"
            f" | {summary.samples_per_state_action.values[i]:.2f}"
            f" | {100 * summary.empty_cell_fraction.values[i]:.1f}% |"
        )
    lines += [
        "",
        f"### Rank correlation between M and R_global ({summary.sizes['frame']} frames)",
        "",
        "| M estimate | Spearman rho [95% CI] | Kendall tau [95% CI] | exact p (rho) "
        "| rho, 1-SEM ties | tau, 1-SEM ties | exact p, ties |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, e in enumerate(est):
        lines.append(
            f"| {e} | {summary.spearman.values[k]:.3f} [{summary.spearman_ci_low.values[k]:.2f}, "
            f"{summary.spearman_ci_high.values[k]:.2f}] | {summary.kendall.values[k]:.3f} "
            f"[{summary.kendall_ci_low.values[k]:.2f}, {summary.kendall_ci_high.values[k]:.2f}] "
            f"| {summary.p_value.values[k]:.3f} | {summary.spearman_tied.values[k]:.3f} "
            f"| {summary.kendall_tied.values[k]:.3f} | {summary.p_value_tied.values[k]:.3f} |"
        )
    paper = ic.rank_correlation(
        [PAPER_TABLE1[f][1][0] for f in PAPER_TABLE1],
        [PAPER_TABLE1[f][0][0] for f in PAPER_TABLE1],
        n_bootstrap=0,
    )
    lines.append(
        f"| paper (plug-in) | {paper.spearman:.3f} | {paper.kendall:.3f} | {paper.p_value:.3f} "
        "| - | - | - |"
    )
    lines += ["", reading(summary, paper.spearman)]
    return "\n".join(lines) + "\n"


def worlds_markdown(summaries: dict) -> str:
    """Table 1 of several worlds side by side: per frame R_global (with its mediated part) and
    M (the first estimate and, if present, kNN) with ranks; per estimate the rank correlations.

    Parameters
    ----------
    summaries : dict of str to xarray.Dataset
        World name -> :func:`summarize` output, over the same frames and estimates.

    Returns
    -------
    str
        Two markdown tables, frames in the order of the first world's R_global.

    Examples
    --------
    >>> from pathlib import Path
    >>> import xarray as xr
    >>> from domains.mediated import table1
    >>> quick = Path(table1.__file__).parents[2] / "paper" / "results" / "quick" / "table1.nc"
    >>> s = xr.load_dataset(quick)
    >>> print(table1.worlds_markdown({"v1": s, "again": s}).splitlines()[0])
    | frame | R_global v1 | rank | mediated part v1 | R_global again | rank | ...
    """
    names = list(summaries)
    first = summaries[names[0]]
    frames = [str(f) for f in first.frame.values]
    est = [str(e) for e in first.estimate.values]
    for name, summary in summaries.items():
        if [str(f) for f in summary.frame.values] != frames or [
            str(e) for e in summary.estimate.values
        ] != est:
            raise ValueError(
                f"The 'summaries' parameter of worlds_markdown must hold summaries over the same "
                f"frames and estimates; {name!r} differs from {names[0]!r}."
            )
    shown = [est[0]] + (["knn"] if "knn" in est[1:] else [])
    head = ["frame"]
    for name in names:
        head += [f"R_global {name}", "rank", f"mediated part {name}"]
    for e in shown:
        for name in names:
            head += [f"M {e} {name} [nats]", "rank"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i in np.argsort(-first["r_global"].values, kind="stable"):
        cells = [frames[i]]
        for name in names:
            s = summaries[name]
            cells += [
                f"{s.r_global.values[i]:.1f} ± {s.r_global_sem.values[i]:.1f}",
                _tied_label(s.r_global_tied_rank.values, i),
                f"{float(s.r_scenario.sel(scenario='mediated').values[i]):.1f}",
            ]
        for e in shown:
            k = est.index(e)
            for name in names:
                s = summaries[name]
                cells += [
                    f"{s.mutual_information.values[i, k]:.4f}",
                    f"{s.mutual_information_rank.values[i, k]:.0f}",
                ]
        lines.append("| " + " | ".join(cells) + " |")
    head = ["M estimate"] + [f"{c} {name}" for name in names
                             for c in ("Spearman rho", "exact p", "Kendall tau")]  # fmt: skip
    lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, e in enumerate(est):
        cells = [e]
        for name in names:
            s = summaries[name]
            cells += [f"{s.spearman.values[k]:.3f}", f"{s.p_value.values[k]:.3f}",
                      f"{s.kendall.values[k]:.3f}"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _tied_label(tied_ranks, i) -> str:
    """'3', or '5-6 (tie)' for a frame that shares its rank with others."""
    same = np.flatnonzero(tied_ranks == tied_ranks[i])
    if len(same) == 1:
        return f"{tied_ranks[i]:.0f}"
    low = tied_ranks[i] - (len(same) - 1) / 2
    return f"{low:.0f}-{low + len(same) - 1:.0f} (tie)"


def _direction(rho: float) -> str:
    """How a rank correlation reads in words; whether it is more than chance is said apart."""
    if not np.isfinite(rho) or rho == 0:
        return "is uncorrelated with"
    strength = "strongly" if abs(rho) >= 0.7 else "weakly" if abs(rho) < 0.3 else "moderately"
    return f"is {strength} {'positively' if rho > 0 else 'negatively'} correlated with"


def reading(summary: xr.Dataset, paper_spearman: float) -> str:
    """What the table says, in words generated from its numbers (never typed by hand).

    Parameters
    ----------
    summary : xarray.Dataset
        From :func:`summarize`.
    paper_spearman : float
        The paper's own Spearman rho between M and R_global, quoted for comparison.

    Returns
    -------
    str
        One paragraph: direction and strength of the first estimate's correlation with its exact
        p, the best estimate, how many reach p < 0.05, R_global's 1-SEM ties, and scenarios that
        no frame ever scores in.
    """
    est = [str(e) for e in summary.estimate.values]
    rho, p = summary["spearman"].values, summary["p_value"].values
    n = summary.sizes["frame"]
    text = [
        f"**Reading.** With the paper's estimate ({est[0]}), M's ranking of the frames "
        + _direction(rho[0])
        + f" R_global's (Spearman rho = {rho[0]:.2f}, exact p = {p[0]:.2f}; "
        f"paper: {paper_spearman:.2f})"
    ]
    if len(est) > 1 and np.isfinite(rho).any():
        best = int(np.nanargmax(rho))
        text.append(f"the estimate with the highest rho is {est[best]} (rho = {rho[best]:.2f}, "
                    f"p = {p[best]:.2f})")  # fmt: skip
    n_sig = int(np.sum(p < 0.05))
    text.append(
        f"{n_sig} of {len(est)} estimates reach p < 0.05 over these {n} frames"
        + ("" if n_sig else ", so none shows an agreement the runs can tell from chance")
    )
    groups = {}
    for f, r in zip(summary.frame.values, summary["r_global_tied_rank"].values, strict=True):
        groups.setdefault(r, []).append(str(f))
    ties = [" and ".join(g) for g in groups.values() if len(g) > 1]
    sentence = "; ".join(text) + "."
    if ties:
        sentence += f" R_global does not separate {'; '.join(ties)} (within one SEM: tied ranks)."
    zero = [str(sc) for sc in summary.scenario.values
            if np.all(summary["r_scenario"].sel(scenario=sc).values == 0)]  # fmt: skip
    if zero:
        sentence += (
            f" Every frame scores 0 in the {', '.join(zero)} scenario"
            f"{'s' if len(zero) > 1 else ''}: it adds nothing to R_global and cannot rank them."
        )
    return sentence


def learning_figure(learn):
    """Fig. 3: learning curves of every frame, one panel per scenario x representation.

    Parameters
    ----------
    learn : xarray.Dataset
        The assembled learning units.

    Returns
    -------
    matplotlib.figure.Figure
        One legend for all panels, below them.
    """
    import matplotlib.pyplot as plt

    from infocontrol.plotting import plot_learning_curves

    scen, reps = list(learn.scenario.values), list(learn.representation.values)
    fig, axes = plt.subplots(
        len(reps), len(scen), figsize=(4.2 * len(scen), 3.2 * len(reps) + 0.9), squeeze=False,
        sharey=True, layout="constrained",
    )  # fmt: skip
    for i, rep in enumerate(reps):
        for j, sc in enumerate(scen):
            ax = plot_learning_curves(learn.sel(scenario=sc, representation=rep), by="frame",
                                      ax=axes[i, j])  # fmt: skip
            ax.get_legend().remove()  # one legend for all panels, outside them
            ax.set_title(f"{sc}, {rep.upper()}")
            ax.set_ylabel("<R>: mean greedy return" if j == 0 else "")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize="small")
    return fig


def control_figure(summary):
    """M of each estimate against R_global, with the rank correlations in the titles.

    Parameters
    ----------
    summary : xarray.Dataset
        From :func:`summarize`.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per estimate (three per row), error bars of one SEM both ways.
    """
    import matplotlib.pyplot as plt

    from infocontrol.plotting import plot_control_vs_learning

    est = list(summary.estimate.values)
    ncols = min(3, len(est))
    nrows = -(-len(est) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.8 * nrows), squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax in axes.flat[len(est) :]:
        ax.set_visible(False)
    for k, e in enumerate(est):
        s = summary.sel(estimate=e)
        ax = plot_control_vs_learning(
            np.c_[s.mutual_information, s.mutual_information_sem],
            np.c_[s.r_global, s.r_global_sem],
            labels=[str(f) for f in s.frame.values],
            ax=axes.flat[k],
        )
        ax.set_title(f"{e}: rho = {float(s.spearman):.2f}, tau = {float(s.kendall):.2f}")
        ax.set_ylabel("R_global")
    fig.get_layout_engine().set(h_pad=0.1)  # clear air between a title and the row above
    return fig


def write_figures(out: Path, learn: xr.Dataset, summary: xr.Dataset) -> list:
    """Write Fig. 3 (``learning_curves.png``) and M against R_global (``mi_vs_rglobal.png``).

    Parameters
    ----------
    out : pathlib.Path
        Directory (created if needed).
    learn : xarray.Dataset
        The assembled learning units.
    summary : xarray.Dataset
        From :func:`summarize`.

    Returns
    -------
    list of pathlib.Path
        The files written (PNG, 110 dpi, drawn with the Agg backend).

    Raises
    ------
    infocontrol.results.StoreWriteError
        A figure could not be written (each is written whole or not at all).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from infocontrol.results import atomic_write

    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "learning_curves.png", out / "mi_vs_rglobal.png"]
    for path, fig in zip(paths, (learning_figure(learn), control_figure(summary)), strict=True):
        try:  # whole or not at all: a full disk leaves no half-written figure
            with atomic_write(path) as tmp:
                fig.savefig(tmp, dpi=110)
        finally:
            plt.close(fig)
    return paths
