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
import os
from collections.abc import Callable, Iterator, Sequence

import cloudpickle
from tqdm.auto import tqdm

from infocontrol._validation import check_int

__all__ = ["map_units", "resolve_executor", "run_units"]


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
        return cf.ProcessPoolExecutor(max_workers=workers), True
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
        Pending units are cancelled and the own pool is shut down without waiting.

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
            pool.shutdown(wait=clean, cancel_futures=not clean)


def run_units(
    fn: Callable,
    configs: Sequence[dict],
    *,
    store=None,
    executor=None,
    n_jobs: int | None = None,
    progress: bool = True,
    desc: str = "units",
) -> list:
    """``[fn(config) for config in configs]`` through :func:`map_units`, resumable with a store.

    ``fn`` maps a JSON-like configuration (with its own seed) to an ``xarray.Dataset``. With
    ``store`` (a :class:`infocontrol.results.UnitStore` or a directory), units already stored
    under their configuration are loaded instead of run, and each finished unit is saved as
    soon as it arrives, by this process (workers need no access to the directory). Returns the
    datasets in the order of ``configs``.
    """
    from infocontrol.results import UnitStore

    if store is not None and not isinstance(store, UnitStore):
        store = UnitStore(store)
    results: list = [None] * len(configs)
    todo = []
    for i, config in enumerate(configs):
        if store is not None and config in store:
            results[i] = store.load(config)
        else:
            todo.append(i)
    pending = [configs[i] for i in todo]
    for j, ds in map_units(
        fn, pending, executor=executor, n_jobs=n_jobs, progress=progress, desc=desc
    ):
        i = todo[j]
        if store is not None:
            store.save(configs[i], ds)
        results[i] = ds
    return results
