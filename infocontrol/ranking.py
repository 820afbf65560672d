"""Agreement between two rankings: Spearman's rho and Kendall's tau with honest uncertainty."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from infocontrol._random import as_generator
from infocontrol._validation import check_float, check_int, check_not_masked, check_same_length

__all__ = ["RankCorrelation", "rank_correlation"]

# Up to this many items all n! permutations are enumerated (9! = 362880).
_EXACT_MAX_N = 9


@dataclass(frozen=True)
class RankCorrelation:
    """Result of :func:`rank_correlation`.

    Attributes
    ----------
    spearman, kendall : float
        Spearman's rho and Kendall's tau-b of the two score vectors.
    spearman_ci, kendall_ci : tuple of float
        Bootstrap percentile intervals (pairs resampled with replacement).
    p_value : float
        Two-sided permutation p-value of Spearman's rho: the fraction of pairings with
        |rho| at least the observed one (exact for n <= 9, Monte Carlo above).
    kendall_p_value : float
        The same for Kendall's tau.
    exact : bool
        Whether the p-values enumerate all n! permutations.
    n : int
        Number of items ranked.
    confidence : float
        Coverage of the intervals.
    n_bootstrap : int
        Bootstrap replicates behind the intervals (degenerate resamples with a constant
        vector are dropped).
    """

    spearman: float
    kendall: float
    spearman_ci: tuple[float, float]
    kendall_ci: tuple[float, float]
    p_value: float
    kendall_p_value: float
    exact: bool
    n: int
    confidence: float
    n_bootstrap: int


def _spearman_rows(rx: np.ndarray, ry: np.ndarray) -> np.ndarray:
    """Pearson correlation of ranks, row by row (NaN for a constant row)."""
    rx = rx - rx.mean(axis=1, keepdims=True)
    ry = ry - ry.mean(axis=1, keepdims=True)
    den = np.sqrt((rx * rx).sum(axis=1) * (ry * ry).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (rx * ry).sum(axis=1) / np.where(den > 0, den, 1.0), np.nan)


def _kendall_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Kendall's tau-b, row by row, from the pairwise sign matrices (NaN for a constant row)."""
    sx = np.sign(x[:, :, None] - x[:, None, :])
    sy = np.sign(y[:, :, None] - y[:, None, :])
    num = (sx * sy).sum(axis=(1, 2))
    den = np.sqrt(np.abs(sx).sum(axis=(1, 2)) * np.abs(sy).sum(axis=(1, 2)))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def permutation_rows(n: int, n_permutations: int, gen) -> tuple[bool, np.ndarray]:
    """(exact, rows): all n! permutations of range(n) up to n = 9, else ``n_permutations``
    uniformly random ones drawn from ``gen``."""
    if n <= _EXACT_MAX_N:
        return True, np.array(list(itertools.permutations(range(n))), dtype=np.int64)
    return False, np.argsort(gen.random((n_permutations, n)), axis=1)


def _in_chunks(fn, x, y, chunk):
    return np.concatenate([fn(x[i : i + chunk], y[i : i + chunk]) for i in range(0, len(x), chunk)])


def rank_correlation(
    x, y, *, n_bootstrap=10_000, n_permutations=100_000, confidence=0.95, rng=None
) -> RankCorrelation:
    """Spearman's rho and Kendall's tau between two scorings of the same items.

    Parameters
    ----------
    x, y : array_like of shape (n,)
        Two scores per item, e.g. the expected mutual information of each action set and its
        learning performance. Ties get average ranks (tau-b for Kendall).
    n_bootstrap : int, default=10000
        Bootstrap replicates for the intervals (0: intervals are NaN).
    n_permutations : int, default=100000
        Random permutations for the p-values when n > 9 (below, all n! are enumerated).
    confidence : float, default=0.95
        Coverage of the percentile intervals.
    rng : None, int, SeedSequence or Generator, optional
        Randomness of the bootstrap and of Monte Carlo permutations.

    Returns
    -------
    RankCorrelation
        ``spearman``, ``kendall``, ``spearman_ci``, ``kendall_ci``, ``p_value`` (Spearman,
        two-sided), ``kendall_p_value``, ``exact``.

    Raises
    ------
    ValueError
        Different lengths, fewer than 3 items, NaN/inf scores, a constant score vector, or a
        ``confidence`` outside (0, 1).

    Notes
    -----
    The permutation test holds one scoring fixed and permutes the other: under the null of
    no association every pairing is equally likely, so for small n the p-value is exact
    (e.g. n = 6: 720 pairings; the smallest possible two-sided p is 2/720). With n = 6 the
    bootstrap interval is wide and coarse (resamples repeat items): report it, but read it as
    "how much would this change with other items", not as a normal-theory interval. Cost:
    O(n_bootstrap n^2) for Kendall's intervals; O(n! n^2) for the exact p-values.

    References
    ----------
    .. [1] C. Spearman, "The proof and measurement of association between two things",
       Am. J. Psychol. 15 (1904).
    .. [2] M. G. Kendall, "A new measure of rank correlation", Biometrika 30 (1938).

    Examples
    --------
    The reference paper's Table 1 (R_global of learning vs. M(S, A_i)):

    >>> import infocontrol as ic
    >>> r_global = [1183.25, 650.54, 547.02, 472.00, 235.93, 135.96]
    >>> mi = [1.8147, 1.7786, 1.7581, 1.8038, 1.7645, 1.7364]
    >>> rc = ic.rank_correlation(mi, r_global, n_bootstrap=1000, rng=0)
    >>> round(rc.spearman, 3), round(rc.kendall, 3)
    (0.714, 0.6)
    >>> rc.exact, round(rc.p_value, 4)
    (True, 0.1361)
    """
    x = np.asarray(check_not_masked(x, "x", owner="rank_correlation"), dtype=np.float64)
    y = np.asarray(check_not_masked(y, "y", owner="rank_correlation"), dtype=np.float64)
    for name, v in (("x", x), ("y", y)):
        if v.ndim != 1:
            raise ValueError(f"'{name}' must be a 1-D array of scores; got shape {v.shape}.")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"'{name}' contains NaN or infinite values.")
    n = check_same_length(x=x, y=y)
    if n < 3:
        raise ValueError(f"At least 3 items are needed for a rank correlation; got {n}.")
    for name, v in (("x", x), ("y", y)):
        if np.all(v == v[0]):
            raise ValueError(f"'{name}' is constant: its ranking is undefined.")
    n_bootstrap = check_int(n_bootstrap, "n_bootstrap", low=0)
    n_permutations = check_int(n_permutations, "n_permutations", low=1)
    confidence = check_float(
        confidence, "confidence", low=0.0, high=1.0, low_open=True, high_open=True
    )
    gen = as_generator(rng, "rank_correlation")

    rho = float(stats.spearmanr(x, y).statistic)
    tau = float(stats.kendalltau(x, y).statistic)
    rx, ry = stats.rankdata(x), stats.rankdata(y)

    # Permutation null: permute y's ranks against fixed x.
    exact, perms = permutation_rows(n, n_permutations, gen)
    chunk = max(1, 2_000_000 // (n * n))
    rho_null = _in_chunks(_spearman_rows, np.broadcast_to(rx, perms.shape), ry[perms], chunk)
    tau_null = _in_chunks(_kendall_rows, np.broadcast_to(x, perms.shape), y[perms], chunk)
    # A small tolerance so that pairings tying the observed value count as extreme.
    eps = 1e-12
    p_rho = float(np.mean(np.abs(rho_null) >= abs(rho) - eps))
    p_tau = float(np.mean(np.abs(tau_null) >= abs(tau) - eps))
    if not exact:  # include the observed pairing: never report p = 0 from a finite sample
        p_rho = (p_rho * len(perms) + 1) / (len(perms) + 1)
        p_tau = (p_tau * len(perms) + 1) / (len(perms) + 1)

    alpha = (1.0 - confidence) / 2.0
    rho_ci = tau_ci = (math.nan, math.nan)
    used = 0
    if n_bootstrap:
        idx = gen.integers(0, n, size=(n_bootstrap, n))
        bx, by = x[idx], y[idx]
        brx = stats.rankdata(bx, axis=1)
        bry = stats.rankdata(by, axis=1)
        rho_b = _in_chunks(_spearman_rows, brx, bry, chunk)
        tau_b = _in_chunks(_kendall_rows, bx, by, chunk)
        ok = np.isfinite(rho_b) & np.isfinite(tau_b)
        used = int(ok.sum())
        if used:
            rho_ci = tuple(float(q) for q in np.quantile(rho_b[ok], [alpha, 1 - alpha]))
            tau_ci = tuple(float(q) for q in np.quantile(tau_b[ok], [alpha, 1 - alpha]))
    return RankCorrelation(
        spearman=rho,
        kendall=tau,
        spearman_ci=rho_ci,
        kendall_ci=tau_ci,
        p_value=p_rho,
        kendall_p_value=p_tau,
        exact=exact,
        n=n,
        confidence=confidence,
        n_bootstrap=used,
    )


def ranks_within_error(scores, errors):
    """Ranks (1 = highest score) in which scores within one error bar of each other tie.

    Parameters
    ----------
    scores, errors : array_like of shape (n,)
        A score per item and its standard error (e.g. R_global and its SEM over runs).

    Returns
    -------
    ranks : ndarray of float, shape (n,)
        Average ranks: items of one tie group share the mean of the ranks they span.
    groups : ndarray of int, shape (n,)
        Tie group of each item, 0 for the highest group.

    Notes
    -----
    Items are sorted by score, and an item ties with the one above it when their scores
    differ by at most the larger of their two errors (each lies within one SEM of the other);
    groups chain, so a run of close items forms one group. Unlike a ranking of the means, it
    does not order items that the runs cannot tell apart; the ranks can go into
    :func:`rank_correlation` (as scores, negated), whose tau-b handles ties.

    Examples
    --------
    >>> ranks, groups = ranks_within_error([94.5, 89.1, 87.2, 20.0], [1.5, 3.6, 1.2, 2.0])
    >>> ranks.tolist(), groups.tolist()
    ([1.0, 2.5, 2.5, 4.0], [0, 1, 1, 2])
    """
    scores = np.asarray(check_not_masked(scores, "scores"), dtype=float)
    errors = np.asarray(check_not_masked(errors, "errors"), dtype=float)
    check_same_length(scores=scores, errors=errors)
    order = np.argsort(-scores, kind="stable")
    groups = np.empty(len(scores), dtype=np.int64)
    group = 0
    for k, i in enumerate(order):
        if k:
            j = order[k - 1]
            if not abs(scores[j] - scores[i]) <= max(errors[i], errors[j]):
                group += 1
        groups[i] = group
    position = np.empty(len(scores))
    position[order] = np.arange(1, len(scores) + 1)
    ranks = np.array([position[groups == g].mean() for g in groups])
    return ranks, groups
