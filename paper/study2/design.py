"""The second study's design: generated action sets, primaries and predicted signs (issue 25).

    .venv/bin/python paper/study2/design.py            # writes paper/study2/protocol.json
    .venv/bin/python paper/study2/design.py --check    # exit 1 if the committed file differs

Everything the protocol holds that is not typed in by hand is computed here, from fixed seeds
and from data that existed before the study (the first study's committed units and the
exploratory analysis of issue 24), never from a study-2 result:

1. **Action sets**, drawn by generators seeded from ``SeedSequence(2027, spawn_key=(10, d))``
   for domain d (the protocol's order): mediated frames from the salient points, force and
   torque tables for Mountain Car, Acrobot and CartPole, gridworld move sets from a pool,
   stratified by the number of moves. The rules are in the generators' docstrings and in
   ``preregistration.md``.
2. **Primaries**, by the rule of :func:`choose_primaries` applied to the exploratory table
   (``paper/make_explore.py``'s analysis of ``paper/results/explore``), and the same rule with
   each domain held out (the generalisation check).
3. **Predicted signs** of every predictor in every domain, by the rule of
   :func:`predicted_signs`.

``tests/test_study2.py`` runs ``--check``: the committed protocol is what this script computes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PAPER = HERE.parent
ROOT = PAPER.parent
for _p in (ROOT, ROOT / "examples", PAPER, PAPER / "study"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

PROTOCOL = HERE / "protocol.json"
ROOT_SEED = 2027
GENERATE = 10  # spawn key of the generators (units use 0-3, the analysis 4-5)
DOMAINS = ("gridworld", "mountain_car", "cartpole", "acrobot", "mediated")  # cheapest first
PRIMARY_ALPHA = 0.05

# --------------------------------------------------------------------------------------------
# 1. Generators
# --------------------------------------------------------------------------------------------
N_FRAMES = {2: 12, 3: 20}  # two-point and three-point frames
FRAME_CONFIGURATIONS = 500  # mixed resets x 4 picks = 2,000 cases of the geometry check
STANDARD = {"mountain_car": ("forces", 1.0), "acrobot": ("torques", 1.0),
            "cartpole": ("forces", 10.0)}  # fmt: skip
N_TABLES = 16
TABLE_SIZES = (2, 3, 4, 5, 6, 7)
MAGNITUDE_RANGE = (0.25, 4.0)  # times the standard magnitude, log-uniform
P_ZERO, P_DUPLICATE, P_NOISY, NOISE = 0.15, 0.15, 0.25, 0.2
GRID_POOL = tuple((r, c) for r in range(-2, 3) for c in range(-2, 3))  # 25 moves, stay included
GRID_STRATA = (3, 4, 6, 8)
GRID_PER_STRATUM = 6
P_SLIP, SLIP = 0.25, 0.2


def generator(domain: str) -> np.random.Generator:
    """The generator of one domain's action sets."""
    return np.random.default_rng(
        np.random.SeedSequence(ROOT_SEED, spawn_key=(GENERATE, DOMAINS.index(domain)))
    )


def generate_tables(domain: str) -> dict:
    """``N_TABLES`` force or torque tables of one classic-control domain.

    Each table: its size drawn uniformly from ``TABLE_SIZES``; each entry after the first a
    copy of a uniformly chosen earlier entry with probability ``P_DUPLICATE``, else 0 with
    probability ``P_ZERO``, else a sign (+/- equally likely) times a magnitude log-uniform over
    ``MAGNITUDE_RANGE`` times the domain's standard (1 for Mountain Car and Acrobot, 10 N for
    CartPole), rounded to 4 significant digits; the first entry is 0 with ``P_ZERO`` or a fresh
    magnitude. With probability ``P_NOISY`` the table gets actuation noise ``NOISE`` (a
    uniformly random action of the table is executed instead). A table equal to an earlier
    one is drawn again.
    """
    gen = generator(domain)
    key, standard = STANDARD[domain]
    lo, hi = (math.log(v) for v in MAGNITUDE_RANGE)
    sets, seen = {}, set()
    while len(sets) < N_TABLES:
        n = int(gen.choice(TABLE_SIZES))
        values = []
        for i in range(n):
            u = gen.random()
            if i and u < P_DUPLICATE:
                values.append(values[int(gen.integers(i))])
            elif u < P_DUPLICATE + P_ZERO:
                values.append(0.0)
            else:
                sign = 1.0 if gen.random() < 0.5 else -1.0
                values.append(sign * float(f"{standard * math.exp(gen.uniform(lo, hi)):.4g}"))
        spec = {key: values}
        if gen.random() < P_NOISY:
            spec["noise"] = NOISE
        ident = json.dumps(spec)
        if ident in seen:
            continue
        seen.add(ident)
        sets[f"t{len(sets):02d}"] = spec
    return sets


def generate_moves() -> dict:
    """Gridworld move sets: ``GRID_PER_STRATUM`` sets of each size in ``GRID_STRATA``, each
    drawn without replacement from ``GRID_POOL`` (every (row, column) step of length <= 2,
    the stay (0, 0) included); slippery (``SLIP``) with probability ``P_SLIP``. A set equal to
    an earlier one (the same moves in any order and the same slip) is drawn again."""
    gen = generator("gridworld")
    sets, seen = {}, set()
    for k in GRID_STRATA:
        drawn = 0
        while drawn < GRID_PER_STRATUM:
            idx = gen.choice(len(GRID_POOL), size=k, replace=False)
            moves = [list(GRID_POOL[i]) for i in idx]
            spec = {"moves": moves}
            if gen.random() < P_SLIP:
                spec["slip"] = SLIP
            ident = (tuple(sorted(map(tuple, moves))), spec.get("slip", 0.0))
            if ident in seen:
                continue
            seen.add(ident)
            sets[f"k{k}_{drawn}"] = spec
            drawn += 1
    return sets


def generate_frames() -> tuple[dict, dict]:
    """New mediated frames, and the reason each rejected candidate was skipped.

    The candidates are every ``Frame(origin, x)`` and ``Frame(origin, x, y)`` of distinct
    salient points (:data:`domains.mediated.POINTS`): 90 two-point and 720 three-point ones.
    Each list is shuffled by the domain's generator and walked in order; a candidate is kept
    unless (the first study's rules) it is degenerate (a fallback decides a direction) in more
    than 50% of the geometry check's (configuration, pick) cases, or a duplicate (the same
    four push directions as a set in every case) of a first-study frame, of a frame the first
    study skipped as a duplicate, or of a frame already kept; the walk stops at
    ``N_FRAMES`` two-point and three-point frames. The check's configurations are
    ``FRAME_CONFIGURATIONS`` resets of the ``mixed`` scenario seeded from the same generator.
    """
    import check_frames as cf

    from domains.mediated import POINTS, Frame, MediatedInteractionEnv
    from domains.mediated.frames import salient_points

    gen = generator("mediated")
    candidates = {n: [c for c in itertools.permutations(POINTS, n)] for n in (2, 3)}
    order = {n: [candidates[n][i] for i in gen.permutation(len(candidates[n]))] for n in (2, 3)}
    env = MediatedInteractionEnv(scenario="mixed")
    cases = []
    for seed in gen.integers(2**32, size=FRAME_CONFIGURATIONS):
        env.reset(seed=int(seed))
        disc, tip, corner, end, centroid, angle = env.unwrapped._state
        for pick in range(1, 5):
            points = salient_points(disc, tip, corner, end, centroid, pick)
            body_angle = env.unwrapped.physics.disc_angle() if pick == 1 else angle
            cases.append((points, body_angle))

    def fingerprint(frame):
        return b"".join(cf.push_set(frame, p, a).tobytes() for p, a in cases)

    def degenerate_share(frame):
        return sum(cf.degenerate(frame, p) for p, _ in cases) / len(cases)

    taken = {fingerprint(f): name for name, f in cf.CANDIDATES.items()}  # the first study's
    kept, skipped = {}, {}
    for n in (2, 3):
        count = 0
        for points in order[n]:
            if count == N_FRAMES[n]:
                break
            name = "f_" + "_".join(points)
            frame = Frame(*points)
            share = degenerate_share(frame)
            if share > 0.5:
                skipped[name] = f"degenerate in {share:.0%} of the cases"
                continue
            fp = fingerprint(frame)
            if fp in taken:
                skipped[name] = f"duplicate of {taken[fp]}"
                continue
            taken[fp] = name
            kept[name] = list(points)
            count += 1
    return kept, skipped


# --------------------------------------------------------------------------------------------
# 2. Primaries, from the exploratory analysis of the first study's data
# --------------------------------------------------------------------------------------------
# The direction in which each predictor would measure learnability: + (more is better) or -
# (imitation fidelity is a distance, H(A*) a complexity).
AGREEING_SIGN = {
    "M_paper": +1, "grassberger": +1, "plugin": +1, "plugin+shuffle": +1, "empowerment": +1,
    "log_actions": +1, "displacement": +1, "M_1": +1, "M_4": +1, "random_return": +1,
    "success_rate": +1, "imitation": -1, "policy_complexity": -1,
    "policy_complexity_grassberger": -1,
}  # fmt: skip
# Predictors that measure the same quantity: at most one of a family is primary.
FAMILIES = {
    "M_1": "reach", "M_4": "reach", "random_return": "random", "success_rate": "random",
    "policy_complexity": "complexity", "policy_complexity_grassberger": "complexity",
}  # fmt: skip


def exploratory():
    """The exploratory analysis (``paper/make_explore.py``) of the committed units."""
    import make_explore as mx

    ds, missing, _, _ = mx.load(mx.ep.OUT)
    if missing:
        raise RuntimeError(f"the exploratory units of {missing} are not all stored")
    return mx.analyse(ds)


def _pooled(res, name, domains):
    """Mean rho over ``domains`` where defined, and the 95% interval of the mean replicate."""
    defined = [d for d in domains if res["per"][d, name] is not None]
    if not defined:
        return None
    reps = np.mean([res["per"][d, name][2] for d in defined], axis=0)
    ok = reps[np.isfinite(reps)]
    lo, hi = np.quantile(ok, [0.025, 0.975])
    return float(np.mean([res["per"][d, name][0] for d in defined])), (float(lo), float(hi))


def choose_primaries(res, domains) -> list[str]:
    """The rule: a predictor of the exploratory table is primary when its pooled mean rho over
    ``domains`` has a 95% interval that excludes 0 on its agreeing side; of a family
    (``FAMILIES``) only the member with the largest agreeing bound (the interval's end nearest
    0) is kept; ordered by that bound, largest first."""
    bound = {}
    for name in res["names"]:
        pooled = _pooled(res, name, domains)
        if pooled is None:
            continue
        sign = AGREEING_SIGN["M_paper" if name == "study_M" else name]
        near = pooled[1][0] if sign > 0 else -pooled[1][1]
        if near > 0:
            bound[name] = near
    best = {}
    for name, b in bound.items():
        fam = FAMILIES.get(name, name)
        if fam not in best or b > bound[best[fam]]:
            best[fam] = name
    return sorted(best.values(), key=lambda n: -bound[n])


# --------------------------------------------------------------------------------------------
# 3. Predicted signs
# --------------------------------------------------------------------------------------------
def earlier_estimates(res) -> dict:
    """(domain, predictor) -> (rho, ci) of the first study's data: the exploratory table's
    hierarchical bootstrap for its predictors; for the first study's other predictors the
    same bootstrap (its seeds, paired) on the first study's committed predictor units."""
    import make_explore as mx
    import validation_study as vs
    import xarray as xr

    from infocontrol import study

    protocol = vs.load_protocol()
    spred = xr.load_dataset(mx.STUDY / "predictors.nc")
    out = {}
    for d in res["domains"]:
        keys, y, xs, _ = res["table"][d]
        seed = study.unit_seed(protocol["root_seed"], mx.ANALYSIS,
                               list(protocol["domains"]).index(d))  # fmt: skip
        for name in ("grassberger", "plugin", "plugin+shuffle", "empowerment",
                     "log_actions", "displacement"):  # fmt: skip
            x = spred["predictor_value"].sel(predictor=name, action_set=keys) \
                .transpose("action_set", "run").values  # fmt: skip
            m = x.mean(1)
            out[d, name] = (None if np.all(m == m[0])
                            else mx.hierarchical_spearman(x, y, rng=seed)[:2])  # fmt: skip
        for name in res["names"]:
            r = res["per"][d, name]
            out[d, "M_paper" if name == "study_M" else name] = None if r is None else r[:2]
    return out


def predicted_signs(earlier: dict) -> dict:
    """The rule: in a domain of the first study where the earlier 95% interval of a
    predictor's rho excludes 0, its sign there; elsewhere (and in CartPole, new) the
    predictor's agreeing sign (``AGREEING_SIGN``)."""
    signs = {}
    for d in DOMAINS:
        signs[d] = {}
        for name, agree in AGREEING_SIGN.items():
            e = earlier.get((d, name))
            if e is not None and (e[1][0] > 0 or e[1][1] < 0):
                signs[d][name] = 1 if e[1][0] > 0 else -1
            else:
                signs[d][name] = agree
    return signs


# --------------------------------------------------------------------------------------------
# What is typed in by hand (the generated parts are filled in by build_protocol)
# --------------------------------------------------------------------------------------------
_TABULAR = {"representation": {"tile_coding": {"n_tilings": 1, "tiles_per_dim": 10}},
            "lam": 0.9, "gamma": 0.95, "epsilon": 0.1, "step_size": 0.1, "total_steps": 20000,
            "n_checkpoints": 20, "eval_episodes": 10}  # fmt: skip
_MOUNTAIN_CAR = {"representation": {"tile_coding": {"n_tilings": 8, "tiles_per_dim": 8}},
                 "lam": 0.9, "gamma": 1.0, "epsilon": 0.0, "step_size": 0.0625,
                 "total_steps": 100000, "n_checkpoints": 20, "eval_episodes": 10}  # fmt: skip
_ACROBOT = {"representation": {"tile_coding": {"n_tilings": 12, "tiles_per_dim": 6,
                                               "memory_size": 262144}},
            "lam": 0.9, "gamma": 1.0, "epsilon": 0.0, "step_size": 0.2 / 12,
            "total_steps": 100000, "n_checkpoints": 20, "eval_episodes": 10}  # fmt: skip
_CARTPOLE = {"representation": {"tile_coding": {
                 "n_tilings": 8, "tiles_per_dim": 6,
                 "bounds": [[-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5]]}},
             "lam": 0.9, "gamma": 0.99, "epsilon": 0.1, "step_size": 0.0625,
             "total_steps": 100000, "n_checkpoints": 20, "eval_episodes": 10}  # fmt: skip
_MEDIATED = {"lam": 0.9, "gamma": 0.95, "epsilon": 0.1, "step_size": "boyan", "a0": 0.1,
             "boyan_n0": 1000.0, "total_steps": 500000, "n_checkpoints": 25,
             "eval_episodes": 100}  # fmt: skip


def _one_step(learner: dict) -> dict:
    return {**learner, "lam": 0.0}


TEMPLATE = {
    "study": "what predicts learning? the confirmatory second study (issue 25)",
    "root_seed": ROOT_SEED,
    "runs": {"predictors": 3, "learn": 10},
    "domains": {
        "gridworld": {
            "env": "infocontrol.testing.GridWorldEnv",
            "env_kwargs": {"size": 10, "goal": [9, 9], "max_episode_steps": 200},
            "action_set_parameter": "moves",
            "scale_set": ["4", {"moves": "4"}],
            "walk": {"n_transitions": 2000, "n_cells": 100, "categorical": []},
            "M_paper": "grassberger",
            "discrete": True,
            "learners": {"tabular_lambda": _TABULAR, "tabular_one_step": _one_step(_TABULAR)},
        },
        "mountain_car": {
            "env": "domains.classic.make_mountain_car",
            "env_kwargs": {"max_episode_steps": 200},
            "scale_set": ["standard", {"forces": [-1.0, 0.0, 1.0]}],
            "walk": {"n_transitions": 100000, "n_cells": 5000, "categorical": []},
            "M_paper": "knn",
            "learners": {"tiles_lambda": _MOUNTAIN_CAR,
                         "tiles_one_step": _one_step(_MOUNTAIN_CAR)},
        },
        "cartpole": {
            "env": "domains.classic.make_cartpole",
            "env_kwargs": {"max_episode_steps": 500},
            "scale_set": ["standard", {"forces": [-10.0, 10.0]}],
            "walk": {"n_transitions": 100000, "n_cells": 5000, "categorical": []},
            "M_paper": "knn",
            "learners": {"tiles_lambda": _CARTPOLE, "tiles_one_step": _one_step(_CARTPOLE)},
        },
        "acrobot": {
            "env": "domains.classic.make_acrobot",
            "env_kwargs": {"max_episode_steps": 500},
            "scale_set": ["standard", {"torques": [-1.0, 0.0, 1.0]}],
            "walk": {"n_transitions": 100000, "n_cells": 5000, "categorical": []},
            "M_paper": "knn",
            "learners": {"tiles_lambda": _ACROBOT, "tiles_one_step": _one_step(_ACROBOT)},
        },
        "mediated": {
            "env": "domains.mediated.MediatedInteractionEnv",
            "env_kwargs": {"world": "v2", "scenario": "mixed", "action_noise": 0.1,
                           "max_steps": 100},
            "action_set_parameter": "frame",
            "scale_set": ["world", ["goal", "unit_x", "unit_y"]],
            "walk": {"n_transitions": 200000, "n_cells": 10000, "categorical": [6, 7, 8, 9, 10]},
            "M_paper": "knn",
            "learners": {
                "rbf": {"representation": {"rbf": {"n_centers": 200, "resolution": [2.0, 8.0]}},
                        **_MEDIATED},
                "fsr": {"representation": {"fsr": {"bins": 20}}, **_MEDIATED},
            },
        },
    },
    "learner_common": {"algorithm": "infocontrol.learning.QLambda", "traces": "replacing",
                       "watkins": False},
    "mi_predictors": {"knn": {"k": 3, "standardize": True}},
    "reach_predictors": {
        "horizons": [1, 4], "resolution": 0.1, "n_starts": 32, "n_sequences": 128,
        "n_sequences_mediated": 64, "stochastic_repeats": 8, "n_transitions": 5000,
        "n_transitions_mediated": 1000, "scale_transitions": 5000,
        "scale_transitions_mediated": 2000, "n_episodes": 50, "n_states": 50,
    },
    "generation": {
        "seed": f"SeedSequence({ROOT_SEED}, spawn_key=({GENERATE}, d)), d = the index in "
                f"{list(DOMAINS)}",
        "frames": {"two_point": N_FRAMES[2], "three_point": N_FRAMES[3],
                   "configurations": FRAME_CONFIGURATIONS, "degenerate_above": 0.5},
        "tables": {"per_domain": N_TABLES, "sizes": list(TABLE_SIZES),
                   "magnitude_range_times_standard": list(MAGNITUDE_RANGE),
                   "standard": {d: v for d, (_, v) in STANDARD.items()},
                   "p_zero": P_ZERO, "p_duplicate": P_DUPLICATE, "p_noisy": P_NOISY,
                   "noise": NOISE},
        "moves": {"pool": [list(m) for m in GRID_POOL], "strata": list(GRID_STRATA),
                  "per_stratum": GRID_PER_STRATUM, "p_slip": P_SLIP, "slip": SLIP},
    },
    "learning_metric": "per learner and run: the sum over the checkpoints after step 0 of the "
                       "mean greedy return (area under the greedy-evaluation curve)",
    "combined_metric": "per action set: the mean over the domain's two learners of the z-score "
                       "(over the domain's action sets) of the set's mean metric; a learner "
                       "constant over the sets contributes 0",
    "analysis": {"n_bootstrap": 2000, "n_permutations": 100000, "split_halves": 200,
                 "alpha": PRIMARY_ALPHA, "seed_key": 4},
}  # fmt: skip


# --------------------------------------------------------------------------------------------
# The protocol
# --------------------------------------------------------------------------------------------
def build_protocol() -> dict:
    template = json.loads(json.dumps(TEMPLATE))  # a deep copy
    frames, skipped = generate_frames()
    sets = {"gridworld": generate_moves(), "mediated": frames,
            **{d: generate_tables(d) for d in STANDARD}}  # fmt: skip
    for d in DOMAINS:
        template["domains"][d]["action_sets"] = sets[d]
    template["generation"]["mediated_skipped"] = skipped
    res = exploratory()
    primaries = choose_primaries(res, res["domains"])
    held_out = {d: choose_primaries(res, [o for o in res["domains"] if o != d])
                for d in res["domains"]}  # fmt: skip
    held_out["cartpole"] = primaries  # not in the exploratory data: all of it
    earlier = earlier_estimates(res)
    rename = {"study_M": "M_paper"}
    template["primaries"] = [rename.get(p, p) for p in primaries]
    template["held_out_primaries"] = {d: [rename.get(p, p) for p in held_out[d]]
                                      for d in DOMAINS}  # fmt: skip
    template["predicted_signs"] = predicted_signs(earlier)
    template["earlier_estimates"] = {
        f"{d}/{name}": None if v is None else [round(v[0], 4), [round(c, 4) for c in v[1]]]
        for (d, name), v in sorted(earlier.items())
    }  # fmt: skip
    pooled = {}
    for name in res["names"]:
        p = _pooled(res, name, res["domains"])
        if p is not None:
            pooled[rename.get(name, name)] = [round(p[0], 4), [round(c, 4) for c in p[1]]]
    template["exploratory_pooled"] = pooled
    return template


def render(protocol: dict) -> str:
    return json.dumps(protocol, indent=1) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check",
        action="store_true",
        help="compare with the committed protocol.json instead of writing it",
    )
    args = parser.parse_args(argv)
    text = render(build_protocol())
    if args.check:
        same = PROTOCOL.exists() and PROTOCOL.read_text() == text
        print("protocol.json is what design.py computes" if same else
              "protocol.json differs from what design.py computes")  # fmt: skip
        return 0 if same else 1
    PROTOCOL.write_text(text)
    print(f"wrote {PROTOCOL.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
