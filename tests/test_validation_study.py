"""The validation study (examples/validation_study.py, paper/make_study.py) and its protocol."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from infocontrol.results import UnitStore
from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
PROTOCOL = ROOT / "paper" / "study" / "protocol.json"
PREREGISTRATION_COMMIT = "9be83ff"  # the commit that fixed the protocol before any result


vs = load_script("validation_study", ROOT / "examples" / "validation_study.py")
sys.path.insert(0, str(ROOT / "paper"))
import make_study  # noqa: E402

SMOKE = vs.SCALES["smoke"]


def _numbers(ds):
    return ds.drop_vars([v for v in ds.data_vars if v == "seconds"])


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    from infocontrol.exceptions import UndersampledWarning

    out = tmp_path_factory.mktemp("study-smoke")
    # The smoke walks are short: kNN leaves out a few samples alone with their categorical values.
    with pytest.warns(UndersampledWarning, match="were left out of the estimate"):
        res = vs.run("smoke", vs.Settings(out=str(out), jobs=1, progress=False))
    return out, res


def test_the_protocol_is_the_preregistered_one():
    """Nothing in the protocol may change after the first result (the pre-registration)."""
    try:
        committed = subprocess.run(
            ["git", "show", f"{PREREGISTRATION_COMMIT}:paper/study/protocol.json"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout with history")
    assert json.loads(committed) == json.loads(PROTOCOL.read_text())


def test_the_protocol_has_49_action_sets_and_each_builds_its_environment():
    protocol = vs.load_protocol()
    units = vs.build_units(protocol, vs.SCALES["full"])
    mi = [u for u in units if u["kind"] == "mi" and u["run"] == 0]
    assert len(mi) == 49
    counts = {d: sum(u["domain"] == d for u in mi) for d in protocol["domains"]}
    assert counts == {"mediated": 22, "mountain_car": 9, "acrobot": 10, "gridworld": 8}
    for u in mi:
        env = vs.make_env(u)
        expected = 17 if u["domain"] == "mediated" else None
        if expected:
            assert env.action_space.n == expected
        env.reset(seed=0)
        env.step(0)
    # The full scale is the protocol: 10 MI runs, 10 learning runs (x2 representations).
    assert sum(u["kind"] == "mi" for u in units) == 490
    assert sum(u["kind"] == "learn" for u in units) == 10 * (22 * 2 + 9 + 10 + 8)


def test_the_papers_frames_are_the_named_frames():
    from domains.mediated import FRAMES, Frame

    spec = vs.load_protocol()["domains"]["mediated"]["action_sets"]
    for name, frame in FRAMES.items():
        assert Frame(*spec[name]) == frame


def test_full_scale_units_follow_the_protocol():
    protocol = vs.load_protocol()
    units = vs.build_units(protocol, vs.SCALES["full"])
    mc = next(u for u in units if u["domain"] == "mountain_car" and u["kind"] == "learn")
    assert mc["total_steps"] == 100_000 and mc["eval_episodes"] == 10
    assert mc["n_checkpoints"] == 20 and mc["learner"]["step_size"] == 0.0625
    med = next(u for u in units if u["domain"] == "mediated" and u["kind"] == "mi")
    assert (med["n_transitions"], med["n_cells"]) == (200_000, 10_000)
    assert med["env_kwargs"]["world"] == "v2" and med["env_kwargs"]["scenario"] == "mixed"
    grid = next(u for u in units if u["domain"] == "gridworld" and u["kind"] == "mi")
    assert (grid["n_transitions"], grid["n_cells"]) == (2000, 100)


def test_seeds_are_shared_by_the_action_sets_of_a_run_and_fixed_by_position():
    """Run r of every action set of a domain uses the same numbers (common random numbers),
    and a unit's seed does not depend on which domains are selected."""
    protocol = vs.load_protocol()
    only = vs.build_units(protocol, SMOKE, domains=("acrobot",))
    every = vs.build_units(protocol, SMOKE)
    assert all(u in every for u in only)
    assert {u["domain_index"] for u in only} == {2}


def test_distinct_actions_and_displacement():
    protocol = vs.load_protocol()
    units = {u["key"]: u for u in vs.build_units(protocol, vs.SCALES["full"]) if u["run"] == 0}
    n = {k: vs.distinct_actions(vs.make_env(u)) for k, u in units.items()}
    assert n["mountain_car/redundant"] == 3 and n["mountain_car/idle_heavy"] == 3
    assert n["acrobot/bang_bang"] == 2 and n["gridworld/8+stay"] == 9
    assert n["mediated/world"] == 17
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((50, 3))
    nxt = obs + 0.1
    ends = np.zeros(50, bool)
    tr = type("T", (), dict(observations=obs, next_observations=nxt, terminated=ends,
                            truncated=ends))  # fmt: skip
    expected = np.mean([np.linalg.norm(0.1 / obs.std(axis=0)) for _ in range(50)])
    assert vs.displacement(tr) == pytest.approx(expected)


def test_the_gridworld_learner_is_tabular():
    from infocontrol.testing import GridWorldEnv

    protocol = vs.load_protocol()
    unit = next(u for u in vs.build_units(protocol, SMOKE) if u["domain"] == "gridworld"
                and u["kind"] == "learn")  # fmt: skip
    env = GridWorldEnv(size=10, goal=(9, 9))
    rep = vs.make_representation(unit["representation"], env, None, 0)
    features = {tuple(np.flatnonzero(rep.transform(x))) for x in env.positions}
    assert len(features) == 100


def test_smoke_run_writes_every_predictor_and_learning_curve(smoke):
    out, res = smoke
    pred, learn = res["predictors"], res["learning"]
    assert pred.sizes["action_set"] == 12 and pred.sizes["run"] == 2
    assert list(pred["predictor"].values) == list(vs.PREDICTORS)
    assert np.isfinite(pred["predictor_value"]).all()
    grid = pred["domain"].values == "gridworld"
    assert np.isfinite(pred["exact_control_information"].isel(action_set=grid)).all()
    assert np.isnan(pred["exact_control_information"].isel(action_set=~grid)).all()
    np.testing.assert_allclose(
        pred["predictor_value"].sel(predictor="log_actions").isel(action_set=~grid).values[:3],
        math.log(17),
    )
    metric = vs.learning_metric(learn)
    assert np.isfinite(metric).all()
    mediated = learn["domain"].values == "mediated"
    assert set(learn["representation"].values) == {"rbf", "fsr", "tile_coding"}
    after = learn["mean_return"].isel(action_set=mediated, checkpoint=slice(1, None))
    np.testing.assert_allclose(
        metric.isel(action_set=mediated).values,
        after.sum(("checkpoint", "representation")).values,
    )
    assert (out / "predictors.nc").exists() and (out / "runs.jsonl").exists()


def test_a_second_run_reuses_every_unit(smoke):
    out, res = smoke
    again = vs.run("smoke", vs.Settings(out=str(out), jobs=1, progress=False))
    assert again["computed"] == 0 and again["reused"] == res["units"]
    xr.testing.assert_identical(_numbers(again["predictors"]), _numbers(res["predictors"]))


def test_a_process_pool_gives_the_serial_results(smoke, tmp_path):
    out, res = smoke
    pooled = vs.run("smoke", vs.Settings(out=str(tmp_path), jobs=2, progress=False,
                                         domains=("gridworld", "mountain_car")))  # fmt: skip
    assert pooled["missing"] == 0
    keys = pooled["predictors"]["action_set"].values
    xr.testing.assert_identical(
        _numbers(pooled["predictors"]),
        _numbers(res["predictors"].sel(action_set=keys)).assign_attrs(pooled["predictors"].attrs),
    )


def test_make_study_tables_are_deterministic(smoke):
    out, _ = smoke
    assert make_study.main(["--results", str(out), "--no-figures"]) == 0
    first = (out / "study.md").read_text()
    assert make_study.main(["--results", str(out)]) == 0
    assert (out / "study.md").read_text() == first
    for heading in ("H1 and H3", "H2: per domain", "Every predictor", "Per action set"):
        assert heading in first
    parts = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    hours = sum(p["wall_seconds"] for p in parts) / 3600
    assert f"Wall time: {hours:.2f} h in {len(parts)} part(s)" in first  # what the run cost
    assert (out / "study_summary.png").exists() and (out / "study_gridworld.png").exists()
    analysis = xr.load_dataset(out / "analysis.nc")
    assert set(analysis["domain"].values) == {"mediated", "mountain_car", "acrobot", "gridworld"}


def test_knn_convergence_tabulates_the_estimate_beside_the_noise_free_truth(tmp_path, capsys):
    conv = load_script("knn_convergence", ROOT / "paper" / "study" / "knn_convergence.py")
    assert conv.entropy_of_values([-1, 0, 1]) == pytest.approx(math.log(3))
    assert conv.entropy_of_values([-1, 0, 0, 0, 1]) == pytest.approx(
        -(0.6 * math.log(0.6) + 0.4 * math.log(0.2))
    )
    out = tmp_path / "conv.md"
    argv = ["--sizes", "300", "600", "--sets", "mountain_car/standard", "--out", str(out)]
    assert conv.main(argv) == 0
    row = next(line for line in out.read_text().splitlines() if line.startswith("| mountain_car"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == f"{math.log(3):.3f}" and len(cells) == 4
    assert all(0.0 < float(c) < 1.2 for c in cells[2:])  # estimates, not the truth copied
    first = out.read_text().splitlines()[1:]  # all but the line with the wall time
    assert conv.main(argv) == 0 and out.read_text().splitlines()[1:] == first  # seeded
    for bad in (["--sets", "mountain_car/noisy"], ["--sets", "gridworld/4"], ["--sizes", "5"]):
        with pytest.raises(SystemExit) as exc:
            conv.main(bad)
        assert exc.value.code != 0


def test_verify_units_recomputes_a_study_and_reports_a_unit_that_differs(smoke, tmp_path, capsys):
    import shutil

    import verify_units

    from infocontrol.results import UnitStore

    out, _ = smoke
    argv = ["--study", "--results", str(out), "--domain", "gridworld", "--kind", "all"]
    assert verify_units.main(argv) == 0
    text = capsys.readouterr().out
    assert "mi gridworld" in text and "learn gridworld" in text and "differs" not in text
    altered = tmp_path / "altered"
    shutil.copytree(out, altered)
    unit = next(u for u in vs.build_units(vs.load_protocol(), SMOKE, domains=("gridworld",))
                if u["kind"] == "mi")  # fmt: skip
    store = UnitStore(altered / "units")
    ds = store.load(unit)
    store.save(unit, ds.assign(predictor_value=ds["predictor_value"] + 1e-12))  # re-digested
    argv[2] = str(altered)
    assert verify_units.main([*argv, "--count", "1"]) == 1
    assert "differs in predictor_value" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        verify_units.main(["--study", "--domain", "atlantis"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        verify_units.main(["--domain", "gridworld"])  # --domain without --study


@pytest.mark.parametrize(
    "argv",
    [
        ["--scale", "bogus"],
        ["--jobs", "-1"],
        ["--domains", "atlantis"],
        ["--only", "both"],
        ["--out", str(PROTOCOL)],
    ],
)
def test_bad_arguments_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        vs.parse_args(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_a_walk_that_visits_fewer_states_than_cells_gets_one_cell_per_state():
    """The protocol's 100 gridworld cells ('one per state') on a walk that missed some states:
    each visited state gets a cell (the first full run failed on this)."""
    protocol = vs.load_protocol()
    unit = next(u for u in vs.build_units(protocol, vs.SCALES["full"], domains=("gridworld",))
                if u["kind"] == "mi")  # fmt: skip
    short = {**unit, "n_transitions": 60}  # too short to visit 100 states
    ds = vs.mi_unit(short)
    assert np.isfinite(ds["predictor_value"]).all()
    assert ds["mean_samples_per_state_action"] > 0


# -- the committed full-scale study -------------------------------------------------------------
COMMITTED = ROOT / "paper" / "results" / "study"


def test_committed_study_is_complete_and_its_files_are_what_the_units_assemble_to():
    """predictors.nc / learning.nc hold every action set and run of the protocol, and are
    exactly what the 1,200 stored units assemble to (a unit edited afterwards fails this)."""
    protocol = vs.load_protocol()
    units = vs.build_units(protocol, vs.SCALES["full"])
    store = UnitStore(COMMITTED / "units")
    assert [u for u in units if store.check(u) != "ok"] == []
    loaded = [store.load(u) for u in units]
    pred, learn = vs.assemble(protocol, units, loaded)

    def result(ds):  # the library version that assembled a file is a record, not a result
        assert ds.attrs.pop("infocontrol_version")
        return ds

    xr.testing.assert_identical(result(pred), result(xr.load_dataset(COMMITTED / "predictors.nc")))
    # The worker time quoted by make_study counts each unit's own seconds once.
    hours = sum(float(ds["seconds"].max()) for ds in loaded) / 3600  # one value per unit
    assert f"took {hours:.2f} h of worker time" in (COMMITTED / "study.md").read_text()
    xr.testing.assert_identical(result(learn), result(xr.load_dataset(COMMITTED / "learning.nc")))
    n_sets = sum(len(d["action_sets"]) for d in protocol["domains"].values())
    assert pred.sizes["action_set"] == n_sets == 49


def test_study_md_shows_the_tables_make_study_computes_from_the_committed_results():
    protocol, pred, learn, missing = make_study.load(COMMITTED)
    assert missing == []
    res = make_study.analyse(protocol, pred, learn)
    text = make_study.tables(protocol, pred, res, missing,
                             "python paper/make_study.py --results paper/results/study",
                             make_study.cost(COMMITTED, pred, learn))  # fmt: skip
    assert text == (COMMITTED / "study.md").read_text()
    assert text in (ROOT / "paper" / "STUDY.md").read_text()  # the generated block is current


def test_the_prose_reports_the_committed_analysis():
    """The figures quoted in the user guide's page on the study, and in STUDY.md's status, are
    those of analysis.nc."""
    a = xr.load_dataset(COMMITTED / "analysis.nc")

    def f(x):
        return f"{x:.2f}".replace("-", "−")

    pooled = a.pooled_spearman.sel(pooled_predictor="primary").item()
    p_pooled = a.pooled_p_greater.sel(pooled_predictor="primary").item()
    domains = json.loads(PROTOCOL.read_text())["domains"]
    primary = {d: spec["primary"] for d, spec in domains.items()}
    rhos = {d: a.spearman.sel(domain=d, predictor=p).item() for d, p in primary.items()}
    p_mediated = a.p_two_sided.sel(domain="mediated", predictor="knn").item()
    status = (ROOT / "paper" / "STUDY.md").read_text().split("## Question")[0]
    readme = (ROOT / "docs" / "guide" / "validation_study.md").read_text()
    for text in (status, readme):
        assert f"{f(pooled)} [" in text and f"p = {p_pooled:.2f}" in text
        assert f"{f(rhos['mediated'])}" in text and f"p = {p_mediated:.4f}" in text
    summary = (ROOT / "README.md").read_text().split("**What the studies found.**")[1]
    assert f"{f(pooled)} [" in summary and f"p = {p_pooled:.2f}" in summary
    found = readme.split("**What it found**")[1]
    for d in ("mountain_car", "acrobot", "gridworld"):
        assert f(rhos[d]) in found, d
