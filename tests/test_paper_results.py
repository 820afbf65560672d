"""The committed paper-scale results are complete and are what paper/README.md reports.

These tests read the netCDF files under paper/results/ (written by examples/reproduce_table1.py
and paper/make_paper.py) and fail if a table in paper/README.md no longer matches them, e.g.
after a hand edit or a results directory updated without rerunning paper/make_paper.py.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "paper"
sys.path.insert(0, str(PAPER))
sys.path.insert(0, str(ROOT / "examples"))

import make_paper  # noqa: E402
import reproduce_table1 as rt  # noqa: E402
import verify_units  # noqa: E402

from domains.mediated import table1  # noqa: E402

PAPER_SCALE = PAPER / "results" / "paper"


@pytest.fixture(scope="module", params=["paper", "paper-v2"])
def paper_grid(request):
    results = PAPER / "results" / request.param  # world v1, and the calibrated world v2
    grid = make_paper.load_grid(results)
    assert grid is not None, f"{results}/units holds no complete run"
    return results, grid


def test_paper_scale_grid_is_complete(paper_grid):
    results, (cfg, mi, learn, note) = paper_grid
    assert note == "", note  # no "Partial ... run" note: every unit is stored
    paper = rt.make_config("paper")
    assert cfg.world == ("v2" if results.name == "paper-v2" else "v1")
    assert (cfg.mi_runs, cfg.learn_runs) == (paper.mi_runs, paper.learn_runs) == (20, 20)
    assert dict(learn.sizes) == {
        "frame": 6, "scenario": 3, "representation": 2, "run": 20, "checkpoint": 26,
    }  # fmt: skip
    assert mi.sizes["run"] == 20 and mi.sizes["frame"] == 6
    assert "knn" in mi.estimate.values  # the kNN column is part of both grids


def test_assembled_files_are_what_the_units_assemble_to(paper_grid):
    results, (_, mi, learn, _) = paper_grid

    def result(ds):  # the library version that assembled a file is a record, not a result
        ds = ds.copy()
        assert ds.attrs.pop("infocontrol_version")
        return ds

    assert result(mi).identical(result(xr.load_dataset(results / "mutual_information.nc")))
    assert result(learn).identical(result(xr.load_dataset(results / "learning_curves.nc")))


def test_committed_summary_is_recomputed_from_the_results(paper_grid):
    results, (cfg, mi, learn, _) = paper_grid
    summary = table1.summarize(mi, learn, seed=cfg.seed)
    committed = xr.load_dataset(results / "table1.nc")
    for var in ("r_global", "r_global_sem", "mutual_information", "spearman", "kendall"):
        np.testing.assert_allclose(summary[var].values, committed[var].values, err_msg=var)


@pytest.mark.parametrize("scale", ["quick", "paper", "paper-v2"])
def test_readme_shows_the_generated_table(scale):
    table = (PAPER / "results" / scale / "table1.md").read_text().strip()
    assert table in (PAPER / "README.md").read_text()


@pytest.mark.parametrize("scale", ["paper", "paper-v2"])
@pytest.mark.parametrize("name", ["mutual_information.nc", "learning_curves.nc", "table1.nc"])
def test_committed_files_carry_the_full_frame_names(scale, name):
    frames = xr.load_dataset(PAPER / "results" / scale / name).frame.values
    assert list(frames) == list(rt.make_config("paper").frames)


def test_current_code_recomputes_a_committed_unit_exactly(capsys):
    # A change to the code that alters results must bump RESULTS_VERSION (and rerun the grid);
    # this catches one that did not, on the first paper-scale MI unit (about 7 s).
    assert verify_units.main(["--count", "1"]) == 0
    assert "1 of 1 units identical" in capsys.readouterr().out


def test_current_code_recomputes_a_committed_learning_unit_exactly(capsys):
    # The first paper-scale learning unit (world, single, RBF, run 0: 500,000 steps and
    # 26 x 100 greedy episodes, ~10-15 s), recomputed through the lean stepping path and the
    # RBF cache, must equal the stored one, value by value.
    assert verify_units.main(["--kind", "learn", "--count", "1"]) == 0
    assert "1 of 1 units identical" in capsys.readouterr().out


def test_verify_units_compares_a_reruns_units_without_recomputing(tmp_path, capsys):
    # --against: the committed units against another run's; a unit that differs, or is absent,
    # fails it (the copies stand in for a fresh run of the grid).
    from infocontrol.results import UnitStore

    cfg = rt.results_config(PAPER_SCALE)
    units = [u for u in rt.build_units(cfg) if u["kind"] == "mi"][:2]
    committed, rerun = UnitStore(PAPER_SCALE / "units"), UnitStore(tmp_path / "units")
    for unit in units:
        rerun.save(unit, committed.load(unit))
    assert verify_units.main(["--count", "2", "--against", str(tmp_path)]) == 0
    assert "2 of 2 units identical" in capsys.readouterr().out
    changed = committed.load(units[1])
    changed["expected_mutual_information"][...] += 1e-12
    rerun.path(units[1]).unlink()
    rerun.save(units[1], changed)
    assert verify_units.main(["--count", "3", "--against", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "differs in expected_mutual_information" in out
    assert f"not in {tmp_path}" in out and "1 of 3 units identical" in out
    assert verify_units.main(["--against", str(tmp_path / "nowhere")]) == 1


def test_current_code_recomputes_committed_study_units_exactly(capsys):
    # The validation study's units (paper/results/study): the first gridworld MI and learning
    # units, the cheapest of the study (~2 s together).
    assert verify_units.main(["--study", "--domain", "gridworld", "--count", "1"]) == 0
    assert verify_units.main(["--study", "--domain", "gridworld", "--kind", "learn",
                              "--count", "1"]) == 0  # fmt: skip
    assert capsys.readouterr().out.count("1 of 1 units identical") == 2


def test_current_code_recomputes_committed_exploratory_and_second_study_units(capsys):
    # issue 24's exploratory units and the second study's, the cheapest of each (gridworld)
    assert verify_units.main(["--explore", "--domain", "gridworld", "--count", "1"]) == 0
    checked = 1
    if (ROOT / "paper" / "results" / "study2" / "runs.jsonl").exists():
        for kind in ("mi", "explore", "learn"):
            assert verify_units.main(["--study2", "--domain", "gridworld", "--kind", kind,
                                      "--count", "1"]) == 0  # fmt: skip
        checked += 3
    assert capsys.readouterr().out.count("1 of 1 units identical") == checked


def test_verify_units_takes_one_study_at_a_time(capsys):
    with pytest.raises(SystemExit) as exc:
        verify_units.main(["--study", "--explore"])
    assert exc.value.code == 2 and "alternatives" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        verify_units.main(["--kind", "explore"])  # a Table 1 grid has no such units
    assert "--kind explore needs" in capsys.readouterr().err


def test_make_paper_adds_the_knn_column_once_every_knn_mi_unit_is_stored(tmp_path):
    # kNN MI units are extra units (the estimate list is part of their keys); make_paper.py
    # keeps the stored grid's table until all of them are there, then shows the knn column
    # with the same cell estimates.
    from infocontrol.exceptions import UndersampledWarning

    out = tmp_path / "smoke"
    cfg = rt.make_config("smoke", out=str(out), jobs=1, progress=False)
    rt.run(cfg)
    plain = make_paper.load_grid(out)
    assert "knn" not in plain[0].estimates
    knn = rt.make_config(
        "smoke", out=str(out), jobs=1, progress=False, only="mi", mi_runs=1,
        estimates=(*cfg.estimates, "knn"),
    )  # fmt: skip
    # The smoke walks are short: kNN leaves out a few samples alone with their categorical values.
    with pytest.warns(UndersampledWarning, match="were left out of the estimate"):
        rt.run(knn)  # one of the two MI runs: not yet
        assert "knn" not in make_paper.load_grid(out)[0].estimates
        rt.run(rt.dataclasses.replace(knn, mi_runs=cfg.mi_runs))
    got_cfg, mi, learn, note = make_paper.load_grid(out)
    assert note == "" and list(mi.estimate.values) == [*cfg.estimates, "knn"]
    cells = mi.expected_mutual_information.sel(estimate=list(cfg.estimates))
    assert cells.identical(plain[1].expected_mutual_information)
    assert learn.equals(plain[2])  # the data; the config attribute lists the estimates
    assert np.isfinite(mi.expected_mutual_information.sel(estimate="knn")).all()
    # verify_units finds the kNN units the same way and recomputes them
    with pytest.warns(UndersampledWarning, match="were left out of the estimate"):
        assert verify_units.main(["--results", str(out), "--knn", "--count", "1"]) == 0
    with pytest.raises(SystemExit):
        verify_units.main(["--knn", "--study"])


def test_discussion_reports_the_committed_knn_m_of_the_six_frames():
    """The kNN table of paper/README.md's discussion is the committed paper-scale Table 1."""
    t1 = xr.load_dataset(PAPER_SCALE / "table1.nc")
    assert "knn" in t1.estimate.values
    knn = t1.mutual_information.sel(estimate="knn")
    text = (PAPER / "README.md").read_text()
    order = np.argsort(-knn.values, kind="stable")
    for rank, i in enumerate(order, start=1):
        row = f"| {rank} | `{t1.frame.values[i]}` | {knn.values[i]:.3f} |"
        assert row in text, row
    rho = float(t1.spearman.sel(estimate="knn"))
    p = float(t1.p_value.sel(estimate="knn"))
    assert f"Spearman {rho:.2f}".replace("-", "−") in text and f"exact p = {p:.2f}" in text


def test_readme_compares_the_worlds_side_by_side():
    block = make_paper.worlds_block()  # both paper-scale grids are complete
    readme = (PAPER / "README.md").read_text()
    shown = readme.split("<!-- generated:worlds -->\n")[1].split("<!-- /generated:worlds -->")[0]
    assert block and shown == block


def test_readme_quotes_both_worlds_spearman_from_the_committed_tables():
    # The table moved from README.md to the user guide's page on Table 1.
    readme = (ROOT / "docs" / "guide" / "table1.md").read_text()
    rows = {"plug-in (the paper's estimator)": "plugin", "shuffle-corrected": "plugin+shuffle",
            "kNN (no cells)": "knn"}  # fmt: skip
    tables = [xr.load_dataset(PAPER / "results" / d / "table1.nc") for d in ("paper", "paper-v2")]
    for label, estimate in rows.items():
        values = [f"{float(t.spearman.sel(estimate=estimate)):+.2f}" for t in tables]
        expected = " | ".join(v.replace("+-", "-") for v in values)
        assert f"| {label} | {expected} |" in readme, label
    # README.md's summary quotes the plug-in's: the paper's estimator in both worlds.
    summary = (ROOT / "README.md").read_text().split("**What the studies found.**")[1]
    summary = " ".join(summary.split()).replace("the calibrated world v2", "world v2")
    for t, world in zip(tables, ("world v1", "world v2"), strict=True):
        rho = f"{float(t.spearman.sel(estimate='plugin')):.2f}".replace("-", "−")
        assert f"{rho} ({world}" in summary, world


def test_discussion_of_world_v2_quotes_the_committed_results():
    v1, v2 = (xr.load_dataset(PAPER / "results" / d / "table1.nc") for d in ("paper", "paper-v2"))
    learn = xr.load_dataset(PAPER / "results" / "paper-v2" / "learning_curves.nc")
    text = " ".join((PAPER / "README.md").read_text().split())
    mediated = v2.r_scenario.sel(scenario="mediated")
    assert float(v1.r_scenario.sel(scenario="mediated").max()) == 0.0
    assert f"adds {mediated.min():.0f} (`world`) to {mediated.max():.0f} (`disc_hook_goal`)" in text
    final = learn.success_rate.sel(scenario="mediated").isel(checkpoint=-1).mean("run")
    fsr = 100 * final.sel(representation="fsr").drop_sel(frame="world")
    rbf = 100 * final.sel(representation="rbf")
    world = 100 * float(final.sel(representation="fsr", frame="world"))
    assert f"reaches {fsr.min():.0f}-{fsr.max():.0f}% with the fixed sparse" in text
    rbf_range = f"{rbf.min():.0f}-{rbf.max():.0f}%"
    assert f"five frames ({world:.0f}% in `world`) and {rbf_range} with" in text
    top, bottom = int(v2.r_global.values.argmax()), int(v2.r_global.values.argmin())
    assert v2.frame.values[top] == "disc_hook_goal" and v2.frame.values[bottom] == "world"
    assert f"({v2.r_global.max():.1f} ± {v2.r_global_sem[top]:.1f};" in text
    rho = [f"{x:+.2f}".replace("-", "−") for x in (v2.spearman.min(), v2.spearman.max())]
    assert f"lies between {rho[0]} and {rho[1]} for all seven" in text
    assert f"(exact p from {v2.p_value.min():.2f} to {v2.p_value.max():.2f})," in text
    extremes = (v1.spearman.min(), v1.spearman.max())
    old = [f"{x:+.2f}".replace("-", "−").lstrip("+") for x in extremes]
    assert f"where v1 gave {old[0]} to +{old[1]}" in text
