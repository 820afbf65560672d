"""A resumable on-disk store of finished units of work, one netCDF file per unit.

A unit (one run of one action set, one cell of a grid) is stored under a key that hashes its
full configuration as canonical JSON. A rerun after an interruption (even SIGKILL) finds the
finished units and skips them; a changed configuration hashes to a new key, so a stale result
is never reused. Every file is written to a temporary name and moved into place with
``os.replace`` (atomic on POSIX and Windows), so a killed writer leaves no half-written unit.

Each unit ``<key>.nc`` has a digest sidecar ``<key>.nc.sha256`` (JSON: the SHA-256 and size of
the netCDF file's bytes, and the unit's configuration), as an action cache keeps a digest of
each output. The bytes are read and checked against it *before* netCDF sees them: a damaged
HDF5 file can make the HDF5 library fail deep inside or spin forever, so it must never be
opened. A unit whose check fails, that cannot be opened, or that holds another configuration is
moved to ``quarantine/`` in the store (never deleted) and treated as missing.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import xarray as xr

from infocontrol._longrun import deferred_signals

__all__ = ["DamagedUnitError", "StoreWriteError", "UnitStore", "config_key", "to_json"]

_SUFFIX = ".nc"
_TMP_PREFIX = ".tmp-"
_CONFIG_ATTR = "unit_config"
_DIGEST_SUFFIX = ".sha256"  # appended to the unit's file name: <key>.nc.sha256
QUARANTINE = "quarantine"
LEGACY = "no digest (a legacy unit, written before digests)"


class DamagedUnitError(KeyError):
    """A stored unit that cannot be trusted: its digest fails, it is missing, it cannot be
    opened, or it holds another configuration. ``reason`` says which; ``path`` is the file."""

    def __init__(self, path, reason):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = Path(path), reason

    def __str__(self):
        return self.args[0]


class StoreWriteError(OSError):
    """A store that cannot be written to (read-only, full, or not a directory)."""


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

    Raises
    ------
    StoreWriteError
        ``directory`` names an existing file, or it cannot be created.

    Notes
    -----
    The key is the first 32 hex digits of the SHA-256 of the configuration's canonical JSON;
    the JSON itself is saved in the file's ``unit_config`` attribute and in the digest sidecar
    ``<key>.nc.sha256``, which also holds the SHA-256 and the size of the file's bytes.
    :meth:`load` reads the bytes, checks them against the sidecar, and only then lets netCDF
    parse them (from memory: the file is never opened by HDF5, so a damaged one cannot hang
    it). A unit without a sidecar (written before digests existed, or by a writer killed
    between its two renames) is *not trusted*: :meth:`check` reports it as a legacy unit and
    runners quarantine and recompute it; stores known to be intact (e.g. committed to git and
    unchanged) are given digests once with :meth:`stamp_legacy`.

    :meth:`save` renames the sidecar into place first and the netCDF file second, so a reader
    never sees a unit file before its digest. Two processes saving the same unit at the same
    moment (e.g. two runs of one grid) can interleave their renames and leave one's file with
    the other's digest: the check then fails, the unit is quarantined and computed again. Never
    a wrong result, at worst a repeated unit. Datasets must be netCDF-writable: attributes
    str/int/float only. Files are read fully into memory, so a store never holds files open.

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
    >>> float(store.load(config)["mi"]), config in store, len(store), store.check(config)
    (1.5, True, 1, 'ok')
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise StoreWriteError(
                f"The 'store' directory {self.directory} names a file, not a directory."
            )
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreWriteError(
                f"The 'store' directory {self.directory} cannot be created: {exc.strerror or exc}."
            ) from exc

    def path(self, config) -> Path:
        """File that holds (or will hold) the unit of ``config``."""
        return self.directory / f"{config_key(config)}{_SUFFIX}"

    def digest_path(self, config) -> Path:
        """The digest sidecar of the unit of ``config``."""
        return _digest_path(self.path(config))

    def __contains__(self, config) -> bool:
        """Whether a file for ``config`` exists (verified or not: see :meth:`check`)."""
        return self.path(config).exists()

    def __len__(self) -> int:
        """Unit files in the store, verified or not."""
        return sum(1 for _ in self.directory.glob(f"[!.]*{_SUFFIX}"))

    def check_writable(self, name: str = "store") -> None:
        """Raise :class:`StoreWriteError` naming ``name`` unless a file can be written here.

        Writes, syncs and removes one small temporary file: a read-only directory (or file
        system) and a full disk are caught before any unit is computed.
        """
        reason = unwritable_reason(self.directory)
        if reason:
            raise StoreWriteError(f"The '{name}' directory {self.directory} {reason}.")

    def _read_verified(self, config) -> tuple[str, bytes | None]:
        """('ok', bytes) if the unit's bytes match its digest, else (reason, None)."""
        path = self.path(config)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return "missing", None
        except OSError as exc:
            return f"cannot be read ({exc.strerror or exc})", None
        try:
            record = json.loads(_digest_path(path).read_text())
            digest, size, stored = record["sha256"], record["bytes"], record["config"]
        except FileNotFoundError:
            return LEGACY, None
        except (OSError, ValueError, KeyError, TypeError):
            return "unreadable digest file", None
        if stored != to_json(config):
            return "holds another configuration", None
        if len(data) != size or hashlib.sha256(data).hexdigest() != digest:
            return "digest mismatch (the file was changed or damaged)", None
        return "ok", data

    def check(self, config) -> str:
        """'ok', 'missing', or why the stored unit of ``config`` cannot be trusted.

        Reads the file's bytes and compares them with the digest sidecar; netCDF is not
        involved, so this is fast (a few ms per unit) and cannot hang.
        """
        return self._read_verified(config)[0]

    def load(self, config) -> xr.Dataset:
        """The stored dataset of ``config``, after checking its bytes against the digest.

        Raises
        ------
        KeyError
            Nothing is stored for ``config``.
        DamagedUnitError
            The unit fails its check, cannot be parsed, or holds another configuration (a
            subclass of KeyError; the file is left in place: see :meth:`quarantine`).
        """
        path = self.path(config)
        reason, data = self._read_verified(config)
        if reason == "missing":
            raise KeyError(f"No stored unit for configuration {to_json(config)}.")
        if data is None:
            raise DamagedUnitError(path, reason)
        try:
            with deferred_signals():  # an interrupt inside netCDF's locks would hang the process
                ds = _parse(data, path)
        except Exception as exc:  # verified bytes that netCDF rejects: still never trusted
            raise DamagedUnitError(path, f"cannot be opened ({type(exc).__name__})") from exc
        if ds.attrs.get(_CONFIG_ATTR) != to_json(config):
            raise DamagedUnitError(path, "holds another configuration")
        del ds.attrs[_CONFIG_ATTR]
        return ds

    def quarantine(self, config) -> Path | None:
        """Move the unit of ``config`` (and its digest) to ``quarantine/``; return its new path.

        Never deletes: the file is renamed to ``quarantine/<key>-<UTC time>-<random>.nc``.
        None if another process moved it first.
        """
        path = self.path(config)
        folder = self.directory / QUARANTINE
        folder.mkdir(exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        target = folder / f"{path.stem}-{stamp}-{uuid.uuid4().hex[:8]}{_SUFFIX}"
        try:
            os.replace(path, target)
        except FileNotFoundError:
            return None
        try:
            os.replace(_digest_path(path), _digest_path(target))
        except FileNotFoundError:
            pass
        return target

    def save(self, config, ds: xr.Dataset) -> None:
        """Write ``ds`` for ``config`` atomically, with its digest.

        The netCDF file and its sidecar are written to temporary names, synced, and renamed
        into place (sidecar first), so a killed writer leaves no unit without its digest.
        An ``OSError`` (read-only or full store) propagates and leaves no partial files.
        Ctrl-C or SIGTERM during the save takes effect once the unit is in place.
        """
        path = self.path(config)
        tmp = self.directory / f"{_TMP_PREFIX}{uuid.uuid4().hex}{_SUFFIX}"
        tmp_digest = _digest_path(tmp)
        ds = ds.copy()
        ds.attrs[_CONFIG_ATTR] = to_json(config)
        # Raised inside netCDF's locks, an interrupt left one held and to_netcdf's clean-up
        # then waited for it forever: signals wait for the save (a second at most) instead.
        try:
            with deferred_signals():
                ds.to_netcdf(tmp, engine="netcdf4")
                with open(tmp, "rb+") as fh:
                    os.fsync(fh.fileno())
                data = tmp.read_bytes()
                _write_synced(tmp_digest, _digest_record(data, to_json(config)))
                os.replace(tmp_digest, _digest_path(path))
                os.replace(tmp, path)
        finally:
            for leftover in (tmp, tmp_digest):
                try:
                    leftover.unlink(missing_ok=True)
                except OSError:
                    pass

    def stamp_legacy(self) -> list[Path]:
        """Give every unit file without a digest sidecar its digest, and return their paths.

        Only for files known to be intact by other means (committed to git and unchanged,
        recomputed identically): the digest then vouches for them. Each file is parsed (which
        is why it must be intact) and its ``unit_config`` must hash to its file name.

        Raises
        ------
        DamagedUnitError
            A file that cannot be parsed or whose configuration does not match its name.
        """
        stamped = []
        for path in sorted(self.directory.glob(f"[!.]*{_SUFFIX}")):
            if _digest_path(path).exists():
                continue
            data = path.read_bytes()
            try:
                text = _parse(data, path).attrs[_CONFIG_ATTR]
            except Exception as exc:
                raise DamagedUnitError(path, f"cannot be opened ({type(exc).__name__})") from exc
            if f"{config_key(json.loads(text))}{_SUFFIX}" != path.name:
                raise DamagedUnitError(path, "holds another configuration")
            _write_synced(_digest_path(path), _digest_record(data, text))
            stamped.append(path)
        return stamped

    def clean_temporary(self) -> int:
        """Delete temporary files left by killed writers; return how many were removed."""
        removed = 0
        for tmp in self.directory.glob(f"{_TMP_PREFIX}*"):
            tmp.unlink(missing_ok=True)
            removed += 1
        return removed


def unwritable_reason(directory) -> str:
    """Why files cannot be written into ``directory`` (or, if it does not exist yet, into the
    nearest existing folder above it, where it would be created), or '' if they can.

    Probes by writing, syncing and removing a small temporary file, since permission bits say
    nothing for root, read-only mounts or a full disk. Leaves nothing behind.
    """
    path = Path(directory).absolute()
    if path.exists() and not path.is_dir():
        return "names a file, not a directory"
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        return f"cannot be created: {existing} is a file"
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=_TMP_PREFIX + "probe-") as fh:
            fh.write(b"\0" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        where = "is" if existing == path else f"cannot be created ({existing} is)"
        return f"{where} not writable: {exc.strerror or exc}"
    return ""


def keep_unsaved(config, ds: xr.Dataset) -> Path:
    """Save a unit that its store refused into a fresh temporary directory; return its file.

    The directory is a store of its own: copy the ``.nc`` and its ``.nc.sha256`` into the
    real store once it is writable again, and the unit is reused.
    """
    fallback = UnitStore(tempfile.mkdtemp(prefix="infocontrol-unsaved-"))
    fallback.save(config, ds)
    return fallback.path(config)


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + _DIGEST_SUFFIX)


def _digest_record(data: bytes, config_json: str) -> bytes:
    record = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data), "config": config_json}
    return (json.dumps(record, sort_keys=True) + "\n").encode()


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _parse(data: bytes, path: Path) -> xr.Dataset:
    """netCDF bytes -> Dataset, parsed from memory (HDF5 never opens the file itself)."""
    import netCDF4

    nc = netCDF4.Dataset(path.name, mode="r", memory=data)
    try:
        with xr.open_dataset(xr.backends.NetCDF4DataStore(nc)) as ds:
            # Drop the on-disk encoding: a string coordinate would keep the width of this file
            # ("<U17") and silently truncate longer labels once units are combined and written.
            return ds.load().drop_encoding()
    finally:
        if nc.isopen():
            nc.close()
