"""Entropy, conditional entropy and mutual information of discrete data, with bias corrections.

Estimators act on histograms (``entropy``) or on paired integer labels (``mutual_information``,
``conditional_entropy``). All results are in nats unless ``base`` is given. The numba kernels live
in ``infocontrol._kernels.entropy``; this module validates, converts and wraps.
"""

from __future__ import annotations

import numpy as np

from infocontrol._kernels import control as _ck
from infocontrol._kernels import entropy as _ek
from infocontrol._random import as_generator, check_rng
from infocontrol._validation import (
    check_base,
    check_counts,
    check_int,
    check_labels,
    check_option,
    check_option_or_none,
    check_same_length,
)

__all__ = [
    "ENTROPY_ESTIMATORS",
    "MI_CORRECTIONS",
    "entropy",
    "conditional_entropy",
    "mutual_information",
]

#: Names accepted by the ``estimator`` parameter (the order is the kernels' estimator code).
ENTROPY_ESTIMATORS = (
    "plugin",
    "miller_madow",
    "jackknife",
    "grassberger",
    "chao_shen",
    "nsb",
    "shrinkage",
)
#: Names accepted by the ``correction`` parameter (``None`` means no correction).
MI_CORRECTIONS = ("shuffle", "panzeri_treves", "extrapolation")

_DEFAULT_SHUFFLES = 20
_DEFAULT_PARTITIONS = 4
# A dense joint table is used while it has at most this many cells per sample (or 4M cells).
_DENSE_CELLS_PER_SAMPLE = 8
_DENSE_MIN_CELLS = 1 << 22


def _estimator_code(estimator) -> int:
    check_option(estimator, "estimator", ENTROPY_ESTIMATORS)
    return ENTROPY_ESTIMATORS.index(estimator)


def entropy(counts, *, estimator="plugin", alphabet_size=None, base=None) -> float:
    """Entropy of a discrete distribution estimated from a histogram of counts.

    Parameters
    ----------
    counts : array_like of int, shape (n_bins,)
        Non-negative whole counts, one per outcome; empty bins are allowed.
    estimator : {"plugin", "miller_madow", "jackknife", "grassberger", "chao_shen", "nsb", \
"shrinkage"}, default="plugin"
        The estimator (see Notes). ``infocontrol.ENTROPY_ESTIMATORS`` lists them.
    alphabet_size : int, optional
        Number K of possible outcomes, used by ``"nsb"`` (the Dirichlet prior's dimension) and
        ``"shrinkage"`` (the uniform target 1/K). Without it, K = ``len(counts)``: the histogram
        is assumed to list every possible outcome, seen or not. Ignored by the other estimators.
        Must be at least the number of non-empty bins.
    base : float, optional
        Logarithm base of the result; ``None`` means nats (natural log), 2 means bits.

    Returns
    -------
    float
        The estimated entropy, in nats unless ``base`` is given.

    Raises
    ------
    ValueError
        If ``counts`` is empty, not 1-D, sums to zero or holds negative, NaN or non-integer
        values; if it sums to more than 2**53 (float64 holds whole numbers exactly only up to
        there; a float count of 1e30 or a uint64 count of 2**63 is refused, not wrapped); if
        ``estimator`` is unknown (the message lists the valid names); if ``alphabet_size`` is
        smaller than the number of non-empty bins; if ``base`` <= 0 or 1.
    TypeError
        If ``counts`` is not numeric or ``alphabet_size`` is not an int.

    Notes
    -----
    With counts n_i, N = sum n_i, K-hat the non-empty bins and f1 the singletons:

    - ``plugin``: -sum (n_i/N) ln(n_i/N); biased low by about (K - 1)/(2N) when N >> K.
    - ``miller_madow``: plug-in + (K-hat - 1)/(2N). Good when every bin is seen several times.
    - ``jackknife``: N H - (N - 1)/N sum_j H_(-j) over the N leave-one-out histograms, computed
      per bin (all n_i samples of a bin leave the same histogram behind): O(K-hat), not O(N).
      Above N = 65536 it is evaluated as H - (N - 1) mean(H_(-j) - H) with each difference in
      closed form (log1p), which avoids the cancellation of the two terms of size N H.
    - ``grassberger`` (Grassberger 2003): ln N - (1/N) sum n_i G(n_i),
      G(n) = psi(n) + (1/2)(-1)^n [psi((n+1)/2) - psi(n/2)].
    - ``chao_shen`` (Chao & Shen 2003): coverage C = 1 - f1/N (f1 = N - 1 when all counts are 1),
      H = -sum C p_i ln(C p_i) / (1 - (1 - C p_i)^N). Good when many bins are unseen.
    - ``nsb`` (Nemenman, Shafee & Bialek 2002): the posterior mean of H under a mixture of
      symmetric Dirichlet priors whose mixing weight is flat in the prior expected entropy
      xi(beta) = psi(K beta + 1) - psi(beta + 1). The integral over beta is done in log space on
      t = ln(beta) (coarse grid, then two refinements of composite Gauss-Legendre quadrature on
      the bracket holding the posterior mass). Best when N < K; needs the right K.
    - ``shrinkage`` (Hausser & Strimmer 2009): James-Stein shrinkage of the frequencies toward
      1/K with the data-driven intensity lambda, then the plug-in entropy of the shrunk
      frequencies (unseen bins included).

    Every estimator is exact to a few ulps (of ln N) for totals up to 2**53, tested at 2**40
    and 2**52 against 50-digit references. Cost is O(K-hat) for all but ``nsb``, which is
    O(~550 x number of distinct count values).
    Which estimator removes the most bias depends on N/K: see the user guide's tables
    (docs/guide/estimators.md).

    References
    ----------
    .. [1] L. Paninski, "Estimation of entropy and mutual information", Neural Comput. 15 (2003).
    .. [2] P. Grassberger, "Entropy estimates from insufficient samplings", arXiv:physics/0307138.
    .. [3] A. Chao, T.-J. Shen, "Nonparametric estimation of Shannon's index of diversity when
       there are unseen species in sample", Environ. Ecol. Stat. 10 (2003).
    .. [4] I. Nemenman, F. Shafee, W. Bialek, "Entropy and inference, revisited", NIPS 14 (2002).
    .. [5] J. Hausser, K. Strimmer, "Entropy inference and the James-Stein estimator", JMLR 10
       (2009).

    Examples
    --------
    >>> import infocontrol as ic
    >>> round(ic.entropy([5, 5]), 6)
    0.693147
    >>> round(ic.entropy([5, 5], base=2), 6)
    1.0
    >>> round(ic.entropy([3, 1, 1], estimator="miller_madow"), 4)
    1.1503
    """
    code = _estimator_code(estimator)
    log_base = check_base(base)
    arr = check_counts(counts, "counts")
    positive = np.ascontiguousarray(arr[arr > 0])
    if alphabet_size is None:
        K = arr.size
    else:
        K = check_int(alphabet_size, "alphabet_size", low=1)
        if K < positive.size:
            raise ValueError(
                f"The 'alphabet_size' parameter must be an int in the range [{positive.size}, inf)"
                f" (the number of non-empty bins). Got {K} instead."
            )
    return float(_ek.entropy_of(positive, code, float(K))) / log_base


# --- paired labels ----------------------------------------------------------------------------


def _compact(labels: np.ndarray) -> tuple[np.ndarray, int]:
    """Labels as 0..n-1 codes: kept as they are while their range is small, else factorised."""
    top = int(labels.max()) + 1
    if top <= 2 * labels.size + 1024:
        return labels, top
    uniq, inverse = np.unique(labels, return_inverse=True)
    return np.ascontiguousarray(inverse, dtype=np.int64), int(uniq.size)


class _Joint:
    """Histograms of x overall and given each value of y (CSR over y codes)."""

    __slots__ = ("marginal", "rows", "offsets", "row_n", "n")

    def __init__(self, x: np.ndarray, y: np.ndarray):
        x, nx = _compact(x)
        y, ny = _compact(y)
        self.n = x.size
        marginal = np.bincount(x, minlength=nx)
        self.marginal = np.ascontiguousarray(marginal[marginal > 0])
        if _dense_size(nx, ny, x.size):
            table = np.bincount(y * nx + x, minlength=nx * ny).reshape(ny, nx)
            self.rows, self.offsets = _ck.dense_rows_to_csr(table)
        else:
            keys = np.sort(y * nx + x)
            self.rows, self.offsets = _ck.histogram_rows(keys, nx)
        cumulative = np.concatenate(([0], np.cumsum(self.rows)))
        self.row_n = cumulative[self.offsets[1:]] - cumulative[self.offsets[:-1]]

    def conditional(self, code: int, K: float) -> float:
        alphabet = np.full(self.offsets.size - 1, K)
        h_rows = _ek.grouped_entropy(self.rows, self.offsets, code, alphabet)
        return float(np.dot(self.row_n, h_rows) / self.n)

    def marginal_entropy(self, code: int, K: float) -> float:
        return float(_ek.entropy_of(self.marginal, code, K))

    def panzeri_treves_bias(self, L: float) -> float:
        r_rows = _ek.grouped_bayes_count(self.rows, self.offsets, L)
        r_all = _ek.bayes_count(self.marginal, L)
        used = self.row_n > 0
        return float((np.sum(r_rows[used] - 1.0) - (r_all - 1.0)) / (2.0 * self.n))


def _dense_size(nx: int, ny: int, n: int) -> bool:
    return nx * ny <= max(_DENSE_CELLS_PER_SAMPLE * n, _DENSE_MIN_CELLS)


def _plain_mi(x, y, code, K) -> float:
    if code == 0:
        xc, nx = _compact(x)
        yc, ny = _compact(y)
        if _dense_size(nx, ny, x.size):
            table = np.bincount(yc * nx + xc, minlength=nx * ny)
            return float(_ek.plugin_mi_from_table(table, ny, nx))
    joint = _Joint(x, y)
    return joint.marginal_entropy(code, K) - joint.conditional(code, K)


def _alphabet(x: np.ndarray, alphabet_size) -> int:
    if x.max() >= 2 * x.size:
        seen = int(np.unique(x).size)
    else:
        seen = int(np.count_nonzero(np.bincount(x)))
    if alphabet_size is None:
        return seen
    K = check_int(alphabet_size, "alphabet_size", low=1)
    if K < seen:
        raise ValueError(
            f"The 'alphabet_size' parameter must be an int in the range [{seen}, inf) (the number "
            f"of distinct values of x). Got {K} instead."
        )
    return K


def _extrapolate(values_full, values_half, values_quarter):
    """Intercept of the quadratic in 1/N through (1/N, I1), (2/N, I2), (4/N, I4)."""
    return (8.0 * values_full - 6.0 * values_half + values_quarter) / 3.0


def mutual_information(
    x,
    y,
    *,
    estimator="plugin",
    correction=None,
    base=None,
    rng=None,
    n_shuffles=_DEFAULT_SHUFFLES,
    n_partitions=_DEFAULT_PARTITIONS,
    alphabet_size=None,
) -> float:
    """Mutual information I(X; Y) = H(X) - H(X | Y) of paired integer labels.

    Parameters
    ----------
    x, y : array_like of int, shape (n_samples,)
        Paired non-negative integer labels (whole-valued floats are accepted).
    estimator : str, default="plugin"
        Entropy estimator applied to H(X) and to each H(X | Y = y), see :func:`entropy`.
    correction : {None, "shuffle", "panzeri_treves", "extrapolation"}, default=None
        Bias correction applied to the MI as a whole (see Notes).
    base : float, optional
        Logarithm base; ``None`` means nats.
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Randomness of the ``shuffle`` and ``extrapolation`` corrections.
    n_shuffles : int, default=20
        Number of permuted pairings averaged by ``correction="shuffle"``.
    n_partitions : int, default=4
        Number of random partitions averaged at each data fraction by
        ``correction="extrapolation"``.
    alphabet_size : int, optional
        Number of possible values of x for ``nsb`` and ``shrinkage``; default: the number of
        distinct values of x in the data.

    Returns
    -------
    float
        The estimate, in nats unless ``base`` is given. Bias-corrected estimates can be
        slightly negative when the true MI is near zero; they are not clipped.

    Raises
    ------
    ValueError
        Empty, non-1-D, negative, NaN or non-integer labels; different lengths of ``x`` and
        ``y``; an unknown ``estimator`` or ``correction`` (the message lists the valid names);
        ``correction="panzeri_treves"`` with an estimator other than ``"plugin"``.
    TypeError
        Non-integer label arrays or parameters of the wrong type.

    Notes
    -----
    H(X | Y) = sum_y p(y) H-hat(X | Y = y), the convention of eqs. (1)-(3) of Fleer & Ritter
    with X the next state and Y the action. For ``plugin`` this equals
    ``sklearn.metrics.mutual_info_score`` and is symmetric in x and y; it is biased upward by
    about [sum_y (R_y - 1) - (R - 1)] / (2N) (R: relevant bins).

    Corrections:

    - ``shuffle`` (Panzeri et al. 2007): subtract the mean MI over ``n_shuffles`` random
      pairings (y permuted), which estimates the bias of an independent pair with the same
      marginals. Costs ``n_shuffles`` extra estimates.
    - ``panzeri_treves`` (Panzeri & Treves 1996): subtract [sum_y (R_y - 1) - (R - 1)] / (2N),
      with the relevant bins R estimated by Bayesian bin counting: R is the number of bins at
      which, with posterior-mean probabilities (n_i + 1)/(N + R), the expected number of
      occupied bins equals the observed one (capped at the alphabet size). Plug-in only.
      Counting only observed bins (Miller-Madow) removes much less of the bias when the
      conditional histograms are undersampled.
    - ``extrapolation`` (Strong et al. 1998): the estimate on the whole data and averaged over
      ``n_partitions`` random partitions into halves and quarters; the quadratic
      I(N) = I_inf + a/N + b/N^2 through these three points gives I_inf = (8 I_1 - 6 I_2 + I_4)/3.

    Cost: one pass of counting (bincount, or a sort when the joint table would be large), linear
    in the samples.

    References
    ----------
    .. [1] S. Panzeri, A. Treves, "Analytical estimates of limited sampling biases in different
       information measures", Network 7 (1996).
    .. [2] S. Panzeri, R. Senatore, M. Montemurro, R. Petersen, "Correcting for the sampling bias
       problem in spike train information measures", J. Neurophysiol. 98 (2007).
    .. [3] S. P. Strong et al., "Entropy and information in neural spike trains", PRL 80 (1998).

    Examples
    --------
    >>> import infocontrol as ic
    >>> round(ic.mutual_information([0, 0, 1, 1], [0, 0, 1, 1]), 6)
    0.693147
    >>> round(ic.mutual_information([0, 1, 0, 1], [0, 0, 1, 1]), 6)
    0.0
    """
    code = _estimator_code(estimator)
    check_option_or_none(correction, "correction", MI_CORRECTIONS)
    rng = check_rng(rng, "mutual_information")
    log_base = check_base(base)
    x = check_labels(x, "x")
    y = check_labels(y, "y")
    check_same_length(x=x, y=y)
    # The plug-in needs no alphabet; skip counting it.
    needs_alphabet = code or alphabet_size is not None or correction == "panzeri_treves"
    K = float(_alphabet(x, alphabet_size)) if needs_alphabet else 1.0
    if correction == "panzeri_treves" and estimator != "plugin":
        raise ValueError(
            "correction='panzeri_treves' corrects the plug-in bias and needs estimator='plugin'; "
            f"got estimator={estimator!r}."
        )
    if correction == "shuffle":
        n_shuffles = check_int(n_shuffles, "n_shuffles", low=1)
    if correction == "extrapolation":
        n_partitions = check_int(n_partitions, "n_partitions", low=1)

    value = _plain_mi(x, y, code, K)
    if correction == "panzeri_treves":
        value -= _Joint(x, y).panzeri_treves_bias(K)
    elif correction == "shuffle":
        gen = as_generator(rng)
        null = 0.0
        for _ in range(n_shuffles):
            null += _plain_mi(x, gen.permutation(y), code, K)
        value -= null / n_shuffles
    elif correction == "extrapolation":
        gen = as_generator(rng)
        fractions = []
        for n_parts in (2, 4):
            total = 0.0
            for _ in range(n_partitions):
                for part in np.array_split(gen.permutation(x.size), n_parts):
                    total += _plain_mi(x[part], y[part], code, K) if part.size else 0.0
            fractions.append(total / (n_partitions * n_parts))
        value = _extrapolate(value, fractions[0], fractions[1])
    return float(value) / log_base


def conditional_entropy(x, given, *, estimator="plugin", alphabet_size=None, base=None) -> float:
    """Conditional entropy H(X | Y) = sum_y p(y) H-hat(X | Y = y) of paired integer labels.

    Parameters
    ----------
    x, given : array_like of int, shape (n_samples,)
        Paired non-negative integer labels; ``given`` is the conditioning variable Y.
    estimator : str, default="plugin"
        Entropy estimator applied to each H(X | Y = y), see :func:`entropy`.
    alphabet_size : int, optional
        Number of possible values of x for ``nsb`` and ``shrinkage``; default: the number of
        distinct values of x in the data.
    base : float, optional
        Logarithm base; ``None`` means nats.

    Returns
    -------
    float
        The estimate, in nats unless ``base`` is given.

    Raises
    ------
    ValueError
        Empty, non-1-D, negative, NaN or non-integer labels; different lengths; an unknown
        ``estimator`` (the message lists the valid names).
    TypeError
        Non-integer label arrays.

    Notes
    -----
    p(y) is the empirical frequency of y. For ``plugin`` this is exactly H(X, Y) - H(Y) and is
    biased low by about sum_y (R_y - 1) / (2N). Cost linear in the samples.

    References
    ----------
    .. [1] T. M. Cover, J. A. Thomas, "Elements of Information Theory", 2nd ed., Wiley (2006).

    Examples
    --------
    >>> import infocontrol as ic
    >>> round(ic.conditional_entropy([0, 1, 0, 1], given=[0, 0, 1, 1]), 6)
    0.693147
    >>> ic.conditional_entropy([0, 0, 1, 1], given=[0, 0, 1, 1])
    0.0
    """
    code = _estimator_code(estimator)
    log_base = check_base(base)
    x = check_labels(x, "x")
    given = check_labels(given, "given")
    check_same_length(x=x, given=given)
    K = float(_alphabet(x, alphabet_size))
    return _Joint(x, given).conditional(code, K) / log_base
