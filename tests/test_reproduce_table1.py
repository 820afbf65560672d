"""The reproduction of Table 1 (examples/reproduce_table1.py): outputs, resuming, executors."""

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import xarray as xr

from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "reproduce_table1.py"


def _load_script():
    return load_script("reproduce_table1", SCRIPT, reuse=False)


rt = _load_script()

from domains.mediated import FRAMES, table1, units  # noqa: E402
from infocontrol import study  # noqa: E402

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
    assert "| paper (plug-in) | 0.714 | 0.600 | 0.136 |" in table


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
        assert list(written.frame.values) == list(FRAMES), name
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
    a, b = units.run_unit(unit(small)), units.run_unit(unit(large))
    xr.testing.assert_identical(_numbers(a), _numbers(b))


def test_common_random_numbers_across_frames_independent_runs():
    cfg = rt.science(rt.make_config("smoke", mi_transitions=300))
    walk = {(f, r): units.walk_unit(cfg, f, r) for f in ("world", "disc_hook_goal") for r in (0, 1)}
    # Run r of every frame draws the same actions; different runs draw different ones.
    np.testing.assert_array_equal(walk["world", 0]["act"], walk["disc_hook_goal", 0]["act"])
    assert not np.array_equal(walk["world", 0]["act"], walk["world", 1]["act"])


def test_r_global_sums_checkpoints_after_the_start_and_sem_is_over_runs():
    rng = np.random.default_rng(0)
    ret = rng.uniform(0, 10, size=(2, 3, 2, 4, 5))  # frame, scenario, rep, run, checkpoint
    ret[..., 0] = 1e6  # step 0 must not count
    learn = xr.Dataset({"mean_return": (("frame", "scenario", "representation", "run",
                                         "checkpoint"), ret)})  # fmt: skip
    R = table1.r_global(learn)
    expected = ret[..., 1:].sum(axis=(1, 2, 4))  # (frame, run)
    np.testing.assert_allclose(R.transpose("frame", "run"), expected)
    sem = expected.std(axis=1, ddof=1) / np.sqrt(4)
    np.testing.assert_allclose(study.sem(R).transpose("frame"), sem)
    learn["mean_return"][0, 0, 0, 0, 2] = np.nan  # a missing unit must not count as 0
    assert np.isnan(table1.r_global(learn)[0, 0])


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
    assert record["status"] == "interrupted (SIGINT)" and record["units_stored_after"] == 0


MICRO_ARGS = ["--scale", "smoke", "--jobs", "1", "--no-progress", "--scenarios", "single",
              "--representations", "fsr", "--mi-runs", "2", "--mi-transitions", "600",
              "--mi-cells", "20", "--learn-runs", "2", "--learn-steps", "200",
              "--n-checkpoints", "2", "--eval-episodes", "1"]  # fmt: skip


def test_runs_log_counts_only_units_that_verify(tmp_path):
    cfg = rt.make_config("smoke", out=str(tmp_path), jobs=1, **MICRO)
    first = rt.run(cfg)
    total = first["units"]
    victim = sorted((tmp_path / "units").glob("[!.]*.nc"))[3]
    victim.write_bytes(victim.read_bytes()[:200])  # truncated: still a file, not a unit
    with pytest.warns(UserWarning, match="1 stored unit"):
        again = rt.run(cfg)
    assert (again["computed"], again["reused"]) == (1, total - 1)
    log = [json.loads(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert [(r["units_stored_before"], r["units_stored_after"]) for r in log] == [
        (0, total), (total - 1, total),
    ]  # fmt: skip
    assert [r["units_computed"] for r in log] == [total, 1]
    assert [r["units_quarantined"] for r in log] == [0, 1]


def test_a_rerun_prints_what_it_did_not_what_the_stored_units_took(tmp_path, capsys):
    args = [*MICRO_ARGS, "--out", str(tmp_path)]
    assert rt.main(args) == 0
    first = capsys.readouterr().out.strip().splitlines()[-1]
    total = len(rt.build_units(rt.parse_args(args)))
    assert f"{total} computed in this run, 0 reused" in first and "steps per core-second" in first
    assert rt.main(args) == 0
    again = capsys.readouterr().out.strip().splitlines()[-1]
    assert f"0 computed in this run, {total} reused" in again
    assert "environment steps" not in again and "per core-second" not in again


@pytest.mark.parametrize(
    "bad",
    [["--frames", "nope"], ["--frames", "world", "world"], ["--scenarios", "everything"],
     ["--tessellation", "foo"], ["--only", "table"], ["--estimates", "plugin+bogus"],
     ["--jobs", "-3"], ["--mi-runs", "0"], ["--out", "A_FILE"], ["--out", "A_FILE/sub"],
     ["--lam", "1.5"], ["--rbf-resolution", "8", "2"], ["--out", "UNWRITABLE/sub"]],
)  # fmt: skip
def test_bad_command_line_values_are_usage_errors_before_any_work(tmp_path, capsys, bad):
    (tmp_path / "A_FILE").write_text("not a directory")
    bad = [str(tmp_path / b) if b.startswith("A_FILE") else b for b in bad]
    if "UNWRITABLE/sub" in bad:  # root ignores permission bits; /proc takes no new files
        if os.geteuid() == 0:
            unwritable = Path("/proc/self")
            if not unwritable.is_dir():
                pytest.skip("no unwritable directory for root here")
        else:
            unwritable = tmp_path / "A_FILE"  # a file's "subdirectory" cannot be made either
        bad = [str(unwritable / "sub") if b == "UNWRITABLE/sub" else b for b in bad]
    out = tmp_path / "out"
    args = [*MICRO_ARGS, *(["--out", str(out)] if "--out" not in bad else []), *bad]
    with pytest.raises(SystemExit) as exc:
        rt.main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("usage:") and err[-1].startswith("reproduce_table1.py: error: ")
    assert len(err[-1]) < 300 and "Traceback" not in "\n".join(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["A_FILE"]  # nothing made


def test_jobs_means_what_help_says():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    text = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True,
                          text=True, env=env).stdout  # fmt: skip
    assert "0 means all cores, 1 runs serially" in " ".join(text.split())
    import infocontrol._parallel as par

    cfg = rt.make_config("smoke", jobs=0)
    with ExitStack() as stack:
        assert study.make_executor(stack, jobs=cfg.jobs) is None  # the default pool ...
    pool, owned = par.resolve_executor(None, n_jobs=cfg.jobs or None)
    try:
        assert owned and pool._max_workers == os.cpu_count()  # ... over all cores
    finally:
        pool.shutdown()
    proc = subprocess.run([sys.executable, str(SCRIPT), "--jobs", "-3"], capture_output=True,
                          text=True, env=env)  # fmt: skip
    assert proc.returncode == 2 and "'jobs'" in proc.stderr and "Traceback" not in proc.stderr


def _summary(r_mean, r_sem, m, zero_scenario=True):
    """A summary from synthetic units: R_global of each frame near r_mean +- r_sem (two runs)."""
    frames = list(FRAMES)
    cfg = rt.make_config("smoke", **{**MICRO, "scenarios": ("single", "mediated")})
    runs = np.array([np.asarray(r_mean) - np.asarray(r_sem), np.asarray(r_mean) + r_sem])
    # <R> per checkpoint: R_global of a run spread over 2 checkpoints of the 'single' scenario.
    ret = np.zeros((6, 2, 1, 2, 3))
    ret[:, 0, 0, :, 1:] = runs.T[:, :, None] / 2
    if not zero_scenario:
        ret[:, 1, 0, :, 1:] = 1.0
    learn = xr.Dataset(
        {"mean_return": (("frame", "scenario", "representation", "run", "checkpoint"), ret)},
        coords={"frame": frames, "scenario": ["single", "mediated"], "representation": ["fsr"]},
    )
    est = list(cfg.estimates)
    M = np.broadcast_to(np.asarray(m, dtype=float)[None, :, None], (2, 6, len(est))).copy()
    M[1] += 1e-3 * np.arange(len(est))
    mi = xr.Dataset(
        {
            "expected_mutual_information": (("run", "frame", "estimate"), M),
            "mean_samples_per_state": (("run", "frame"), np.full((2, 6), 20.0)),
            "mean_samples_per_state_action": (("run", "frame"), np.full((2, 6), 1.2)),
            "empty_cell_fraction": (("run", "frame"), np.zeros((2, 6))),
        },
        coords={"frame": frames, "estimate": est},
        attrs={"config": json.dumps(rt.science(cfg))},
    )
    return table1.summarize(mi, learn, seed=cfg.seed, n_bootstrap=0)


def test_table_shows_ties_within_one_sem_and_a_reading_made_from_the_numbers():
    r = [700.0, 695.0, 400.0, 100.0, 97.0, 50.0]
    sem = np.array([8.0, 8.0, 5.0, 5.0, 5.0, 5.0])  # two runs at r -+ sem: SEM = sem
    summary = _summary(r, sem, [1.0, 1.1, 1.2, 1.3, 1.4, 1.5])
    np.testing.assert_allclose(summary["r_global_sem"], sem)
    tied = summary["r_global_tied_rank"].values
    assert tied.tolist() == [1.5, 1.5, 3.0, 4.5, 4.5, 6.0]
    table = table1.table1_markdown(summary)
    assert table.count("| 1-2 (tie) |") == 2 and table.count("| 4-5 (tie) |") == 2
    # The correlations against the tied ranks are rank_correlation's, printed in the table.
    import infocontrol as ic

    rc = ic.rank_correlation(summary["mutual_information"].sel(estimate="plugin"), -tied,
                             n_bootstrap=0)  # fmt: skip
    assert float(summary["spearman_tied"].sel(estimate="plugin")) == pytest.approx(rc.spearman)
    assert f"| {rc.spearman:.3f} | {rc.kendall:.3f} | {rc.p_value:.3f} |" in table
    # M rises as R_global falls: the reading says so, with the numbers of the table.
    rho = float(summary["spearman"].sel(estimate="plugin"))
    assert rho == -1.0
    assert f"is strongly negatively correlated with R_global's (Spearman rho = {rho:.2f}" in table
    assert "does not separate world and centroid_fixpoint" in table  # FRAMES order
    assert "Every frame scores 0 in the mediated scenario" in table
    flipped = table1.table1_markdown(_summary(r, np.full(6, 0.1), [1.5, 1.4, 1.3, 1.2, 1.1, 1.0],
                                          zero_scenario=False))  # fmt: skip
    assert "is strongly positively correlated with R_global's (Spearman rho = 1.00" in flipped
    assert "(tie)" not in flipped and "scores 0" not in flipped


@pytest.mark.parametrize(
    ("rho", "words"),
    [(0.06, "is weakly positively correlated with"), (0.0, "is uncorrelated with"),
     (float("nan"), "is uncorrelated with"), (-0.5, "is moderately negatively correlated with"),
     (0.71, "is strongly positively correlated with")],
)  # fmt: skip
def test_the_reading_says_how_strong_a_correlation_is(rho, words):
    # A rho of 0.06 once read "M agrees with R_global's ranking".
    assert table1._direction(rho) == words


def _overlaps(a, b):
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_figures_keep_labels_legends_and_titles_clear():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.text import Text  # an annotation's own box, without its leader line

    sys.path.insert(0, str(ROOT / "examples"))
    import draw_domain

    paper = ROOT / "paper" / "results" / "paper"
    summary = xr.load_dataset(paper / "table1.nc")
    learn = xr.load_dataset(paper / "learning_curves.nc")
    figures = {
        "mi_vs_rglobal": table1.control_figure(summary),
        "learning_curves": table1.learning_figure(learn),
        "world": draw_domain.world_figure(),
        "frames": draw_domain.frames_figure(),
    }
    try:
        for name, fig in figures.items():
            fig.canvas.draw()
            r = fig.canvas.get_renderer()
            axes = [ax for ax in fig.axes if ax.get_visible()]
            titles = [ax.title.get_window_extent(r) for ax in axes]
            if fig._suptitle is not None:
                titles.append(fig._suptitle.get_window_extent(r))
            frames = [ax.get_window_extent(r) for ax in axes]
            for i, t in enumerate(titles):  # titles touch neither each other nor any panel
                assert not any(_overlaps(t, u) for u in titles[i + 1 :]), name
                assert not any(_overlaps(t, f) for f in frames), name
            for ax, frame in zip(axes, frames, strict=True):
                assert ax.get_legend() is None, f"{name}: a legend inside a panel"
                labels = [Text.get_window_extent(t, r) for t in ax.texts if t.get_text()]
                for i, box in enumerate(labels):  # point labels inside, and apart
                    assert frame.x0 <= box.x0 and box.x1 <= frame.x1, name
                    assert frame.y0 <= box.y0 and box.y1 <= frame.y1, name
                    assert not any(_overlaps(box, other) for other in labels[i + 1 :]), name
            for legend in fig.legends:  # a figure legend sits outside every panel
                box = legend.get_window_extent(r)
                assert not any(_overlaps(box, f) for f in frames), name
        ylabel = figures["learning_curves"].axes[0].get_ylabel()
        assert "<R>" in ylabel and "mean greedy return" in ylabel
    finally:
        for fig in figures.values():
            plt.close(fig)


@pytest.mark.skipif(not Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists(),
                    reason="reads /proc/PID/task/PID/children")  # fmt: skip
def test_sigterm_is_recorded_and_stops_the_workers(tmp_path):
    out = tmp_path / "out"
    # The last value of an option wins: a pool of two, learning units that run long.
    args = [*MICRO_ARGS, "--jobs", "2", "--learn-steps", "50000", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env)  # fmt: skip
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 180
    workers = []
    try:  # wait for the MI units to be stored and the pool to be busy with learning units
        while len(list((out / "units").glob("[!.]*.nc"))) < 12 or len(workers) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            workers = [int(p) for p in children.read_text().split()]
            time.sleep(0.1)
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        # exit_within bounds the exit at 30 s after main() returns, even if the pool hangs
        assert proc.wait(timeout=60) == 143
    finally:
        proc.kill()
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{p}").exists() for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in workers if Path(f"/proc/{p}").exists()], "workers left running"
    (record,) = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "terminated (SIGTERM)"
    assert record["units_stored_after"] >= 12 and record["units_computed"] >= 12
    assert b"run the same command to resume" in proc.stderr.read()


def test_world_v2_units_are_keyed_apart_and_v1_units_keep_their_keys():
    v1 = rt.build_units(rt.make_config("smoke"))
    v2 = rt.build_units(rt.make_config("smoke", world="v2"))
    assert all("world" not in u for u in v1)  # as the committed units were keyed
    assert all(u["world"] == "v2" for u in v2) and len(v1) == len(v2)
    from infocontrol.results import config_key

    assert {config_key(u) for u in v1}.isdisjoint(config_key(u) for u in v2)
    assert units.make_env(v2[0], "world", "mediated").world == "v2"
    assert units.make_env(v1[0], "world", "mediated").world == "v1"
    with pytest.raises(ValueError, match="world"):
        rt.make_config("smoke", world="v3")


def test_verify_units_checks_a_results_directory_of_another_world(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "paper"))
    import verify_units

    from infocontrol.results import UnitStore

    results = tmp_path / "smoke-v2"  # named like make_paper's directories: world v2, smoke scale
    grid = rt.build_units(rt.results_config(results))
    assert all(u["world"] == "v2" for u in grid) and len(grid) == len(
        rt.build_units(rt.make_config("smoke", world="v2"))
    )
    first_mi, first_learn = grid[0], next(u for u in grid if u["kind"] == "learn")
    store = UnitStore(results / "units")
    for unit in (first_mi, first_learn):
        store.save(unit, units.run_unit(unit))
    for kind in ("mi", "learn"):
        assert verify_units.main(["--results", str(results), "--kind", kind, "--count", "1"]) == 0
        assert "1 of 1 units identical" in capsys.readouterr().out
    # The same units read as world v1 (a directory named "smoke") are not there.
    (tmp_path / "smoke").symlink_to(results)
    assert verify_units.main(["--results", str(tmp_path / "smoke"), "--count", "1"]) == 1
    assert "not stored" in capsys.readouterr().out


def test_verify_units_points_to_knn_when_only_the_knn_mi_units_are_stored(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "paper"))
    import verify_units

    from infocontrol.results import UnitStore

    results = tmp_path / "smoke-v2"
    cfg = rt.results_config(results)
    with_knn = rt.build_units(dataclasses.replace(cfg, estimates=(*cfg.estimates, "knn")))
    store = UnitStore(results / "units")
    store.save(with_knn[0], xr.Dataset({"value": ((), 1.0)}))  # its content is not read here
    assert verify_units.main(["--results", str(results), "--count", "1"]) == 1
    assert "stored with the kNN estimate: add --knn" in capsys.readouterr().out
