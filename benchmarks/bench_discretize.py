"""VoronoiDiscretizer against scikit-learn's KMeans: inertia ratio and speed-up, same run.

Usage: PYTHONPATH=. python benchmarks/bench_discretize.py [--quick] [--sklearn-large]

Data: observation-like point clouds (a 5-dimensional latent configuration mapped smoothly into
n_features distances, like the perception of the mediated-interaction domain), plus a Gaussian
cloud, the hardest case for KD-trees. KMeans runs with n_init=1, k-means++ and its default tol
(the same convergence criterion as ours) and max_iter large enough to converge.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.cluster import KMeans

from infocontrol import VoronoiDiscretizer


def observation_like(n, d, rng, latent=5):
    z = rng.uniform(-1.0, 1.0, size=(n, latent))
    w = rng.normal(size=(latent, d))
    return np.tanh(z @ w) + 0.01 * rng.normal(size=(n, d))


def run(name, X, k, with_sklearn, seed=0, sklearn_iterations=None):
    t = time.perf_counter()
    ours = VoronoiDiscretizer(k, max_iter=1000, rng=seed).fit(X)
    t_ours = time.perf_counter() - t
    line = f"{name:28s} n={X.shape[0]:>7d} d={X.shape[1]:>2d} k={k:>6d}  ours {t_ours:7.2f} s"
    line += f" ({ours.n_iter_} it, inertia {ours.inertia_:.6g})"
    if sklearn_iterations:
        # Seeding plus a few iterations is less work than running to convergence, so the
        # ratio is a lower bound on the speed-up (no inertia comparison: sklearn has not
        # converged).
        t = time.perf_counter()
        km = KMeans(k, n_init=1, max_iter=sklearn_iterations, random_state=seed).fit(X)
        t_sk = time.perf_counter() - t
        line += f"\n{'':28s} sklearn seeding + {km.n_iter_} it {t_sk:7.2f} s (not converged)"
        line += f"\n{'':28s} speed-up >= x{t_sk / t_ours:.1f} (lower bound)"
    elif with_sklearn:
        t = time.perf_counter()
        km = KMeans(k, n_init=1, max_iter=1000, random_state=seed).fit(X)
        t_sk = time.perf_counter() - t
        line += f"\n{'':28s} sklearn {t_sk:7.2f} s ({km.n_iter_} it, inertia {km.inertia_:.6g})"
        line += f"\n{'':28s} speed-up x{t_sk / t_ours:.1f}   inertia ratio ours/sklearn "
        line += f"{ours.inertia_ / km.inertia_:.4f}"
    print(line, flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="first problem only")
    parser.add_argument(
        "--sklearn-large",
        action="store_true",
        help="run sklearn to convergence on 2e5 x 11, 1e4 cells (many minutes); by default it "
        "is timed for its seeding and 3 iterations only, which bounds the speed-up from below",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(12345)
    # Warm the numba cache so that compilation is not timed.
    VoronoiDiscretizer(4, rng=0).fit(rng.normal(size=(100, 3)))
    run("observation-like", observation_like(50_000, 7, rng), 2000, True)
    if args.quick:
        return
    run("gaussian", rng.normal(size=(50_000, 7)), 2000, True)
    run(
        "observation-like",
        observation_like(200_000, 11, rng),
        10_000,
        args.sklearn_large,
        sklearn_iterations=None if args.sklearn_large else 3,
    )


if __name__ == "__main__":
    main()
