"""Contrived but cheap to close (issue 23): a file named ``units/quarantine``, a FIFO at a unit's
path, a unit linked to /dev/zero or grown to gigabytes. The store checks a file's type and size
before it reads a byte, and moves a non-directory ``quarantine`` aside (never deleting it).

Each damaged store is run in a subprocess with a timeout and an address-space limit: before
these checks the FIFO hung the run and /dev/zero read until MemoryError, and a test must fail,
not hang or exhaust the machine's memory."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

from infocontrol import study
from infocontrol.exceptions import StoreWarning
from infocontrol.results import UnitStore

ROOT = Path(__file__).resolve().parents[1]

UNITS = study.grid("toy", {"run": range(3)}, seed=1)


def square(unit):
    return xr.Dataset({"y": ("run", [float(unit["run"]) ** 2])}, coords={"run": [unit["run"]]})


# Run in the subprocess: the study of square() over UNITS, after its store was damaged.
RUNNER = """
import json, resource, sys, warnings
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # /dev/zero: MemoryError, not swap
sys.path.insert(0, sys.argv[2])
from test_store_contrived import UNITS, square
from infocontrol import study
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    run = study.run_study(square, UNITS, sys.argv[1], executor="serial", progress=False)
print(json.dumps({
    "computed": run.computed, "reused": run.reused, "complete": run.complete,
    "y": [float(ds["y"].values[0]) for ds in run.results],
    "quarantined": [reason for _, reason in run.quarantined],
    "warnings": [str(w.message) for w in caught],
}))
"""


def _run_damaged(out: Path) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", RUNNER, str(out), str(ROOT / "tests")],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _stored(tmp_path) -> tuple[Path, UnitStore]:
    out = tmp_path / "out"
    first = study.run_study(square, UNITS, out, executor="serial", progress=False)
    assert first.computed == 3
    return out, UnitStore(out / "units")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_at_a_units_path_is_reported_and_recomputed_without_hanging(tmp_path):
    out, store = _stored(tmp_path)
    path = store.path(UNITS[1])
    path.unlink()
    os.mkfifo(path)  # opening it for reading waits for a writer that never comes
    res = _run_damaged(out)
    assert (res["computed"], res["reused"], res["complete"]) == (1, 2, True)
    assert res["y"] == [0.0, 1.0, 4.0]
    assert res["quarantined"] == ["not a regular file (a FIFO)"]
    assert path.is_file() and store.check(UNITS[1]) == "ok"  # the unit is stored again


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_unit_linked_to_dev_zero_is_never_read(tmp_path):
    out, store = _stored(tmp_path)
    path = store.path(UNITS[0])
    path.unlink()
    path.symlink_to("/dev/zero")  # an endless file: reading it all is a MemoryError
    res = _run_damaged(out)
    assert (res["computed"], res["reused"]) == (1, 2)
    assert res["quarantined"] == ["not a regular file (a character device)"]
    moved = list((out / "units" / "quarantine").glob("*.nc"))
    assert [os.readlink(p) for p in moved] == ["/dev/zero"]  # moved aside as it was


def test_a_unit_grown_to_gigabytes_is_refused_by_its_size_before_reading(tmp_path):
    out, store = _stored(tmp_path)
    path = store.path(UNITS[2])
    with open(path, "r+b") as fh:
        fh.truncate(8 << 30)  # sparse: 8 GB that cost no disk, more than the address limit
    res = _run_damaged(out)
    assert (res["computed"], res["reused"], res["y"]) == (1, 2, [0.0, 1.0, 4.0])
    assert res["quarantined"] == ["digest mismatch (the file was changed or damaged)"]


def test_a_file_named_quarantine_is_moved_aside_not_an_error(tmp_path):
    out, store = _stored(tmp_path)
    (store.directory / "quarantine").write_text("my notes")
    victim = store.path(UNITS[1])
    victim.write_bytes(victim.read_bytes()[:100])  # damaged: to be quarantined
    with pytest.warns(StoreWarning, match="1 stored unit"):
        run = study.run_study(square, UNITS, out, executor="serial", progress=False)
    assert (run.computed, run.reused, run.complete) == (1, 2, True)
    assert (store.directory / "quarantine").is_dir()
    assert len(list((store.directory / "quarantine").glob("*.nc"))) == 1
    (aside,) = store.directory.glob("quarantine.not-a-directory-*")
    assert aside.read_text() == "my notes"  # never deleted


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_or_a_directory_as_sidecar_or_unit_is_checked_in_process(tmp_path):
    # The same checks, called directly: none of these opens blocks or reads a byte.
    out, store = _stored(tmp_path)
    side = store.digest_path(UNITS[0])
    side.unlink()
    os.mkfifo(side)
    assert store.check(UNITS[0]) == "unreadable digest file"
    path = store.path(UNITS[1])
    path.unlink()
    path.mkdir()
    assert store.check(UNITS[1]) == "not a regular file (a directory)"
    assert store.check(UNITS[2]) == "ok"
