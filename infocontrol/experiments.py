"""Measure the control an action set gives (random walk -> cells -> MI) and rank action sets.

Each run is a unit of work with its own seed, spawned from one ``SeedSequence``: walk a fresh
environment with uniform random actions, tessellate its states into Voronoi cells, and estimate
the expected mutual information between action and next cell (Fleer & Ritter 2017, eqs. 1-4).
Runs go through any ``concurrent.futures.Executor`` and can be stored on disk and resumed.
"""

from __future__ import annotations

import hashlib
import json
import math

import cloudpickle
import numpy as np
import xarray as xr
from sklearn.base import clone

from infocontrol._parallel import run_units
from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_int, check_option, check_option_or_none
from infocontrol.control import STATE_WEIGHTS
from infocontrol.discretize import VoronoiDiscretizer
from infocontrol.estimators import ENTROPY_ESTIMATORS, MI_CORRECTIONS
from infocontrol.results import to_json
from infocontrol.sampling import random_walk

__all__ = ["measure_control", "rank_action_sets", "MEASURE_METHODS", "TESSELLATIONS"]

TESSELLATIONS = ("per_run", "shared")
#: Names accepted by the ``method`` parameter: Voronoi cells + counts, or kNN without cells.
MEASURE_METHODS = ("cells", "knn")
_UNIT_KIND = "infocontrol.experiments/run-v1"

# Per-run variables: (long_name, units).
_RUN_VARIABLES = {
    "expected_mutual_information": ("expected mutual information M(S', A), eq. (4)", "nats"),
    "expected_mutual_information_stderr": (
        "bootstrap standard error of the run's expected MI (NaN without n_bootstrap)",
        "nats",
    ),
    "n_samples": ("transitions (s, a, s') of the run", "1"),
    "n_episodes": ("episodes begun during the random walk", "1"),
    "n_cells": ("cells of the tessellation", "1"),
    "n_states_visited": ("cells visited as a current state", "1"),
    "empty_cell_fraction": ("fraction of cells never visited as a current state", "1"),
    "mean_samples_per_state": ("transitions per visited cell", "1"),
    "mean_samples_per_state_action": ("transitions per visited (cell, action) pair", "1"),
    "tessellation_inertia": (
        "mean squared distance of the run's states to their cell centre (NaN if unknown)",
        "observation units squared",
    ),
}


def _seed_config(seed: np.random.SeedSequence) -> dict:
    return {"entropy": str(seed.entropy), "spawn_key": [int(k) for k in seed.spawn_key]}


def _seed_from_config(config: dict) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(config["entropy"]), spawn_key=tuple(config["spawn_key"]))


def _factory_digest(make_env) -> str:
    """Hash of the pickled factory: a changed factory (code or captured values) is a new run."""
    try:
        return hashlib.sha256(cloudpickle.dumps(make_env)).hexdigest()[:16]
    except Exception as err:  # noqa: BLE001 - any pickling failure means the same to the user
        raise TypeError(
            "Environment factories must be picklable by cloudpickle (lambdas, closures and "
            f"functools.partial are); {make_env!r} is not: {err}"
        ) from err


def _discretizer_config(discretizer) -> str:
    params = discretizer.get_params(deep=False)
    # Neither changes which cells are fitted: the seed comes from the run, threads change
    # only the time. Leaving them out keeps stored runs valid when either changes.
    params.pop("rng", None)
    params.pop("n_jobs", None)
    return f"{type(discretizer).__module__}.{type(discretizer).__qualname__}" + json.dumps(
        {k: repr(v) for k, v in sorted(params.items())}
    )


def _n_cells_of(discretizer, fallback: int) -> int:
    if hasattr(discretizer, "n_cells_"):
        return int(discretizer.n_cells_)
    if hasattr(discretizer, "cluster_centers_"):
        return int(len(discretizer.cluster_centers_))
    return int(fallback)


def _fit_discretizer(template, X: np.ndarray, seed: np.random.SeedSequence):
    disc = clone(template)
    if "rng" in disc.get_params(deep=False):
        disc.set_params(rng=seed)
    elif "random_state" in disc.get_params(deep=False):
        disc.set_params(random_state=int(seed.generate_state(1)[0]))
    return disc.fit(X)


def _cell_labels(disc, X: np.ndarray) -> np.ndarray:
    """1-D cell labels: ``predict`` where the discretizer has it (ours, KMeans), else
    ``transform``'s single column (e.g. KBinsDiscretizer(encode="ordinal") on one feature)."""
    labels = np.asarray(disc.predict(X) if hasattr(disc, "predict") else disc.transform(X))
    if labels.ndim == 2 and labels.shape[1] == 1:
        labels = labels[:, 0]
    if labels.ndim != 1:
        raise ValueError(
            f"The discretizer {type(disc).__name__} must give one label per row (predict, or a "
            f"transform with one column); its output has shape {labels.shape}."
        )
    return labels


def _inertia(disc, X: np.ndarray, labels: np.ndarray) -> float:
    centres = getattr(disc, "cluster_centers_", None)
    if centres is None:
        return math.nan
    return float(((X - centres[labels]) ** 2).sum(axis=1).mean())


def _make_env(factories, name, where: str):
    """Call the factory of action set ``name``; refuse anything that is not an environment."""
    env = factories[name]()
    if not all(hasattr(env, attr) for attr in ("reset", "step", "action_space")):
        raise TypeError(
            f"{where} must return a Gymnasium environment (with reset, step and a Discrete "
            f"action_space); calling it returned {type(env).__name__} ({env!r:.80})."
        )
    return env


def _factory_description(names, owner: str) -> dict:
    """How each factory is named in errors: by its parameter, and its action set's name."""
    if owner == "measure_control":
        return {n: "The 'make_env' parameter of measure_control" for n in names}
    return {n: f"The factory of action set {n!r} in the 'envs' parameter of {owner}" for n in names}


class _RunUnit:
    """One run: walk -> tessellate -> estimate. Holds the factories and the discretizer."""

    def __init__(self, factories, discretizer, shared, where=None):
        self.factories = factories
        self.discretizer = discretizer
        self.shared = shared  # fitted discretizer for tessellation="shared", else None
        self.where = where or {n: f"The factory of action set {n!r}" for n in factories}

    def __call__(self, config: dict) -> xr.Dataset:
        from infocontrol import control_information

        walk_seed, disc_seed, est_seed = _seed_from_config(config["seed"]).spawn(3)
        env = _make_env(self.factories, config["action_set"], self.where[config["action_set"]])
        try:
            tr = random_walk(env, config["n_transitions"], policy=config["policy"], rng=walk_seed)
        finally:
            env.close()
        if config.get("method") == "knn":
            return _knn_run(tr, config, est_seed)
        if self.shared is not None:
            disc = self.shared
        else:
            disc = _fit_discretizer(
                self.discretizer, np.vstack([tr.observations, tr.next_observations]), disc_seed
            )
        s = _cell_labels(disc, tr.observations)
        s_next = _cell_labels(disc, tr.next_observations)
        n_cells = _n_cells_of(disc, config["n_cells"])
        ci = control_information(
            s,
            tr.actions,
            s_next,
            estimator=config["estimator"],
            correction=config["correction"],
            state_weights=config["state_weights"],
            n_states=n_cells,
            n_actions=tr.n_actions,
            rng=est_seed,
            n_bootstrap=config["n_bootstrap"],
        )
        return _run_dataset(
            ci,
            tr,
            n_cells,
            1.0 - ci.n_states_visited / n_cells,
            _inertia(disc, tr.observations, s),
        )


def _run_dataset(ci, tr, n_cells, empty_cell_fraction, inertia) -> xr.Dataset:
    """The per-run variables of one estimate (``_RUN_VARIABLES``) as a Dataset of scalars."""
    values = {
        "expected_mutual_information": float(ci.expected),
        "expected_mutual_information_stderr": float(ci.stderr),
        "n_samples": int(ci.n_samples),
        "n_episodes": int(tr.n_episodes),
        "n_cells": n_cells,
        "n_states_visited": int(ci.n_states_visited),
        "empty_cell_fraction": empty_cell_fraction,
        "mean_samples_per_state": float(ci.mean_samples_per_state),
        "mean_samples_per_state_action": float(ci.mean_samples_per_state_action),
        "tessellation_inertia": inertia,
    }
    ds = xr.Dataset({k: ((), v) for k, v in values.items()})
    for name, (long_name, units) in _RUN_VARIABLES.items():
        ds[name].attrs.update(long_name=long_name, units=units)
    return ds


def _knn_run(tr, config: dict, seed) -> xr.Dataset:
    """One run's values with ``method="knn"``: no cells (their variables are NaN or 0)."""
    from infocontrol.knn import knn_control_information

    ci = knn_control_information(
        tr.observations,
        tr.actions,
        tr.next_observations,
        k=config["k"],
        categorical=config["categorical"] or None,
        rng=seed,
        n_bootstrap=config["n_bootstrap"],
    )
    return _run_dataset(ci, tr, 0, math.nan, math.nan)


def _shared_tessellation(factories, names, template, n_transitions, policy, seed, where):
    """One tessellation for all action sets: fit on pooled pilot walks, one per action set."""
    per_set = max(1, n_transitions // len(names))
    walks = []
    for name, walk_seed in zip(names, seed.spawn(len(names) + 1)[1:], strict=True):
        env = _make_env(factories, name, where[name])
        try:
            tr = random_walk(env, per_set, policy=policy, rng=walk_seed)
        finally:
            env.close()
        walks.append(np.vstack([tr.observations, tr.next_observations]))
    widths = {w.shape[1] for w in walks}
    if len(widths) > 1:
        raise ValueError(
            "tessellation='shared' needs the same observation size for every action set; got "
            f"{sorted(widths)}. Use tessellation='per_run'."
        )
    return _fit_discretizer(template, np.vstack(walks), seed.spawn(1)[0])


def _summaries(values: np.ndarray):
    """Mean, standard error of the mean over runs (last axis)."""
    n_runs = values.shape[-1]
    mean = values.mean(axis=-1)
    sem = (
        values.std(axis=-1, ddof=1) / math.sqrt(n_runs)
        if n_runs > 1
        else np.full_like(mean, np.nan)
    )
    return mean, sem


def _measure(
    envs: dict,
    *,
    n_transitions,
    n_cells,
    n_runs,
    estimator,
    correction,
    discretizer,
    tessellation,
    state_weights,
    n_bootstrap,
    policy,
    executor,
    n_jobs,
    rng,
    progress,
    store,
    owner,
    method="cells",
    categorical=None,
    k=3,
):
    if not isinstance(envs, dict) or not envs:
        raise TypeError(
            f"The 'envs' parameter of {owner} must be a non-empty dict mapping action-set names "
            f"to environment factories. Got {type(envs).__name__} instead."
        )
    for name, factory in envs.items():
        if not isinstance(name, str):
            raise TypeError(f"Action-set names must be str; got {name!r}.")
        if not callable(factory):
            raise TypeError(
                f"The factory of action set {name!r} must be callable (a function returning a "
                f"Gymnasium environment); got {type(factory).__name__}."
            )
    n_transitions = check_int(n_transitions, "n_transitions", low=2, owner=owner)
    check_option(method, "method", MEASURE_METHODS, owner=owner)
    if method == "knn":
        n_cells = 0 if n_cells is None else n_cells  # no tessellation: n_cells is unused
        k = check_int(k, "k", low=1, owner=owner)
        categorical = [] if categorical is None else [int(c) for c in categorical]
    else:
        n_cells = check_int(n_cells, "n_cells", low=1, owner=owner)
    n_runs = check_int(n_runs, "n_runs", low=1, owner=owner)
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0, owner=owner)
    check_option(tessellation, "tessellation", TESSELLATIONS, owner=owner)
    # The estimate comes after each run's walk: check its options before any walk.
    check_option(estimator, "estimator", ENTROPY_ESTIMATORS, owner=owner)
    check_option_or_none(correction, "correction", MI_CORRECTIONS, owner=owner)
    check_option(state_weights, "state_weights", STATE_WEIGHTS, owner=owner)
    if correction == "panzeri_treves" and estimator != "plugin":
        raise ValueError(
            "correction='panzeri_treves' corrects the plug-in bias and needs estimator='plugin'; "
            f"got estimator={estimator!r}."
        )
    policy_list = None if policy is None else np.asarray(policy, dtype=np.float64).tolist()
    template = VoronoiDiscretizer(n_cells) if discretizer is None else discretizer
    if not hasattr(template, "fit") or not hasattr(template, "transform"):
        raise TypeError(
            f"The 'discretizer' parameter of {owner} must be a scikit-learn style transformer "
            f"with fit/transform; got {type(template).__name__}."
        )
    root = as_seed_sequence(rng, owner)
    runs_root, tessellation_root = root.spawn(2)
    # Common random numbers: run r of every action set uses the same seed, so differences
    # between action sets are not confounded with different random draws.
    run_seeds = runs_root.spawn(n_runs)
    names = list(envs)
    where = _factory_description(names, owner)

    shared = None
    tessellation_config: object = "per_run"
    if tessellation == "shared" and method == "cells":
        shared = _shared_tessellation(
            envs, names, template, n_transitions, policy_list, tessellation_root, where
        )
        tessellation_config = {
            "shared": _seed_config(tessellation_root),
            "factories": [_factory_digest(envs[n]) for n in names],
        }

    configs = []
    for name in names:
        digest = _factory_digest(envs[name])
        for seed in run_seeds:
            configs.append(
                {
                    "kind": _UNIT_KIND,
                    "action_set": name,
                    "factory": digest,
                    "n_transitions": n_transitions,
                    "n_cells": n_cells,
                    "estimator": estimator,
                    "correction": correction,
                    "state_weights": state_weights,
                    "n_bootstrap": n_bootstrap,
                    "policy": policy_list,
                    "discretizer": _discretizer_config(template),
                    "tessellation": tessellation_config,
                    "seed": _seed_config(seed),
                }
            )
            if method == "knn":  # only then: the keys of stored cell runs stay as they were
                configs[-1].update(method="knn", k=k, categorical=categorical)
    unit = _RunUnit(dict(envs), template, shared, where)
    results = run_units(
        unit,
        configs,
        store=store,
        executor=executor,
        n_jobs=n_jobs,
        progress=progress,
        desc="runs",
    )
    per_set = [
        xr.concat(results[i * n_runs : (i + 1) * n_runs], dim="run", data_vars="all")
        for i in range(len(names))
    ]
    ds = xr.concat(per_set, dim="action_set", data_vars="all")
    ds = ds.assign_coords(action_set=np.array(names, dtype=object), run=np.arange(n_runs))
    ds = ds.transpose("action_set", "run")
    for name, (long_name, units) in _RUN_VARIABLES.items():
        ds[name].attrs.update(long_name=long_name, units=units)

    mean, sem = _summaries(ds["expected_mutual_information"].values)
    ds["mean_expected_mutual_information"] = (("action_set",), mean)
    ds["mean_expected_mutual_information"].attrs.update(
        long_name="mean over runs of the expected mutual information", units="nats"
    )
    ds["sem_expected_mutual_information"] = (("action_set",), sem)
    ds["sem_expected_mutual_information"].attrs.update(
        long_name="standard error of the mean over runs", units="nats"
    )
    config = {
        "action_sets": names,
        "n_transitions": n_transitions,
        "n_cells": n_cells,
        "n_runs": n_runs,
        "estimator": estimator,
        "correction": correction,
        "state_weights": state_weights,
        "n_bootstrap": n_bootstrap,
        "policy": policy_list,
        "discretizer": _discretizer_config(template),
        "tessellation": tessellation,
        "seed": _seed_config(root),
    }
    if method == "knn":
        config.update(method="knn", k=k, categorical=categorical)
    ds.attrs.update(
        config=to_json(config),
        estimator=str(estimator),
        correction="none" if correction is None else str(correction),
        tessellation=tessellation,
        units="nats",
    )
    return ds


_SHARED_DOC = """
    n_transitions : int
        Transitions (s, a, s') per run, collected by one uniform random walk
        (:func:`infocontrol.random_walk`) of a fresh environment.
    n_cells : int
        Voronoi cells of the default tessellation (and the number of state labels); unused
        (may be None) with ``method="knn"``.
    n_runs : int, default=20
        Independent runs per action set.
    estimator : str, default="grassberger"
        Entropy estimator, passed to :func:`infocontrol.control_information`. Grassberger by
        default: on the README's synthetic MDPs (17 actions) it is the closest at 20 and 50
        samples per state (-0.7% and -0.9%, or -12.6% and -4.4% with near-deterministic
        actions, where the plug-in is +27.9%, +25.7% or +2.9%, +7.5%) and within 1.4% from 200
        per state on, at the plug-in's cost and without randomness. Pass ``"plugin"`` for the
        reference paper's estimate.
    correction : str, optional
        MI correction, passed to :func:`infocontrol.control_information`; default none
        (``"extrapolation"`` helps Grassberger further at ~20 per state with
        near-deterministic actions, at ~9 times the cost).
    discretizer : transformer, optional
        Unfitted scikit-learn style estimator mapping observations to int labels, through
        ``predict`` (1-D, as ours and KMeans) or else a one-column ``transform``; cloned and
        fitted per run (its ``rng``, if any, is set from the run's seed). Default:
        ``VoronoiDiscretizer(n_cells)``.
    tessellation : {"per_run", "shared"}, default="per_run"
        ``per_run`` fits the cells to each run's own states (observations and next
        observations), as the reference paper does; ``shared`` fits one tessellation to pooled
        pilot walks of every action set (``n_transitions`` in total, split evenly), so all
        action sets and runs are measured in the same cells.
    state_weights : {"visits", "uniform"}, default="visits"
        Weights of the per-state MI in eq. (4).
    n_bootstrap : int, default=0
        Bootstrap replicates per run (``expected_mutual_information_stderr``).
    policy : array_like of shape (n_actions,), optional
        Action probabilities of the walk; uniform by default.
    executor : None, "serial" or concurrent.futures.Executor, default=None
        Where the runs execute: a local process pool over all cores (or ``n_jobs``), this
        process, or any executor, e.g. ``dask.distributed.Client(...).get_executor()``.
        Factories are cloudpickled, so lambdas, closures and ``functools.partial`` work.
    n_jobs : int, optional
        Processes of the default pool (1 runs serially).
    rng : None, int, SeedSequence or Generator, optional
        Root of every seed. Each run gets a child ``SeedSequence``; run r of every action set
        gets the same one (common random numbers). Results depend only on ``rng``, never on
        the executor or the number of workers.
    progress : bool, default=True
        tqdm progress bar over runs.
    store : str or path-like or UnitStore, optional
        Directory where each finished run is saved (netCDF, atomically) under a hash of its
        full configuration; a rerun skips stored runs (e.g. after an interruption). Needs an
        explicit ``rng``: with ``rng=None`` every call draws new seeds, hence new keys. A
        factory enters the key as the hash of its cloudpickle: a changed function or captured
        value is a new configuration (never a stale result), and a factory whose captured
        state changes between calls is never found again. Each run is saved with a digest
        and used only if it verifies; a damaged one is moved to ``quarantine/`` and rerun
        (see :class:`infocontrol.results.UnitStore`). The directory must be writable:
        checked before any run starts.
    method : {"cells", "knn"}, default="cells"
        ``cells``: tessellate and count (the reference paper's method, with ``estimator`` and
        ``correction``). ``knn``: :func:`infocontrol.knn_control_information` on the
        observations themselves, no tessellation (``n_cells``, ``estimator``, ``correction``,
        ``discretizer`` and ``tessellation`` are unused; the cell variables are NaN or 0).
    categorical : list of int, optional
        With ``method="knn"``: observation columns matched exactly (e.g. a one-hot pick).
    k : int, default=3
        With ``method="knn"``: neighbours per sample."""


def measure_control(
    make_env,
    *,
    n_transitions,
    n_cells=None,
    n_runs=20,
    estimator="grassberger",
    correction=None,
    discretizer=None,
    tessellation="per_run",
    state_weights="visits",
    n_bootstrap=0,
    policy=None,
    executor=None,
    n_jobs=None,
    rng=None,
    progress=True,
    store=None,
    method="cells",
    categorical=None,
    k=3,
) -> xr.Dataset:
    """Expected control information of one action set, over independent runs.

    Parameters
    ----------
    make_env : callable
        Returns a fresh Gymnasium environment with a Discrete action space (the action set).
    {shared}

    Returns
    -------
    xarray.Dataset
        Over dim ``run``: ``expected_mutual_information`` and the sampling adequacy
        (``n_samples``, ``n_episodes``, ``n_cells``, ``n_states_visited``,
        ``empty_cell_fraction``, ``mean_samples_per_state``,
        ``mean_samples_per_state_action``, ``tessellation_inertia``); scalars
        ``mean_expected_mutual_information`` and ``sem_expected_mutual_information``; the
        configuration as the JSON attribute ``config``.

    Raises
    ------
    TypeError
        A non-callable or unpicklable factory, a non-Discrete action space, a bad executor.
    ValueError
        Bad sizes or options (the message names the parameter), NaN observations, more cells
        than distinct states.

    Notes
    -----
    Per run: O(n_transitions) environment steps, a Voronoi fit (see
    :class:`infocontrol.VoronoiDiscretizer`) and an O(N log N) estimate. Units: nats. Every
    estimate is biased when ``mean_samples_per_state_action`` is small (~1 in the reference
    paper's regime; the plug-in upward by up to ~30%, Grassberger, the default, by up to ~13%
    either way): check it, and compare action sets at equal sampling. The standard error of the
    mean is over runs (the reference paper's error bar).

    References
    ----------
    .. [1] C. Fleer, H. Ritter, "Comparing action sets: mutual information as a measure of
       control", ICANN 2017, LNCS 10613, pp. 68-75.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import FiniteMDPEnv
    >>> env = FiniteMDPEnv.random(n_states=4, n_actions=3, rng=1)
    >>> ds = ic.measure_control(lambda: env, n_transitions=4000, n_cells=4, n_runs=2,
    ...                         executor="serial", rng=0, progress=False)
    >>> ds.sizes["run"], bool(ds.empty_cell_fraction.max() == 0)
    (2, True)
    >>> abs(float(ds.mean_expected_mutual_information) - env.exact_control_information()) < 0.02
    True
    """
    ds = _measure(
        {"action_set": make_env},
        n_transitions=n_transitions,
        n_cells=n_cells,
        n_runs=n_runs,
        estimator=estimator,
        correction=correction,
        discretizer=discretizer,
        tessellation=tessellation,
        state_weights=state_weights,
        n_bootstrap=n_bootstrap,
        policy=policy,
        executor=executor,
        n_jobs=n_jobs,
        rng=rng,
        progress=progress,
        store=store,
        owner="measure_control",
        method=method,
        categorical=categorical,
        k=k,
    )
    return ds.isel(action_set=0, drop=True)


def rank_action_sets(
    envs,
    *,
    n_transitions,
    n_cells=None,
    n_runs=20,
    estimator="grassberger",
    correction=None,
    discretizer=None,
    tessellation="per_run",
    state_weights="visits",
    n_bootstrap=0,
    policy=None,
    executor=None,
    n_jobs=None,
    rng=None,
    progress=True,
    store=None,
    method="cells",
    categorical=None,
    k=3,
) -> xr.Dataset:
    """Rank action sets by their expected control information, with error bars.

    Parameters
    ----------
    envs : dict of str to callable
        Action-set name -> factory of a fresh Gymnasium environment using that action set.
    {shared}

    Returns
    -------
    xarray.Dataset
        Dims ``action_set`` x ``run``: the per-run variables of :func:`measure_control`;
        per action set ``mean_expected_mutual_information``,
        ``sem_expected_mutual_information`` and ``rank`` (1 = most control, ties averaged);
        ``probability_beats`` over (``action_set``, ``versus``): the probability that a run of
        one set has more control than a run of the other (all pairs of runs, ties count 1/2).

    Raises
    ------
    TypeError, ValueError
        As :func:`measure_control`; ``envs`` not a non-empty dict of callables.

    Notes
    -----
    All runs of all action sets are units of one map, so they share the executor. With the
    same ``rng``, ``rank_action_sets({{"a": f}}, ...)`` equals ``measure_control(f, ...)``.
    ``probability_beats`` is the Mann-Whitney probability, a descriptive summary of how
    separated the run distributions are, not a test.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import FiniteMDPEnv
    >>> good = FiniteMDPEnv.random(n_states=4, n_actions=3, rng=1)
    >>> dull = FiniteMDPEnv.random(n_states=4, n_actions=3, controllable=False, rng=1)
    >>> ds = ic.rank_action_sets({{"good": lambda: good, "dull": lambda: dull}},
    ...                          n_transitions=3000, n_cells=4, n_runs=3,
    ...                          correction="shuffle", executor="serial", rng=0, progress=False)
    >>> ds["rank"].to_series().to_dict()
    {{'good': 1.0, 'dull': 2.0}}
    >>> float(ds.probability_beats.sel(action_set="good", versus="dull"))
    1.0
    """
    ds = _measure(
        envs,
        n_transitions=n_transitions,
        n_cells=n_cells,
        n_runs=n_runs,
        estimator=estimator,
        correction=correction,
        discretizer=discretizer,
        tessellation=tessellation,
        state_weights=state_weights,
        n_bootstrap=n_bootstrap,
        policy=policy,
        executor=executor,
        n_jobs=n_jobs,
        rng=rng,
        progress=progress,
        store=store,
        owner="rank_action_sets",
        method=method,
        categorical=categorical,
        k=k,
    )
    from scipy.stats import rankdata

    mean = ds["mean_expected_mutual_information"].values
    ds["rank"] = (("action_set",), rankdata(-mean).astype(np.float64))
    ds["rank"].attrs.update(long_name="rank by mean expected MI (1 = most control)", units="1")
    runs = ds["expected_mutual_information"].values
    diff = runs[:, None, :, None] - runs[None, :, None, :]
    beats = (diff > 0).mean(axis=(2, 3)) + 0.5 * (diff == 0).mean(axis=(2, 3))
    ds["probability_beats"] = (("action_set", "versus"), beats)
    ds = ds.assign_coords(versus=ds["action_set"].values)
    ds["probability_beats"].attrs.update(
        long_name="P(a run of action_set has more control than a run of versus)", units="1"
    )
    return ds


measure_control.__doc__ = measure_control.__doc__.replace("{shared}", _SHARED_DOC.strip("\n")[4:])
rank_action_sets.__doc__ = (
    rank_action_sets.__doc__.replace("{shared}", _SHARED_DOC.strip("\n")[4:])
    .replace("{{", "{")
    .replace("}}", "}")
)
