"""What predicts learning? The pre-registered second study (issue 25): run its units.

For each of the 104 generated action sets of five domains in ``paper/study2/protocol.json``
(the pre-registration ``paper/study2/preregistration.md``; the sets are drawn by
``paper/study2/design.py``), three kinds of unit, each stored as soon as it finishes:

- ``mi``: the first study's predictors of one random walk (its unit function, unchanged:
  the paper's M by kNN and on Voronoi cells, empowerment, log of the action count,
  displacement), 3 runs per set;
- ``explore``: the predictors of issue 24 (its exploratory unit function, unchanged: M_1 and
  M_4 at resolution 0.1, the random policy's return and success rate, imitation fidelity and
  H(A*)), 3 runs per set;
- ``learn``: one learning run of one of the domain's two learners, 10 runs per set and learner.

    python paper/run_study2.py --scale smoke --out /tmp/s2          # seconds (the tests')
    python paper/run_study2.py --scale quick --out /tmp/s2q         # < 15 min on 2 cores
    python paper/run_study2.py --scale full --jobs 2                # paper/results/study2
    python paper/make_study2.py                                     # -> paper/STUDY2.md

Units are seeded from ``SeedSequence(2027)`` along (kind, domain, run) (learning: (kind,
domain, learner, run)), so run r of every action set of a domain shares its random numbers;
they run domain by domain, cheapest first (gridworld, Mountain Car, CartPole, Acrobot, the
mediated world), and are reused when the same command runs again (resume after an
interruption, or run ``--domains`` in parts).
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
for _p in (ROOT, ROOT / "examples", PAPER):  # a checkout: the library and the earlier scripts
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import _cli  # noqa: E402
import explore_predictors as ep  # noqa: E402
import validation_study as vs  # noqa: E402

import infocontrol as ic  # noqa: E402
from infocontrol import study  # noqa: E402
from infocontrol.learning import QLambda, run_learning  # noqa: E402

PROTOCOL = PAPER / "study2" / "protocol.json"
OUT = PAPER / "results" / "study2"
# Bump when a change to the library changes results, so stored units of older code are not used.
RESULTS_VERSION = 1
LEARN = 1  # spawn keys: mi 0 and explore 3 (their unit functions'), learn 1, analysis 4
ORDER = ("gridworld", "mountain_car", "cartpole", "acrobot", "mediated")


@dataclass(frozen=True)
class Scale:
    """How much of the protocol to run; ``full`` is the protocol itself."""

    predictor_runs: int
    learn_runs: int
    walk_fraction: float  # of the first study's walk (cells shrink with it)
    steps_fraction: float  # of each learner's steps
    eval_episodes: int | None  # None: the protocol's
    n_checkpoints: int | None
    reach: dict  # overrides of the protocol's reach_predictors
    action_sets: int | None = None  # the first k sets of each domain; None: all


_SMALL_REACH = {"n_starts": 4, "n_sequences": 8, "n_sequences_mediated": 4,
                "stochastic_repeats": 2, "n_transitions": 300, "n_transitions_mediated": 200,
                "scale_transitions": 300, "scale_transitions_mediated": 200, "n_episodes": 4,
                "n_states": 4}  # fmt: skip
SCALES = {
    "smoke": Scale(2, 2, 0.01, 0.01, 2, 2, _SMALL_REACH, action_sets=3),
    "quick": Scale(2, 2, 0.05, 0.05, 5, 5, {
        "n_starts": 8, "n_sequences": 16, "n_sequences_mediated": 8, "stochastic_repeats": 2,
        "n_transitions": 1000, "n_transitions_mediated": 300, "scale_transitions": 1000,
        "scale_transitions_mediated": 300, "n_episodes": 10, "n_states": 10}),
    "full": Scale(3, 10, 1.0, 1.0, None, None, {}),
}  # fmt: skip


# --------------------------------------------------------------------------------------------
# The learning unit (the predictor units are the earlier scripts' own functions)
# --------------------------------------------------------------------------------------------
def learn_unit(unit: dict) -> xr.Dataset:
    """One learning run of one action set with one of its domain's learners."""
    t0 = time.perf_counter()
    rep_seed, agent_seed, env_seed = study.unit_seed(
        unit["seed"], LEARN, unit["domain_index"], unit["learner_index"], unit["run"]
    ).spawn(3)
    learner = unit["learner"]
    env = vs.make_env(unit)
    ((kind, kw),) = learner["representation"].items()
    kw = dict(kw)
    bounds = kw.pop("bounds", None)
    box = env
    if bounds is not None:  # the representation's box, where the observation's is unbounded
        low, high = (np.asarray(b, dtype=float) for b in bounds)
        box = SimpleNamespace(observation_space=SimpleNamespace(low=low, high=high))
    rep = vs.make_representation({kind: kw}, box, unit["categorical"] or None, rep_seed)
    boyan = learner["step_size"] == "boyan"
    agent = QLambda(
        rep, env.action_space.n, lam=learner["lam"], gamma=learner["gamma"],
        epsilon=learner["epsilon"], step_size=learner["step_size"], traces=unit["traces"],
        watkins=unit["watkins"], rng=agent_seed,
        **({"a0": learner["a0"], "boyan_n0": learner["boyan_n0"]} if boyan else {}),
    )  # fmt: skip
    ds = run_learning(
        lambda: vs.make_env(unit), agent, total_steps=unit["total_steps"],
        n_checkpoints=unit["n_checkpoints"], eval_episodes=unit["eval_episodes"],
        rng=env_seed, progress=False,
    )  # fmt: skip
    ds = ds[["mean_return", "mean_episode_length"]]
    ds["seconds"] = ((), time.perf_counter() - t0, {"units": "s"})
    ds.attrs = {}
    # "A" and "B" in every domain (the protocol names each domain's two)
    return ds.expand_dims(action_set=[unit["key"]], learner=["AB"[unit["learner_index"]]],
                          run=[unit["run"]])  # fmt: skip


def run_unit(unit: dict) -> xr.Dataset:
    if unit["kind"] == "mi":
        return vs.mi_unit(unit)
    if unit["kind"] == "explore":
        return ep.explore_unit(unit)
    return learn_unit(unit)


# --------------------------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------------------------
def load_protocol(path=PROTOCOL) -> dict:
    return json.loads(Path(path).read_text())


def build_units(protocol: dict, scale: Scale, domains=()) -> list[dict]:
    """Every unit, domain by domain in ``ORDER``; in each, the predictor units, then learning
    run by run. A unit holds exactly what determines its result."""
    names = list(protocol["domains"])
    reach = {**protocol["reach_predictors"], **scale.reach}
    units = []
    for domain in ORDER:
        if domains and domain not in domains:
            continue
        spec = protocol["domains"][domain]
        mediated = domain == "mediated"
        base = {
            "results_version": RESULTS_VERSION,
            "seed": protocol["root_seed"],
            "domain": domain,
            "domain_index": names.index(domain),
            "env": spec["env"],
            "env_kwargs": spec["env_kwargs"],
            "action_set_parameter": spec.get("action_set_parameter", ""),
            "categorical": spec["walk"]["categorical"],
        }
        n = max(100, round(spec["walk"]["n_transitions"] * scale.walk_fraction))
        per_cell = spec["walk"]["n_transitions"] / spec["walk"]["n_cells"]
        mi = {"n_transitions": n, "n_cells": max(2, round(n / per_cell)),
              "k": protocol["mi_predictors"]["knn"]["k"]}  # fmt: skip
        explore = {
            "scale_set": spec["scale_set"][0], "scale_set_spec": spec["scale_set"][1],
            "scale_transitions": reach["scale_transitions_mediated" if mediated
                                       else "scale_transitions"],
            "horizons": reach["horizons"],
            "resolution": None if spec.get("discrete") else reach["resolution"],
            "n_starts": reach["n_starts"],
            "n_sequences": reach["n_sequences_mediated" if mediated else "n_sequences"],
            "n_transitions": reach["n_transitions_mediated" if mediated else "n_transitions"],
            "n_episodes": reach["n_episodes"], "n_states": reach["n_states"],
        }  # fmt: skip
        sets = list(spec["action_sets"])[: scale.action_sets]
        items = [{**base, "action_set": name, "key": f"{domain}/{name}",
                  "action_set_spec": spec["action_sets"][name]} for name in sets]  # fmt: skip
        for run in range(scale.predictor_runs):
            for item in items:
                units += study.grid("mi", {"run": [run]}, **item, **mi)
                repeats = (reach["stochastic_repeats"] if ep.stochastic(
                    domain, item["action_set_spec"], spec["env_kwargs"]) else 1)  # fmt: skip
                units += study.grid("explore", {"run": [run]}, **item, **explore,
                                    n_repeats=repeats)  # fmt: skip
        for run in range(scale.learn_runs):
            for learner_index, (lname, learner) in enumerate(spec["learners"].items()):
                fields = {
                    "learner_name": lname, "learner_index": learner_index,
                    "learner": {k: v for k, v in learner.items() if k not in vs.LEARN_SCALED
                                or k == "representation"},
                    "traces": protocol["learner_common"]["traces"],
                    "watkins": protocol["learner_common"]["watkins"],
                    "total_steps": max(100, round(learner["total_steps"] * scale.steps_fraction)),
                    "n_checkpoints": scale.n_checkpoints or learner["n_checkpoints"],
                    "eval_episodes": scale.eval_episodes or learner["eval_episodes"],
                }  # fmt: skip
                for item in items:
                    units += study.grid("learn", {"run": [run]}, **item, **fields)
    return units


def assemble(units: list[dict], results: list) -> tuple[xr.Dataset, xr.Dataset]:
    """Predictors over (action_set, run, predictor), the mi and explore units' side by side;
    learning over (action_set, learner, run, checkpoint); ``domain`` a coordinate of both."""
    keys = list(dict.fromkeys(u["key"] for u in units))
    attrs = {"results_version": RESULTS_VERSION, "infocontrol_version": ic.__version__}
    parts = {k: [r for u, r in zip(units, results, strict=True) if u["kind"] == k]
             for k in ("mi", "explore", "learn")}  # fmt: skip
    mi = study.combine(parts["mi"], order={"action_set": keys}, attrs=attrs)
    explore = study.combine(parts["explore"], order={"action_set": keys}, attrs=attrs)
    value = xr.concat([mi["predictor_value"], explore["predictor_value"]], "predictor")
    pred = xr.Dataset({"predictor_value": value,
                       "mi_seconds": mi["seconds"], "explore_seconds": explore["seconds"],
                       "exact_control_information": mi["exact_control_information"]},
                      attrs=attrs)  # fmt: skip
    learn = study.combine(parts["learn"], order={"action_set": keys}, attrs=attrs)
    domain = [k.split("/")[0] for k in keys]
    return (pred.assign_coords(domain=("action_set", domain)),
            learn.assign_coords(domain=("action_set", domain)))  # fmt: skip


def warm_up(protocol: dict, domains) -> None:
    """One tiny unit of each kind and domain, storing nothing: numba compiles (or loads) every
    kernel before the progress bar starts."""
    tiny = Scale(1, 1, 0.0, 0.0, 1, 1, _SMALL_REACH, action_sets=1)
    with warnings.catch_warnings():  # about the tiny samples, whose numbers are discarded
        warnings.simplefilter("ignore")
        for unit in build_units(protocol, tiny, domains):
            run_unit({**unit, "n_transitions": 2000} if unit["kind"] == "mi" else unit)


def run(scale_name: str, *, out=OUT, jobs=1, domains=(), progress=True, protocol_path=PROTOCOL):
    """Run (or resume) the study at ``scale_name``; write the assembled netCDF files."""
    from infocontrol.results import atomic_write

    protocol = load_protocol(protocol_path)
    units = build_units(protocol, SCALES[scale_name], domains)
    out = Path(out)

    def write(done):
        predictors, learning = assemble(units, done.results)
        if not domains:  # the assembled files hold the whole study, never a part of it
            for name, ds in (("predictors.nc", predictors), ("learning.nc", learning)):
                with atomic_write(out / name) as tmp:
                    ds.to_netcdf(tmp)
        return predictors, learning

    return _cli.run_units(run_unit, units, out, jobs=jobs, finish=write, progress=progress,
                          log={"scale": scale_name, "domains": list(domains)},
                          warm_up=lambda: warm_up(protocol, domains))  # fmt: skip


def main(argv=None) -> int:
    """Run the command line; return the exit code (0 done or a part done, 1 a store error,
    2 a usage error, 130 interrupted, 143 terminated; finished units are kept)."""
    return _cli.main(argv, run=run, script=__file__, doc=__doc__, scales=SCALES, domains=ORDER,
                     default_scale="quick", committed=OUT, root=ROOT,
                     tables="paper/make_study2.py")  # fmt: skip


if __name__ == "__main__":
    _cli.exit_with(main())
