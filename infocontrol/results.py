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

Several processes may write to one store, and to one study directory, at once. A temporary file
is named after the process that made it (``.tmp-<pid>-<token>-<host>...``) and only that process
removes it, or :func:`clean_temporary` once that process is dead (same host) or the file is
older than any save can take; a save's two renames, and the final outputs of a study
(:func:`output_lock`, :func:`atomic_write`), are made under a lock that the kernel releases when
its holder dies (``flock`` on the directory), so a killed process never blocks the others. Every
failure of a write is a :class:`StoreWriteError` naming the real cause (a full disk, a
read-only file system, the process's file-size limit), whatever the layer that noticed it.
"""

from __future__ import annotations

import contextlib
import errno as _errno
import hashlib
import json
import os
import re
import socket
import stat
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import xarray as xr

from infocontrol._longrun import _alive, _flock_fd, deferred_signals

__all__ = [
    "DamagedUnitError",
    "StoreWriteError",
    "UnitStore",
    "atomic_write",
    "clean_temporary",
    "config_key",
    "output_lock",
    "to_json",
]

_SUFFIX = ".nc"
_TMP_PREFIX = ".tmp-"
_CONFIG_ATTR = "unit_config"
_DIGEST_SUFFIX = ".sha256"  # appended to the unit's file name: <key>.nc.sha256
QUARANTINE = "quarantine"
LEGACY = "no digest (a legacy unit, written before digests)"
OTHER_CODE = "made by other code (its code digest is not this code's)"
UNKNOWN_CODE = "made by unknown code (no code digest)"
_MAX_SIDECAR = 1 << 20  # a digest record is ~1 KB: anything larger is not one


class DamagedUnitError(KeyError):
    """A stored unit that cannot be trusted: its digest fails, it is missing, it cannot be
    opened, it is not a regular file, it holds another configuration, or (in a store given a
    ``code`` digest) it was made by other code. ``reason`` says which; ``path`` is the file."""

    def __init__(self, path, reason):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = Path(path), reason

    def __str__(self):
        return self.args[0]


class StoreWriteError(OSError):
    """A store or output that cannot be written (read-only, full, not a directory, too large).

    The message names the real cause, found by writing a small file beside the one that failed
    (netCDF reports a full disk as ``RuntimeError: NetCDF: HDF error``); ``errno`` and
    ``strerror`` hold it where it is known (e.g. ``errno.ENOSPC``, "No space left on device"),
    and ``reason`` the words of the message after "failed:".
    """

    reason = ""

    def __str__(self):
        return self.args[0] if len(self.args) == 1 else super().__str__()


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
        Created if missing. Several processes may write to it at once: each unit is written
        to a temporary file named after its writer (removed only by it, or once it is dead:
        :func:`clean_temporary`) and renamed atomically under the store's lock.
    code : str, optional
        The digest of the code that computes the units (:func:`infocontrol.study.code_digest`).
        Given, every saved unit records it in its sidecar, and a stored unit whose sidecar
        holds another digest, or none, is not trusted (:meth:`check` says "made by other code"
        or "made by unknown code"); :meth:`stamp_code` vouches for stored units instead.
        None (the default): units are checked against their bytes and configuration only.

    Raises
    ------
    StoreWriteError
        ``directory`` names an existing file, or it cannot be created.
    TypeError
        ``code`` is neither None nor a str.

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
    never sees a unit file before its digest. Both renames are made under the store's lock (an
    exclusive ``flock`` on the directory, released by the kernel if the holder dies), and a
    check that fails is read again under it: two processes saving the same unit at the same
    moment (e.g. two runs of one grid) leave one matching pair, and a reader never mistakes a
    pair being replaced for damage. Where there is no ``flock`` (Windows, some network file
    systems) the renames may interleave: the check then fails, the unit is quarantined and
    computed again; never a wrong result. Datasets must be netCDF-writable: attributes
    str/int/float only. Files are read fully into memory, so a store never holds files open;
    a file is read only if it is a regular file of the size its sidecar records (a FIFO, a
    device such as a link to ``/dev/zero``, or a directory at a unit's path is reported as
    "not a regular file" and never read).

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

    def __init__(self, directory, *, code=None):
        if code is not None and not isinstance(code, str):
            raise TypeError(
                "The 'code' parameter of UnitStore must be None or a str (a code digest). "
                f"Got {code!r} of type {type(code).__name__} instead."
            )
        self.code = code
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
        reason, data = self._read_verified_once(config)
        if data is None and reason != "missing":
            # Another process may be between the two renames of a save of this unit: read
            # again while holding the lock those renames are made under.
            with _locked(self.directory):
                reason, data = self._read_verified_once(config)
        return reason, data

    def _read_verified_once(self, config) -> tuple[str, bytes | None]:
        path = self.path(config)
        try:  # a FIFO opens at once with O_NONBLOCK (no wait for a writer); nothing is read yet
            fh = _open_file(path)
        except FileNotFoundError:
            return "missing", None
        except _NotRegular as exc:
            return f"not a regular file ({exc})", None
        except OSError as exc:
            return f"cannot be read ({exc.strerror or exc})", None
        with fh:
            try:
                record = json.loads(_read_small(_digest_path(path)))
                digest, size, stored = record["sha256"], record["bytes"], record["config"]
            except FileNotFoundError:
                return LEGACY, None
            except (OSError, ValueError, KeyError, TypeError):
                return "unreadable digest file", None
            if stored != to_json(config):
                return "holds another configuration", None
            if os.fstat(fh.fileno()).st_size != size:  # checked before reading a byte
                return "digest mismatch (the file was changed or damaged)", None
            try:
                data = fh.read(size + 1)
            except OSError as exc:
                return f"cannot be read ({exc.strerror or exc})", None
        if len(data) != size or hashlib.sha256(data).hexdigest() != digest:
            return "digest mismatch (the file was changed or damaged)", None
        if self.code is not None and record.get("code") != self.code:
            return (OTHER_CODE if record.get("code") else UNKNOWN_CODE), None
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
        folder = self._quarantine_folder()
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        target = folder / f"{path.stem}-{stamp}-{uuid.uuid4().hex[:8]}{_SUFFIX}"
        with _locked(self.directory):  # the pair moves together, never between a save's renames
            try:
                os.replace(path, target)
            except FileNotFoundError:
                return None
            try:
                os.replace(_digest_path(path), _digest_path(target))
            except FileNotFoundError:
                pass
        return target

    def _quarantine_folder(self) -> Path:
        """``quarantine/``, made if missing; a file (or a link, a FIFO...) in its place is moved
        aside to ``quarantine.not-a-directory-<UTC time>-<random>`` (never deleted) first."""
        folder = self.directory / QUARANTINE
        if os.path.lexists(folder) and not folder.is_dir():
            stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
            aside = folder.with_name(f"{QUARANTINE}.not-a-directory-{stamp}-{uuid.uuid4().hex[:8]}")
            try:
                os.replace(folder, aside)
            except FileNotFoundError:  # another process moved it first
                pass
        folder.mkdir(exist_ok=True)
        return folder

    def save(self, config, ds: xr.Dataset) -> None:
        """Write ``ds`` for ``config`` atomically, with its digest.

        The netCDF file and its sidecar are written to temporary names owned by this process,
        synced, and renamed into place (sidecar first, both under the store's lock), so a killed
        writer leaves no unit without its digest and two processes saving one unit leave one
        matching pair. Ctrl-C or SIGTERM during the save takes effect once the unit is in place.

        Raises
        ------
        StoreWriteError
            Any failure of the save, whichever layer noticed it (``RuntimeError: NetCDF: HDF
            error`` from a full disk included), naming the real cause; no partial file is left.
        """
        path = self.path(config)
        tmp = self.directory / _temporary_name(_SUFFIX)
        tmp_digest = _digest_path(tmp)
        ds = ds.copy()
        ds.attrs[_CONFIG_ATTR] = to_json(config)
        # Raised inside netCDF's locks, an interrupt left one held and to_netcdf's clean-up
        # then waited for it forever: signals wait for the save (a second at most) instead.
        try:
            with deferred_signals():
                try:
                    ds.to_netcdf(tmp, engine="netcdf4")
                    with open(tmp, "rb+") as fh:
                        os.fsync(fh.fileno())
                    data = tmp.read_bytes()
                    _write_synced(tmp_digest, _digest_record(data, to_json(config), self.code))
                    with _locked(self.directory):
                        os.replace(tmp_digest, _digest_path(path))
                        os.replace(tmp, path)
                except Exception as exc:  # every failure of a save is a failed save
                    raise _write_error(
                        f"Saving a unit to the 'store' directory {self.directory} failed",
                        self.directory, exc, tmp,
                    ) from exc  # fmt: skip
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

    def stamp_code(self, code: str, **record) -> list[Path]:
        """Record ``code`` as the code digest of every stored unit; return the sidecars changed.

        For units known to be what the code of digest ``code`` computes (recomputed identically
        by ``paper/verify_units.py``, or a change known to alter no result, such as a
        refactor): :class:`UnitStore` with ``code`` then reuses them. Only the sidecars are
        rewritten (atomically), never a unit's bytes; a sidecar that records ``code`` already
        only gains the ``record`` fields it lacks (its ``code_commit`` stays the first known).
        Every unit is checked against its bytes first; if any fails, nothing is written.

        Parameters
        ----------
        code : str
            The digest (:func:`infocontrol.study.code_digest` of the unit function).
        **record : str
            More fields for the sidecars, e.g. ``code_commit`` (the git commit of that code).

        Returns
        -------
        list of pathlib.Path
            The sidecars whose record changed.

        Raises
        ------
        TypeError
            ``code`` (or a ``record`` value) is not a str.
        DamagedUnitError
            A unit without a sidecar (give it one with :meth:`stamp_legacy`), or one whose
            bytes fail their digest or whose sidecar cannot be read.

        Examples
        --------
        >>> import tempfile, xarray as xr
        >>> from infocontrol.results import UnitStore
        >>> directory = tempfile.mkdtemp()
        >>> UnitStore(directory).save({"run": 0}, xr.Dataset({"mi": 1.5}))
        >>> UnitStore(directory, code="abc").check({"run": 0})
        'made by unknown code (no code digest)'
        >>> len(UnitStore(directory).stamp_code("abc", code_commit="f5c1db5"))
        1
        >>> UnitStore(directory, code="abc").check({"run": 0})
        'ok'
        """
        for name, value in {"code": code, **record}.items():
            if not isinstance(value, str):
                raise TypeError(
                    f"The '{name}' parameter of UnitStore.stamp_code must be a str. "
                    f"Got {value!r} of type {type(value).__name__} instead."
                )
        plain = UnitStore(self.directory)  # checks the bytes and configuration, not the code
        updates = []
        for path in sorted(self.directory.glob(f"[!.]*{_SUFFIX}")):
            side = _digest_path(path)
            try:
                old = json.loads(_read_small(side))
                config = json.loads(old["config"])
            except FileNotFoundError:
                raise DamagedUnitError(path, LEGACY + ": stamp_legacy first") from None
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise DamagedUnitError(path, "unreadable digest file") from exc
            reason = plain.check(config) if plain.path(config) == path else "another name"
            if reason != "ok":
                raise DamagedUnitError(path, reason)
            if old.get("code") == code:  # vouched for: only fields it lacks are added
                new = {**record, **old}  # (its code_commit, the first known, is kept)
            else:
                new = {**old, **record, "code": code}
            if new != old:
                updates.append((side, (json.dumps(new, sort_keys=True) + "\n").encode()))
        for side, text in updates:
            tmp = self.directory / _temporary_name(_DIGEST_SUFFIX)  # owned: see clean_temporary
            try:
                _write_synced(tmp, text)
                os.replace(tmp, side)
            finally:
                tmp.unlink(missing_ok=True)
        return [side for side, _ in updates]

    def clean_temporary(self) -> int:
        """Delete temporary files whose writer is gone; return how many were removed.

        Only files of dead processes (or older than any save takes): see
        :func:`clean_temporary`. Another process's save in progress is never touched.
        """
        return clean_temporary(self.directory)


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
    exc = _probe(existing)
    if exc is not None:
        where = "is" if existing == path else f"cannot be created ({existing} is)"
        return f"{where} not writable: {exc.strerror or exc}"
    return ""


def _probe(directory) -> OSError | None:
    """The error of writing, syncing and removing 4 KB in ``directory``, or None."""
    try:
        prefix = _temporary_name("-probe-")
        with tempfile.NamedTemporaryFile(dir=directory, prefix=prefix) as fh:
            fh.write(b"\0" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        return exc
    return None


def keep_unsaved(config, ds: xr.Dataset, *, code: str | None = None) -> Path:
    """Save a unit that its store refused into a fresh temporary directory; return its file.

    The directory is a store of its own: copy the ``.nc`` and its ``.nc.sha256`` into the
    real store once it is writable again, and the unit is reused. ``code``: the refusing
    store's code digest (``store.code``), recorded so that the copied unit is today's.
    """
    fallback = UnitStore(tempfile.mkdtemp(prefix="infocontrol-unsaved-"), code=code)
    fallback.save(config, ds)
    return fallback.path(config)


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + _DIGEST_SUFFIX)


def _digest_record(data: bytes, config_json: str, code: str | None = None, **more) -> bytes:
    record = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data), "config": config_json}
    if code is not None:  # the digest of the code that made the unit (UnitStore's ``code``)
        record["code"] = code
    record.update(more)
    return (json.dumps(record, sort_keys=True) + "\n").encode()


class _NotRegular(ValueError):
    """A path that is not a regular file; the message says what it is."""


def _open_file(path: Path):
    """``path`` opened for reading if it is a regular file, else :class:`_NotRegular`.

    Opened with O_NONBLOCK, so a FIFO does not wait for a writer (a regular file's reads are
    unaffected), and typed by ``fstat`` of the open file (no race with a rename): nothing is
    read from a FIFO, a device (``/dev/zero`` never ends) or a directory."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        kind = _not_regular(os.fstat(fd).st_mode)
        if kind:
            raise _NotRegular(kind)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _not_regular(mode: int) -> str:
    """'' for a regular file, else what it is (a FIFO, a character device, ...)."""
    if stat.S_ISREG(mode):
        return ""
    for test, kind in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return kind
    return "not a file"


def _read_small(path: Path, limit: int = _MAX_SIDECAR) -> str:
    """The text of a small regular file (a digest sidecar); ValueError for anything else."""
    with _open_file(path) as fh:  # _NotRegular is a ValueError
        if os.fstat(fh.fileno()).st_size > limit:
            raise ValueError(f"{path} is too large for a digest record")
        return fh.read(limit + 1).decode()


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


# --------------------------------------------------------------------------------------------
# Temporary files owned by their writer, locks a dead process cannot hold, outputs in one piece
# --------------------------------------------------------------------------------------------
# No save or output write takes a day: a temporary file that old has no live writer (this is
# the rule for files whose owner cannot be asked: another host's, or legacy names).
_STALE_SECONDS = 24 * 3600
_OWNED = re.compile(
    r"^\.tmp-(?P<pid>\d+)-(?P<token>[0-9a-f]{12})-(?P<host>\w+)(?P<rest>[.-].*)?$", re.ASCII
)


def _host() -> str:
    return re.sub(r"\W", "_", socket.gethostname(), flags=re.ASCII)[:48] or "unknown"


def _temporary_name(rest: str = "") -> str:
    """A temporary file name owned by this process: pid, a random token, host, then ``rest``."""
    return f"{_TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:12]}-{_host()}{rest}"


def _owner_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name == "nt":  # os.kill(pid, 0) would end the process there: rely on the age rule
        return True
    return _alive(pid)


def clean_temporary(directory, *, max_age: float = _STALE_SECONDS) -> int:
    """Remove the temporary files of ``directory`` whose writer is gone; return how many.

    A temporary file is named after the process that made it (pid, a random token, host). It
    is removed here once that process is dead (a process of this host), or once it is older
    than ``max_age`` seconds (another host's file, or one named before names carried their
    owner). A live writer's file is never touched, so several processes may write into one
    directory while any of them cleans it.

    Parameters
    ----------
    directory : str or path-like
        A store's directory, or a study's output directory.
    max_age : float, default=86400
        Seconds after which a temporary file whose owner cannot be checked is removed.

    Returns
    -------
    int

    Examples
    --------
    >>> import os, pathlib, tempfile
    >>> from infocontrol.results import clean_temporary
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> dead = d / ".tmp-999999999-0123456789ab-elsewhere.nc"  # another host: kept a day
    >>> _ = dead.write_bytes(b"x")
    >>> clean_temporary(d), clean_temporary(d, max_age=-1), sorted(os.listdir(d))
    (0, 1, [])
    """
    removed, host, now = 0, _host(), time.time()
    for tmp in Path(directory).glob(f"{_TMP_PREFIX}*"):
        owned = _OWNED.match(tmp.name)
        try:
            old = now - tmp.lstat().st_mtime > max_age
        except OSError:  # removed meanwhile by its owner
            continue
        dead = owned and owned["host"] == host and not _owner_alive(int(owned["pid"]))
        if dead or old:
            try:
                tmp.unlink()
                removed += 1
            except OSError:  # gone already, or a directory of that name: not ours
                pass
    return removed


def _open_first(path, flags) -> int | None:
    """A descriptor of ``path`` opened with the first of ``flags`` that works, or None."""
    for flag in flags:
        try:
            return os.open(path, flag, 0o644)
        except OSError:
            continue
    return None


@contextlib.contextmanager
def _flock_open(fd: int):
    """Hold an exclusive flock on the open ``fd`` for the block, then close it."""
    try:
        with _flock_fd(fd) as locked:
            yield locked
    finally:
        os.close(fd)


@contextlib.contextmanager
def _locked(directory):
    """The store's lock: an exclusive flock on the directory itself (no lock file to leave)."""
    fd = _open_first(directory, (os.O_RDONLY,))
    if fd is None:  # gone, or a platform that cannot open directories: unlocked
        yield False
        return
    with _flock_open(fd) as locked:
        yield locked


@contextlib.contextmanager
def output_lock(directory, *, name: str = "outputs"):
    """Hold the lock of the final outputs in ``directory``: one process at a time writes them.

    An exclusive ``flock`` on ``<directory>/.<name>.lock``, a file this process opens and the
    kernel unlocks when the process ends, however it ends (SIGKILL included): a dead run never
    blocks the next one. The call waits while another process holds the lock; Ctrl-C and
    SIGTERM still interrupt the wait. The lock file is left in place (removing it would let two
    processes lock two different files). Where it cannot be created (a read-only or full disk),
    the directory itself is locked; where the platform has no ``flock`` (Windows), nothing is
    locked and :func:`atomic_write` still keeps every output whole.

    Parameters
    ----------
    directory : str or path-like
        Where the outputs go (it must exist).
    name : str, default="outputs"
        Which lock: outputs written under different names do not wait for each other.

    Yields
    ------
    bool
        Whether a lock is held.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from infocontrol.results import atomic_write, output_lock
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with output_lock(out) as locked, atomic_write(out / "table.md") as tmp:
    ...     _ = tmp.write_text("| M |")
    >>> locked, (out / "table.md").read_text()
    (True, '| M |')
    """
    directory = Path(directory)
    fd = _open_first(directory / f".{name}.lock", (os.O_RDWR | os.O_CREAT, os.O_RDONLY))
    with _locked(directory) if fd is None else _flock_open(fd) as locked:
        yield locked


@contextlib.contextmanager
def atomic_write(path):
    """Yield a temporary path beside ``path`` to write; then move the file into place whole.

    The block writes the temporary file (named after this process, with ``path``'s name at
    the end, so ``savefig`` and ``to_netcdf`` see the right extension); it is then synced and
    renamed onto ``path`` with ``os.replace``. A reader sees the old file or the new one, never
    a part; a failure leaves the old file as it was and no temporary file. Ctrl-C and SIGTERM
    wait for the block to end (an interrupt inside netCDF's locks can hang it).

    Parameters
    ----------
    path : str or path-like
        The output's final name; its directory must exist.

    Yields
    ------
    pathlib.Path
        The temporary file to write.

    Raises
    ------
    StoreWriteError
        The block raised, wrote nothing (no file, or an empty one: never a 0-byte output), or
        the sync or the rename failed; the message names the real cause (e.g. "No space left
        on device" where netCDF said "NetCDF: HDF error").

    Examples
    --------
    >>> import tempfile, pathlib, xarray as xr
    >>> from infocontrol.results import atomic_write
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(out / "mi.nc") as tmp:
    ...     xr.Dataset({"mi": 1.5}).to_netcdf(tmp)
    >>> float(xr.load_dataset(out / "mi.nc")["mi"]), sorted(p.name for p in out.iterdir())
    (1.5, ['mi.nc'])
    """
    path = Path(path)
    tmp = path.with_name(_temporary_name("-" + path.name))
    try:
        with deferred_signals():
            try:
                yield tmp
                with open(tmp, "rb+") as fh:
                    if os.fstat(fh.fileno()).st_size == 0:
                        raise OSError(None, "the writer wrote 0 bytes")
                    os.fsync(fh.fileno())
                os.replace(tmp, path)
            except Exception as exc:
                raise _write_error(f"Writing {path} failed", path.parent, exc, tmp) from exc
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


def _fsize_limit() -> int | None:
    """This process's file-size limit in bytes (``ulimit -f``), or None if unlimited."""
    try:
        import resource
    except ImportError:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _write_error(what: str, directory, exc: BaseException, written=None) -> StoreWriteError:
    """A StoreWriteError for ``exc`` naming the real cause.

    netCDF (HDF5) reports a full disk or a file-size limit as ``RuntimeError: NetCDF: HDF
    error`` and a lock conflict as ``PermissionError``: what the operating system says when
    a small file is written beside it comes first, then the file-size limit if ``written``
    reached it, then ``exc`` itself.
    """
    seen = f"{type(exc).__name__}: {getattr(exc, 'strerror', None) or exc}"
    code, cause = getattr(exc, "errno", None), None
    probe = _probe(directory)
    limit = _fsize_limit()
    if probe is not None:
        code, cause = probe.errno, probe.strerror or str(probe)
    elif limit is not None and (code == _errno.EFBIG or _size(written) >= limit):
        code = _errno.EFBIG
        cause = (f"File too large: this process may write files of at most {limit} bytes "
                 "(its RLIMIT_FSIZE, as set by ulimit -f)")  # fmt: skip
    elif isinstance(exc, OSError) and exc.strerror:
        cause = exc.strerror
    if cause is None or cause == getattr(exc, "strerror", None):
        reason = cause or seen
    else:
        reason = f"{cause} (reported as {seen})"
    error = StoreWriteError(f"{what}: {reason}.")
    error.errno, error.strerror, error.reason = code, cause or seen, reason
    return error


def _size(path) -> int:
    try:
        return os.stat(path).st_size if path is not None else -1
    except OSError:
        return -1
