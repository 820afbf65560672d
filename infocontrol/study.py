"""A study engine: grids of independent seeded units, stored as they finish, run anywhere.

A *study* is a list of units of work, each a JSON-like configuration dict that holds everything
its result depends on (parameters and seed key), mapped by a function of one unit to an
``xarray.Dataset``. This module turns such a list into finished, verified results:

- :func:`grid` declares units as a product of axes (action sets x runs x ...);
- :func:`unit_seed` gives each unit its ``SeedSequence`` from a key, independent of how many
  other units exist (adding runs or action sets never changes a finished unit);
- :func:`run_study` runs the units through any ``concurrent.futures.Executor`` (a local process
  pool, Dask, or serially), stores each one as soon as it finishes in a
  :class:`~infocontrol.results.UnitStore` (atomic, digest-verified, resumable), and records
  every invocation in ``runs.jsonl``;
- :func:`combine` assembles finished units into one dataset;
- :func:`correlation_over_runs`, :func:`pooled_spearman` and :func:`holm` are the rank
  statistics of a study that compares predictors of an outcome across items and domains, with
  uncertainty from resampling the runs behind every item; :func:`hierarchical_spearman`
  resamples the items as well;
- :func:`config_parser` builds a command line from a dataclass of settings and its presets.

Nothing here knows a domain: ``examples/reproduce_table1.py`` and
``examples/validation_study.py`` are two studies on this engine.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib.util
import inspect
import itertools
import math
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import xarray as xr
from scipy import stats

from infocontrol._digest import code_digest
from infocontrol._validation import check_float, check_int
from infocontrol.ranking import _in_chunks, _kendall_rows, _spearman_rows, permutation_rows

__all__ = [
    "ConfigParser",
    "StudyRun",
    "code_digest",
    "combine",
    "config_parser",
    "correlation_over_runs",
    "executor_name",
    "grid",
    "hierarchical_spearman",
    "holm",
    "make_executor",
    "pooled_spearman",
    "ranks",
    "run_study",
    "sem",
    "split_half_reliability",
    "unit_seed",
    "writable_directory",
]


# --------------------------------------------------------------------------------------------
# Declaring units
# --------------------------------------------------------------------------------------------
def unit_seed(root: int, *key: int) -> np.random.SeedSequence:
    """The ``SeedSequence`` reached by spawning along ``key`` from ``SeedSequence(root)``.

    ``SeedSequence(root).spawn(n)[i]`` is ``SeedSequence(root, spawn_key=(i,))``, and nested
    spawns append to the key; building the sequence from the key makes a unit's seed depend on
    its key alone, never on how many units the study has or in which order they run.

    Parameters
    ----------
    root : int
        The study's root seed (>= 0).
    *key : int
        The unit's spawn key, e.g. ``(kind, domain, run)``. Leave out what should share random
        numbers: a key without the action set gives run r of every action set the same stream
        (common random numbers, which sharpen comparisons between action sets).

    Returns
    -------
    numpy.random.SeedSequence

    Examples
    --------
    >>> from infocontrol.study import unit_seed
    >>> import numpy as np
    >>> spawned = np.random.SeedSequence(7).spawn(2)[1].spawn(3)[2]
    >>> bool((unit_seed(7, 1, 2).generate_state(2) == spawned.generate_state(2)).all())
    True
    """
    root = check_int(root, "root", low=0, owner="unit_seed")
    key = tuple(check_int(k, "key", low=0, owner="unit_seed") for k in key)
    return np.random.SeedSequence(root, spawn_key=key)


def grid(kind: str, axes: dict, **fixed) -> list[dict]:
    """Units of one kind: the product of ``axes`` (the last axis varies fastest), each with the
    ``fixed`` fields.

    Parameters
    ----------
    kind : str
        Stored in every unit as ``"kind"`` (the unit function dispatches on it).
    axes : dict of str -> sequence
        Field name -> values, e.g. ``{"run": range(10), "action_set": ["a", "b"]}``.
    **fixed
        Fields shared by every unit (parameters, the results version, ...). They become part of
        each unit's key in the store, so a unit is reused only if nothing it depends on changed.

    Returns
    -------
    list of dict

    Raises
    ------
    ValueError
        An axis shares a name with a fixed field or is ``"kind"``, or an axis is empty.

    Examples
    --------
    >>> from infocontrol.study import grid
    >>> units = grid("learn", {"run": range(2), "frame": ["a", "b"]}, steps=10)
    >>> len(units), units[1]
    (4, {'kind': 'learn', 'steps': 10, 'run': 0, 'frame': 'b'})
    """
    names = list(axes)
    clash = set(names) & (set(fixed) | {"kind"})
    if clash:
        raise ValueError(
            "The 'axes' parameter of grid must not repeat a fixed field or 'kind'; "
            f"got {sorted(clash)}."
        )
    values = [list(v) for v in axes.values()]
    empty = [n for n, v in zip(names, values, strict=True) if not v]
    if empty:
        raise ValueError(f"The 'axes' parameter of grid has empty axes: {empty}.")
    return [
        {"kind": kind, **fixed, **dict(zip(names, combo, strict=True))}
        for combo in itertools.product(*values)
    ]


# --------------------------------------------------------------------------------------------
# Running units
# --------------------------------------------------------------------------------------------
def make_executor(
    stack: ExitStack, *, jobs: int | None = None, dask: str = "", dask_local: int = 0
):
    """The executor of a study run, entered into ``stack`` (closed when the stack closes).

    Parameters
    ----------
    stack : contextlib.ExitStack
        Owns the Dask client or cluster, if any.
    jobs : int, optional
        Local worker processes; 1 runs in this process; None: all cores.
    dask : str
        Address of a Dask scheduler (``tcp://host:8786``); needs the ``distributed`` extra.
    dask_local : int
        Start a local Dask cluster with this many single-threaded worker processes.

    Returns
    -------
    None, "serial" or concurrent.futures.Executor
        What :func:`run_study` takes as ``executor``.

    Raises
    ------
    ImportError
        Dask was asked for but is not installed (the message says how to install it).
    """
    if dask or dask_local:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # the optional extra
            raise ImportError(
                "Dask executors need the optional extra: pip install -e '.[distributed]'"
            ) from exc
        if dask:
            client = stack.enter_context(Client(dask))
        else:
            cluster = stack.enter_context(
                LocalCluster(n_workers=dask_local, threads_per_worker=1, processes=True)
            )
            client = stack.enter_context(Client(cluster))
        return client.get_executor()
    if jobs == 1:
        return "serial"
    return None  # run_units' default: a local process pool over `jobs` (or all) cores


def executor_name(*, jobs: int | None = None, dask: str = "", dask_local: int = 0) -> str:
    """How :func:`make_executor` runs, in words (for logs)."""
    if dask:
        return f"dask {dask}"
    if dask_local:
        return f"dask-local {dask_local}"
    return "serial" if jobs == 1 else f"process pool ({jobs or 'all'} cores)"


@dataclass
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    results : list
        One dataset per unit, in the order of the units; ``None`` where a unit is neither
        stored nor selected.
    complete : bool
        Whether every unit (selected or not) is finished and verified.
    missing : int
        Units neither stored nor computed.
    reused, computed : int
        Units loaded from the store, and computed (and saved) by this call.
    computed_indices : list of int
        Positions of the units computed by this call.
    quarantined : list
        (path, reason) of stored units that failed their check and were recomputed.
    wall_time : float
        Seconds of this call.
    outputs : object
        What ``finish`` returned (None without ``finish``, or if the study is incomplete).
    """

    results: list
    complete: bool
    missing: int
    reused: int
    computed: int
    computed_indices: list = field(default_factory=list)
    quarantined: list = field(default_factory=list)
    wall_time: float = 0.0
    outputs: object = None


def _ship_by_value(fn) -> None:
    """Workers import ``fn`` by module name; a script loaded from a path under a name that
    import cannot find travels by value instead (cloudpickle)."""
    name = getattr(fn, "__module__", None)
    module = sys.modules.get(name) if name else None
    if module is None or name == "__main__":
        return  # __main__ is pickled by value already
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is None or spec.origin != getattr(module, "__file__", None):
        import cloudpickle

        cloudpickle.register_pickle_by_value(module)


def run_study(
    fn: Callable,
    units: Sequence[dict],
    out,
    *,
    select: Callable[[dict], bool] | None = None,
    executor=None,
    n_jobs: int | None = None,
    progress: bool = True,
    log: dict | None = None,
    desc: str = "units",
    note: str = "",
    finish: Callable | None = None,
    version: str | int | None = None,
    warm_up: Callable | None = None,
) -> StudyRun:
    """Run (or resume) a study: ``fn(unit)`` for every unit not yet stored under ``out``.

    Parameters
    ----------
    fn : callable
        Unit (a JSON-like dict) -> ``xarray.Dataset``. Depends on the unit alone (its seed comes
        from the unit, e.g. via :func:`unit_seed`), so results never depend on order, worker or
        executor.
    units : sequence of dict
        The whole study (see :func:`grid`). Its size and the stored count go into the log.
    out : str or path-like
        The study's directory: finished units in ``out/units`` (a
        :class:`~infocontrol.results.UnitStore`), one line per invocation in ``out/runs.jsonl``.
    select : callable, optional
        Run only the units for which ``select(unit)`` is true (e.g. one kind); the others are
        loaded if stored.
    executor : None, "serial", concurrent.futures.Executor or callable
        As in :func:`infocontrol._parallel.map_units`: None is a local process pool over
        ``n_jobs`` (or all) cores, ``"serial"`` this process. A callable takes an
        ``ExitStack`` and returns one of these (e.g. ``functools.partial(make_executor,
        dask_local=2)``): it is opened inside this call, so that starting a cluster is timed and
        a failure to start it is logged, and closed when the units are done.
    n_jobs : int, optional
        Workers of the default local pool.
    progress : bool, default=True
        A progress bar over the units to compute.
    log : dict, optional
        Extra fields of this invocation's ``runs.jsonl`` line (scale, seed, executor, ...).
    desc : str
        Label of the progress bar.
    note : str
        Appended to the header line printed with ``progress`` (e.g. the seed and scale).
    finish : callable, optional
        ``finish(run)`` (with the :class:`StudyRun`) writes the study's final outputs into
        ``out`` once every unit is stored and verified. It runs inside this invocation's record
        (a failure there is logged as failed, never as finished) and under
        :func:`~infocontrol.results.output_lock` (one process at a time); write each file with
        :func:`~infocontrol.results.atomic_write` so that it appears whole or not at all. Its
        return value is the run's ``outputs``.
    version : str or int, optional
        Your label of the code, part of every unit's identity with the digest of ``fn`` (see
        Notes): change it when something the digest cannot see changed.
    warm_up : callable, optional
        ``warm_up()`` is called in this process before the progress bar starts, once some unit
        is to be computed (never when all are stored): e.g. a tiny call of the units' numba
        kernels, so that their first compilation does not make the bar predict hours for a run
        of minutes. Workers then load the kernels from numba's disk cache (``cache=True``).

    Returns
    -------
    StudyRun

    Raises
    ------
    TypeError
        ``fn`` or ``select`` is not callable, a unit is not a dict, or ``version`` is not
        None, a str or an int.
    infocontrol.results.StoreWriteError
        ``out`` cannot be written (checked before any unit runs), or a save failed mid-run (the
        just-computed unit is kept in a temporary store named in the message).
    KeyboardInterrupt
        Ctrl-C, or SIGTERM (as ``infocontrol._longrun.Terminated``, from the first stored unit
        verified to the last output written); finished units are kept and the invocation is
        recorded in ``runs.jsonl`` with its status.

    Notes
    -----
    A stored unit is used only if its bytes match its digest; one that does not is moved to
    ``out/units/quarantine/``, reported in one ``StoreWarning`` and recomputed. Running the
    same command again after an interruption computes only what is missing.

    A unit's identity is its configuration (its key in the store) *and* the code that
    computes it: :func:`code_digest` of ``fn`` and ``version``, recorded in every unit's digest
    sidecar (and in ``runs.jsonl`` as ``unit_code``). A stored unit made by other code (another
    digest, or none: a store written before digests of code) is not reused: it is reported
    ("made by other code", "made by unknown code") in the ``StoreWarning``, moved to the
    quarantine and recomputed. The digest sees ``fn``'s own code, recursively, and the
    functions of ``fn``'s module that it calls; it cannot see a change inside a library
    function that ``fn`` calls (``infocontrol.random_walk``, say), nor files the unit reads:
    for that, bump ``version``, and recompute stored units with today's code and compare them
    (``paper/verify_units.py`` does so for the committed studies). To keep stored units after a
    change known to alter no result (a refactor, once a sample recomputes identically), stamp
    them before the rerun: ``UnitStore(out / "units").stamp_code(code_digest(fn,
    version=version))`` (``paper/stamp_units.py`` does so for the committed stores).

    Several processes may run one study into one ``out`` at once: each leaves the others'
    temporary files alone (only those of dead processes are removed), a unit saved by both is
    stored once and verifies, and their ``finish`` calls take turns. If ``runs.jsonl`` cannot
    be written (a full or read-only disk), the same line goes to stderr and the run's own
    error (e.g. the :class:`~infocontrol.results.StoreWriteError` naming the full disk)
    propagates unchanged.

    Examples
    --------
    >>> import tempfile, xarray as xr
    >>> from infocontrol.study import grid, run_study
    >>> units = grid("square", {"x": [1, 2, 3]})
    >>> fn = lambda u: xr.Dataset({"y": ("x", [u["x"] ** 2])}, coords={"x": [u["x"]]})
    >>> out = tempfile.mkdtemp()
    >>> first = run_study(fn, units, out, executor="serial", progress=False)
    >>> again = run_study(fn, units, out, executor="serial", progress=False)
    >>> first.computed, again.computed, again.reused, again.complete
    (3, 0, 3, True)
    """
    from infocontrol import _parallel
    from infocontrol._longrun import RunLog, raise_on_sigterm
    from infocontrol.results import (
        StoreWriteError,
        UnitStore,
        clean_temporary,
        output_lock,
        unwritable_reason,
    )

    owner = "run_study"
    if not callable(fn):
        raise TypeError(f"The 'fn' parameter of {owner} must be callable. Got {fn!r} instead.")
    if select is not None and not callable(select):
        raise TypeError(f"The 'select' parameter of {owner} must be callable or None.")
    units = list(units)
    bad = next((u for u in units if not isinstance(u, dict)), None)
    if bad is not None:
        raise TypeError(
            f"The 'units' parameter of {owner} must be a sequence of dicts (JSON-like unit "
            f"configurations). Got an element {bad!r} of type {type(bad).__name__} instead."
        )
    if n_jobs is not None:
        n_jobs = check_int(n_jobs, "n_jobs", low=1, owner=owner)
    if finish is not None and not callable(finish):
        raise TypeError(f"The 'finish' parameter of {owner} must be callable or None.")
    if version is not None and (isinstance(version, bool) or not isinstance(version, (str, int))):
        raise TypeError(
            f"The 'version' parameter of {owner} must be None, a str or an int. "
            f"Got {version!r} of type {type(version).__name__} instead."
        )
    code = code_digest(fn, version=version)  # part of every unit's identity (see Notes)
    _ship_by_value(fn)
    out = Path(out)
    reason = unwritable_reason(out)  # before UnitStore makes any directory
    if reason:
        raise StoreWriteError(f"The 'out' directory of {owner} {out} {reason}.")
    store = UnitStore(out / "units", code=code)
    store.check_writable("out")
    chosen = [i for i, u in enumerate(units) if select is None or select(u)]

    def n_verified():  # units that load and verify: a damaged file is not "stored"
        return sum(store.check(u) == "ok" for u in units)

    report = _parallel.RunReport()
    runlog = RunLog(
        out / "runs.jsonl",
        **(log or {}),
        units=len(units),
        unit_code=code,
        units_stored_before=None,  # set once counted: a signal may come while counting
        units_stored_after=n_verified,
        units_computed=lambda: report.computed,
        units_quarantined=lambda: len(report.quarantined),
    )
    t0 = time.perf_counter()
    # Recorded from here to the last output: verifying a large store on resume takes a while,
    # and SIGTERM then must end in a runs.jsonl line as it does while units run.
    with raise_on_sigterm(), runlog, ExitStack() as stack:
        # Only the temporary files of dead processes: another run may be saving into `out`.
        clean_temporary(store.directory)
        clean_temporary(out)
        n_before = n_verified()
        runlog.update(units_stored_before=n_before)
        if progress:
            head = f"{len(units)} units ({n_before} already in {store.directory})"
            print(head + (f", {note}" if note else ""), file=sys.stderr)
        if callable(executor) and not isinstance(executor, Executor):
            executor = executor(stack)
        done = _parallel.run_units(
            fn,
            [units[i] for i in chosen],
            store=store,
            executor=executor,
            n_jobs=n_jobs,
            progress=progress,
            desc=desc,
            report=report,
            warm_up=warm_up,
        )
        stack.close()  # the executor (a Dask cluster) is not needed to assemble the results
        results: list = [None] * len(units)
        for i, ds in zip(chosen, done, strict=True):
            results[i] = ds
        for i, u in enumerate(units):
            if results[i] is None and store.check(u) == "ok":
                results[i] = store.load(u)
        missing = sum(r is None for r in results)
        run = StudyRun(
            results=results,
            complete=missing == 0,
            missing=missing,
            reused=report.reused,
            computed=report.computed,
            computed_indices=[chosen[j] for j in report.computed_indices],
            quarantined=list(report.quarantined),
        )
        if finish is not None and run.complete:
            with output_lock(out):  # two runs finishing on one `out` take turns
                run.outputs = finish(run)
        run.wall_time = time.perf_counter() - t0
    return run


def combine(datasets, *, order: dict | None = None, attrs: dict | None = None) -> xr.Dataset:
    """Finished units -> one dataset, sorted by ``run`` and reindexed to ``order``.

    Parameters
    ----------
    datasets : iterable of xarray.Dataset
        Units with disjoint coordinates (e.g. one per (action set, run)).
    order : dict of str -> sequence, optional
        Dimension -> labels, in the order wanted (missing labels become NaN).
    attrs : dict, optional
        Attributes of the result (the units' own are dropped).

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    ValueError
        No datasets.

    Examples
    --------
    >>> import xarray as xr
    >>> from infocontrol.study import combine
    >>> parts = [xr.Dataset({"m": (("item", "run"), [[v]])}, coords={"item": [i], "run": [r]})
    ...          for (i, r, v) in [("b", 1, 4.0), ("a", 0, 1.0), ("b", 0, 3.0), ("a", 1, 2.0)]]
    >>> combine(parts, order={"item": ["b", "a"]})["m"].values.tolist()
    [[3.0, 4.0], [1.0, 2.0]]
    """
    datasets = list(datasets)
    if not datasets:
        raise ValueError("The 'datasets' parameter of combine must hold at least one dataset.")
    # xarray's present defaults, spelled out (they are announced to change).
    ds = xr.combine_by_coords(
        datasets, data_vars="all", coords="different", compat="no_conflicts", join="outer",
        combine_attrs="drop",
    )  # fmt: skip
    if "run" in ds.dims:
        ds = ds.sortby("run")
    if order:
        ds = ds.reindex({k: list(v) for k, v in order.items()})
    ds.attrs = dict(attrs or {})
    return ds


# --------------------------------------------------------------------------------------------
# Summaries and rank statistics
# --------------------------------------------------------------------------------------------
def sem(da: xr.DataArray, dim: str = "run") -> xr.DataArray:
    """Standard error of the mean over ``dim`` (ddof 1; NaN with a single run).

    Examples
    --------
    >>> import xarray as xr
    >>> from infocontrol.study import sem
    >>> float(sem(xr.DataArray([1.0, 2.0, 3.0, 4.0], dims="run")))
    0.6454972243679028
    """
    if dim not in da.dims:
        raise ValueError(f"The 'dim' parameter of sem must be one of {da.dims}. Got {dim!r}.")
    n = da.sizes[dim]
    return da.std(dim, ddof=1) / np.sqrt(n) if n > 1 else da.mean(dim) * np.nan


def ranks(values) -> np.ndarray:
    """Ranks with 1 = largest (ties broken by position, stably).

    Examples
    --------
    >>> from infocontrol.study import ranks
    >>> ranks([0.5, 2.0, 0.5, 1.0]).tolist()
    [3, 1, 4, 2]
    """
    values = np.asarray(values)
    if values.ndim != 1:
        raise ValueError(f"The 'values' parameter of ranks must be 1-D. Got shape {values.shape}.")
    order = np.argsort(-values, kind="stable")
    out = np.empty(len(values), dtype=np.int64)
    out[order] = np.arange(1, len(values) + 1)
    return out


def _spearman(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho of paired rows (ties averaged); NaN where a row is constant."""
    return _spearman_rows(stats.rankdata(x, axis=-1), stats.rankdata(y, axis=-1))


def _resampled_means(values: np.ndarray, n_bootstrap: int, gen: np.random.Generator) -> np.ndarray:
    """(n_bootstrap, n_items) means of each item's runs resampled with replacement."""
    n_items, n_runs = values.shape
    idx = gen.integers(0, n_runs, size=(n_bootstrap, n_items, n_runs))
    return np.take_along_axis(values[None, :, :], idx, axis=2).mean(axis=2)


def _check_runs(values, name: str, owner: str) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] < 1:
        raise ValueError(
            f"The '{name}' parameter of {owner} must be a 2-D array (items, runs); "
            f"got shape {v.shape}."
        )
    if not np.all(np.isfinite(v)):
        raise ValueError(f"The '{name}' parameter of {owner} contains NaN or infinite values.")
    return v


@dataclass(frozen=True)
class RunCorrelation:
    """Result of :func:`correlation_over_runs` (see there)."""

    spearman: float
    kendall: float
    spearman_ci: tuple
    kendall_ci: tuple
    p_two_sided: float
    p_greater: float
    exact: bool
    n: int
    bootstrap: np.ndarray = field(repr=False)


def correlation_over_runs(
    predictor,
    outcome,
    *,
    n_bootstrap: int = 2000,
    n_permutations: int = 100_000,
    confidence: float = 0.95,
    rng=None,
) -> RunCorrelation:
    """Rank agreement of a predictor with an outcome over items, each measured in runs.

    Parameters
    ----------
    predictor : array_like of shape (n_items, n_runs_predictor)
        E.g. the M estimate of each action set in each of its independent MI runs.
    outcome : array_like of shape (n_items, n_runs_outcome)
        E.g. the learning metric of each action set in each learning run.
    n_bootstrap : int, default=2000
        Replicates of the intervals: the runs of every item are resampled with replacement
        (predictor and outcome runs independently) and the correlation of the resampled means
        recomputed. 0: no intervals.
    n_permutations : int, default=100000
        Random permutations for the p-values when n_items > 9 (below, all n! are enumerated).
    confidence : float, default=0.95
        Coverage of the percentile intervals.
    rng : None, int, SeedSequence or Generator

    Returns
    -------
    RunCorrelation
        ``spearman`` and ``kendall`` (tau-b) of the item means; their bootstrap intervals;
        ``p_two_sided`` (|rho| at least the observed) and ``p_greater`` (rho at least the
        observed; the test of a positive association) from permuting the items' pairing;
        ``exact``; ``n`` items; ``bootstrap`` (the Spearman replicates, NaN where a resample is
        constant, for pooling across domains with :func:`pooled_spearman`).

    Raises
    ------
    ValueError
        Different numbers of items, fewer than 3 items, NaN or infinite values, or a predictor
        or outcome constant over items (its ranking is undefined).

    Notes
    -----
    The bootstrap interval says how much the correlation moves with other runs of the same
    items (measurement noise), not with other items; the permutation p-value asks whether the
    pairing of these items is better than chance. Cost O(n_bootstrap n_items n_runs) plus
    O(n! n^2) for the exact p-values (n <= 9).

    Examples
    --------
    >>> import numpy as np
    >>> from infocontrol.study import correlation_over_runs
    >>> rng = np.random.default_rng(0)
    >>> truth = np.arange(6.0)
    >>> pred = truth[:, None] + 0.1 * rng.standard_normal((6, 5))
    >>> learn = 10 * truth[:, None] + rng.standard_normal((6, 4))
    >>> rc = correlation_over_runs(pred, learn, n_bootstrap=200, rng=1)
    >>> rc.spearman, rc.exact, round(rc.p_greater, 4)
    (1.0, True, 0.0014)
    """
    owner = "correlation_over_runs"
    x = _check_runs(predictor, "predictor", owner)
    y = _check_runs(outcome, "outcome", owner)
    if x.shape[0] != y.shape[0]:
        raise ValueError(
            f"The 'predictor' and 'outcome' parameters of {owner} must have the same number of "
            f"items (rows); got {x.shape[0]} and {y.shape[0]}."
        )
    n = x.shape[0]
    if n < 3:
        raise ValueError(f"At least 3 items are needed for a rank correlation; got {n}.")
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0, owner=owner)
    n_permutations = check_int(n_permutations, "n_permutations", low=1, owner=owner)
    confidence = check_float(
        confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True, owner=owner
    )
    from infocontrol._random import as_generator

    gen = as_generator(rng, owner)
    mx, my = x.mean(axis=1), y.mean(axis=1)
    for name, v in (("predictor", mx), ("outcome", my)):
        if np.all(v == v[0]):
            raise ValueError(f"The '{name}' of {owner} is constant over items: no ranking.")
    rho = float(stats.spearmanr(mx, my).statistic)
    tau = float(stats.kendalltau(mx, my).statistic)

    exact, perms = permutation_rows(n, n_permutations, gen)
    chunk = max(1, 2_000_000 // (n * n))
    rx, ry = stats.rankdata(mx), stats.rankdata(my)
    null = _in_chunks(_spearman_rows, np.broadcast_to(rx, perms.shape), ry[perms], chunk)
    eps = 1e-12  # pairings that tie the observed value count as extreme
    p_two = float(np.mean(np.abs(null) >= abs(rho) - eps))
    p_greater = float(np.mean(null >= rho - eps))
    if not exact:  # the observed pairing is one of the permutations: never p = 0
        p_two = (p_two * len(perms) + 1) / (len(perms) + 1)
        p_greater = (p_greater * len(perms) + 1) / (len(perms) + 1)

    alpha = (1.0 - confidence) / 2.0
    rho_ci = tau_ci = (math.nan, math.nan)
    boot = np.full(n_bootstrap, np.nan)
    if n_bootstrap:
        bx, by = _resampled_means(x, n_bootstrap, gen), _resampled_means(y, n_bootstrap, gen)
        boot = _in_chunks(_spearman, bx, by, chunk)
        tau_b = _in_chunks(_kendall_rows, bx, by, chunk)
        ok = np.isfinite(boot) & np.isfinite(tau_b)
        if ok.any():
            rho_ci = tuple(float(q) for q in np.quantile(boot[ok], [alpha, 1 - alpha]))
            tau_ci = tuple(float(q) for q in np.quantile(tau_b[ok], [alpha, 1 - alpha]))
    return RunCorrelation(rho, tau, rho_ci, tau_ci, p_two, p_greater, exact, n, boot)


class HierarchicalSpearman(NamedTuple):
    """Result of :func:`hierarchical_spearman` (see there); unpacks as ``rho, ci, replicates``."""

    spearman: float
    ci: tuple
    bootstrap: np.ndarray


def hierarchical_spearman(
    predictor,
    outcome,
    *,
    n_bootstrap: int = 2000,
    confidence: float = 0.95,
    rng=None,
) -> HierarchicalSpearman:
    """Spearman of the items' means, with an interval that resamples the items and their runs.

    Parameters
    ----------
    predictor : array_like of shape (n_items, n_runs_predictor)
        E.g. the M estimate of each action set in each of its independent MI runs.
    outcome : array_like of shape (n_items, n_runs_outcome)
        E.g. the learning metric of each action set in each learning run.
    n_bootstrap : int, default=2000
        Replicates of a two-level bootstrap: draw n_items items with replacement, then, within
        each drawn item, its predictor runs and its outcome runs (independently) with
        replacement, and recompute the Spearman of the resampled means.
    confidence : float, default=0.95
        Coverage of the percentile interval.
    rng : None, int, SeedSequence or Generator
        The items are drawn first, then the outcome runs, then the predictor runs: two
        predictors of the same items and outcome given the same seed share their resampled
        items and outcome runs (paired replicates).

    Returns
    -------
    HierarchicalSpearman
        A named tuple ``(spearman, ci, bootstrap)``: the Spearman rho of the item means (NaN if
        either is constant over items); the percentile interval of the replicates that are
        defined (NaN if none is); the ``n_bootstrap`` replicates, NaN where a resample is
        constant (e.g. one item drawn n_items times), for pooling across domains by averaging.

    Raises
    ------
    ValueError
        Arrays that are not 2-D, different numbers of items, fewer than 3 items, NaN or
        infinite values, ``n_bootstrap`` < 1 or ``confidence`` outside (0, 1).
    TypeError
        A non-integer ``n_bootstrap`` or an ``rng`` that is not a seed.

    See Also
    --------
    correlation_over_runs : the same rho with an interval over runs only, and p-values.

    Notes
    -----
    The interval of :func:`correlation_over_runs` says how much the correlation moves with
    other runs of the same items (measurement noise); this one also says how much it moves with
    other items of the same kind, so it is wider, and much wider with few items. A duplicated
    item ties with itself in both rankings. The interval is descriptive: there is no p-value.
    Time and memory O(n_bootstrap n_items (n_runs_predictor + n_runs_outcome)).

    Examples
    --------
    >>> import numpy as np
    >>> from infocontrol.study import hierarchical_spearman
    >>> x = np.arange(5.0)[:, None] + np.zeros((5, 3))       # runs identical within an item
    >>> rho, ci, _ = hierarchical_spearman(x, x[:, :2], n_bootstrap=200, rng=0)
    >>> rho, ci
    (1.0, (1.0, 1.0))
    >>> y = np.array([1.0, 3.0, 2.0, 5.0, 4.0])[:, None] + np.zeros((5, 2))
    >>> res = hierarchical_spearman(x, y, n_bootstrap=200, rng=0)
    >>> res.spearman, res.ci[0] < res.spearman <= res.ci[1], res.bootstrap.shape
    (0.8, True, (200,))
    """
    owner = "hierarchical_spearman"
    x = _check_runs(predictor, "predictor", owner)
    y = _check_runs(outcome, "outcome", owner)
    if x.shape[0] != y.shape[0]:
        raise ValueError(
            f"The 'predictor' and 'outcome' parameters of {owner} must have the same number of "
            f"items (rows); got {x.shape[0]} and {y.shape[0]}."
        )
    n = x.shape[0]
    if n < 3:
        raise ValueError(f"At least 3 items are needed for a rank correlation; got {n}.")
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=1, owner=owner)
    confidence = check_float(
        confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True, owner=owner
    )
    from infocontrol._random import as_generator

    gen = as_generator(rng, owner)
    items = gen.integers(n, size=(n_bootstrap, n))
    ry = gen.integers(y.shape[1], size=(n_bootstrap, n, y.shape[1]))
    rx = gen.integers(x.shape[1], size=(n_bootstrap, n, x.shape[1]))
    by = y[items[..., None], ry].mean(-1)
    bx = x[items[..., None], rx].mean(-1)
    rho = float(_spearman(x.mean(1)[None], y.mean(1)[None])[0])
    reps = _spearman(bx, by)
    ok = reps[np.isfinite(reps)]
    alpha = (1.0 - confidence) / 2.0
    ci = (
        tuple(float(q) for q in np.quantile(ok, [alpha, 1 - alpha])) if ok.size else (math.nan,) * 2
    )
    return HierarchicalSpearman(rho, ci, reps)


class SplitHalf(NamedTuple):
    """Result of :func:`split_half_reliability` (see there); unpacks as ``reliability, splits``."""

    reliability: float
    splits: np.ndarray


def split_half_reliability(runs, *, n_splits: int = 200, rng=None) -> SplitHalf:
    """How reliably a metric measured in runs ranks its items: the split-half reliability.

    Parameters
    ----------
    runs : array_like of shape (n_items, n_runs)
        E.g. the learning metric of each action set in each of its learning runs.
    n_splits : int, default=200
        Random splits of the runs into two halves (the first ``n_runs // 2`` of a random
        permutation, and the rest), the same split for every item.
    rng : None, int, SeedSequence or Generator
        A Generator is drawn from in place: one ``permutation(n_runs)`` per split.

    Returns
    -------
    SplitHalf
        ``reliability``: the mean over splits of 2 r / (1 + r), where r is Spearman's rho
        between the two halves' item means (the Spearman-Brown correction from half to all of
        the runs); ``splits``: the corrected value of each split, NaN where a half is
        constant over the items or r = -1. ``reliability`` is NaN if no split is defined.

    Raises
    ------
    ValueError
        Not a 2-D array, NaN or infinite values, fewer than 3 items or 2 runs, ``n_splits``
        below 1.
    TypeError
        A non-integer ``n_splits`` or an ``rng`` that is not a seed.

    See Also
    --------
    correlation_over_runs, hierarchical_spearman

    Notes
    -----
    The ceiling of a predictor of learning: no predictor can rank items more consistently with
    a learning metric than the metric's own runs rank them with each other (up to noise), and
    two learners' agreement says how much of the ranking belongs to the items rather than to
    one learner. Time O(n_splits n_items n_runs).

    Examples
    --------
    >>> import numpy as np
    >>> from infocontrol.study import split_half_reliability
    >>> rng = np.random.default_rng(0)
    >>> signal = np.arange(10.0)[:, None] + 0.1 * rng.standard_normal((10, 6))
    >>> round(split_half_reliability(signal, n_splits=50, rng=1).reliability, 2)
    1.0
    >>> noise = rng.standard_normal((30, 10))            # no item differs from another
    >>> round(split_half_reliability(noise, n_splits=50, rng=1).reliability, 2)
    -0.01
    """
    owner = "split_half_reliability"
    y = _check_runs(runs, "runs", owner)
    if y.shape[0] < 3:
        raise ValueError(
            f"The 'runs' parameter of {owner} needs at least 3 items (rows) for a rank "
            f"correlation; got {y.shape[0]}."
        )
    if y.shape[1] < 2:
        raise ValueError(
            f"The 'runs' parameter of {owner} needs at least 2 runs per item (columns) to "
            f"split; got {y.shape[1]}."
        )
    n_splits = check_int(n_splits, "n_splits", low=1, owner=owner)
    from infocontrol._random import as_generator

    gen = as_generator(rng, owner)
    half = y.shape[1] // 2
    out = np.full(n_splits, np.nan)
    for k in range(n_splits):
        order = gen.permutation(y.shape[1])
        r = _spearman(y[:, order[:half]].mean(1)[None], y[:, order[half:]].mean(1)[None])[0]
        if np.isfinite(r) and r > -1:
            out[k] = 2 * r / (1 + r)
    ok = out[np.isfinite(out)]
    return SplitHalf(float(ok.mean()) if ok.size else math.nan, out)


@dataclass(frozen=True)
class PooledSpearman:
    """Result of :func:`pooled_spearman` (see there)."""

    mean: float
    ci: tuple
    p_greater: float
    per_domain: tuple
    n_domains: int
    bootstrap: np.ndarray = field(repr=False)


def pooled_spearman(
    domains: Sequence[tuple],
    *,
    n_bootstrap: int = 2000,
    n_permutations: int = 100_000,
    confidence: float = 0.95,
    rng=None,
) -> PooledSpearman:
    """The mean of within-domain Spearman correlations, with a stratified permutation test.

    Parameters
    ----------
    domains : sequence of (predictor, outcome)
        Per domain, arrays of shape (n_items, n_runs) as in :func:`correlation_over_runs`;
        items are compared only within their domain (M of a gridworld and of a robot are not
        on one scale).
    n_bootstrap : int, default=2000
        Replicates of the interval (runs resampled within every item of every domain).
    n_permutations : int, default=100000
        Permutations of the test: the pairing of items is permuted within each domain at once.
    confidence : float, default=0.95
    rng : None, int, SeedSequence or Generator

    Returns
    -------
    PooledSpearman
        ``mean`` (equal weights per domain), its bootstrap ``ci``, ``p_greater`` (one-sided:
        the fraction of stratified permutations whose mean is at least the observed one, the
        observed pairing included), ``per_domain`` rho, ``n_domains``, ``bootstrap`` replicates.

    Raises
    ------
    ValueError
        No domain, or a domain that :func:`correlation_over_runs` rejects.

    Examples
    --------
    >>> import numpy as np
    >>> from infocontrol.study import pooled_spearman
    >>> rng = np.random.default_rng(0)
    >>> noisy = lambda n: np.arange(n)[:, None] + 4 * rng.random((n, 3))
    >>> doms = [(noisy(n), noisy(n)) for n in (5, 6, 8)]
    >>> res = pooled_spearman(doms, n_bootstrap=100, n_permutations=2000, rng=1)
    >>> res.n_domains, round(res.mean, 2), res.p_greater < 0.01
    (3, 0.94, True)
    """
    owner = "pooled_spearman"
    domains = list(domains)
    if not domains:
        raise ValueError(f"The 'domains' parameter of {owner} must hold at least one domain.")
    n_permutations = check_int(n_permutations, "n_permutations", low=1, owner=owner)
    from infocontrol._random import as_generator

    gen = as_generator(rng, owner)
    seeds = gen.integers(0, 2**63, size=len(domains))
    per = [
        correlation_over_runs(
            x, y, n_bootstrap=n_bootstrap, n_permutations=1, confidence=confidence, rng=int(s)
        )
        for (x, y), s in zip(domains, seeds, strict=True)
    ]
    mean = float(np.mean([p.spearman for p in per]))
    null = np.zeros(n_permutations)
    for x, y in domains:
        rx = stats.rankdata(np.asarray(x, dtype=float).mean(axis=1))
        ry = stats.rankdata(np.asarray(y, dtype=float).mean(axis=1))
        perms = np.argsort(gen.random((n_permutations, len(rx))), axis=1)
        null += _in_chunks(_spearman_rows, np.broadcast_to(rx, perms.shape), ry[perms], 20_000)
    null /= len(domains)
    p = (np.sum(null >= mean - 1e-12) + 1) / (n_permutations + 1)
    boot = np.mean([p_.bootstrap for p_ in per], axis=0) if n_bootstrap else np.array([])
    alpha = (1.0 - confidence) / 2.0
    ok = boot[np.isfinite(boot)]
    ci = (
        tuple(float(q) for q in np.quantile(ok, [alpha, 1 - alpha])) if ok.size else (math.nan,) * 2
    )
    return PooledSpearman(mean, ci, float(p), tuple(p_.spearman for p_ in per), len(domains), boot)


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjustment of p-values (family-wise error), in the input's order.

    Examples
    --------
    >>> from infocontrol.study import holm
    >>> holm([0.01, 0.04, 0.03, 0.2]).tolist()
    [0.04, 0.09, 0.09, 0.2]
    """
    p = np.asarray(p_values, dtype=np.float64)
    if p.ndim != 1 or np.any(~np.isfinite(p)) or np.any((p < 0) | (p > 1)):
        raise ValueError("The 'p_values' parameter of holm must be a 1-D array in [0, 1].")
    m = p.size
    order = np.argsort(p, kind="stable")
    adjusted = np.maximum.accumulate((m - np.arange(m)) * p[order])
    out = np.empty(m)
    out[order] = np.minimum(adjusted, 1.0)
    return out


# --------------------------------------------------------------------------------------------
# Command lines from settings
# --------------------------------------------------------------------------------------------
def _field_docs(config_cls) -> dict:
    """The docstring under each field of a dataclass (read from the source, as Sphinx does)."""
    try:
        body = ast.parse(inspect.getsource(config_cls)).body[0].body
    except (OSError, TypeError):  # defined where there is no source (an interactive session)
        return {}
    docs = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(nxt, ast.Expr)
            and isinstance(getattr(nxt, "value", None), ast.Constant)
        ):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


def writable_directory(text: str) -> str:
    """An ``argparse`` type: a directory that is writable or can be created (nothing is made).

    Raises ``argparse.ArgumentTypeError`` saying why not (names a file, not writable, ...), so
    a bad output directory is a usage error before any work.

    Examples
    --------
    >>> import tempfile
    >>> from infocontrol.study import writable_directory
    >>> d = tempfile.mkdtemp()
    >>> writable_directory(d + "/new/sub") == d + "/new/sub"
    True
    """
    from infocontrol.results import unwritable_reason

    reason = unwritable_reason(text)
    if reason:
        raise argparse.ArgumentTypeError(f"{text} {reason}")
    return text


class ConfigParser(argparse.ArgumentParser):
    """The parser of :func:`config_parser`: an ``ArgumentParser`` that also builds the config."""

    def __init__(self, *args, config_types: dict | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.config_types = dict(config_types or {})

    def parse_config(self, make: Callable, argv=None):
        """``argv`` -> ``make(scale, **given)``, every bad value a usage error (exit 2, one line).

        Parameters
        ----------
        make : callable
            ``make(scale, **overrides)`` -> config; raises ValueError or TypeError naming the
            option for a bad value (its message becomes the usage error).
        argv : list of str, optional
            ``sys.argv[1:]`` if omitted.

        Returns
        -------
        The config. Options not given take the scale's values; a converter in ``types`` (of
        :func:`config_parser`) checks the scale's value of its field too, e.g. that the preset's
        output directory is writable.
        """
        args = vars(self.parse_args(argv))
        scale = args.pop("scale")
        given = {
            k: tuple(v) if isinstance(v, list) else v for k, v in args.items() if v is not None
        }
        try:
            cfg = make(scale, **given)
        except (TypeError, ValueError) as exc:  # e.g. --jobs -3, --frames world world
            self.error(str(exc))
        for name, convert in self.config_types.items():
            if name not in given:
                try:
                    convert(getattr(cfg, name))
                except (argparse.ArgumentTypeError, TypeError, ValueError) as exc:
                    self.error(f"argument --{name.replace('_', '-')}: {exc}")
        return cfg


def config_parser(
    config_cls,
    *,
    scales: Sequence[str],
    prog: str,
    description: str,
    choices: dict | None = None,
    types: dict | None = None,
    default_scale: str | None = None,
    default_label: str = "default",
) -> ConfigParser:
    """An ``argparse`` parser with ``--scale`` and one option per field of a settings dataclass.

    Each field ``name`` becomes ``--name`` (underscores as dashes) with the docstring written
    under the field as its help, and the default instance's value shown; booleans become
    ``--x/--no-x``, tuples take several values. Every option defaults to ``None`` ("take the
    scale's value"); :meth:`ConfigParser.parse_config` resolves the scale and the overrides.

    Parameters
    ----------
    config_cls : dataclass type
        Its default instance shows the values in ``--help``; a field named ``scale`` is skipped.
    scales : sequence of str
        Choices of ``--scale``.
    prog, description : str
    choices : dict, optional
        Field -> allowed values (argparse rejects others and lists them in ``--help``).
    types : dict, optional
        Field -> a converter for argparse (e.g. :func:`writable_directory`); it also checks the
        scale's value in :meth:`ConfigParser.parse_config`.
    default_scale : str, optional
        Default of ``--scale`` (the first of ``scales`` if omitted).
    default_label : str, default="default"
        How the help names the default instance's values, e.g. ``"quick"`` when they are the
        quick preset's: ``(quick: 5)``.

    Returns
    -------
    ConfigParser

    Raises
    ------
    SystemExit
        When parsing: a bad value, with a one-line usage error naming the option (exit 2).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> from infocontrol.study import config_parser
    >>> @dataclass
    ... class Settings:
    ...     runs: int = 2
    ...     '''Independent runs.'''
    >>> parser = config_parser(Settings, scales=["quick"], prog="x", description="demo")
    >>> vars(parser.parse_args(["--runs", "3"]))
    {'scale': 'quick', 'runs': 3}
    >>> parser.parse_config(lambda scale, **given: Settings(**given), ["--runs", "3"])
    Settings(runs=3)
    """
    docs = _field_docs(config_cls)
    choices, types = dict(choices or {}), dict(types or {})
    parser = ConfigParser(prog=prog, description=description, config_types=types)
    parser.add_argument(
        "--scale",
        choices=tuple(scales),
        default=default_scale or tuple(scales)[0],
        help="preset of every default below",
    )
    defaults = config_cls()
    for f in dataclasses.fields(config_cls):
        if f.name == "scale" or not f.init:
            continue
        value = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        kw = dict(
            default=None,
            help=f"{docs.get(f.name, '')} ({default_label}: {value!r})",
            choices=choices.get(f.name),
        )
        if isinstance(value, bool):
            kw.pop("choices")
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        elif isinstance(value, tuple):
            kind = type(value[0]) if value else str
            parser.add_argument(
                flag, nargs="+", type=types.get(f.name, kind), metavar=f.name.upper(), **kw
            )
        else:
            parser.add_argument(flag, type=types.get(f.name, type(value)), **kw)
    return parser
