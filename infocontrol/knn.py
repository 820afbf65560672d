"""Control information from continuous states without cells: k-nearest-neighbour estimators.

M = I(A; S' | S) for the empirical state distribution, estimated with the Frenzel-Pompe
conditional form of the Kraskov-Stoegbauer-Grassberger estimator on (S, S' - S), categorical
columns matched exactly. Neighbour searches by scipy's cKDTree (max norm), counting by the
numba kernels of ``infocontrol._kernels.knn``.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import xarray as xr
from scipy.spatial import cKDTree

from infocontrol._kernels import knn as _kk
from infocontrol._random import as_seed_sequence
from infocontrol._validation import (
    check_bool,
    check_finite_2d,
    check_int,
    check_labels,
    check_option,
    check_same_length,
)
from infocontrol.control import ControlInformation
from infocontrol.discretize import _SAFE_EXPONENT, _categorical_mask, _resolve_n_jobs, _RowChunks
from infocontrol.exceptions import UndersampledWarning

__all__ = ["KNN_METRICS", "knn_control_information"]

_OWNER = "knn_control_information"
#: Names accepted by the ``metric`` parameter of :func:`knn_control_information`.
KNN_METRICS = ("chebyshev",)
# Scale of the tie-breaking jitter, relative to each continuous column's standard deviation.
_JITTER = 1e-10
# Points per leaf of the count trees and of cKDTree (fastest on the paper-like data, ~10%).
_LEAF = 32


def _codes(rows: np.ndarray) -> np.ndarray:
    """Integer code per row of a 2-D array (0 for every row when it has no columns)."""
    if rows.shape[1] == 0:
        return np.zeros(rows.shape[0], dtype=np.int64)
    # Rows in lexicographic order, as np.unique(rows, axis=0) numbers them, but from one 1-D
    # unique per column combined in mixed radix (sorting structured rows is ~30x slower).
    code = np.zeros(rows.shape[0], dtype=np.int64)
    size = 1
    for column in rows.T:
        values, inverse = np.unique(column, return_inverse=True)
        if size * values.size >= 2**62:  # the radix would overflow: sort the rows themselves
            return np.unique(rows, axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)
        code = code * values.size + inverse.reshape(-1)
        size *= values.size
    return np.unique(code, return_inverse=True)[1].reshape(-1).astype(np.int64)


def _column_exponents(block: np.ndarray, common: bool = False) -> np.ndarray:
    """Per column (or one for all, ``common``), 0 if its largest magnitude lies inside
    [2**-400, 2**400] (or is 0), else k such that that magnitude * 2**-k lies in [0.5, 1)."""
    top = np.abs(block).max(axis=0) if block.shape[0] else np.zeros(block.shape[1])
    if common:
        top = np.full(block.shape[1], top.max(initial=0.0))
    inside = (top == 0.0) | ((top >= 2.0**-_SAFE_EXPONENT) & (top <= 2.0**_SAFE_EXPONENT))
    return np.where(inside, 0, np.frexp(top)[1])


def _scaled(block: np.ndarray, standardize: bool, gen: np.random.Generator) -> np.ndarray:
    """Each column divided by its standard deviation (if asked), plus 1e-10-scale jitter."""
    # Squares of values beyond 2**511 overflow and those below 2**-537 underflow: the
    # deviation is taken of the column times a power of two (exact; 2**0 inside
    # [2**-400, 2**400], where nothing is copied), then scaled back.
    exponents = _column_exponents(block)
    unit = np.ldexp(block, -exponents) if exponents.any() else block
    sd = unit.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    out = unit / sd if standardize else block.copy()  # = block / (sd * 2**k), exactly
    sd = np.ldexp(sd, exponents)
    jitter_scale = _JITTER if standardize else _JITTER * sd
    out += jitter_scale * gen.standard_normal(block.shape)
    return np.ascontiguousarray(out)


def _terms(x, delta, state_code, joint_code, actions, n_actions, k, standardize, gen, chunks):
    """Per-sample Frenzel-Pompe terms (NaN for samples left out) for one data set."""
    n = actions.size
    xs = _scaled(x, standardize, gen)
    z = np.ascontiguousarray(np.hstack([xs, _scaled(delta, standardize, gen)]))
    radius = np.full(n, np.nan)
    k_used = np.zeros(n, dtype=np.int64)
    # k-th neighbour among the samples with the same action and the same categorical values of
    # (s, s'): the joint ball of (A, S, S'), where a categorical mismatch is infinitely far.
    order = np.lexsort((actions, joint_code))
    keys = joint_code[order] * n_actions + actions[order]
    bounds = np.flatnonzero(np.diff(keys)) + 1
    for idx in np.split(order, bounds):
        if idx.size < 2:
            continue  # a lone (categories, action) sample has no neighbour: left out
        kk = min(k, idx.size - 1)
        tree = cKDTree(z[idx], leafsize=_LEAF)
        dist = tree.query(z[idx], k=[kk + 1], p=np.inf, workers=chunks.n_threads)[0]
        radius[idx] = dist[:, 0]
        k_used[idx] = kk
    kept = k_used > 0
    m = np.zeros(n, dtype=np.int64)
    n_state = np.zeros(n, dtype=np.int64)
    n_same_state = np.zeros(n, dtype=np.int64)
    # One KD-tree per category combination of s, split on the state columns: a sample's ball
    # projected on S gives n_s (any action) and n_{a,s} (its action); m, the samples of the same
    # categories of (s, s') in the joint ball, are among them (the joint ball lies inside the
    # projection's cylinder), so the same traversal checks their displacement columns.
    d_state = xs.shape[1]
    for idx in _groups(state_code):
        if not kept[idx].any():
            continue
        tree = _kk.build_tree(z[idx], d_state, actions[idx], n_actions, joint_code[idx], _LEAF)
        members = idx[tree[3]]  # the samples in tree order
        rows = np.flatnonzero(kept[members])  # queries in tree order: neighbours in cache
        q = members[rows]
        out = [np.empty(q.size, dtype=np.int64) for _ in range(3)]
        chunks.map(_kk.count_balls, q.size, tree, d_state, rows, radius[q], *out)
        m[q], n_state[q], n_same_state[q] = out
    terms = np.full(n, np.nan)
    terms[kept] = _kk.frenzel_pompe_terms(k_used[kept], m[kept], n_same_state[kept], n_state[kept])
    return terms


def _groups(codes: np.ndarray) -> list[np.ndarray]:
    order = np.argsort(codes, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(codes[order])) + 1)


def _check_action_counts(actions: np.ndarray, k: int) -> tuple[np.ndarray, int]:
    labels, compact, counts = np.unique(actions, return_inverse=True, return_counts=True)
    if counts.min() < 2:
        lone = int(labels[np.argmin(counts)])
        raise ValueError(
            f"The 'actions' parameter of {_OWNER} must give every action at least 2 samples (the "
            f"k-th neighbour of a sample is searched among its own action's samples). Action "
            f"{lone} has 1 sample."
        )
    if k >= counts.min():
        worst = int(labels[np.argmin(counts)])
        raise ValueError(
            f"The 'k' parameter of {_OWNER} must be an int in the range [1, {counts.min() - 1}] "
            f"(smaller than the fewest samples of an action: action {worst} has "
            f"{counts.min()}). Got {k} instead."
        )
    return compact.reshape(-1).astype(np.int64), int(labels.size)


def knn_control_information(
    observations,
    actions,
    next_observations,
    *,
    k=3,
    categorical=None,
    metric="chebyshev",
    standardize=True,
    n_bootstrap=0,
    n_jobs=1,
    rng=None,
) -> ControlInformation:
    """Control information M = I(A; S' | S) of continuous states by k-nearest neighbours.

    Parameters
    ----------
    observations, next_observations : array_like of float, shape (n_samples, n_features)
        States s and next states s' of the transitions (one row per transition).
    actions : array_like of int, shape (n_samples,)
        The discrete action of each transition (any non-negative labels).
    k : int, default=3
        Neighbours per sample, counted among the samples with the same action (and the same
        categorical values). Smaller k: less bias, more variance.
    categorical : list of int or boolean mask, optional
        Columns, such as a one-hot of the current pick, whose values must match exactly between
        neighbours (they are infinitely far apart otherwise); never treated as numbers.
    metric : {"chebyshev"}, default="chebyshev"
        The max norm, the one under which a ball's projections are the balls of the marginal
        spaces (what the Kraskov / Frenzel-Pompe estimators need).
    standardize : bool, default=True
        Divide each continuous column of s, and each column of the displacement s' - s, by its
        own standard deviation, so that no column's units decide the neighbourhoods.
    n_bootstrap : int, default=0
        Number of half-sample replicates behind ``stderr`` and ``ci`` (see Notes); 0 leaves
        them NaN.
    n_jobs : int, default=1
        Threads for the neighbour queries and counts (-1: every core). The result is the same
        for any value.
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seeds the tie-breaking jitter and the replicates (independent spawned streams), so a
        seed fixes the result.

    Returns
    -------
    ControlInformation
        ``expected`` (nats), ``stderr``, ``ci``; ``per_state`` is a breakdown over the
        combinations of the categorical columns of s (one ``state`` if there are none):
        ``visits``, ``weight`` (its share of the samples used) and ``mutual_information``
        (the mean of its samples' terms, so that ``expected`` is their weighted sum).
        ``estimator`` is ``"knn"``; the configuration is in ``per_state.attrs["config"]``.

    Raises
    ------
    ValueError
        NaN or infinite values, arrays of different lengths or shapes, no continuous column,
        categorical column indices out of range, an action with one sample, ``k`` not smaller
        than the fewest samples of an action, an unknown ``metric``; each message names the
        parameter.
    TypeError
        Parameters of the wrong type.

    Notes
    -----
    **What is estimated.** M = I(A; S' | S) in nats, under the empirical distribution of
    states and actions: eq. (4) of Fleer & Ritter with visit weights, without cells. Since
    (s, s') -> (s, s' - s) is a bijection for every s, M = I(A; S' - S | S), and the estimator
    works on the state s and the displacement s' - s. This is the fix for the failure of the
    textbook estimate on the raw joint (S, S'): when steps are small, S' is close to S and the
    joint sample is a thin sheet around the diagonal; a neighbour ball of the 2d-dimensional
    joint is then much wider than the sheet, covers the displacements of several actions and
    cannot tell them apart (``examples/knn_regimes.py --part forms`` measures it: see the
    user guide, docs/guide/cells_knn.md). Each block is standardized on its own, so the
    displacement, not the spread of the states, sets its scale.

    **The estimator** (Frenzel & Pompe 2007; Kraskov et al. 2004 with a discrete variable as
    in Ross 2014). For sample i, eps_i is the max-norm distance to its k-th nearest neighbour
    among the samples with the same action in the joint space (s, s' - s); with counts that
    include i itself and points strictly closer than eps_i, m_i is the number of samples of any
    action within eps_i in (s, s' - s), n_{a,i} those of the same action within eps_i in s, and
    n_{s,i} those of any action within eps_i in s. M = mean_i [psi(k) - psi(m_i) - psi(n_{a,i})
    + psi(n_{s,i})]. This conditional form is consistent for any policy p(a | s); the
    alternatives I(A; (S, S' - S)) (valid only if A is independent of S) and
    I(A; (S, S' - S)) - I(A; S) have about the same bias under a uniform random policy, and
    under a state-dependent policy the first estimates I(A; S) + M instead of M (same script).

    **Categorical columns** are matched exactly: each combination of their values in (s, s')
    is a separate continuous space for the joint counts, and each combination in s for the
    state counts. Every psi-count difference then estimates the log of a probability mass of
    the mixed discrete-continuous variables, so the chain rule I(A; C', X' | C, X) =
    I(A; C' | C, X) + I(A; X' | C, C', X) is applied implicitly, sample by sample. A sample
    whose (categories of (s, s'), action) combination occurs only once has no neighbour and is
    left out (an ``UndersampledWarning`` says how many); combinations with at most k samples
    use k_i = their size - 1.

    **Ties.** The estimator assumes continuous densities. Repeated values (a column that is
    exactly 0 for most actions, duplicated rows) would make distances 0; a jitter of 1e-10
    standard deviations per continuous column, drawn from ``rng``, breaks them. It moves no
    count of genuinely distinct points, but it is random: fix ``rng`` for reproducible values.

    **Scale.** Any finite values give the estimate of the same data at ordinary scale: a
    continuous column whose largest magnitude lies outside [2**-400, 2**400] is scaled by a
    power of two first (exact; per column when standardized, one for all columns otherwise),
    so that neither s' - s nor the standard deviation overflows or underflows. Multiplying the
    data by a power of two changes nothing, bit for bit.

    **Bias and failure modes.** The bias comes from the ratio p(a | s, s') varying inside the
    neighbour balls; it grows with the dimension (2 d continuous dimensions for d continuous
    state columns) and with k, and shrinks with n. It is negative when the displacements of
    different actions are close compared with the balls, as in 6-D states (12 dimensions) at
    2*10^4 samples; the user guide's tables (``examples/knn_regimes.py``) give the errors.
    Deterministic transitions (no noise) make the densities singular: M is then the discrete
    entropy of the distinguishable actions and the estimate is only as good as the jitter
    scale allows. Autocorrelated samples (a trajectory) are treated as independent.

    **Error bars.** The ordinary bootstrap does not work for nearest-neighbour estimators: a
    point drawn twice is its own nearest neighbour at distance 0, which inflates M. Each
    replicate instead estimates M on a random half of the samples drawn without replacement;
    for a mean of independent terms the spread of half-sample means equals the standard error
    of the full-sample mean (the finite-population factor 1 - n/2 / n cancels the halving),
    and ``stderr`` is that spread. It covers the sampling variability of independent
    transitions, not the estimator's bias, and not the correlation of a trajectory.
    ``ci`` = expected +- 1.96 stderr (a normal interval; percentiles of half-samples would be
    centred on the half-sample bias). The mean of the replicates is stored as
    ``per_state.attrs["half_sample_mean"]``: if it differs from ``expected`` by more than
    ``stderr``, the estimate still depends on n and the bias is probably larger.

    **Cost.** Time O(n log n) in the number of samples for a fixed dimension, growing with the
    dimension and with k: a cKDTree query per (categories, action) group finds the radii; then
    one numba KD-tree per category combination of s, split on the state columns, gives each
    sample's three counts in one traversal (nodes inside the ball's projection on S add their
    totals; the joint count checks the displacements of the points found inside it, since the
    joint ball lies in that projection's cylinder). Memory linear in n.
    ``benchmarks/bench_knn.py`` times 2*10^5 samples of 6 continuous + 5 categorical columns
    (docs/guide/performance.md). ``n_bootstrap`` replicates cost half an estimate each.

    References
    ----------
    .. [1] A. Kraskov, H. Stoegbauer, P. Grassberger, "Estimating mutual information", Phys.
       Rev. E 69, 066138 (2004).
    .. [2] S. Frenzel, B. Pompe, "Partial mutual information for coupling analysis of
       multivariate time series", Phys. Rev. Lett. 99, 204101 (2007).
    .. [3] B. C. Ross, "Mutual information between discrete and continuous data sets", PLoS
       ONE 9, e87357 (2014).
    .. [4] C. Fleer, H. Ritter, "Comparing action sets: mutual information as a measure of
       control", ICANN 2017, LNCS 10613, pp. 68-75.

    Examples
    --------
    >>> import numpy as np
    >>> import infocontrol as ic
    >>> gen = np.random.default_rng(0)
    >>> s = gen.uniform(-1, 1, size=(4000, 2))
    >>> a = gen.integers(0, 2, size=4000)                # push left or right
    >>> s_next = s + np.c_[np.where(a == 0, -0.1, 0.1), np.zeros(4000)]
    >>> s_next += 0.01 * gen.standard_normal((4000, 2))  # the two are told apart: M = ln 2
    >>> ci = ic.knn_control_information(s, a, s_next, k=3, rng=0)
    >>> round(ci.expected, 1), round(float(np.log(2)), 1)
    (0.7, 0.7)
    """
    x_all = check_finite_2d(observations, "observations")
    xn_all = check_finite_2d(next_observations, "next_observations")
    a_raw = check_labels(actions, "actions")
    check_same_length(observations=x_all, actions=a_raw, next_observations=xn_all)
    if x_all.shape != xn_all.shape:
        raise ValueError(
            f"'observations' and 'next_observations' must have the same shape; got "
            f"{x_all.shape} and {xn_all.shape}."
        )
    k = check_int(k, "k", low=1, owner=_OWNER)
    check_option(metric, "metric", KNN_METRICS, owner=_OWNER)
    standardize = check_bool(standardize, "standardize", owner=_OWNER)
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0, owner=_OWNER)
    n_threads = _resolve_n_jobs(n_jobs, owner=_OWNER)
    cat = _categorical_mask(categorical, x_all.shape[1], owner=_OWNER)
    if cat.all():
        raise ValueError(
            f"The 'categorical' parameter of {_OWNER} leaves no continuous column; the kNN "
            "estimator needs at least one (use ic.control_information for discrete states)."
        )
    a, n_actions = _check_action_counts(a_raw, k)

    x, xn = x_all[:, ~cat], xn_all[:, ~cat]
    exponents = _column_exponents(np.vstack([x, xn]), common=not standardize)
    if exponents.any():
        # s' - s of values near the largest floats overflows: both are scaled by a power of
        # two first (exact), per column if standardized (the scale cancels), else one for all
        # (raw distances keep their proportions). Inside [2**-400, 2**400] nothing is scaled.
        x, xn = np.ldexp(x, -exponents), np.ldexp(xn, -exponents)
    x = np.ascontiguousarray(x)
    delta = np.ascontiguousarray(xn - x)
    both = _codes(np.vstack([x_all[:, cat], xn_all[:, cat]]))
    n = a.size
    state_code, next_code = both[:n], both[n:]
    joint_code = _codes(np.c_[state_code, next_code])
    seeds = as_seed_sequence(rng, _OWNER).spawn(n_bootstrap + 1)

    with _RowChunks(n_threads) as chunks:

        def estimate(idx, seed):
            return _terms(
                x[idx],
                delta[idx],
                state_code[idx],
                joint_code[idx],
                a[idx],
                n_actions,
                k,
                standardize,
                np.random.default_rng(seed),
                chunks,
            )

        terms = estimate(slice(None), seeds[0])
        replicates = np.empty(n_bootstrap)
        for b in range(n_bootstrap):
            gen = np.random.default_rng(seeds[b + 1])
            half = np.sort(gen.choice(n, size=n // 2, replace=False))
            # an action may lose all but one sample in a half: those samples are left out
            replicates[b] = np.nanmean(estimate(half, seeds[b + 1].spawn(1)[0]))

    used = np.isfinite(terms)
    n_left_out = int(n - used.sum())
    if n_left_out:
        warnings.warn(
            f"{n_left_out} of {n} samples are the only one of their action with their "
            "categorical values of (s, s') and were left out of the estimate.",
            UndersampledWarning,
            stacklevel=2,
        )
    expected = float(terms[used].mean())
    stderr, ci, half_mean = math.nan, (math.nan, math.nan), math.nan
    finite = replicates[np.isfinite(replicates)]
    if finite.size >= 2:
        stderr = float(np.std(finite, ddof=1))
        ci = (expected - 1.96 * stderr, expected + 1.96 * stderr)
        half_mean = float(finite.mean())

    n_states = int(state_code.max()) + 1
    visits = np.bincount(state_code, minlength=n_states)
    used_per = np.bincount(state_code[used], minlength=n_states)
    sums = np.bincount(state_code[used], weights=terms[used], minlength=n_states)
    mi = np.divide(sums, used_per, out=np.full(n_states, np.nan), where=used_per > 0)
    weight = used_per / used_per.sum()
    n_pairs = int(np.unique(state_code * n_actions + a).size)
    actions_seen = np.array(
        [np.unique(a[state_code == c]).size for c in range(n_states)], dtype=np.int64
    )
    config = {
        "k": k,
        "categorical": np.flatnonzero(cat).tolist(),
        "metric": metric,
        "standardize": standardize,
        "n_bootstrap": n_bootstrap,
    }
    attrs = {
        "quantity": "control information",
        "estimator": "knn",
        "correction": "none",
        "units": "nats",
        "expected": expected,
        "half_sample_mean": half_mean,
        "n_left_out": n_left_out,
        "config": json.dumps(config),
    }
    per_state = xr.Dataset(
        {
            "visits": (
                "state", visits, {"long_name": "transitions from the category", "units": "1"}
            ),  # fmt: skip
            "weight": ("state", weight, {"long_name": "share of the samples used", "units": "1"}),
            "mutual_information": (
                "state",
                mi,
                {"long_name": "mean kNN term of the category's samples", "units": "nats"},
            ),
            "n_actions_seen": (
                "state",
                actions_seen,
                {"long_name": "distinct actions taken in the category", "units": "1"},
            ),
        },
        coords={"state": np.arange(n_states)},
        attrs=attrs,
    )
    return ControlInformation(
        expected=expected,
        per_state=per_state,
        stderr=stderr,
        ci=(float(ci[0]), float(ci[1])),
        n_samples=int(n),
        n_states_visited=int(np.count_nonzero(visits)),
        mean_samples_per_state=n / int(np.count_nonzero(visits)),
        mean_samples_per_state_action=n / n_pairs,
        estimator="knn",
        correction="none",
        units="nats",
        n_bootstrap=n_bootstrap,
    )

