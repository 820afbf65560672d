"""Channel capacity (Blahut-Arimoto) and empowerment."""

import math

import numpy as np
import pytest

import infocontrol as ic
from tests import naive


def bsc(p):
    return np.array([[1 - p, p], [p, 1 - p]])


def test_binary_symmetric_channel():
    C, p_in = ic.channel_capacity(bsc(0.1), base=2)
    assert round(C, 4) == 0.5310
    np.testing.assert_allclose(p_in, [0.5, 0.5], atol=1e-9)
    assert round(ic.channel_capacity(bsc(0.3), base=2)[0], 4) == 0.1187
    # Analytic: 1 - h2(p).
    for p in (0.01, 0.2, 0.45):
        h2 = -p * math.log2(p) - (1 - p) * math.log2(1 - p)
        assert ic.channel_capacity(bsc(p), base=2)[0] == pytest.approx(1 - h2, abs=1e-10)


def test_z_channel():
    C, p_in = ic.channel_capacity([[1.0, 0.0], [0.5, 0.5]], base=2)
    assert round(C, 4) == 0.3219
    assert C == pytest.approx(
        math.log2(5) - 2, abs=1e-10
    )  # log2(1 + (1 - p) p^(p / (1 - p))) at p = 1/2
    assert p_in[0] == pytest.approx(0.6, abs=1e-6)


@pytest.mark.parametrize("e", [0.0, 0.1, 0.5, 0.9])
def test_erasure_channel(e):
    P = [[1 - e, e, 0.0], [0.0, e, 1 - e]]
    assert ic.channel_capacity(P, base=2)[0] == pytest.approx(1 - e, abs=1e-10)


def test_noiseless_and_useless_channels_and_units():
    assert ic.channel_capacity(np.eye(5))[0] == pytest.approx(math.log(5), abs=1e-12)
    assert ic.channel_capacity(np.full((3, 4), 0.25))[0] == pytest.approx(0.0, abs=1e-12)
    nats = ic.channel_capacity(bsc(0.2))[0]
    assert ic.channel_capacity(bsc(0.2), base=2)[0] == pytest.approx(nats / math.log(2))


def test_matches_textbook_iteration():
    rng = np.random.default_rng(0)
    for _ in range(5):
        P = rng.dirichlet(np.ones(6), size=4)
        C, _ = ic.channel_capacity(P, tol=1e-12, max_iter=200_000)
        assert C == pytest.approx(naive.blahut_arimoto(P)[0], abs=1e-9)


def test_iteration_cap_warns():
    P = np.random.default_rng(1).dirichlet(np.ones(5), size=5)
    with pytest.warns(RuntimeWarning, match="did not reach tol"):
        ic.channel_capacity(P, tol=1e-15, max_iter=2)


@pytest.mark.parametrize(
    "P, match",
    [
        ([[0.5, 0.4]], "rows of 'P' must sum to 1"),
        ([[1.5, -0.5]], "'P' contains negative"),
        ([[np.nan, 1.0]], "'P' contains NaN"),
        ([0.5, 0.5], "'P' must be a 2-D array"),
        (np.zeros((0, 2)), "'P' is empty"),
    ],
)
def test_rejects_bad_channels(P, match):
    with pytest.raises(ValueError, match=match):
        ic.channel_capacity(P)


def test_rejects_bad_options():
    with pytest.raises(ValueError, match="'tol'"):
        ic.channel_capacity(bsc(0.1), tol=0)
    with pytest.raises(ValueError, match="'max_iter'"):
        ic.channel_capacity(bsc(0.1), max_iter=0)
    with pytest.raises(TypeError, match="'P' must be a numeric"):
        ic.channel_capacity([["a", "b"]])


def test_empowerment_equals_capacity_of_each_states_empirical_channel():
    rng = np.random.default_rng(3)
    s = rng.integers(0, 15, 3000)
    a = rng.integers(0, 4, 3000)
    sp = (s + a * rng.integers(0, 3, 3000) + (a == 2)) % 25
    emp = ic.empowerment(s, a, sp, tol=1e-12, max_iter=100_000)
    visits = np.bincount(s)
    expected = 0.0
    for k in range(15):
        m = s == k
        C = naive.blahut_arimoto(naive.empirical_channel(a[m], sp[m]))[0]
        assert emp.per_state.mutual_information.values[k] == pytest.approx(C, abs=1e-9)
        expected += visits[k] / s.size * C
    assert emp.expected == pytest.approx(expected, abs=1e-9)
    ci = ic.control_information(s, a, sp)
    assert emp.expected >= ci.expected - 1e-9
    assert isinstance(emp, ic.ControlInformation)
    assert set(ci.per_state.data_vars) <= set(emp.per_state.data_vars)


def test_empowerment_deterministic_actions_and_bootstrap():
    s = np.zeros(400, dtype=int)
    a = np.arange(400) % 4
    sp = a % 3  # actions 0 and 3 lead to the same place: 3 distinguishable outcomes
    emp = ic.empowerment(s, a, sp, n_bootstrap=10, rng=0, base=2)
    assert emp.expected == pytest.approx(math.log2(3), abs=1e-9)
    assert emp.stderr == pytest.approx(0.0, abs=1e-9)
    again = ic.empowerment(s, a, sp, n_bootstrap=10, rng=0, base=2)
    assert again.ci == emp.ci


def test_empowerment_rejects_bad_input():
    with pytest.raises(ValueError, match="same length"):
        ic.empowerment([0], [0, 1], [0])
    with pytest.raises(ValueError, match="'state_weights'"):
        ic.empowerment([0], [0], [0], state_weights="nope")
    with pytest.raises(ValueError, match="'tol'"):
        ic.empowerment([0], [0], [0], tol=-1.0)
