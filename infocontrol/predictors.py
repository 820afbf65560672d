"""Compare action sets by several predictors of learning in one call (a sibling of
:func:`infocontrol.rank_action_sets`, with the same uncertainty columns).

Predictors: the paper's M (Voronoi cells, or kNN without cells), n-step M at a resolution
(:func:`infocontrol.reach_control_information`), the random policy's return and success rate
(:func:`infocontrol.random_policy_return`), imitation of a reference controller
(:func:`infocontrol.imitation`) and the first study's naive baselines (log of the number of
distinct actions, mean standardised displacement; as in ``examples/validation_study.py``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_bool, check_float, check_int, check_option
from infocontrol.baselines import SUCCESS

__all__ = ["PREDICTORS", "compare_predictors"]

#: Predictor name -> (long name, units, whether a larger value predicts better learning).
PREDICTORS = {
    "control_information": ("M on Voronoi cells (Grassberger), eq. 4", "nats", True),
    "knn": ("M by k nearest neighbours (no cells)", "nats", True),
    "reach": ("n-step control information M_n at the resolution", "nats", True),
    "random_return": ("mean return of the uniform random policy", "return", True),
    "success_rate": ("random episodes that terminate before truncation", "1", True),
    "imitation": ("fidelity of the best imitation of the reference (0 = perfect)", "1", False),
    "policy_complexity": ("entropy H(A*) of the best-imitating action (plug-in)", "nats", False),
    "log_actions": ("log of the number of distinct actions", "nats", True),
    "displacement": ("mean standardised step length of the random walk", "1", True),
}

_DEFAULT = ("control_information", "reach", "random_return", "success_rate", "log_actions",
            "displacement")  # fmt: skip
_WALK = ("control_information", "knn", "displacement")
_OWNER = "compare_predictors"


def _distinct_actions(env) -> int:
    """Distinct base actions of an action set: a repeated force or move adds no control.

    Reads ``env.actions`` (:class:`infocontrol.DiscreteActionSet`, ``ParameterActionSet``) or
    ``env.moves`` (``GridWorldEnv``), else the size of the action space.
    """
    for attribute in ("actions", "moves"):
        values = getattr(env, attribute, None)
        if values is not None:
            return len({tuple(np.ravel(v)) for v in values})
    return int(env.action_space.n)


def _displacement(tr) -> float:
    """Mean standardised step length ||(s' - s) / sd(s)||, episode ends excluded."""
    keep = ~(tr.terminated | tr.truncated)
    sd = tr.observations.std(axis=0)
    cols = sd > 0
    step = (tr.next_observations[keep][:, cols] - tr.observations[keep][:, cols]) / sd[cols]
    return float(np.linalg.norm(step, axis=1).mean())


def _check_action_sets(action_sets) -> dict:
    if not isinstance(action_sets, dict) or not action_sets:
        raise TypeError(
            f"The 'action_sets' parameter of {_OWNER} must be a non-empty dict of name -> "
            f"environment factory. Got {type(action_sets).__name__} instead."
        )
    for name, make in action_sets.items():
        if not isinstance(name, str) or not callable(make):
            raise TypeError(
                f"The 'action_sets' parameter of {_OWNER} must map str names to callables "
                f"returning a fresh environment; the entry {name!r} maps to "
                f"{type(make).__name__}."
            )
    return action_sets


def _check_predictors(predictors, reference) -> tuple[str, ...]:
    if isinstance(predictors, str) or not hasattr(predictors, "__iter__"):
        raise TypeError(
            f"The 'predictors' parameter of {_OWNER} must be a sequence of names from "
            f"{', '.join(repr(p) for p in PREDICTORS)}. Got {predictors!r} instead."
        )
    names = tuple(predictors)
    bad = [p for p in names if p not in PREDICTORS]
    if bad or not names or len(set(names)) != len(names):
        raise ValueError(
            f"The 'predictors' parameter of {_OWNER} must be a non-empty sequence of distinct "
            f"names from {', '.join(repr(p) for p in PREDICTORS)}. Got {predictors!r} instead."
        )
    if {"imitation", "policy_complexity"} & set(names) and not callable(reference):
        raise ValueError(
            f"The 'reference' parameter of {_OWNER} must be a callable env -> next observation "
            f"(see infocontrol.imitation) when 'imitation' or 'policy_complexity' is asked for. "
            f"Got {reference!r} instead."
        )
    return names


def _one_run(make_env, names, seed, cfg) -> dict:
    """(value, within-run stderr) of every predictor for one action set and one run."""
    from infocontrol.baselines import imitation, random_policy_return
    from infocontrol.control import control_information
    from infocontrol.discretize import VoronoiDiscretizer
    from infocontrol.knn import knn_control_information
    from infocontrol.reach import reach_control_information
    from infocontrol.sampling import random_walk

    walk_seed, cells_seed, knn_seed, reach_seed, return_seed, imitation_seed = seed.spawn(6)
    out = {}
    if set(_WALK) & set(names):
        tr = random_walk(make_env(), cfg["n_transitions"], rng=walk_seed)
        if "displacement" in names:
            out["displacement"] = (_displacement(tr), math.nan)
        if "control_information" in names:
            points = np.vstack([tr.observations, tr.next_observations[tr.terminated]])
            n_cells = min(cfg["n_cells"], len(np.unique(points, axis=0)))
            disc = VoronoiDiscretizer(n_cells, rng=cells_seed).fit(points)
            ci = control_information(disc.predict(tr.observations), tr.actions,
                                     disc.predict(tr.next_observations), estimator="grassberger",
                                     n_states=n_cells, n_actions=tr.n_actions)  # fmt: skip
            out["control_information"] = (ci.expected, ci.stderr)
        if "knn" in names:
            ci = knn_control_information(tr.observations, tr.actions, tr.next_observations,
                                         k=cfg["k"], rng=knn_seed)  # fmt: skip
            out["knn"] = (ci.expected, ci.stderr)
    if "reach" in names:
        r = reach_control_information(make_env, horizon=cfg["horizon"],
                                      resolution=cfg["resolution"], n_starts=cfg["n_starts"],
                                      n_sequences=cfg["n_sequences"], scale=cfg["scale"],
                                      rng=reach_seed)  # fmt: skip
        out["reach"] = (r.expected, r.stderr)
    if {"random_return", "success_rate"} & set(names):
        r = random_policy_return(make_env, n_episodes=cfg["n_episodes"], rng=return_seed,
                                 success=cfg["success"])  # fmt: skip
        n = r.returns.size
        out["random_return"] = (r.mean, r.sem)
        p = r.success_rate
        out["success_rate"] = (p, math.sqrt(p * (1 - p) / (n - 1)) if n > 1 else math.nan)
    if {"imitation", "policy_complexity"} & set(names):
        r = imitation(make_env, cfg["reference"], n_states=cfg["n_states"], scale=cfg["scale"],
                      rng=imitation_seed)  # fmt: skip
        out["imitation"] = (r.fidelity, r.fidelity_stderr)
        out["policy_complexity"] = (r.policy_entropy, math.nan)
    if "log_actions" in names:
        out["log_actions"] = (math.log(_distinct_actions(make_env())), math.nan)
    return out


def compare_predictors(
    action_sets,
    *,
    predictors=_DEFAULT,
    rng=None,
    n_runs=3,
    reference=None,
    n_transitions=5000,
    n_cells=None,
    k=3,
    horizon=4,
    resolution=0.1,
    n_starts=32,
    n_sequences=128,
    n_episodes=50,
    success="terminated",
    n_states=50,
    scale=None,
    progress=False,
) -> xr.Dataset:
    """Compute several predictors of learning for a dict of action sets, with error bars.

    Parameters
    ----------
    action_sets : dict of str to callable
        Action-set name -> factory of a fresh Gymnasium environment using that action set (as
        for :func:`infocontrol.rank_action_sets`).
    predictors : sequence of str, default=("control_information", "reach", "random_return", \
"success_rate", "log_actions", "displacement")
        Names from :data:`PREDICTORS`: ``control_information`` (M on ``n_cells`` Voronoi cells,
        Grassberger), ``knn`` (M by kNN), ``reach`` (M_n, ``horizon`` steps at ``resolution``),
        ``random_return`` and ``success_rate`` (``n_episodes`` random episodes),
        ``imitation`` and ``policy_complexity`` (``n_states`` states, needs ``reference``),
        ``log_actions``, ``displacement`` (of the walk of ``n_transitions`` steps).
    rng : None, int, SeedSequence or Generator, optional
        Run r of every action set uses the same spawned seed (common random numbers across
        action sets), split into independent streams per predictor.
    n_runs : int >= 1, default=3
        Independent runs per action set behind ``mean``, ``sem`` and ``probability_beats``.
    reference : callable, optional
        The reference controller of :func:`infocontrol.imitation` (``domains/references.py``).
    n_transitions : int, default=5000
        Length of the random walk of ``control_information``, ``knn`` and ``displacement``.
    n_cells : int, optional
        Voronoi cells of ``control_information``; default ``n_transitions // 20``.
    k : int, default=3
        Neighbours of ``knn``.
    horizon, resolution, n_starts, n_sequences
        Of ``reach`` (see :func:`infocontrol.reach_control_information`; ``resolution=None``
        reads exact labels).
    n_episodes : int, default=50
        Episodes of ``random_return`` and ``success_rate``.
    success : {"terminated", "truncated"}, default="terminated"
        What ``success_rate`` counts: episodes that terminate (a goal reached), or, for a task
        whose termination is a failure (CartPole), episodes that last to the time limit (see
        :func:`infocontrol.random_policy_return`).
    n_states : int, default=50
        Sampled states of ``imitation`` and ``policy_complexity``.
    scale : array_like of shape (n_features,), optional
        A common standardisation of ``reach`` and ``imitation`` for every action set (see
        :func:`infocontrol.reach_control_information`); default: each set's own walk's.
    progress : bool, default=False
        Show a tqdm bar over the (action set, run) units.

    Returns
    -------
    xarray.Dataset
        Dims ``action_set``, ``predictor``, ``run``: ``value`` (per run), ``value_stderr``
        (the run's own standard error where the predictor has one, else NaN); over
        (``action_set``, ``predictor``): ``mean``, ``sem`` (over runs; NaN for one run) and
        ``rank`` (1 = predicted to learn best: highest value, or lowest for ``imitation`` and
        ``policy_complexity``; ties averaged); ``probability_beats`` over (``action_set``,
        ``versus``, ``predictor``): the probability that a run of one set is predicted better
        than a run of the other (all pairs of runs, ties 1/2). The ``predictor`` coordinate
        carries ``higher_is_better``.

    Raises
    ------
    TypeError
        ``action_sets`` not a non-empty dict of str -> callable; ``predictors`` not a sequence.
    ValueError
        An unknown or repeated predictor; ``imitation`` without a callable ``reference``; a
        parameter out of range (the message names it). Errors of the underlying functions
        name their parameters.

    Notes
    -----
    Runs are serial, in this process (each predictor's cost is that of its function; the
    walk is shared by ``control_information``, ``knn`` and ``displacement``).
    ``log_actions`` is deterministic (``sem`` 0) and ``policy_complexity`` has no within-run
    error. ``probability_beats`` is the Mann-Whitney probability, as in
    :func:`infocontrol.rank_action_sets`: a description of how separated the runs are, not
    a test.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import GridWorldEnv
    >>> sets = {"4": lambda: GridWorldEnv(4, "4", max_episode_steps=30),
    ...         "knight": lambda: GridWorldEnv(4, "knight", max_episode_steps=30)}
    >>> ds = ic.compare_predictors(sets, predictors=["log_actions", "reach", "success_rate"],
    ...                            resolution=None, horizon=2, n_starts=8, n_episodes=40,
    ...                            n_runs=2, rng=0)
    >>> ds["mean"].sel(predictor="log_actions").round(4).values.tolist()
    [1.3863, 2.0794]
    >>> ds["rank"].sel(predictor="reach").values.tolist()   # the four moves reach more cells
    [1.0, 2.0]
    """
    action_sets = _check_action_sets(action_sets)
    names = _check_predictors(predictors, reference)
    n_runs = check_int(n_runs, "n_runs", low=1, owner=_OWNER)
    n_transitions = check_int(n_transitions, "n_transitions", low=2, owner=_OWNER)
    n_cells = n_transitions // 20 if n_cells is None else n_cells
    cfg = {
        "n_transitions": n_transitions,
        "n_cells": check_int(n_cells, "n_cells", low=1, owner=_OWNER),
        "k": check_int(k, "k", low=1, owner=_OWNER),
        "horizon": check_int(horizon, "horizon", low=1, owner=_OWNER),
        "resolution": None if resolution is None else check_float(
            resolution, "resolution", low=0.0, low_open=True, owner=_OWNER),
        "n_starts": check_int(n_starts, "n_starts", low=1, owner=_OWNER),
        "n_sequences": check_int(n_sequences, "n_sequences", low=1, owner=_OWNER),
        "n_episodes": check_int(n_episodes, "n_episodes", low=1, owner=_OWNER),
        "n_states": check_int(n_states, "n_states", low=1, owner=_OWNER),
        "success": success,
    }  # fmt: skip
    check_option(success, "success", SUCCESS, owner=_OWNER)  # before any run starts
    check_bool(progress, "progress", owner=_OWNER)
    seeds = as_seed_sequence(rng, _OWNER).spawn(n_runs)
    sets = list(action_sets)
    value = np.full((len(sets), len(names), n_runs), np.nan)
    value_se = np.full_like(value, np.nan)
    units = [(i, r) for i in range(len(sets)) for r in range(n_runs)]
    if progress:
        from tqdm.auto import tqdm

        units = tqdm(units, desc=_OWNER, unit="run")
    for i, r in units:
        out = _one_run(action_sets[sets[i]], names, seeds[r],
                       {**cfg, "reference": reference, "scale": scale})  # fmt: skip
        for j, name in enumerate(names):
            value[i, j, r], value_se[i, j, r] = out[name]

    from scipy.stats import rankdata

    better = np.array([PREDICTORS[p][2] for p in names])
    sign = np.where(better, 1.0, -1.0)[None, :, None]
    mean = value.mean(axis=2)
    sem = np.full_like(mean, np.nan)
    if n_runs > 1:
        sem = value.std(axis=2, ddof=1) / math.sqrt(n_runs)
    rank = rankdata(-sign[..., 0] * mean, axis=0)  # per predictor, over the action sets
    signed = sign * value
    diff = signed[:, None, :, :, None] - signed[None, :, :, None, :]  # (set, versus, pred, r, r)
    beats = (diff > 0).mean(axis=(3, 4)) + 0.5 * (diff == 0).mean(axis=(3, 4))
    per = [PREDICTORS[p] for p in names]
    units_of = ",".join(u for _, u, _ in per)
    ds = xr.Dataset(
        {
            "value": (("action_set", "predictor", "run"), value,
                      {"long_name": "predictor value of the run", "units": units_of}),
            "value_stderr": (("action_set", "predictor", "run"), value_se,
                             {"long_name": "the run's own standard error (NaN if none)",
                              "units": units_of}),
            "mean": (("action_set", "predictor"), mean,
                     {"long_name": "mean over runs", "units": units_of}),
            "sem": (("action_set", "predictor"), sem,
                    {"long_name": "standard error of the mean over runs", "units": units_of}),
            "rank": (("action_set", "predictor"), rank.astype(np.float64),
                     {"long_name": "rank by mean (1 = predicted to learn best)", "units": "1"}),
            "probability_beats": (("action_set", "versus", "predictor"), beats,
                                  {"long_name": "P(a run of action_set is predicted better "
                                   "than a run of versus)", "units": "1"}),
        },
        coords={
            "action_set": sets,
            "versus": sets,
            "predictor": list(names),
            "higher_is_better": ("predictor", better),
            "predictor_long_name": ("predictor", [ln for ln, _, _ in per]),
            "predictor_units": ("predictor", [u for _, u, _ in per]),
            "run": np.arange(n_runs),
        },
        attrs={"config": json.dumps({**cfg, "predictors": list(names), "n_runs": n_runs,
                                     "reference": getattr(reference, "__name__", str(reference))
                                     if reference is not None else "",
                                     "scale": None if scale is None
                                     else np.asarray(scale, float).tolist()})},
    )  # fmt: skip
    return ds
