"""Does control information predict learning? The pre-registered validation study (issue 14).

For every action set of four domains (the mediated-interaction world's frames, Mountain Car's
and Acrobot's force/torque tables, a gridworld's move sets; 49 in all), fixed in advance in
``paper/study/protocol.json`` (the pre-registration ``paper/study/preregistration.md``):

1. **Predictors.** Uniformly random walks give (s, a, s') tuples; from each walk: M by the kNN
   estimator (no cells), M on Voronoi cells by the Grassberger, plug-in and shuffle-corrected
   plug-in estimators, one-step empowerment on the same cells, and two naive baselines (log of
   the number of distinct actions, the mean standardised displacement).
2. **Learning.** epsilon-greedy Q(lambda) with the domain's fixed features and settings; the
   learning metric is the area under the greedy-evaluation curve.
3. **Analysis** (``paper/make_study.py``): per domain, Spearman and Kendall between each
   predictor and learning, bootstrap intervals over runs, permutation p-values; pooled over
   domains, the mean within-domain Spearman with a stratified permutation test.

Every unit (one walk, or one learning run) is seeded from ``SeedSequence(root_seed)`` along
(kind, domain, run), stored in ``--out``/units as soon as it finishes, and reused when the same
command runs again (resume after an interruption). Runs on the study engine
(:mod:`infocontrol.study`), locally or on Dask.

    python examples/validation_study.py --scale smoke                # seconds (the tests')
    python examples/validation_study.py --scale quick --jobs 2       # < 15 min
    python examples/validation_study.py --scale full --jobs 2 --out paper/results/study
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
if (ROOT / "infocontrol").is_dir() and str(ROOT) not in sys.path:  # a checkout, not installed
    sys.path.insert(0, str(ROOT))

import infocontrol as ic  # noqa: E402
from infocontrol import study  # noqa: E402
from infocontrol._validation import check_int  # noqa: E402
from infocontrol.learning import RBF, FixedSparse, QLambda, TileCoding, run_learning  # noqa: E402
from infocontrol.results import atomic_write  # noqa: E402

# The pre-registered protocol is part of the source checkout, not of the installed package.
PROTOCOL = ROOT / "paper" / "study" / "protocol.json"
# Bump when a change to the library changes results, so stored units of older code are not
# reused (a change to the unit functions below is seen by the code digest run_study records).
RESULTS_VERSION = 1
# The learner's fields that a scale changes (the rest are its hyper-parameters).
LEARN_SCALED = ("representation", "representations", "total_steps", "n_checkpoints",
                "eval_episodes")  # fmt: skip
MI, LEARN = 0, 1  # first element of every unit's spawn key (the analysis uses 2)
PREDICTORS = ("knn", "grassberger", "plugin", "plugin+shuffle", "empowerment",
              "log_actions", "displacement")  # fmt: skip


@dataclass(frozen=True)
class Scale:
    """How much of the protocol to run. ``full`` is the protocol itself."""

    mi_runs: int
    learn_runs: int
    walk_fraction: float  # of each domain's random-walk length (cells shrink with it)
    steps_fraction: float  # of each domain's learning steps
    eval_episodes: int | None  # None: the protocol's
    n_checkpoints: int | None
    action_sets: int | None  # the first k action sets of each domain; None: all


SCALES = {
    "smoke": Scale(2, 2, 0.01, 0.01, 2, 2, 3),
    "quick": Scale(2, 2, 0.1, 0.1, 5, 10, None),
    "full": Scale(10, 10, 1.0, 1.0, None, None, None),
}


@dataclass
class Settings:
    """Execution settings of one invocation (never part of a unit's key)."""

    out: str = ""
    """Directory of the finished units and the assembled netCDF files (default per scale:
    results/study-<scale>; the committed full run is paper/results/study)."""
    domains: tuple = ()
    """Run only these domains of the protocol (default: all)."""
    only: str = ""
    """Run only one kind of unit ('mi' or 'learn'); the assembly waits for both."""
    jobs: int = 0
    """Local worker processes (0: all cores; 1: in this process)."""
    dask: str = ""
    """Address of a Dask scheduler (tcp://host:8786) to run the units on."""
    dask_local: int = 0
    """Start a local Dask cluster with this many single-threaded workers."""
    progress: bool = True
    """Progress bar over the units."""
    protocol: str = ""
    """The study's protocol file (default: paper/study/protocol.json of the source checkout,
    which the installed package does not include)."""


def check_settings(settings: Settings) -> Settings:
    """``settings`` if they make sense together; ValueError naming the option otherwise."""
    for name in ("jobs", "dask_local"):  # 0: all cores / no local cluster
        check_int(getattr(settings, name), name, low=0, owner="validation_study")
    if len(set(settings.domains)) != len(settings.domains):
        raise ValueError(
            f"The 'domains' option takes distinct values. Got {settings.domains!r} instead."
        )
    if settings.dask and settings.dask_local:
        raise ValueError(
            "The 'dask' and 'dask_local' options are alternatives (a running scheduler, or a "
            f"cluster started here). Got dask={settings.dask!r} and "
            f"dask_local={settings.dask_local}."
        )
    if settings.jobs and (settings.dask or settings.dask_local):
        where = study.executor_name(dask=settings.dask, dask_local=settings.dask_local)
        raise ValueError(
            "The 'jobs' option sizes the local process pool, which 'dask'/'dask_local' replace "
            f"(the cluster's workers run the units). Got jobs={settings.jobs} with {where}."
        )
    return settings


# --------------------------------------------------------------------------------------------
# Units: each depends on its configuration alone.
# --------------------------------------------------------------------------------------------
def make_env(unit: dict):
    """The environment of one action set, from the protocol's description of the domain."""
    module, _, name = unit["env"].rpartition(".")
    factory = getattr(importlib.import_module(module), name)
    spec = unit["action_set_spec"]
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in unit["env_kwargs"].items()}
    if isinstance(spec, list):  # a frame: the salient points (origin, x[, y])
        from domains.mediated import FRAMES, Frame

        frame = FRAMES.get(unit["action_set"]) or Frame(*spec, name=unit["action_set"])
        return factory(**{unit["action_set_parameter"]: frame}, **kwargs)
    spec = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()}
    if unit["domain"] in ("mountain_car", "acrobot"):
        spec["name"] = unit["action_set"]
    return factory(**spec, **kwargs)


def distinct_actions(env) -> int:
    """Distinct base actions of the set: a repeated force or move adds no control."""
    for attribute in ("actions", "moves"):  # ParameterActionSet's values, GridWorldEnv's moves
        values = getattr(env, attribute, None)
        if values is not None:
            return len({tuple(np.ravel(v)) for v in values})
    return int(env.action_space.n)  # e.g. the mediated world: rest and 16 distinct pushes


def displacement(tr: ic.Transitions) -> float:
    """Mean standardised step length ||(s' - s) / sd(s)||, episode ends excluded."""
    keep = ~(tr.terminated | tr.truncated)
    sd = tr.observations.std(axis=0)
    cols = sd > 0  # a constant column moves nothing
    step = (tr.next_observations[keep][:, cols] - tr.observations[keep][:, cols]) / sd[cols]
    return float(np.linalg.norm(step, axis=1).mean())


def mi_unit(unit: dict) -> xr.Dataset:
    """Every predictor of one action set from one uniformly random walk."""
    t0 = time.perf_counter()
    walk_seed, cells_seed, est_seed, knn_seed = study.unit_seed(
        unit["seed"], MI, unit["domain_index"], unit["run"]
    ).spawn(4)
    env = make_env(unit)
    tr = ic.random_walk(env, unit["n_transitions"], rng=walk_seed, progress=False)
    categorical = unit["categorical"] or None
    values = {
        "knn": ic.knn_control_information(
            tr.observations, tr.actions, tr.next_observations, k=unit["k"],
            categorical=categorical, rng=knn_seed,
        ).expected,
        "log_actions": math.log(distinct_actions(env)),
        "displacement": displacement(tr),
    }  # fmt: skip
    # The cells cover every visited state, terminal ones too (a gridworld's goal is never a
    # source state, only a next state). With discrete states a walk may visit fewer states
    # than the protocol's cells ("one per state"): then each visited state gets its own cell.
    points = np.vstack([tr.observations, tr.next_observations[tr.terminated]])
    n_cells = min(unit["n_cells"], len(np.unique(points, axis=0)))
    disc = ic.VoronoiDiscretizer(n_cells, categorical=categorical, rng=cells_seed).fit(points)
    s, s_next = disc.predict(tr.observations), disc.predict(tr.next_observations)
    shape = dict(n_states=n_cells, n_actions=tr.n_actions)
    seeds = est_seed.spawn(4)
    for k, (name, estimator, correction) in enumerate(
        [("grassberger", "grassberger", None), ("plugin", "plugin", None),
         ("plugin+shuffle", "plugin", "shuffle")]
    ):  # fmt: skip
        ci = ic.control_information(
            s,
            tr.actions,
            s_next,
            estimator=estimator,
            correction=correction,
            rng=seeds[k],
            **shape,
        )
        values[name] = ci.expected
    values["empowerment"] = ic.empowerment(s, tr.actions, s_next, rng=seeds[3], **shape).expected
    exact = np.nan
    if hasattr(env, "exact_control_information"):  # the gridworld: M is known
        exact = env.exact_control_information()
    names = list(PREDICTORS)
    ds = xr.Dataset(
        {
            "predictor_value": (("predictor",), [values[p] for p in names], {"units": "nats"}),
            "exact_control_information": ((), exact, {"units": "nats"}),
            "mean_samples_per_state_action": ((), ci.mean_samples_per_state_action),
            "seconds": ((), time.perf_counter() - t0, {"units": "s"}),
        },
        coords={"predictor": names},
    )
    return ds.expand_dims(action_set=[unit["key"]], run=[unit["run"]])


def make_representation(spec: dict, env, categorical, rng):
    """The features of the protocol's learner, over the environment's observation box."""
    (kind, kw), = spec.items()  # fmt: skip
    low, high = env.observation_space.low, env.observation_space.high
    if kind == "rbf":
        return RBF(low, high, n_centers=kw["n_centers"], resolution=tuple(kw["resolution"]),
                   categorical=categorical, rng=rng)  # fmt: skip
    if kind == "fsr":
        return FixedSparse(low, high, bins=kw["bins"], categorical=categorical)
    if kind == "tile_coding":
        return TileCoding(low, high, **kw)
    raise ValueError(f"Unknown representation {kind!r} in the protocol.")


def learning_unit(unit: dict) -> xr.Dataset:
    """One learning run of one action set (one representation): the greedy-evaluation curve."""
    t0 = time.perf_counter()
    # The representation is not in the key: run r of both representations shares its numbers.
    rep_seed, agent_seed, env_seed = study.unit_seed(
        unit["seed"], LEARN, unit["domain_index"], unit["run"]
    ).spawn(3)
    learner = unit["learner"]
    env = make_env(unit)
    rep = make_representation(unit["representation"], env, unit["categorical"] or None, rep_seed)
    step_size = learner["step_size"]
    agent = QLambda(
        rep, env.action_space.n, lam=learner["lam"], gamma=learner["gamma"],
        epsilon=learner["epsilon"], step_size=step_size, traces=unit["traces"],
        watkins=unit["watkins"], rng=agent_seed,
        **({"a0": learner["a0"], "boyan_n0": learner["boyan_n0"]} if step_size == "boyan" else {}),
    )  # fmt: skip
    ds = run_learning(
        lambda: make_env(unit), agent, total_steps=unit["total_steps"],
        n_checkpoints=unit["n_checkpoints"], eval_episodes=unit["eval_episodes"],
        rng=env_seed, progress=False,
    )  # fmt: skip
    ds = ds[["mean_return", "mean_episode_length"]]
    ds["seconds"] = ((), time.perf_counter() - t0, {"units": "s"})
    ds.attrs = {}
    (rep_name,) = unit["representation"]
    return ds.expand_dims(action_set=[unit["key"]], representation=[rep_name], run=[unit["run"]])


def run_unit(unit: dict) -> xr.Dataset:
    return mi_unit(unit) if unit["kind"] == "mi" else learning_unit(unit)


# --------------------------------------------------------------------------------------------
# The grid, from the protocol and the scale
# --------------------------------------------------------------------------------------------
def load_protocol(path=PROTOCOL) -> dict:
    return json.loads(Path(path).read_text())


def build_units(protocol: dict, scale: Scale, domains=()) -> list[dict]:
    """MI units, then learning units, of every selected domain. A unit holds exactly what
    determines its result: it is reused after a restart only if none of it changed."""
    units = []
    for d_index, (domain, spec) in enumerate(protocol["domains"].items()):
        if domains and domain not in domains:
            continue
        names = list(spec["action_sets"])[: scale.action_sets]
        learner = spec["learner"]
        base = {
            "results_version": RESULTS_VERSION,
            "seed": protocol["root_seed"],
            "domain": domain,
            "domain_index": d_index,  # position in the protocol: fixed, whatever is selected
            "env": spec["env"],
            "env_kwargs": spec["env_kwargs"],
            "action_set_parameter": spec.get("action_set_parameter", ""),
            "categorical": spec["walk"]["categorical"],
        }
        n = max(100, round(spec["walk"]["n_transitions"] * scale.walk_fraction))
        samples_per_cell = spec["walk"]["n_transitions"] / spec["walk"]["n_cells"]
        mi_fields = {"n_transitions": n, "n_cells": max(2, round(n / samples_per_cell)),
                     "k": protocol["predictors"]["knn"]["k"]}  # fmt: skip
        reps = learner.get("representations") or learner["representation"]
        learn_fields = {
            "learner": {k: v for k, v in learner.items() if k not in LEARN_SCALED},
            "traces": protocol["learner_common"]["traces"],
            "watkins": protocol["learner_common"]["watkins"],
            "total_steps": max(100, round(learner["total_steps"] * scale.steps_fraction)),
            "n_checkpoints": scale.n_checkpoints or learner["n_checkpoints"],
            "eval_episodes": scale.eval_episodes or learner["eval_episodes"],
        }
        for name in names:
            item = {**base, "action_set": name, "key": f"{domain}/{name}",
                    "action_set_spec": spec["action_sets"][name]}  # fmt: skip
            units += study.grid("mi", {"run": range(scale.mi_runs)}, **item, **mi_fields)
            for rep_name, rep in reps.items():
                units += study.grid(
                    "learn", {"run": range(scale.learn_runs)}, **item, **learn_fields,
                    representation={rep_name: rep},
                )  # fmt: skip
    return sorted(units, key=lambda u: u["kind"] != "mi")  # MI first: quick to finish


def warm_up(protocol: dict, settings: Settings) -> None:
    """Run one tiny unit of each kind and domain the study computes, storing nothing: numba
    compiles every kernel the units call (or loads it from its disk cache) before the bar."""
    tiny = Scale(1, 1, 0.0, 0.0, 1, 1, 1)  # 100 learning steps
    with warnings.catch_warnings():  # about the tiny samples, whose numbers are discarded
        warnings.simplefilter("ignore")
        for unit in build_units(protocol, tiny, settings.domains):
            if not settings.only or unit["kind"] == settings.only:
                # enough samples of every action for the kNN estimate's k neighbours
                run_unit({**unit, "n_transitions": 2000} if unit["kind"] == "mi" else unit)


def assemble(protocol: dict, units: list[dict], results: list) -> tuple[xr.Dataset, xr.Dataset]:
    """Predictors over (action_set, run, predictor); learning over (action_set, representation,
    run, checkpoint); both with the action set's ``domain`` as a coordinate."""
    keys = list(dict.fromkeys(u["key"] for u in units))
    domain = [k.split("/")[0] for k in keys]
    attrs = {"protocol": json.dumps(protocol), "results_version": RESULTS_VERSION,
             "infocontrol_version": ic.__version__}  # fmt: skip
    parts = {kind: [r for u, r in zip(units, results, strict=True) if u["kind"] == kind]
             for kind in ("mi", "learn")}  # fmt: skip
    pred = study.combine(parts["mi"], order={"action_set": keys}, attrs=attrs)
    learn = study.combine(parts["learn"], order={"action_set": keys}, attrs=attrs)
    return (pred.assign_coords(domain=("action_set", domain)),
            learn.assign_coords(domain=("action_set", domain)))  # fmt: skip


def learning_metric(learn: xr.Dataset) -> xr.DataArray:
    """Area under the greedy-evaluation curve: the mean return summed over the checkpoints
    after step 0 (and over representations, where a domain has two), per action set and run."""
    after_start = learn["mean_return"].isel(checkpoint=slice(1, None))
    return after_start.sum(("checkpoint", "representation"), min_count=1)


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------
def run(scale_name: str, settings: Settings, *, protocol_path=PROTOCOL) -> dict:
    """Run (or resume) the study at ``scale_name``; write the assembled netCDF files."""
    if scale_name not in SCALES:
        raise ValueError(f"The 'scale' must be one of {tuple(SCALES)}. Got {scale_name!r} instead.")
    check_settings(settings)
    protocol = load_protocol(settings.protocol or protocol_path)
    out = Path(settings.out or f"results/study-{scale_name}")
    units = build_units(protocol, SCALES[scale_name], settings.domains)
    where = dict(jobs=settings.jobs or None, dask=settings.dask, dask_local=settings.dask_local)
    log = {"scale": scale_name, "only": settings.only, "executor": study.executor_name(**where)}

    def write_outputs(done) -> tuple:
        # Inside the run's runs.jsonl record, one finishing run at a time (run_study's lock);
        # each file appears whole or not at all.
        predictors, learning = assemble(protocol, units, done.results)
        if not settings.domains:  # the assembled files hold the whole study, never a part of it
            for name, ds in (("predictors.nc", predictors), ("learning.nc", learning)):
                with atomic_write(out / name) as tmp:
                    ds.to_netcdf(tmp)
        return predictors, learning

    # The executor is opened inside run_study: a Dask cluster's start is timed and recorded.
    done = study.run_study(
        run_unit, units, out, executor=partial(study.make_executor, **where),
        n_jobs=settings.jobs or None, finish=write_outputs,
        select=(lambda u: u["kind"] == settings.only) if settings.only else None,
        progress=settings.progress, log=log, warm_up=lambda: warm_up(protocol, settings),
    )  # fmt: skip
    summary = dict(units=len(units), computed=done.computed, reused=done.reused,
                   wall_time=done.wall_time, missing=done.missing, out=out)  # fmt: skip
    if not done.complete:
        return summary
    predictors, learning = done.outputs
    return {**summary, "predictors": predictors, "learning": learning}


def _protocol_or_reason(path: Path) -> tuple[dict | None, str]:
    try:
        return load_protocol(path), ""
    except FileNotFoundError:
        return None, (
            f"{path} not found: the study's protocol is in the source checkout "
            "(paper/study/protocol.json), not in the installed package; run this script from a "
            "checkout or pass --protocol PATH"
        )
    except (OSError, ValueError) as exc:  # unreadable, or not JSON
        return None, f"{path} cannot be read as the study's protocol ({exc})"


def parse_args(argv=None) -> tuple[str, Settings]:
    """Command line -> (scale, Settings); every bad value a usage error (exit 2) before work."""
    # The protocol names the domains (the choices of --domains): find it first.
    first = argparse.ArgumentParser(add_help=False)
    first.add_argument("--protocol", default="")
    path = Path(first.parse_known_args(argv)[0].protocol or PROTOCOL)
    protocol, reason = _protocol_or_reason(path)
    domains = tuple(protocol["domains"]) if protocol else None
    parser = study.config_parser(
        Settings, scales=tuple(SCALES), default_scale="quick", prog=Path(__file__).name,
        description=__doc__.split("\n\n")[0],
        choices={"only": ("", "mi", "learn"), "domains": domains},
        types={"out": study.writable_directory},  # a bad --out is a usage error, before any work
    )  # fmt: skip
    args = vars(parser.parse_args(argv))  # --help works without the protocol
    if protocol is None:
        parser.error(f"argument --protocol: {reason}")
    scale = args.pop("scale")
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in args.items() if v is not None}
    try:
        return scale, check_settings(Settings(**fields))
    except (TypeError, ValueError) as exc:
        parser.error(str(exc))


def main(argv=None) -> int:
    """Run the command line; return the exit code.

    0: done (or a part done); 1: a unit or an output could not be written (the message names
    the cause and where a computed unit is kept); 2: a usage error; 130: interrupted (SIGINT);
    143: terminated (SIGTERM, 128 + 15). SIGTERM is handled from the first line to the last,
    as Ctrl-C is: while stored units are verified on resume, while a Dask cluster starts, while
    units run and while the outputs are written, it ends in a ``runs.jsonl`` line saying
    ``terminated (SIGTERM)``.
    """
    from infocontrol._longrun import raise_on_sigterm

    try:
        with raise_on_sigterm():
            return _main(argv)
    except KeyboardInterrupt as exc:  # before or after the run (parsing, printing)
        sigterm = "SIGTERM" in str(exc)
        print("terminated (SIGTERM)" if sigterm else "interrupted", file=sys.stderr)
        return 143 if sigterm else 130


def _main(argv=None) -> int:
    from infocontrol.results import StoreWriteError

    scale, settings = parse_args(argv)
    try:
        res = run(scale, settings)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: recorded in runs.jsonl
        sigterm = "SIGTERM" in str(exc)
        print(f"{'terminated (SIGTERM)' if sigterm else 'interrupted'}; finished units are kept: "
              "run the same command to resume.", file=sys.stderr)  # fmt: skip
        return 143 if sigterm else 130
    except StoreWriteError as exc:  # a save or an output failed: the message names the cause
        print(f"{Path(__file__).name}: error: {exc}", file=sys.stderr)
        return 1
    did = f"{res['computed']} computed, {res['reused']} reused, {res['wall_time']:.0f} s wall"
    if res["missing"]:
        print(f"{res['units'] - res['missing']} of {res['units']} units done ({did}); "
              "run again to finish.")  # fmt: skip
        return 0
    files = "units/" if settings.domains else "predictors.nc, learning.nc"
    print(f"{res['units']} units ({did}). Outputs in {res['out']}/: {files}; "
          f"tables: python paper/make_study.py --results {res['out']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    code = main()
    if code in (130, 143):  # interrupted, all recorded: a hung pool teardown must not block exit
        from infocontrol._longrun import exit_within

        exit_within(30, code)
    raise SystemExit(code)
