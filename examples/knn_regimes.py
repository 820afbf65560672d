"""Where k-nearest-neighbour estimates of control information beat cells, on systems with known M.

Continuous controlled systems s' = s + b(s) D[c, a] + noise (``infocontrol.testing.
DisplacementSystem``) with uniformly random actions, whose M = I(A; S' | S) is known by a
Monte Carlo of the exact posterior (its standard error is printed: 1-2e-4 nats at 10^7 draws).
Three parts:

1. errors: relative error of ``ic.knn_control_information`` (k = 3, 5, 10) and of the best
   cell-based estimate (Voronoi cells at 20 samples per cell, every estimator x correction of
   ``ic.control_information``, the one closest to the truth: an oracle choice, generous to cells)
   at N = 2*10^4 and 2*10^5, on six systems, among them the paper-like 11-D one.
2. ranking: six cheaper systems with distinct M; over 20 seeds at N = 2*10^5, the fraction of the
   15 pairs that each estimator orders like the truth (kNN with k = 3, the default; cells with
   grassberger, the user guide's choice at 20 samples per cell, and the paper's plug-in). Both
   estimators and k were fixed before the first ranking result.

3. forms (why this estimator): on a 2-D and a 4-D system, 8 seeds at N = 2*10^4, Ross's
   estimate on the raw joint (S, S') and on (S, S' - S), Ross's I(A; S, S'-S) - I(A; S), and
   the conditional (Frenzel-Pompe) form that ``ic.knn_control_information`` uses; once with
   uniform random actions and once with a policy that depends on the state (where the first
   forms estimate I(A; S) + M instead of M).

Run: nice -n 10 python examples/knn_regimes.py [--part errors|ranking|forms|all] [--quick]
     [--seeds 20]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

import infocontrol as ic
from infocontrol.testing import DisplacementSystem, axis_moves


def ring(n, radius):
    angles = 2 * np.pi * np.arange(n) / n
    return radius * np.c_[np.cos(angles), np.sin(angles)]


def state_dependent(x):
    """b(s): control grows from 0.2 to 1.7 across the first coordinate."""
    return 0.2 + 0.75 * (x[:, 0] + 1.0)


def error_systems():
    gen = np.random.default_rng(7)
    return {
        "2-D, 5 actions": DisplacementSystem(axis_moves(2, 0.1), 0.06),
        "3-D, 17 random steps": DisplacementSystem(0.1 * gen.standard_normal((17, 3)), 0.05),
        "4-D, 9 actions": DisplacementSystem(axis_moves(4, 0.1), 0.05),
        "6-D, 13 actions": DisplacementSystem(axis_moves(6, 0.1), 0.03),
        "2-D, 8 actions, B(s)": DisplacementSystem(ring(8, 0.1), 0.05, scale=state_dependent),
        "paper-like 11-D, 17 actions": DisplacementSystem.paper_like(),
    }


def ranking_systems():
    gen = np.random.default_rng(11)
    return {
        "2-D, 5, noise 0.03": DisplacementSystem(axis_moves(2, 0.1), 0.03),
        "2-D, 5, noise 0.08": DisplacementSystem(axis_moves(2, 0.1), 0.08),
        "2-D, 8, B(s)": DisplacementSystem(ring(8, 0.1), 0.05, scale=state_dependent),
        "3-D, 7, noise 0.05": DisplacementSystem(axis_moves(3, 0.1), 0.05),
        "3-D, 12 random": DisplacementSystem(0.1 * gen.standard_normal((12, 3)), 0.07),
        "4-D, 9, noise 0.1": DisplacementSystem(axis_moves(4, 0.1), 0.1),
    }


def cell_estimates(system, obs, actions, nxt, seed, combos):
    """{(estimator, correction): M} from Voronoi cells at 20 samples per cell."""
    disc = ic.VoronoiDiscretizer(
        n_cells=len(actions) // 20, categorical=system.categorical or None, rng=seed
    ).fit(np.vstack([obs, nxt]))
    s, sn = disc.predict(obs), disc.predict(nxt)
    out = {}
    for estimator, correction in combos:
        out[(estimator, correction)] = ic.control_information(
            s, actions, sn, estimator=estimator, correction=correction, rng=seed
        ).expected
    return out


def all_combos():
    for estimator in ic.ENTROPY_ESTIMATORS:
        for correction in (None, *ic.MI_CORRECTIONS):
            if correction != "panzeri_treves" or estimator == "plugin":
                yield estimator, correction


def part_errors(sizes, n_mc, ks):
    print("### Relative error of M at 20 samples per cell / kNN\n")
    header = " | ".join(f"kNN k={k}" for k in ks)
    print(f"| system | M (nats) | N | {header} | best cells (which) |")
    print("|---|---:|---:|" + "---:|" * (len(ks) + 1))
    combos = list(all_combos())
    for (name, system), seed in zip(
        error_systems().items(), np.random.SeedSequence(2026).spawn(6), strict=True
    ):
        truth, se = system.exact_control_information(n_mc, rng=seed.spawn(1)[0])
        for n, sample_seed in zip(sizes, seed.spawn(len(sizes) + 1)[1:], strict=True):
            obs, actions, nxt = system.sample(n, rng=sample_seed)
            cat = system.categorical or None
            errs = []
            for k in ks:
                value = ic.knn_control_information(
                    obs, actions, nxt, k=k, categorical=cat, rng=sample_seed
                ).expected
                errs.append(f"{100 * (value - truth) / truth:+.1f}%")
            cells = cell_estimates(system, obs, actions, nxt, sample_seed, combos)
            best = min(cells, key=lambda c: abs(cells[c] - truth))
            err = 100 * (cells[best] - truth) / truth
            label = f"{best[0]} + {best[1] or 'none'}"
            print(
                f"| {name} | {truth:.4f} ± {se:.1e} | {n:,} | {' | '.join(errs)} | "
                f"{err:+.1f}% ({label}) |",
                flush=True,
            )


def part_ranking(n, n_seeds, n_mc):
    systems = ranking_systems()
    names = list(systems)
    truths = np.array([systems[s].exact_control_information(n_mc, rng=1)[0] for s in names])
    estimators = {"kNN (k=3)": [], "cells, grassberger": [], "cells, plug-in": []}
    for seed in np.random.SeedSequence(2027).spawn(n_seeds):
        row = {key: [] for key in estimators}
        for system, sample_seed in zip(systems.values(), seed.spawn(len(names)), strict=True):
            obs, actions, nxt = system.sample(n, rng=sample_seed)
            row["kNN (k=3)"].append(
                ic.knn_control_information(obs, actions, nxt, k=3, rng=sample_seed).expected
            )
            cells = cell_estimates(
                system, obs, actions, nxt, sample_seed, [("grassberger", None), ("plugin", None)]
            )
            row["cells, grassberger"].append(cells[("grassberger", None)])
            row["cells, plug-in"].append(cells[("plugin", None)])
        for key in estimators:
            estimators[key].append(row[key])
    pairs = list(itertools.combinations(range(len(names)), 2))
    print(f"\n### Ranking {len(names)} systems, N = {n:,}, {n_seeds} seeds\n")
    print("| system | true M | " + " | ".join(f"{k}: mean (sd)" for k in estimators) + " |")
    print("|---|---:|" + "---:|" * len(estimators))
    for i, name in enumerate(names):
        cells = " | ".join(
            f"{np.mean(np.array(v)[:, i]):.4f} ({np.std(np.array(v)[:, i], ddof=1):.4f})"
            for v in estimators.values()
        )
        print(f"| {name} | {truths[i]:.4f} | {cells} |")
    print("\n| estimator | pairs ordered correctly | seeds with every pair right |")
    print("|---|---:|---:|")
    for key, values in estimators.items():
        v = np.array(values)
        right = np.array(
            [[np.sign(r[i] - r[j]) == np.sign(truths[i] - truths[j]) for i, j in pairs] for r in v]
        )
        print(f"| {key} | {right.mean():.3f} | {int(right.all(axis=1).sum())}/{len(v)} |")


def policy_walk(system, n, gen, policy):
    """Transitions of a DisplacementSystem (no categories) under p(a | s) = policy(x)."""
    x = gen.uniform(-1.0, 1.0, (n, system.dim))
    p = policy(x)
    a = (gen.random(n)[:, None] > np.cumsum(p, axis=1)).sum(axis=1)
    nxt = x + system.displacements[0, a] + system.noise * gen.standard_normal(x.shape)
    return x, a, nxt


def policy_truth(system, policy, n, gen):
    """M = E[H(A | s) - H(A | s, s')] under p(a | s) = policy(x), by Monte Carlo."""
    x, a, nxt = policy_walk(system, n, gen, policy)
    prior = policy(x)
    logp = -((nxt - x)[:, None, :] - system.displacements[0]) ** 2
    logp = logp.sum(axis=2) / (2 * system.noise**2) + np.log(prior)
    post = np.exp(logp - logp.max(axis=1, keepdims=True))
    post /= post.sum(axis=1, keepdims=True)
    ent = lambda q: -(q * np.log(np.where(q > 0, q, 1.0))).sum(axis=1)  # noqa: E731
    return float(np.mean(ent(prior) - ent(post)))


def ross_reference():
    """Ross's kNN estimator from the checkout's tests/naive.py (the forms part compares with
    it), or None outside a source checkout: the installed package does not include the tests."""
    root = Path(__file__).resolve().parents[1]
    if not (root / "tests" / "naive.py").is_file():
        return None
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    from tests.naive import ross_mutual_information

    return ross_mutual_information


def part_forms(n, n_seeds, n_mc):
    ross = ross_reference()

    def standardized(v):
        return v / v.std(axis=0)

    print(f"\n### Estimator forms, N = {n:,}, {n_seeds} seeds: mean relative error (sd)\n")
    print("| system | policy | true M | Ross on (S, S') | Ross on (S, S'-S) | "
          "Ross (S, S'-S) - Ross S | Frenzel-Pompe (ours) |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|")
    for name, system in {
        "2-D, 5 actions": DisplacementSystem(axis_moves(2, 0.1), 0.06),
        "4-D, 9 actions": DisplacementSystem(axis_moves(4, 0.1), 0.05),
    }.items():
        K = system.n_actions
        for label, policy in {
            "uniform": lambda x, K=K: np.full((len(x), K), 1.0 / K),
            "state-dependent": lambda x, K=K: _softmax(x[:, :1] * np.linspace(-1.5, 1.5, K)),
        }.items():
            truth = policy_truth(system, policy, n_mc, np.random.default_rng(1))
            errs = {key: [] for key in range(4)}
            for seed in np.random.SeedSequence(2028).spawn(n_seeds):
                x, a, nxt = policy_walk(system, n, np.random.default_rng(seed), policy)
                xs, ds = standardized(x), standardized(nxt - x)
                both = np.hstack([xs, ds])
                values = [
                    ross(np.hstack([xs, standardized(nxt)]), a),
                    ross(both, a),
                    ross(both, a) - ross(xs, a),
                    ic.knn_control_information(x, a, nxt, rng=seed).expected,
                ]
                for key, v in enumerate(values):
                    errs[key].append(100 * (v - truth) / truth)
            cells = " | ".join(
                f"{np.mean(e):+.1f}% ({np.std(e, ddof=1):.1f})" for e in errs.values()
            )
            print(f"| {name} | {label} | {truth:.4f} | {cells} |", flush=True)


def _softmax(z):
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("errors", "ranking", "forms", "all"), default="all")
    parser.add_argument("--seeds", type=int, default=20, help="seeds of the ranking part")
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for the tests")
    args = parser.parse_args()
    if args.part in ("forms", "all") and ross_reference() is None:  # before any part runs
        parser.error(
            f"--part {args.part} needs tests/naive.py of the source checkout (Ross's estimator, "
            "the reference of the forms part), which the installed package does not include: "
            "run from a checkout, or choose --part errors or --part ranking"
        )
    t0 = time.perf_counter()
    if args.quick:
        sizes, n_mc, ks, n_rank, n_seeds = [2000], 20_000, [3], 2000, 2
    else:
        sizes, n_mc, ks, n_rank, n_seeds = [20_000, 200_000], 10**7, [3, 5, 10], 200_000, args.seeds
    if args.part in ("errors", "all"):
        part_errors(sizes, n_mc, ks)
    if args.part in ("ranking", "all"):
        part_ranking(n_rank, n_seeds, n_mc)
    if args.part in ("forms", "all"):
        part_forms(2000 if args.quick else 20_000, 2 if args.quick else 8, n_mc)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
