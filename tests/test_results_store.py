"""The unit store under damage, and long runs under signals and failing disks (issue 10, 1-4)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import infocontrol.results
from infocontrol._parallel import RunReport, StoreWarning, run_units
from infocontrol.results import DamagedUnitError, StoreWriteError, UnitStore

ROOT = Path(__file__).resolve().parents[1]


def _unit(config):
    return xr.Dataset({"value": ((), float(config["i"]) ** 2), "frame": ("f", ["world"])})


def _configs(n=4):
    return [{"i": i, "grid": "damage"} for i in range(n)]


def _flip_bit(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))


def _replace_with_other_unit(path, store):
    other = {"i": 99, "grid": "damage"}
    store.save(other, _unit(other))
    os.replace(store.path(other), path)
    os.replace(store.digest_path(other), f"{path}.sha256")


DAMAGE = {
    "truncated": lambda p, s: p.write_bytes(p.read_bytes()[:500]),
    "zero_length": lambda p, s: p.write_bytes(b""),
    "random_bytes": lambda p, s: p.write_bytes(np.random.default_rng(0).bytes(p.stat().st_size)),
    "flipped_bit": lambda p, s: _flip_bit(p),
    "no_digest": lambda p, s: os.unlink(f"{p}.sha256"),
    "another_config": _replace_with_other_unit,
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_damaged_unit_is_quarantined_reported_once_and_recomputed(tmp_path, damage, monkeypatch):
    store = UnitStore(tmp_path / "units")
    configs = _configs()
    run_units(_unit, configs, store=store, executor="serial", progress=False)
    victim = store.path(configs[2])
    original = victim.read_bytes()
    DAMAGE[damage](victim, store)
    assert store.check(configs[2]) not in ("ok", "missing")
    assert [store.check(c) for c in configs[:2] + configs[3:]] == ["ok"] * 3

    # netCDF/HDF5 must never see unverified bytes (a flipped bit once made it spin forever).
    parsed = []
    real_parse = infocontrol.results._parse
    monkeypatch.setattr(
        infocontrol.results,
        "_parse",
        lambda data, path: parsed.append(data) or real_parse(data, path),
    )
    with pytest.raises(DamagedUnitError):
        store.load(configs[2])
    assert parsed == []

    calls = []

    def unit(config):
        calls.append(config["i"])
        return _unit(config)

    report = RunReport()
    with pytest.warns(StoreWarning) as warned:
        results = run_units(unit, configs, store=store, executor="serial", progress=False,
                            report=report)  # fmt: skip
    assert len(warned) == 1 and "\n" not in str(warned[0].message)
    assert "quarantine" in str(warned[0].message)
    assert calls == [2] and (report.reused, report.computed) == (3, 1)
    assert [float(r["value"]) for r in results] == [0.0, 1.0, 4.0, 9.0]
    # Moved aside, never deleted; the recomputed unit verifies.
    (moved,) = (tmp_path / "units" / "quarantine").glob("*.nc")
    assert report.quarantined[0][0] == str(moved)
    if damage not in ("no_digest", "another_config"):
        assert moved.read_bytes() != original
    assert store.check(configs[2]) == "ok"
    assert len(store) == 4


def test_a_unit_without_digest_is_legacy_until_stamped(tmp_path):
    store = UnitStore(tmp_path)
    config = {"i": 1}
    store.save(config, _unit(config))
    os.unlink(store.digest_path(config))
    assert store.check(config) == infocontrol.results.LEGACY
    assert store.stamp_legacy() == [store.path(config)]
    assert store.check(config) == "ok" and float(store.load(config)["value"]) == 1.0
    assert store.stamp_legacy() == []


def test_the_committed_paper_units_all_carry_verifying_digests():
    sys.path.insert(0, str(ROOT / "examples"))
    import reproduce_table1 as rt

    store = UnitStore(ROOT / "paper" / "results" / "paper" / "units")
    units = rt.build_units(rt.make_config("paper"))
    assert len(units) == 840
    assert [store.check(u) for u in units] == ["ok"] * 840


def _unwritable_directory(tmp_path):
    if os.geteuid() != 0:
        path = tmp_path / "read_only"
        path.mkdir()
        path.chmod(0o500)
        return path
    if not Path("/proc/self").is_dir():  # root ignores permissions; /proc refuses new files
        pytest.skip("no unwritable directory for root on this system")
    return Path("/proc/self")


def test_an_unwritable_store_is_refused_before_any_unit_runs(tmp_path):
    calls = []
    store = _unwritable_directory(tmp_path)
    with pytest.raises(StoreWriteError, match=r"The 'store' directory .* is not writable"):
        run_units(lambda c: calls.append(c) or _unit(c), _configs(), store=store,
                  executor="serial", progress=False)  # fmt: skip
    assert calls == []
    (tmp_path / "a_file").write_text("")
    with pytest.raises(StoreWriteError, match="names a file"):
        UnitStore(tmp_path / "a_file")
    # Checked without creating anything: the nearest existing folder is probed.
    assert infocontrol.results.unwritable_reason(tmp_path / "new" / "store") == ""
    assert "not writable" in infocontrol.results.unwritable_reason(store / "sub")
    assert "is a file" in infocontrol.results.unwritable_reason(tmp_path / "a_file" / "sub")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"] + (
        ["read_only"] if store.parent == tmp_path else []
    )


def test_a_failed_save_mid_run_stops_and_keeps_the_computed_unit(tmp_path, monkeypatch):
    store = UnitStore(tmp_path / "units")
    real_save, saves = UnitStore.save, []

    def save(self, config, ds):
        if self.directory == store.directory and len(saves) == 2:
            raise OSError(28, "No space left on device")
        saves.append(config)
        real_save(self, config, ds)

    monkeypatch.setattr(UnitStore, "save", save)
    configs = _configs()
    report = RunReport()
    with pytest.raises(StoreWriteError, match="No space left on device") as err:
        run_units(_unit, configs, store=store, executor="serial", progress=False, report=report)
    assert "kept in" in str(err.value) and "'store' directory" in str(err.value)
    kept = Path(report.unsaved)
    assert str(kept) in str(err.value)
    monkeypatch.setattr(UnitStore, "save", real_save)
    assert float(UnitStore(kept.parent).load(configs[2])["value"]) == 4.0  # nothing lost
    assert [store.check(c) for c in configs] == ["ok", "ok", "missing", "missing"]


# A parent that runs two slow units in its own process pool, each worker writing its pid.
_PARENT = textwrap.dedent(
    """
    import os, signal, sys, time
    import xarray as xr
    from infocontrol._longrun import RunLog
    from infocontrol._parallel import run_units

    # A process started in the background of a non-interactive shell (as CI may start the
    # suite) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler;
    # restore the handler an interactive run has, which is the case this test is about.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    pids = sys.argv[1]

    def unit(config):
        open(os.path.join(pids, str(os.getpid())), "w").close()
        time.sleep(120)
        return xr.Dataset({"value": ((), config["i"])})

    # Four units on two workers: two run, two wait (and are cancelled) when the signal comes.
    with RunLog(os.path.join(pids, "..", "runs.jsonl"), units=4):
        run_units(unit, [{"i": i} for i in range(4)], store=os.path.join(pids, "..", "units"),
                  n_jobs=2, progress=False)
    """
)


def _alive(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            return "\nState:\tZ" not in fh.read()  # a zombie has exited
    except FileNotFoundError:
        return False


def _start_parent(tmp_path):
    pids = tmp_path / "pids"
    pids.mkdir()
    script = tmp_path / "parent.py"
    script.write_text(_PARENT)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, str(script), str(pids)], env=env,
                            stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + 90
    while len(list(pids.iterdir())) < 2:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "the workers did not start"
        time.sleep(0.05)
    return proc, [int(p.name) for p in pids.iterdir()]


def _wait_gone(pids, seconds):
    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_signals_stop_the_workers_and_all_but_sigkill_are_recorded(tmp_path, sig):
    proc, workers = _start_parent(tmp_path)
    try:
        proc.send_signal(sig)  # to the parent only, as `kill PID` does
        proc.wait(timeout=30)
        assert _wait_gone(workers, 5) == [], "workers outlived their parent"
        # No stray traceback of the pool's manager thread about the cancelled units (Python
        # < 3.12 raises InvalidStateError there if they are cancelled before it fails them).
        stderr = proc.stderr.read().decode()
        assert "InvalidStateError" not in stderr and "Exception in thread" not in stderr, stderr
    finally:
        proc.kill()
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    log = tmp_path / "runs.jsonl"
    if sig == signal.SIGKILL:
        assert not log.exists()
        return
    (record,) = [json.loads(line) for line in log.read_text().splitlines()]
    expected = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (SIGINT)"
    assert record["status"] == expected and record["units"] == 4


_WRITER = textwrap.dedent(
    """
    import sys, warnings
    import xarray as xr
    from infocontrol._parallel import run_units

    def unit(config):
        return xr.Dataset({"value": ((), float(config["i"]) ** 2)})

    warnings.simplefilter("ignore")  # a unit caught mid-save by the other run is recomputed
    results = run_units(unit, [{"i": i} for i in range(40)], store=sys.argv[1],
                        executor="serial", progress=False)
    assert [float(r["value"]) for r in results] == [float(i * i) for i in range(40)]
    """
)


def test_two_runs_into_one_store_at_once_leave_every_unit_verified(tmp_path):
    script = tmp_path / "writer.py"
    script.write_text(_WRITER)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    procs = [subprocess.Popen([sys.executable, str(script), str(tmp_path / "units")], env=env,
                              stderr=subprocess.PIPE) for _ in range(2)]  # fmt: skip
    for proc in procs:
        assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()
    store = UnitStore(tmp_path / "units")
    assert [store.check({"i": i}) for i in range(40)] == ["ok"] * 40
    assert [float(store.load({"i": i})["value"]) for i in range(40)] == [i * i for i in range(40)]
    assert not list((tmp_path / "units").glob(".tmp-*"))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_save_waits_for_the_unit_to_be_in_place(tmp_path, monkeypatch, sig):
    # Raised inside to_netcdf, the interrupt once left xarray's netCDF lock held and the
    # process hung in to_netcdf's own clean-up (seen in CI); now it waits for the save.
    from infocontrol._longrun import Terminated, raise_on_sigterm

    store, config = UnitStore(tmp_path), {"i": 3, "grid": "signal"}
    to_netcdf = xr.Dataset.to_netcdf

    def interrupted_write(self, *args, **kwargs):
        os.kill(os.getpid(), sig)
        time.sleep(0.05)  # the handler would run here, inside the write
        return to_netcdf(self, *args, **kwargs)

    monkeypatch.setattr(xr.Dataset, "to_netcdf", interrupted_write)
    expected = Terminated if sig == signal.SIGTERM else KeyboardInterrupt
    with raise_on_sigterm(), pytest.raises(expected):
        store.save(config, _unit(config))
    assert store.check(config) == "ok" and float(store.load(config)["value"]) == 9.0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [store.path(config).name, store.digest_path(config).name]
    )  # no temporary file left behind


def test_deferred_signals_restore_the_handlers_and_deliver_each_signal_once():
    from infocontrol._longrun import deferred_signals

    calls = []
    previous = signal.signal(signal.SIGUSR1, lambda s, f: None)  # not deferred: untouched
    handler = signal.signal(signal.SIGTERM, lambda s, f: calls.append(s))
    try:
        with deferred_signals():
            with deferred_signals():  # nested: held until the outer block ends
                os.kill(os.getpid(), signal.SIGTERM)
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
            assert calls == []
        assert calls == [signal.SIGTERM]  # two held deliveries of one signal count once
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGUSR1, previous)


def test_exit_within_ends_a_process_whose_exit_would_hang():
    # A non-daemon thread blocked forever stands for a pool's manager thread left waiting:
    # without the guard the interpreter would join it at exit and never return.
    script = textwrap.dedent(
        """
        import sys, threading
        from infocontrol._longrun import exit_within

        threading.Thread(target=threading.Event().wait).start()
        print("recorded", flush=False)
        exit_within(0.5, 143)
        sys.exit(143)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, env=env, timeout=60)
    assert done.returncode == 143 and done.stdout == b"recorded\n"  # flushed before os._exit
    assert b"exit forced after 0.5 s" in done.stderr
