"""The reproduction of Table 1 (examples/reproduce_table1.py): outputs, resuming, executors."""

import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "reproduce_table1.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("reproduce_table1", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce_table1"] = module
    spec.loader.exec_module(module)
    return module


rt = _load_script()

# A grid small enough to run several times in the suite: six frames (the ranking needs them),
# one scenario, one representation.
MICRO = dict(
    scenarios=("single",),
    representations=("fsr",),
    mi_runs=2,
    mi_transitions=600,
    mi_cells=20,
    learn_runs=2,
    learn_steps=200,
    n_checkpoints=2,
    eval_episodes=1,
    progress=False,
)


def _numbers(ds: xr.Dataset) -> xr.Dataset:
    """Everything but the wall-clock timings, which legitimately differ between runs."""
    return ds.drop_vars([v for v in ds.data_vars if v == "seconds"])


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    cfg = rt.make_config("smoke", out=str(out), jobs=1, progress=False)
    return cfg, rt.run(cfg, command="pytest smoke")


def test_smoke_scale_end_to_end_structure(smoke):
    cfg, res = smoke
    out = Path(cfg.out)
    for name in (
        "mutual_information.nc",
        "learning_curves.nc",
        "table1.nc",
        "table1.md",
        "learning_curves.png",
        "mi_vs_rglobal.png",
    ):
        assert (out / name).stat().st_size > 0, name
    mi = xr.open_dataset(out / "mutual_information.nc").load()
    learn = xr.open_dataset(out / "learning_curves.nc").load()
    assert dict(mi["expected_mutual_information"].sizes) == {
        "frame": 6,
        "run": cfg.mi_runs,
        "estimate": len(cfg.estimates),
    }
    assert dict(learn["mean_return"].sizes) == {
        "frame": 6,
        "scenario": 3,
        "representation": 2,
        "run": cfg.learn_runs,
        "checkpoint": cfg.n_checkpoints + 1,
    }
    assert learn["step"].values.tolist() == [0, 500, 1000]
    assert json.loads(mi.attrs["config"])["mi_cells"] == cfg.mi_cells
    xr.testing.assert_identical(_numbers(mi), _numbers(res["mi"]))


def test_smoke_scale_numbers_are_consistent(smoke):
    cfg, res = smoke
    mi, learn, summary = res["mi"], res["learning"], res["summary"]
    M = mi["expected_mutual_information"]
    # Plug-in MI of 17 actions lies in [0, ln 17]; the shuffle correction only subtracts.
    plugin = M.sel(estimate="plugin")
    assert float(plugin.min()) >= 0 and float(plugin.max()) <= np.log(17)
    assert bool((M.sel(estimate="plugin+shuffle") <= plugin + 1e-12).all())
    # The only reward is +10 on success, so <R> is 10 x the success rate.
    np.testing.assert_allclose(learn["mean_return"], 10 * learn["success_rate"])
    # R_global is the sum the table says, and ranks and correlations follow from it.
    R = (
        learn["mean_return"]
        .isel(checkpoint=slice(1, None))
        .sum(("scenario", "representation", "checkpoint"))
    )
    np.testing.assert_allclose(summary["r_global"], R.mean("run"))
    assert float(summary["r_global"].max()) <= 10 * 3 * 2 * cfg.n_checkpoints
    m = summary["mutual_information"].sel(estimate="plugin").values
    rho = scipy.stats.spearmanr(m, summary["r_global"].values).statistic
    np.testing.assert_allclose(summary["spearman"].sel(estimate="plugin").item(), rho)
    # The markdown table carries the same numbers, one row per frame, and the paper's rho.
    table = res["table"]
    for f in cfg.frames:
        i = list(summary.frame.values).index(f)
        assert f"{summary.r_global.values[i]:.2f} ± " in table
        assert re.search(rf"\| {f} \(2[a-f]\) \|", table)
    assert "| paper (plug-in) | 0.714 | 0.600 |" in table


def test_changed_config_never_reuses_stale_units(tmp_path):
    cfg = rt.make_config("smoke", out=str(tmp_path), jobs=1, **MICRO)
    first = rt.run(cfg)
    assert first["reused"] == 0
    again = rt.run(cfg)
    assert again["reused"] == again["units"]
    xr.testing.assert_identical(_numbers(again["learning"]), _numbers(first["learning"]))
    changed = rt.make_config("smoke", out=str(tmp_path), jobs=1, **{**MICRO, "lam": 0.5})
    res = rt.run(changed)
    n_mi = changed.mi_runs * len(changed.frames)
    assert res["reused"] == n_mi  # MI units do not depend on lambda; learning units do
    assert len(list((tmp_path / "units").glob("[!.]*.nc"))) == n_mi + 2 * (res["units"] - n_mi)


def test_resume_after_sigkill_equals_uninterrupted_run(tmp_path):
    args = [
        "--scale",
        "smoke",
        "--jobs",
        "1",
        "--no-progress",
        "--scenarios",
        "single",
        "--representations",
        "fsr",
        "--mi-transitions",
        "600",
        "--mi-cells",
        "20",
        "--learn-steps",
        "400",
        "--eval-episodes",
        "2",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPT), *args, "--out", str(killed)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    units = killed / "units"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(units.glob("[!.]*.nc"))) < 5:
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = len(list(units.glob("[!.]*.nc")))
    assert n_before >= 5, "the run should have stored some units before it was killed"
    total = len(rt.build_units(rt.parse_args([*args, "--out", str(killed)])))
    assert n_before < total, "killed too late to test resuming"

    resumed = rt.run(rt.parse_args([*args, "--out", str(killed)]))
    assert resumed["reused"] == n_before
    clean = rt.run(rt.parse_args([*args, "--out", str(tmp_path / "clean")]))
    xr.testing.assert_identical(_numbers(resumed["mi"]), _numbers(clean["mi"]))
    xr.testing.assert_identical(_numbers(resumed["learning"]), _numbers(clean["learning"]))
    # The written files too: a resumed run assembles loaded units, which once carried a
    # string width that truncated frame names on writing.
    for name in ("mutual_information.nc", "learning_curves.nc", "table1.nc"):
        written = xr.load_dataset(killed / name)
        assert list(written.frame.values) == list(rt.FRAMES), name
        xr.testing.assert_identical(
            _numbers(written), _numbers(xr.load_dataset(tmp_path / "clean" / name))
        )


def test_serial_process_pool_and_dask_give_identical_results(tmp_path):
    serial = rt.run(rt.make_config("smoke", out=str(tmp_path / "serial"), jobs=1, **MICRO))
    pool = rt.run(rt.make_config("smoke", out=str(tmp_path / "pool"), jobs=2, **MICRO))
    for key in ("mi", "learning"):
        xr.testing.assert_identical(_numbers(pool[key]), _numbers(serial[key]))
    pytest.importorskip("dask.distributed")
    dask = rt.run(rt.make_config("smoke", out=str(tmp_path / "dask"), dask_local=2, **MICRO))
    for key in ("mi", "learning"):
        xr.testing.assert_identical(_numbers(dask[key]), _numbers(serial[key]))


def test_a_units_config_and_result_do_not_depend_on_the_grid():
    small = rt.make_config("smoke", mi_runs=2, frames=("world", "disc_hook_goal"),
                           mi_transitions=500, mi_cells=10)  # fmt: skip
    large = rt.make_config("smoke", mi_runs=5, mi_transitions=500, mi_cells=10)

    def unit(cfg):
        return next(u for u in rt.build_units(cfg) if u["kind"] == "mi"
                    and u["frame"] == "disc_hook_goal" and u["run"] == 1)  # fmt: skip

    assert unit(small) == unit(large)  # the same key: a finished unit is reused
    a, b = rt.run_unit(unit(small)), rt.run_unit(unit(large))
    xr.testing.assert_identical(_numbers(a), _numbers(b))


def test_common_random_numbers_across_frames_independent_runs():
    cfg = rt.science(rt.make_config("smoke", mi_transitions=300))
    walk = {(f, r): rt.walk_unit(cfg, f, r) for f in ("world", "disc_hook_goal") for r in (0, 1)}
    # Run r of every frame draws the same actions; different runs draw different ones.
    np.testing.assert_array_equal(walk["world", 0]["act"], walk["disc_hook_goal", 0]["act"])
    assert not np.array_equal(walk["world", 0]["act"], walk["world", 1]["act"])


def test_r_global_sums_checkpoints_after_the_start_and_sem_is_over_runs():
    rng = np.random.default_rng(0)
    ret = rng.uniform(0, 10, size=(2, 3, 2, 4, 5))  # frame, scenario, rep, run, checkpoint
    ret[..., 0] = 1e6  # step 0 must not count
    learn = xr.Dataset({"mean_return": (("frame", "scenario", "representation", "run",
                                         "checkpoint"), ret)})  # fmt: skip
    R = rt.r_global(learn)
    expected = ret[..., 1:].sum(axis=(1, 2, 4))  # (frame, run)
    np.testing.assert_allclose(R.transpose("frame", "run"), expected)
    sem = expected.std(axis=1, ddof=1) / np.sqrt(4)
    np.testing.assert_allclose(rt._sem(R).transpose("frame"), sem)
    learn["mean_return"][0, 0, 0, 0, 2] = np.nan  # a missing unit must not count as 0
    assert np.isnan(rt.r_global(learn)[0, 0])


def test_every_config_field_is_in_a_unit_key_or_describes_the_grid():
    grid_fields = {"frames", "scenarios", "representations", "mi_runs", "learn_runs"}
    keyed = set(rt.MI_KEYS) | set(rt.LEARN_KEYS)
    assert set(rt.science(rt.make_config("smoke"))) == keyed | grid_fields


@pytest.mark.parametrize(
    "bad",
    [dict(frames=("nope",)), dict(scenarios=()), dict(representations=("rbf", "rbf")),
     dict(tessellation="foo"), dict(step_size="x"), dict(estimates=("plugin+bogus",)),
     dict(mi_scenario="both"), dict(only="table")],
)  # fmt: skip
def test_bad_config_values_are_rejected_naming_the_option(bad):
    with pytest.raises(ValueError, match=f"'{next(iter(bad))}'"):
        rt.make_config("smoke", **bad)


def test_bad_command_line_is_rejected():
    with pytest.raises(SystemExit):
        rt.parse_args(["--scale", "huge"])
    with pytest.raises(TypeError):
        rt.make_config("smoke", no_such_field=1)


def test_only_runs_one_kind_and_the_rest_completes_it(tmp_path):
    part = rt.run(rt.make_config("smoke", out=str(tmp_path), jobs=1, only="mi", **MICRO))
    n_mi = MICRO["mi_runs"] * 6
    assert part["partial"] and part["missing"] == part["units"] - n_mi
    assert len(list((tmp_path / "units").glob("[!.]*.nc"))) == n_mi
    full = rt.run(rt.make_config("smoke", out=str(tmp_path), jobs=1, **MICRO))
    assert not full["partial"] and full["reused"] == n_mi
    # Each invocation appended its own record: what it found, what it left, how long it took.
    log = [json.loads(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert [(r["only"], r["status"]) for r in log] == [("mi", "finished"), ("", "finished")]
    assert [(r["units_stored_before"], r["units_stored_after"]) for r in log] == [
        (0, n_mi),
        (n_mi, part["units"]),
    ]
    assert all(r["wall_seconds"] > 0 and r["executor"] == "serial" for r in log)


def test_an_interrupted_invocation_still_records_its_wall_time(tmp_path, monkeypatch):
    import infocontrol._parallel

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(infocontrol._parallel, "run_units", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rt.run(rt.make_config("smoke", out=str(tmp_path), jobs=1, **MICRO))
    (record,) = [json.loads(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "interrupted" and record["units_stored_after"] == 0
