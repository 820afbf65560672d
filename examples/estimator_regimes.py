"""Which estimator and correction to use at which number of samples per state.

Builds a synthetic MDP with known p(s'|s, a) -- 17 actions, each (state, action) reaching 3 to 8
of the state's 20 neighbours with Dirichlet(1) probabilities -- samples it at several numbers of
transitions per state with uniformly random actions, and prints the relative error of the
expected control information (eq. 4) for every estimator/correction, as a Markdown table.

Run: python examples/estimator_regimes.py [--states 1000] [--seed 0] [--concentration 1.0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import infocontrol as ic


def random_mdp(n_states, n_actions, rng, pool=20, support=(3, 8), concentration=1.0):
    """neighbours[s, j] and P[s, a, j] = p(neighbours[s, j] | s, a)."""
    P = np.zeros((n_states, n_actions, pool))
    neighbours = np.empty((n_states, pool), dtype=np.int64)
    for s in range(n_states):
        neighbours[s] = rng.choice(n_states, pool, replace=False)
        for a in range(n_actions):
            k = rng.integers(support[0], support[1] + 1)
            idx = rng.choice(pool, k, replace=False)
            P[s, a, idx] = rng.dirichlet(np.full(k, concentration))
    return neighbours, P


def exact_expected_mi(P):
    """Mean over states of M_s under the uniform policy (nats)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        plogp = np.where(P > 0, P * np.log(P), 0.0)
        mix = P.mean(axis=1)
        mlogm = np.where(mix > 0, mix * np.log(mix), 0.0)
    return float(np.mean(-mlogm.sum(axis=1) + plogp.sum(axis=2).mean(axis=1)))


def sample(neighbours, P, per_state, rng):
    n_states, n_actions, pool = P.shape
    s = np.repeat(np.arange(n_states), per_state)
    a = rng.integers(0, n_actions, s.size)
    cdf = np.cumsum(P[s, a], axis=1)
    j = np.minimum((rng.random(s.size)[:, None] > cdf).sum(axis=1), pool - 1)
    return s, a, neighbours[s, j]


def combinations():
    for estimator in ic.ENTROPY_ESTIMATORS:
        for correction in (None, *ic.MI_CORRECTIONS):
            if correction == "panzeri_treves" and estimator != "plugin":
                continue
            yield estimator, correction


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--per-state", type=int, nargs="+", default=[20, 50, 200, 1000])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--concentration",
        type=float,
        default=1.0,
        help="Dirichlet concentration of p(s'|s, a); small values make actions near-deterministic",
    )
    args = parser.parse_args()

    mdp_seed, *sample_seeds = np.random.SeedSequence(args.seed).spawn(1 + len(args.per_state))
    neighbours, P = random_mdp(
        args.states, 17, np.random.default_rng(mdp_seed), concentration=args.concentration
    )
    truth = exact_expected_mi(P)
    print(
        f"{args.states} states, 17 actions, Dirichlet({args.concentration:g}) transitions; "
        f"exact expected MI = {truth:.4f} nats\n"
    )

    errors = {combo: [] for combo in combinations()}
    t0 = time.perf_counter()
    for per_state, seed in zip(args.per_state, sample_seeds, strict=True):
        s, a, sp = sample(neighbours, P, per_state, np.random.default_rng(seed))
        for estimator, correction in errors:
            value = ic.control_information(
                s, a, sp, estimator=estimator, correction=correction, rng=seed
            ).expected
            errors[(estimator, correction)].append(100 * (value - truth) / truth)
    elapsed = time.perf_counter() - t0

    header = " | ".join(f"{n}/state (~{n / 17:.1f}/pair)" for n in args.per_state)
    print(f"| estimator | correction | {header} |")
    print("|---|---|" + "---:|" * len(args.per_state))
    for (estimator, correction), errs in errors.items():
        cells = " | ".join(f"{e:+.1f}%" for e in errs)
        print(f"| {estimator} | {correction or '-'} | {cells} |")
    best = []
    for i, _ in enumerate(args.per_state):
        combo = min(errors, key=lambda c: abs(errors[c][i]))
        best.append(f"{combo[0]} + {combo[1] or 'none'}")
    print(f"| **closest** | | {' | '.join(best)} |")
    print(f"\n(relative error of the expected control information; {elapsed:.0f} s)")


if __name__ == "__main__":
    main()
