"""Speed of ic.knn_control_information against scikit-learn's kNN MI algorithm, side by side.

Data: 2*10^5 transitions of the paper-like system (``DisplacementSystem.paper_like``: 11-D
observations, 6 continuous columns and a 5-value one-hot pick, 17 actions). Goal: <= 60 s on one
core, and >= 10x faster than the peer.

The peer is NPEET's algorithm's nearest relative that installs (NPEET itself is not on PyPI):
``sklearn.feature_selection.mutual_info_classif``'s Ross (2014) estimator written for
multivariate data (``tests/naive.py: ross_mutual_information``), applied per exact-match
category group to the same standardized (s, s' - s), plus the plug-in I(A; categories of
(s, s')). It computes Ross's I(A; (S, S' - S)) (= M when A is independent of S), one neighbour
search and one radius count (scikit-learn's compiled KDTree) per point; ours does the same
search and three counts (the conditional form), which one traversal of a KD-tree on the state
columns answers together. The peer runs on subsamples of n_small and 2 n_small transitions;
its time at n is extrapolated with the power law through those two points (``--peer-full``
measures it at n instead). Both run on one thread. Times are CPU seconds of this process
(``time.process_time``: on a shared machine the wall time measures the other jobs too); the
wall times are printed beside them.

Run: python benchmarks/bench_knn.py [--n 200000] [--n-small 25000] [--peer-full]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.metrics import mutual_info_score

import infocontrol as ic
from infocontrol.testing import DisplacementSystem

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.naive import ross_mutual_information  # noqa: E402


def peer(obs, actions, nxt, categorical, k):
    """Ross's estimate by scikit-learn's algorithm per category group, weighted by size."""
    cont = np.setdiff1d(np.arange(obs.shape[1]), categorical)
    x, delta = obs[:, cont], nxt[:, cont] - obs[:, cont]
    z = np.hstack([x / x.std(axis=0), delta / delta.std(axis=0)])
    groups = np.unique(np.c_[obs[:, categorical], nxt[:, categorical]], axis=0, return_inverse=True)
    codes = groups[1].reshape(-1)
    total = mutual_info_score(codes, actions)  # the discrete part, plug-in
    for g in np.unique(codes):
        mask = codes == g
        labels = actions[mask]
        if np.unique(labels).size > 1:
            total += mask.sum() / len(actions) * ross_mutual_information(z[mask], labels, k=k)
    return total


def timed(fn):
    """(CPU seconds, value); the wall seconds are printed."""
    t0, w0 = time.process_time(), time.perf_counter()
    value = fn()
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    print(f"    ({cpu:.2f} s CPU, {wall:.2f} s wall)", flush=True)
    return cpu, value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200_000)
    parser.add_argument("--n-small", type=int, default=25_000)
    parser.add_argument("--k", type=int, default=3)
    parser.add_argument("--peer-full", action="store_true", help="time the peer at n too")
    args = parser.parse_args()

    system = DisplacementSystem.paper_like()
    obs, actions, nxt = system.sample(args.n, rng=0)
    cat = system.categorical
    ours = lambda o, a, x: ic.knn_control_information(o, a, x, k=args.k, categorical=cat, rng=0)  # noqa: E731
    ours(obs[:2000], actions[:2000], nxt[:2000])  # compile the kernels (cached afterwards)

    rows = []
    for n in (args.n_small, 2 * args.n_small):
        t_ours, v_ours = timed(lambda n=n: ours(obs[:n], actions[:n], nxt[:n]).expected)
        t_peer, v_peer = timed(lambda n=n: peer(obs[:n], actions[:n], nxt[:n], cat, args.k))
        rows.append((n, t_ours, t_peer, v_ours, v_peer))
        print(
            f"n = {n:>7,}: ours {t_ours:6.2f} s (M = {v_ours:.4f}), peer {t_peer:6.2f} s "
            f"(Ross I(A; S, S') = {v_peer:.4f}): {t_peer / t_ours:.1f}x",
            flush=True,
        )
    t_full, v_full = timed(lambda: ours(obs, actions, nxt).expected)
    (n1, _, p1, _, _), (n2, _, p2, _, _) = rows
    exponent = math.log(p2 / p1) / math.log(n2 / n1)
    peer_full = p2 * (args.n / n2) ** exponent
    truth, se = system.exact_control_information(2 * 10**6, rng=1)
    print(f"n = {args.n:>7,}: ours {t_full:6.2f} s "
          f"(M = {v_full:.4f}; exact {truth:.4f} ± {se:.4f})")  # fmt: skip
    how = f"extrapolated to n = {args.n:,} (time ~ n^{exponent:.2f} from the two subsamples)"
    if args.peer_full:
        print(f"peer {how}: {peer_full:.0f} s")
        peer_full, v_peer = timed(lambda: peer(obs, actions, nxt, cat, args.k))
        how = f"measured at n = {args.n:,} (Ross I(A; S, S') = {v_peer:.4f})"
    print(
        f"peer {how}: {peer_full:.0f} s -> ratio {peer_full / t_full:.1f}x (goal >= 10x: "
        f"{'met' if peer_full / t_full >= 10 else 'NOT met'})"
    )
    print(f"60 s goal at n = {args.n:,} on one core: {'met' if t_full <= 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
