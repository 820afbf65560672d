"""Saves failing inside netCDF, full and read-only disks, and SIGTERM while a store is verified
(issue 23, 3-5)."""

import builtins
import errno
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import xarray as xr

from infocontrol import study
from infocontrol._longrun import RunLog
from infocontrol._parallel import RunReport, run_units
from infocontrol.results import StoreWriteError, UnitStore, atomic_write
from tests.scripts import sigterm_when

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
HDF_ERROR = "NetCDF: HDF error"  # what netCDF raises for a full disk or a file-size limit


def _unit(config):
    return xr.Dataset({"value": ((), float(config["i"]) ** 2)})


def _under(path, directory) -> bool:
    try:
        return Path(os.fsdecode(path)).resolve().is_relative_to(Path(directory).resolve())
    except (TypeError, ValueError, OSError):
        return False


def test_a_save_failing_inside_netcdf_is_a_failed_save_and_keeps_the_unit(tmp_path, monkeypatch):
    # RuntimeError is not an OSError: the unit just computed was lost, with a raw traceback.
    store = UnitStore(tmp_path / "units")
    to_netcdf = xr.Dataset.to_netcdf

    def failing(self, path=None, *args, **kwargs):
        if _under(path, store.directory) and self["value"] == 4.0:
            Path(path).write_bytes(b"")  # HDF5 leaves what it wrote so far
            raise RuntimeError(HDF_ERROR)
        return to_netcdf(self, path, *args, **kwargs)

    monkeypatch.setattr(xr.Dataset, "to_netcdf", failing)
    configs = [{"i": i} for i in range(4)]
    report = RunReport()
    with pytest.raises(StoreWriteError, match=HDF_ERROR) as err:
        run_units(_unit, configs, store=store, executor="serial", progress=False, report=report)
    assert f"kept in {report.unsaved}" in str(err.value)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", to_netcdf)
    kept = Path(report.unsaved)
    assert float(UnitStore(kept.parent).load(configs[2])["value"]) == 4.0  # nothing lost
    assert [store.check(c) for c in configs] == ["ok", "ok", "missing", "missing"]
    assert not list(store.directory.glob(".tmp-*"))  # no partial file left


# A run under a file-size limit (ulimit -f): HDF5 fails with "NetCDF: HDF error", the 4 KB
# writability probe passes, and only the limit explains it.
_LIMITED = textwrap.dedent(
    """
    import resource, sys
    from pathlib import Path
    import numpy as np
    import xarray as xr
    from infocontrol import study
    from infocontrol.results import StoreWriteError, atomic_write

    out, phase = Path(sys.argv[1]), sys.argv[2]

    def unit(u):
        n = 20_000 if phase == "unit" and u["i"] == 2 else 4  # 160 KB: over the limit
        return xr.Dataset({"value": ("x", np.full(n, float(u["i"])))})

    def finish(res):  # the final output, larger than the limit
        with atomic_write(out / "outputs.nc") as tmp:
            xr.Dataset({"big": ("x", np.zeros(20_000))}).to_netcdf(tmp)

    resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, resource.RLIM_INFINITY))
    try:
        study.run_study(unit, study.grid("sq", {"i": range(4)}), out, executor="serial",
                        progress=False, finish=finish)
    except StoreWriteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(3)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="RLIMIT_FSIZE is POSIX")
@pytest.mark.parametrize("phase", ["unit", "output"])
def test_a_file_size_limit_is_a_clean_store_write_error_and_a_failed_record(tmp_path, phase):
    script, out = tmp_path / "limited.py", tmp_path / "out"
    script.write_text(_LIMITED)
    proc = subprocess.run([sys.executable, str(script), str(out), phase], env=ENV,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 3 and "Traceback" not in proc.stderr, proc.stderr
    assert "File too large" in proc.stderr and "RLIMIT_FSIZE" in proc.stderr
    assert HDF_ERROR in proc.stderr  # what netCDF said, beside the cause
    (record,) = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "failed (StoreWriteError)" and "File too large" in record["error"]
    store = UnitStore(out / "units")
    checks = [store.check({"kind": "sq", "i": i}) for i in range(4)]
    if phase == "unit":  # saved before stay; the big one is neither stored nor half-written
        assert checks == ["ok", "ok", "missing", "missing"]
        assert record["units_stored_after"] == 2
    else:  # every unit stored, the output absent: never a 0-byte file with "finished"
        assert checks == ["ok"] * 4 and not (out / "outputs.nc").exists()
    assert not list(out.glob(".tmp-*")) and not list((out / "units").glob(".tmp-*"))


@pytest.fixture
def failing_disk(monkeypatch):
    """``fail(directory, code)``: from then on, writes under ``directory`` fail with ``code``
    (os.open and open for writing), and netCDF reports them as "NetCDF: HDF error"."""
    state = {}
    real_os_open, real_open, to_netcdf = os.open, builtins.open, xr.Dataset.to_netcdf

    def refused(path):
        return state and _under(path, state["dir"])

    def error(path):
        return OSError(state["code"], os.strerror(state["code"]), os.fsdecode(path))

    def os_open(path, flags, *args, **kwargs):
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and refused(path):
            raise error(path)
        return real_os_open(path, flags, *args, **kwargs)

    def open_(file, mode="r", *args, **kwargs):
        if isinstance(file, (str, bytes, os.PathLike)) and set(mode) & set("wax+"):
            if refused(file):
                raise error(file)
        return real_open(file, mode, *args, **kwargs)

    def netcdf(self, path=None, *args, **kwargs):
        if path is not None and refused(path):
            if state["code"] == errno.EROFS:  # netCDF's words for a read-only file system
                raise PermissionError(errno.EACCES, "Permission denied", os.fsdecode(path))
            raise RuntimeError(HDF_ERROR)
        return to_netcdf(self, path, *args, **kwargs)

    monkeypatch.setattr(os, "open", os_open)
    monkeypatch.setattr(builtins, "open", open_)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", netcdf)

    def fail(directory, code):
        state.update(dir=directory, code=code)

    return fail


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_a_full_or_read_only_disk_mid_run_names_the_cause_and_keeps_the_record(
    tmp_path, failing_disk, capsys, code
):
    # runs.jsonl is on the failing disk too: writing it replaced the clean StoreWriteError
    # with OSError [Errno 28], and the cause was reported as "Permission denied".
    out = tmp_path / "out"

    def unit(u):
        if u["i"] == 2:
            failing_disk(out, code)  # the disk fills (or turns read-only) while unit 2 runs
        return _unit(u)

    units = study.grid("sq", {"i": range(4)})
    with pytest.raises(StoreWriteError) as err:
        study.run_study(unit, units, out, executor="serial", progress=False)
    message = str(err.value)
    cause = message.split("(reported as")[0]  # the cause, then what netCDF said
    assert os.strerror(code) in cause and "Permission denied" not in cause
    assert (err.value.errno, err.value.strerror) == (code, os.strerror(code))
    kept = Path(re.search(r"kept in (\S+\.nc)", message).group(1))
    assert float(UnitStore(kept.parent).load(units[2])["value"]) == 4.0
    assert [UnitStore(out / "units").check(u) for u in units] == ["ok", "ok", "missing", "missing"]
    # The record could not go to runs.jsonl: the same line is on stderr, with the reason.
    stderr = capsys.readouterr().err
    assert f"could not be appended to {out / 'runs.jsonl'}" in stderr
    assert os.strerror(code) in stderr.split("the record:")[0]
    record = json.loads(stderr.split("the record:\n", 1)[1].splitlines()[0])
    assert record["status"] == "failed (StoreWriteError)" and os.strerror(code) in record["error"]
    assert (record["units"], record["units_stored_before"]) == (4, 0)
    assert not (out / "runs.jsonl").exists()  # never a 0-byte log


def test_an_output_that_fails_leaves_the_old_file_and_names_the_cause(tmp_path, failing_disk):
    (tmp_path / "table.nc").write_bytes(b"the previous output")
    failing_disk(tmp_path, errno.ENOSPC)
    with pytest.raises(StoreWriteError, match=os.strerror(errno.ENOSPC)) as err:
        with atomic_write(tmp_path / "table.nc") as tmp:
            xr.Dataset({"m": 1.0}).to_netcdf(tmp)
    assert f"reported as RuntimeError: {HDF_ERROR}" in str(err.value)
    assert (tmp_path / "table.nc").read_bytes() == b"the previous output"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.nc"]


def test_an_output_the_writer_left_empty_is_refused(tmp_path):
    with pytest.raises(StoreWriteError, match="0 bytes"):
        with atomic_write(tmp_path / "table.md") as tmp:
            tmp.write_text("")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="reads /proc/self/fd")
def test_a_log_line_that_does_not_fit_is_never_half_written(tmp_path, monkeypatch, capsys):
    log = tmp_path / "runs.jsonl"
    with RunLog(log, part=1):
        pass
    before = log.read_bytes()
    real_write = os.write

    def half_then_full(fd, data):  # the disk fills in the middle of the line
        if os.readlink(f"/proc/self/fd/{fd}") == str(log):
            if len(data) > 8:
                return real_write(fd, bytes(data)[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", half_then_full)
    with pytest.raises(ValueError, match="the run's own error"):
        with RunLog(log, part=2) as runlog:
            raise ValueError("the run's own error")  # not replaced by the log's OSError
    monkeypatch.setattr(os, "write", real_write)
    assert log.read_bytes() == before and runlog.written == "stderr"
    record = json.loads(capsys.readouterr().err.split("the record:\n", 1)[1])
    assert record["part"] == 2 and record["status"] == "failed (ValueError)"
    assert record["error"] == "ValueError: the run's own error"


# --------------------------------------------------------------------------------------------
# SIGTERM while the stored units are verified on resume
# --------------------------------------------------------------------------------------------
# Runs a study script as `python script.py ...` would (runpy, as __main__); the only change:
# the first check of a stored unit leaves a file, so the test knows verification has begun,
# and each check takes 5 ms more (a store of many large units, on a slow disk).
_DRIVER = textwrap.dedent(
    """
    import runpy, sys, time
    from pathlib import Path
    from infocontrol.results import UnitStore

    marker, script = Path(sys.argv[1]), sys.argv[2]
    check = UnitStore.check

    def slow_check(self, config):
        marker.touch()
        time.sleep(0.005)
        return check(self, config)

    UnitStore.check = slow_check
    sys.argv = sys.argv[2:]
    runpy.run_path(script, run_name="__main__")
    """
)

MICRO_ARGS = ["--scale", "smoke", "--jobs", "1", "--no-progress", "--scenarios", "single",
              "--representations", "fsr", "--mi-runs", "100", "--mi-transitions", "600",
              "--mi-cells", "20", "--learn-runs", "2", "--learn-steps", "200",
              "--n-checkpoints", "2", "--eval-episodes", "1"]  # fmt: skip


def _grid(script, args):
    sys.path.insert(0, str(ROOT / "examples"))
    if script == "reproduce_table1":
        import reproduce_table1 as rt

        return rt.build_units(rt.parse_args(args))
    import validation_study as vs

    scale, settings = vs.parse_args(args)
    return vs.build_units(vs.load_protocol(), vs.SCALES[scale], settings.domains)


def _sigterm_when(marker, command) -> bytes:
    """Run ``command``, send it SIGTERM once ``marker`` exists, check it exits 143 (128 + 15),
    and return its stderr."""
    return sigterm_when(marker.exists, command, ENV)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("script", ["reproduce_table1", "validation_study"])
def test_sigterm_while_stored_units_are_verified_is_recorded(tmp_path, script):
    # The process died by SIGTERM's default action (rc -15) and wrote no runs.jsonl line.
    out = tmp_path / "out"
    if script == "reproduce_table1":
        args = [*MICRO_ARGS, "--out", str(out)]
    else:
        args = ["--scale", "smoke", "--jobs", "1", "--no-progress", "--out", str(out)]
    units = _grid(script, args)
    store = UnitStore(out / "units")
    for u in units:  # a large store to resume (files that are not units take as long to check)
        store.path(u).write_bytes(b"\0" * 4096)
    assert len(units) >= 50
    (tmp_path / "driver.py").write_text(_DRIVER)
    marker = tmp_path / "verifying"
    command = [sys.executable, str(tmp_path / "driver.py"), str(marker),
               str(ROOT / "examples" / f"{script}.py"), *args]  # fmt: skip
    stderr = _sigterm_when(marker, command)
    (record,) = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "terminated (SIGTERM)" and record["units"] == len(units)
    assert record["units_stored_before"] is None  # the signal came while they were counted
    assert record["units_computed"] == 0
    assert b"terminated (SIGTERM)" in stderr


# While a Dask local cluster starts (2.5-4.5 s into --dask-local): the cluster's constructor
# leaves a file when it is entered and another if it returns.
_DASK_DRIVER = textwrap.dedent(
    """
    import runpy, sys
    from pathlib import Path
    import dask.distributed

    marker, script = Path(sys.argv[1]), sys.argv[2]

    class Cluster(dask.distributed.LocalCluster):
        def __init__(self, *args, **kwargs):
            marker.touch()
            super().__init__(*args, **kwargs)
            marker.with_name("started").touch()

    dask.distributed.LocalCluster = Cluster
    sys.argv = sys.argv[2:]
    runpy.run_path(script, run_name="__main__")
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("script", ["reproduce_table1", "validation_study"])
def test_sigterm_while_a_dask_local_cluster_starts_is_recorded(tmp_path, script):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    if script == "reproduce_table1":
        args = [*MICRO_ARGS, "--jobs", "0", "--dask-local", "1", "--out", str(out)]
    else:
        args = ["--scale", "smoke", "--no-progress", "--dask-local", "1", "--out", str(out)]
    (tmp_path / "driver.py").write_text(_DASK_DRIVER)
    marker = tmp_path / "starting"
    command = [sys.executable, str(tmp_path / "driver.py"), str(marker),
               str(ROOT / "examples" / f"{script}.py"), *args]  # fmt: skip
    _sigterm_when(marker, command)
    assert not (tmp_path / "started").exists()  # the signal came while the cluster started
    (record,) = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert record["status"] == "terminated (SIGTERM)" and record["units_computed"] == 0
    assert record["executor"] == "dask-local 1"


class _SignalsInItsDestructor:
    """Sends SIGTERM from its ``__del__``, where Python ignores a raised exception ("Exception
    ignored in ..."): a pymunk scene's destructor lost a SIGTERM that way in CI."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler runs here, inside the destructor


def _unit_dropping_a_destructor(config):
    _SignalsInItsDestructor()  # created and destroyed at once
    return _unit(config)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_sigterm_that_a_destructor_swallowed_still_stops_the_run(tmp_path):
    from infocontrol._longrun import Terminated

    store, report = UnitStore(tmp_path / "units"), RunReport()
    configs = [{"i": i, "grid": "destructor"} for i in range(5)]
    with pytest.raises(Terminated, match="destructor"):
        run_units(_unit_dropping_a_destructor, configs, store=store, executor="serial",
                  progress=False, report=report)  # fmt: skip
    # it stops after the unit in whose destructor the signal came, and that unit is kept
    assert report.computed == 1 and store.check(configs[0]) == "ok"
    assert store.check(configs[1]) != "ok"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is restored


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_swallowed_sigterm_is_raised_when_the_block_ends_at_the_latest():
    from infocontrol._longrun import Terminated, raise_on_sigterm

    with pytest.raises(Terminated, match="destructor"), raise_on_sigterm():
        _SignalsInItsDestructor()
        finished = True  # the block goes on: a destructor cannot raise
    assert finished
    with raise_on_sigterm():  # and the next block starts clean
        pass
