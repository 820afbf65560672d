"""Regenerate the reproduction's tables and figures from the committed results.

    python paper/make_paper.py                         # every results/<scale>/ under paper/
    python paper/make_paper.py --results paper/results/quick

For each results directory (written by ``examples/reproduce_table1.py --out ...``) this reads the
netCDF files, recomputes the summary (R_global, M, ranks, rank correlations), writes
``table1.md`` and the figures next to them, and replaces the generated blocks of
``paper/README.md`` (between ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->``) with
the new tables. Nothing in those blocks is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))

import reproduce_table1 as rt  # noqa: E402


def load(results: Path):
    """The config and the MI / learning datasets of one results directory."""
    mi = xr.open_dataset(results / "mutual_information.nc").load()
    learn = xr.open_dataset(results / "learning_curves.nc").load()
    sci = json.loads(mi.attrs["config"])
    fields = {f.name for f in rt.dataclasses.fields(rt.Config)}
    cfg = rt.Config(**{k: tuple(v) if isinstance(v, list) else v
                       for k, v in sci.items() if k in fields})  # fmt: skip
    cfg.out = str(results)
    return cfg, mi, learn


def regenerate(results: Path) -> str:
    cfg, mi, learn = load(results)
    summary = rt.summarize(cfg, mi, learn)
    command = f"python paper/make_paper.py --results {results.relative_to(ROOT)}"
    table = rt.table1_markdown(summary, command=command)
    (results / "table1.md").write_text(table)
    summary.to_netcdf(results / "table1.nc")
    rt.write_figures(results, mi, learn, summary)
    return table


def replace_block(text: str, name: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- generated:{name} -->\n).*?(<!-- /generated:{name} -->)", re.S)
    if not pattern.search(text):
        return text
    return pattern.sub(lambda m: m.group(1) + body + m.group(2), text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, nargs="*", default=None,
                        help="results directories (default: every paper/results/*/)")  # fmt: skip
    args = parser.parse_args(argv)
    dirs = args.results or sorted(p.parent for p in (PAPER / "results").glob("*/table1.nc"))
    readme = PAPER / "README.md"
    text = readme.read_text() if readme.exists() else ""
    for results in dirs:
        results = results.resolve()
        table = regenerate(results)
        text = replace_block(text, f"table1-{results.name}", table)
        print(f"{results.relative_to(ROOT)}: table1.md and figures regenerated")
    if readme.exists():
        readme.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
