"""A resumable on-disk store of finished units of work, one netCDF file per unit.

A unit (one run of one action set, one cell of a grid) is stored under a key that hashes its
full configuration as canonical JSON. A rerun after an interruption (even SIGKILL) finds the
finished units and skips them; a changed configuration hashes to a new key, so a stale result
is never reused. Every file is written to a temporary name and moved into place with
``os.replace`` (atomic on POSIX and Windows), so a killed writer leaves no half-written unit.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from pathlib import Path

import numpy as np
import xarray as xr

__all__ = ["UnitStore", "config_key", "to_json"]

_SUFFIX = ".nc"
_TMP_PREFIX = ".tmp-"
_CONFIG_ATTR = "unit_config"


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.random.SeedSequence):
        return {"entropy": str(value.entropy), "spawn_key": [int(k) for k in value.spawn_key]}
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise TypeError(
        f"A unit configuration must be JSON-like (dict, list, str, number, bool, None, "
        f"SeedSequence, ndarray); got {type(value).__name__}: {value!r}."
    )


def to_json(config) -> str:
    """Canonical JSON of a configuration (sorted keys, no spaces): equal configs, equal text."""
    return json.dumps(_jsonable(config), sort_keys=True, separators=(",", ":"))


def config_key(config) -> str:
    """SHA-256 (hex, 32 characters) of the canonical JSON of ``config``."""
    return hashlib.sha256(to_json(config).encode()).hexdigest()[:32]


class UnitStore:
    """Directory of finished units, each an ``xarray.Dataset`` saved as ``<key>.nc``.

    Parameters
    ----------
    directory : str or path-like
        Created if missing. Several processes may write to it at once (each unit is written
        to its own temporary file and renamed atomically).

    Notes
    -----
    The key is the first 32 hex digits of the SHA-256 of the configuration's canonical JSON;
    the JSON itself is saved in the file's ``unit_config`` attribute and checked on load.
    Datasets must be netCDF-writable: attributes str/int/float only. Files are read fully into
    memory and closed, so a store never holds files open.

    Examples
    --------
    >>> import tempfile
    >>> import xarray as xr
    >>> from infocontrol.results import UnitStore
    >>> store = UnitStore(tempfile.mkdtemp())
    >>> config = {"run": 0, "n_cells": 100}
    >>> config in store
    False
    >>> store.save(config, xr.Dataset({"mi": 1.5}))
    >>> float(store.load(config)["mi"]), config in store, len(store)
    (1.5, True, 1)
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path(self, config) -> Path:
        """File that holds (or will hold) the unit of ``config``."""
        return self.directory / f"{config_key(config)}{_SUFFIX}"

    def __contains__(self, config) -> bool:
        return self.path(config).exists()

    def __len__(self) -> int:
        return sum(1 for _ in self.directory.glob(f"[!.]*{_SUFFIX}"))

    def load(self, config) -> xr.Dataset:
        """The stored dataset of ``config`` (KeyError if it is not stored)."""
        path = self.path(config)
        if not path.exists():
            raise KeyError(f"No stored unit for configuration {to_json(config)}.")
        with xr.open_dataset(path, engine="netcdf4") as ds:
            # Drop the on-disk encoding: a string coordinate would keep the width of this file
            # ("<U17") and silently truncate longer labels once units are combined and written.
            ds = ds.load().drop_encoding()
        if ds.attrs.get(_CONFIG_ATTR) != to_json(config):
            raise KeyError(f"{path} holds another configuration (hash collision or tampering).")
        del ds.attrs[_CONFIG_ATTR]
        return ds

    def save(self, config, ds: xr.Dataset) -> None:
        """Write ``ds`` for ``config`` atomically (temporary file, then ``os.replace``)."""
        path = self.path(config)
        tmp = self.directory / f"{_TMP_PREFIX}{uuid.uuid4().hex}{_SUFFIX}"
        ds = ds.copy()
        ds.attrs[_CONFIG_ATTR] = to_json(config)
        try:
            ds.to_netcdf(tmp, engine="netcdf4")
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()

    def clean_temporary(self) -> int:
        """Delete temporary files left by killed writers; return how many were removed."""
        removed = 0
        for tmp in self.directory.glob(f"{_TMP_PREFIX}*"):
            tmp.unlink(missing_ok=True)
            removed += 1
        return removed
