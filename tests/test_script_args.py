"""The study scripts' and the paper scripts' command lines: every bad setting is a usage error
(exit 2, one line naming the option) before any unit runs or any file is written; the study
engine warms the kernels up before its progress bar starts (issues 22 and 23)."""

import json
import shutil
import sys
from pathlib import Path

import pytest
import xarray as xr

from infocontrol import study
from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "paper"


rt = load_script("reproduce_table1", ROOT / "examples" / "reproduce_table1.py")
vs = load_script("validation_study", ROOT / "examples" / "validation_study.py")
sys.path.insert(0, str(PAPER))
import make_paper  # noqa: E402
import verify_units  # noqa: E402


def _no_run(*args, **kwargs):
    raise AssertionError("a unit would run: the setting was not refused by parse_args")


def _usage_error(capsys, script: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("usage:") and err[-1].startswith(f"{script}: error: ")
    assert "Traceback" not in "\n".join(err) and len(err[-1]) < 400
    return err[-1]


# --------------------------------------------------------------------------------------------
# examples/reproduce_table1.py and examples/validation_study.py (issue 23, item 9)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("bad", "named"),
    [
        (["--step-size", "nan"], "'step_size'"),
        (["--step-size", "-0.5"], "'step_size'"),
        (["--step-size", "inf"], "'step_size'"),
        (["--step-size", "fast"], "'step_size'"),
        (["--traces", "foo"], "--traces"),
        (["--rbf-resolution", "1", "inf"], "'rbf_resolution'"),
        (["--rbf-resolution", "nan", "2"], "'rbf_resolution'"),
        (["--mi-transitions", "3000", "--mi-cells", "5000"], "'mi_cells'"),
        (["--tessellation", "shared", "--mi-transitions", "100", "--mi-cells", "601"],
         "'mi_cells'"),
        (["--learn-steps", "1", "--n-checkpoints", "5"], "'n_checkpoints'"),
        (["--estimates", "nsb+panzeri_treves"], "'estimates'"),
        (["--estimates", "grassberger+panzeri_treves"], "'estimates'"),
        (["--estimates", "plugin", "plugin"], "'estimates'"),
        (["--estimates", "knn", "plugin", "knn"], "'estimates'"),
        (["--dask", "tcp://127.0.0.1:1", "--dask-local", "2"], "'dask_local'"),
        (["--jobs", "2", "--dask-local", "2"], "'jobs'"),
    ],
)  # fmt: skip
def test_reproduce_table1_refuses_each_bad_setting_before_any_unit(
    tmp_path, capsys, monkeypatch, bad, named
):
    monkeypatch.setattr(rt, "run", _no_run)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        rt.main(["--scale", "smoke", "--out", str(out), *bad])
    assert exc.value.code == 2
    assert named in _usage_error(capsys, "reproduce_table1.py")
    assert not out.exists()


@pytest.mark.parametrize(
    "edge",
    [["--mi-transitions", "3000", "--mi-cells", "3000"],
     ["--tessellation", "shared", "--mi-transitions", "100", "--mi-cells", "600"],
     ["--learn-steps", "5", "--n-checkpoints", "5"], ["--step-size", "0.05"],
     ["--step-size", "dabney"], ["--traces", "replacing"], ["--rbf-resolution", "3", "3"],
     ["--estimates", "plugin+panzeri_treves", "knn"], ["--dask-local", "2"]],
)  # fmt: skip
def test_reproduce_table1_accepts_the_edge_of_each_rule(tmp_path, edge):
    cfg = rt.parse_args(["--scale", "smoke", "--out", str(tmp_path / "out"), *edge])
    assert rt.build_units(cfg)


@pytest.mark.parametrize(
    ("bad", "named"),
    [
        (["--dask-local", "-1"], "'dask_local'"),
        (["--domains", "gridworld", "gridworld"], "'domains'"),
        (["--dask", "tcp://127.0.0.1:1", "--dask-local", "2"], "'dask_local'"),
        (["--jobs", "2", "--dask-local", "2"], "'jobs'"),
        (["--protocol", "MISSING.json"], "MISSING.json not found"),
        (["--protocol", "NOT_JSON.json"], "cannot be read as the study's protocol"),
    ],
)
def test_validation_study_refuses_each_bad_setting_before_any_unit(
    tmp_path, capsys, monkeypatch, bad, named
):
    (tmp_path / "NOT_JSON.json").write_text("{ not json")
    bad = [str(tmp_path / b) if b.endswith(".json") else b for b in bad]
    monkeypatch.setattr(vs, "run", _no_run)
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        vs.main(["--scale", "smoke", "--out", str(out), *bad])
    assert exc.value.code == 2
    assert named in _usage_error(capsys, "validation_study.py")
    assert not out.exists()


def test_validation_study_run_checks_its_settings_too(tmp_path, monkeypatch):
    monkeypatch.setattr(study, "make_executor", _no_run)  # a bad dask_local once hung here
    with pytest.raises(ValueError, match="'dask_local'"):
        vs.run("smoke", vs.Settings(out=str(tmp_path / "out"), dask_local=-2))
    with pytest.raises(ValueError, match="'scale'"):
        vs.run("huge", vs.Settings(out=str(tmp_path / "out")))
    assert not (tmp_path / "out").exists()


def test_validation_study_reads_the_protocol_it_is_given(tmp_path):
    protocol = json.loads((PAPER / "study" / "protocol.json").read_text())
    protocol["domains"] = {"gridworld": protocol["domains"]["gridworld"]}
    path = tmp_path / "protocol.json"
    path.write_text(json.dumps(protocol))
    _, settings = vs.parse_args(["--protocol", str(path), "--domains", "gridworld"])
    assert settings.protocol == str(path)
    with pytest.raises(SystemExit):  # the domains are this protocol's
        vs.parse_args(["--protocol", str(path), "--domains", "acrobot"])


# --------------------------------------------------------------------------------------------
# paper/make_paper.py and paper/verify_units.py (issue 23, item 11)
# --------------------------------------------------------------------------------------------
@pytest.fixture
def paper_copy(tmp_path, monkeypatch):
    """paper/README.md and paper/results/quick copied into tmp_path/paper, which make_paper
    then takes for paper/ (so nothing committed is rewritten)."""
    paper = tmp_path / "paper"
    (paper / "results").mkdir(parents=True)
    shutil.copy(PAPER / "README.md", paper / "README.md")
    shutil.copytree(PAPER / "results" / "quick", paper / "results" / "quick")
    monkeypatch.setattr(make_paper, "PAPER", paper)
    monkeypatch.setattr(make_paper, "ROOT", tmp_path)
    return paper


def _sections(text: str) -> dict:
    body = make_paper.block_body(text, "results")
    heads = list(make_paper.SECTION.finditer(body))
    ends = [h.start() for h in heads[1:]] + [len(body)]
    return {h.group(1): body[h.start() : e] for h, e in zip(heads, ends, strict=True)}


def _files(directory: Path) -> dict:
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in directory.rglob("*") if p.is_file()}


def test_make_paper_rewrites_only_the_section_of_the_directory_given(paper_copy):
    before = (paper_copy / "README.md").read_text()
    assert {"paper", "paper-v2", "quick"} <= set(_sections(before))
    assert make_paper.main(["--results", str(paper_copy / "results" / "quick")]) == 0
    after = (paper_copy / "README.md").read_text()
    old, new = _sections(before), _sections(after)
    assert list(new) == list(old)
    for name in set(old) - {"quick"}:  # the other grids' tables are kept, byte for byte
        assert new[name] == old[name], name
    table = (paper_copy / "results" / "quick" / "table1.md").read_text().strip()
    assert table in new["quick"]  # the one given was rewritten from its results
    outside = before.split("<!-- generated:results -->")
    assert after.split("<!-- generated:results -->")[0] == outside[0]  # worlds block untouched
    assert after.split("<!-- /generated:results -->")[1] == before.split(
        "<!-- /generated:results -->"
    )[1]


@pytest.mark.parametrize(
    ("where", "why"),
    [("outside/quick", "must be a directory of"), ("paper/results/bogus", "must be named"),
     ("paper/results/quick-v9", "must be named"), ("paper/results/paper-v2", "holds no results"),
     ("paper/quick", "must be a directory of")],
)  # fmt: skip
def test_make_paper_refuses_a_directory_it_cannot_place_before_writing(
    paper_copy, capsys, where, why
):
    target = paper_copy.parent / where
    if not target.exists():
        target.mkdir(parents=True)
        if why != "holds no results":  # a real results directory, in the wrong place
            for f in (paper_copy / "results" / "quick").iterdir():
                shutil.copy(f, target / f.name)
    before = _files(paper_copy.parent)
    with pytest.raises(SystemExit) as exc:  # with a good directory first: nothing written
        make_paper.main(["--results", str(paper_copy / "results" / "quick"), str(target)])
    assert exc.value.code == 2
    assert why in _usage_error(capsys, "make_paper.py")
    assert _files(paper_copy.parent) == before


@pytest.mark.parametrize(
    ("bad", "named"),
    [(["--count", "0"], "--count"), (["--count", "-1"], "--count"), (["--count", "x"], "--count"),
     (["--first", "500"], "--first"), (["--first", "-1"], "--first"),
     (["--first", "119", "--count", "2"], "--count")],
)  # fmt: skip
def test_verify_units_counts_are_argparse_values(capsys, monkeypatch, bad, named):
    monkeypatch.setattr(verify_units, "run_unit", _no_run)  # --count -1 once recomputed 119
    n_mi = len([u for u in rt.build_units(rt.make_config("paper")) if u["kind"] != "learn"])
    assert n_mi == 120  # what the bounds above are about
    with pytest.raises(SystemExit) as exc:
        verify_units.main(bad)
    assert exc.value.code == 2
    assert named in _usage_error(capsys, "verify_units.py")


# --------------------------------------------------------------------------------------------
# Honest progress: warm up before the bar (issue 22, item 8)
# --------------------------------------------------------------------------------------------
def test_run_study_warms_up_before_the_progress_bar_starts(tmp_path, monkeypatch):
    import infocontrol._parallel

    order = []

    class FakeBar:
        def __init__(self, *args, **kwargs):
            order.append("bar")

        def update(self, n=1):
            order.append("update")

        def close(self):
            pass

    monkeypatch.setattr(infocontrol._parallel, "tqdm", FakeBar)

    def fn(unit):
        order.append("unit")
        return xr.Dataset({"y": ("x", [unit["x"] ** 2])}, coords={"x": [unit["x"]]})

    units = study.grid("square", {"x": [1, 2]})
    kw = dict(executor="serial", progress=True, warm_up=lambda: order.append("warm_up"))
    assert study.run_study(fn, units, tmp_path, **kw).computed == 2
    assert order == ["warm_up", "bar", "unit", "update", "unit", "update"]
    order.clear()
    assert study.run_study(fn, units, tmp_path, **kw).reused == 2
    assert "warm_up" not in order  # nothing to compute: nothing to compile


@pytest.mark.parametrize("script", ["reproduce_table1", "validation_study"])
def test_both_study_scripts_pass_a_warm_up_of_every_kind_of_unit(
    tmp_path, monkeypatch, script
):
    module = rt if script == "reproduce_table1" else vs
    given = {}

    class Stop(Exception):
        pass

    def capture(fn, units, out, **kwargs):
        given.update(kwargs, units=units)
        raise Stop

    monkeypatch.setattr(study, "run_study", capture)
    with pytest.raises(Stop):
        if module is rt:
            rt.run(rt.make_config("smoke", out=str(tmp_path / "out"), progress=False))
        else:
            vs.run("smoke", vs.Settings(out=str(tmp_path / "out"), progress=False,
                                        domains=("gridworld",)))  # fmt: skip
    ran = []
    real = module.run_unit
    monkeypatch.setattr(module, "run_unit", lambda unit: ran.append(unit) or real(unit))
    given["warm_up"]()  # the real kernels, on tiny units
    assert {u["kind"] for u in ran} == {u["kind"] for u in given["units"]}
    reps = {str(u.get("representation")) for u in given["units"] if u["kind"] == "learn"}
    assert {str(u.get("representation")) for u in ran if u["kind"] == "learn"} == reps
    assert not (tmp_path / "out").exists()  # the warm-up stores nothing
