"""Reproduce Table 1 of Fleer & Ritter (ICANN 2017) end to end.

For each of the six coordinate frames (action sets) of the mediated-interaction domain:

1. **Control.** A uniform random walk collects (s, a, s') tuples; the 11-D perception is
   tessellated into Voronoi cells; eqs. (1)-(4) give the expected mutual information M between
   action and next state -- with the paper's plug-in estimator and with bias-corrected ones.
2. **Learning.** epsilon-greedy Q(lambda) with linear function approximation (Gaussian RBF and a
   binary fixed sparse representation) learns each of the three scenarios; the greedy policy is
   evaluated at checkpoints, and R_global sums the mean return <R> over scenarios,
   representations and checkpoints.

Then the two rankings are compared (Spearman rho, Kendall tau, bootstrap interval, exact
permutation p-value) and printed next to the paper's Table 1.

Every unit of work (one MI run of one frame, one learning run of one frame x scenario x
representation) is independent, seeded from one ``SeedSequence``, executed through any
``concurrent.futures.Executor`` (local processes, or a Dask cluster), and written to ``--out`` as
soon as it finishes, keyed by its configuration: the same command after an interruption resumes.
Each invocation appends its wall time and what it found and left to ``--out``/runs.jsonl.

    python examples/reproduce_table1.py                       # quick scale, minutes
    python examples/reproduce_table1.py --scale paper --jobs 2 --out results/paper
    python examples/reproduce_table1.py --scale paper --dask tcp://scheduler:8786
    python examples/reproduce_table1.py --scale smoke --dask-local 2
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cloudpickle
import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a source checkout without installing
    sys.path.insert(0, str(ROOT))

import infocontrol as ic  # noqa: E402
from domains.mediated import FRAMES, SCENARIOS, WORLDS, MediatedInteractionEnv  # noqa: E402
from infocontrol._validation import check_float, check_int  # noqa: E402
from infocontrol.learning import RBF, FixedSparse, QLambda, run_learning  # noqa: E402
from infocontrol.ranking import ranks_within_error  # noqa: E402

# The paper's Table 1 (R_global, M in nats), for the side-by-side comparison.
PAPER_TABLE1 = {
    "disc_hook_goal": ((1183.25, 36.3358), (1.8147, 0.0020)),
    "disc_hook_fixpoint": ((650.54, 38.2204), (1.7786, 0.0028)),
    "fixpoint_fixpoint": ((547.015, 50.0568), (1.7581, 0.0029)),
    "goal_hook_fixpoint": ((471.995, 41.7003), (1.8038, 0.0015)),
    "centroid_fixpoint": ((235.925, 23.3319), (1.7645, 0.0032)),
    "world": ((135.96, 9.23605), (1.7364, 0.0028)),
}
PAPER_FIGURE = {
    "world": "2a",
    "centroid_fixpoint": "2b",
    "fixpoint_fixpoint": "2c",
    "disc_hook_goal": "2d",
    "disc_hook_fixpoint": "2e",
    "goal_hook_fixpoint": "2f",
}
PICK_COLUMNS = (6, 7, 8, 9, 10)  # the one-hot pick in the 11-D observation
REPRESENTATION_IDS = ("rbf", "fsr")


@dataclass
class Config:
    """Everything that determines the results. Every field is a command-line option."""

    scale: str = "quick"
    """Preset the other defaults come from: 'smoke' (CI), 'quick' (minutes) or 'paper'."""
    seed: int = 2017
    """Root of every random number: each unit's seed is spawned from SeedSequence(seed)."""
    out: str = "results/quick"
    """Directory of the finished units, the assembled netCDF files, table1.md and figures."""
    frames: tuple[str, ...] = tuple(FRAMES)
    """Action sets compared (names of domains.mediated.FRAMES, the paper's 2a-2f)."""
    world: str = "v1"
    """World preset of domains.mediated.WORLDS: 'v1' (the committed Table 1 results; its units
    carry no 'world' key, so they keep their keys) or 'v2' (calibrated: paper/CALIBRATION.md)."""
    scenarios: tuple[str, ...] = SCENARIOS
    """Learning scenarios summed into R_global."""
    representations: tuple[str, ...] = ("rbf", "fsr")
    """Function approximators summed into R_global: Gaussian RBF and fixed sparse (FSR)."""
    action_noise: float = 0.1
    """Probability that the environment executes a uniformly random action instead."""
    max_steps: int = 100
    """Episode length limit (truncation)."""

    # --- control (the paper's Sect. 4, first paragraph) ---
    mi_runs: int = 5
    """Independent random walks per frame; M is reported as mean +- SEM over them."""
    mi_transitions: int = 50_000
    """(s, a, s') tuples per random walk (paper: 200,000)."""
    mi_cells: int = 2_500
    """Voronoi cells of the perception space (paper: 10,000)."""
    mi_scenario: str = "mixed"
    """Scenario the random walk resets into."""
    tessellation: str = "per_run"
    """'per_run': each walk fits its own cells; 'shared': one tessellation per run index,
    fit on the pooled walks of all frames (so all frames are measured on the same states)."""
    estimates: tuple[str, ...] = (
        "plugin",
        "miller_madow",
        "grassberger",
        "grassberger+extrapolation",
        "plugin+panzeri_treves",
        "plugin+shuffle",
    )
    """M estimates, 'estimator[+correction]'; the first one is the paper's and ranks Table 1.
    Grassberger (+ extrapolation) is the README's advice at ~20 samples per state; the shuffle
    correction tests for any control at all and overcorrects when there is some. 'knn' adds
    ic.knn_control_information (k=3, no cells) for new runs: it is not in the defaults, whose
    unit keys the committed results are stored under."""

    # --- learning (the paper's Sect. 4, second part) ---
    learn_runs: int = 3
    """Independent learning runs per frame x scenario x representation (paper: 20)."""
    learn_steps: int = 100_000
    """Learning steps per run (paper: 500,000)."""
    n_checkpoints: int = 10
    """Greedy evaluations after step 0 (paper: 25); R_global sums these, not step 0."""
    eval_episodes: int = 20
    """Greedy episodes per evaluation (paper: 100)."""
    lam: float = 0.9
    """Eligibility-trace decay lambda (same for every frame)."""
    gamma: float = 0.95
    """Discount factor."""
    epsilon: float = 0.1
    """Exploration rate of the epsilon-greedy learner."""
    step_size: str = "boyan"
    """'boyan' (RLPy's decaying schedule, a0 and boyan_n0 below) or a constant float as text."""
    a0: float = 0.1
    """Initial step size of the boyan schedule (divided by the number of active features)."""
    boyan_n0: float = 1000.0
    """N0 of the boyan schedule."""
    traces: str = "capped"
    """Eligibility traces: RLPy's capped accumulating ('capped'), 'replacing', 'accumulating'."""
    rbf_centers: int = 200
    """Gaussian RBF centres, drawn uniformly in the observation box (plus pick indicators)."""
    rbf_resolution: tuple[float, float] = (2.0, 8.0)
    """(r_min, r_max): RBF widths uniform in [w/r_max, w/r_min], w the box width per dim."""
    fsr_bins: int = 20
    """Bins per distance of the fixed sparse representation (the pick: one per value)."""

    # --- execution (never part of a unit's key: it does not change results) ---
    jobs: int = 0
    """Local worker processes; 0 means all cores, 1 runs serially in this process."""
    dask: str = ""
    """Address of a Dask scheduler to run the units on (e.g. tcp://host:8786)."""
    dask_local: int = 0
    """Start a local Dask cluster with this many worker processes instead of a process pool."""
    progress: bool = True
    """Show a progress bar over units."""
    only: str = ""
    """Run only the 'mi' or the 'learn' units (a long grid in parts); the table is written once
    every unit is done."""

    EXECUTION_FIELDS = ("scale", "out", "jobs", "dask", "dask_local", "progress", "only")


PRESETS = {
    "smoke": dict(
        out="results/smoke",
        mi_runs=2,
        mi_transitions=3_000,
        mi_cells=100,
        learn_runs=2,
        learn_steps=1_000,
        n_checkpoints=2,
        eval_episodes=2,
        rbf_centers=20,
    ),
    "quick": dict(),  # the dataclass defaults
    "paper": dict(
        out="results/paper",
        mi_runs=20,
        mi_transitions=200_000,
        mi_cells=10_000,
        learn_runs=20,
        learn_steps=500_000,
        n_checkpoints=25,
        eval_episodes=100,
    ),
}


def make_config(scale: str = "quick", **overrides) -> Config:
    """The preset ``scale`` with ``overrides`` applied and checked.

    Unknown field names raise TypeError; bad values raise ValueError naming the field, here
    rather than later inside a worker.
    """
    if scale not in PRESETS:
        raise ValueError(f"The 'scale' must be one of {tuple(PRESETS)}. Got {scale!r} instead.")
    cfg = Config(scale=scale, **{**PRESETS[scale], **overrides})
    # Numbers are cast so that e.g. a0=1 and a0=1.0 give the same unit keys.
    for f in dataclasses.fields(Config):
        default, value = getattr(Config, f.name, None), getattr(cfg, f.name)
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            setattr(cfg, f.name, float(value))
    cfg.rbf_resolution = tuple(float(r) for r in cfg.rbf_resolution)
    # Counts: 0 only where it means something ('jobs' 0 = all cores, 'dask_local' 0 = off).
    for name in ("seed", "jobs", "dask_local"):
        check_int(getattr(cfg, name), name, low=0, owner="reproduce_table1")
    counts = ("max_steps", "mi_runs", "mi_transitions", "mi_cells", "learn_runs", "learn_steps")
    for name in (*counts, "n_checkpoints", "eval_episodes", "rbf_centers", "fsr_bins"):
        check_int(getattr(cfg, name), name, low=1, owner="reproduce_table1")
    for name in ("action_noise", "lam", "gamma", "epsilon"):
        check_float(getattr(cfg, name), name, low=0, high=1, owner="reproduce_table1")
    for name in ("a0", "boyan_n0"):
        check_float(getattr(cfg, name), name, low=0, low_open=True, owner="reproduce_table1")
    if len(cfg.rbf_resolution) != 2 or not 0 < cfg.rbf_resolution[0] <= cfg.rbf_resolution[1]:
        raise ValueError(
            "The 'rbf_resolution' option takes two numbers 0 < r_min <= r_max. "
            f"Got {cfg.rbf_resolution!r} instead."
        )

    def subset(name, allowed):
        values = getattr(cfg, name)
        bad = [v for v in values if v not in allowed]
        if bad or not values or len(set(values)) != len(values):
            raise ValueError(
                f"The '{name}' option takes distinct values among {tuple(allowed)}. "
                f"Got {values!r} instead."
            )

    subset("frames", tuple(FRAMES))
    subset("scenarios", SCENARIOS)
    subset("representations", REPRESENTATION_IDS)
    if cfg.mi_scenario not in SCENARIOS:
        raise ValueError(
            f"The 'mi_scenario' option must be one of {SCENARIOS}. Got {cfg.mi_scenario!r} instead."
        )
    if cfg.world not in WORLDS:
        raise ValueError(
            f"The 'world' option must be one of {tuple(WORLDS)}. Got {cfg.world!r} instead."
        )
    if cfg.tessellation not in ("per_run", "shared"):
        raise ValueError(
            "The 'tessellation' option must be 'per_run' or 'shared'. "
            f"Got {cfg.tessellation!r} instead."
        )
    if cfg.only not in ("", "mi", "learn"):
        raise ValueError(f"The 'only' option must be '', 'mi' or 'learn'. Got {cfg.only!r}.")
    if cfg.step_size not in ("boyan", "dabney"):
        try:
            float(cfg.step_size)
        except ValueError:
            raise ValueError(
                "The 'step_size' option must be 'boyan', 'dabney' or a number. "
                f"Got {cfg.step_size!r} instead."
            ) from None
    for name in cfg.estimates:
        if name == "knn":
            continue
        est, corr = _parse_estimate(name)
        if est not in ic.ENTROPY_ESTIMATORS or (corr and corr not in ic.MI_CORRECTIONS):
            raise ValueError(
                f"The 'estimates' option takes 'estimator[+correction]' with an estimator in "
                f"{ic.ENTROPY_ESTIMATORS} and a correction in {ic.MI_CORRECTIONS}. "
                f"Got {name!r} instead."
            )
    return cfg


def science(cfg: Config) -> dict:
    """The fields that determine results (execution fields dropped), as JSON-able values."""
    d = dataclasses.asdict(cfg)
    for k in Config.EXECUTION_FIELDS:
        d.pop(k)
    if d["world"] == "v1":  # the results made before worlds were named are v1 results
        d.pop("world")
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


# --------------------------------------------------------------------------------------------
# Units of work. Each depends only on its parameters and its spawned seed, never on order,
# worker or executor.
# --------------------------------------------------------------------------------------------
MI, LEARN = 0, 1  # first element of every unit's spawn key


def unit_seed(seed: int, *key: int) -> np.random.SeedSequence:
    """The SeedSequence reached by spawning along ``key`` from SeedSequence(seed).

    ``SeedSequence(seed).spawn(n)[i]`` is ``SeedSequence(seed, spawn_key=(i,))``; nesting
    spawns appends to the key. Building it from the key makes a unit's seed independent of how
    many other units exist, so adding runs or frames never changes a finished unit. The frame is
    deliberately not in the key: run r of every frame starts from the same random numbers
    (common random numbers), which sharpens the comparison between frames.
    """
    return np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in key))


def make_env(cfg: dict, frame: str, scenario: str):
    # The committed results are of world v1; configurations without a "world" are v1 runs.
    return MediatedInteractionEnv(
        frame=frame,
        scenario=scenario,
        world=cfg.get("world", "v1"),
        action_noise=cfg["action_noise"],
        max_steps=cfg["max_steps"],
    )


def _parse_estimate(name: str) -> tuple[str, str | None]:
    est, _, corr = name.partition("+")
    return est, (corr or None)


def walk_unit(cfg: dict, frame: str, run: int) -> dict:
    """One random walk of ``frame``: the raw (s, a, s') samples, as arrays."""
    env = make_env(cfg, frame, cfg["mi_scenario"])
    walk_seed = unit_seed(cfg["seed"], MI, run, 0)
    tr = ic.random_walk(env, cfg["mi_transitions"], rng=walk_seed, progress=False)
    return dict(obs=tr.observations, act=tr.actions, nxt=tr.next_observations)


def control_from_walk(cfg: dict, walks: list[dict], run: int) -> list[dict]:
    """Tessellate and estimate M for each walk (one per frame, or a single one)."""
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
            est, corr = _parse_estimate(name)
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
    """M of one frame from one random walk (per-run tessellation)."""
    t0 = time.perf_counter()
    (row,) = control_from_walk(cfg, [walk_unit(cfg, frame, run)], run)
    return _mi_dataset(cfg, [frame], run, [row], time.perf_counter() - t0)


def mi_shared_unit(cfg: dict, run: int) -> xr.Dataset:
    """M of every frame from run ``run``'s walks, on one tessellation fit to all of them."""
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
    """One learning run: Q(lambda) on ``frame`` x ``scenario`` x ``representation``."""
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
    """Run one unit of the grid from its configuration alone (what the workers execute)."""
    if unit["kind"] == "mi":
        return mi_unit(unit, unit["frame"], unit["run"])
    if unit["kind"] == "mi_shared":
        return mi_shared_unit(unit, unit["run"])
    if unit["kind"] == "learn":
        return learning_unit(
            unit, unit["frame"], unit["scenario"], unit["representation"], unit["run"]
        )
    raise ValueError(f"Unknown unit kind {unit['kind']!r}.")


# Part of every unit's key. Bump it whenever a change to the code (domain, learner, estimators)
# changes results, so that stored units computed by older code are never reused.
RESULTS_VERSION = 1

MI_KEYS = (
    "seed",
    "action_noise",
    "max_steps",
    "mi_transitions",
    "mi_cells",
    "mi_scenario",
    "tessellation",
    "estimates",
)
LEARN_KEYS = (
    "seed",
    "action_noise",
    "max_steps",
    "learn_steps",
    "n_checkpoints",
    "eval_episodes",
    "lam",
    "gamma",
    "epsilon",
    "step_size",
    "a0",
    "boyan_n0",
    "traces",
    "rbf_centers",
    "rbf_resolution",
    "fsr_bins",
)


def build_units(cfg: Config) -> list[dict]:
    """The grid: one configuration per unit, holding exactly what determines its result (so a
    unit is reused after a restart only if nothing it depends on changed). MI units first."""
    sci = science(cfg)
    version = {"results_version": RESULTS_VERSION}
    world = {"world": sci["world"]} if "world" in sci else {}
    mi_base = {**version, **world, **{k: sci[k] for k in MI_KEYS}}
    learn_base = {**version, **world, **{k: sci[k] for k in LEARN_KEYS}}
    units = []
    for run in range(cfg.mi_runs):
        if cfg.tessellation == "shared":
            units.append({"kind": "mi_shared", "frames": sci["frames"], "run": run, **mi_base})
        else:
            units += [{"kind": "mi", "frame": f, "run": run, **mi_base} for f in cfg.frames]
    for run in range(cfg.learn_runs):
        for frame in cfg.frames:
            for scenario in cfg.scenarios:
                for rep in cfg.representations:
                    units.append(
                        {
                            "kind": "learn",
                            "frame": frame,
                            "scenario": scenario,
                            "representation": rep,
                            "run": run,
                            **learn_base,
                        }
                    )
    return units


# --------------------------------------------------------------------------------------------
# Assembling, summarising, reporting
# --------------------------------------------------------------------------------------------
def assemble(cfg: Config, units: list[dict], results: list) -> tuple[xr.Dataset, xr.Dataset]:
    """Combine finished unit datasets into the MI and learning datasets of the whole grid."""
    mi_parts = [ds for u, ds in zip(units, results, strict=True) if u["kind"] != "learn"]
    learn_parts = [ds for u, ds in zip(units, results, strict=True) if u["kind"] == "learn"]
    mi = xr.combine_by_coords(mi_parts, data_vars="all", combine_attrs="drop").sortby("run")
    mi = mi.reindex(frame=list(cfg.frames), estimate=list(cfg.estimates))
    learn = xr.combine_by_coords(learn_parts, data_vars="all", combine_attrs="drop").sortby("run")
    learn = learn.reindex(
        frame=list(cfg.frames),
        scenario=list(cfg.scenarios),
        representation=list(cfg.representations),
    )
    attrs = {
        "config": json.dumps(science(cfg), sort_keys=True),
        "reference": "Fleer & Ritter, ICANN 2017, doi:10.1007/978-3-319-68600-4_9",
        "infocontrol_version": ic.__version__,
    }
    mi.attrs, learn.attrs = dict(attrs), dict(attrs)
    return mi, learn


def r_global(learn: xr.Dataset) -> xr.DataArray:
    """R_global of each frame and run: <R> summed over scenarios, representations and the
    checkpoints after step 0 (at most 10 x n_scenarios x n_representations x n_checkpoints)."""
    after_start = learn["mean_return"].isel(checkpoint=slice(1, None))
    return after_start.sum(("scenario", "representation", "checkpoint"), skipna=False)


def _sem(da, dim="run"):
    n = da.sizes[dim]
    return da.std(dim, ddof=1) / np.sqrt(n) if n > 1 else da.mean(dim) * np.nan


def _ranks(values):
    """Rank 1 = largest."""
    order = np.argsort(-np.asarray(values), kind="stable")
    ranks = np.empty(len(values), dtype=np.int64)
    ranks[order] = np.arange(1, len(values) + 1)
    return ranks


class _UNDEFINED_CORRELATION:  # noqa: N801 - a constant with the fields of RankCorrelation
    spearman = kendall = p_value = float("nan")
    spearman_ci = kendall_ci = (float("nan"), float("nan"))


def summarize(cfg: Config, mi: xr.Dataset, learn: xr.Dataset, *, n_bootstrap=2000) -> xr.Dataset:
    """Table 1 as a Dataset over ``frame``: R_global and M (per estimate) mean, SEM and rank,
    and the rank correlations of each M estimate with R_global."""
    R = r_global(learn)
    M = mi["expected_mutual_information"]
    ds = xr.Dataset(
        {
            "r_global": R.mean("run").assign_attrs(long_name="R_global (mean over runs)"),
            "r_global_sem": _sem(R).assign_attrs(long_name="R_global SEM"),
            "mutual_information": M.mean("run").assign_attrs(
                units="nats", long_name="M (mean over runs)"
            ),
            "mutual_information_sem": _sem(M).assign_attrs(units="nats", long_name="M SEM"),
            "samples_per_state": mi["mean_samples_per_state"].mean("run"),
            "samples_per_state_action": mi["mean_samples_per_state_action"].mean("run"),
            "empty_cell_fraction": mi["empty_cell_fraction"].mean("run"),
        }
    )
    ds["r_global_rank"] = ("frame", _ranks(ds["r_global"].values))
    # Frames within one SEM of each other share a rank: the runs cannot order them.
    tied, _ = ranks_within_error(ds["r_global"].values, ds["r_global_sem"].values)
    ds["r_global_tied_rank"] = ("frame", tied, {"long_name": "R_global rank, 1-SEM ties"})
    # Each scenario's share of R_global: a scenario no frame ever scores in shows as all 0.
    ds["r_scenario"] = (
        learn["mean_return"].isel(checkpoint=slice(1, None))
        .sum(("representation", "checkpoint"), skipna=False).mean("run")
        .assign_attrs(long_name="R_global's part from each scenario (mean over runs)")
    )  # fmt: skip
    ds["mutual_information_rank"] = (
        ("frame", "estimate"),
        np.stack(
            [_ranks(ds["mutual_information"].sel(estimate=e).values) for e in ds.estimate.values],
            axis=1,
        ),
    )
    rho, tau, rho_lo, rho_hi, tau_lo, tau_hi, p, rho_t, tau_t, p_t = ([] for _ in range(10))
    seeds = unit_seed(cfg.seed, 2).spawn(len(ds.estimate))
    for k, e in enumerate(ds.estimate.values):
        try:
            rc = ic.rank_correlation(
                ds["mutual_information"].sel(estimate=e).values,
                ds["r_global"].values,
                n_bootstrap=n_bootstrap,
                rng=seeds[k],
            )
        except ValueError:  # e.g. every frame at the same R_global in a tiny run: undefined
            rc = _UNDEFINED_CORRELATION
        try:  # against the tied ranks (negated: rank 1 is the highest score)
            rt = ic.rank_correlation(
                ds["mutual_information"].sel(estimate=e).values, -tied, n_bootstrap=0
            )
        except ValueError:
            rt = _UNDEFINED_CORRELATION
        rho_t.append(rt.spearman)
        tau_t.append(rt.kendall)
        p_t.append(rt.p_value)
        rho.append(rc.spearman)
        tau.append(rc.kendall)
        rho_lo.append(rc.spearman_ci[0])
        rho_hi.append(rc.spearman_ci[1])
        tau_lo.append(rc.kendall_ci[0])
        tau_hi.append(rc.kendall_ci[1])
        p.append(rc.p_value)
    for name, vals in [
        ("spearman", rho),
        ("kendall", tau),
        ("spearman_ci_low", rho_lo),
        ("spearman_ci_high", rho_hi),
        ("kendall_ci_low", tau_lo),
        ("kendall_ci_high", tau_hi),
        ("p_value", p),
        ("spearman_tied", rho_t),
        ("kendall_tied", tau_t),
        ("p_value_tied", p_t),
    ]:
        ds[name] = ("estimate", np.asarray(vals, dtype=float))
    ds.attrs = dict(mi.attrs)
    return ds


def _paper_ranks():
    frames = list(PAPER_TABLE1)
    return (
        dict(zip(frames, _ranks([PAPER_TABLE1[f][0][0] for f in frames]), strict=True)),
        dict(zip(frames, _ranks([PAPER_TABLE1[f][1][0] for f in frames]), strict=True)),
    )


def table1_markdown(summary: xr.Dataset, *, command: str = "") -> str:
    """Our Table 1 next to the paper's, ordered by our R_global, and the rank correlations."""
    est = [str(e) for e in summary.estimate.values]
    paper_r_rank, paper_m_rank = _paper_ranks()
    order = np.argsort(-summary["r_global"].values, kind="stable")
    cfg = json.loads(summary.attrs["config"])
    head = [
        "frame",
        "R_global (ours)",
        "rank",
        "R_global (paper)",
        "rank",
        f"M {est[0]} (ours) [nats]",
        "rank",
        "M (paper) [nats]",
        "rank",
    ]
    lines = []
    if command:  # a bare command is quoted; a sentence with its own quoting is kept
        lines += [f"Produced by {command if '`' in command else f'`{command}`'}.", ""]
    r_max = 10 * len(cfg["scenarios"]) * len(cfg["representations"]) * cfg["n_checkpoints"]
    lines += [
        f"Scale: {cfg['mi_runs']} MI runs x {cfg['mi_transitions']:,} random-walk tuples, "
        f"{cfg['mi_cells']:,} Voronoi cells ({cfg['tessellation']} tessellation); "
        f"{cfg['learn_runs']} learning runs x {cfg['learn_steps']:,} steps, "
        f"{cfg['n_checkpoints']} checkpoints x {cfg['eval_episodes']} greedy episodes, "
        f"{len(cfg['scenarios'])} scenarios x {len(cfg['representations'])} representations. "
        f"R_global is at most {r_max} here (paper: 1500). "
        "Errors are standard errors of the mean over runs.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for i in order:
        f = str(summary.frame.values[i])
        (pr, pr_e), (pm, pm_e) = PAPER_TABLE1.get(f, ((np.nan, np.nan), (np.nan, np.nan)))
        lines.append(
            f"| {f} ({PAPER_FIGURE.get(f, '-')}) "
            f"| {summary.r_global.values[i]:.2f} ± {summary.r_global_sem.values[i]:.2f} "
            f"| {_tied_label(summary.r_global_tied_rank.values, i)} | {pr:.2f} ± {pr_e:.2f} "
            f"| {paper_r_rank.get(f, '-')} "
            f"| {summary.mutual_information.values[i, 0]:.4f} ± "
            f"{summary.mutual_information_sem.values[i, 0]:.4f} "
            f"| {summary.mutual_information_rank.values[i, 0]} | {pm:.4f} ± {pm_e:.4f} "
            f"| {paper_m_rank.get(f, '-')} |"
        )
    lines += ["", "### M with every estimator, and how well each estimate was sampled", ""]
    head = (
        ["frame"]
        + [f"M {e}" for e in est]
        + ["samples / state", "samples / (state, action)", "empty cells"]
    )
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i in order:
        cells = [
            f"{summary.mutual_information.values[i, k]:.4f} ± "
            f"{summary.mutual_information_sem.values[i, k]:.4f} "
            f"(#{summary.mutual_information_rank.values[i, k]})"
            for k in range(len(est))
        ]
        lines.append(
            f"| {summary.frame.values[i]} | "
            + " | ".join(cells)
            + f" | {summary.samples_per_state.values[i]:.1f}"
            f" | {summary.samples_per_state_action.values[i]:.2f}"
            f" | {100 * summary.empty_cell_fraction.values[i]:.1f}% |"
        )
    lines += [
        "",
        f"### Rank correlation between M and R_global ({summary.sizes['frame']} frames)",
        "",
        "| M estimate | Spearman rho [95% CI] | Kendall tau [95% CI] | exact p (rho) "
        "| rho, 1-SEM ties | tau, 1-SEM ties | exact p, ties |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, e in enumerate(est):
        lines.append(
            f"| {e} | {summary.spearman.values[k]:.3f} [{summary.spearman_ci_low.values[k]:.2f}, "
            f"{summary.spearman_ci_high.values[k]:.2f}] | {summary.kendall.values[k]:.3f} "
            f"[{summary.kendall_ci_low.values[k]:.2f}, {summary.kendall_ci_high.values[k]:.2f}] "
            f"| {summary.p_value.values[k]:.3f} | {summary.spearman_tied.values[k]:.3f} "
            f"| {summary.kendall_tied.values[k]:.3f} | {summary.p_value_tied.values[k]:.3f} |"
        )
    paper = ic.rank_correlation(
        [PAPER_TABLE1[f][1][0] for f in PAPER_TABLE1],
        [PAPER_TABLE1[f][0][0] for f in PAPER_TABLE1],
        n_bootstrap=0,
    )
    lines.append(
        f"| paper (plug-in) | {paper.spearman:.3f} | {paper.kendall:.3f} | {paper.p_value:.3f} "
        "| - | - | - |"
    )
    lines += ["", reading(summary, paper.spearman)]
    return "\n".join(lines) + "\n"


def _tied_label(tied_ranks, i) -> str:
    """'3', or '5-6 (tie)' for a frame that shares its rank with others."""
    same = np.flatnonzero(tied_ranks == tied_ranks[i])
    if len(same) == 1:
        return f"{tied_ranks[i]:.0f}"
    low = tied_ranks[i] - (len(same) - 1) / 2
    return f"{low:.0f}-{low + len(same) - 1:.0f} (tie)"


def _direction(rho: float) -> str:
    """How a rank correlation reads in words; whether it is more than chance is said apart."""
    if not np.isfinite(rho) or rho == 0:
        return "is uncorrelated with"
    strength = "strongly" if abs(rho) >= 0.7 else "weakly" if abs(rho) < 0.3 else "moderately"
    return f"is {strength} {'positively' if rho > 0 else 'negatively'} correlated with"


def reading(summary: xr.Dataset, paper_spearman: float) -> str:
    """What the table says, in words generated from its numbers (never typed by hand)."""
    est = [str(e) for e in summary.estimate.values]
    rho, p = summary["spearman"].values, summary["p_value"].values
    n = summary.sizes["frame"]
    text = [
        f"**Reading.** With the paper's estimate ({est[0]}), M's ranking of the frames "
        + _direction(rho[0])
        + f" R_global's (Spearman rho = {rho[0]:.2f}, exact p = {p[0]:.2f}; "
        f"paper: {paper_spearman:.2f})"
    ]
    if len(est) > 1 and np.isfinite(rho).any():
        best = int(np.nanargmax(rho))
        text.append(f"the estimate with the highest rho is {est[best]} (rho = {rho[best]:.2f}, "
                    f"p = {p[best]:.2f})")  # fmt: skip
    n_sig = int(np.sum(p < 0.05))
    text.append(
        f"{n_sig} of {len(est)} estimates reach p < 0.05 over these {n} frames"
        + ("" if n_sig else ", so none shows an agreement the runs can tell from chance")
    )
    groups = {}
    for f, r in zip(summary.frame.values, summary["r_global_tied_rank"].values, strict=True):
        groups.setdefault(r, []).append(str(f))
    ties = [" and ".join(g) for g in groups.values() if len(g) > 1]
    sentence = "; ".join(text) + "."
    if ties:
        sentence += f" R_global does not separate {'; '.join(ties)} (within one SEM: tied ranks)."
    zero = [str(sc) for sc in summary.scenario.values
            if np.all(summary["r_scenario"].sel(scenario=sc).values == 0)]  # fmt: skip
    if zero:
        sentence += (
            f" Every frame scores 0 in the {', '.join(zero)} scenario"
            f"{'s' if len(zero) > 1 else ''}: it adds nothing to R_global and cannot rank them."
        )
    return sentence


def learning_figure(learn):
    """Fig. 3: learning curves of every frame, one panel per scenario x representation."""
    import matplotlib.pyplot as plt

    from infocontrol.plotting import plot_learning_curves

    scen, reps = list(learn.scenario.values), list(learn.representation.values)
    fig, axes = plt.subplots(
        len(reps), len(scen), figsize=(4.2 * len(scen), 3.2 * len(reps) + 0.9), squeeze=False,
        sharey=True, layout="constrained",
    )  # fmt: skip
    for i, rep in enumerate(reps):
        for j, sc in enumerate(scen):
            ax = plot_learning_curves(learn.sel(scenario=sc, representation=rep), by="frame",
                                      ax=axes[i, j])  # fmt: skip
            ax.get_legend().remove()  # one legend for all panels, outside them
            ax.set_title(f"{sc}, {rep.upper()}")
            ax.set_ylabel("<R>: mean greedy return" if j == 0 else "")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize="small")
    return fig


def control_figure(summary):
    """M of each estimate against R_global, with the rank correlations in the titles."""
    import matplotlib.pyplot as plt

    from infocontrol.plotting import plot_control_vs_learning

    est = list(summary.estimate.values)
    ncols = min(3, len(est))
    nrows = -(-len(est) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.8 * nrows), squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax in axes.flat[len(est) :]:
        ax.set_visible(False)
    for k, e in enumerate(est):
        s = summary.sel(estimate=e)
        ax = plot_control_vs_learning(
            np.c_[s.mutual_information, s.mutual_information_sem],
            np.c_[s.r_global, s.r_global_sem],
            labels=[str(f) for f in s.frame.values],
            ax=axes.flat[k],
        )
        ax.set_title(f"{e}: rho = {float(s.spearman):.2f}, tau = {float(s.kendall):.2f}")
        ax.set_ylabel("R_global")
    fig.get_layout_engine().set(h_pad=0.1)  # clear air between a title and the row above
    return fig


def write_figures(out: Path, mi, learn, summary, *, domain_figures: bool = True) -> list:
    """Fig. 3 (learning curves per scenario x representation), M against R_global, and (with
    ``domain_figures``) the world and the frames (Figs. 1 and 2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "learning_curves.png", out / "mi_vs_rglobal.png"]
    for path, fig in zip(paths, (learning_figure(learn), control_figure(summary)), strict=True):
        fig.savefig(path, dpi=110)
        plt.close(fig)

    if not domain_figures:
        return paths
    # The world (Fig. 1) and the six frames (Fig. 2), drawn by the domain's own script.
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import draw_domain

    paths += [out / "world.png", out / "frames.png"]
    draw_domain.figure_world(paths[-2])
    draw_domain.figure_frames(paths[-1])
    return paths


# --------------------------------------------------------------------------------------------
# Running the grid
# --------------------------------------------------------------------------------------------
def _executor(cfg: Config, stack):
    """The executor for the grid, entered into ``stack`` (closed on exit)."""
    if cfg.dask or cfg.dask_local:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # the optional extra
            raise SystemExit(
                "--dask needs the optional extra: pip install -e '.[distributed]'"
            ) from exc
        if cfg.dask:
            client = stack.enter_context(Client(cfg.dask))
        else:
            cluster = stack.enter_context(
                LocalCluster(n_workers=cfg.dask_local, threads_per_worker=1, processes=True)
            )
            client = stack.enter_context(Client(cluster))
        return client.get_executor()
    if cfg.jobs == 1:
        return "serial"
    return None  # run_units' default: a local process pool over all cores (or cfg.jobs)


def _executor_name(cfg: Config) -> str:
    if cfg.dask:
        return f"dask {cfg.dask}"
    if cfg.dask_local:
        return f"dask-local {cfg.dask_local}"
    return "serial" if cfg.jobs == 1 else f"process pool ({cfg.jobs or 'all'} cores)"


def _work(cfg: Config, unit: dict, ds: xr.Dataset) -> tuple[float, float]:
    """(environment steps, compute seconds) of one finished unit."""
    if unit["kind"] == "learn":
        steps = cfg.learn_steps + float(ds["mean_episode_length"].sum()) * cfg.eval_episodes
    else:
        steps = cfg.mi_transitions * ds.sizes["frame"]
    return steps, float(ds["seconds"].sum())


def run(cfg: Config, *, command: str = "") -> dict:
    """Run (or resume) the whole grid and write every output into ``cfg.out``.

    Returns a dict with the datasets ``mi``, ``learning``, ``summary``, the markdown ``table``,
    the number of ``units``, and what this invocation did: units ``reused`` from the store and
    ``computed``, their ``env_steps`` and ``compute_seconds``, and its ``wall_time``.
    """
    from contextlib import ExitStack

    from infocontrol._longrun import RunLog
    from infocontrol._parallel import RunReport, run_units
    from infocontrol.results import UnitStore

    module = sys.modules[run_unit.__module__]
    if module.__name__ != "__main__":
        # Imported from a path (tests, paper/ scripts): workers cannot import this file, so its
        # functions travel by value, as they do when it runs as a script.
        cloudpickle.register_pickle_by_value(module)
    out = Path(cfg.out)
    store = UnitStore(out / "units")
    store.check_writable("out")
    store.clean_temporary()
    units = build_units(cfg)
    selected = [u for u in units if not cfg.only or (u["kind"] == "learn") == (cfg.only == "learn")]

    def n_verified():  # units that load and verify: a damaged file is not "stored"
        return sum(store.check(u) == "ok" for u in units)

    n_done = n_verified()
    if cfg.progress:
        print(
            f"{len(units)} units ({n_done} already in {store.directory}), "
            f"seed {cfg.seed}, scale {cfg.scale}",
            file=sys.stderr,
        )
    report = RunReport()
    # One line in runs.jsonl however this ends (finished, Ctrl-C, SIGTERM, an error): a grid
    # run in resumed parts is timed by the sum of its invocations. Only SIGKILL goes unrecorded.
    log = RunLog(
        out / "runs.jsonl",
        scale=cfg.scale,
        seed=cfg.seed,
        only=cfg.only,
        executor=_executor_name(cfg),
        units=len(units),
        units_stored_before=n_done,
        units_stored_after=n_verified,
        units_computed=lambda: report.computed,
        units_quarantined=lambda: len(report.quarantined),
    )
    t0 = time.perf_counter()
    with log, ExitStack() as stack:
        results = run_units(
            run_unit,
            selected,
            store=store,
            executor=_executor(cfg, stack),
            n_jobs=cfg.jobs or None,
            progress=cfg.progress,
            desc="units",
            report=report,
        )
    wall = time.perf_counter() - t0
    steps, compute = (
        np.sum([_work(cfg, selected[i], results[i]) for i in report.computed_indices], axis=0)
        if report.computed
        else (0.0, 0.0)
    )
    done = dict(
        units=len(units),
        reused=report.reused,
        computed=report.computed,
        wall_time=wall,
        env_steps=float(steps),
        compute_seconds=float(compute),
    )
    if len(selected) < len(units):
        missing = len(units) - n_verified()
        if missing:
            return dict(partial=True, missing=missing, **done)
        results = [store.load(u) for u in units]
    mi, learn = assemble(cfg, units, results)
    summary = summarize(cfg, mi, learn)
    mi.to_netcdf(out / "mutual_information.nc")
    learn.to_netcdf(out / "learning_curves.nc")
    summary.to_netcdf(out / "table1.nc")
    table = table1_markdown(summary, command=command)
    (out / "table1.md").write_text(table)
    write_figures(out, mi, learn, summary)
    return dict(partial=False, mi=mi, learning=learn, summary=summary, table=table, **done)


def _field_docs() -> dict:
    """The docstring under each field of Config (read from the source, as Sphinx does)."""
    import ast
    import inspect

    body = ast.parse(inspect.getsource(Config)).body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(nxt, ast.Expr)
            and isinstance(getattr(nxt, "value", None), ast.Constant)
        ):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


# Options with a fixed set of values: argparse lists them in --help and rejects others.
CHOICES = {
    "frames": tuple(FRAMES),
    "world": tuple(WORLDS),
    "scenarios": SCENARIOS,
    "representations": REPRESENTATION_IDS,
    "mi_scenario": SCENARIOS,
    "tessellation": ("per_run", "shared"),
    "only": ("", "mi", "learn"),
}


def _out_directory(text: str) -> str:
    """--out: a directory that is writable or can be created there (checked now, nothing is
    made: a bad --out is a usage error before any work)."""
    from infocontrol.results import unwritable_reason

    reason = unwritable_reason(text)
    if reason:
        raise argparse.ArgumentTypeError(f"{text} {reason}")
    return text


def parse_args(argv=None) -> Config:
    """Command line -> Config: ``--scale`` picks the preset, every field can be overridden.

    Every bad value (an unknown frame, ``--jobs -3``, an ``--out`` that names a file) is a
    usage error (exit 2, one line) before anything runs or any file is made.
    """
    doc = _field_docs()
    parser = argparse.ArgumentParser(prog=Path(__file__).name, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scale", choices=tuple(PRESETS), default="quick", help="preset of every default below"
    )
    defaults = Config()
    for f in dataclasses.fields(Config):
        if f.name == "scale":
            continue
        value = getattr(defaults, f.name)
        flag = "--" + f.name.replace("_", "-")
        help_ = f"{doc.get(f.name, '')} (quick: {value!r})"
        kw = dict(default=None, help=help_, choices=CHOICES.get(f.name))
        if isinstance(value, bool):
            kw.pop("choices")
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        elif isinstance(value, tuple):
            kind = type(value[0]) if value else str
            parser.add_argument(flag, nargs="+", type=kind, metavar=f.name.upper(), **kw)
        elif f.name == "out":
            parser.add_argument(flag, type=_out_directory, **kw)
        else:
            parser.add_argument(flag, type=type(value), **kw)
    args = vars(parser.parse_args(argv))
    scale = args.pop("scale")
    overrides = {
        k: tuple(v) if isinstance(v, list) else v for k, v in args.items() if v is not None
    }
    try:
        cfg = make_config(scale, **overrides)
    except (TypeError, ValueError) as exc:  # e.g. --jobs -3, --frames world world
        parser.error(str(exc))
    if "out" not in overrides:  # the preset's --out
        try:
            _out_directory(cfg.out)
        except argparse.ArgumentTypeError as exc:
            parser.error(f"argument --out: {exc}")
    return cfg


def main(argv=None) -> int:
    from infocontrol.results import StoreWriteError

    cfg = parse_args(argv)
    command = "python examples/reproduce_table1.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    try:
        res = run(cfg, command=command.strip())
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM (Terminated): recorded in runs.jsonl
        how = "terminated (SIGTERM)" if "SIGTERM" in str(exc) else "interrupted"
        print(f"{how}; finished units are kept in {cfg.out}/units: run the same command to "
              "resume.", file=sys.stderr)  # fmt: skip
        return 143 if "SIGTERM" in str(exc) else 130
    except StoreWriteError as exc:  # a save failed mid-run: the message says where the unit is
        print(f"{Path(__file__).name}: error: {exc}", file=sys.stderr)
        return 1
    # What this invocation did, not what the stored units once took.
    did = f"{res['computed']} computed in this run, {res['reused']} reused from {cfg.out}/units"
    if res["computed"]:
        rate = res["env_steps"] / res["compute_seconds"] if res["compute_seconds"] else 0.0
        did += (
            f"; this run: {res['env_steps']:.3g} environment steps, "
            f"{rate:,.0f} steps per core-second"
        )
    if res["partial"]:
        print(
            f"{res['units'] - res['missing']} of {res['units']} units done ({did}; "
            f"{res['wall_time']:.0f} s); run again without --only to finish and write the table."
        )
        return 0
    print(res["table"])
    print(f"{res['units']} units ({did}) in {res['wall_time']:.1f} s wall. Outputs in {cfg.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
