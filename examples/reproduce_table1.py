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

This script is the study's configuration; the rest lives in libraries. The units of work (one MI
run of one frame, one learning run of one frame x scenario x representation) are
``domains.mediated.units``; ``infocontrol.study`` seeds them from one ``SeedSequence``, runs them
through any ``concurrent.futures.Executor`` (local processes, or a Dask cluster) and stores each
in ``--out`` as soon as it finishes, keyed by its configuration: the same command after an
interruption resumes, and each invocation appends its wall time and what it found and left to
``--out``/runs.jsonl. ``domains.mediated.table1`` writes the table and the figures.

    python examples/reproduce_table1.py                       # quick scale, minutes
    python examples/reproduce_table1.py --scale paper --jobs 2 --out results/paper
    python examples/reproduce_table1.py --scale paper --dask tcp://scheduler:8786
    python examples/reproduce_table1.py --scale smoke --dask-local 2
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if (ROOT / "infocontrol").is_dir() and str(ROOT) not in sys.path:  # a checkout, not installed
    sys.path.insert(0, str(ROOT))
HERE = Path(__file__).resolve().parent  # draw_domain.py, which draws Figs. 1-2, lives beside us

import infocontrol as ic  # noqa: E402
from domains.mediated import FRAMES, SCENARIOS, WORLDS, table1  # noqa: E402
from domains.mediated.units import REPRESENTATION_IDS, parse_estimate, run_unit  # noqa: E402
from infocontrol import study  # noqa: E402
from infocontrol._validation import check_float, check_int  # noqa: E402
from infocontrol.results import atomic_write  # noqa: E402

# --------------------------------------------------------------------------------------------
# Configuration: every field is a command-line option; --scale picks a preset of them all.
# --------------------------------------------------------------------------------------------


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
    Grassberger (+ extrapolation) is the user guide's advice at ~20 samples per state; the shuffle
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

# Options with a fixed set of values: argparse lists them in --help and rejects others.
CHOICES = {
    "frames": tuple(FRAMES),
    "world": tuple(WORLDS),
    "scenarios": SCENARIOS,
    "representations": REPRESENTATION_IDS,
    "mi_scenario": SCENARIOS,
    "tessellation": ("per_run", "shared"),
    "traces": ("capped", "replacing", "accumulating"),  # QLambda's
    "only": ("", "mi", "learn"),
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
    owner = "reproduce_table1"
    # Counts: 0 only where it means something ('jobs' 0 = all cores, 'dask_local' 0 = off).
    for name in ("seed", "jobs", "dask_local"):
        check_int(getattr(cfg, name), name, low=0, owner=owner)
    counts = ("max_steps", "mi_runs", "mi_transitions", "mi_cells", "learn_runs", "learn_steps")
    for name in (*counts, "n_checkpoints", "eval_episodes", "rbf_centers", "fsr_bins"):
        check_int(getattr(cfg, name), name, low=1, owner=owner)
    for name in ("action_noise", "lam", "gamma", "epsilon"):
        check_float(getattr(cfg, name), name, low=0, high=1, owner=owner)
    for name in ("a0", "boyan_n0"):
        check_float(getattr(cfg, name), name, low=0, low_open=True, owner=owner)
    res = cfg.rbf_resolution
    if len(res) != 2 or not all(map(math.isfinite, res)) or not 0 < res[0] <= res[1]:
        raise ValueError(
            "The 'rbf_resolution' option takes two finite numbers 0 < r_min <= r_max. "
            f"Got {res!r} instead."
        )
    for name, allowed in CHOICES.items():
        value = getattr(cfg, name)
        if isinstance(value, tuple):  # a subset: at least one value, each once
            if not value or len(set(value)) != len(value) or set(value) - set(allowed):
                raise ValueError(
                    f"The '{name}' option takes distinct values among {tuple(allowed)}. "
                    f"Got {value!r} instead."
                )
        elif value not in allowed:
            raise ValueError(
                f"The '{name}' option must be one of {tuple(allowed)}. Got {value!r} instead."
            )
    if cfg.step_size not in ("boyan", "dabney"):
        try:
            size = float(cfg.step_size)
        except ValueError:
            size = math.nan
        if not (math.isfinite(size) and size > 0):  # QLambda takes a constant in (0, inf)
            raise ValueError(
                "The 'step_size' option must be 'boyan', 'dabney' or a number in the range "
                f"(0, inf). Got {cfg.step_size!r} instead."
            )
    # The relations between options, which no single value shows (each fails inside a unit).
    # k-means puts each cell on a distinct point: one walk's, or the pooled walks of all frames.
    points = cfg.mi_transitions * (len(cfg.frames) if cfg.tessellation == "shared" else 1)
    if cfg.mi_cells > points:
        raise ValueError(
            f"The 'mi_cells' option must be at most the {points} points the cells are fitted "
            f"to ('mi_transitions' {cfg.mi_transitions}"
            + (f" x {len(cfg.frames)} frames" if cfg.tessellation == "shared" else "")
            + f"). Got {cfg.mi_cells} instead."
        )
    if cfg.n_checkpoints > cfg.learn_steps:  # a checkpoint every learn_steps / n_checkpoints
        raise ValueError(
            f"The 'n_checkpoints' option must be at most 'learn_steps' ({cfg.learn_steps}). "
            f"Got {cfg.n_checkpoints} instead."
        )
    if cfg.dask and cfg.dask_local:
        raise ValueError(
            "The 'dask' and 'dask_local' options are alternatives (a running scheduler, or a "
            f"cluster started here). Got dask={cfg.dask!r} and dask_local={cfg.dask_local}."
        )
    if cfg.jobs and (cfg.dask or cfg.dask_local):
        raise ValueError(
            "The 'jobs' option sizes the local process pool, which 'dask'/'dask_local' replace "
            f"(the cluster's workers run the units). Got jobs={cfg.jobs} with "
            f"{study.executor_name(dask=cfg.dask, dask_local=cfg.dask_local)}."
        )
    if not cfg.estimates or len(set(cfg.estimates)) != len(cfg.estimates):
        raise ValueError(  # each estimate is a coordinate of the MI dataset: once each
            f"The 'estimates' option takes one or more distinct values. Got {cfg.estimates!r} "
            "instead."
        )
    for name in cfg.estimates:
        est, corr = parse_estimate(name)
        if name != "knn" and (
            est not in ic.ENTROPY_ESTIMATORS or (corr and corr not in ic.MI_CORRECTIONS)
        ):
            raise ValueError(
                f"The 'estimates' option takes 'estimator[+correction]' with an estimator in "
                f"{ic.ENTROPY_ESTIMATORS} and a correction in {ic.MI_CORRECTIONS}. "
                f"Got {name!r} instead."
            )
        if corr == "panzeri_treves" and est != "plugin":  # as ic.control_information requires
            raise ValueError(
                "The 'estimates' option takes the 'panzeri_treves' correction with the "
                f"'plugin' estimator only (it corrects the plug-in bias). Got {name!r} instead."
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


def results_config(results) -> Config:
    """The config of a results directory named ``<scale>`` (world v1) or ``<scale>-<world>``
    (``paper-v2``: world v2 at the paper scale); an unknown scale is the paper's."""
    scale, _, world = Path(results).name.partition("-")
    return make_config(
        scale if scale in PRESETS else "paper", out=str(results), world=world or "v1"
    )


# --------------------------------------------------------------------------------------------
# Units: one configuration per unit, holding exactly what determines its result, so that a
# stored unit is reused after a restart only if nothing it depends on changed.
# --------------------------------------------------------------------------------------------
# Part of every unit's key. Bump it whenever a change to the library (domain, learner,
# estimators) changes results, so that stored units computed by older code are never reused. A
# change to the unit functions themselves (domains/mediated/units.py) needs no bump: run_study
# records their code digest with every unit (infocontrol.study.code_digest) and recomputes.
RESULTS_VERSION = 1

MI_KEYS = ("seed", "action_noise", "max_steps", "mi_transitions", "mi_cells", "mi_scenario",
           "tessellation", "estimates")  # fmt: skip
LEARN_KEYS = ("seed", "action_noise", "max_steps", "learn_steps", "n_checkpoints",
              "eval_episodes", "lam", "gamma", "epsilon", "step_size", "a0", "boyan_n0",
              "traces", "rbf_centers", "rbf_resolution", "fsr_bins")  # fmt: skip


def build_units(cfg: Config) -> list[dict]:
    """The grid of ``domains.mediated.units.run_unit``: MI units first, then learning units."""
    sci = science(cfg)
    fixed = {
        "results_version": RESULTS_VERSION,
        **({"world": sci["world"]} if "world" in sci else {}),
    }
    mi_fixed = {**fixed, **{k: sci[k] for k in MI_KEYS}}
    if cfg.tessellation == "shared":  # one unit per run: every frame on one tessellation
        mi = study.grid("mi_shared", {"run": range(cfg.mi_runs)}, frames=sci["frames"], **mi_fixed)
    else:
        mi = study.grid("mi", {"run": range(cfg.mi_runs), "frame": cfg.frames}, **mi_fixed)
    axes = {"run": range(cfg.learn_runs), "frame": cfg.frames, "scenario": cfg.scenarios,
            "representation": cfg.representations}  # fmt: skip
    return mi + study.grid("learn", axes, **fixed, **{k: sci[k] for k in LEARN_KEYS})


def warm_up(cfg: Config) -> None:
    """Run one tiny unit of each kind the grid computes, storing nothing: numba compiles every
    kernel the units call (or loads it from its disk cache) before the progress bar starts."""
    tiny = dataclasses.replace(
        cfg, frames=cfg.frames[:1], scenarios=cfg.scenarios[:1], mi_runs=1, learn_runs=1,
        mi_transitions=200, mi_cells=min(cfg.mi_cells, 10), learn_steps=50, n_checkpoints=1,
        eval_episodes=1, rbf_centers=min(cfg.rbf_centers, 5),
    )  # fmt: skip
    with warnings.catch_warnings():  # about the tiny samples, whose numbers are discarded
        warnings.simplefilter("ignore")
        for unit in build_units(tiny):  # one MI unit, one learning unit per representation
            if not cfg.only or (unit["kind"] == "learn") == (cfg.only == "learn"):
                run_unit(unit)


def assemble(cfg: Config, units: list[dict], results: list):
    """Finished units -> the MI and the learning dataset of the whole grid."""
    attrs = {
        "config": json.dumps(science(cfg), sort_keys=True),
        "reference": "Fleer & Ritter, ICANN 2017, doi:10.1007/978-3-319-68600-4_9",
        "infocontrol_version": ic.__version__,
    }
    learning = [u["kind"] == "learn" for u in units]
    mi = [ds for ds, k in zip(results, learning, strict=True) if not k]
    learn = [ds for ds, k in zip(results, learning, strict=True) if k]
    order = {"frame": cfg.frames, "scenario": cfg.scenarios, "representation": cfg.representations}
    return (
        study.combine(mi, order={"frame": cfg.frames, "estimate": cfg.estimates}, attrs=attrs),
        study.combine(learn, order=order, attrs=attrs),
    )


# --------------------------------------------------------------------------------------------
# Running the grid, writing the table
# --------------------------------------------------------------------------------------------
def _work(cfg: Config, unit: dict, ds) -> tuple[float, float]:
    """(environment steps, compute seconds) of one finished unit."""
    if unit["kind"] == "learn":
        steps = cfg.learn_steps + float(ds["mean_episode_length"].sum()) * cfg.eval_episodes
    else:
        steps = cfg.mi_transitions * ds.sizes["frame"]
    return steps, float(ds["seconds"].sum())


def _require_draw_domain() -> None:
    """Stop at once (SystemExit with what is missing) unless draw_domain.py can be imported."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    if importlib.util.find_spec("draw_domain") is None:
        raise SystemExit(
            f"{Path(__file__).name} needs draw_domain.py beside it (examples/draw_domain.py of "
            f"the source checkout: it draws the figures world.png and frames.png); it is not in "
            f"{HERE}. Copy it there, or run the script from the checkout's examples/."
        )


def run(cfg: Config, *, command: str = "") -> dict:
    """Run (or resume) the whole grid and write every output into ``cfg.out``.

    Returns a dict with the datasets ``mi``, ``learning``, ``summary``, the markdown ``table``,
    the number of ``units``, and what this invocation did: units ``reused`` from the store and
    ``computed``, their ``env_steps`` and ``compute_seconds``, and its ``wall_time``. With
    ``cfg.only`` and units still missing, ``partial`` is true and no table is written.
    """
    _require_draw_domain()  # before any unit: the figures are the last thing written
    how = dict(jobs=cfg.jobs, dask=cfg.dask, dask_local=cfg.dask_local)

    def executor(stack):  # opened inside run_study: a cluster's start is timed and logged
        try:
            return study.make_executor(stack, **how)
        except ImportError as exc:  # --dask without the optional extra: say how to install it
            raise SystemExit(str(exc)) from exc

    units = build_units(cfg)

    def write_outputs(res) -> dict:
        # Inside the run's runs.jsonl record, one finishing run at a time (run_study's lock):
        # each file appears whole or not at all, and a failure is logged as one.
        mi, learn = assemble(cfg, units, res.results)
        summary = table1.summarize(mi, learn, seed=cfg.seed)
        table = table1.table1_markdown(summary, command=command)
        out = Path(cfg.out)
        for name, ds in (("mutual_information.nc", mi), ("learning_curves.nc", learn),
                         ("table1.nc", summary)):  # fmt: skip
            with atomic_write(out / name) as tmp:
                ds.to_netcdf(tmp)
        with atomic_write(out / "table1.md") as tmp:
            tmp.write_text(table)
        table1.write_figures(out, learn, summary)
        # The world (Fig. 1) and the six frames (Fig. 2), drawn by the domain's own script.
        import draw_domain

        for name, draw in (("world.png", draw_domain.figure_world),
                           ("frames.png", draw_domain.figure_frames)):  # fmt: skip
            with atomic_write(out / name) as tmp:
                draw(tmp)
        return dict(mi=mi, learning=learn, summary=summary, table=table)

    res = study.run_study(
        run_unit,
        units,
        cfg.out,
        finish=write_outputs,
        select=lambda u: not cfg.only or (u["kind"] == "learn") == (cfg.only == "learn"),
        executor=executor,
        n_jobs=cfg.jobs or None,
        progress=cfg.progress,
        # One line in runs.jsonl however this ends (finished, Ctrl-C, SIGTERM, an error): a grid
        # run in resumed parts is timed by the sum of its invocations.
        log=dict(
            scale=cfg.scale, seed=cfg.seed, only=cfg.only, executor=study.executor_name(**how)
        ),
        note=f"seed {cfg.seed}, scale {cfg.scale}",
        warm_up=lambda: warm_up(cfg),
    )
    work = [_work(cfg, units[i], res.results[i]) for i in res.computed_indices]
    steps, compute = np.sum(work, axis=0) if work else (0.0, 0.0)
    done = dict(units=len(units), reused=res.reused, computed=res.computed,
                wall_time=res.wall_time, env_steps=float(steps),
                compute_seconds=float(compute))  # fmt: skip
    if not res.complete:
        return dict(partial=True, missing=res.missing, **done)
    return dict(partial=False, **res.outputs, **done)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------
def parse_args(argv=None) -> Config:
    """Command line -> Config: ``--scale`` picks the preset, every field can be overridden.

    Every bad value (an unknown frame, ``--jobs -3``, an ``--out`` that names a file, also the
    preset's) is a usage error (exit 2, one line) before anything runs or any file is made.
    """
    parser = study.config_parser(Config, scales=tuple(PRESETS), default_scale="quick",
                                 default_label="quick", prog=Path(__file__).name,
                                 description=__doc__.split("\n\n")[0], choices=CHOICES,
                                 types={"out": study.writable_directory})  # fmt: skip
    return parser.parse_config(make_config, argv)


def main(argv=None) -> int:
    """Run the command line; return the exit code.

    0: done (or, with ``--only``, that part done); 1: a unit or an output could not be written
    (the message names the cause and where a computed unit is kept); 2: a usage error; 130:
    interrupted (SIGINT); 143: terminated (SIGTERM, 128 + 15). SIGTERM is handled from the
    first line to the last, as Ctrl-C is: while stored units are verified on resume, while a
    Dask cluster starts, while units run and while the outputs are written, it ends in a
    ``runs.jsonl`` line saying ``terminated (SIGTERM)``.
    """
    from infocontrol._longrun import raise_on_sigterm

    try:
        with raise_on_sigterm():
            return _main(argv)
    except KeyboardInterrupt as exc:  # before or after the run (parsing, printing the table)
        sigterm = "SIGTERM" in str(exc)
        print("terminated (SIGTERM)" if sigterm else "interrupted", file=sys.stderr)
        return 143 if sigterm else 130


def _main(argv=None) -> int:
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
    code = main()
    if code in (130, 143):  # interrupted, all recorded: a hung pool teardown must not block exit
        from infocontrol._longrun import exit_within

        exit_within(30, code)
    raise SystemExit(code)
