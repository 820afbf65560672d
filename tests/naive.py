"""Slow, obviously correct references that the kernels are compared against.

Each follows its formula literally: Python loops, dictionaries, scipy.special, and for NSB an
independent numerical integration over the prior expected entropy xi itself (beta(xi) found by
root finding), not over log(beta) as the kernel does.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict

import numpy as np
from scipy import integrate, optimize, special

# --- entropy estimators -----------------------------------------------------------------------


def _positive(counts):
    return [int(c) for c in counts if c > 0]


def plugin(counts):
    c = _positive(counts)
    n = sum(c)
    return -sum((v / n) * math.log(v / n) for v in c)


def miller_madow(counts):
    c = _positive(counts)
    return plugin(c) + (len(c) - 1) / (2 * sum(c))


def jackknife(counts):
    """Literal leave-one-out over every one of the N samples."""
    c = _positive(counts)
    n = sum(c)
    if n == 1:
        return 0.0
    samples = [i for i, v in enumerate(c) for _ in range(v)]
    loo = []
    for j in range(n):
        rest = Counter(samples[:j] + samples[j + 1 :])
        loo.append(plugin(list(rest.values())))
    return n * plugin(c) - (n - 1) / n * sum(loo)


def grassberger(counts):
    c = _positive(counts)
    n = sum(c)

    def G(m):
        return special.digamma(m) + 0.5 * (-1) ** m * (
            special.digamma((m + 1) / 2) - special.digamma(m / 2)
        )

    return math.log(n) - sum(v * G(v) for v in c) / n


def chao_shen(counts):
    c = _positive(counts)
    n = sum(c)
    f1 = sum(1 for v in c if v == 1)
    if f1 == n:
        f1 = n - 1
    C = 1 - f1 / n
    total = 0.0
    for v in c:
        pa = C * v / n
        total -= pa * math.log(pa) / (1 - (1 - pa) ** n)
    return total


def shrinkage(counts, K):
    c = np.array(_positive(counts), dtype=float)
    full = np.concatenate([c, np.zeros(K - c.size)])
    n = full.sum()
    p_ml = full / n
    t = np.full(K, 1.0 / K)
    if n == 1:
        lam = 1.0
    else:
        den = (n - 1) * np.sum((t - p_ml) ** 2)
        lam = 1.0 if den == 0 else min(1.0, max(0.0, (1 - np.sum(p_ml**2)) / den))
    p = lam * t + (1 - lam) * p_ml
    p = p[p > 0]
    return float(-np.sum(p * np.log(p)))


def _xi(beta, K):
    return special.digamma(K * beta + 1) - special.digamma(beta + 1)


def _beta_of_xi(xi, K):
    return optimize.brentq(lambda b: _xi(b, K) - xi, 1e-14, 1e14, xtol=1e-300, rtol=1e-15)


def nsb(counts, K):
    """NSB posterior mean of H: integral over xi in (0, ln K), the prior being flat in xi."""
    c = np.array(_positive(counts), dtype=float)
    full = np.concatenate([c, np.zeros(K - c.size)])
    n = full.sum()

    def log_evidence(beta):
        return (
            special.gammaln(K * beta)
            - special.gammaln(n + K * beta)
            + np.sum(special.gammaln(full + beta) - special.gammaln(beta))
        )

    def posterior_mean_h(beta):
        return special.digamma(n + K * beta + 1) - np.sum(
            (full + beta) / (n + K * beta) * special.digamma(full + beta + 1)
        )

    top = math.log(K)
    grid = np.linspace(1e-6 * top, top * (1 - 1e-9), 400)
    log_ev_grid = np.array([log_evidence(_beta_of_xi(x, K)) for x in grid])
    peak = log_ev_grid.max()
    xi_peak = grid[np.argmax(log_ev_grid)]

    def weight(xi):
        return math.exp(log_evidence(_beta_of_xi(xi, K)) - peak)

    opts = dict(limit=400, epsabs=0, epsrel=1e-11, points=[xi_peak])
    den = integrate.quad(weight, 0, top, **opts)[0]
    num = integrate.quad(lambda x: weight(x) * posterior_mean_h(_beta_of_xi(x, K)), 0, top, **opts)[
        0
    ]
    return num / den


def bayes_count(counts, L):
    """Largest integer R in [K_seen, L] whose expected occupancy does not exceed K_seen."""
    c = _positive(counts)
    k = len(c)
    n = sum(c)
    if k >= L or k <= 1:
        return float(k)

    def occupied(R):
        total = sum(1 - (1 - (v + 1) / (n + R)) ** n for v in c)
        return total + (R - k) * (1 - (1 - 1 / (n + R)) ** n)

    best = k
    for R in range(k, int(L) + 1):
        if occupied(R) <= k:
            best = R
    return float(best)


ESTIMATORS = {
    "plugin": lambda c, K: plugin(c),
    "miller_madow": lambda c, K: miller_madow(c),
    "jackknife": lambda c, K: jackknife(c),
    "grassberger": lambda c, K: grassberger(c),
    "chao_shen": lambda c, K: chao_shen(c),
    "nsb": nsb,
    "shrinkage": shrinkage,
}


def entropy(counts, estimator, K):
    c = _positive(counts)
    if estimator == "nsb" and K <= 1:
        return 0.0  # one possible outcome: the posterior is a point mass at H = 0
    return ESTIMATORS[estimator](c, K)


# --- paired labels and MDPs -------------------------------------------------------------------


def mutual_information(x, y, estimator="plugin"):
    """H(X) - sum_y p(y) H(X | y) with the alphabet of X = its distinct values."""
    x = list(map(int, x))
    y = list(map(int, y))
    K = len(set(x))
    h = entropy(list(Counter(x).values()), estimator, K)
    by_y = defaultdict(list)
    for xi, yi in zip(x, y, strict=True):
        by_y[yi].append(xi)
    n = len(x)
    hc = sum(len(v) / n * entropy(list(Counter(v).values()), estimator, K) for v in by_y.values())
    return h - hc


def panzeri_treves_mi(x, y):
    x = list(map(int, x))
    y = list(map(int, y))
    L = len(set(x))
    n = len(x)
    by_y = defaultdict(list)
    for xi, yi in zip(x, y, strict=True):
        by_y[yi].append(xi)
    r_all = bayes_count(list(Counter(x).values()), L)
    r_rows = sum(bayes_count(list(Counter(v).values()), L) - 1 for v in by_y.values())
    return mutual_information(x, y) - (r_rows - (r_all - 1)) / (2 * n)


def control_information(states, actions, next_states, estimator="plugin", weights="visits"):
    """Dictionary loop over states: (expected, {state: M_s}, {state: visits})."""
    by_state = defaultdict(lambda: ([], []))
    for s, a, sp in zip(states, actions, next_states, strict=True):
        by_state[int(s)][0].append(int(sp))
        by_state[int(s)][1].append(int(a))
    per = {s: mutual_information(sp, a, estimator) for s, (sp, a) in by_state.items()}
    visits = {s: len(v[0]) for s, v in by_state.items()}
    n = sum(visits.values())
    if weights == "visits":
        expected = sum(visits[s] / n * m for s, m in per.items())
    else:
        expected = sum(per.values()) / len(per)
    return expected, per, visits


def blahut_arimoto(P, tol=1e-13, max_iter=100_000):
    """Textbook Blahut-Arimoto in numpy, nats."""
    P = np.asarray(P, dtype=float)
    p = np.full(P.shape[0], 1.0 / P.shape[0])
    for _ in range(max_iter):
        q = p @ P
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(P > 0, P * np.log(P / q), 0.0).sum(axis=1)
        lower = math.log(np.sum(p * np.exp(d)))
        if d.max() - lower < tol:
            break
        p = p * np.exp(d) / np.sum(p * np.exp(d))
    return lower, p


def empirical_channel(actions, next_states):
    """Rows: actions seen (sorted), columns: next states seen (sorted), plug-in p(s'|a)."""
    acts = sorted(set(map(int, actions)))
    nxt = sorted(set(map(int, next_states)))
    P = np.zeros((len(acts), len(nxt)))
    for a, sp in zip(actions, next_states, strict=True):
        P[acts.index(int(a)), nxt.index(int(sp))] += 1
    return P / P.sum(axis=1, keepdims=True)


# --- synthetic MDPs with known transition probabilities ---------------------------------------


def random_mdp(n_states, n_actions, rng, pool=20, support=(3, 8)):
    """p(s'|s, a) on 3-8 of a state's ``pool`` neighbours each, Dirichlet(1) probabilities.

    Returns (neighbours[s, j], P[s, a, j]); actions of a state share its neighbours, so their
    next-state distributions overlap as in a physical system.
    """
    P = np.zeros((n_states, n_actions, pool))
    neighbours = np.empty((n_states, pool), dtype=np.int64)
    for s in range(n_states):
        neighbours[s] = rng.choice(n_states, pool, replace=False)
        for a in range(n_actions):
            k = rng.integers(support[0], support[1] + 1)
            idx = rng.choice(pool, k, replace=False)
            P[s, a, idx] = rng.dirichlet(np.ones(k))
    return neighbours, P


def exact_control_information(P):
    """Mean over states of the exact M_s under the uniform policy, in nats."""

    def H(p):
        p = p[p > 0]
        return -np.sum(p * np.log(p))

    per = [
        H(P[s].mean(axis=0)) - np.mean([H(P[s, a]) for a in range(P.shape[1])])
        for s in range(P.shape[0])
    ]
    return float(np.mean(per))


def sample_mdp(neighbours, P, per_state, rng):
    """``per_state`` transitions from every state with uniformly random actions."""
    n_states, n_actions, pool = P.shape
    s = np.repeat(np.arange(n_states), per_state)
    a = rng.integers(0, n_actions, s.size)
    cdf = np.cumsum(P[s, a], axis=1)
    j = np.minimum((rng.random(s.size)[:, None] > cdf).sum(axis=1), pool - 1)
    return s, a, neighbours[s, j]


# --- k-nearest-neighbour control information ---------------------------------------------------


def _radius_counts(points, queries, radii):
    """Points strictly within each query's radius in the max norm (scikit-learn's KDTree, as
    in ``mutual_info_classif``: the radius is lowered by one ulp, then counted with <=)."""
    from sklearn.neighbors import KDTree

    tree = KDTree(points, metric="chebyshev")
    return tree.query_radius(queries, np.nextafter(radii, 0), count_only=True)


def knn_control_information(obs, actions, next_obs, *, k=3, categorical=(), rng=0):
    """The Frenzel-Pompe kNN estimate of I(A; S' - S | S), written with scikit-learn's
    neighbour searches exactly as ``sklearn.feature_selection.mutual_info_classif`` does for
    Ross's estimator (NearestNeighbors for the k-th neighbour of each label, KDTree counts),
    group by group in Python. Same preprocessing and jitter draws as the kernel."""
    from sklearn.neighbors import NearestNeighbors

    obs = np.asarray(obs, dtype=np.float64)
    next_obs = np.asarray(next_obs, dtype=np.float64)
    actions = np.asarray(actions)
    cat = np.zeros(obs.shape[1], dtype=bool)
    cat[list(categorical)] = True
    gen = np.random.default_rng(np.random.SeedSequence(rng).spawn(1)[0])

    def scaled(block):
        sd = block.std(axis=0)
        sd = np.where(sd > 0, sd, 1.0)
        return block / sd + 1e-10 * gen.standard_normal(block.shape)

    xs = scaled(obs[:, ~cat])
    z = np.hstack([xs, scaled(next_obs[:, ~cat] - obs[:, ~cat])])
    state = [tuple(row) for row in obs[:, cat]]
    joint = [(tuple(r1), tuple(r2)) for r1, r2 in zip(obs[:, cat], next_obs[:, cat], strict=True)]
    n = len(actions)
    radius, k_used = np.full(n, np.nan), np.zeros(n, dtype=int)
    members = defaultdict(list)
    for i in range(n):
        members[(joint[i], actions[i])].append(i)
    for idx in members.values():
        if len(idx) < 2:
            continue
        kk = min(k, len(idx) - 1)
        nn = NearestNeighbors(n_neighbors=kk, metric="chebyshev").fit(z[idx])
        radius[idx] = nn.kneighbors()[0][:, -1]
        k_used[idx] = kk
    kept = k_used > 0
    terms = []
    for i in np.flatnonzero(kept):
        same_joint = [j for j in range(n) if joint[j] == joint[i]]
        same_state = [j for j in range(n) if state[j] == state[i]]
        same_state_action = [j for j in same_state if actions[j] == actions[i]]
        r = radius[i : i + 1]
        m = _radius_counts(z[same_joint], z[i : i + 1], r)[0]
        n_s = _radius_counts(xs[same_state], xs[i : i + 1], r)[0]
        n_as = _radius_counts(xs[same_state_action], xs[i : i + 1], r)[0]
        terms.append(
            special.digamma(k_used[i])
            - special.digamma(m)
            - special.digamma(n_as)
            + special.digamma(n_s)
        )
    return float(np.mean(terms))


def ross_mutual_information(X, labels, *, k=3):
    """Ross's (2014) I(label; X) for multivariate X, scikit-learn's ``_compute_mi_cd`` written
    for a 2-D X: the peer the kNN benchmark runs (max norm, per-label NearestNeighbors, one
    KDTree over all points)."""
    from sklearn.neighbors import KDTree, NearestNeighbors

    X = np.asarray(X, dtype=np.float64)
    labels = np.asarray(labels)
    n = len(labels)
    radius = np.empty(n)
    label_counts = np.empty(n)
    k_all = np.empty(n)
    for label in np.unique(labels):
        mask = labels == label
        count = int(mask.sum())
        if count > 1:
            kk = min(k, count - 1)
            nn = NearestNeighbors(n_neighbors=kk, metric="chebyshev").fit(X[mask])
            radius[mask] = np.nextafter(nn.kneighbors()[0][:, -1], 0)
            k_all[mask] = kk
        label_counts[mask] = count
    mask = label_counts > 1
    n = int(mask.sum())
    tree = KDTree(X[mask], metric="chebyshev")
    m_all = tree.query_radius(X[mask], radius[mask], count_only=True, return_distance=False)
    return float(
        special.digamma(n)
        + np.mean(special.digamma(k_all[mask]))
        - np.mean(special.digamma(label_counts[mask]))
        - np.mean(special.digamma(np.asarray(m_all)))
    )


# --- high-precision references for huge totals (mpmath, 50 digits) -----------------------------


def _mp():
    import mpmath

    mpmath.mp.dps = 50
    return mpmath


def entropy_mp(counts, estimator, K=None):
    """The estimators' formulas in 50-digit arithmetic, for totals far beyond float64's 2**53.

    Jackknife uses its closed form over bins (every sample of a bin leaves the same histogram);
    NSB integrates over t = ln(beta) with mpmath.quad, everything in log space.
    """
    mp = _mp()
    c = [mp.mpf(int(v)) for v in counts if int(v) > 0]
    n = sum(c)
    K = mp.mpf(len(c) if K is None else K)

    def plug(cs, total):
        return -sum((v / total) * mp.log(v / total) for v in cs if v > 0)

    if estimator == "plugin":
        return plug(c, n)
    if estimator == "miller_madow":
        return plug(c, n) + (len(c) - 1) / (2 * n)
    if estimator == "jackknife":
        loo = 0
        for i, v in enumerate(c):
            rest = c[:i] + [v - 1] + c[i + 1 :]
            loo += v * plug(rest, n - 1)
        return n * plug(c, n) - (n - 1) / n * loo
    if estimator == "grassberger":

        def G(m):
            sign = 1 if int(m) % 2 == 0 else -1
            return mp.digamma(m) + sign * (mp.digamma((m + 1) / 2) - mp.digamma(m / 2)) / 2

        return mp.log(n) - sum(v * G(v) for v in c) / n
    if estimator == "chao_shen":
        f1 = sum(1 for v in c if v == 1)
        if f1 == n:
            f1 = n - 1
        C = 1 - f1 / n
        return -sum(C * v / n * mp.log(C * v / n) / (1 - (1 - C * v / n) ** n) for v in c)
    if estimator == "shrinkage":
        t = 1 / K
        p_ml = [v / n for v in c]
        den = (n - 1) * (sum((t - p) ** 2 for p in p_ml) + (K - len(c)) * t**2)
        lam = 1 if n == 1 or den == 0 else min(1, max(0, (1 - sum(p * p for p in p_ml)) / den))
        p = [lam * t + (1 - lam) * q for q in p_ml]
        p0 = lam * t
        return -sum(q * mp.log(q) for q in p if q > 0) - (
            (K - len(c)) * p0 * mp.log(p0) if p0 > 0 else 0
        )
    if estimator == "nsb":
        k_seen = len(c)

        def log_weight(t):
            beta = mp.exp(t)
            kb = K * beta
            log_ev = mp.loggamma(kb) - mp.loggamma(n + kb)
            log_ev += sum(mp.loggamma(v + beta) - mp.loggamma(beta) for v in c)
            dxi = K * mp.psi(1, kb + 1) - mp.psi(1, beta + 1)
            return log_ev + mp.log(dxi) + t

        def mean_h(t):
            beta = mp.exp(t)
            kb = K * beta
            h = mp.digamma(n + kb + 1)
            h -= sum((v + beta) / (n + kb) * mp.digamma(v + beta + 1) for v in c)
            return h - (K - k_seen) * beta / (n + kb) * mp.digamma(beta + 1)

        lo, hi = mp.log(mp.mpf("1e-10") / K), mp.log(mp.mpf("1e10"))
        grid = [lo + (hi - lo) * i / 40 for i in range(41)]
        peak = max(log_weight(t) for t in grid)
        den = mp.quad(lambda t: mp.exp(log_weight(t) - peak), grid)
        num = mp.quad(lambda t: mp.exp(log_weight(t) - peak) * mean_h(t), grid)
        return num / den
    raise ValueError(estimator)


# --- gridworlds with episode resets (tests/test_gridworld.py) ---------------------------------


def gridworld_transitions(size, moves, slip=0.0):
    """P[s, a, s'] by loops: the intended move w.p. 1 - slip, a uniform one of the set w.p. slip."""
    n, A = size * size, len(moves)

    def target(s, move):
        r, c = divmod(s, size)
        rr, cc = r + move[0], c + move[1]
        return rr * size + cc if 0 <= rr < size and 0 <= cc < size else s

    P = np.zeros((n, A, n))
    for s in range(n):
        for a in range(A):
            P[s, a, target(s, moves[a])] += 1.0 - slip
            for b in range(A):
                P[s, a, target(s, moves[b])] += slip / A
    return P


def reset_chain_visits(P, initial, goal, policy=None):
    """Visits of a walk that restarts from ``initial`` on entering ``goal``, by power iteration.

    The chain of source states: s -> s' with P_pi(s'|s) for s' != goal, and s -> initial on
    entering the goal (the goal itself is never a source). Its stationary distribution.
    """
    A = P.shape[1]
    pi = np.full(A, 1.0 / A) if policy is None else np.asarray(policy, float)
    chain = np.einsum("a,sat->st", pi, P)
    R = chain.copy()
    R[:, goal] = 0.0
    R += np.outer(chain[:, goal], initial)
    R[goal] = initial
    d = np.asarray(initial, float).copy()
    for _ in range(200_000):
        new = 0.5 * (d + d @ R)  # lazy steps: converges also for periodic chains
        if np.abs(new - d).max() < 1e-15:
            break
        d = new
    return d / d.sum()
