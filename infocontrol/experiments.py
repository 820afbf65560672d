"""Measure the control an action set gives (random walk -> states -> MI) and rank action sets.

Each run is a unit of work with its own seed, spawned from one ``SeedSequence``: walk a fresh
environment with uniform random actions, label its states (exactly for discrete observations,
by Voronoi cells for continuous ones, or not at all for kNN), and estimate the expected mutual
information between action and next state (Fleer & Ritter 2017, eqs. 1-4). Runs go through any
``concurrent.futures.Executor`` and can be stored on disk and resumed.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings

import cloudpickle
import numpy as np
import xarray as xr
from sklearn.base import clone

from infocontrol._parallel import run_units
from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_bool, check_int, check_option, check_option_or_none
from infocontrol.control import STATE_WEIGHTS
from infocontrol.discretize import VoronoiDiscretizer
from infocontrol.estimators import ENTROPY_ESTIMATORS, MI_CORRECTIONS
from infocontrol.exceptions import ResolutionWarning, UndersampledWarning
from infocontrol.results import to_json
from infocontrol.sampling import _n_distinct_rows, random_walk

__all__ = ["measure_control", "rank_action_sets", "MEASURE_METHODS", "TESSELLATIONS"]

TESSELLATIONS = ("per_run", "shared")
#: Names accepted by the ``method`` parameter: chosen by the observations, exact labels of
#: discrete observations, Voronoi cells + counts, or kNN without cells.
MEASURE_METHODS = ("auto", "exact", "cells", "knn")
_UNIT_KIND = "infocontrol.experiments/run-v1"
# method="auto": a pilot walk of this many transitions per action set decides for spaces that
# are not Discrete/MultiDiscrete; its observations are discrete when at most this fraction of
# its 2 x n rows (observations and next observations) are distinct (a continuous state almost
# never repeats; a grid world's repeat from the first steps).
_PILOT_TRANSITIONS = 1000
_DISCRETE_FRACTION = 0.5
# The resolution check: the same walk at n_cells // _COARSE cells (cost <= 2x: the fit of the
# coarse cells is ~1/4 of the fine one); a warning when the mean estimate changes by more than
# _RESOLUTION_TOLERANCE of the larger reading, or the order of two action sets changes.
_COARSE = 4
_MIN_CHECKED_CELLS = 8
_RESOLUTION_TOLERANCE = 0.25
# Differences below this many nats are noise, never a finding (an action set with M ~ 0 moves
# by 100% between 0.001 and 0.002; two near-tied sets swap places by chance).
_RESOLUTION_FLOOR = 0.01
# Parameters of a discretizer (at any depth of get_params) that set its number of cells.
_CELL_COUNT_PARAMS = ("n_cells", "n_clusters")
# method="exact" below this many transitions per state (median over runs) is warned about.
_MIN_SAMPLES_PER_EXACT_STATE = 2.0
_SEED_PARAMS = ("rng", "random_state")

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
    "cell_diameter": (
        "resolution: twice the mean distance of the run's observations to the centroid of "
        "their cell, each column divided by its standard deviation in the run",
        "standard deviations",
    ),
    "mean_step": (
        "mean distance |s' - s| of a step, in the units of cell_diameter",
        "standard deviations",
    ),
    "coarse_n_cells": ("cells of the resolution check's coarse tessellation", "1"),
    "coarse_cell_diameter": ("cell_diameter of the coarse tessellation", "standard deviations"),
    "coarse_expected_mutual_information": (
        "expected mutual information of the same walk in the coarse cells",
        "nats",
    ),
    "n_states": ("distinct observations of the run (exact labels)", "1"),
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
    final = discretizer[-1] if hasattr(discretizer, "steps") else discretizer  # a Pipeline
    for disc in (discretizer, final):
        if hasattr(disc, "n_cells_"):
            return int(disc.n_cells_)
        if hasattr(disc, "cluster_centers_"):
            return int(len(disc.cluster_centers_))
    return int(fallback)


def _params_named(estimator, names) -> list[str]:
    """Keys of ``get_params(deep=True)`` whose last component is one of ``names`` (sorted)."""
    return sorted(k for k in estimator.get_params(deep=True) if k.rsplit("__", 1)[-1] in names)


def _cell_counts(template) -> dict:
    """The int cell-count parameters of a discretizer at any depth (e.g. ``steps`` of a
    Pipeline, the ``estimator`` of a search): what the cap and the resolution check scale."""
    params = template.get_params(deep=True)
    return {
        k: int(params[k])
        for k in _params_named(template, _CELL_COUNT_PARAMS)
        if isinstance(params[k], (int, np.integer)) and not isinstance(params[k], bool)
    }


def _seed_updates(disc, seed: np.random.SeedSequence) -> dict:
    """Seeds for every ``rng``/``random_state`` parameter of ``disc``, at any depth.

    The top level gets the run's seed as before (``rng``: the SeedSequence itself;
    ``random_state``: an int drawn from it, scikit-learn's convention); nested ones (a
    Pipeline's steps, a meta-estimator's ``estimator``) each get their own spawned child, in
    the sorted order of their keys, so that the same ``rng`` gives the same fit always.
    """
    keys = _params_named(disc, _SEED_PARAMS)
    updates = {}
    nested = [k for k in keys if "__" in k]
    children = np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key).spawn(len(nested))
    for key in keys:
        child = seed if "__" not in key else children[nested.index(key)]
        if key.rsplit("__", 1)[-1] == "rng":
            updates[key] = child
        else:
            updates[key] = int(child.generate_state(1)[0])
    return updates


def _fit_discretizer(template, X: np.ndarray, seed: np.random.SeedSequence, cells=None):
    """Clone ``template``, set its cell counts (``cells``: key -> count) and seeds, fit."""
    disc = clone(template)
    if cells:
        disc.set_params(**cells)
    disc.set_params(**_seed_updates(disc, seed))
    return disc.fit(X)


def _coarse(counts: dict) -> dict | None:
    """The resolution check's cell counts, or None when there is nothing to check."""
    if not counts or min(counts.values()) < _MIN_CHECKED_CELLS:
        return None
    return {k: v // _COARSE for k, v in counts.items()}


def _resolution(X: np.ndarray, labels: np.ndarray, n: int | None = None):
    """(cell diameter, mean step) in standardised units (see ``_RUN_VARIABLES``) of the rows
    ``X`` = observations then next observations (``n`` of each: the steps) in cells ``labels``."""
    with np.errstate(all="ignore"):
        scale = X.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        Z = X / scale
        codes, inverse = np.unique(labels, return_inverse=True)
        inverse = inverse.reshape(-1)
        counts = np.bincount(inverse, minlength=codes.size)
        centroids = np.column_stack(
            [np.bincount(inverse, weights=z, minlength=codes.size) / counts for z in Z.T]
        )
        diameter = 2.0 * float(np.sqrt(((Z - centroids[inverse]) ** 2).sum(axis=1)).mean())
        step = math.nan
        if n is not None:
            step = float(np.sqrt((((X[n:] - X[:n]) / scale) ** 2).sum(axis=1)).mean())
    return (diameter if math.isfinite(diameter) else math.nan), step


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


class _Cells:
    """A fitted tessellation, the resolution check's coarse one (or None) and the cell
    counts used: one per run, or one for all (``tessellation="shared"``)."""

    def __init__(self, fine, coarse, counts, coarse_counts):
        self.fine, self.coarse = fine, coarse
        self.counts, self.coarse_counts = counts, coarse_counts


def _fit_cells(template, X: np.ndarray, seed: np.random.SeedSequence, check: bool) -> _Cells:
    """Fit ``template`` to ``X`` with its cell counts capped to the distinct rows of ``X``
    (noted in the result's attrs) and, with ``check``, the coarse tessellation too."""
    counts = _cell_counts(template)
    if counts:
        distinct = _n_distinct_rows(X)
        counts = {k: min(v, distinct) for k, v in counts.items()}
    fine = _fit_discretizer(template, X, seed, counts)
    coarse_counts = _coarse(counts) if check else None
    coarse = None if coarse_counts is None else _fit_discretizer(template, X, seed, coarse_counts)
    return _Cells(fine, coarse, counts, coarse_counts)


class _RunUnit:
    """One run: walk -> label the states -> estimate. Holds the factories and the discretizer."""

    def __init__(self, factories, discretizer, shared, where=None):
        self.factories = factories
        self.discretizer = discretizer
        self.shared = shared  # a _Cells for tessellation="shared", else None
        self.where = where or {n: f"The factory of action set {n!r}" for n in factories}

    def __call__(self, config: dict) -> xr.Dataset:
        from infocontrol import control_information

        walk_seed, disc_seed, est_seed = _seed_from_config(config["seed"]).spawn(3)
        env = _make_env(self.factories, config["action_set"], self.where[config["action_set"]])
        try:
            tr = random_walk(env, config["n_transitions"], policy=config["policy"], rng=walk_seed)
        finally:
            env.close()
        method = config.get("method", "cells")
        if method == "knn":
            return _knn_run(tr, config, est_seed)

        def estimate(s, s_next, n_states, n_bootstrap, seed):
            return control_information(
                s,
                tr.actions,
                s_next,
                estimator=config["estimator"],
                correction=config["correction"],
                state_weights=config["state_weights"],
                n_states=n_states,
                n_actions=tr.n_actions,
                rng=seed,
                n_bootstrap=n_bootstrap,
            )

        if method == "exact":
            s, s_next = tr.exact_labels()
            ci = estimate(s, s_next, None, config["n_bootstrap"], est_seed)
            ds = _run_dataset(ci, tr)
            ds["n_states"] = ((), int(np.union1d(s, s_next).size))
            return ds

        X = np.vstack([tr.observations, tr.next_observations])
        n = len(tr)
        cells = self.shared or _fit_cells(
            self.discretizer, X, disc_seed, bool(config.get("resolution_check"))
        )
        disc, coarse = cells.fine, cells.coarse
        counts, coarse_counts = cells.counts, cells.coarse_counts
        s = _cell_labels(disc, tr.observations)
        s_next = _cell_labels(disc, tr.next_observations)
        # Without a cell count anywhere: the labels' range (as control_information's default).
        top = int(max(s.max(), s_next.max())) + 1
        n_cells = _n_cells_of(disc, max(counts.values()) if counts else config["n_cells"] or top)
        ci = estimate(s, s_next, n_cells, config["n_bootstrap"], est_seed)
        ds = _run_dataset(
            ci, tr, n_cells, 1.0 - ci.n_states_visited / n_cells, _inertia(disc, tr.observations, s)
        )
        diameter, step = _resolution(X, np.concatenate([s, s_next]), n)
        ds["cell_diameter"] = ((), diameter)
        ds["mean_step"] = ((), step)
        if coarse is not None:
            sc = _cell_labels(coarse, tr.observations)
            sc_next = _cell_labels(coarse, tr.next_observations)
            n_coarse = _n_cells_of(coarse, max(coarse_counts.values()))
            ci_coarse = estimate(sc, sc_next, n_coarse, 0, est_seed)
            ds["coarse_n_cells"] = ((), n_coarse)
            ds["coarse_cell_diameter"] = ((), _resolution(X, np.concatenate([sc, sc_next]))[0])
            ds["coarse_expected_mutual_information"] = ((), float(ci_coarse.expected))
        return ds


def _run_dataset(ci, tr, n_cells=None, empty_cell_fraction=None, inertia=None) -> xr.Dataset:
    """The per-run variables of one estimate (``_RUN_VARIABLES``) as a Dataset of scalars;
    the cell variables only for a cell estimate (``n_cells`` given), the per-state sampling
    adequacy only for labelled states (not for kNN: ``n_cells`` is None and ``ci`` a kNN
    result, see ``_knn_run``)."""
    values = {
        "expected_mutual_information": float(ci.expected),
        "expected_mutual_information_stderr": float(ci.stderr),
        "n_samples": int(ci.n_samples),
        "n_episodes": int(tr.n_episodes),
    }
    if ci.estimator != "knn":
        values.update(
            n_states_visited=int(ci.n_states_visited),
            mean_samples_per_state=float(ci.mean_samples_per_state),
            mean_samples_per_state_action=float(ci.mean_samples_per_state_action),
        )
    if n_cells is not None:
        values.update(
            n_cells=int(n_cells),
            empty_cell_fraction=float(empty_cell_fraction),
            tessellation_inertia=float(inertia),
        )
    ds = xr.Dataset({k: ((), v) for k, v in values.items()})
    for name in ds.data_vars:
        long_name, units = _RUN_VARIABLES[name]
        ds[name].attrs.update(long_name=long_name, units=units)
    return ds


def _knn_run(tr, config: dict, seed) -> xr.Dataset:
    """One run's values with ``method="knn"``: no cells, so no cell or per-state variables."""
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
    return _run_dataset(ci, tr)


def _shared_tessellation(factories, names, template, n_transitions, policy, seed, where, check):
    """One tessellation for all action sets: fit on pooled pilot walks, one per action set
    (cell counts capped to the distinct pooled observations; with ``check``, the resolution
    check's coarse tessellation too)."""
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
    return _fit_cells(template, np.vstack(walks), seed.spawn(1)[0], check)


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


def _discrete_space(space) -> bool:
    from gymnasium.spaces import Discrete, MultiBinary, MultiDiscrete

    return isinstance(space, (Discrete, MultiDiscrete, MultiBinary))


def _resolve_auto(factories, names, where, n_transitions, policy, seed) -> tuple[str, str]:
    """``method="auto"``: ``"exact"`` if every action set's observations are discrete, else
    ``"cells"``; and the reason, for the result's attributes.

    A ``Discrete``, ``MultiDiscrete`` or ``MultiBinary`` observation space is discrete. Any
    other (a Box) is judged by a pilot walk of ``min(n_transitions, 1000)`` transitions: its
    observations are discrete when at most half of its rows (observations and next
    observations) are distinct. Continuous states almost never repeat.
    """
    reasons = []
    for name, walk_seed in zip(names, seed.spawn(len(names)), strict=True):
        env = _make_env(factories, name, where[name])
        try:
            space = getattr(env, "observation_space", None)
            if _discrete_space(space):
                reasons.append(f"{name!r}: {type(space).__name__} observations")
                continue
            tr = random_walk(env, min(n_transitions, _PILOT_TRANSITIONS), policy=policy,
                             rng=walk_seed)  # fmt: skip
        finally:
            env.close()
        rows = 2 * len(tr)
        distinct = _n_distinct_rows(np.vstack([tr.observations, tr.next_observations]))
        if distinct > _DISCRETE_FRACTION * rows:
            return "cells", (
                f"action set {name!r}: {distinct} distinct observations in the {rows} rows of a "
                "pilot walk, continuous states"
            )
        reasons.append(f"{name!r}: {distinct} distinct observations in {rows} pilot rows")
    return "exact", "discrete observations (" + "; ".join(reasons) + ")"


def _cap_note(ds, requested: int) -> str:
    """Which runs had fewer distinct observations than the requested cells ('' if none)."""
    used = ds["n_cells"].values
    if not np.any(used < requested):
        return ""
    parts = []
    for i, name in enumerate(ds["action_set"].values):
        runs = np.flatnonzero(used[i] < requested)
        if runs.size:
            parts.append(
                f"{name!r} runs {runs.tolist()} ({int(used[i, runs].min())}-"
                f"{int(used[i, runs].max())} cells)"
            )
    return (
        f"n_cells={requested} exceeds the distinct observations of some runs; those were "
        "tessellated with one cell per distinct observation (capped, not refused): "
        + "; ".join(parts)
    )


def _order(names, values) -> str:
    order = np.argsort(-np.asarray(values), kind="stable")
    return " > ".join(f"{names[i]} {values[i]:.3f}" for i in order)


def _check_resolution(ds, tessellation: str) -> str:
    """Compare the estimate at n_cells with the coarse one; warn if the estimate (of any
    action set) or the order of the action sets changes; return the finding for the attrs."""
    # Runs capped below the checked number of cells have no coarse reading (NaN): compared
    # are the action sets with one.
    checked = ds["coarse_expected_mutual_information"].notnull().all("run").values
    ds = ds.isel(action_set=np.flatnonzero(checked))
    if ds.sizes["action_set"] == 0:
        return f"skipped: fewer than {_MIN_CHECKED_CELLS} cells in every run"
    names = [str(n) for n in ds["action_set"].values]
    fine = ds["expected_mutual_information"].mean("run").values
    coarse = ds["coarse_expected_mutual_information"].mean("run").values
    n_fine = int(np.median(ds["n_cells"].values))
    n_coarse = int(np.median(ds["coarse_n_cells"].values))
    d_fine = float(ds["cell_diameter"].mean())
    d_coarse = float(ds["coarse_cell_diameter"].mean())
    step = float(ds["mean_step"].mean())
    top = np.maximum(np.abs(fine), np.abs(coarse))
    change = np.divide(np.abs(fine - coarse), top, out=np.zeros_like(top), where=top > 0)
    change[np.abs(fine - coarse) <= _RESOLUTION_FLOOR] = 0.0
    worst = int(np.argmax(change))
    d_fine_pairs = fine[:, None] - fine[None, :]
    d_coarse_pairs = coarse[:, None] - coarse[None, :]
    apart = (np.abs(d_fine_pairs) > _RESOLUTION_FLOOR) & (
        np.abs(d_coarse_pairs) > _RESOLUTION_FLOOR
    )
    reordered = bool(np.any(apart & (np.sign(d_fine_pairs) != np.sign(d_coarse_pairs))))
    finding = (
        f"M at {n_fine} cells (mean cell diameter {d_fine:.3g} sd, mean step {step:.3g} sd) "
        f"against {n_coarse} cells (diameter {d_coarse:.3g} sd): largest change "
        f"{100 * change[worst]:.0f}% ({names[worst]}: {fine[worst]:.3f} against "
        f"{coarse[worst]:.3f} nats); order {'changed' if reordered else 'kept'}"
    )
    if change[worst] <= _RESOLUTION_TOLERANCE and not reordered:
        return finding + f" (within the {100 * _RESOLUTION_TOLERANCE:.0f}% tolerance)."
    what = (
        f"the ranking changes: {_order(names, fine)} at {n_fine} cells, but "
        f"{_order(names, coarse)} at {n_coarse} cells"
        if reordered
        else f"M of {names[worst]!r} is {fine[worst]:.3f} nats at {n_fine} cells but "
        f"{coarse[worst]:.3f} at {n_coarse} cells, a change of {100 * change[worst]:.0f}% "
        f"(more than {100 * _RESOLUTION_TOLERANCE:.0f}%)"
    )
    warnings.warn(
        f"The cell estimate of control depends on the resolution of the cells: {what}. The mean "
        f"cell diameter is {d_fine:.3g} standard deviations at {n_fine} cells and "
        f"{d_coarse:.3g} at {n_coarse} (tessellation {tessellation}); a step moves "
        f"{step:.3g} on average. Two readings: (1) this is control at the resolution of these "
        "cells, where actions whose effects stay inside a cell count as no control: the "
        "quantity to compare when a learner sees the states through these cells (keep "
        "n_cells fixed and compare action sets at it); (2) for the continuous "
        "M = I(A; S' | S) of the dynamics, whatever the size of the effects, use "
        "method='knn'. Pass check_resolution=False to skip this check.",
        ResolutionWarning,
        stacklevel=4,
    )
    return finding + "; warned (ResolutionWarning)."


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
    method="auto",
    categorical=None,
    k=3,
    check_resolution=True,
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
    check_resolution = check_bool(check_resolution, "check_resolution", owner=owner)
    if method == "knn":
        k = check_int(k, "k", low=1, owner=owner)
        categorical = [] if categorical is None else [int(c) for c in categorical]
    elif n_cells is not None:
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
    if discretizer is not None and (
        not hasattr(discretizer, "fit") or not hasattr(discretizer, "transform")
    ):
        raise TypeError(
            f"The 'discretizer' parameter of {owner} must be a scikit-learn style transformer "
            f"with fit/transform; got {type(discretizer).__name__}."
        )
    root = as_seed_sequence(rng, owner)
    runs_root, tessellation_root = root.spawn(2)
    # Common random numbers: run r of every action set uses the same seed, so differences
    # between action sets are not confounded with different random draws.
    run_seeds = runs_root.spawn(n_runs)
    names = list(envs)
    where = _factory_description(names, owner)

    chosen = f"method={method!r}"
    if method == "auto":
        if discretizer is not None:
            method, chosen = "cells", "method='auto' with a discretizer: cells"
        else:
            # A third child of the root: the runs' and the tessellation's seeds stay as they were.
            method, why = _resolve_auto(
                envs, names, where, n_transitions, policy_list, root.spawn(1)[0]
            )
            chosen = f"method='auto' chose {method!r}: {why}"
    if method == "cells":
        if n_cells is None and discretizer is None:
            raise TypeError(
                f"The 'n_cells' parameter of {owner} must be an int in the range [1, inf) for "
                f"cell estimates ({chosen}). Got None instead."
            )
        template = VoronoiDiscretizer(n_cells) if discretizer is None else discretizer
    else:
        template = None
    # The n_cells of the stored configurations: 0 for exact labels and for kNN without one.
    n_cells_key = 0 if method == "exact" or (method == "knn" and n_cells is None) else n_cells
    check = method == "cells" and check_resolution

    shared = None
    tessellation_config: object = "per_run"
    if tessellation == "shared" and method == "cells":
        shared = _shared_tessellation(
            envs, names, template, n_transitions, policy_list, tessellation_root, where, check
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
                    "n_cells": n_cells_key,
                    "estimator": estimator,
                    "correction": correction,
                    "state_weights": state_weights,
                    "n_bootstrap": n_bootstrap,
                    "policy": policy_list,
                    "discretizer": _discretizer_config(template) if template else "none",
                    "tessellation": tessellation_config,
                    "seed": _seed_config(seed),
                }
            )
            # Added only where they apply: the keys of stored cell runs without the check
            # stay as they were.
            if method == "knn":
                configs[-1].update(method="knn", k=k, categorical=categorical)
            elif method == "exact":
                configs[-1].update(method="exact")
            elif check:
                configs[-1].update(resolution_check=_COARSE)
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
    for name in ds.data_vars:
        long_name, units = _RUN_VARIABLES[name]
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
        "n_cells": n_cells_key,
        "n_runs": n_runs,
        "estimator": estimator,
        "correction": correction,
        "state_weights": state_weights,
        "n_bootstrap": n_bootstrap,
        "policy": policy_list,
        "discretizer": _discretizer_config(template) if template else "none",
        "tessellation": tessellation,
        "seed": _seed_config(root),
        "method": method,
    }
    if method == "knn":
        config.update(k=k, categorical=categorical)
    if method == "cells":
        config.update(check_resolution=check)
    ds.attrs.update(
        config=to_json(config),
        method=method,
        method_choice=chosen,
        estimator="knn" if method == "knn" else str(estimator),
        correction="none" if correction is None or method == "knn" else str(correction),
        tessellation=tessellation if method == "cells" else "none",
        units="nats",
        error_bar=(
            "sem_expected_mutual_information: the standard error of the mean over independent "
            "runs (walks); it does not include the estimator's bias"
        ),
    )
    if method == "exact":
        ds.attrs["resolution"] = (
            "exact: one state label per distinct observation (Transitions.exact_labels), no cells"
        )
        per_state = ds["mean_samples_per_state"].median("run")
        if bool((per_state < _MIN_SAMPLES_PER_EXACT_STATE).any()):
            worst = str(per_state.idxmin().item())
            warnings.warn(
                f"method='exact' labels every distinct observation as a state, but those of "
                f"action set {worst!r} rarely repeat ({float(per_state.min()):.2f} transitions "
                "per state): with about one sample per state the estimate is about 0 whatever "
                "the control. These observations look continuous: use method='cells' (with "
                "n_cells) or method='knn'.",
                UndersampledWarning,
                stacklevel=3,
            )
    elif method == "knn":
        ds.attrs.update(
            quantity="the continuous M = I(A; S' | S) of the dynamics, no cells",
            k=k,
            n_transitions=n_transitions,
            standardization=(
                "each continuous column of s, and of s' - s, divided by its own standard "
                "deviation in the run"
            ),
            categorical=json.dumps(categorical),
            bias_note=(
                "the error bar is over runs and does not include the kNN estimator's bias, "
                "measured with k=3 on systems of known M (docs/guide/cells_knn.md; "
                "examples/knn_regimes.py --part errors) from -5.1% (11-D, N=2e4) to +3.4% "
                "(2-D, N=2e4), within 2.1% at N=2e5; larger k is more biased, and "
                "deterministic dynamics converge slowly (Acrobot: -30 to -34% at N=1e5, "
                "paper/study/knn_convergence.md)"
            ),
        )
    else:
        diameter = float(ds["cell_diameter"].mean())
        ds.attrs.update(
            mean_cell_diameter=diameter,
            resolution=(
                f"control at the resolution of the cells: mean cell diameter {diameter:.3g} "
                "standard deviations of the observations (cell_diameter), tessellation "
                + (
                    "fitted per run (action sets compared at the same n_cells; their cells differ)"
                    if tessellation == "per_run"
                    else "shared by every action set and run (the same cells)"
                )
            ),
        )
        if n_cells is not None and (note := _cap_note(ds, n_cells)):
            ds.attrs["n_cells_note"] = note
        if "coarse_expected_mutual_information" in ds:
            ds.attrs["resolution_check"] = _check_resolution(ds, tessellation)
        elif check:
            ds.attrs["resolution_check"] = (
                f"skipped: the discretizer has no cell count ({', '.join(_CELL_COUNT_PARAMS)}) "
                f"of at least {_MIN_CHECKED_CELLS} to divide by {_COARSE}"
            )
    return ds


_METHODS_DOC = """
    **What each method measures, and when it is the quantity you want.** All estimate
    M = I(A; S' | S), eq. (4), from the same walks; they differ in what a state is.

    - ``exact`` (the default for discrete observations): the states are the observations.
      M is the control information of the discrete MDP itself (Taxi, FrozenLake, a grid
      world), with no resolution to choose.
    - ``cells`` (the default for continuous observations, the reference paper's method): the
      states are Voronoi cells, and M is **control at the resolution of the cells**: an
      action whose effect stays inside a cell counts as no control. More cells (smaller
      ``cell_diameter``, against the ``mean_step`` of the dynamics) see smaller effects; more
      samples per cell do not. It is the quantity to compare when an agent perceives the
      states through such cells (in the validation study's Mountain Car the Grassberger
      cell estimate correlated +0.90 with learning, the kNN estimate -0.10: paper/STUDY.md):
      compare action sets at one ``n_cells``, or with ``tessellation="shared"`` in the same
      cells.
    - ``knn``: the **continuous M of the dynamics**, whatever the size of the effects. For
      deterministic dynamics it is the entropy of the distinct actions: two torques that
      differ at all are told apart. Its error bar is over runs and excludes its bias.

    Worked example, Pendulum-v1 with five torque tables (``DiscreteActionSet``), from
    ``.venv/bin/python examples/pendulum_resolution.py`` (50,000 transitions, 2 runs; nats).
    The continuous M, from the equations (distinct torques give distinct next states unless
    the speed limit merges them): ``five`` [-2, -1, 0, 1, 2] 1.601, ``weak_three``
    [-0.5, 0, 0.5] 1.098, ``three`` [-2, 0, 2] 1.092, ``three+noop_dup`` [-2, 0, 0, 2] 1.035,
    ``bang_bang`` [-2, 2] 0.690. kNN: 1.478, 0.998, 0.995, 0.925, 0.621, the same order,
    8-11% low. Cells at 1,000 (mean cell diameter 0.20 sd): 0.734, 0.160, 0.807, 0.743,
    0.672, ranking ``three > three+noop_dup > five > bang_bang > weak_three``; ``weak_three``
    reads 0.050 at 250 cells, 0.160 at 1,000 and 0.422 at 4,000: a push of 0.5 rarely
    leaves its cell, and finer cells, not more samples, see it. Both are right answers to
    different questions; ``check_resolution`` warns (``ResolutionWarning``) when the cell
    reading moves by more than 25% between ``n_cells`` and ``n_cells // 4``, or the ranking
    changes, so that the question is chosen knowingly."""


_SHARED_DOC = """
    n_transitions : int
        Transitions (s, a, s') per run, collected by one uniform random walk
        (:func:`infocontrol.random_walk`) of a fresh environment.
    n_cells : int, optional
        Voronoi cells of the default tessellation (and the number of state labels) of a cell
        estimate; needed when ``method`` is or chooses ``"cells"`` without a ``discretizer``,
        unused by ``"exact"`` and ``"knn"``. A run whose walk has fewer distinct observations
        than ``n_cells`` is tessellated with one cell per distinct observation (capped, not
        refused: its ``n_cells`` variable holds the count used, and ``attrs["n_cells_note"]``
        names the action sets and runs).
    n_runs : int, default=20
        Independent runs per action set.
    estimator : str, default="grassberger"
        Entropy estimator, passed to :func:`infocontrol.control_information`. Grassberger by
        default: on the user guide's synthetic MDPs (17 actions) it is the closest at 20 and 50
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
        fitted per run. Every ``rng`` and ``random_state`` parameter found by
        ``get_params(deep=True)`` (a Pipeline's steps, a search's ``estimator``) is set from
        the run's seed: the top level's to the seed (an int for ``random_state``, as
        scikit-learn's meta-estimators do), each nested one to its own spawned child, so the
        same ``rng`` gives the same result. Its ``n_cells``/``n_clusters`` parameters (at any
        depth) are what the cap and the resolution check change. Default:
        ``VoronoiDiscretizer(n_cells)``; giving one makes ``method="auto"`` choose cells.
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
    method : {"auto", "exact", "cells", "knn"}, default="auto"
        What is measured (see Notes). ``exact``: one state label per distinct observation
        (:meth:`infocontrol.Transitions.exact_labels`), the control information of the
        discrete MDP itself, no cells (an ``UndersampledWarning`` when the observations
        rarely repeat: fewer than 2 transitions per state). ``cells``: Voronoi cells and
        counts (the reference paper's method): control at the resolution of the cells, with
        its resolution stated and checked (``check_resolution``). ``knn``:
        :func:`infocontrol.knn_control_information` on the observations, the continuous
        M = I(A; S' | S) (``n_cells``, ``estimator``, ``correction``, ``discretizer`` and
        ``tessellation`` are unused; no cell variables). ``auto``: ``exact`` when every action
        set's observations are discrete (a ``Discrete``/``MultiDiscrete``/``MultiBinary``
        space, or a Box whose pilot walk of min(n_transitions, 1000) transitions repeats: at
        most half of its observation rows distinct), else ``cells``; ``cells`` whenever a
        ``discretizer`` is given. The choice is in ``attrs["method"]`` and
        ``attrs["method_choice"]``.
    categorical : list of int, optional
        With ``method="knn"``: observation columns matched exactly (e.g. a one-hot pick).
    k : int, default=3
        With ``method="knn"``: neighbours per sample.
    check_resolution : bool, default=True
        With cells: fit a second tessellation with ``n_cells // 4`` cells to the same walk
        (at most twice the cost of a run; skipped below 8 cells or for a discretizer without
        ``n_cells``/``n_clusters``) and warn with :class:`infocontrol.exceptions.ResolutionWarning`
        when the mean estimate of an action set changes by more than 25% of the larger
        reading, or the order of two action sets changes (differences of at most 0.01 nats
        count as none: noise, or a near tie). The coarse readings are kept
        (``coarse_*`` variables) and the finding in ``attrs["resolution_check"]``."""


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
    method="auto",
    categorical=None,
    k=3,
    check_resolution=True,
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
        Over dim ``run``: ``expected_mutual_information``, its bootstrap ``..._stderr``,
        ``n_samples`` and ``n_episodes``; for labelled states (``exact``, ``cells``) the
        sampling adequacy ``n_states_visited``, ``mean_samples_per_state`` and
        ``mean_samples_per_state_action``; with ``exact`` ``n_states``; with ``cells``
        ``n_cells``, ``empty_cell_fraction``, ``tessellation_inertia``, the resolution
        ``cell_diameter`` and ``mean_step`` and the check's ``coarse_n_cells``,
        ``coarse_cell_diameter`` and ``coarse_expected_mutual_information``. Scalars
        ``mean_expected_mutual_information`` and ``sem_expected_mutual_information``. Attributes:
        ``method`` and ``method_choice``, ``error_bar``, the JSON ``config``; with cells
        ``resolution``, ``mean_cell_diameter``, ``tessellation``, ``resolution_check`` and
        (if capped) ``n_cells_note``; with kNN ``quantity``, ``k``, ``n_transitions``,
        ``standardization``, ``categorical`` and ``bias_note``.

    Raises
    ------
    TypeError
        A non-callable or unpicklable factory, a non-Discrete action space, a bad executor,
        no ``n_cells`` for a cell estimate.
    ValueError
        Bad sizes or options (the message names the parameter), NaN observations.

    Warns
    -----
    ResolutionWarning
        A cell estimate that changes with the resolution (``check_resolution``).
    UndersampledWarning
        ``method="exact"`` on observations that rarely repeat (continuous ones).

    Notes
    -----
    {methods}

    Per run: O(n_transitions) environment steps, a Voronoi fit (see
    :class:`infocontrol.VoronoiDiscretizer`; the resolution check adds one with a quarter of
    the cells) and an O(N log N) estimate. Units: nats. Every count estimate is biased when
    ``mean_samples_per_state_action`` is small (~1 in the reference paper's regime; the
    plug-in upward by up to ~30%, Grassberger, the default, by up to ~13% either way): check
    it, and compare action sets at equal sampling. The standard error of the mean is over runs
    (the reference paper's error bar); it does not include the estimator's bias.

    References
    ----------
    .. [1] C. Fleer, H. Ritter, "Comparing action sets: mutual information as a measure of
       control", ICANN 2017, LNCS 10613, pp. 68-75.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import FiniteMDPEnv
    >>> env = FiniteMDPEnv.random(n_states=4, n_actions=3, rng=1)
    >>> ds = ic.measure_control(lambda: env, n_transitions=4000, n_runs=2,
    ...                         executor="serial", rng=0, progress=False)
    >>> ds.attrs["method"], ds.n_states.values.tolist()   # 4 positions: labelled exactly
    ('exact', [4, 4])
    >>> abs(float(ds.mean_expected_mutual_information) - env.exact_control_information()) < 0.02
    True

    Continuous observations are cut into cells, whose resolution the result states:

    >>> import gymnasium as gym
    >>> ds = ic.measure_control(lambda: gym.make("CartPole-v1"), n_transitions=2000,
    ...                         n_cells=40, n_runs=2, executor="serial", rng=0, progress=False)
    >>> ds.attrs["method"], ds.coarse_n_cells.values.tolist()
    ('cells', [10, 10])
    >>> ds.attrs["resolution"][:40]
    'control at the resolution of the cells: '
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
        check_resolution=check_resolution,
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
    method="auto",
    categorical=None,
    k=3,
    check_resolution=True,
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

    Warns
    -----
    ResolutionWarning
        A cell estimate, or the order of the action sets, that changes with the resolution
        (``check_resolution``).

    Notes
    -----
    {methods}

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
        check_resolution=check_resolution,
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


measure_control.__doc__ = measure_control.__doc__.replace(
    "{shared}", _SHARED_DOC.strip("\n")[4:]
).replace("{methods}", _METHODS_DOC.strip("\n")[4:])
rank_action_sets.__doc__ = (
    rank_action_sets.__doc__.replace("{shared}", _SHARED_DOC.strip("\n")[4:])
    .replace("{methods}", _METHODS_DOC.strip("\n")[4:])
    .replace("{{", "{")
    .replace("}}", "}")
)
