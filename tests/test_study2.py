"""The second, confirmatory study (issue 25): its pre-registration, its generated action sets
and its runner (paper/study2/, paper/run_study2.py)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "paper"))
sys.path.insert(0, str(ROOT / "paper" / "study2"))
import design  # noqa: E402
import run_study2 as rs  # noqa: E402

from infocontrol.results import UnitStore  # noqa: E402

# The smoke scale's walks are tiny by design: the estimators' warnings about them are expected.
pytestmark = pytest.mark.filterwarnings("ignore::infocontrol.exceptions.UndersampledWarning")

PREREG = ("paper/study2/protocol.json", "paper/study2/preregistration.md")
RESULTS = "paper/results/study2"


def _git(*args) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()  # fmt: skip


@pytest.fixture(scope="module")
def history():
    try:
        shallow = _git("rev-parse", "--is-shallow-repository")
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"no git history here ({exc})")
    if shallow == "true":
        pytest.skip("a shallow clone: the pre-registration's commit may not be in it")
    return True


def test_the_committed_protocol_is_what_the_design_draws():
    # The generated sets, the primaries and the predicted signs, recomputed from their seeds
    # and from the first study's committed data.
    assert design.PROTOCOL.read_text() == design.render(design.build_protocol())


def test_the_preregistration_is_unchanged_since_its_commit_and_precedes_every_result(history):
    first = _git("log", "--diff-filter=A", "--format=%H", "--", PREREG[0]).splitlines()
    assert len(first) == 1, first
    prereg = first[0]
    # both files were added in that commit and neither changed since (in history or on disk)
    for path in PREREG:
        assert _git("log", "--diff-filter=A", "--format=%H", "--", path) == prereg, path
        assert _git("log", "--format=%H", f"{prereg}..HEAD", "--", path) == "", path
        assert _git("diff", prereg, "--", path) == "", path
    for commit in _git("log", "--format=%H", "--", RESULTS).splitlines():
        ancestor = subprocess.run(["git", "merge-base", "--is-ancestor", prereg, commit],
                                  cwd=ROOT).returncode  # fmt: skip
        assert ancestor == 0 and commit != prereg, f"{commit} holds results before {prereg}"


def test_the_generated_sets_follow_their_rules():
    protocol = json.loads(design.PROTOCOL.read_text())
    sets = {d: protocol["domains"][d]["action_sets"] for d in design.DOMAINS}
    assert sum(len(s) for s in sets.values()) >= 100 and min(map(len, sets.values())) >= 12
    frames = sets["mediated"]
    assert len(frames) >= 30
    assert sum(len(f) == 2 for f in frames.values()) == design.N_FRAMES[2]
    assert all(len(set(f)) == len(f) for f in frames.values())
    for d, (key, standard) in design.STANDARD.items():
        for spec in sets[d].values():
            values = np.array(spec[key])
            assert 2 <= values.size <= 7 and set(spec) <= {key, "noise"}
            big = np.abs(values[values != 0]) / standard
            assert np.all((big >= 0.25 * 0.9999) & (big <= 4 * 1.0001)), (d, spec)
    sizes = [len(s["moves"]) for s in sets["gridworld"].values()]
    assert sorted(set(sizes)) == list(design.GRID_STRATA)
    assert all(sizes.count(k) == design.GRID_PER_STRATUM for k in design.GRID_STRATA)
    pool = {tuple(m) for m in design.GRID_POOL}
    for spec in sets["gridworld"].values():
        moves = [tuple(m) for m in spec["moves"]]
        assert len(set(moves)) == len(moves) and set(moves) <= pool


def test_the_primary_rule_keeps_one_member_of_a_family_and_needs_an_interval_off_zero():
    def res(pooled):  # a fake exploratory analysis: one domain, the replicates as given
        names = list(pooled)
        per = {("d", n): (float(np.mean(r)), None, np.asarray(r, float), 3)
               for n, r in pooled.items()}  # fmt: skip
        return {"names": names, "per": per, "domains": ["d"]}

    up, wide, down = (
        np.linspace(0.2, 0.6, 101),
        np.linspace(-0.2, 0.6, 101),
        -np.linspace(0.1, 0.5, 101),
    )
    assert design.choose_primaries(res({"M_1": up, "M_4": up + 0.1}), ["d"]) == ["M_4"]
    assert design.choose_primaries(res({"M_4": wide}), ["d"]) == []
    # imitation agrees with learning when negative
    assert design.choose_primaries(res({"imitation": down, "M_4": up}), ["d"]) == [
        "M_4",
        "imitation",
    ]
    assert design.choose_primaries(res({"imitation": -down}), ["d"]) == []


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("study2")
    argv = ["--scale", "smoke", "--out", str(out), "--domains", "gridworld", "cartpole",
            "--no-progress"]  # fmt: skip
    assert rs.main(argv) == 0
    return out


def test_a_smoke_run_stores_every_kind_of_unit_with_sound_values(smoke):
    protocol = rs.load_protocol()
    units = rs.build_units(protocol, rs.SCALES["smoke"], ("gridworld", "cartpole"))
    kinds = [u["kind"] for u in units]
    # 2 domains x 3 sets x (2 predictor runs x 2 kinds + 2 learners x 2 runs)
    assert len(units) == 2 * 3 * (2 * 2 + 2 * 2) and set(kinds) == {"mi", "explore", "learn"}
    store = UnitStore(smoke / "units")
    assert all(store.check(u) == "ok" for u in units)
    pred, learn = rs.assemble(units, [store.load(u) for u in units])
    assert pred.sizes["predictor"] == 14 and pred.sizes["run"] == 2
    assert np.isfinite(pred["predictor_value"].sel(predictor="M_4").values).all()
    assert list(learn["learner"].values) == ["A", "B"]
    assert np.isfinite(learn["mean_return"].values).all()


def test_learning_runs_of_the_two_learners_are_seeded_apart_and_reproducibly(smoke):
    protocol = rs.load_protocol()
    units = [u for u in rs.build_units(protocol, rs.SCALES["smoke"], ("cartpole",))
             if u["kind"] == "learn" and u["run"] == 0 and u["action_set"] == "t00"]  # fmt: skip
    assert {u["learner_name"] for u in units} == {"tiles_lambda", "tiles_one_step"}
    again = rs.run_unit(units[0])
    stored = UnitStore(smoke / "units").load(units[0])
    np.testing.assert_array_equal(again["mean_return"].values, stored["mean_return"].values)


@pytest.mark.parametrize("argv, message", [
    (["--scale", "smoke", "--out", "/tmp/x", "--jobs", "0"], "--jobs"),
    (["--scale", "quick"], "--out"),
    (["--scale", "huge", "--out", "/tmp/x"], "--scale"),
    (["--scale", "smoke", "--out", "/tmp/x", "--domains", "pong"], "--domains"),
])  # fmt: skip
def test_bad_command_lines_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        rs.main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# The analysis (paper/make_study2.py)
# --------------------------------------------------------------------------------------------
import make_study2 as ms  # noqa: E402


def test_learning_is_the_mean_of_the_two_learners_z_scores():
    a, b = np.array([1.0, 2.0, 3.0]), np.array([10.0, 10.0, 10.0])  # b constant: adds 0
    z = (a - a.mean()) / a.std()
    np.testing.assert_allclose(ms.combined(a, b), z / 2)
    both = ms.combined(np.stack([a, a]), np.stack([a, 2 * a]))  # rows are replicates
    np.testing.assert_allclose(both, np.stack([z, z]))


def test_partial_spearman_removes_a_shared_covariate():
    rng = np.random.default_rng(0)
    c = rng.standard_normal(40)
    x, y = c + 0.01 * rng.standard_normal(40), c + 0.01 * rng.standard_normal(40)
    assert stats_spearman(x, y) > 0.9
    assert abs(ms._partial(x, y, [c])) < 0.5  # what is left is noise
    # without a covariate it is Spearman's rho
    assert ms._partial(x, y, []) == pytest.approx(stats_spearman(x, y))


def stats_spearman(x, y):
    from scipy import stats

    return float(stats.spearmanr(x, y).statistic)


@pytest.fixture(scope="module")
def smoke_all(smoke, tmp_path_factory):
    # the two-domain smoke run, resumed into all five (its units are reused)
    import shutil

    out = tmp_path_factory.mktemp("study2_all") / "out"
    shutil.copytree(smoke, out)
    assert rs.main(["--scale", "smoke", "--out", str(out), "--no-progress"]) == 0
    return out


def test_the_analysis_of_a_complete_smoke_run_has_every_table(smoke_all):
    text, ds = ms.render(smoke_all, figures=False)
    for heading in ("**Confirmatory hypotheses**", "**The ceiling", "**Secondary",
                    "**Partial Spearman", "**Generalisation", "**Per action set**"):  # fmt: skip
        assert heading in text, heading
    assert text.count("| H1a |") == text.count("| H1b |") == text.count("| H2 |") == 1
    assert "Partial:" not in text
    assert set(ds["domain"].values) == set(rs.ORDER)
    # the per-domain numbers in the dataset are the table's
    rho = ds["spearman"].sel(domain="cartpole", predictor="M_4").item()
    row = next(line for line in text.splitlines() if line.startswith("| M_4 (σ 0.1) |"))
    cell = row.split("|")[1 + 1 + rs.ORDER.index("cartpole")]
    assert cell.strip().startswith("undefined") if np.isnan(rho) else f"{rho:+.2f}" in cell


def test_the_stated_core_hours_count_every_unit_once(smoke_all):
    # a learning unit's `seconds` is broadcast along its curve by the assembly; summing the
    # assembled array counted it once per checkpoint (the first full render said 114 h, not 6)
    units = rs.build_units(rs.load_protocol(), rs.SCALES["smoke"])
    store = UnitStore(smoke_all / "units")
    per_unit = sum(float(store.load(u)["seconds"].sum()) for u in units)  # 1 value each
    pred, learn, missing, _, _ = ms.load(smoke_all)
    assert not missing and learn.sizes["checkpoint"] > 1
    assert ms.core_seconds(pred, learn) == pytest.approx(per_unit, rel=1e-9)
    # as the full run's assembly has it: one value repeated along each unit's curve
    spread = learn.assign(seconds=learn["seconds"].broadcast_like(learn["mean_return"]))
    assert "checkpoint" in spread["seconds"].dims
    assert ms.core_seconds(pred, spread) == pytest.approx(per_unit, rel=1e-9)


def test_the_analysis_is_reproducible_and_waits_for_every_domain(smoke, smoke_all):
    assert ms.render(smoke_all, figures=False)[0] == ms.render(smoke_all, figures=False)[0]
    partial, _ = ms.render(smoke, figures=False)  # gridworld and cartpole only
    assert "**Partial:** mountain_car, acrobot, mediated not finished" in partial
    assert "**Confirmatory hypotheses**" not in partial


def test_the_generated_block_is_what_make_study2_computes_from_the_committed_units():
    results = rs.OUT
    if not (results / "runs.jsonl").exists():
        assert ms.generated_block(ms.DOC).strip() == "", "a block without committed units"
        return
    text, _ = ms.render(results, figures=False)
    assert ms.generated_block(ms.DOC) == text


def test_the_prose_quotes_the_committed_analysis():
    """The figures quoted in STUDY2.md's status, the README's summary and the user guide's page
    are those of the committed analysis.nc (written by make_study2.py)."""
    import xarray as xr

    path = ROOT / RESULTS / "analysis.nc"
    if not path.exists() or "hypothesis" not in xr.load_dataset(path).coords:
        pytest.skip("the study is not complete")
    a = xr.load_dataset(path)

    def f(x):
        return f"{x:+.2f}".replace("-", "−")

    def claim(h):
        v = a.sel(hypothesis=h)
        low, high = (f(v[k].item()) for k in ("hypothesis_ci_low", "hypothesis_ci_high"))
        return f(v.hypothesis_value.item()), f"[{low}, {high}]"

    status = (ROOT / "paper" / "STUDY2.md").read_text().split("## Question")[0]
    readme = (ROOT / "README.md").read_text().split("**What the studies found.**")[1]
    guide = (ROOT / "docs" / "guide" / "second_study.md").read_text().split("## What it found")[1]
    for text in (status, readme, guide):
        for h in ("H1a", "H1b"):
            value, interval = claim(h)
            assert f"{value} {interval}" in text.replace("\n", " "), h
        assert claim("H2")[0] in text
    paper_readme = (ROOT / "paper" / "README.md").read_text().replace("\n  ", " ")
    assert "{} {}".format(*claim("H2")) in paper_readme  # the Table 1 write-up's H2 bullet
    verdicts = dict(zip(a.hypothesis.values, a.hypothesis_p_holm.values < 0.05, strict=True))
    assert verdicts == {"H1a": True, "H1b": True, "H2": False}
    assert "H1a and H1b are supported, H2 is not" in status
    m4 = a.spearman.sel(predictor="M_4")
    assert f(m4.sel(domain="mediated").item()) in guide
    agree = a.learner_agreement
    assert f(agree.sel(domain="mediated").item()) in guide


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigterm_keeps_the_finished_units_records_the_stop_and_the_rerun_resumes(tmp_path):
    import os

    from tests.scripts import sigterm_when

    out = tmp_path / "out"
    command = [sys.executable, str(ROOT / "paper" / "run_study2.py"), "--scale", "smoke",
               "--out", str(out), "--domains", "mediated", "--no-progress"]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    stderr = sigterm_when(lambda: bool(list((out / "units").glob("*.sha256"))), command, env)
    assert b"terminated (SIGTERM)" in stderr
    (record,) = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "terminated (SIGTERM)" and record["units_stored_after"] >= 1
    done = rs.run("smoke", out=out, domains=("mediated",), progress=False)
    assert done.missing == 0 and done.reused >= record["units_stored_after"]
