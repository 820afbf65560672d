"""Machinery of long runs: signals become exceptions, workers die with their parent, and each
invocation of a runner leaves one JSON line saying what it did.

Used by :func:`infocontrol._parallel.run_units` / :func:`~infocontrol._parallel.map_units` and by
the study scripts (``examples/reproduce_table1.py``).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

__all__ = [
    "RunLog",
    "Terminated",
    "deferred_signals",
    "exit_within",
    "raise_if_terminated",
    "raise_on_sigterm",
    "watch_parent",
]

_POLL_SECONDS = 0.5


class Terminated(KeyboardInterrupt):
    """SIGTERM received. A KeyboardInterrupt, so it unwinds (``finally`` blocks, the pool's
    shutdown) exactly as Ctrl-C does, and code that handles one handles both."""


# A SIGTERM that arrived while a destructor ran, until raised. Python ignores an exception
# raised inside ``__del__`` ("Exception ignored in ..."): raised there, the signal would be
# lost (seen in CI, inside a pymunk scene's ``__del__``), so it waits for raise_if_terminated.
_received: list[int] = []


def _in_destructor(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def _raise_terminated(signum, frame):
    if _in_destructor(frame):
        _received.append(signum)
        return
    raise Terminated(f"signal {signal.Signals(signum).name}")


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` if a SIGTERM arrived under :func:`raise_on_sigterm` while a
    destructor (``__del__``) ran, where its exception would have been ignored; a no-op
    otherwise. Long loops call it between items so that such a signal still stops them."""
    if _received:
        signum = _received.pop()
        _received.clear()
        raise Terminated(f"signal {signal.Signals(signum).name} (raised late: it arrived "
                         "inside a destructor, which cannot raise)")  # fmt: skip


@contextlib.contextmanager
def raise_on_sigterm():
    """Within the block, SIGTERM raises :class:`Terminated` in the main thread.

    Python's default for SIGTERM ends the process at once: no ``finally`` runs, nothing is
    recorded and a process pool's workers are left running. A handler the caller installed
    itself is respected (left in place); outside the main thread nothing is changed. A signal
    that arrives while a destructor runs is raised by :func:`raise_if_terminated` or, at the
    latest, when the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous not in (signal.SIG_DFL, None):
        yield
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    _received.clear()
    try:
        yield
        raise_if_terminated()  # the block finished although a SIGTERM came: still stop
    finally:
        _received.clear()
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def deferred_signals():
    """Within the block, SIGINT and SIGTERM are held and delivered when it ends.

    For short sections that must not be cut in the middle: a KeyboardInterrupt raised inside
    a library's ``with lock:`` can leave the lock held, and the library's own clean-up then
    waits for it forever (seen with xarray's netCDF lock, interrupted inside ``to_netcdf``).
    A held signal is re-raised at the end with the handler that was in place, so it acts
    exactly as if it had arrived a moment later. Outside the main thread nothing is changed.

    Examples
    --------
    >>> import os, signal
    >>> from infocontrol._longrun import deferred_signals
    >>> try:
    ...     with deferred_signals():
    ...         os.kill(os.getpid(), signal.SIGINT)
    ...         finished = True  # still runs: the interrupt waits for the block's end
    ... except KeyboardInterrupt:
    ...     print("interrupted after the block:", finished)
    interrupted after the block: True
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if handler is None:  # installed outside Python: cannot be restored, left alone
                continue
            previous[signum] = handler
            signal.signal(signum, lambda s, frame: held.append(s))
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(held):
            signal.raise_signal(signum)


def exit_within(seconds: float, code: int) -> None:
    """End this process with ``code`` after ``seconds``, if it has not ended by then.

    For a script's interrupted path, once everything is recorded: interrupted inside its own
    locks, CPython's process pool can leave its manager thread waiting forever, and the
    interpreter joins that thread at exit. A daemon thread flushes the standard streams and
    calls ``os._exit`` if the normal exit takes longer. Never call it in a process that must
    keep running (a test runner calling ``main()``).
    """

    def _force():
        time.sleep(seconds)
        try:
            print(f"exit forced after {seconds:g} s: the process pool's teardown did not end",
                  file=sys.stderr)  # fmt: skip
        except (OSError, ValueError):
            pass
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)

    threading.Thread(target=_force, daemon=True, name="infocontrol-exit").start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _watch(parent_pid: int, initial_ppid: int) -> None:
    while True:
        time.sleep(_POLL_SECONDS)
        # Re-parenting (fork start method) shows at once, even while the dead parent is a
        # zombie; the pid check covers start methods whose direct parent is a server process.
        if os.getppid() != initial_ppid or not _alive(parent_pid):
            os._exit(70)


def watch_parent(parent_pid: int) -> None:
    """Worker initializer: exit this process within a second of ``parent_pid`` dying.

    A daemon thread polls the parent (twice a second): after SIGKILL of the main process,
    which runs no cleanup, its pool's workers would otherwise finish (or hang in) their units
    for minutes. Portable (POSIX and Windows), no ctypes. Also restores the default SIGTERM
    action in the worker.
    """
    # A forked worker inherits the parent's handler, which would turn terminate() into an
    # exception the pool reports and survives; a worker must simply die on SIGTERM.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    thread = threading.Thread(
        target=_watch, args=(parent_pid, os.getppid()), daemon=True, name="infocontrol-parent"
    )
    thread.start()


def _status(exc: BaseException | None) -> str:
    if exc is None:
        return "finished"
    if isinstance(exc, Terminated):
        return "terminated (SIGTERM)"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (SIGINT)"
    return f"failed ({type(exc).__name__})"


class RunLog:
    """Context manager appending one JSON line per invocation to ``path`` (e.g. runs.jsonl).

    The line is written on exit, however the block ends: finished, interrupted (SIGINT),
    terminated (SIGTERM, inside :func:`raise_on_sigterm`) or failed; only SIGKILL leaves none.
    It holds ``record`` (given fields, plus any set with :meth:`update` during the run), the
    ``status``, ``wall_seconds`` and ``finished_utc``, and for a failure its ``error`` (type and
    message). Fields whose value is callable are called at exit (e.g. a count of the units
    stored by then); one that raises is recorded as None.

    Writing the line never replaces the block's own exception and never leaves half a line:
    it is appended under an exclusive ``flock`` of the file (several runs may log to one file)
    and synced, and if that fails (a full or read-only disk) the file is cut back to where it
    was and the same line is printed to stderr, with the reason. ``written`` says which
    happened: the path, or "stderr". Signals that arrive while the line is written wait for it.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> from infocontrol._longrun import RunLog
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "runs.jsonl"
    >>> with RunLog(path, units=3) as log:
    ...     log.update(computed=3)
    >>> record = json.loads(path.read_text())
    >>> record["status"], record["units"], record["computed"]
    ('finished', 3, 3)
    """

    def __init__(self, path, **record):
        self.path = Path(path)
        self.record = dict(record)
        self.written = ""
        self._t0 = None

    def update(self, **fields) -> None:
        self.record.update(fields)

    def __enter__(self):
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, exc_type, exc, tb):
        with deferred_signals():  # a second signal must not cut the record short
            record = {}
            for key, value in self.record.items():
                try:
                    record[key] = value() if callable(value) else value
                except Exception:  # e.g. the store's disk failing: the line is written still
                    record[key] = None
            record.update(
                status=_status(exc),
                wall_seconds=round(time.perf_counter() - self._t0, 3),
                finished_utc=datetime.now(UTC).isoformat(timespec="seconds"),
            )
            if exc is not None and not isinstance(exc, KeyboardInterrupt):
                record["error"] = f"{type(exc).__name__}: {exc}"[:2000]
            line = json.dumps(record, sort_keys=True, default=str) + "\n"
            failure = _append_line(self.path, line.encode())
            if failure is None:
                self.written = str(self.path)
            else:
                self.written = "stderr"
                why = f"{type(failure).__name__}: {failure.strerror or failure}"
                try:
                    print(f"infocontrol: this run's record could not be appended to "
                          f"{self.path} ({why}); the record:\n{line}", end="",
                          file=sys.stderr, flush=True)  # fmt: skip
                except (OSError, ValueError):
                    pass
        return False


@contextlib.contextmanager
def _flock_fd(fd: int):
    """Hold an exclusive flock on ``fd`` for the block (if the platform and file system can).

    A flock belongs to the open file: the kernel releases it when the holder closes it or
    dies, however it dies (SIGKILL included), so no dead process ever holds it.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no flock; nothing is locked
        yield False
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # waits; Ctrl-C or SIGTERM still interrupt the wait
        locked = True
    except OSError:  # a file system without flock (some network mounts)
        locked = False
    try:
        yield locked
    finally:
        if locked:
            fcntl.flock(fd, fcntl.LOCK_UN)


def _append_line(path: Path, data: bytes) -> OSError | None:
    """Append ``data`` to ``path`` whole, or not at all; the error if it could not be."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    except OSError as exc:
        return exc
    try:
        with _flock_fd(fd):  # runs appending at once append one after the other
            start = os.fstat(fd).st_size
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            except OSError as exc:
                try:  # no half line: the log stays one JSON object per line
                    os.ftruncate(fd, start)
                except OSError:
                    pass
                return exc
    except OSError as exc:
        return exc
    finally:
        os.close(fd)
    return None
