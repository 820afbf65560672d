"""Speed of the estimators, as ratios against their peers measured in the same run.

1. control_information (plug-in) on 2*10^5 transitions over 10^4 states and 17 actions, against
   the per-state Python loop over sklearn.metrics.mutual_info_score a user would write
   (goal: >= 100x, same value to 1e-9).
2. mutual_information (plug-in) on 2*10^5 labels (10^4 x 30 values) against mutual_info_score
   (goal: >= 10x).
3. The time of every estimator and correction on the same data.

Run: python benchmarks/bench_estimators.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.metrics import mutual_info_score

import infocontrol as ic


def best_time(fn, repeat):
    """Minimum wall time of ``repeat`` calls (after one warm-up call that also JIT-compiles)."""
    result = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def per_state_loop(s, a, sp):
    """What a user writes without infocontrol: group by state, mutual_info_score per state."""
    order = np.argsort(s, kind="stable")
    s_sorted = s[order]
    starts = np.flatnonzero(np.r_[True, s_sorted[1:] != s_sorted[:-1]])
    ends = np.r_[starts[1:], s.size]
    total = 0.0
    for lo, hi in zip(starts, ends, strict=True):
        idx = order[lo:hi]
        total += (hi - lo) / s.size * mutual_info_score(a[idx], sp[idx])
    return total


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeat = 2 if args.quick else 5

    rng = np.random.default_rng(0)
    n, n_states, n_actions = 200_000, 10_000, 17
    s = rng.integers(0, n_states, n)
    a = rng.integers(0, n_actions, n)
    # Each action moves by a typical offset with some noise: MI well above 0, overlaps.
    sp = (s + 7 * (a % 5) + rng.integers(0, 4, n) * (a % 3)) % n_states

    print(f"== control_information: {n} transitions, {n_states} states, {n_actions} actions ==")
    t_ic, ci = best_time(lambda: ic.control_information(s, a, sp), repeat)
    t0 = time.perf_counter()
    loop_value = per_state_loop(s, a, sp)
    t_loop = time.perf_counter() - t0
    print(f"infocontrol          {t_ic * 1e3:9.1f} ms   expected = {ci.expected:.12f}")
    print(f"loop over sklearn    {t_loop * 1e3:9.1f} ms   expected = {loop_value:.12f}")
    print(
        f"ratio                {t_loop / t_ic:9.0f} x   |difference| = "
        f"{abs(ci.expected - loop_value):.1e}"
    )

    x = rng.integers(0, 10_000, n)
    y = (x + rng.integers(0, 30, n)) % 30
    print(f"\n== mutual_information: {n} labels, 10^4 x 30 values ==")
    t_mi, v_mi = best_time(lambda: ic.mutual_information(x, y), repeat)
    t_sk, v_sk = best_time(lambda: mutual_info_score(x, y), repeat)
    print(f"infocontrol          {t_mi * 1e3:9.2f} ms   MI = {v_mi:.12f}")
    print(f"sklearn              {t_sk * 1e3:9.2f} ms   MI = {v_sk:.12f}")
    print(f"ratio                {t_sk / t_mi:9.1f} x   |difference| = {abs(v_mi - v_sk):.1e}")

    counts = np.bincount(x, minlength=10_000)
    print("\n== each estimator (ms) ==")
    print(f"{'estimator':14s} {'entropy K=1e4':>14s} {'MI 2e5':>10s} {'control 2e5':>12s}")
    for est in ic.ENTROPY_ESTIMATORS:
        t_h, _ = best_time(lambda est=est: ic.entropy(counts, estimator=est), repeat)
        t_m, _ = best_time(lambda est=est: ic.mutual_information(x, y, estimator=est), repeat)
        t_c, _ = best_time(
            lambda est=est: ic.control_information(s, a, sp, estimator=est), min(repeat, 2)
        )
        print(f"{est:14s} {t_h * 1e3:14.3f} {t_m * 1e3:10.2f} {t_c * 1e3:12.1f}")
    print("\n== corrections, plug-in (ms) ==")
    print(f"{'correction':14s} {'MI 2e5':>10s} {'control 2e5':>12s}")
    for corr in ic.MI_CORRECTIONS:
        t_m, _ = best_time(lambda corr=corr: ic.mutual_information(x, y, correction=corr, rng=0), 1)
        t_c, _ = best_time(
            lambda corr=corr: ic.control_information(s, a, sp, correction=corr, rng=0), 1
        )
        print(f"{corr:14s} {t_m * 1e3:10.1f} {t_c * 1e3:12.1f}")
    t_b, _ = best_time(lambda: ic.control_information(s, a, sp, n_bootstrap=100, rng=0), 1)
    t_e, _ = best_time(lambda: ic.empowerment(s, a, sp), 1)
    print(f"\ncontrol_information, n_bootstrap=100: {t_b * 1e3:9.1f} ms")
    print(f"empowerment (Blahut-Arimoto per state): {t_e * 1e3:9.1f} ms")


if __name__ == "__main__":
    main()
