"""Information inequalities over generated data (dit-style), for the plug-in estimators."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import infocontrol as ic
from tests.strategies import histograms, paired_labels, transitions

TOL = 1e-10


@given(histograms())
def test_entropy_between_zero_and_log_k(counts):
    K = np.count_nonzero(counts)
    h = ic.entropy(counts)
    assert -TOL <= h <= math.log(K) + TOL


@pytest.mark.parametrize("estimator", ic.ENTROPY_ESTIMATORS)
@given(counts=histograms(max_bins=15))
def test_every_estimator_is_finite_and_nonnegative(estimator, counts):
    h = ic.entropy(counts, estimator=estimator)
    assert np.isfinite(h)
    if estimator != "grassberger":  # its formula dips below 0 for N < 3 in one bin (e.g. [2])
        assert h >= -TOL


@given(paired_labels())
def test_mi_symmetric_and_nonnegative(xy):
    x, y = xy
    i_xy = ic.mutual_information(x, y)
    assert i_xy >= 0
    assert i_xy == pytest.approx(ic.mutual_information(y, x), abs=TOL)


@given(xy=paired_labels(), seed=st.integers(0, 2**32 - 1))
def test_relabelling_invariance(xy, seed):
    x, y = xy
    rng = np.random.default_rng(seed)
    relabel_x = rng.permutation(50) * 7 + 3  # injective, not order preserving
    relabel_y = rng.permutation(50)
    for estimator in ("plugin", "grassberger", "chao_shen"):
        assert ic.mutual_information(
            relabel_x[x], relabel_y[y], estimator=estimator
        ) == pytest.approx(ic.mutual_information(x, y, estimator=estimator), abs=TOL)
    assert ic.entropy(np.bincount(relabel_x[x])) == pytest.approx(
        ic.entropy(np.bincount(x)), abs=TOL
    )


@given(paired_labels())
def test_chain_rule_exact_for_plugin(xy):
    x, y = xy
    joint = x * (y.max() + 1) + y
    h_joint = ic.entropy(np.bincount(joint))
    h_y = ic.entropy(np.bincount(y))
    assert h_joint == pytest.approx(h_y + ic.conditional_entropy(x, given=y), abs=TOL)
    h_x = ic.entropy(np.bincount(x))
    assert ic.mutual_information(x, y) == pytest.approx(h_x + h_y - h_joint, abs=TOL)


@given(paired_labels())
def test_conditioning_reduces_entropy(xy):
    x, y = xy
    assert ic.conditional_entropy(x, given=y) <= ic.entropy(np.bincount(x)) + TOL


@given(xy=paired_labels(), seed=st.integers(0, 2**32 - 1), k=st.integers(1, 4))
def test_data_processing(xy, seed, k):
    x, y = xy
    f = np.random.default_rng(seed).integers(0, k, 50)  # an arbitrary function of y
    assert ic.mutual_information(x, f[y]) <= ic.mutual_information(x, y) + TOL


@given(transitions())
def test_control_information_bounds(sas):
    s, a, sp = sas
    ci = ic.control_information(s, a, sp)
    per = ci.per_state
    visited = per.visits.values > 0
    mi = per.mutual_information.values[visited]
    assert np.all(mi >= -TOL)
    assert np.all(mi <= per.entropy.values[visited] + TOL)
    assert np.all(mi <= np.log(per.n_actions_seen.values[visited]) + TOL)
    # Capacity bounds the MI under the empirical policy, state by state.
    emp = ic.empowerment(s, a, sp, tol=1e-10, max_iter=100_000)
    assert np.all(emp.per_state.mutual_information.values[visited] >= mi - 1e-7)


@given(
    st.integers(1, 5).flatmap(
        lambda n_in: st.integers(1, 5).flatmap(
            lambda n_out: st.lists(
                st.lists(st.floats(0.01, 1), min_size=n_out, max_size=n_out),
                min_size=n_in,
                max_size=n_in,
            )
        )
    ),
    st.integers(0, 2**32 - 1),
)
def test_capacity_bounds_mi_of_any_input(rows, seed):
    P = np.array(rows)
    P /= P.sum(axis=1, keepdims=True)
    C, p_best = ic.channel_capacity(P, tol=1e-10, max_iter=100_000)
    assert -TOL <= C <= math.log(min(P.shape)) + 1e-9
    p = np.random.default_rng(seed).dirichlet(np.ones(P.shape[0]))
    q = p @ P
    mi = float(np.sum(p[:, None] * P * np.log(P / q)))
    assert mi <= C + 1e-9
    assert p_best.sum() == pytest.approx(1.0)
