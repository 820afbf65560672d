"""The study engine's rank statistics: correlation_over_runs, pooled_spearman,
hierarchical_spearman, holm."""

import itertools

import numpy as np
import pytest
from scipy import stats

import infocontrol as ic
from infocontrol.study import (
    HierarchicalSpearman,
    correlation_over_runs,
    hierarchical_spearman,
    holm,
    pooled_spearman,
)


def _naive_p_greater(x, y):
    """One-sided exact permutation p of Spearman's rho, by enumeration."""
    rho = stats.spearmanr(x, y).statistic
    null = [stats.spearmanr(x, np.asarray(y)[list(p)]).statistic
            for p in itertools.permutations(range(len(x)))]  # fmt: skip
    return np.mean(np.asarray(null) >= rho - 1e-12)


def _naive_holm(p):
    p = np.asarray(p, dtype=float)
    m, order = len(p), np.argsort(p, kind="stable")
    out, running = np.empty(m), 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * p[i])
        out[i] = min(1.0, running)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_single_runs_agree_with_rank_correlation_and_enumeration(seed):
    rng = np.random.default_rng(seed)
    x, y = rng.random((6, 1)), rng.random((6, 1))
    rc = correlation_over_runs(x, y, n_bootstrap=0, rng=0)
    ref = ic.rank_correlation(x[:, 0], y[:, 0], n_bootstrap=0)
    assert rc.spearman == pytest.approx(ref.spearman)
    assert rc.kendall == pytest.approx(ref.kendall)
    assert rc.p_two_sided == pytest.approx(ref.p_value)
    assert rc.p_greater == pytest.approx(_naive_p_greater(x[:, 0], y[:, 0]))
    assert rc.exact


def test_item_means_are_what_is_ranked():
    rng = np.random.default_rng(3)
    x, y = rng.random((7, 4)), rng.random((7, 9))
    rc = correlation_over_runs(x, y, n_bootstrap=0)
    assert rc.spearman == pytest.approx(stats.spearmanr(x.mean(1), y.mean(1)).statistic)


def test_runs_without_noise_give_an_interval_of_one_point():
    x = np.repeat(np.arange(5.0)[:, None], 3, axis=1)
    y = np.repeat(np.array([0.0, 2.0, 1.0, 3.0, 4.0])[:, None], 4, axis=1)
    rc = correlation_over_runs(x, y, n_bootstrap=300, rng=0)
    assert rc.spearman_ci == pytest.approx((rc.spearman, rc.spearman))
    assert rc.kendall_ci == pytest.approx((rc.kendall, rc.kendall))


def test_noisier_runs_give_wider_intervals():
    rng = np.random.default_rng(0)
    base = np.arange(8.0)[:, None]
    width = []
    for noise in (0.5, 3.0):
        x = base + noise * rng.standard_normal((8, 5))
        y = base + noise * rng.standard_normal((8, 5))
        lo, hi = correlation_over_runs(x, y, n_bootstrap=500, rng=1).spearman_ci
        width.append(hi - lo)
    assert width[1] > width[0]


def test_same_seed_same_result_and_paired_replicates():
    rng = np.random.default_rng(1)
    x1, x2, y = rng.random((6, 4)), rng.random((6, 4)), rng.random((6, 5))
    a = correlation_over_runs(x1, y, n_bootstrap=50, rng=7)
    b = correlation_over_runs(x1, y, n_bootstrap=50, rng=7)
    np.testing.assert_array_equal(a.bootstrap, b.bootstrap)
    # Another predictor with the same seed resamples the same runs: identical data, identical
    # replicates; shifting a predictor by a constant changes nothing.
    c = correlation_over_runs(x1 + 5.0, y, n_bootstrap=50, rng=7)
    np.testing.assert_array_equal(a.bootstrap, c.bootstrap)
    assert correlation_over_runs(x2, y, n_bootstrap=50, rng=7).spearman != a.spearman


def test_many_items_use_monte_carlo_permutations():
    rng = np.random.default_rng(2)
    x = np.arange(12.0)[:, None] + rng.random((12, 2))
    rc = correlation_over_runs(x, x + 0.01, n_bootstrap=0, n_permutations=2000, rng=0)
    assert not rc.exact and rc.p_greater == pytest.approx(1 / 2001)


def test_p_values_are_calibrated_under_independence():
    rng = np.random.default_rng(5)
    ps = [correlation_over_runs(rng.random((6, 2)), rng.random((6, 2)), n_bootstrap=0).p_greater
          for _ in range(300)]  # fmt: skip
    assert 0.02 < np.mean(np.asarray(ps) <= 0.05) < 0.09
    assert 0.4 < np.mean(ps) < 0.6


@pytest.mark.parametrize(
    ("x", "y", "match"),
    [
        (np.ones((3,)), np.ones((3, 2)), "2-D"),
        (np.random.default_rng(0).random((4, 2)), np.random.default_rng(0).random((5, 2)), "same"),
        (np.random.default_rng(0).random((2, 2)), np.random.default_rng(0).random((2, 2)), "3"),
        (np.array([[0.0], [np.nan], [1.0]]), np.ones((3, 1)), "NaN"),
        (np.ones((4, 2)), np.random.default_rng(0).random((4, 2)), "constant"),
    ],
)
def test_bad_input_names_the_parameter(x, y, match):
    with pytest.raises(ValueError, match=match):
        correlation_over_runs(x, y, n_bootstrap=0)


def test_bad_counts_name_the_parameter():
    x = np.random.default_rng(0).random((4, 2))
    with pytest.raises(ValueError, match="n_bootstrap"):
        correlation_over_runs(x, x, n_bootstrap=-1)
    with pytest.raises(ValueError, match="confidence"):
        correlation_over_runs(x, x, confidence=1.0)


def test_hierarchical_bootstrap_resamples_the_items_as_well_as_the_runs():
    # Runs identical within every item: a bootstrap over runs alone would give the observed
    # rho in every replicate; resampling the items moves it.
    means = np.array([1.0, 3.0, 2.0, 5.0, 4.0, 6.0])
    x = np.arange(6.0)[:, None] + np.zeros((6, 3))
    y = means[:, None] + np.zeros((6, 10))
    rho, ci, reps = hierarchical_spearman(x, y, n_bootstrap=500, rng=0)
    assert rho == pytest.approx(stats.spearmanr(x.mean(1), y.mean(1)).statistic)
    assert ci[0] < rho <= ci[1] and ci[1] - ci[0] > 0.2
    assert np.isfinite(reps).mean() > 0.9
    # Items in perfect order without run noise: every replicate is 1 (a duplicated item ties
    # in both); runs that cross their neighbours' move it: the runs are resampled too.
    ordered = np.arange(6.0)[:, None] + np.zeros((6, 10))
    assert hierarchical_spearman(x, ordered, n_bootstrap=500, rng=0)[1] == (1, 1)
    crossing = x + np.array([-1.5, 0.0, 1.5])  # run means still in order, single runs not
    low, high = hierarchical_spearman(crossing, ordered, n_bootstrap=500, rng=0)[1]
    assert low < 1 and high == 1


def test_hierarchical_bootstrap_pairs_predictors_given_one_seed():
    rng = np.random.default_rng(2)
    y = rng.normal(size=(8, 10))
    x = rng.normal(size=(8, 3))
    # Doubling a predictor (exact in floating point) ranks its means alike: with one seed, the
    # same replicates.
    a = hierarchical_spearman(x, y, n_bootstrap=300, rng=5)[2]
    b = hierarchical_spearman(2 * x, y, n_bootstrap=300, rng=5)[2]
    np.testing.assert_array_equal(a, b)
    c = hierarchical_spearman(2 * x, y, n_bootstrap=300, rng=6)[2]
    assert not np.array_equal(a, c)


def test_hierarchical_result_is_a_named_tuple_of_rho_ci_and_replicates():
    rng = np.random.default_rng(3)
    x, y = rng.random((7, 4)), rng.random((7, 9))
    res = hierarchical_spearman(x, y, n_bootstrap=200, confidence=0.9, rng=1)
    assert isinstance(res, HierarchicalSpearman)
    rho, ci, reps = res
    assert (rho, ci) == res[:2] == (res.spearman, res.ci)
    assert rho == pytest.approx(stats.spearmanr(x.mean(1), y.mean(1)).statistic)
    assert rho == pytest.approx(correlation_over_runs(x, y, n_bootstrap=0).spearman)
    ok = reps[np.isfinite(reps)]
    assert reps.shape == (200,) and ci == pytest.approx(tuple(np.quantile(ok, [0.05, 0.95])))
    np.testing.assert_array_equal(reps, hierarchical_spearman(x, y, n_bootstrap=200, rng=1)[2])


def test_hierarchical_interval_contains_the_runs_only_one_in_spread():
    # Resampling the items as well as the runs cannot make the replicates less spread.
    rng = np.random.default_rng(8)
    truth = rng.random(10)
    x = truth[:, None] + 0.3 * rng.standard_normal((10, 5))
    y = truth[:, None] + 0.3 * rng.standard_normal((10, 6))
    runs = correlation_over_runs(x, y, n_bootstrap=2000, n_permutations=1, rng=0).spearman_ci
    sets = hierarchical_spearman(x, y, rng=0).ci
    assert sets[1] - sets[0] > runs[1] - runs[0]


def test_hierarchical_constant_predictor_gives_nan_not_an_error():
    x = np.ones((5, 2))
    res = hierarchical_spearman(x, np.random.default_rng(0).random((5, 3)), n_bootstrap=50, rng=0)
    assert np.isnan(res.spearman) and np.all(np.isnan(res.ci)) and np.all(np.isnan(res.bootstrap))


@pytest.mark.parametrize(
    ("x", "y", "match"),
    [
        (np.ones((3,)), np.ones((3, 2)), "'predictor'.*2-D"),
        (np.ones((3, 2)), np.ones((3, 0)), "'outcome'.*2-D"),
        (np.random.default_rng(0).random((4, 2)), np.random.default_rng(0).random((5, 2)), "same"),
        (np.random.default_rng(0).random((2, 2)), np.random.default_rng(0).random((2, 2)), "3"),
        (np.array([[0.0], [np.nan], [1.0]]), np.ones((3, 1)), "'predictor'.*NaN"),
        (np.ones((3, 1)), np.array([[0.0], [np.inf], [1.0]]), "'outcome'.*infinite"),
    ],
)
def test_hierarchical_bad_input_names_the_parameter(x, y, match):
    with pytest.raises(ValueError, match=match):
        hierarchical_spearman(x, y, n_bootstrap=10)


def test_hierarchical_bad_settings_name_the_parameter():
    x = np.random.default_rng(0).random((4, 2))
    for n in (0, -1):
        with pytest.raises(ValueError, match="n_bootstrap"):
            hierarchical_spearman(x, x, n_bootstrap=n)
    with pytest.raises(TypeError, match="n_bootstrap"):
        hierarchical_spearman(x, x, n_bootstrap=2.5)
    for c in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="confidence"):
            hierarchical_spearman(x, x, confidence=c)
    with pytest.raises(TypeError, match="rng"):
        hierarchical_spearman(x, x, rng="seed")


def test_pooled_over_one_domain_is_that_domain():
    rng = np.random.default_rng(4)
    x, y = rng.random((6, 3)), rng.random((6, 3))
    res = pooled_spearman([(x, y)], n_bootstrap=0, n_permutations=20_000, rng=0)
    one = correlation_over_runs(x, y, n_bootstrap=0)
    assert res.mean == pytest.approx(one.spearman) and res.n_domains == 1
    assert res.p_greater == pytest.approx(one.p_greater, abs=0.015)


def test_pooled_mean_is_the_equal_weight_mean_and_permutes_within_domains():
    rng = np.random.default_rng(6)
    doms = [(rng.random((n, 2)), rng.random((n, 2))) for n in (4, 9, 5)]
    res = pooled_spearman(doms, n_bootstrap=100, n_permutations=5000, rng=0)
    per = [correlation_over_runs(x, y, n_bootstrap=0).spearman for x, y in doms]
    assert res.mean == pytest.approx(np.mean(per))
    assert res.per_domain == pytest.approx(per)
    assert res.bootstrap.shape == (100,)
    # The stratified null's exact distribution for these sizes by Monte Carlo of its own:
    # rho of each domain under independent within-domain shuffles.
    ref_rng = np.random.default_rng(99)
    null = 0.0
    for x, y in doms:
        rx, ry = stats.rankdata(x.mean(1)), stats.rankdata(y.mean(1))
        shuffled = ry[np.argsort(ref_rng.random((4000, len(ry))), axis=1)]
        null = null + np.array([np.corrcoef(rx, row)[0, 1] for row in shuffled]) / len(doms)
    assert res.p_greater == pytest.approx(np.mean(null >= res.mean - 1e-12), abs=0.03)


def test_pooled_needs_a_domain():
    with pytest.raises(ValueError, match="domains"):
        pooled_spearman([])


@pytest.mark.parametrize("seed", range(5))
def test_holm_equals_the_step_down_definition(seed):
    p = np.random.default_rng(seed).random(6) ** 2
    np.testing.assert_allclose(holm(p), _naive_holm(p))
    assert np.all(holm(p) >= p)


@pytest.mark.parametrize("bad", [[0.1, np.nan], [1.5], [[0.1, 0.2]], [-0.1]])
def test_holm_rejects_non_p_values(bad):
    with pytest.raises(ValueError, match="p_values"):
        holm(bad)


# --------------------------------------------------------------------------------------------
# split_half_reliability
# --------------------------------------------------------------------------------------------
def test_split_half_reliability_is_the_spearman_brown_corrected_agreement_of_the_halves():
    from scipy import stats as st

    from infocontrol.study import split_half_reliability

    rng = np.random.default_rng(3)
    y = np.arange(12.0)[:, None] + 3 * rng.standard_normal((12, 10))
    res = split_half_reliability(y, n_splits=30, rng=7)
    # the same splits, by hand
    gen, expected = np.random.default_rng(7), []
    for _ in range(30):
        order = gen.permutation(10)
        r = st.spearmanr(y[:, order[:5]].mean(1), y[:, order[5:]].mean(1)).statistic
        expected.append(2 * r / (1 + r))
    np.testing.assert_allclose(res.splits, expected, rtol=1e-12)
    assert res.reliability == pytest.approx(np.mean(expected))
    reliability, splits = res  # unpacks
    assert splits.shape == (30,)


def test_split_half_reliability_bounds_and_undefined_halves():
    from infocontrol.study import split_half_reliability

    rng = np.random.default_rng(0)
    exact = np.arange(8.0)[:, None] + np.zeros((8, 4))
    assert split_half_reliability(exact, n_splits=5, rng=0).reliability == 1.0
    noise = rng.standard_normal((30, 10))
    assert abs(split_half_reliability(noise, n_splits=100, rng=0).reliability) < 0.3
    constant = np.zeros((5, 4))  # no half ranks the items
    res = split_half_reliability(constant, n_splits=3, rng=0)
    assert np.isnan(res.reliability) and np.isnan(res.splits).all()
    # a Generator is drawn from in place: two calls on one Generator use different splits
    gen = np.random.default_rng(1)
    a = split_half_reliability(noise, n_splits=5, rng=gen).splits
    b = split_half_reliability(noise, n_splits=5, rng=gen).splits
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("runs, kwargs, match", [
    (np.zeros((2, 4)), {}, "3 items"),
    (np.zeros((5, 1)), {}, "at least 2 runs"),
    (np.zeros(5), {}, "2-D"),
    (np.full((5, 4), np.nan), {}, "NaN"),
    (np.zeros((5, 4)), {"n_splits": 0}, "n_splits"),
])  # fmt: skip
def test_split_half_reliability_rejects_bad_input(runs, kwargs, match):
    from infocontrol.study import split_half_reliability

    with pytest.raises(ValueError, match=match):
        split_half_reliability(runs, **kwargs)
    with pytest.raises(TypeError, match="n_splits"):
        split_half_reliability(np.zeros((5, 4)), n_splits=2.5)
