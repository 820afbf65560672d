"""The units of work of the Table 1 reproduction: one MI run of a frame, one learning run.

A unit is a JSON-like dict holding everything its result depends on (built by
``examples/reproduce_table1.py``'s ``build_units``); :func:`run_unit` maps it to an
``xarray.Dataset`` from that dict alone, so a unit gives the same numbers in any process, on any
executor, in any order (see :func:`infocontrol.study.run_study`).

- **Control** (``kind`` ``"mi"`` or ``"mi_shared"``): a uniform random walk collects
  (s, a, s') tuples, the 11-D perception is tessellated into Voronoi cells, and eqs. (1)-(4) of
  Fleer & Ritter (2017) give M with the paper's plug-in estimator and with corrected ones.
- **Learning** (``kind`` ``"learn"``): epsilon-greedy Q(lambda) with a Gaussian RBF or a fixed
  sparse representation on one frame x scenario, evaluated greedily at checkpoints.

Seeds come from :func:`infocontrol.study.unit_seed` with keys that leave the frame out: run r of
every frame starts from the same random numbers (common random numbers), which sharpens the
comparison between frames. The committed results under ``paper/results/`` were computed by this
code; ``paper/verify_units.py`` reruns them and compares value by value, so any change here that
alters a number is a bug.

A unit's identity is its configuration and the code digest of :func:`run_unit`
(:func:`infocontrol.study.code_digest`: its code and that of the functions of this module it
calls, with the constants they read), recorded by ``run_study`` in every unit's sidecar. After a
change to these functions a rerun recomputes the units; for a change that alters no number
(``paper/verify_units.py`` finds a sample identical), ``paper/stamp_units.py`` gives the
committed units the new digest (``tests/test_unit_digest.py`` fails until it has).
"""

from __future__ import annotations

import time

import numpy as np
import xarray as xr

import infocontrol as ic
from infocontrol.learning import RBF, FixedSparse, QLambda, run_learning
from infocontrol.study import unit_seed

from .env import SCENARIOS, MediatedInteractionEnv

__all__ = [
    "LEARN",
    "MI",
    "PICK_COLUMNS",
    "REPRESENTATION_IDS",
    "control_from_walk",
    "learning_unit",
    "make_env",
    "mi_shared_unit",
    "mi_unit",
    "parse_estimate",
    "run_unit",
    "walk_unit",
]

PICK_COLUMNS = (6, 7, 8, 9, 10)  # the one-hot pick in the 11-D observation
REPRESENTATION_IDS = ("rbf", "fsr")
MI, LEARN = 0, 1  # first element of every unit's spawn key


def make_env(cfg: dict, frame: str, scenario: str) -> MediatedInteractionEnv:
    """The environment of a unit: ``frame`` x ``scenario`` in the unit's world.

    Parameters
    ----------
    cfg : dict
        A unit (or the science fields of a config): ``action_noise``, ``max_steps`` and
        optionally ``world``. A unit without ``world`` is a world v1 unit: the committed Table 1
        results were keyed before worlds were named.
    frame, scenario : str
        Names in ``domains.mediated.FRAMES`` and ``SCENARIOS``.

    Returns
    -------
    MediatedInteractionEnv

    Examples
    --------
    >>> from domains.mediated.units import make_env
    >>> make_env({"action_noise": 0.1, "max_steps": 100}, "world", "single").world
    'v1'
    """
    return MediatedInteractionEnv(
        frame=frame,
        scenario=scenario,
        world=cfg.get("world", "v1"),
        action_noise=cfg["action_noise"],
        max_steps=cfg["max_steps"],
    )


def parse_estimate(name: str) -> tuple[str, str | None]:
    """``'estimator[+correction]'`` -> ``(estimator, correction or None)``.

    Examples
    --------
    >>> from domains.mediated.units import parse_estimate
    >>> parse_estimate("plugin+shuffle"), parse_estimate("grassberger")
    (('plugin', 'shuffle'), ('grassberger', None))
    """
    est, _, corr = name.partition("+")
    return est, (corr or None)


def walk_unit(cfg: dict, frame: str, run: int) -> dict:
    """One random walk of ``frame``: the raw (s, a, s') samples, as arrays.

    Parameters
    ----------
    cfg : dict
        The unit: ``seed``, ``mi_scenario``, ``mi_transitions`` and what :func:`make_env` reads.
    frame : str
    run : int
        The run index; the seed is ``unit_seed(seed, MI, run, 0)``, the same for every frame.

    Returns
    -------
    dict
        ``obs``, ``act``, ``nxt``: observations (n, 11), actions (n,), next observations.
    """
    env = make_env(cfg, frame, cfg["mi_scenario"])
    walk_seed = unit_seed(cfg["seed"], MI, run, 0)
    tr = ic.random_walk(env, cfg["mi_transitions"], rng=walk_seed, progress=False)
    return dict(obs=tr.observations, act=tr.actions, nxt=tr.next_observations)


def control_from_walk(cfg: dict, walks: list[dict], run: int) -> list[dict]:
    """Tessellate and estimate M for each walk (one per frame, or a single one).

    Parameters
    ----------
    cfg : dict
        The unit: ``seed``, ``mi_cells``, ``tessellation`` (``'shared'`` fits one Voronoi
        tessellation to all walks pooled, otherwise each walk gets its own) and ``estimates``
        (``'estimator[+correction]'`` names, or ``'knn'`` for
        :func:`infocontrol.knn_control_information`, k = 3, no cells).
    walks : list of dict
        Outputs of :func:`walk_unit`.
    run : int
        Seeds the cells (``unit_seed(seed, MI, run, 1)``) and the estimators' own randomness.

    Returns
    -------
    list of dict
        Per walk: M per estimate [nats], ``mean_samples_per_state``,
        ``mean_samples_per_state_action``, ``n_states_visited`` and ``empty_cell_fraction``.

    Notes
    -----
    Cost: one k-means fit of ``mi_cells`` centres per walk (or one in all), then O(n) per
    estimate; a paper-scale unit (200,000 tuples, 10,000 cells) takes ~7 s.
    """
    cells_seed, est_seed = unit_seed(cfg["seed"], MI, run, 1).spawn(2)
    n_cells = cfg["mi_cells"]

    def fit(X):
        return ic.VoronoiDiscretizer(n_cells, categorical=list(PICK_COLUMNS), rng=cells_seed).fit(X)

    shared = None
    if cfg["tessellation"] == "shared":
        shared = fit(np.vstack([w["obs"] for w in walks]))
    # One stream per estimate, the same for every walk (common random numbers with a shared
    # tessellation too). Estimate k takes child k of the k-th batch of spawns, which is how the
    # streams were first drawn; kept so that stored units stay valid.
    # 'knn' has a stream of its own, so that adding it leaves the cell estimates' streams alone.
    cell_estimates = [e for e in cfg["estimates"] if e != "knn"]
    n_est = len(cell_estimates)
    est_rngs = [est_seed.spawn(n_est)[k] for k in range(n_est)]
    results = []
    for w in walks:
        disc = shared if shared is not None else fit(w["obs"])
        s, s_next = disc.predict(w["obs"]), disc.predict(w["nxt"])
        row = {"empty_cell_fraction": float(1.0 - np.unique(s).size / n_cells)}
        if "knn" in cfg["estimates"]:
            row["knn"] = ic.knn_control_information(
                w["obs"],
                w["act"],
                w["nxt"],
                k=3,
                categorical=list(PICK_COLUMNS),
                rng=unit_seed(cfg["seed"], MI, run, 2),
            ).expected
        for k, name in enumerate(cell_estimates):
            est, corr = parse_estimate(name)
            ci = ic.control_information(
                s,
                w["act"],
                s_next,
                estimator=est,
                correction=corr,
                n_states=n_cells,
                n_actions=17,
                rng=est_rngs[k],
            )
            row[name] = ci.expected
            row["mean_samples_per_state"] = ci.mean_samples_per_state
            row["mean_samples_per_state_action"] = ci.mean_samples_per_state_action
            row["n_states_visited"] = ci.n_states_visited
        results.append(row)
    return results


def mi_unit(cfg: dict, frame: str, run: int) -> xr.Dataset:
    """M of one frame from one random walk (per-run tessellation).

    Parameters
    ----------
    cfg : dict
        The unit (see :func:`control_from_walk`).
    frame : str
    run : int

    Returns
    -------
    xarray.Dataset
        Over ``run`` x ``frame`` (x ``estimate``): ``expected_mutual_information`` [nats], the
        sampling diagnostics, and ``seconds`` (compute time, the only value that varies between
        reruns).
    """
    t0 = time.perf_counter()
    (row,) = control_from_walk(cfg, [walk_unit(cfg, frame, run)], run)
    return _mi_dataset(cfg, [frame], run, [row], time.perf_counter() - t0)


def mi_shared_unit(cfg: dict, run: int) -> xr.Dataset:
    """M of every frame from run ``run``'s walks, on one tessellation fit to all of them.

    Parameters
    ----------
    cfg : dict
        The unit, with ``frames`` (see :func:`control_from_walk`).
    run : int

    Returns
    -------
    xarray.Dataset
        As :func:`mi_unit`, over every frame of ``cfg["frames"]``.
    """
    t0 = time.perf_counter()
    walks = [walk_unit(cfg, f, run) for f in cfg["frames"]]
    rows = control_from_walk(cfg, walks, run)
    return _mi_dataset(cfg, cfg["frames"], run, rows, time.perf_counter() - t0)


def _mi_dataset(cfg, frames, run, rows, seconds) -> xr.Dataset:
    est = list(cfg["estimates"])
    M = np.array([[r[e] for e in est] for r in rows])
    ds = xr.Dataset(
        {
            "expected_mutual_information": (
                ("frame", "estimate"),
                M,
                {"units": "nats", "long_name": "expected mutual information M(S', A)"},
            ),
            "mean_samples_per_state": (
                "frame",
                [r["mean_samples_per_state"] for r in rows],
                {"units": "1", "long_name": "samples per visited state"},
            ),
            "mean_samples_per_state_action": (
                "frame",
                [r["mean_samples_per_state_action"] for r in rows],
                {"units": "1", "long_name": "samples per visited (state, action) pair"},
            ),
            "n_states_visited": (
                "frame",
                np.array([r["n_states_visited"] for r in rows], dtype=np.int64),
                {"units": "1", "long_name": "visited cells"},
            ),
            "empty_cell_fraction": (
                "frame",
                [r["empty_cell_fraction"] for r in rows],
                {"units": "1", "long_name": "fraction of cells never visited"},
            ),
            "seconds": (
                "frame",
                np.full(len(frames), seconds / len(frames)),
                {"units": "s", "long_name": "compute time of the unit, per frame"},
            ),
        },
        coords={"frame": list(frames), "estimate": est},
    )
    return ds.expand_dims(run=[run])


def learning_unit(cfg: dict, frame: str, scenario: str, representation: str, run: int):
    """One learning run: Q(lambda) on ``frame`` x ``scenario`` x ``representation``.

    Parameters
    ----------
    cfg : dict
        The unit: ``seed``, the learner's hyper-parameters (``lam``, ``gamma``, ``epsilon``,
        ``step_size``, ``a0``, ``boyan_n0``, ``traces``), the representation's (``rbf_centers``,
        ``rbf_resolution``, ``fsr_bins``), ``learn_steps``, ``n_checkpoints``,
        ``eval_episodes`` and what :func:`make_env` reads.
    frame, scenario : str
    representation : {'rbf', 'fsr'}
        Gaussian RBF (centres drawn from the unit's seed) or the fixed sparse representation.
    run : int
        With the scenario and representation (by their fixed index, not their position in a
        grid), the spawn key of the seed; the frame is not in it.

    Returns
    -------
    xarray.Dataset
        Over ``frame`` x ``scenario`` x ``representation`` x ``run`` x ``checkpoint``:
        ``mean_return`` (<R>, the mean greedy return), ``success_rate``,
        ``mean_episode_length``, and ``seconds`` (wall time of the unit).

    Raises
    ------
    ValueError
        An unknown representation.

    Notes
    -----
    Cost O(learn_steps + n_checkpoints x eval_episodes x max_steps) environment steps; a
    paper-scale unit (500,000 steps, 26 x 100 greedy episodes) takes ~10-15 s.
    """
    t0 = time.perf_counter()
    # Fixed indices (not positions in cfg lists), so a unit's seed never depends on the grid.
    s_i, r_i = SCENARIOS.index(scenario), REPRESENTATION_IDS.index(representation)
    rep_seed, agent_seed, env_seed = unit_seed(cfg["seed"], LEARN, s_i, r_i, run).spawn(3)
    env = make_env(cfg, frame, scenario)
    low, high = env.observation_space.low, env.observation_space.high
    if representation == "rbf":
        rep = RBF(
            low,
            high,
            n_centers=cfg["rbf_centers"],
            resolution=tuple(cfg["rbf_resolution"]),
            categorical=list(PICK_COLUMNS),
            rng=rep_seed,
        )
    elif representation == "fsr":
        rep = FixedSparse(low, high, bins=cfg["fsr_bins"], categorical=list(PICK_COLUMNS))
    else:
        raise ValueError(f"Unknown representation {representation!r}; expected 'rbf' or 'fsr'.")
    step_size = (
        cfg["step_size"] if cfg["step_size"] in ("boyan", "dabney") else float(cfg["step_size"])
    )
    agent = QLambda(
        rep,
        env.action_space.n,
        lam=cfg["lam"],
        gamma=cfg["gamma"],
        epsilon=cfg["epsilon"],
        step_size=step_size,
        traces=cfg["traces"],
        a0=cfg["a0"],
        boyan_n0=cfg["boyan_n0"],
        rng=agent_seed,
    )
    ds = run_learning(
        lambda: make_env(cfg, frame, scenario),
        agent,
        total_steps=cfg["learn_steps"],
        n_checkpoints=cfg["n_checkpoints"],
        eval_episodes=cfg["eval_episodes"],
        rng=env_seed,
        progress=False,
    )
    ds = ds[["mean_return", "success_rate", "mean_episode_length"]]
    ds["seconds"] = ((), time.perf_counter() - t0, {"units": "s", "long_name": "wall time"})
    ds.attrs = {}
    return ds.expand_dims(
        frame=[frame], scenario=[scenario], representation=[representation], run=[run]
    )


def run_unit(unit: dict) -> xr.Dataset:
    """Run one unit of the grid from its configuration alone (what the workers execute).

    Parameters
    ----------
    unit : dict
        ``kind`` is ``'mi'`` (:func:`mi_unit`), ``'mi_shared'`` (:func:`mi_shared_unit`) or
        ``'learn'`` (:func:`learning_unit`); the other fields are theirs.

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    ValueError
        An unknown kind.

    Examples
    --------
    >>> from domains.mediated.units import run_unit
    >>> unit = {"kind": "mi", "frame": "world", "run": 0, "seed": 1, "action_noise": 0.1,
    ...         "max_steps": 100, "mi_transitions": 300, "mi_cells": 10,
    ...         "mi_scenario": "mixed", "tessellation": "per_run", "estimates": ["plugin"]}
    >>> ds = run_unit(unit)
    >>> ds["expected_mutual_information"].dims
    ('run', 'frame', 'estimate')
    """
    if unit["kind"] == "mi":
        return mi_unit(unit, unit["frame"], unit["run"])
    if unit["kind"] == "mi_shared":
        return mi_shared_unit(unit, unit["run"])
    if unit["kind"] == "learn":
        return learning_unit(
            unit, unit["frame"], unit["scenario"], unit["representation"], unit["run"]
        )
    raise ValueError(f"Unknown unit kind {unit['kind']!r}.")
