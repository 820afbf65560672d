"""Entropy estimators on histograms (numba kernels, private).

Every kernel takes a 1-D int64 array of strictly positive counts (the wrappers drop empty bins)
and, where the estimator needs it, the alphabet size ``K`` as a float. No validation happens here.
Estimator codes are the positions in ``infocontrol.estimators.ENTROPY_ESTIMATORS``.
"""

import math

import numpy as np
from numba import njit, types
from numba.typed import Dict

from infocontrol._kernels import JIT

PLUGIN, MILLER_MADOW, JACKKNIFE, GRASSBERGER, CHAO_SHEN, NSB, SHRINKAGE = range(7)

_EULER = 0.5772156649015329


# --- special functions (numba has lgamma but neither digamma nor trigamma) -------------------


@njit(**JIT)
def _digamma(x):
    result = 0.0
    while x < 10.0:
        result -= 1.0 / x
        x += 1.0
    inv = 1.0 / x
    inv2 = inv * inv
    # Asymptotic series; at x >= 10 the first omitted term is below 1e-16.
    series = inv2 * (
        1.0 / 12 - inv2 * (1.0 / 120 - inv2 * (1.0 / 252 - inv2 * (1.0 / 240 - inv2 * (1.0 / 132))))
    )
    return result + math.log(x) - 0.5 * inv - series


@njit(**JIT)
def _trigamma(x):
    result = 0.0
    while x < 10.0:
        result += 1.0 / (x * x)
        x += 1.0
    inv = 1.0 / x
    inv2 = inv * inv
    series = (
        inv
        + 0.5 * inv2
        + inv
        * inv2
        * (1.0 / 6 - inv2 * (1.0 / 30 - inv2 * (1.0 / 42 - inv2 * (1.0 / 30 - inv2 * 5.0 / 66))))
    )
    return result + series


@njit(**JIT)
def _stirling_tail(x):
    inv = 1.0 / x
    inv2 = inv * inv
    return inv * (1.0 / 12 - inv2 * (1.0 / 360 - inv2 * (1.0 / 1260 - inv2 / 1680)))


@njit(**JIT)
def _lgamma_ratio(a, n):
    """log Gamma(a + n) - log Gamma(a) without the cancellation of two huge lgamma values."""
    if n == 0.0:
        return 0.0
    if a < 20.0:
        return math.lgamma(a + n) - math.lgamma(a)
    return (
        (a - 0.5) * math.log1p(n / a)
        + n * math.log(a + n)
        - n
        + _stirling_tail(a + n)
        - _stirling_tail(a)
    )


@njit(**JIT)
def _dxi_dbeta(beta, K):
    """d/dbeta of the prior expected entropy xi(beta) = psi(K beta + 1) - psi(beta + 1)."""
    if beta < 20.0:
        return K * _trigamma(K * beta + 1.0) - _trigamma(beta + 1.0)
    # Both trigamma terms are ~1/beta: expand their difference to avoid the cancellation.
    ib = 1.0 / beta
    ik = 1.0 / K
    ib2 = ib * ib
    return ib2 * (
        0.5 * (1.0 - ik)
        - ib * (1.0 - ik**2) / 6.0
        + ib2 * ib * (1.0 - ik**4) / 30.0
        - ib2 * ib2 * ib * (1.0 - ik**6) / 42.0
        + ib2 * ib2 * ib2 * ib * (1.0 - ik**8) / 30.0
    )


@njit(**JIT)
def grassberger_g(n):
    """G(n) = psi(n) + 0.5 (-1)^n [psi((n+1)/2) - psi(n/2)] (Grassberger 2003, eq. 35)."""
    sign = 1.0 if n % 2 == 0 else -1.0
    return _digamma(n) + 0.5 * sign * (_digamma((n + 1.0) / 2.0) - _digamma(n / 2.0))


# --- estimators on one histogram ---------------------------------------------------------------


@njit(**JIT)
def _sum_nlogn(c):
    s = 0.0
    for i in range(c.size):
        v = float(c[i])
        if v > 1.0:
            s += v * math.log(v)
    return s


@njit(**JIT)
def plugin(c):
    n = 0.0
    for i in range(c.size):
        n += c[i]
    if n <= 1.0:
        return 0.0
    h = 0.0
    for i in range(c.size):
        p = c[i] / n
        h -= p * math.log(p)
    return h


@njit(**JIT)
def miller_madow(c):
    n = 0.0
    for i in range(c.size):
        n += c[i]
    return plugin(c) + (c.size - 1) / (2.0 * n)


# Above this total the jackknife uses its cancellation-free form. The original form below it is
# kept bit for bit (its rounding error grows as ~3e-17 N: 4e-11 at 2**16, 0.2 nats at 2**51).
JACKKNIFE_EXACT_ABOVE = 65536.0


@njit(**JIT)
def _jackknife_large(c, n):
    """N H - (N-1)/N sum_i n_i H_(-i) written as H - (N-1) mean_i(H_(-i) - H), with
    H_(-i) - H = log1p(-1/N) + e_i / (N - 1), e_i = -(n_i - 1) log1p(-1/n_i): no difference of
    two numbers of size N H is ever formed (accurate to a few ulps up to N = 2**53)."""
    h = 0.0
    spread = 0.0
    for i in range(c.size):
        v = float(c[i])
        p = v / n
        h -= p * math.log(p)
        if v > 1.0:
            spread -= p * (v - 1.0) * math.log1p(-1.0 / v)
    return h - ((n - 1.0) * math.log1p(-1.0 / n) + spread)


@njit(**JIT)
def jackknife(c):
    n = 0.0
    for i in range(c.size):
        n += c[i]
    if n <= 1.0:
        return 0.0
    if n > JACKKNIFE_EXACT_ABOVE:
        return _jackknife_large(c, n)
    s = _sum_nlogn(c)
    h = math.log(n) - s / n
    # All n_i samples of a bin leave the same histogram behind: one leave-one-out per bin.
    mean_loo = 0.0
    for i in range(c.size):
        v = float(c[i])
        s_minus = s - (v * math.log(v) if v > 1.0 else 0.0)
        if v > 2.0:
            s_minus += (v - 1.0) * math.log(v - 1.0)
        h_loo = math.log(n - 1.0) - s_minus / (n - 1.0)
        mean_loo += v * h_loo
    mean_loo /= n
    return n * h - (n - 1.0) * mean_loo


@njit(**JIT)
def grassberger(c):
    n = 0.0
    acc = 0.0
    for i in range(c.size):
        v = float(c[i])
        n += v
        acc += v * grassberger_g(v)
    return math.log(n) - acc / n


@njit(**JIT)
def chao_shen(c):
    n = 0.0
    f1 = 0.0
    for i in range(c.size):
        n += c[i]
        if c[i] == 1:
            f1 += 1.0
    if f1 == n:  # all singletons: coverage would be 0 (the usual fix, as in R's entropy)
        f1 = n - 1.0
    coverage = 1.0 - f1 / n
    h = 0.0
    for i in range(c.size):
        pa = coverage * c[i] / n
        if pa <= 0.0:
            continue
        denom = 1.0 - (1.0 - pa) ** n
        h -= pa * math.log(pa) / denom
    return h


@njit(**JIT)
def shrinkage(c, K):
    n = 0.0
    for i in range(c.size):
        n += c[i]
    target = 1.0 / K
    sum_p2 = 0.0
    dist2 = (K - c.size) * target * target
    for i in range(c.size):
        p = c[i] / n
        sum_p2 += p * p
        dist2 += (target - p) ** 2
    if n <= 1.0 or dist2 <= 0.0:
        lam = 1.0
    else:
        lam = (1.0 - sum_p2) / ((n - 1.0) * dist2)
        lam = min(1.0, max(0.0, lam))
    h = 0.0
    for i in range(c.size):
        p = lam * target + (1.0 - lam) * c[i] / n
        if p > 0.0:
            h -= p * math.log(p)
    p0 = lam * target
    if p0 > 0.0:
        h -= (K - c.size) * p0 * math.log(p0)
    return h


# --- NSB -----------------------------------------------------------------------------------------

# Gauss-Legendre nodes and weights on [-1, 1] (16 points), computed once at import.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@njit(**JIT)
def _nsb_log_weight_and_mean(t, values, mult, n, K, k_seen):
    """log of the NSB integrand at beta = exp(t) (posterior x prior x Jacobian) and E[H | beta]."""
    beta = math.exp(t)
    kb = K * beta
    log_ev = -_lgamma_ratio(kb, n)
    mean_h = _digamma(n + kb + 1.0)
    for j in range(values.size):
        v = values[j]
        log_ev += mult[j] * _lgamma_ratio(beta, v)
        mean_h -= mult[j] * (v + beta) / (n + kb) * _digamma(v + beta + 1.0)
    mean_h -= (K - k_seen) * beta / (n + kb) * _digamma(beta + 1.0)
    return log_ev + math.log(_dxi_dbeta(beta, K)) + t, mean_h


@njit(**JIT)
def _nsb_quadrature(lo, hi, n_panels, values, mult, n, K, k_seen, ts, logw, means):
    """Composite Gauss-Legendre nodes on [lo, hi]: fill ts, logw, means; return max log weight."""
    width = (hi - lo) / n_panels
    best = -np.inf
    idx = 0
    for p in range(n_panels):
        mid = lo + (p + 0.5) * width
        for q in range(_GL_X.size):
            t = mid + 0.5 * width * _GL_X[q]
            lw, m = _nsb_log_weight_and_mean(t, values, mult, n, K, k_seen)
            ts[idx] = t
            logw[idx] = lw + math.log(0.5 * width * _GL_W[q])
            means[idx] = m
            if lw > best:
                best = lw
            idx += 1
    return best


@njit(**JIT)
def _bracket(ts, logw_density, top, drop):
    """Smallest [ts[i-1], ts[j+1]] holding every node whose log density exceeds top - drop."""
    first = -1
    last = -1
    for i in range(ts.size):
        if logw_density[i] > top - drop:
            if first < 0:
                first = i
            last = i
    lo = ts[max(first - 1, 0)]
    hi = ts[min(last + 1, ts.size - 1)]
    return lo, hi


@njit(**JIT)
def nsb(c, K):
    """Posterior mean entropy under the NSB prior (Dirichlet mixture flat in expected entropy).

    Integrates over t = log(beta) in three stages: a coarse grid locates the posterior mass,
    then two rounds of composite Gauss-Legendre quadrature on the shrinking bracket that holds
    all nodes within exp(-40) of the peak. Everything is in log space, normalised by the peak.
    """
    n = 0.0
    for i in range(c.size):
        n += c[i]
    if K <= 1.0 or n == 0.0:
        return 0.0
    # Group bins by count value: the integrand depends on the counts only through this table.
    srt = np.sort(c)
    values = np.empty(srt.size, dtype=np.float64)
    mult = np.empty(srt.size, dtype=np.float64)
    m = 0
    for i in range(srt.size):
        if m > 0 and values[m - 1] == srt[i]:
            mult[m - 1] += 1.0
        else:
            values[m] = srt[i]
            mult[m] = 1.0
            m += 1
    values = values[:m]
    mult = mult[:m]
    k_seen = float(c.size)

    # beta from 1e-10/K (xi ~ 1e-10) to 1e10 (xi within 1e-10 of log K): the prior mass outside
    # is negligible.
    t_lo = math.log(1e-10 / K)
    t_hi = math.log(1e10)
    n_grid = 160
    ts = np.empty(n_grid)
    lw = np.empty(n_grid)
    for i in range(n_grid):
        ts[i] = t_lo + (t_hi - t_lo) * i / (n_grid - 1)
        lw[i], _ = _nsb_log_weight_and_mean(ts[i], values, mult, n, K, k_seen)
    top = lw.max()
    lo, hi = _bracket(ts, lw, top, 40.0)

    n_panels = 8
    size = n_panels * _GL_X.size
    qt = np.empty(size)
    qlw = np.empty(size)
    qm = np.empty(size)
    dens = np.empty(size)
    for _stage in range(2):
        _nsb_quadrature(lo, hi, n_panels, values, mult, n, K, k_seen, qt, qlw, qm)
        # Density at the nodes (without the quadrature weight) decides the next bracket.
        width = (hi - lo) / n_panels
        for q in range(size):
            dens[q] = qlw[q] - math.log(0.5 * width * _GL_W[q % _GL_X.size])
        top = max(top, dens.max())
        new_lo, new_hi = _bracket(qt, dens, top, 40.0)
        new_lo = max(lo, new_lo - width / _GL_X.size)
        new_hi = min(hi, new_hi + width / _GL_X.size)
        lo, hi = new_lo, new_hi
    _nsb_quadrature(lo, hi, n_panels, values, mult, n, K, k_seen, qt, qlw, qm)
    peak = qlw.max()
    num = 0.0
    den = 0.0
    for q in range(size):
        w = math.exp(qlw[q] - peak)
        num += w * qm[q]
        den += w
    return num / den


# --- dispatch -------------------------------------------------------------------------------


@njit(**JIT)
def entropy_of(c, code, K):
    """Entropy of histogram ``c`` (positive counts) by estimator ``code``; K for nsb/shrinkage."""
    if c.size == 0:
        return 0.0
    if code == PLUGIN:
        return plugin(c)
    if code == MILLER_MADOW:
        return miller_madow(c)
    if code == JACKKNIFE:
        return jackknife(c)
    if code == GRASSBERGER:
        return grassberger(c)
    if code == CHAO_SHEN:
        return chao_shen(c)
    if code == NSB:
        return nsb(c, K)
    return shrinkage(c, K)


@njit(**JIT)
def grouped_entropy(counts, offsets, code, alphabet):
    """Entropy of each histogram counts[offsets[g]:offsets[g+1]] with alphabet size alphabet[g]."""
    n_groups = offsets.size - 1
    out = np.zeros(n_groups)
    for g in range(n_groups):
        out[g] = entropy_of(counts[offsets[g] : offsets[g + 1]], code, alphabet[g])
    return out


@njit(**JIT)
def _expected_occupied(c, n, R):
    total = 0.0
    for i in range(c.size):
        p = (c[i] + 1.0) / (n + R)
        total += 1.0 - math.exp(n * math.log1p(-p))
    p0 = 1.0 / (n + R)
    return total + (R - c.size) * (1.0 - math.exp(n * math.log1p(-p0)))


@njit(**JIT)
def bayes_count(c, L):
    """Number of relevant bins of a histogram, estimated from its occupancy (Panzeri-Treves).

    With R bins and posterior-mean probabilities (n_i + 1)/(N + R) (the R - K_seen unseen bins
    get 1/(N + R)), the expected number of occupied bins is sum_i [1 - (1 - p_i)^N]. The estimate
    is the largest integer R in [K_seen, L] at which this does not exceed the observed K_seen.
    """
    k_seen = float(c.size)
    n = 0.0
    for i in range(c.size):
        n += c[i]
    if k_seen >= L or k_seen <= 1.0:
        return k_seen
    if _expected_occupied(c, n, L) <= k_seen:
        return L
    lo = k_seen  # invariant: occupied(lo) <= k_seen < occupied(hi)
    hi = L
    while hi - lo > 1.0:
        mid = math.floor(0.5 * (lo + hi))
        if _expected_occupied(c, n, mid) <= k_seen:
            lo = mid
        else:
            hi = mid
    return lo


@njit(**JIT)
def grouped_bayes_count(counts, offsets, L):
    """bayes_count of each histogram counts[offsets[g]:offsets[g+1]] (0 for an empty one)."""
    n_groups = offsets.size - 1
    out = np.zeros(n_groups)
    for g in range(n_groups):
        if offsets[g + 1] > offsets[g]:
            out[g] = bayes_count(counts[offsets[g] : offsets[g + 1]], L)
    return out


_XLOGX_TABLE = 4096


@njit(**JIT)
def plugin_mi_from_table(joint, n_rows, n_cols):
    """Plug-in I(row; col) in nats from a flat dense joint count table of shape (rows, cols).

    Uses sum n log n over cells and marginals with a small table of c log c: counts are small
    integers, so a lookup replaces most logarithms.
    """
    table = np.empty(_XLOGX_TABLE)
    table[0] = 0.0
    for c in range(1, _XLOGX_TABLE):
        table[c] = c * math.log(c)
    row = np.zeros(n_rows, dtype=np.int64)
    col = np.zeros(n_cols, dtype=np.int64)
    s_joint = 0.0
    n = 0
    for r in range(n_rows):
        base = r * n_cols
        for c in range(n_cols):
            v = joint[base + c]
            if v > 0:
                row[r] += v
                col[c] += v
                s_joint += table[v] if v < _XLOGX_TABLE else v * math.log(v)
    s_row = 0.0
    for r in range(n_rows):
        v = row[r]
        n += v
        s_row += table[v] if v < _XLOGX_TABLE else v * math.log(v)
    s_col = 0.0
    for c in range(n_cols):
        v = col[c]
        s_col += table[v] if v < _XLOGX_TABLE else v * math.log(v)
    mi = (s_joint - s_row - s_col) / n + math.log(n)
    # Rounding can leave -1e-16 where the exact value is 0; the plug-in MI is never negative.
    return max(mi, 0.0)


@njit(**JIT)
def new_cache():
    """Memo of NSB values of small histograms, keyed by small_histogram_key."""
    return Dict.empty(key_type=types.int64, value_type=types.float64)


@njit(**JIT)
def small_histogram_key(c, K):
    """An int64 naming (sorted counts, K) when N <= 20 and K < 2^22, else -1.

    Counts in ascending order are written as unary codes (c ones, then a zero): at most 2N = 40
    bits, below K in the top bits. Many (state, action) histograms share a key.
    """
    n = 0
    for i in range(c.size):
        n += c[i]
    if n > 20 or K >= 4194304.0:
        return -1
    srt = np.sort(c)
    code = 0
    for i in range(srt.size):
        for _ in range(srt[i]):
            code = (code << 1) | 1
        code <<= 1
    return (int(K) << 41) | code


@njit(**JIT)
def entropy_of_cached(c, code, K, cache):
    """entropy_of, with NSB values of small histograms memoised in ``cache``."""
    if code != NSB:
        return entropy_of(c, code, K)
    key = small_histogram_key(c, K)
    if key < 0:
        return nsb(c, K)
    if key in cache:
        return cache[key]
    value = nsb(c, K)
    cache[key] = value
    return value
