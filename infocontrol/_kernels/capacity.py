"""Blahut-Arimoto channel capacity, for one channel and for every state of an MDP (private)."""

import math

import numpy as np
from numba import njit

from infocontrol._kernels import JIT


@njit(**JIT)
def _divergences(P, p_in, q, d):
    """q = p_in P; d[x] = D(P[x] || q) in nats."""
    n_in, n_out = P.shape
    for y in range(n_out):
        q[y] = 0.0
    for x in range(n_in):
        for y in range(n_out):
            q[y] += p_in[x] * P[x, y]
    for x in range(n_in):
        acc = 0.0
        for y in range(n_out):
            pxy = P[x, y]
            if pxy > 0.0:
                acc += pxy * math.log(pxy / q[y])
        d[x] = acc


@njit(**JIT)
def blahut_arimoto(P, tol, max_iter):
    """Capacity (nats) of P[x, y] = p(y|x), the maximising p(x) and the iterations used.

    Stops when the upper bound max_x D(P[x] || q) and the lower bound ln sum_x p(x) e^D(x) are
    within ``tol`` (Blahut 1972); the returned capacity is the lower bound. A negative iteration
    count means max_iter was reached first.

    The update p <- p exp(mu D) / Z uses an adaptive step mu >= 1 (accelerated Blahut-Arimoto,
    Matz & Duhamel 2004): a step is kept only if the mutual information it reaches is at least the
    current lower bound, which the plain step (mu = 1) always achieves; otherwise mu resets to 1.
    This keeps the bounds valid and typically needs several times fewer iterations.
    """
    n_in, n_out = P.shape
    p_in = np.full(n_in, 1.0 / n_in)
    q = np.empty(n_out)
    d = np.empty(n_in)
    trial = np.empty(n_in)
    d_trial = np.empty(n_in)
    q_trial = np.empty(n_out)
    _divergences(P, p_in, q, d)
    mu = 1.0
    lower = 0.0
    for it in range(max_iter):
        top = d.max()
        # Shift by the largest divergence so exp() cannot overflow.
        z = 0.0
        for x in range(n_in):
            z += p_in[x] * math.exp(d[x] - top)
        lower = top + math.log(z)
        if top - lower < tol:
            return lower, p_in, it + 1
        while True:
            z_trial = 0.0
            for x in range(n_in):
                trial[x] = p_in[x] * math.exp(mu * (d[x] - top))
                z_trial += trial[x]
            for x in range(n_in):
                trial[x] /= z_trial
            _divergences(P, trial, q_trial, d_trial)
            mi = 0.0
            for x in range(n_in):
                mi += trial[x] * d_trial[x]
            if mu == 1.0 or mi >= lower:
                break
            mu = 1.0
        if mi >= lower:
            mu = min(2.0 * mu, 1024.0)
        for x in range(n_in):
            p_in[x] = trial[x]
            d[x] = d_trial[x]
    return lower, p_in, -max_iter


@njit(**JIT)
def per_state_capacity(offsets, actions, next_states, n_next, tol, max_iter):
    """Empowerment of every state: capacity of the estimated p(s'|s, a) over the actions seen.

    Returns capacity, H(S') and H(S'|A) under the capacity-achieving action distribution, actions
    seen, next states seen, (action, next state) pairs seen, and the number of states whose
    iteration hit max_iter.
    """
    n_states = offsets.size - 1
    cap = np.full(n_states, np.nan)
    h = np.full(n_states, np.nan)
    hc = np.full(n_states, np.nan)
    n_act = np.zeros(n_states, dtype=np.int64)
    n_nxt = np.zeros(n_states, dtype=np.int64)
    n_pairs = np.zeros(n_states, dtype=np.int64)
    unconverged = 0
    for s in range(n_states):
        lo = offsets[s]
        hi = offsets[s + 1]
        n = hi - lo
        if n == 0:
            continue
        nxt = np.sort(next_states[lo:hi])
        uniq = np.empty(n, dtype=np.int64)
        k = 0
        for i in range(n):
            if k == 0 or uniq[k - 1] != nxt[i]:
                uniq[k] = nxt[i]
                k += 1
        uniq = uniq[:k]
        keys = np.empty(n, dtype=np.int64)
        for i in range(n):
            keys[i] = actions[lo + i] * n_next + next_states[lo + i]
        pk = np.sort(keys)
        acts = 1
        for i in range(1, n):
            if pk[i] // n_next != pk[i - 1] // n_next:
                acts += 1
        P = np.zeros((acts, k))
        row = -1
        prev_a = -1
        counts_row = np.zeros(acts)
        pairs = 0
        for i in range(n):
            a = pk[i] // n_next
            if a != prev_a:
                row += 1
                prev_a = a
            if i == 0 or pk[i] != pk[i - 1]:
                pairs += 1
            P[row, np.searchsorted(uniq, pk[i] - a * n_next)] += 1.0
            counts_row[row] += 1.0
        for r in range(acts):
            for c in range(k):
                P[r, c] /= counts_row[r]
        c_s, p_in, its = blahut_arimoto(P, tol, max_iter)
        if its < 0:
            unconverged += 1
        cap[s] = c_s
        q = np.zeros(k)
        cond = 0.0
        for r in range(acts):
            hr = 0.0
            for c in range(k):
                q[c] += p_in[r] * P[r, c]
                if P[r, c] > 0.0:
                    hr -= P[r, c] * math.log(P[r, c])
            cond += p_in[r] * hr
        hq = 0.0
        for c in range(k):
            if q[c] > 0.0:
                hq -= q[c] * math.log(q[c])
        h[s] = hq
        hc[s] = cond
        n_act[s] = acts
        n_nxt[s] = k
        n_pairs[s] = pairs
    return cap, h, hc, n_act, n_nxt, n_pairs, unconverged
