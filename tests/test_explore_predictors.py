"""The EXPLORATORY analysis of issue 24 item 5: paper/explore_predictors.py (its units) and
paper/make_explore.py (its table, paper/EXPLORATORY.md)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "paper"))
import explore_predictors as ep  # noqa: E402
import make_explore  # noqa: E402

from infocontrol.results import UnitStore  # noqa: E402

SMOKE_DOMAINS = ["gridworld", "mountain_car"]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("explore")
    argv = ["--scale", "smoke", "--out", str(out), "--domains", *SMOKE_DOMAINS, "--no-progress"]
    assert ep.main(argv) == 0
    return out


def test_smoke_run_stores_every_unit_with_sound_values(smoke):
    units = ep.build_units(ep.SCALES["smoke"], SMOKE_DOMAINS)
    assert len(units) == 2 * 3 * 2  # domains x first 3 sets x 2 runs
    store = UnitStore(smoke / "units")
    assert all(store.check(u) == "ok" for u in units)
    for u in units:
        v = store.load(u)["predictor_value"].sel(predictor=list(ep.PREDICTORS)).values.ravel()
        value = dict(zip(ep.PREDICTORS, v, strict=True))
        assert all(math.isfinite(x) for x in v), (u["key"], value)
        k = ep.vs.make_env(u).action_space.n
        for h in (1, 4):  # M_n <= n log |A|
            assert 0 <= value[f"M_{h}"] <= h * math.log(k) + 1e-9, (u["key"], value)
        assert 0 <= value["success_rate"] <= 1
        # Both domains pay -1 per step, so a return lies in [-max_episode_steps, 0].
        assert -u["env_kwargs"]["max_episode_steps"] <= value["random_return"] <= 0
        assert value["imitation"] >= 0
        assert 0 <= value["policy_complexity"] <= math.log(k) + 1e-9


def test_smoke_run_resumes_and_is_the_same_in_a_process_pool(smoke, tmp_path):
    again = ep.run("smoke", out=smoke, domains=tuple(SMOKE_DOMAINS), progress=False)
    assert (again.computed, again.reused) == (0, 12)
    pooled = ep.run("smoke", out=tmp_path, jobs=2, domains=("gridworld",), progress=False)
    assert pooled.computed == 6
    store = UnitStore(smoke / "units")
    for u, ds in zip(ep.build_units(ep.SCALES["smoke"], ["gridworld"]), pooled.results,
                     strict=True):  # fmt: skip
        serial = store.load(u)["predictor_value"].values
        np.testing.assert_array_equal(ds["predictor_value"].values, serial)


def test_make_explore_tabulates_a_partial_run_labelled_exploratory(smoke):
    doc = smoke / "EXPLORATORY.md"
    assert make_explore.main(["--results", str(smoke), "--out", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# EXPLORATORY")
    block = make_explore.generated_block(doc)
    assert "**Partial:** acrobot, mediated not finished" in block
    assert block.count("**Exploratory:") == 2  # both captions
    for label in make_explore.LABELS.values():
        assert f"| {label} |" in block
    for key in ("gridworld/4", "gridworld/8", "mountain_car/standard", "mountain_car/half"):
        assert f"| {key} |" in block
    # Writing again replaces the block and keeps the text around it.
    doc.write_text(text.replace("not evidence by itself", "not evidence (edited)"))
    make_explore.write("new block\n", doc)
    assert "not evidence (edited)" in doc.read_text()
    assert make_explore.generated_block(doc) == "new block\n"


def test_the_script_rejects_bad_settings_before_any_unit(tmp_path, capsys):
    for argv in (["--scale", "smoke", "--out", str(tmp_path), "--jobs", "0"],
                 ["--scale", "smoke"], ["--scale", "nope"]):  # fmt: skip
        with pytest.raises(SystemExit) as exc:
            ep.main(argv)
        assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--jobs" in err and "--out" in err and "--scale" in err
    assert not (tmp_path / "units").exists()


def test_make_explore_uses_the_library_bootstrap():
    # Its tests are in tests/test_study_statistics.py; paper/study2/design.py calls it by
    # this name.
    from infocontrol.study import hierarchical_spearman

    assert make_explore.hierarchical_spearman is hierarchical_spearman


def test_committed_exploratory_text_is_what_make_explore_generates():
    doc = ROOT / "paper" / "EXPLORATORY.md"
    assert doc.read_text().startswith("# EXPLORATORY")
    assert make_explore.generated_block(doc) == make_explore.render(ep.OUT)
