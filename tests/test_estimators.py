"""Entropy and MI estimators: peers, formulas (tests/naive.py), bias regimes, validation."""

import numpy as np
import pytest
import scipy.stats
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.metrics import mutual_info_score

import infocontrol as ic
from infocontrol._kernels import entropy as kernels
from tests import naive
from tests.strategies import histograms, paired_labels

# --- peers ------------------------------------------------------------------------------------


@given(histograms())
def test_plugin_equals_scipy(counts):
    assert ic.entropy(counts) == pytest.approx(scipy.stats.entropy(counts), abs=1e-10)
    assert ic.entropy(counts, base=2) == pytest.approx(
        scipy.stats.entropy(counts, base=2), abs=1e-10
    )


@given(paired_labels())
def test_plugin_mi_equals_sklearn(xy):
    x, y = xy
    assert ic.mutual_information(x, y) == pytest.approx(mutual_info_score(x, y), abs=1e-10)


@pytest.mark.parametrize("scale", [1, 10**9])
def test_plugin_mi_equals_sklearn_large(scale):
    # Both the dense-table path and (with huge, sparse labels) the sorting path.
    rng = np.random.default_rng(0)
    x = rng.integers(0, 3000, 20_000) * scale
    y = (x // scale + rng.integers(0, 40, x.size)) % 97 * scale
    assert ic.mutual_information(x, y) == pytest.approx(mutual_info_score(x, y), abs=1e-10)
    xs, ys = x // scale, y // scale
    assert ic.mutual_information(x, y, estimator="miller_madow") == pytest.approx(
        naive.mutual_information(xs, ys, "miller_madow"), abs=1e-10
    )


# --- each estimator equals its formula -----------------------------------------------------------


@pytest.mark.parametrize(
    "estimator", ["plugin", "miller_madow", "grassberger", "chao_shen", "shrinkage"]
)
@given(counts=histograms())
def test_estimator_matches_formula(estimator, counts):
    K = counts.size
    expected = naive.entropy(counts, estimator, K)
    assert ic.entropy(counts, estimator=estimator) == pytest.approx(expected, rel=1e-10, abs=1e-12)


@settings(max_examples=30)
@given(counts=histograms(max_bins=8, max_count=12))
def test_jackknife_matches_literal_leave_one_out(counts):
    expected = naive.jackknife(counts)
    assert ic.entropy(counts, estimator="jackknife") == pytest.approx(expected, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_nsb_matches_numerical_integration_over_xi(seed):
    rng = np.random.default_rng(seed)
    K = int(rng.integers(2, 60))
    N = int(rng.integers(1, 300))
    p = rng.dirichlet(np.full(K, rng.choice([0.05, 0.5, 1.0, 5.0])))
    counts = np.bincount(rng.choice(K, N, p=p), minlength=K)
    assert ic.entropy(counts, estimator="nsb") == pytest.approx(naive.nsb(counts, K), rel=1e-8)


def test_nsb_known_alphabet_larger_than_histogram():
    counts = np.array([3, 1, 1, 0, 2])
    assert ic.entropy(counts, estimator="nsb", alphabet_size=40) == pytest.approx(
        naive.nsb(counts, 40), rel=1e-8
    )
    # A larger assumed alphabet means more unseen mass and a higher estimate.
    assert ic.entropy(counts, estimator="nsb", alphabet_size=40) > ic.entropy(
        counts, estimator="nsb"
    )


@given(counts=histograms(max_bins=12, max_count=30), extra=st.integers(0, 30))
def test_bayes_count_matches_scan(counts, extra):
    positive = counts[counts > 0]
    L = float(positive.size + extra)
    assert kernels.bayes_count(positive, L) == naive.bayes_count(positive, L)


@settings(max_examples=30)
@given(xy=paired_labels(max_n=120))
def test_panzeri_treves_matches_formula(xy):
    x, y = xy
    value = ic.mutual_information(x, y, correction="panzeri_treves")
    assert value == pytest.approx(naive.panzeri_treves_mi(x, y), abs=1e-10)


@pytest.mark.parametrize("estimator", ic.ENTROPY_ESTIMATORS)
def test_mi_and_conditional_entropy_use_the_estimator_on_each_term(estimator):
    rng = np.random.default_rng(4)
    x = rng.integers(0, 9, 150)
    y = (x + rng.integers(0, 3, 150)) % 5
    assert ic.mutual_information(x, y, estimator=estimator) == pytest.approx(
        naive.mutual_information(x, y, estimator), rel=1e-8, abs=1e-10
    )
    h_x = naive.entropy(np.bincount(x), estimator, len(set(x)))
    assert ic.conditional_entropy(x, given=y, estimator=estimator) == pytest.approx(
        h_x - naive.mutual_information(x, y, estimator), rel=1e-8, abs=1e-10
    )


def test_extrapolation_is_the_quadratic_intercept():
    # A function with exact form c + a/N + b/N^2 is recovered exactly by the three-point fit.
    N = 1000.0
    c, a, b = 0.3, 5.0, 70.0

    def f(n):
        return c + a / n + b / n**2

    from infocontrol.estimators import _extrapolate

    assert _extrapolate(f(N), f(N / 2), f(N / 4)) == pytest.approx(c, rel=1e-12)


# --- bias regimes at K = 10^4 --------------------------------------------------------------------


def _bias_removed(estimator, p, N, seeds, alphabet_size=None):
    truth = -np.sum(p * np.log(p))
    plug, est = [], []
    for seed in seeds:
        counts = np.random.default_rng(seed).multinomial(N, p)
        plug.append(ic.entropy(counts) - truth)
        est.append(ic.entropy(counts, estimator=estimator, alphabet_size=alphabet_size) - truth)
    return 1 - abs(np.mean(est)) / abs(np.mean(plug))


K = 10_000


@pytest.mark.parametrize("estimator", ["miller_madow", "jackknife", "grassberger"])
def test_well_sampled_zipf_bias(estimator):
    p = 1.0 / np.arange(1, K + 1) ** 0.7
    p /= p.sum()
    assert _bias_removed(estimator, p, 200_000, range(5)) >= 2 / 3


@pytest.mark.parametrize(
    "estimator, fraction",
    [("nsb", 0.95), ("chao_shen", 2 / 3), ("grassberger", 2 / 3), ("jackknife", 2 / 3)],
)
def test_undersampled_dirichlet_bias(estimator, fraction):
    p = np.random.default_rng(123).dirichlet(np.ones(K))
    assert _bias_removed(estimator, p, 5_000, range(3), alphabet_size=K) >= fraction


# --- null MI: X with 10^4 values, Y with 30, independent, N = 2*10^5 ---------------------------


@pytest.fixture(scope="module")
def null_pair():
    rng = np.random.default_rng(2017)
    return rng.integers(0, 10_000, 200_000), rng.integers(0, 30, 200_000)


def test_null_mi_plugin_is_biased(null_pair):
    x, y = null_pair
    assert 0.75 < ic.mutual_information(x, y) < 0.83


def test_null_mi_shuffle_and_nsb(null_pair):
    x, y = null_pair
    assert abs(ic.mutual_information(x, y, correction="shuffle", rng=1, n_shuffles=5)) < 0.05
    assert abs(ic.mutual_information(x, y, estimator="nsb")) < 0.05


def test_null_mi_panzeri_treves_beats_observed_bin_count(null_pair):
    x, y = null_pair
    plug = ic.mutual_information(x, y)
    pt = ic.mutual_information(x, y, correction="panzeri_treves")
    assert 1 - abs(pt) / plug >= 0.75
    # Counting only the observed bins (Miller-Madow on each term) removes far less.
    mm = ic.mutual_information(x, y, estimator="miller_madow")
    assert 1 - mm / plug < 0.6


def test_corrections_are_reproducible_with_a_seed(null_pair):
    x, y = null_pair
    x, y = x[:5000], y[:5000]
    for correction in ("shuffle", "extrapolation"):
        a = ic.mutual_information(x, y, correction=correction, rng=7)
        b = ic.mutual_information(x, y, correction=correction, rng=np.random.default_rng(7))
        assert a == b
        assert a < ic.mutual_information(x, y)


# --- validation --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "counts, error, match",
    [
        ([], ValueError, "'counts' is empty"),
        ([[1, 2]], ValueError, "'counts' must be a 1-D"),
        ([1, -1], ValueError, "'counts' contains negative"),
        ([1.5, 2], ValueError, "'counts' contains non-integer"),
        ([1.0, np.nan], ValueError, "'counts' contains NaN"),
        ([0, 0], ValueError, "'counts' sums to zero"),
        (["a", "b"], TypeError, "'counts' must hold integer counts"),
    ],
)
def test_entropy_rejects_bad_counts(counts, error, match):
    with pytest.raises(error, match=match):
        ic.entropy(counts)


def test_entropy_rejects_bad_options():
    with pytest.raises(ValueError, match="'estimator' parameter must be one of 'plugin'"):
        ic.entropy([1, 2], estimator="ml")
    with pytest.raises(ValueError, match="'alphabet_size' parameter must be an int in the range"):
        ic.entropy([1, 2, 3], estimator="nsb", alphabet_size=2)
    with pytest.raises(TypeError, match="'alphabet_size'"):
        ic.entropy([1, 2], estimator="nsb", alphabet_size=2.5)
    with pytest.raises(ValueError, match="'base'"):
        ic.entropy([1, 2], base=1)
    with pytest.raises(ValueError, match="'base'"):
        ic.entropy([1, 2], base=-2)


def test_mi_rejects_bad_input():
    with pytest.raises(ValueError, match="same length"):
        ic.mutual_information([0, 1], [0, 1, 1])
    with pytest.raises(ValueError, match="'x' is empty"):
        ic.mutual_information([], [])
    with pytest.raises(ValueError, match="'y' contains negative"):
        ic.mutual_information([0, 1], [0, -1])
    with pytest.raises(ValueError, match="'x' contains NaN"):
        ic.mutual_information([0, np.nan], [0, 1])
    with pytest.raises(ValueError, match="'correction' parameter must be None or one of 'shuffle'"):
        ic.mutual_information([0, 1], [0, 1], correction="bootstrap")
    with pytest.raises(ValueError, match="needs estimator='plugin'"):
        ic.mutual_information([0, 1], [0, 1], estimator="nsb", correction="panzeri_treves")
    with pytest.raises(ValueError, match="'n_shuffles'"):
        ic.mutual_information([0, 1], [0, 1], correction="shuffle", n_shuffles=0)
    with pytest.raises(TypeError, match="'given' must hold integer labels"):
        ic.conditional_entropy([0, 1], given=["a", "b"])


def test_exported_name_tuples():
    assert ic.ENTROPY_ESTIMATORS == (
        "plugin",
        "miller_madow",
        "jackknife",
        "grassberger",
        "chao_shen",
        "nsb",
        "shrinkage",
    )
    assert ic.MI_CORRECTIONS == ("shuffle", "panzeri_treves", "extrapolation")


# --- huge totals (issue 10, item 5) ------------------------------------------------------------

_HUGE = {
    "equal 2**40": [2**39, 2**39],
    "3:1 2**40": [3 * 2**38, 2**38],
    "small and huge 2**40": [1, 2, 3, 17, 2**40 - 23],
    "equal 2**52": [2**51, 2**51],
    "mixed 2**52": [1, 5, 2**50, 3 * 2**50 - 6],
}


@pytest.mark.parametrize("name", list(_HUGE))
@pytest.mark.parametrize("estimator", [e for e in ic.ENTROPY_ESTIMATORS if e != "nsb"])
def test_estimators_exact_at_huge_totals(estimator, name):
    counts = _HUGE[name]
    expected = float(naive.entropy_mp(counts, estimator))  # 50 digits
    # A few ulps of ln N ~ 36: the float64 resolution of any estimate of this size.
    assert ic.entropy(counts, estimator=estimator) == pytest.approx(expected, rel=1e-14, abs=2e-14)
    # The same histogram as uint64 and as whole-valued floats.
    for dtype in (np.uint64, np.float64):
        assert ic.entropy(np.array(counts, dtype=dtype), estimator=estimator) == pytest.approx(
            expected, rel=1e-14, abs=2e-14
        )


@pytest.mark.parametrize("total", [2**40, 2**52])
def test_nsb_exact_at_huge_totals(total):
    # Two equal counts: E[H | beta] = psi(N + 2 beta + 1) - psi(N/2 + beta + 1) = ln 2 - 1/(2N)
    # + O(1/N^2) wherever the posterior has mass (naive.entropy_mp agrees: 0.69314718055949054 at
    # 2**40, 0.69314718055994518 at 2**52, ~80 s each).
    counts = np.array([total // 2, total // 2], dtype=np.uint64)
    expected = np.log(2.0) - 0.5 / total
    assert ic.entropy(counts, estimator="nsb") == pytest.approx(expected, rel=0, abs=1e-14)
    # 3:1 at 2**40 (naive.entropy_mp(c, "nsb"), 85 s)
    assert ic.entropy([3 * 2**38, 2**38], estimator="nsb") == pytest.approx(
        0.56233514461901546, rel=0, abs=1e-14
    )


@pytest.mark.parametrize("estimator", ic.ENTROPY_ESTIMATORS)
@pytest.mark.parametrize(
    "counts",
    [
        [1e30, 1e30],
        np.array([2**63, 2**63], dtype=np.uint64),
        np.array([2**64 - 1, 1], dtype=np.uint64),
        [2**52, 2**52 + 2],
        [2**59, 2**59],
        np.full(2048, 2**53, dtype=np.int64),  # an int64 sum would wrap
    ],
    ids=["float 1e30", "uint64 2**63", "uint64 2**64-1", "2**53+2", "2**60", "int64 wrap"],
)
def test_entropy_rejects_totals_beyond_2_53(estimator, counts):
    with pytest.raises(ValueError, match=r"'counts' must sum to at most 2\*\*53"):
        ic.entropy(counts, estimator=estimator)


def test_entropy_accepts_a_total_of_exactly_2_53():
    assert ic.entropy([2**52, 2**52], estimator="jackknife") == pytest.approx(
        np.log(2.0), abs=1e-15
    )


# --- rng and huge labels (issue 10, item 10) ---------------------------------------------------


@pytest.mark.parametrize("bad, error", [(-1, ValueError), ("abc", TypeError), (1.5, TypeError)])
def test_bad_rng_is_named_everywhere(bad, error):
    x = [0, 1, 0, 1, 1, 0]
    match = r"The 'rng' parameter of {} must be None, an int in the range \[0, inf\)"
    with pytest.raises(error, match=match.format("mutual_information")):
        ic.mutual_information(x, x, correction="shuffle", rng=bad)
    with pytest.raises(error, match=match.format("mutual_information")):
        ic.mutual_information(x, x, rng=bad)  # checked even when no correction draws from it
    with pytest.raises(error, match=match.format("control_information")):
        ic.control_information(x, x, x, rng=bad)
    with pytest.raises(error, match=match.format("empowerment")):
        ic.empowerment(x, x, x, rng=bad)
    with pytest.raises(error, match=match.format("rank_correlation")):
        ic.rank_correlation([1, 2, 3, 4], [1, 3, 2, 4], rng=bad)
    with pytest.raises(error, match=match.format("VoronoiDiscretizer")):
        ic.VoronoiDiscretizer(2, rng=bad).fit(np.arange(10.0)[:, None])
    with pytest.raises(error, match=match.format("random_walk")):
        from infocontrol.testing import FiniteMDPEnv

        ic.random_walk(FiniteMDPEnv.random(3, 2, rng=0), 5, rng=bad)


@pytest.mark.parametrize("rng", [None, 0, np.int64(7), np.random.SeedSequence(3)])
def test_valid_rng_values_are_accepted(rng):
    x = [0, 1, 0, 1, 1, 0]
    ic.mutual_information(x, x, correction="shuffle", rng=rng)
    ic.mutual_information(x, x, correction="shuffle", rng=np.random.default_rng(rng))


@pytest.mark.parametrize(
    "labels",
    [
        np.array([2**63, 0, 1], dtype=np.uint64),
        np.array([2**64 - 1, 0, 1], dtype=np.uint64),
        np.array([1e19, 0.0, 1.0]),
    ],
)
def test_labels_beyond_int64_are_reported_as_too_large_not_negative(labels):
    with pytest.raises(ValueError, match=r"'x' contains the label .*above the largest supported"):
        ic.mutual_information(labels, [0, 1, 1])
    with pytest.raises(ValueError, match=r"'next_states' contains the label .*above the largest"):
        ic.control_information([0, 0, 0], [0, 1, 1], labels)


def test_uint64_labels_below_2_63_work():
    x = np.array([2**63 - 1, 0, 2**63 - 1, 0], dtype=np.uint64)
    assert ic.mutual_information(x, [0, 1, 0, 1]) == pytest.approx(np.log(2.0))


def test_bad_rng_is_named_in_the_learning_api():
    from infocontrol.learning import QLambda, TileCoding

    match = r"The 'rng' parameter of {} must be None, an int in the range \[0, inf\)"
    with pytest.raises(ValueError, match=match.format("TileCoding")):
        TileCoding([0.0], [1.0], n_tilings=2, tiles_per_dim=2, offsets="random", rng=-1)
    rep = TileCoding([0.0], [1.0], n_tilings=2, tiles_per_dim=2)
    with pytest.raises(TypeError, match=match.format("QLambda")):
        QLambda(rep, n_actions=2, lam=0.9, gamma=0.9, epsilon=0.1, step_size=0.1, rng="abc")
    with pytest.raises(TypeError, match=match.format("QLambda.act")):
        QLambda(rep, n_actions=2, lam=0.9, gamma=0.9, epsilon=0.1, step_size=0.1, rng=0).act(
            [0.5], rng="abc"
        )
