"""The executor machinery and the resumable unit store."""

import concurrent.futures as cf
import functools
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr

from infocontrol._parallel import map_units, resolve_executor, run_units
from infocontrol.results import UnitStore, config_key, to_json


def _square_plus(offset, unit):
    return unit * unit + offset


def test_map_units_same_results_serial_and_in_a_process_pool():
    offset = 7
    closure = lambda u: _square_plus(offset, u)  # noqa: E731 - a lambda is the point
    units = list(range(12))
    serial = dict(map_units(closure, units, executor="serial", progress=False))
    with cf.ProcessPoolExecutor(2) as pool:
        pooled = dict(map_units(closure, units, executor=pool, progress=False))
    partial = dict(
        map_units(functools.partial(_square_plus, offset), units, n_jobs=2, progress=False)
    )
    assert serial == pooled == partial == {i: i * i + 7 for i in units}


def test_unit_errors_propagate():
    def fail_on_three(u):
        if u == 3:
            raise RuntimeError("unit three failed")
        return u

    with pytest.raises(RuntimeError, match="unit three failed"):
        list(map_units(fail_on_three, range(5), executor="serial", progress=False))
    with pytest.raises(RuntimeError, match="unit three failed"):
        list(map_units(fail_on_three, range(5), n_jobs=2, progress=False))


def test_executor_argument_is_checked():
    assert resolve_executor("serial") == (None, False)
    assert resolve_executor(None, n_jobs=1) == (None, False)
    with pytest.raises(ValueError, match="'executor'"):
        resolve_executor("threads")
    with pytest.raises(TypeError, match="get_executor"):
        resolve_executor(object())
    with pytest.raises(ValueError, match="'n_jobs'"):
        resolve_executor(None, n_jobs=0)


def test_store_round_trip_and_keys(tmp_path):
    store = UnitStore(tmp_path / "units")
    config = {"run": 1, "seed": np.random.SeedSequence(5).spawn(2)[1], "cells": np.int64(4)}
    ds = xr.Dataset({"mi": ((), 1.25), "counts": (("state",), np.arange(4))})
    ds["mi"].attrs.update(units="nats", long_name="expected MI")
    assert config not in store
    store.save(config, ds)
    assert config in store and len(store) == 1
    loaded = store.load(config)
    xr.testing.assert_identical(loaded, ds)
    assert not [p for p in os.listdir(store.directory) if p.startswith(".")]
    # Key order does not matter; any changed value does.
    assert config_key({"a": 1, "b": 2}) == config_key({"b": 2, "a": 1})
    assert config_key({"a": 1, "b": 2}) != config_key({"a": 1, "b": 3})
    assert '"spawn_key":[1]' in to_json(config)
    with pytest.raises(KeyError):
        store.load({"run": 2})
    with pytest.raises(TypeError, match="JSON-like"):
        config_key({"f": object()})


def test_stored_units_combine_and_write_without_truncating_labels(tmp_path):
    # Regression: a loaded unit kept its file's string width ("<U4") as encoding, and the
    # combined dataset of longer labels was written truncated ("disc_hook_fixpoin").
    store = UnitStore(tmp_path / "units")
    names = ["disc", "disc_hook_fixpoint"]  # the short one sorts first
    for i, name in enumerate(names):
        store.save({"i": i}, xr.Dataset({"m": (("frame",), [float(i)])}, coords={"frame": [name]}))
    combined = xr.combine_by_coords([store.load({"i": i}) for i in range(2)])
    combined.to_netcdf(tmp_path / "all.nc", engine="netcdf4")
    assert sorted(xr.load_dataset(tmp_path / "all.nc").frame.values) == sorted(names)


_KILLED_RUN = textwrap.dedent(
    """
    import os, sys, time
    import xarray as xr
    from infocontrol._parallel import run_units

    store_dir, calls_dir = sys.argv[1], sys.argv[2]

    def unit(config):
        open(os.path.join(calls_dir, str(config["i"])), "w").close()
        if config["i"] >= 3:
            time.sleep(120)  # killed here
        return xr.Dataset({"value": ((), config["i"] ** 2)})

    run_units(unit, [{"i": i, "n": 6} for i in range(6)], store=store_dir, executor="serial",
              progress=False)
    """
)


def test_rerun_after_sigkill_skips_finished_units_and_never_reuses_stale_ones(tmp_path):
    store_dir, calls_dir = tmp_path / "store", tmp_path / "calls"
    calls_dir.mkdir()
    script = tmp_path / "killed_run.py"
    script.write_text(_KILLED_RUN)
    env = dict(os.environ, PYTHONPATH=os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, str(script), str(store_dir), str(calls_dir)], env=env)
    try:
        deadline = time.monotonic() + 60
        while not (calls_dir / "3").exists():
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline, "the run did not reach unit 3"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    store = UnitStore(store_dir)
    assert len(store) == 3

    executed = []

    def unit(config):
        executed.append(config["i"])
        return xr.Dataset({"value": ((), config["i"] ** 2)})

    results = run_units(
        unit, [{"i": i, "n": 6} for i in range(6)], store=store, executor="serial", progress=False
    )
    assert executed == [3, 4, 5]
    assert [int(r["value"]) for r in results] == [i * i for i in range(6)]
    executed.clear()
    run_units(
        unit, [{"i": i, "n": 7} for i in range(6)], store=store, executor="serial", progress=False
    )
    assert executed == list(range(6))
