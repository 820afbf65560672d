"""Map a function over units of work through any concurrent.futures.Executor.

One mechanism for every sweep of infocontrol (runs of :func:`infocontrol.measure_control`,
action sets of :func:`infocontrol.rank_action_sets`, the reproduction's grid): the function is
cloudpickled once, so lambdas, closures and ``functools.partial`` cross process boundaries as
they do with Dask and loky, and results are yielded as they finish. Reproducibility is the
caller's part: each unit carries its own seed (spawned from one SeedSequence), so a result
depends only on its unit, never on the worker or the order.
"""

from __future__ import annotations

import concurrent.futures as cf
import concurrent.futures.process  # noqa: F401  (cf.process below)
import os
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import cloudpickle
from tqdm.auto import tqdm

from infocontrol._longrun import raise_if_terminated, raise_on_sigterm, watch_parent
from infocontrol._validation import check_int
from infocontrol.exceptions import StoreWarning

__all__ = ["RunReport", "map_units", "resolve_executor", "run_units"]


def _call_pickled(payload: bytes, unit):
    """Run in the worker: unpickle the function (by value if need be) and apply it."""
    fn = cloudpickle.loads(payload)
    return fn(unit)


def resolve_executor(executor=None, n_jobs=None):
    """Return (executor or None for serial, whether we own it and must shut it down).

    ``executor`` is None (a local process pool over ``n_jobs`` or all cores), ``"serial"``, or
    any ``concurrent.futures.Executor`` (e.g. ``dask.distributed.Client(...).get_executor()``).
    """
    if n_jobs is not None:
        n_jobs = check_int(n_jobs, "n_jobs", low=1)
    if isinstance(executor, str):
        if executor != "serial":
            raise ValueError(
                "The 'executor' parameter must be None, 'serial' or a "
                f"concurrent.futures.Executor. Got {executor!r} instead."
            )
        return None, False
    if executor is None:
        workers = n_jobs if n_jobs is not None else (os.cpu_count() or 1)
        if workers == 1:
            return None, False
        # Each worker watches this process and exits when it dies (SIGKILL runs no cleanup).
        pool = cf.ProcessPoolExecutor(
            max_workers=workers, initializer=watch_parent, initargs=(os.getpid(),)
        )
        return pool, True
    if not isinstance(executor, cf.Executor):
        raise TypeError(
            "The 'executor' parameter must be None, 'serial' or a concurrent.futures.Executor "
            f"(for Dask: client.get_executor()). Got {type(executor).__name__} instead."
        )
    return executor, False


def map_units(
    fn: Callable,
    units: Sequence,
    *,
    executor=None,
    n_jobs: int | None = None,
    progress: bool = True,
    desc: str = "units",
) -> Iterator[tuple[int, object]]:
    """Apply ``fn`` to every unit and yield ``(index, result)`` pairs as they finish.

    Parameters
    ----------
    fn : callable
        Function of one unit. Cloudpickled once and sent to the workers, so it may be a lambda,
        a closure or a ``functools.partial``.
    units : sequence
        Picklable units of work (typically a config dict with its own seed).
    executor : None, "serial" or concurrent.futures.Executor, default=None
        Where to run: a local ``ProcessPoolExecutor`` over all cores (or ``n_jobs``) created and
        shut down here; in this process (``"serial"``, or ``n_jobs=1``); or any executor the
        caller owns (it is not shut down), e.g. ``client.get_executor()`` of Dask.
    n_jobs : int, optional
        Worker processes of the default pool.
    progress : bool, default=True
        tqdm progress bar over units.
    desc : str
        Label of the progress bar.

    Yields
    ------
    (int, object)
        The unit's position in ``units`` and ``fn(unit)``, in completion order.

    Raises
    ------
    Exception
        The first exception raised by a unit, after cancelling the units not yet started.
    KeyboardInterrupt
        Pending units are cancelled and the workers of the own pool are terminated (units
        running there are lost; finished ones were already yielded). SIGTERM arrives as
        :class:`infocontrol._longrun.Terminated`, a KeyboardInterrupt, inside
        :func:`run_units`.

    Examples
    --------
    >>> from infocontrol._parallel import map_units
    >>> sorted(map_units(lambda u: u * u, [1, 2, 3], executor="serial", progress=False))
    [(0, 1), (1, 4), (2, 9)]
    """
    units = list(units)
    pool, owned = resolve_executor(executor, n_jobs)
    if pool is None:
        bar = tqdm(total=len(units), disable=not progress, desc=desc, leave=False)
        try:
            for i, unit in enumerate(units):
                result = fn(unit)
                bar.update()
                yield i, result
        finally:
            bar.close()
        return
    payload = cloudpickle.dumps(fn)
    futures: dict = {}
    clean = False
    bar = None
    try:
        futures = {pool.submit(_call_pickled, payload, unit): i for i, unit in enumerate(units)}
        # The bar (and tqdm's monitor thread) only after the submissions, which fork the
        # workers of a local pool: no thread of ours is alive at fork time.
        bar = tqdm(total=len(units), disable=not progress, desc=desc, leave=False)
        for future in cf.as_completed(futures):
            result = future.result()
            bar.update()
            yield futures[future], result
        clean = True
    finally:
        if bar is not None:
            bar.close()
        if not clean:
            for future in futures:
                future.cancel()
        if owned:
            if not clean:
                _silence_gh107219()
                _terminate_workers(pool)
            pool.shutdown(wait=clean, cancel_futures=not clean)


def _silence_gh107219() -> None:
    """Keep the pool's manager thread from printing a stray traceback after Ctrl-C or SIGTERM.

    On Python < 3.12, when the workers are terminated the manager thread fails every pending
    future and raises InvalidStateError on one already cancelled (CPython gh-107219), which
    ends that thread either way. Only that exception of that thread is silenced; the order of
    cancelling and terminating is unchanged (stopping the workers first was seen to hang)."""
    if sys.version_info >= (3, 12) or getattr(threading.excepthook, "_gh107219", False):
        return
    previous = threading.excepthook

    def hook(args):
        if isinstance(args.thread, cf.process._ExecutorManagerThread) and issubclass(
            args.exc_type, cf.InvalidStateError
        ):
            return
        previous(args)

    hook._gh107219 = True
    threading.excepthook = hook


def _terminate_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Stop the pool's worker processes now: shutdown() alone lets running units finish (and
    the interpreter waits for them at exit), which after Ctrl-C or SIGTERM can be hours."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.terminate()
        except (OSError, ValueError, AttributeError):  # already gone
            pass
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            process.join(timeout=5)
        except (OSError, ValueError, AttributeError, AssertionError):
            pass


@dataclass
class RunReport:
    """What one call of :func:`run_units` did, filled in as it goes (so a caller still has it
    after an interruption): units ``reused`` (loaded and verified), ``computed`` (and saved),
    ``quarantined`` (paths in the store's quarantine/, with the reason), and ``unsaved`` (a
    unit the store refused, kept at this path)."""

    reused: int = 0
    computed: int = 0
    quarantined: list = field(default_factory=list)
    unsaved: str = ""
    computed_indices: list = field(default_factory=list)


def run_units(
    fn: Callable,
    configs: Sequence[dict],
    *,
    store=None,
    executor=None,
    n_jobs: int | None = None,
    progress: bool = True,
    desc: str = "units",
    report: RunReport | None = None,
    warm_up: Callable | None = None,
) -> list:
    """``[fn(config) for config in configs]`` through :func:`map_units`, resumable with a store.

    ``fn`` maps a JSON-like configuration (with its own seed) to an ``xarray.Dataset``. With
    ``store`` (a :class:`infocontrol.results.UnitStore` or a directory), units already stored
    under their configuration are loaded instead of run, and each finished unit is saved as
    soon as it arrives, by this process (workers need no access to the directory). Returns the
    datasets in the order of ``configs``.

    A stored unit is used only if its bytes match its digest (see
    :class:`~infocontrol.results.UnitStore`); one that does not (damaged, legacy, another
    configuration) is moved to the store's ``quarantine/`` and recomputed, and one
    :class:`StoreWarning` names how many and why. The store is checked for writability before
    any unit runs. If a save fails mid-run, however it fails (an ``OSError``, or netCDF's
    ``RuntimeError: NetCDF: HDF error`` from a full disk or a file-size limit), the run stops
    with :class:`~infocontrol.results.StoreWriteError` naming the real cause; the unit just
    computed is kept in a fresh temporary directory whose path the message gives, and every
    unit saved before stays. Several processes may run into one store at once.
    SIGTERM during the call raises :class:`~infocontrol._longrun.Terminated` (and Ctrl-C
    KeyboardInterrupt): the own pool's workers are stopped. ``report`` (a :class:`RunReport`)
    is filled in as the run goes. ``warm_up()``, if given, is called in this process once the
    units to compute are known (never when all are stored) and before the progress bar starts,
    e.g. a tiny call of the units' numba kernels: their compilation then does not enter the
    bar's rate and remaining-time estimate (``cache=True`` kernels are loaded from the disk
    cache by the workers it filled, not compiled again).
    """
    from infocontrol.results import UnitStore

    report = RunReport() if report is None else report
    if store is not None and not isinstance(store, UnitStore):
        store = UnitStore(store)
    if store is not None:
        store.check_writable()
    results: list = [None] * len(configs)
    todo = []
    for i, config in enumerate(configs):
        if store is not None and config in store:
            try:
                results[i] = store.load(config)
                report.reused += 1
                continue
            except KeyError as exc:  # damaged (DamagedUnitError), or removed meanwhile
                reason = getattr(exc, "reason", None)
                moved = store.quarantine(config) if reason else None
                if moved is not None:
                    report.quarantined.append((str(moved), reason))
        todo.append(i)
    if report.quarantined:
        reasons = sorted({r for _, r in report.quarantined})
        counts = ", ".join(f"{sum(r == q for _, r in report.quarantined)} {q}" for q in reasons)
        warnings.warn(
            f"{len(report.quarantined)} stored unit(s) could not be trusted and are recomputed "
            f"({counts}); moved to {store.directory / 'quarantine'}.",
            StoreWarning,
            stacklevel=2,
        )
    pending = [configs[i] for i in todo]
    with raise_on_sigterm():
        if pending and warm_up is not None:
            if progress:  # a pause of a minute on a first run must not look like a hang
                print("warming up (numba compiles the kernels on a first run) ...", file=sys.stderr)
            warm_up()
        for j, ds in map_units(
            fn, pending, executor=executor, n_jobs=n_jobs, progress=progress, desc=desc
        ):
            i = todo[j]
            if store is not None:
                try:
                    store.save(configs[i], ds)
                except Exception as exc:  # every failure of a save is a failed save
                    raise _unsaved_error(store, configs[i], ds, exc, report) from exc
            results[i] = ds
            report.computed += 1
            report.computed_indices.append(i)
            raise_if_terminated()  # a SIGTERM that a destructor swallowed still stops the run
    return results


def _unsaved_error(store, config, ds, exc, report):
    """The StoreWriteError of a failed save, naming its cause, after keeping the unit."""
    from infocontrol.results import StoreWriteError, keep_unsaved

    if getattr(exc, "reason", ""):  # the store's StoreWriteError named the real cause
        why = exc.reason
    else:
        why = f"{type(exc).__name__}: {getattr(exc, 'strerror', None) or exc}"
    try:
        kept = keep_unsaved(config, ds, code=store.code)
    except Exception as second:
        message = (
            f"Saving a unit to the 'store' directory {store.directory} failed ({why}), and so "
            f"did keeping it in a temporary directory ({second}); run stopped. The "
            f"{report.computed} unit(s) saved before are in the store."
        )
    else:
        report.unsaved = str(kept)
        message = (
            f"Saving a unit to the 'store' directory {store.directory} failed ({why}); run "
            f"stopped. The unit just computed is kept in {kept} (with its .sha256): copy both "
            f"into the store once it is writable, and rerun. The {report.computed} unit(s) "
            f"saved before are in the store."
        )
    error = StoreWriteError(message)
    error.errno = getattr(exc, "errno", None)
    error.strerror = getattr(exc, "strerror", None) or why
    return error
