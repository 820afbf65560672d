"""Several processes on one store and one study directory, with real processes (issue 23, 1-2)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
import xarray as xr

from infocontrol.results import UnitStore, clean_temporary, output_lock

ROOT = Path(__file__).resolve().parents[1]
TRIALS = 20
N_UNITS = 24
ENV = dict(os.environ, PYTHONPATH=str(ROOT))

# Both processes run the same trials in step: each waits at a barrier (one file per process)
# so that every trial has the two runs on one directory at the same moment.
_COMMON = textwrap.dedent(
    """
    import json, os, sys, time, warnings
    from pathlib import Path
    import xarray as xr
    from infocontrol import study
    from infocontrol.results import atomic_write

    root, me, trials, N_UNITS = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])

    def unit(u):
        return xr.Dataset({"value": ((), float(u["i"]) ** 2)})

    def barrier(out):
        out.mkdir(parents=True, exist_ok=True)
        (out / f"ready-{me}").touch()
        deadline = time.monotonic() + 60
        while len(list(out.glob("ready-*"))) < 2:
            assert time.monotonic() < deadline, "the other process did not come"
            time.sleep(0.002)

    units = study.grid("square", {"i": range(N_UNITS)})
    warnings.simplefilter("error")  # a unit caught mid-save by the other run would warn
    """
)

_WRITERS = _COMMON + textwrap.dedent(
    """
    for trial in range(trials):
        out = root / f"trial-{trial}"
        barrier(out)
        res = study.run_study(unit, units, out, executor="serial", progress=False)
        assert res.complete, trial
        assert [float(r["value"]) for r in res.results] == [i * i for i in range(N_UNITS)]
    """
)


def _run_pair(script_text, root, trials=TRIALS, timeout=300):
    script = root / "script.py"
    script.write_text(script_text)
    procs = [
        subprocess.Popen(
            [sys.executable, str(script), str(root), name, str(trials), str(N_UNITS)],
            env=ENV,
            stderr=subprocess.PIPE,
        )  # fmt: skip
        for name in ("a", "b")
    ]
    errors = [proc.communicate(timeout=timeout)[1].decode() for proc in procs]
    for proc, err in zip(procs, errors, strict=True):
        assert proc.returncode == 0, err


def _log(out):
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


def test_two_processes_writing_one_grid_into_one_store_complete_and_verify(tmp_path):
    # Each run once deleted every .tmp-* file of the store when it started, including the one
    # the other run was saving: that run stopped with StoreWriteError (FileNotFoundError).
    _run_pair(_WRITERS, tmp_path)
    for trial in range(TRIALS):
        out = tmp_path / f"trial-{trial}"
        store = UnitStore(out / "units")
        configs = [{"kind": "square", "i": i} for i in range(N_UNITS)]
        assert [store.check(c) for c in configs] == ["ok"] * N_UNITS, trial
        assert [float(store.load(c)["value"]) for c in configs] == [i * i for i in range(N_UNITS)]
        assert not list((out / "units").glob(".tmp-*")), trial  # each removed its own
        assert [r["status"] for r in _log(out)] == ["finished", "finished"], trial


_FINISHERS = _COMMON + textwrap.dedent(
    """
    def finish(res):
        out = res_out[0]
        # Exclusive creation: it fails if the other process is inside finish at this moment.
        fd = os.open(out / "inside", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        try:
            ds = xr.concat(res.results, dim="i").assign_attrs(writer=me)
            with atomic_write(out / "outputs.nc") as tmp:
                ds.to_netcdf(tmp)
            time.sleep(0.02)  # widen the window in which the other would enter
        finally:
            os.close(fd)
            os.unlink(out / "inside")
        return me

    res_out = [None]
    for trial in range(trials):
        out = root / f"trial-{trial}"
        res_out[0] = out
        if me == "a":  # a complete store first (the other waits at the barrier)
            study.run_study(unit, units, out, executor="serial", progress=False)
        barrier(out)
        res = study.run_study(unit, units, out, executor="serial", progress=False,
                              finish=finish)
        assert res.complete and res.computed == 0 and res.outputs == me, trial
    """
)


def test_two_runs_finishing_on_one_out_take_turns_and_log_truthfully(tmp_path):
    # A complete store, both runs rerun it: the final outputs are written one run at a time,
    # each file whole (atomic rename); both runs' lines say finished because both are.
    _run_pair(_FINISHERS, tmp_path)
    for trial in range(TRIALS):
        out = tmp_path / f"trial-{trial}"
        ds = xr.load_dataset(out / "outputs.nc")
        assert ds.attrs["writer"] in ("a", "b") and ds["value"].size == N_UNITS
        log = _log(out)  # the run that completed the store, then the two finishing runs
        assert [r["status"] for r in log] == ["finished"] * 3, trial
        assert [r["units_computed"] for r in log] == [N_UNITS, 0, 0], trial
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(".tmp-")) == []


_HOLDER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from infocontrol.results import output_lock

    with output_lock(sys.argv[1]):
        (Path(sys.argv[1]) / "held").touch()
        time.sleep(300)
    """
)


def test_a_killed_holder_of_the_output_lock_does_not_block_the_next_run(tmp_path):
    script = tmp_path / "holder.py"
    script.write_text(_HOLDER)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], env=ENV)
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "held").exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.02)
        taken = threading.Event()

        def take():
            with output_lock(tmp_path):
                taken.set()

        waiter = threading.Thread(target=take, daemon=True)
        waiter.start()
        assert not taken.wait(0.5)  # held by the live process: the next run waits
        proc.send_signal(signal.SIGKILL)  # no clean-up runs: the kernel releases the flock
        proc.wait(timeout=30)
        assert taken.wait(30), "a dead process still holds the output lock"
    finally:
        proc.kill()
        proc.wait()


def test_clean_temporary_removes_only_files_whose_writer_is_gone(tmp_path):
    from infocontrol.results import _host, _temporary_name

    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    try:
        mine = tmp_path / _temporary_name(".nc")
        name = mine.name.split("-", 2)[2]  # token-host.nc
        files = {
            "live": tmp_path / f".tmp-{live.pid}-{name}",
            "dead": tmp_path / f".tmp-{dead.pid}-{name}",
            "mine": mine,
            "other_host_new": tmp_path / f".tmp-{live.pid}-0123456789ab-not_{_host()}.nc",
            "legacy_new": tmp_path / ".tmp-0123456789abcdef0123456789abcdef.nc",
        }
        for path in files.values():
            path.write_bytes(b"x")
        assert clean_temporary(tmp_path) == 1
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            p.name for k, p in files.items() if k != "dead"
        )
        old = time.time() - 2 * 24 * 3600  # older than any save takes: nobody writes it now
        for key in ("other_host_new", "legacy_new"):
            os.utime(files[key], (old, old))
        assert clean_temporary(tmp_path) == 2
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
            files[k].name for k in ("live", "mine")
        )
    finally:
        live.kill()
        live.wait()


@pytest.mark.parametrize("trial", range(2))
def test_a_check_during_another_process_s_save_of_that_unit_never_quarantines_it(tmp_path, trial):
    # The reader retries under the lock the writer renames under: it sees a matching pair.
    script = tmp_path / "saver.py"
    script.write_text(textwrap.dedent(
        """
        import sys
        import xarray as xr
        from infocontrol.results import UnitStore

        store = UnitStore(sys.argv[1])
        for k in range(60):  # the same unit again and again, with other bytes each time
            store.save({"unit": 1}, xr.Dataset({"v": ((), 1.0)}, attrs={"k": k}))
        """
    ))  # fmt: skip
    store = UnitStore(tmp_path / "units")
    store.save({"unit": 1}, xr.Dataset({"v": ((), 1.0)}, attrs={"k": -1}))
    proc = subprocess.Popen([sys.executable, str(script), str(store.directory)], env=ENV,
                            stderr=subprocess.PIPE)  # fmt: skip
    seen = set()
    while proc.poll() is None:
        seen.add(store.check({"unit": 1}))
        time.sleep(0.001)  # leave the saver the core it needs
    assert proc.wait() == 0, proc.stderr.read().decode()
    assert seen <= {"ok"} and store.check({"unit": 1}) == "ok"


MICRO_ARGS = ["--scale", "smoke", "--jobs", "1", "--no-progress", "--scenarios", "single",
              "--representations", "fsr", "--mi-runs", "2", "--mi-transitions", "600",
              "--mi-cells", "20", "--learn-runs", "2", "--learn-steps", "200",
              "--n-checkpoints", "2", "--eval-episodes", "1"]  # fmt: skip


def test_two_reproductions_finishing_on_one_out_both_write_whole_outputs(tmp_path):
    # Seen in 3 of ~47 trials: PermissionError on mutual_information.nc, a file left that
    # netCDF could not open, and the other run's line saying "finished" for both.
    script = ROOT / "examples" / "reproduce_table1.py"
    command = [sys.executable, str(script), *MICRO_ARGS, "--out", str(tmp_path)]
    first = subprocess.run(command, env=ENV, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    for trial in range(1):  # the store is complete: both runs only assemble and write
        procs = [subprocess.Popen(command, env=ENV, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE) for _ in range(2)]  # fmt: skip
        for proc in procs:
            assert proc.wait(timeout=600) == 0, proc.stderr.read().decode()
        for name in ("mutual_information.nc", "learning_curves.nc", "table1.nc"):
            xr.load_dataset(tmp_path / name)  # each whole
        assert not list(tmp_path.glob(".tmp-*")), trial
    log = _log(tmp_path)
    assert [r["status"] for r in log] == ["finished"] * 3
    assert [r["units_computed"] for r in log[1:]] == [0] * 2
