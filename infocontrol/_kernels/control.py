"""Per-state entropies of an MDP's transitions in one pass (numba kernels, private).

Samples are grouped by state with a counting sort (O(N + n_states)); within a state the (action,
next state) keys are sorted, which gives every (state, action) histogram and the state's
next-state histogram without a Python loop or a dictionary. Memory is linear in the samples.
"""

import math

import numpy as np
from numba import njit

from infocontrol._kernels import JIT
from infocontrol._kernels.entropy import bayes_count, entropy_of_cached, new_cache


@njit(**JIT)
def group_by_state(states, n_states):
    """Counting sort: (order, offsets) with states[order[offsets[s]:offsets[s+1]]] == s."""
    counts = np.zeros(n_states + 1, dtype=np.int64)
    for i in range(states.size):
        counts[states[i] + 1] += 1
    offsets = np.cumsum(counts)
    cursor = offsets[:-1].copy()
    order = np.empty(states.size, dtype=np.int64)
    for i in range(states.size):
        s = states[i]
        order[cursor[s]] = i
        cursor[s] += 1
    return order, offsets


@njit(**JIT)
def sort_small(values):
    """Sort in place: insertion sort for the short segments of one state, else quicksort."""
    n = values.size
    if n > 24:
        values.sort()
        return
    for i in range(1, n):
        v = values[i]
        j = i - 1
        while j >= 0 and values[j] > v:
            values[j + 1] = values[j]
            j -= 1
        values[j + 1] = v


@njit(**JIT)
def _runs(sorted_keys, out_counts):
    """Run lengths of a sorted array into out_counts; return the number of runs."""
    m = 0
    for i in range(sorted_keys.size):
        if i > 0 and sorted_keys[i] == sorted_keys[i - 1]:
            out_counts[m - 1] += 1
        else:
            out_counts[m] = 1
            m += 1
    return m


@njit(**JIT)
def per_state_entropies(offsets, actions, next_states, n_next, code, policy, want_bayes):
    """For each state: H(S'|s), H(S'|A, s), actions seen, next states seen, (state, action) pairs.

    ``actions`` and ``next_states`` are sorted by state (segments given by ``offsets``).
    ``policy`` of shape (n_states, n_actions) replaces the empirical P(a|s) when it has rows;
    then H(S'|s) is the plug-in entropy of the policy's mixture of the estimated p(s'|s, a),
    renormalised over the actions seen in s (the policy mass they carry is returned as coverage).
    With ``want_bayes`` the Panzeri-Treves relevant-bin counts are returned as well:
    R_s of the state's next-state histogram and sum_a (R_sa - 1).
    """
    n_states = offsets.size - 1
    h = np.full(n_states, np.nan)
    hc = np.full(n_states, np.nan)
    n_act = np.zeros(n_states, dtype=np.int64)
    n_nxt = np.zeros(n_states, dtype=np.int64)
    n_pairs = np.zeros(n_states, dtype=np.int64)
    coverage = np.full(n_states, np.nan)
    r_state = np.zeros(n_states)
    r_pairs = np.zeros(n_states)
    use_policy = policy.shape[0] > 0
    max_seg = 0
    for s in range(n_states):
        max_seg = max(max_seg, offsets[s + 1] - offsets[s])
    buf = np.empty(max_seg, dtype=np.int64)
    keys = np.empty(max_seg, dtype=np.int64)
    nxt_buf = np.empty(max_seg, dtype=np.int64)
    cache = new_cache()
    for s in range(n_states):
        lo = offsets[s]
        hi = offsets[s + 1]
        n = hi - lo
        if n == 0:
            continue
        nxt = nxt_buf[:n]
        nxt[:] = next_states[lo:hi]
        sort_small(nxt)
        k = _runs(nxt, buf)
        n_nxt[s] = k
        K = float(k)
        for i in range(n):
            keys[i] = actions[lo + i] * n_next + next_states[lo + i]
        pk = keys[:n]
        sort_small(pk)
        if want_bayes:
            r_state[s] = bayes_count(buf[:k], K)
        if not use_policy:
            h[s] = entropy_of_cached(buf[:k], code, K, cache)
        # Walk the (action, next state) runs; an action block closes when the action changes.
        cond = 0.0
        mass = 0.0
        acts = 0
        pairs = 0
        i = 0
        while i < n:
            a = pk[i] // n_next
            j = i
            m = 0
            while j < n and pk[j] // n_next == a:
                if j > i and pk[j] == pk[j - 1]:
                    buf[m - 1] += 1
                else:
                    buf[m] = 1
                    m += 1
                j += 1
            n_a = j - i
            acts += 1
            pairs += m
            h_a = entropy_of_cached(buf[:m], code, K, cache)
            if want_bayes:
                r_pairs[s] += bayes_count(buf[:m], K) - 1.0
            if use_policy:
                w = policy[s, a]
                cond += w * h_a
                mass += w
            else:
                cond += (n_a / n) * h_a
            i = j
        n_act[s] = acts
        n_pairs[s] = pairs
        if use_policy:
            coverage[s] = mass
            if mass > 0.0:
                hc[s] = cond / mass
                h[s] = _policy_mixture_entropy(pk, n_next, nxt, policy[s], mass)
            else:
                hc[s] = np.nan
                h[s] = np.nan
        else:
            hc[s] = cond
    return h, hc, n_act, n_nxt, n_pairs, coverage, r_state, r_pairs


@njit(**JIT)
def _policy_mixture_entropy(pk, n_next, nxt_sorted, pol, mass):
    """Plug-in entropy of sum_a pol[a]/mass * p(s'|a) from sorted (action, next) keys."""
    # Unique next states of the state, for an index by binary search.
    uniq = np.empty(nxt_sorted.size, dtype=np.int64)
    u = 0
    for i in range(nxt_sorted.size):
        if u == 0 or uniq[u - 1] != nxt_sorted[i]:
            uniq[u] = nxt_sorted[i]
            u += 1
    uniq = uniq[:u]
    mix = np.zeros(u)
    n = pk.size
    i = 0
    while i < n:
        a = pk[i] // n_next
        j = i
        while j < n and pk[j] // n_next == a:
            j += 1
        w = pol[a] / mass
        if w > 0.0:
            n_a = j - i
            for r in range(i, j):
                idx = np.searchsorted(uniq, pk[r] - a * n_next)
                mix[idx] += w / n_a
        i = j
    h = 0.0
    for q in range(u):
        if mix[q] > 0.0:
            h -= mix[q] * math.log(mix[q])
    return h


@njit(**JIT)
def shuffle_within_groups(offsets, values, uniforms):
    """Fisher-Yates permutation of ``values`` inside every segment, driven by given uniforms."""
    out = values.copy()
    for g in range(offsets.size - 1):
        lo = offsets[g]
        hi = offsets[g + 1]
        for i in range(hi - 1, lo, -1):
            j = lo + int(uniforms[i] * (i - lo + 1))
            if j > i:
                j = i
            tmp = out[i]
            out[i] = out[j]
            out[j] = tmp
    return out


@njit(**JIT)
def split_groups(offsets, order_within, n_parts):
    """Refine each segment into ``n_parts`` parts: returns (permutation, part offsets).

    ``order_within`` is a random permutation inside every segment (from shuffle_within_groups of
    arange); sample at position r of a segment goes to part r % n_parts, so parts differ in size
    by at most one.
    """
    n_groups = offsets.size - 1
    new_offsets = np.zeros(n_groups * n_parts + 1, dtype=np.int64)
    perm = np.empty(order_within.size, dtype=np.int64)
    pos = 0
    for g in range(n_groups):
        lo = offsets[g]
        hi = offsets[g + 1]
        for p in range(n_parts):
            for r in range(lo + p, hi, n_parts):
                perm[pos] = order_within[r]
                pos += 1
            new_offsets[g * n_parts + p + 1] = pos
    return perm, new_offsets


@njit(**JIT)
def histogram_rows(keys_sorted, n_cols):
    """CSR of the histograms of sorted keys row * n_cols + col: (counts, row offsets) per row id.

    Returns counts (positive), offsets over rows 0..max_row and the number of rows.
    """
    n = keys_sorted.size
    n_rows = keys_sorted[n - 1] // n_cols + 1
    counts = np.empty(n, dtype=np.int64)
    offsets = np.zeros(n_rows + 1, dtype=np.int64)
    m = 0
    for i in range(n):
        if i > 0 and keys_sorted[i] == keys_sorted[i - 1]:
            counts[m - 1] += 1
        else:
            counts[m] = 1
            m += 1
            offsets[keys_sorted[i] // n_cols + 1] += 1
    for r in range(n_rows):
        offsets[r + 1] += offsets[r]
    return counts[:m], offsets


@njit(**JIT)
def dense_rows_to_csr(table):
    """(n_rows, n_cols) int64 table -> CSR (positive counts, offsets)."""
    n_rows, n_cols = table.shape
    nnz = 0
    for r in range(n_rows):
        for c in range(n_cols):
            if table[r, c] > 0:
                nnz += 1
    counts = np.empty(nnz, dtype=np.int64)
    offsets = np.zeros(n_rows + 1, dtype=np.int64)
    m = 0
    for r in range(n_rows):
        for c in range(n_cols):
            v = table[r, c]
            if v > 0:
                counts[m] = v
                m += 1
        offsets[r + 1] = m
    return counts, offsets
