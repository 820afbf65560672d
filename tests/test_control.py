"""control_information: against per-state loops, corrections, policy, bootstrap, known truth."""

import math

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from sklearn.metrics import mutual_info_score

import infocontrol as ic
from tests import naive
from tests.strategies import transitions


def _loop_over_states(s, a, sp, fn):
    """The per-state Python loop a user would write, fn(next_states, actions) per state."""
    out = {}
    for state in np.unique(s):
        mask = s == state
        out[int(state)] = fn(sp[mask], a[mask])
    return out


@given(transitions())
def test_plugin_equals_loop_over_mutual_info_score(sas):
    s, a, sp = sas
    ci = ic.control_information(s, a, sp)
    per = _loop_over_states(s, a, sp, lambda x, y: mutual_info_score(y, x))
    visits = np.bincount(s)
    expected = sum(visits[k] / s.size * v for k, v in per.items())
    assert ci.expected == pytest.approx(expected, abs=1e-10)
    for k, v in per.items():
        assert ci.per_state.mutual_information.values[k] == pytest.approx(v, abs=1e-10)


@pytest.mark.parametrize("estimator", ic.ENTROPY_ESTIMATORS)
@settings(max_examples=15)
@given(sas=transitions(max_n=120))
def test_every_estimator_equals_naive_per_state(estimator, sas):
    s, a, sp = sas
    ci = ic.control_information(s, a, sp, estimator=estimator)
    expected, per, _ = naive.control_information(s, a, sp, estimator)
    assert ci.expected == pytest.approx(expected, rel=1e-8, abs=1e-10)
    for k, v in per.items():
        assert ci.per_state.mutual_information.values[k] == pytest.approx(v, rel=1e-8, abs=1e-10)


@settings(max_examples=25)
@given(sas=transitions())
def test_panzeri_treves_per_state_equals_mutual_information_on_the_state(sas):
    s, a, sp = sas
    ci = ic.control_information(s, a, sp, correction="panzeri_treves")
    per = _loop_over_states(
        s, a, sp, lambda x, y: ic.mutual_information(x, y, correction="panzeri_treves")
    )
    for k, v in per.items():
        assert ci.per_state.mutual_information.values[k] == pytest.approx(v, abs=1e-10)


def test_entropies_and_sampling_fields():
    rng = np.random.default_rng(5)
    s = rng.integers(0, 30, 3000)
    a = rng.integers(0, 4, 3000)
    sp = (s + a * rng.integers(0, 3, 3000)) % 40
    ci = ic.control_information(s, a, sp, n_states=50)
    per = ci.per_state
    assert per.sizes["state"] == 50
    assert np.all(per.visits.values[30:] == 0) and np.all(np.isnan(per.entropy.values[30:]))
    for k in range(30):
        m = s == k
        assert per.entropy.values[k] == pytest.approx(naive.plugin(np.bincount(sp[m])), abs=1e-12)
        assert per.conditional_entropy.values[k] == pytest.approx(
            ic.conditional_entropy(sp[m], given=a[m]), abs=1e-12
        )
        assert per.n_actions_seen.values[k] == len(set(a[m]))
        assert per.n_next_states_seen.values[k] == len(set(sp[m]))
    assert ci.n_samples == 3000
    assert ci.n_states_visited == 30
    assert ci.mean_samples_per_state == pytest.approx(100.0)
    assert ci.mean_samples_per_state_action == pytest.approx(
        3000 / len(set(zip(s, a, strict=True)))
    )
    assert math.isnan(ci.stderr) and all(math.isnan(v) for v in ci.ci)
    assert ci.units == "nats" and per.mutual_information.attrs["units"] == "nats"
    for var in per.data_vars.values():
        assert "long_name" in var.attrs and "units" in var.attrs
    assert all(isinstance(v, str | int | float) for v in per.attrs.values())


def test_uniform_state_weights_and_base():
    rng = np.random.default_rng(6)
    s = rng.integers(0, 10, 2000)
    a = rng.integers(0, 3, 2000)
    sp = (s * a + rng.integers(0, 2, 2000)) % 13
    ci = ic.control_information(s, a, sp, state_weights="uniform")
    _, per, _ = naive.control_information(s, a, sp)
    assert ci.expected == pytest.approx(np.mean(list(per.values())), abs=1e-12)
    bits = ic.control_information(s, a, sp, base=2)
    nats = ic.control_information(s, a, sp)
    assert bits.expected == pytest.approx(nats.expected / math.log(2), rel=1e-12)
    assert bits.units == "bits"


def test_given_policy_equal_to_empirical_frequencies_reproduces_default():
    rng = np.random.default_rng(7)
    n_states, n_actions = 12, 4
    s = rng.integers(0, n_states, 4000)
    a = rng.integers(0, n_actions, 4000)
    sp = (3 * s + a * rng.integers(0, 3, 4000)) % n_states
    counts = np.zeros((n_states, n_actions))
    np.add.at(counts, (s, a), 1)
    policy = counts / counts.sum(axis=1, keepdims=True)
    default = ic.control_information(s, a, sp)
    given_ = ic.control_information(s, a, sp, policy=policy)
    np.testing.assert_allclose(
        given_.per_state.mutual_information, default.per_state.mutual_information, atol=1e-12
    )
    np.testing.assert_allclose(given_.per_state.policy_coverage, 1.0)


def test_given_policy_mixture_by_hand():
    # State 0: action 0 -> s'=1 always, action 1 -> s'=2 always; seen 3:1, evaluated at 1:1.
    s = [0, 0, 0, 0]
    a = [0, 0, 0, 1]
    sp = [1, 1, 1, 2]
    ci = ic.control_information(s, a, sp, policy=[0.5, 0.5])
    assert ci.expected == pytest.approx(math.log(2), abs=1e-12)
    # An action never seen is left out and the rest renormalised; coverage records it.
    ci = ic.control_information(s, a, sp, policy=[0.25, 0.25, 0.5], n_actions=3)
    assert ci.per_state.policy_coverage.values[0] == pytest.approx(0.5)
    assert ci.expected == pytest.approx(math.log(2), abs=1e-12)


def test_shuffle_correction_near_zero_without_control():
    rng = np.random.default_rng(8)
    s = rng.integers(0, 200, 40_000)
    a = rng.integers(0, 5, 40_000)
    sp = (s + rng.integers(0, 10, 40_000)) % 200  # the action does not matter
    plug = ic.control_information(s, a, sp).expected
    shuf = ic.control_information(s, a, sp, correction="shuffle", rng=0).expected
    assert plug > 0.05
    assert abs(shuf) < 0.1 * plug


def test_extrapolation_and_shuffle_are_reproducible():
    rng = np.random.default_rng(9)
    s = rng.integers(0, 50, 5000)
    a = rng.integers(0, 4, 5000)
    sp = (s + a + rng.integers(0, 4, 5000)) % 50
    for correction in ("shuffle", "extrapolation"):
        one = ic.control_information(s, a, sp, correction=correction, rng=3)
        two = ic.control_information(s, a, sp, correction=correction, rng=np.random.SeedSequence(3))
        assert one.expected == two.expected
        xr.testing.assert_identical(one.per_state, two.per_state)


def test_bootstrap_is_seeded_and_brackets_the_estimate():
    rng = np.random.default_rng(10)
    s = rng.integers(0, 40, 8000)
    a = rng.integers(0, 3, 8000)
    sp = (s + 2 * a + rng.integers(0, 3, 8000)) % 60
    one = ic.control_information(s, a, sp, n_bootstrap=40, rng=11)
    two = ic.control_information(s, a, sp, n_bootstrap=40, rng=11)
    other = ic.control_information(s, a, sp, n_bootstrap=40, rng=12)
    assert one.stderr == two.stderr and one.ci == two.ci
    assert one.stderr != other.stderr
    assert 0 < one.stderr < 0.1
    # The plug-in is biased upward, so the bootstrap interval sits around or above it.
    assert one.ci[0] < one.ci[1]
    assert one.ci[0] - 3 * one.stderr < one.expected < one.ci[1] + 3 * one.stderr
    assert one.n_bootstrap == 40


def test_dataclass_is_frozen():
    ci = ic.control_information([0, 0], [0, 1], [0, 1])
    with pytest.raises(AttributeError):
        ci.expected = 1.0


@pytest.fixture(scope="module")
def synthetic_mdp():
    rng = np.random.default_rng(2017)
    neighbours, P = naive.random_mdp(2000, 17, rng)
    return neighbours, P, naive.exact_control_information(P)


def test_known_truth_mdp_200_samples_per_state(synthetic_mdp):
    neighbours, P, truth = synthetic_mdp
    s, a, sp = naive.sample_mdp(neighbours, P, 200, np.random.default_rng(1))
    plug = ic.control_information(s, a, sp).expected
    assert abs(plug - truth) / truth > 0.06  # plug-in is far off ...
    best = ic.control_information(s, a, sp, correction="extrapolation", rng=0).expected
    assert abs(best - truth) / truth < 0.03  # ... and the recommended correction is not
    jack = ic.control_information(s, a, sp, estimator="jackknife").expected
    assert abs(jack - truth) / truth < 0.03


def test_known_truth_mdp_20_samples_per_state(synthetic_mdp):
    # The reference paper's regime: ~1 sample per (state, action). Plug-in is far too high,
    # the shuffle correction far too low; the README's table lists the rest.
    neighbours, P, truth = synthetic_mdp
    s, a, sp = naive.sample_mdp(neighbours, P, 20, np.random.default_rng(2))
    ci = ic.control_information(s, a, sp)
    assert ci.mean_samples_per_state == 20
    assert ci.mean_samples_per_state_action < 2  # ~12 of 17 actions seen per state
    assert (ci.expected - truth) / truth > 0.15
    shuffled = ic.control_information(s, a, sp, correction="shuffle", rng=0).expected
    assert shuffled < 0.5 * truth
    grassberger = ic.control_information(s, a, sp, estimator="grassberger").expected
    assert abs(grassberger - truth) < abs(ci.expected - truth)


# --- validation --------------------------------------------------------------------------------


def test_rejects_bad_transitions():
    with pytest.raises(ValueError, match="same length"):
        ic.control_information([0, 1], [0, 1], [0])
    with pytest.raises(ValueError, match="'states' is empty"):
        ic.control_information([], [], [])
    with pytest.raises(ValueError, match="'actions' contains negative"):
        ic.control_information([0, 1], [0, -1], [0, 1])
    with pytest.raises(ValueError, match="'next_states' contains non-integer"):
        ic.control_information([0, 1], [0, 1], [0, 0.5])
    with pytest.raises(ValueError, match="n_states=2"):
        ic.control_information([0, 5], [0, 1], [0, 1], n_states=2)
    with pytest.raises(ValueError, match="n_actions=1"):
        ic.control_information([0, 1], [0, 1], [0, 1], n_actions=1)
    with pytest.raises(ValueError, match="'estimator' parameter must be one of"):
        ic.control_information([0], [0], [0], estimator="bogus")
    with pytest.raises(ValueError, match="'correction' parameter must be None or one of"):
        ic.control_information([0], [0], [0], correction="bogus")
    with pytest.raises(ValueError, match="'state_weights' parameter must be one of 'visits'"):
        ic.control_information([0], [0], [0], state_weights="equal")
    with pytest.raises(ValueError, match="'n_bootstrap'"):
        ic.control_information([0], [0], [0], n_bootstrap=-1)


def test_rejects_bad_policy():
    s, a, sp = [0, 0, 1], [0, 1, 0], [1, 0, 1]
    with pytest.raises(ValueError, match="'policy' must have shape"):
        ic.control_information(s, a, sp, policy=[1.0])
    with pytest.raises(ValueError, match="rows of 'policy' must sum to 1"):
        ic.control_information(s, a, sp, policy=[0.5, 0.6])
    with pytest.raises(ValueError, match="'policy' contains negative"):
        ic.control_information(s, a, sp, policy=[1.5, -0.5])
    with pytest.raises(ValueError, match="'policy' contains NaN"):
        ic.control_information(s, a, sp, policy=[np.nan, 1.0])
    with pytest.raises(ValueError, match="estimator='plugin' and correction=None only"):
        ic.control_information(s, a, sp, policy=[0.5, 0.5], correction="shuffle")


# --- kernels against obvious references --------------------------------------------------------


@given(transitions())
def test_group_by_state_is_a_stable_counting_sort(sas):
    from infocontrol._kernels import control as kernels

    s = sas[0]
    order, offsets = kernels.group_by_state(s, int(s.max()) + 1)
    np.testing.assert_array_equal(order, np.argsort(s, kind="stable"))
    np.testing.assert_array_equal(np.diff(offsets), np.bincount(s))


@given(transitions())
def test_within_group_shuffle_and_split_keep_each_groups_multiset(sas):
    from infocontrol._kernels import control as kernels

    s, a, _ = sas
    order, offsets = kernels.group_by_state(s, int(s.max()) + 1)
    a_sorted = a[order]
    u = np.random.default_rng(0).random(s.size)
    shuffled = kernels.shuffle_within_groups(offsets, a_sorted, u)
    positions = kernels.shuffle_within_groups(offsets, np.arange(s.size), u)
    for g in range(offsets.size - 1):
        lo, hi = offsets[g], offsets[g + 1]
        assert sorted(shuffled[lo:hi]) == sorted(a_sorted[lo:hi])
        assert sorted(positions[lo:hi]) == list(range(lo, hi))
    perm, part_offsets = kernels.split_groups(offsets, positions, 3)
    assert sorted(perm) == list(range(s.size))
    sizes = np.diff(part_offsets).reshape(-1, 3)
    np.testing.assert_array_equal(sizes.sum(axis=1), np.diff(offsets))
    assert np.all(sizes.max(axis=1) - sizes.min(axis=1) <= 1)
    for g in range(offsets.size - 1):  # every part holds samples of its own group only
        chunk = perm[part_offsets[3 * g] : part_offsets[3 * g + 3]]
        assert np.all((chunk >= offsets[g]) & (chunk < offsets[g + 1]))


@given(transitions())
def test_csr_histograms_match_counter(sas):
    from collections import Counter

    from infocontrol._kernels import control as kernels

    _, a, sp = sas
    keys = np.sort(a * 100 + sp)
    counts, offsets = kernels.histogram_rows(keys, 100)
    table = np.zeros((int(a.max()) + 1, 100), dtype=np.int64)
    np.add.at(table, (a, sp), 1)
    dense_counts, dense_offsets = kernels.dense_rows_to_csr(table)
    np.testing.assert_array_equal(offsets, dense_offsets)
    for r in range(offsets.size - 1):
        expected = [c for _, c in sorted(Counter(sp[a == r]).items())]
        assert list(counts[offsets[r] : offsets[r + 1]]) == expected
        assert list(dense_counts[dense_offsets[r] : dense_offsets[r + 1]]) == expected


# --- results are storable, inputs of every kind are handled at the edge ------------------------


def test_per_state_round_trips_through_netcdf(tmp_path):
    rng = np.random.default_rng(12)
    s = rng.integers(0, 20, 500)
    a = rng.integers(0, 3, 500)
    sp = (s + a) % 20
    for result in (
        ic.control_information(s, a, sp, correction="shuffle", rng=0, n_bootstrap=3),
        ic.empowerment(s, a, sp),
    ):
        path = tmp_path / f"{result.per_state.attrs['quantity'].replace(' ', '_')}.nc"
        result.per_state.to_netcdf(path, engine="netcdf4")
        back = xr.load_dataset(path, engine="netcdf4")
        xr.testing.assert_allclose(back, result.per_state)
        assert back.attrs["expected"] == pytest.approx(result.expected)


def test_accepts_lists_floats_and_bools_and_shows_progress():
    s = [0.0, 0.0, 1.0, 1.0]
    a = np.array([True, False, True, False])
    sp = [1, 2, 1, 1]
    ci = ic.control_information(s, a, sp, n_bootstrap=3, rng=0, progress=True)
    assert ci.expected == pytest.approx(0.5 * math.log(2))
    with pytest.raises(TypeError, match="'states' must hold integer labels"):
        ic.control_information(np.array(["a", "b"]), [0, 1], [0, 1])
    with pytest.raises(ValueError, match="'next_states' must be a 1-D array"):
        ic.control_information([0, 1], [0, 1], [[0, 1]])


def test_nsb_with_given_alphabet_in_mutual_information():
    rng = np.random.default_rng(13)
    x = rng.integers(0, 50, 300)
    y = rng.integers(0, 3, 300)
    low = ic.mutual_information(x, y, estimator="nsb")
    high_alphabet = ic.mutual_information(x, y, estimator="nsb", alphabet_size=200)
    assert np.isfinite(low) and np.isfinite(high_alphabet)
    assert abs(low) < 0.1
    with pytest.raises(ValueError, match="'alphabet_size' parameter must be an int in the range"):
        ic.mutual_information(x, y, estimator="nsb", alphabet_size=3)


COMBINATIONS = [
    (e, c)
    for e in ic.ENTROPY_ESTIMATORS
    for c in (None, *ic.MI_CORRECTIONS)
    if not (c == "panzeri_treves" and e != "plugin")
]


@pytest.mark.parametrize("estimator, correction", COMBINATIONS)
@settings(max_examples=10)
@given(sas=transitions(max_n=60))
def test_every_combination_is_finite_on_tiny_data(estimator, correction, sas):
    s, a, sp = sas
    ci = ic.control_information(s, a, sp, estimator=estimator, correction=correction, rng=0)
    assert np.isfinite(ci.expected)
    visited = ci.per_state.visits.values > 0
    assert np.all(np.isfinite(ci.per_state.mutual_information.values[visited]))
    assert np.all(np.isnan(ci.per_state.mutual_information.values[~visited]))


# --- sparse labels (issue 10, item 6) ----------------------------------------------------------


@pytest.mark.parametrize("measure", [ic.control_information, ic.empowerment])
def test_a_label_of_2_40_costs_what_its_samples_cost(measure):
    import tracemalloc

    s, a, sp = [0, 2**40, 0, 2**40], [0, 1, 1, 0], [2**40, 3, 2**40, 0]
    tracemalloc.start()
    result = measure(s, a, sp)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 5e6  # bytes; a table over the labels would need 2**40 of them
    # The output covers the labels that occur, named by its coordinate.
    assert result.per_state.state.values.tolist() == [0, 3, 2**40]
    assert result.per_state.visits.values.tolist() == [2, 0, 2]
    # Same values as on the relabelled data 0, 1, 2.
    small = measure([0, 2, 0, 2], [0, 1, 1, 0], [2, 1, 2, 0])
    assert result.expected == small.expected
    np.testing.assert_array_equal(
        result.per_state.mutual_information.values, small.per_state.mutual_information.values
    )
    # Huge action labels too.
    huge_a = measure([0, 1, 0, 1], [0, 2**40, 2**41, 0], [1, 3, 2, 0])
    assert huge_a.expected == measure([0, 1, 0, 1], [0, 1, 2, 0], [1, 3, 2, 0]).expected


@pytest.mark.parametrize("measure", [ic.control_information, ic.empowerment])
def test_n_states_still_sets_the_state_dim_of_sparse_labels(measure):
    s, a, sp = [0, 70_000, 0, 70_000], [0, 1, 1, 0], [9, 3, 9, 0]
    result = measure(s, a, sp, n_states=100_000, n_actions=4)
    assert result.per_state.sizes["state"] == 100_000
    np.testing.assert_array_equal(result.per_state.state.values, np.arange(100_000))
    assert result.per_state.visits.values[[0, 70_000]].tolist() == [2, 2]
    assert result.per_state.visits.values.sum() == 4
    assert np.isnan(result.per_state.mutual_information.values[1])
    dense = measure([0, 1, 0, 1], [0, 1, 1, 0], [9, 3, 9, 0], n_states=10)
    assert result.expected == dense.expected


def test_sparse_labels_keep_a_given_policy_aligned():
    s, a, sp = [0, 5000, 0, 5000, 0], [0, 1, 1, 0, 2], [2, 3, 3, 2, 2]
    policy = np.zeros((6000, 3))
    policy[:, 0] = 0.5
    policy[:, 1] = 0.25
    policy[:, 2] = 0.25
    sparse = ic.control_information(s, a, sp, policy=policy, n_states=6000)
    policy[5000] = [0.2, 0.7, 0.1]  # a row of its own for the sparse state
    sparse = ic.control_information(s, a, sp, policy=policy, n_states=6000)
    dense = ic.control_information(
        [0, 1, 0, 1, 0], a, sp, policy=policy[[0, 5000, 2, 3]], n_states=4
    )
    assert sparse.expected == dense.expected
    one_d = ic.control_information(s, a, sp, policy=[0.5, 0.25, 0.25], n_states=6000)
    assert (
        one_d.expected
        == ic.control_information(
            [0, 1, 0, 1, 0], a, sp, policy=[0.5, 0.25, 0.25], n_states=4
        ).expected
    )


@pytest.mark.parametrize("measure", [ic.control_information, ic.empowerment])
def test_n_states_below_a_next_state_label_raises(measure):
    with pytest.raises(ValueError, match=r"'next_states' contains the label 5, but n_states=3"):
        measure([0, 1], [0, 1], [0, 5], n_states=3)
