"""EXPLORATORY (issue 24, item 5): the new predictors on the first study's 49 action sets.

This is an exploratory analysis, not a test of a hypothesis: it looks for candidate primary
predictors of a second study. It changes nothing of the first, pre-registered study
(``paper/results/study``, ``paper/STUDY.md``); it reads that study's protocol
(``paper/study/protocol.json``: domains, action sets, environments) and, in
``paper/make_explore.py``, its committed learning metric and its primary M.

Every setting below was fixed and committed before any unit was computed (the commit order is
the evidence: ``git log --oneline -- paper/explore_predictors.py paper/results/explore``). They
were chosen on cost (the 2-core machine shared with other work, a grid that must finish within
about an hour) and on the issue's text, never on agreement with learning.

Predictors of one action set in one run (one *unit*), all before any learning:

- ``M_1``, ``M_4``: n-step control information M_n = I(A_1..A_n ; S_{t+n} | S_t) of uniformly
  random action sequences (:func:`infocontrol.reach_control_information`) at horizons 1 (the
  paper's M at this resolution) and 4 (the default of :func:`infocontrol.compare_predictors`),
  read at resolution 0.1 (the same default) in standardised coordinates, by Monte Carlo with
  exact mixture densities; the gridworld's observations are discrete: exact labels, no
  resolution (plug-in). 32 starts and 128 sequences per start (the library's defaults; 64
  sequences in the mediated world, on cost; all |A|^n when there are fewer); 8 rollouts per
  sequence for the stochastic sets (the mediated world's 10% action noise, and the sets with
  ``noise``, ``torque_noise_max`` or ``slip``), else 1.
- ``random_return``, ``success_rate``: mean return and fraction of episodes that terminate
  before truncation of 50 episodes of the uniform random policy
  (:func:`infocontrol.random_policy_return`).
- ``imitation``: fidelity (0 = perfect) of the best one-step imitation of the domain's
  reference controller (``domains/references.py``: Mountain Car's energy pumping, Acrobot's
  energy-based swing-up, the gridworld's shortest path, the mediated world's scripted
  controller in its ``world`` frame) at 50 states (:func:`infocontrol.imitation`);
  ``policy_complexity`` and ``policy_complexity_grassberger``: the entropy H(A*) of the
  best-imitating action, plug-in and Grassberger, in nats.

Standardisation: one scale per domain and run, common to all its action sets (so that the
resolution is the same instrument for every set compared): each observation dimension's
standard deviation (ddof 0; 1 where constant) over a uniformly random walk of the domain's
first action set in the protocol (``world``, ``standard``, ``standard``, ``4``) of
``scale_transitions`` steps. The starts of M_n and the states of imitation are drawn from each
set's own walk of ``n_transitions`` steps (5,000; 1,000 in the mediated world, ten episodes,
on cost).

Cost (measured before the grid, at 16 starts, on the loaded machine; no value looked at): a
unit took 2-14 s in the classic domains and 15 s in the mediated world; at 32 starts the
147 units are about 40 minutes of one core.

Runs and seeds: 3 runs per action set. Unit (domain d, run r) is seeded from
``SeedSequence(2026, spawn_key=(3, d, r))`` (keys 0-2 are the first study's), spawned into
the scale walk, M_1, M_4, the random policy and imitation; the key has no action set, so run r
of every set of a domain shares its random numbers (common random numbers, as in the first
study). ``paper/make_explore.py`` uses key (4, d) for its bootstrap.

    python paper/explore_predictors.py --scale smoke --out /tmp/explore   # seconds (the test's)
    python paper/explore_predictors.py --scale full --jobs 2              # paper/results/explore
    python paper/make_explore.py                                          # -> EXPLORATORY.md

Units are stored as they finish in ``--out``/units (digest-verified) and reused when the same
command runs again (resume after an interruption). Units run domain by domain (gridworld,
Mountain Car, Acrobot, then the mediated world), run by run.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
ROOT = PAPER.parent
for _p in (ROOT, ROOT / "examples", PAPER):  # a checkout: the library, the first study's script
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import _cli  # noqa: E402
import validation_study as vs  # noqa: E402

import infocontrol as ic  # noqa: E402
from infocontrol import study  # noqa: E402

OUT = PAPER / "results" / "explore"
EXPLORE = 3  # first element of every unit's spawn key (the first study used 0-2; analysis: 4)
# Bump when a change to the library changes results, so stored units of older code are not used.
RESULTS_VERSION = 1
PREDICTORS = ("M_1", "M_4", "random_return", "success_rate", "imitation",
              "policy_complexity", "policy_complexity_grassberger")  # fmt: skip
# The order in which the domains run: cheapest first, the mediated world last.
ORDER = ("gridworld", "mountain_car", "acrobot", "mediated")


@dataclass(frozen=True)
class Config:
    """The exploratory analysis' settings (``full``: the committed ones)."""

    runs: int = 3
    """Independent runs per action set (each a unit)."""
    horizons: tuple = (1, 4)
    """Horizons n of M_n."""
    resolution: float = 0.1
    """Read-out noise of M_n in standardised coordinates (None in discrete domains)."""
    n_starts: int = 32
    """Start states of M_n per unit."""
    n_sequences: int = 128
    """Action sequences per start (all |A|^n if fewer)."""
    n_sequences_mediated: int = 64
    """The same in the mediated world (its steps cost ~1.5 ms and it is stochastic)."""
    stochastic_repeats: int = 8
    """Rollouts per sequence of a stochastic action set (1 for the others)."""
    n_transitions: int = 5000
    """Walk from which M_n's starts and imitation's states are drawn."""
    n_transitions_mediated: int = 1000
    """The same in the mediated world (ten episodes)."""
    scale_transitions: int = 5000
    """Walk of the domain's first action set whose spread is the common scale."""
    scale_transitions_mediated: int = 2000
    """The same in the mediated world."""
    n_episodes: int = 50
    """Episodes of the random policy."""
    n_states: int = 50
    """States of imitation."""
    action_sets: int | None = None
    """The first k action sets of each domain (None: all)."""


SCALES = {
    "full": Config(),
    "smoke": Config(runs=2, n_starts=2, n_sequences=4, n_sequences_mediated=4,
                    stochastic_repeats=2, n_transitions=100, n_transitions_mediated=100,
                    scale_transitions=100, scale_transitions_mediated=100, n_episodes=2,
                    n_states=2, action_sets=3),
}  # fmt: skip
# Discrete observations: M_n of exact labels.
DISCRETE = ("gridworld",)
# What makes an action set stochastic (its spec's keys), besides the mediated world's noise.
NOISE_KEYS = ("noise", "torque_noise_max", "slip")


# --------------------------------------------------------------------------------------------
# The unit: every predictor of one action set in one run
# --------------------------------------------------------------------------------------------
def _common_scale(unit: dict, seed) -> np.ndarray:
    first = {**unit, "action_set": unit["scale_set"], "action_set_spec": unit["scale_set_spec"]}
    tr = ic.random_walk(vs.make_env(first), unit["scale_transitions"], rng=seed, progress=False)
    sd = tr.observations.std(axis=0)
    return np.where(sd > 0, sd, 1.0)


def explore_unit(unit: dict) -> xr.Dataset:
    """EXPLORATORY: the predictors of one action set in one run (see the module docstring)."""
    from domains.references import REFERENCES

    t0 = time.perf_counter()
    scale_seed, m1_seed, m4_seed, return_seed, imitation_seed = study.unit_seed(
        unit["seed"], EXPLORE, unit["domain_index"], unit["run"]
    ).spawn(5)
    scale = _common_scale(unit, scale_seed)

    def make():
        return vs.make_env(unit)

    values, stderrs = {}, {}
    for h, seed in zip(unit["horizons"], (m1_seed, m4_seed), strict=True):
        r = ic.reach_control_information(
            make, horizon=h, resolution=unit["resolution"], n_starts=unit["n_starts"],
            n_sequences=unit["n_sequences"], n_repeats=unit["n_repeats"],
            n_transitions=unit["n_transitions"], scale=scale, rng=seed,
        )  # fmt: skip
        values[f"M_{h}"], stderrs[f"M_{h}"] = r.expected, r.stderr
    r = ic.random_policy_return(make, n_episodes=unit["n_episodes"], rng=return_seed)
    values["random_return"], stderrs["random_return"] = r.mean, r.sem
    p, n = r.success_rate, r.returns.size
    values["success_rate"] = p
    stderrs["success_rate"] = math.sqrt(p * (1 - p) / (n - 1)) if n > 1 else math.nan
    im = ic.imitation(
        make, REFERENCES[unit["domain"]], n_states=unit["n_states"],
        n_transitions=unit["n_transitions"], scale=scale, rng=imitation_seed,
    )  # fmt: skip
    values["imitation"], stderrs["imitation"] = im.fidelity, im.fidelity_stderr
    values["policy_complexity"] = im.policy_entropy
    values["policy_complexity_grassberger"] = im.policy_entropy_grassberger
    names = list(PREDICTORS)
    ds = xr.Dataset(
        {
            "predictor_value": (("predictor",), [values[k] for k in names]),
            "predictor_stderr": (("predictor",), [stderrs.get(k, math.nan) for k in names],
                                 {"long_name": "the run's own standard error"}),
            "seconds": ((), time.perf_counter() - t0, {"units": "s"}),
        },
        coords={"predictor": names},
    )  # fmt: skip
    return ds.expand_dims(action_set=[unit["key"]], run=[unit["run"]])


# --------------------------------------------------------------------------------------------
# The grid
# --------------------------------------------------------------------------------------------
def stochastic(domain: str, spec: dict, env_kwargs: dict) -> bool:
    """Whether an action set's transitions are random (then M_n rolls each sequence out
    several times for its conditional term)."""
    if isinstance(spec, dict) and any(spec.get(k) for k in NOISE_KEYS):
        return True
    return bool(env_kwargs.get("action_noise", 0))


def build_units(config: Config, domains=()) -> list[dict]:
    """Every unit, domain by domain in ``ORDER``, run by run, action set by action set. A unit
    holds exactly what determines its result."""
    protocol = vs.load_protocol()
    names = list(protocol["domains"])
    units = []
    for domain in ORDER:
        if domains and domain not in domains:
            continue
        spec = protocol["domains"][domain]
        mediated = domain == "mediated"
        sets = list(spec["action_sets"])[: config.action_sets]
        first = next(iter(spec["action_sets"]))
        base = {
            "results_version": RESULTS_VERSION,
            "seed": protocol["root_seed"],
            "domain": domain,
            "domain_index": names.index(domain),  # the first study's position: fixed
            "env": spec["env"],
            "env_kwargs": spec["env_kwargs"],
            "action_set_parameter": spec.get("action_set_parameter", ""),
            "scale_set": first,
            "scale_set_spec": spec["action_sets"][first],
            "scale_transitions": (config.scale_transitions_mediated if mediated
                                  else config.scale_transitions),
            "horizons": list(config.horizons),
            "resolution": None if domain in DISCRETE else config.resolution,
            "n_starts": config.n_starts,
            "n_sequences": config.n_sequences_mediated if mediated else config.n_sequences,
            "n_transitions": config.n_transitions_mediated if mediated else config.n_transitions,
            "n_episodes": config.n_episodes,
            "n_states": config.n_states,
        }  # fmt: skip
        for run in range(config.runs):
            for name in sets:
                set_spec = spec["action_sets"][name]
                repeats = (config.stochastic_repeats
                           if stochastic(domain, set_spec, spec["env_kwargs"]) else 1)  # fmt: skip
                units += study.grid(
                    "explore", {"run": [run]}, **base, action_set=name, key=f"{domain}/{name}",
                    action_set_spec=set_spec, n_repeats=repeats,
                )  # fmt: skip
    return units


def assemble(units: list[dict], results: list) -> xr.Dataset:
    """The units over (action_set, run, predictor), with the set's ``domain`` as a coordinate."""
    keys = list(dict.fromkeys(u["key"] for u in units))
    ds = study.combine(results, order={"action_set": keys},
                       attrs={"exploratory": 1, "results_version": RESULTS_VERSION})  # fmt: skip
    return ds.assign_coords(domain=("action_set", [k.split("/")[0] for k in keys]))


def run(scale: str, *, out=OUT, jobs=1, domains=(), progress=True):
    """Run (or resume) the grid at ``scale``; write ``predictors.nc`` once complete."""
    from infocontrol.results import atomic_write

    config = SCALES[scale]
    units = build_units(config, domains)

    def write(done):
        ds = assemble(units, done.results)
        ds.attrs["config"] = str(asdict(config))
        if not domains:
            with atomic_write(Path(out) / "predictors.nc") as tmp:
                ds.to_netcdf(tmp)
        return ds

    return _cli.run_units(explore_unit, units, out, jobs=jobs, finish=write, progress=progress,
                          log={"scale": scale, "exploratory": True})  # fmt: skip


def main(argv=None) -> int:
    """Run the command line; return the exit code (0 done or a part done, 1 a store error,
    2 a usage error, 130 interrupted, 143 terminated; finished units are kept)."""
    return _cli.main(argv, run=run, script=__file__, doc=__doc__, scales=SCALES, domains=ORDER,
                     default_scale="full", committed=OUT, root=ROOT,
                     tables="paper/make_explore.py")  # fmt: skip


if __name__ == "__main__":
    _cli.exit_with(main())
