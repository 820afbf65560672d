"""Regenerate the reproduction's tables and figures from the committed results.

    python paper/make_paper.py                         # every results/<scale>/ under paper/
    python paper/make_paper.py --results paper/results/quick

For each results directory (written by ``examples/reproduce_table1.py --out ...``) this reads the
netCDF files, recomputes the summary (R_global, M, ranks, rank correlations), writes
``table1.md`` and the figures next to them, and replaces the generated blocks of
``paper/README.md`` (between ``<!-- generated:results -->`` and ``<!-- /generated:results -->``)
with the new tables. Nothing in that block is typed by hand. A grid that is still running (only
``units/`` exists) is summarised over its complete runs, and the table says so.

The block holds one section per results directory (``### Scale `<name>```); with ``--results``
only the sections of the directories given are rewritten, the others are kept. A directory is
placed by its name: it must be ``paper/results/<scale>`` or ``paper/results/<scale>-<world>``
(a preset of ``examples/reproduce_table1.py`` and a world of ``domains.mediated.WORLDS``);
anything else is refused before anything is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
from pathlib import Path

import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "paper"))

import reproduce_table1 as rt  # noqa: E402
from _blocks import block_body, replace_block  # noqa: E402

from domains.mediated import WORLDS, table1  # noqa: E402
from infocontrol import study  # noqa: E402


def load(results: Path):
    """The config and the MI / learning datasets of one results directory."""
    mi = xr.open_dataset(results / "mutual_information.nc").load()
    learn = xr.open_dataset(results / "learning_curves.nc").load()
    sci = json.loads(mi.attrs["config"])
    fields = {f.name for f in dataclasses.fields(rt.Config)}
    cfg = rt.Config(**{k: tuple(v) if isinstance(v, list) else v
                       for k, v in sci.items() if k in fields})  # fmt: skip
    cfg.out = str(results)
    return cfg, mi, learn


def load_grid(results: Path):
    """The complete runs of a grid from its stored units (``results/units``), finished or not.

    The grid is the preset named like the directory (``paper`` otherwise; ``paper-v2`` is world
    v2 at the paper scale). A run index counts
    once all its units are stored: every frame for MI (one unit per run with a shared
    tessellation), every frame x scenario x representation for learning. Returns
    ``(cfg, mi, learn, note)`` -- ``note`` is empty when the grid is complete -- or None while a
    kind has no complete run.
    """
    from infocontrol.results import UnitStore

    cfg = rt.results_config(results)  # named <scale> (world v1) or <scale>-<world>: paper-v2
    store = UnitStore(results / "units")
    # 'knn' is an extra estimate computed afterwards: its MI units have keys of their own (the
    # estimate list is part of the key) and the same cell estimates. Once all are stored, they
    # replace the MI units, and Table 1 gains the knn column.
    with_knn = dataclasses.replace(cfg, estimates=(*cfg.estimates, "knn"))
    knn_units = [u for u in rt.build_units(with_knn) if u["kind"] != "learn"]
    if "knn" not in cfg.estimates and all(store.check(u) == "ok" for u in knn_units):
        cfg = with_knn
    units = rt.build_units(cfg)
    done = [u for u in units if store.check(u) == "ok"]  # stored and verified
    mi_per_run = 1 if cfg.tessellation == "shared" else len(cfg.frames)
    per_run = {
        "mi": mi_per_run,
        "learn": len(cfg.frames) * len(cfg.scenarios) * len(cfg.representations),
    }
    complete = {}
    for kind in per_run:
        runs = [u["run"] for u in done if (u["kind"] == "learn") == (kind == "learn")]
        complete[kind] = sorted(r for r in set(runs) if runs.count(r) == per_run[kind])
    if not complete["mi"] or not complete["learn"]:
        return None
    keep = [u for u in done if u["run"] in complete["learn" if u["kind"] == "learn" else "mi"]]
    note = ""
    if len(done) < len(units):
        note = (
            f"Partial {cfg.scale}-scale run: {len(done)} of {len(units)} units done; this table "
            f"uses the {len(complete['mi'])} complete MI runs and {len(complete['learn'])} "
            f"complete learning runs (of {cfg.mi_runs} and {cfg.learn_runs})."
        )
    cfg.mi_runs, cfg.learn_runs = len(complete["mi"]), len(complete["learn"])
    mi, learn = rt.assemble(cfg, keep, [store.load(u) for u in keep])
    return cfg, mi, learn, note


def regenerate(results: Path) -> str:
    note = ""
    if (results / "units").is_dir():
        grid = load_grid(results)
        if grid is None:
            return ""
        cfg, mi, learn, note = grid
        if not note:  # complete: the assembled files are the results (a partial grid writes none)
            mi.to_netcdf(results / "mutual_information.nc")
            learn.to_netcdf(results / "learning_curves.nc")
    else:
        cfg, mi, learn = load(results)
    summary = table1.summarize(mi, learn, seed=cfg.seed)
    rel_root = results.relative_to(ROOT)
    base = (
        f".venv/bin/python examples/reproduce_table1.py --scale {cfg.scale}"
        + ("" if cfg.world == "v1" else f" --world {cfg.world}")
        + f" --out {rel_root}"
    )
    command = f"`{base}`"
    if "knn" in cfg.estimates:  # the kNN MI units were computed by a second invocation
        cells = " ".join(e for e in cfg.estimates if e != "knn")
        command += f" and `{base} --only mi --estimates {cells} knn`"
    command += " (the results), then `.venv/bin/python paper/make_paper.py` (this table)"
    table = table1.table1_markdown(summary, command=command)
    core_hours = (float(mi["seconds"].sum()) + float(learn["seconds"].sum())) / 3600
    note = (note + " " if note else "") + (
        f"Compute: {core_hours:.2f} core-hours, the sum of the units' own times (`seconds` in "
        f"the netCDF files), or {core_hours / 2:.2f} h of wall time on a fully used 2-core "
        f"machine."
    )
    table = note + "\n\n" + table
    (results / "table1.md").write_text(table)
    summary.to_netcdf(results / "table1.nc")
    table1.write_figures(results, learn, summary)  # Figs. 1-2 are in figures/
    rel = results.relative_to(PAPER)
    agreement = agreement_table(summary)
    return (
        f"### Scale `{results.name}`\n\n{table}\n"
        f"#### Does M identify the best and the worst frame?\n\n{agreement}\n"
        f"#### R_global by scenario and representation\n\n"
        f"<R> summed over the checkpoints after step 0 (at most "
        f"{10 * (learn.sizes['checkpoint'] - 1)} each); mean +- SEM over runs.\n\n"
        f"{scenario_table(learn)}\n"
        f"![Learning curves ({results.name})]({rel}/learning_curves.png)\n\n"
        f"![M against R_global ({results.name})]({rel}/mi_vs_rglobal.png)\n"
    )


def worlds_block() -> str:
    """The two worlds' paper-scale Table 1 side by side, once both grids are complete.

    Reads the ``table1.nc`` that :func:`regenerate` wrote: its configuration counts the
    complete runs, so a grid is complete when they are the preset's (no second assembly)."""
    dirs = {"v1": PAPER / "results" / "paper", "v2": PAPER / "results" / "paper-v2"}
    preset = rt.make_config("paper")
    summaries = {}
    for world, results in dirs.items():
        if not (results / "table1.nc").is_file():
            return ""
        summary = xr.load_dataset(results / "table1.nc")
        runs = json.loads(summary.attrs["config"])
        if (runs["mi_runs"], runs["learn_runs"]) != (preset.mi_runs, preset.learn_runs):
            return ""  # partial: nothing is compared yet
        summaries[world] = summary
    return (
        "Both worlds at the paper scale (20 runs each; `.venv/bin/python paper/make_paper.py`, "
        "from `paper/results/paper/table1.nc` and `paper/results/paper-v2/table1.nc`). R_global "
        "+- SEM over runs, ranks with 1-SEM ties; the mediated part is R_global's share from the "
        "mediated scenario (both representations); M ranks 1 = most control.\n\n"
        + table1.worlds_markdown(summaries)
    )


def agreement_table(summary) -> str:
    """For each M estimate: the frames it ranks first and last, and their places by R_global,
    and the frames whose R_global +- 1 SEM bars overlap theirs."""
    frames = [str(f) for f in summary.frame.values]
    r, r_sem = summary["r_global"].values, summary["r_global_sem"].values
    r_rank = summary["r_global_rank"].values

    def tied(i):
        return [frames[j] for j in range(len(frames))
                if j != i and abs(r[j] - r[i]) <= r_sem[j] + r_sem[i]]  # fmt: skip

    lines = ["| M estimate | best by M | its R_global rank | worst by M | its R_global rank | "
             "Spearman rho |", "|---|---|---|---|---|---|"]  # fmt: skip
    for k, est in enumerate(summary.estimate.values):
        m_rank = summary["mutual_information_rank"].values[:, k]
        best, worst = int(m_rank.argmin()), int(m_rank.argmax())
        cell = []
        for i in (best, worst):
            ties = tied(i)
            cell.append(
                f"{r_rank[i]}" + (f" (1-SEM bars overlap {', '.join(ties)})" if ties else "")
            )
        lines.append(f"| {est} | {frames[best]} | {cell[0]} | {frames[worst]} | {cell[1]} | "
                     f"{summary['spearman'].values[k]:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def scenario_table(learn) -> str:
    """R_global's parts: <R> summed over checkpoints, per scenario x representation (mean over
    runs +- SEM), so that one can see which scenarios were learned at all."""
    part = learn["mean_return"].isel(checkpoint=slice(1, None)).sum("checkpoint", skipna=False)
    mean, sem = part.mean("run"), study.sem(part)
    cols = [(sc, rep) for sc in learn.scenario.values for rep in learn.representation.values]
    lines = ["| frame | " + " | ".join(f"{sc} {rep.upper()}" for sc, rep in cols) + " |",
             "|---|" + "---|" * len(cols)]  # fmt: skip
    for f in learn.frame.values:
        cells = [f"{float(mean.sel(frame=f, scenario=sc, representation=rep)):.1f} ± "
                 f"{float(sem.sel(frame=f, scenario=sc, representation=rep)):.1f}"
                 for sc, rep in cols]  # fmt: skip
        lines.append(f"| {f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


SECTION = re.compile(r"^### Scale `([^`]+)`\n", re.M)


def merge_sections(body: str, new: dict) -> str:
    """The results block ``body`` with the sections named in ``new`` replaced (a value of ""
    removes one), the others kept, all in the order of their names (as a full rewrite has it).
    """
    starts = [m.start() for m in SECTION.finditer(body)]
    head = body[: starts[0]] if starts else body
    sections = {
        SECTION.match(body, a).group(1): body[a:b].rstrip("\n") + "\n"
        for a, b in zip(starts, [*starts[1:], len(body)], strict=True)
    }
    sections.update(new)
    return head + "\n".join(sections[k] for k in sorted(sections) if sections[k])


def placement_error(results: Path) -> str:
    """Why ``results`` has no place in paper/README.md's results block ("" if it has one)."""
    scale, _, world = results.name.partition("-")
    if results.parent != (PAPER / "results").resolve():
        return f"must be a directory of {PAPER / 'results'} (the block links its figures)"
    if scale not in rt.PRESETS or (world and world not in WORLDS):
        return (
            f"must be named <scale> or <scale>-<world>, with a scale in {tuple(rt.PRESETS)} and "
            f"a world in {tuple(WORLDS)} (the name says which grid it holds)"
        )
    if not ((results / "units").is_dir() or (results / "mutual_information.nc").is_file()):
        return "holds no results (neither units/ nor mutual_information.nc)"
    return ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--results", type=Path, nargs="*", default=None,
        help="directories paper/results/<scale>[-<world>] whose sections to rewrite "
             "(default: every one, the whole block)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.results:  # every directory checked before anything is written
        dirs = [p.resolve() for p in args.results]
        for results in dirs:
            reason = placement_error(results)
            if reason:
                parser.error(f"argument --results: {results} {reason}")
    else:  # the Table 1 runs among paper/results/* (not the study's or the calibration's)
        dirs = sorted(p for p in (PAPER / "results").resolve().iterdir()
                      if not placement_error(p))  # fmt: skip
    readme = PAPER / "README.md"
    blocks = {}
    for results in dirs:
        blocks[results.name] = regenerate(results)
        done = "table1.md and figures regenerated" if blocks[results.name] else (
            "no complete run yet, skipped"
        )
        print(f"{results.relative_to(ROOT)}: {done}")
    text = readme.read_text()
    if args.results:  # only the sections of the directories given
        body = merge_sections(block_body(text, "results"), blocks)
    else:
        body = "\n".join(b for b in blocks.values() if b)
    text = replace_block(text, "results", body)
    worlds = worlds_block()
    # The worlds block compares the two paper-scale grids: rewritten when one of them was given.
    if worlds and (not args.results or {"paper", "paper-v2"} & set(blocks)):
        text = replace_block(text, "worlds", worlds)
    readme.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
