"""rank_correlation on the reference paper's Table 1 and against scipy's permutation test."""

import numpy as np
import pytest
from scipy import stats

from infocontrol import rank_correlation

# The paper's Table 1 (Fleer & Ritter, ICANN 2017): R_global of learning and M(S, A_i) in nats.
R_GLOBAL = [1183.25, 650.54, 547.02, 472.00, 235.93, 135.96]
MUTUAL_INFORMATION = [1.8147, 1.7786, 1.7581, 1.8038, 1.7645, 1.7364]


def test_table1_gives_the_papers_correlations():
    rc = rank_correlation(MUTUAL_INFORMATION, R_GLOBAL, n_bootstrap=2000, rng=0)
    assert rc.spearman == pytest.approx(0.714, abs=5e-4)
    assert rc.kendall == pytest.approx(0.600, abs=5e-4)
    assert rc.exact and rc.n == 6
    lo, hi = rc.spearman_ci
    assert -1.0 <= lo < rc.spearman <= hi <= 1.0
    lo, hi = rc.kendall_ci
    assert -1.0 <= lo < rc.kendall <= hi <= 1.0


def test_exact_p_value_matches_scipy_enumeration():
    rc = rank_correlation(MUTUAL_INFORMATION, R_GLOBAL, n_bootstrap=0)

    def rho(x):
        return stats.spearmanr(x, R_GLOBAL).statistic

    ref = stats.permutation_test(
        (MUTUAL_INFORMATION,), rho, permutation_type="pairings", n_resamples=np.inf
    )
    assert rc.p_value == pytest.approx(ref.pvalue, rel=1e-12)
    kendall_ref = stats.kendalltau(MUTUAL_INFORMATION, R_GLOBAL, method="exact").pvalue
    assert rc.kendall_p_value == pytest.approx(kendall_ref, rel=1e-9)
    assert np.isnan(rc.spearman_ci[0])


def test_perfect_agreement_and_reversal():
    x = [1, 2, 3, 4, 5]
    up = rank_correlation(x, [10, 20, 30, 40, 50], n_bootstrap=200, rng=0)
    down = rank_correlation(x, [5, 4, 3, 2, 1], n_bootstrap=200, rng=0)
    assert up.spearman == pytest.approx(1.0) and up.kendall == pytest.approx(1.0)
    assert down.spearman == pytest.approx(-1.0) and down.kendall == pytest.approx(-1.0)
    assert up.p_value == pytest.approx(2 / 120)


def test_monte_carlo_p_value_for_larger_n_is_close_to_scipy():
    rng = np.random.default_rng(1)
    x = rng.normal(size=14)
    y = x + rng.normal(size=14)
    rc = rank_correlation(x, y, n_bootstrap=500, n_permutations=20000, rng=2)
    assert not rc.exact
    assert rc.spearman == pytest.approx(stats.spearmanr(x, y).statistic)
    assert rc.kendall == pytest.approx(stats.kendalltau(x, y).statistic)
    assert rc.kendall_p_value == pytest.approx(
        stats.kendalltau(x, y, method="exact").pvalue, abs=0.01
    )


def test_same_rng_same_interval():
    a = rank_correlation(MUTUAL_INFORMATION, R_GLOBAL, n_bootstrap=300, rng=3)
    b = rank_correlation(MUTUAL_INFORMATION, R_GLOBAL, n_bootstrap=300, rng=3)
    assert a == b


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="same length"):
        rank_correlation([1, 2, 3], [1, 2])
    with pytest.raises(ValueError, match="At least 3"):
        rank_correlation([1, 2], [1, 2])
    with pytest.raises(ValueError, match="'y' is constant"):
        rank_correlation([1, 2, 3], [1, 1, 1])
    with pytest.raises(ValueError, match="'x' contains NaN"):
        rank_correlation([1, np.nan, 3], [1, 2, 3])
    with pytest.raises(ValueError, match="'confidence'"):
        rank_correlation([1, 2, 3], [1, 2, 3], confidence=1.5)
