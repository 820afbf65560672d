"""VoronoiDiscretizer against scikit-learn's KMeans: inertia ratio and speed-up, same run.

Usage: .venv/bin/python benchmarks/bench_discretize.py [--quick] [--gaussian]

Data: observation-like point clouds (a 5-dimensional latent configuration mapped smoothly into
n_features distances, like the perception of the mediated-interaction domain), plus a Gaussian
cloud, the hardest case for KD-trees. KMeans runs with n_init=1, k-means++ and its default tol
(the same convergence criterion as ours) and max_iter large enough to converge. scikit-learn
uses every core (OpenMP), so ours runs with n_jobs=-1; the per-core line holds both to one.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.cluster import KMeans, kmeans_plusplus
from threadpoolctl import threadpool_limits

from infocontrol import VoronoiDiscretizer
from infocontrol.discretize import _kmeans_plusplus


def observation_like(n, d, rng, latent=5):
    z = rng.uniform(-1.0, 1.0, size=(n, latent))
    w = rng.normal(size=(latent, d))
    return np.tanh(z @ w) + 0.01 * rng.normal(size=(n, d))


def run(name, X, k, seeds=(0,)):
    """Time both on the same data for each seed; print total times and the mean inertia ratio."""
    t_ours = t_sk = 0.0
    ratios, its, sk_its = [], [], []
    for seed in seeds:
        t = time.perf_counter()
        ours = VoronoiDiscretizer(k, max_iter=1000, n_jobs=-1, rng=seed).fit(X)
        t_ours += time.perf_counter() - t
        its.append(ours.n_iter_)
        t = time.perf_counter()
        km = KMeans(k, n_init=1, max_iter=1000, random_state=seed).fit(X)
        t_sk += time.perf_counter() - t
        ratios.append(ours.inertia_ / km.inertia_)
        sk_its.append(km.n_iter_)
    line = f"{name:18s} n={X.shape[0]:>7d} d={X.shape[1]:>2d} k={k:>6d} seeds={len(seeds)}"
    line += f"  ours {t_ours:7.2f} s (iterations {its})"
    line += f"\n{'':18s} sklearn {t_sk:7.2f} s (iterations {sk_its})"
    line += f"\n{'':18s} speed-up x{t_sk / t_ours:.1f}   inertia ratio ours/sklearn "
    line += " ".join(f"{r:.4f}" for r in ratios) + f"  mean {np.mean(ratios):.4f}"
    print(line, flush=True)


def split(X, k, seed=0):
    """Where the time goes: the seeding alone (ours against sklearn's kmeans_plusplus), and the
    Lloyd iterations as the rest of a full fit."""
    t = time.perf_counter()
    _kmeans_plusplus(X, k, np.random.default_rng(seed))
    seed_ours = time.perf_counter() - t
    t = time.perf_counter()
    VoronoiDiscretizer(k, max_iter=1000, n_jobs=-1, rng=seed).fit(X)
    lloyd_ours = time.perf_counter() - t - seed_ours
    t = time.perf_counter()
    VoronoiDiscretizer(k, max_iter=1000, n_jobs=1, rng=seed).fit(X)
    one_thread_ours = time.perf_counter() - t
    t = time.perf_counter()
    centres, _ = kmeans_plusplus(X, k, random_state=seed)
    seed_sk = time.perf_counter() - t
    t = time.perf_counter()
    KMeans(k, init=centres, n_init=1, max_iter=1000).fit(X)
    lloyd_sk = time.perf_counter() - t
    # Per core: scikit-learn's OpenMP threads limited to one, ours with n_jobs=1.
    with threadpool_limits(1):
        t = time.perf_counter()
        KMeans(k, n_init=1, max_iter=1000, random_state=seed).fit(X)
        one_thread_sk = time.perf_counter() - t
    print(
        f"{'':18s} seed {seed}: seeding ours {seed_ours:.2f} s, sklearn {seed_sk:.2f} s "
        f"(x{seed_sk / seed_ours:.1f}); Lloyd ours {lloyd_ours:.2f} s, sklearn {lloyd_sk:.2f} s "
        f"(x{lloyd_sk / lloyd_ours:.1f})\n"
        f"{'':18s} per core (one thread each): ours {one_thread_ours:.2f} s, sklearn "
        f"{one_thread_sk:.2f} s, x{one_thread_sk / one_thread_ours:.1f}",
        flush=True,
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="first problem only (the second takes ~3 minutes)"
    )
    parser.add_argument(
        "--gaussian",
        action="store_true",
        help="also a 7-D Gaussian cloud: no low-dimensional structure, the worst case for the "
        "pruning (ours is then only ~1.7x faster)",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(12345)
    # Warm the numba cache so that compilation is not timed.
    VoronoiDiscretizer(4, rng=0).fit(rng.normal(size=(100, 3)))
    first = observation_like(50_000, 7, rng)
    run("observation-like", first, 2000, seeds=(0, 1, 2))
    split(first, 2000)
    if args.quick:
        return
    run("observation-like", observation_like(200_000, 11, rng), 10_000)
    if args.gaussian:
        run("gaussian", rng.normal(size=(50_000, 7)), 2000)


if __name__ == "__main__":
    main()
