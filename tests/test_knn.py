"""k-nearest-neighbour control information: reference, known truth, properties, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import infocontrol as ic
from infocontrol.exceptions import UndersampledWarning
from infocontrol.testing import DisplacementSystem, axis_moves
from tests import naive

paper_like = DisplacementSystem.paper_like


def transitions(seed, n, d, n_actions, coupling=1.0):
    """Continuous (s, a, s') with s' depending on a through ``coupling`` (no ties)."""
    gen = np.random.default_rng(seed)
    s = gen.uniform(-1, 1, (n, d))
    a = gen.integers(0, n_actions, n)
    steps = gen.standard_normal((n_actions, d))
    return s, a, s + 0.1 * coupling * steps[a] + 0.05 * gen.standard_normal((n, d))


# --- the kernel against the plain scikit-learn reference ---------------------------------------


@pytest.mark.parametrize("k", [1, 3, 5])
@pytest.mark.parametrize("categorical", [False, True])
def test_equals_naive_reference(k, categorical):
    system = paper_like() if categorical else DisplacementSystem(axis_moves(2, 0.1), 0.06)
    obs, a, nxt = system.sample(400, rng=k)
    with pytest.warns(UndersampledWarning) if categorical else _no_warning():
        got = ic.knn_control_information(
            obs, a, nxt, k=k, categorical=system.categorical or None, rng=7
        ).expected
    want = naive.knn_control_information(obs, a, nxt, k=k, categorical=system.categorical, rng=7)
    assert got == pytest.approx(want, abs=1e-12)


class _no_warning:
    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("error", UndersampledWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


@pytest.mark.parametrize("leaf", [1, 4, 32])
def test_count_kernel_equals_brute_force_with_ties_at_the_radius(leaf):
    """The one-traversal counts of the state tree against all pairs, on a grid of values where
    many points lie exactly at a radius (strict inequalities must decide them all alike)."""
    from infocontrol._kernels import knn as kk

    gen = np.random.default_rng(leaf)
    n, d_state, d = 600, 2, 4
    z = gen.integers(-3, 4, (n, d)) * 0.25
    labels = gen.integers(0, 3, n)
    groups = gen.integers(0, 2, n)
    radii = gen.integers(1, 5, n) * 0.25
    tree = kk.build_tree(z, d_state, labels, 3, groups, leaf)
    order = tree[3]
    out = [np.empty(n, dtype=np.int64) for _ in range(3)]
    kk.count_balls(tree, d_state, np.arange(n), radii[order], *out, 0, n)
    state = (np.abs(z[:, None, :d_state] - z[None, :, :d_state]) < radii[:, None, None]).all(2)
    near = np.abs(z[:, None, d_state:] - z[None, :, d_state:]) < radii[:, None, None]
    joint = state & near.all(2)
    want_joint = (joint & (groups[:, None] == groups[None])).sum(1)
    want_same = (state & (labels[:, None] == labels[None])).sum(1)
    assert np.array_equal(out[0], want_joint[order])
    assert np.array_equal(out[1], state.sum(1)[order])
    assert np.array_equal(out[2], want_same[order])


def test_threads_give_the_same_result():
    obs, a, nxt = transitions(0, 6000, 3, 5)
    one = ic.knn_control_information(obs, a, nxt, rng=1, n_jobs=1).expected
    two = ic.knn_control_information(obs, a, nxt, rng=1, n_jobs=2).expected
    assert one == two


def test_same_seed_same_result_and_seed_only_moves_ties():
    obs, a, nxt = transitions(1, 3000, 2, 4)
    first = ic.knn_control_information(obs, a, nxt, rng=3, n_bootstrap=3)
    again = ic.knn_control_information(obs, a, nxt, rng=3, n_bootstrap=3)
    assert (first.expected, first.stderr) == (again.expected, again.stderr)
    # continuous data have no ties: another jitter seed leaves every count alone
    other = ic.knn_control_information(obs, a, nxt, rng=4)
    assert other.expected == pytest.approx(first.expected, abs=1e-12)


# --- known truth -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("system", "n", "tol"),
    [
        (DisplacementSystem(axis_moves(2, 0.1), 0.06), 5000, 0.06),
        (DisplacementSystem(axis_moves(4, 0.1), 0.05), 10000, 0.08),
        (paper_like(), 20000, 0.10),
    ],
    ids=["2-D", "4-D", "paper-like"],
)
@pytest.mark.filterwarnings("ignore::infocontrol.exceptions.UndersampledWarning")
def test_known_truth(system, n, tol):
    truth, se = system.exact_control_information(200_000, rng=0)
    assert se < 0.01
    obs, a, nxt = system.sample(n, rng=1)
    est = ic.knn_control_information(obs, a, nxt, categorical=system.categorical or None)
    assert abs(est.expected - truth) < tol * truth


def test_raw_joint_fails_where_the_displacement_works():
    """The thin-sheet failure that the displacement s' - s fixes: Ross's estimate on the
    standardized raw joint (S, S') of a 4-D system is far low."""
    system = DisplacementSystem(axis_moves(4, 0.1), 0.05)
    truth = system.exact_control_information(200_000, rng=0)[0]
    obs, a, nxt = system.sample(10000, rng=1)
    joint = np.hstack([obs / obs.std(axis=0), nxt / nxt.std(axis=0)])
    raw = naive.ross_mutual_information(joint, a, k=3)
    ours = ic.knn_control_information(obs, a, nxt).expected
    assert raw < 0.5 * truth
    assert abs(ours - truth) < 0.08 * truth


def test_state_dependent_policy_without_control_gives_zero():
    """A depends on S, S' does not depend on A: M = 0 although I(A; S) > 0 (the conditional
    form subtracts what the state says about the action)."""
    gen = np.random.default_rng(0)
    s = gen.uniform(-1, 1, (6000, 2))
    a = (gen.random(6000) < 1 / (1 + np.exp(-4 * s[:, 0]))).astype(int)
    nxt = s + 0.05 * gen.standard_normal(s.shape)
    est = ic.knn_control_information(s, a, nxt, rng=0).expected
    assert abs(est) < 0.02
    assert naive.ross_mutual_information(s, a) > 0.2


def test_stderr_matches_the_spread_over_seeds():
    system = DisplacementSystem(axis_moves(2, 0.1), 0.06)
    values, stderrs = [], []
    for seed in np.random.SeedSequence(5).spawn(12):
        obs, a, nxt = system.sample(2000, rng=seed)
        est = ic.knn_control_information(obs, a, nxt, n_bootstrap=20, rng=seed)
        values.append(est.expected)
        stderrs.append(est.stderr)
        assert est.ci[0] < est.expected < est.ci[1]
    ratio = np.mean(stderrs) / np.std(values, ddof=1)
    assert 0.6 < ratio < 1.6


@pytest.mark.filterwarnings("ignore::infocontrol.exceptions.UndersampledWarning")
def test_breakdown_over_categories_adds_up():
    system = paper_like()
    obs, a, nxt = system.sample(5000, rng=2)
    est = ic.knn_control_information(obs, a, nxt, categorical=system.categorical, rng=0)
    ps = est.per_state
    assert ps.sizes["state"] == 5
    assert float(ps.weight.sum()) == pytest.approx(1.0)
    assert float((ps.weight * ps.mutual_information).sum()) == pytest.approx(est.expected)
    assert est.estimator == "knn" and est.units == "nats"


def test_lone_category_action_sample_is_left_out_with_a_warning():
    obs, a, nxt = transitions(3, 400, 2, 3)
    obs, nxt = np.c_[obs, np.zeros(400)], np.c_[nxt, np.zeros(400)]
    obs[0, 2] = nxt[0, 2] = 1.0  # the only sample of its category
    with pytest.warns(UndersampledWarning, match="1 of 400 samples"):
        est = ic.knn_control_information(obs, a, nxt, categorical=[2], rng=0)
    assert est.per_state.attrs["n_left_out"] == 1
    assert np.isnan(est.per_state.mutual_information.values[1])


# --- properties --------------------------------------------------------------------------------

cases = st.tuples(
    st.integers(0, 2**32 - 1), st.integers(60, 300), st.integers(1, 3), st.integers(2, 5)
)


@settings(max_examples=15)
@given(cases, st.integers(1, 4))
def test_invariant_to_permuting_samples_and_relabelling_actions(case, k):
    seed, n, d, n_actions = case
    obs, a, nxt = transitions(seed, n, d, n_actions)
    if np.bincount(a).min() <= k:
        return
    base = ic.knn_control_information(obs, a, nxt, k=k, rng=0).expected
    perm = np.random.default_rng(seed).permutation(n)
    relabel = np.random.default_rng(seed + 1).permutation(n_actions) * 3 + 2
    other = ic.knn_control_information(obs[perm], relabel[a[perm]], nxt[perm], k=k, rng=0)
    assert np.isfinite(base)
    assert other.expected == pytest.approx(base, abs=1e-9)


@settings(max_examples=15)
@given(cases, st.lists(st.floats(1e-3, 1e3), min_size=3, max_size=3))
def test_invariant_to_scaling_continuous_columns(case, factors):
    seed, n, d, n_actions = case
    obs, a, nxt = transitions(seed, n, d, n_actions)
    if np.bincount(a).min() <= 3:
        return
    f = np.array(factors[:d])
    base = ic.knn_control_information(obs, a, nxt, rng=0).expected
    scaled = ic.knn_control_information(obs * f, a, nxt * f, rng=0).expected
    assert scaled == pytest.approx(base, abs=1e-9)


@pytest.mark.parametrize("standardize", [True, False])
@pytest.mark.parametrize("factor", [1e200, 1e250, 1e300, 1e-200, 1e-250, 1e-300])
def test_the_same_estimate_at_extreme_scales(factor, standardize):
    # The standard deviation of raw values near 1e200 overflows and near 1e-200 underflows.
    obs, a, nxt = transitions(3, 800, 2, 4, coupling=3.0)
    base = ic.knn_control_information(obs, a, nxt, standardize=standardize, rng=0).expected
    scaled = ic.knn_control_information(
        obs * factor, a, nxt * factor, standardize=standardize, rng=0
    ).expected
    assert base > 1.0
    assert scaled == pytest.approx(base, abs=1e-9)


@settings(max_examples=15, deadline=None)
@given(cases, st.integers(-960, 960), st.booleans())
def test_invariant_to_scaling_by_a_power_of_two_bit_for_bit(case, power, standardize):
    seed, n, d, n_actions = case
    obs, a, nxt = transitions(seed, n, d, n_actions)
    if np.bincount(a).min() <= 3:
        return
    f = 2.0**power
    base = ic.knn_control_information(obs, a, nxt, standardize=standardize, rng=0).expected
    got = ic.knn_control_information(obs * f, a, nxt * f, standardize=standardize, rng=0)
    assert np.isfinite(base) and got.expected == base


@settings(max_examples=20)
@given(cases, st.floats(0, 2))
def test_never_nan(case, coupling):
    seed, n, d, n_actions = case
    obs, a, nxt = transitions(seed, n, d, n_actions, coupling)
    # include ties: a column that is exactly zero in every state and displacement
    obs, nxt = np.c_[obs, np.zeros(n)], np.c_[nxt, np.zeros(n)]
    if np.bincount(a).min() <= 3:
        return
    est = ic.knn_control_information(obs, a, nxt, rng=seed, n_bootstrap=2)
    assert np.isfinite(est.expected) and np.isfinite(est.stderr)


def test_zero_in_expectation_on_independent_data():
    values = []
    for seed in np.random.SeedSequence(9).spawn(20):
        obs, a, nxt = transitions(seed, 1500, 2, 4, coupling=0.0)
        values.append(ic.knn_control_information(obs, a, nxt, rng=seed).expected)
    mean, se = np.mean(values), np.std(values, ddof=1) / np.sqrt(len(values))
    assert abs(mean) <= 2 * se
    assert se < 0.01


# --- bad input ---------------------------------------------------------------------------------


def _good():
    return transitions(0, 200, 2, 3)


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        (lambda o, a, n: (np.where(np.arange(o.size).reshape(o.shape) == 5, np.nan, o), a, n),
         ValueError, "'observations' contains NaN"),
        (lambda o, a, n: (o, a, np.full_like(n, np.inf)), ValueError, "'next_observations'"),
        (lambda o, a, n: (o, a[:-1], n), ValueError, "same length"),
        (lambda o, a, n: (o, a, n[:, :1]), ValueError, "same shape"),
        (lambda o, a, n: (o, np.r_[a[:-1], 9], n), ValueError, "'actions' parameter"),
    ],
)
def test_bad_arrays(change, error, match):
    with pytest.raises(error, match=match):
        ic.knn_control_information(*change(*_good()))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"k": 0}, ValueError, r"The 'k' parameter of knn_control_information must be an int"),
        ({"k": 1000}, ValueError, r"'k' parameter .* range \[1, \d+\]"),
        ({"k": 2.5}, TypeError, "'k' parameter"),
        ({"categorical": [5]}, ValueError, "'categorical' parameter .* outside"),
        ({"categorical": [0, 1]}, ValueError, "no continuous column"),
        ({"metric": "euclidean"}, ValueError, "'metric' parameter .* 'chebyshev'"),
        ({"standardize": "yes"}, TypeError, "'standardize' parameter .* bool"),
        ({"n_bootstrap": -1}, ValueError, "'n_bootstrap' parameter"),
        ({"n_jobs": 0}, ValueError, "'n_jobs' parameter of knn_control_information"),
    ],
)
def test_bad_parameters(kwargs, error, match):
    with pytest.raises(error, match=match):
        ic.knn_control_information(*_good(), **kwargs)


def test_an_action_with_one_sample_is_named():
    obs, a, nxt = _good()
    a = a.copy()
    a[0] = 7
    with pytest.raises(ValueError, match="Action 7 has 1 sample"):
        ic.knn_control_information(obs, a, nxt)


# --- integration -------------------------------------------------------------------------------


class _OneStepEnv:
    """A DisplacementSystem as a Gymnasium environment: a uniform state, one step, truncated."""

    def __init__(self, system):
        import gymnasium as gym

        self.system = system
        self.action_space = gym.spaces.Discrete(system.n_actions)
        self.observation_space = gym.spaces.Box(-2.0, 2.0, (system.dim,), np.float64)
        self._gen = np.random.default_rng(0)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._gen = np.random.default_rng(seed)
        self._x = self._gen.uniform(-1, 1, self.system.dim)
        return self._x.copy(), {}

    def step(self, action):
        step = self.system.displacements[0, action]
        x = self._x + step + self.system.noise * self._gen.standard_normal(self.system.dim)
        return x, 0.0, False, True, {}

    def close(self):
        pass


def test_measure_control_with_knn_needs_no_cells():
    system = DisplacementSystem(axis_moves(2, 0.1), 0.06)
    truth = system.exact_control_information(200_000, rng=0)[0]
    ds = ic.measure_control(
        lambda: _OneStepEnv(system), n_transitions=4000, n_runs=2, method="knn",
        executor="serial", rng=0, progress=False,
    )  # fmt: skip
    assert ds.sizes["run"] == 2
    assert "n_cells" not in ds and "n_states_visited" not in ds  # no cells, no cell quantities
    assert abs(float(ds.mean_expected_mutual_information) - truth) < 0.08 * truth
    assert '"method":"knn"' in ds.attrs["config"]
    with pytest.raises(ValueError, match="'method' parameter of measure_control"):
        ic.measure_control(lambda: _OneStepEnv(system), n_transitions=100, method="voronoi")


def test_reproduction_accepts_knn_and_leaves_the_cell_estimates_alone():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import reproduce_table1 as rt

    from domains.mediated.units import run_unit

    def first_mi_unit(estimates):
        cfg = rt.make_config(
            "smoke", estimates=estimates, mi_transitions=1500, mi_cells=30, mi_runs=1
        )
        unit = next(u for u in rt.build_units(cfg) if u["kind"] != "learn")
        return run_unit(unit).expected_mutual_information.values.reshape(-1)

    with pytest.warns(UndersampledWarning):
        with_knn = first_mi_unit(("plugin", "plugin+shuffle", "knn"))
    without = first_mi_unit(("plugin", "plugin+shuffle"))
    np.testing.assert_array_equal(with_knn[:2], without)
    assert 0.0 < with_knn[2] < np.log(17)


@pytest.mark.slow
def test_regimes_script_runs_quick():
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, str(root / "examples" / "knn_regimes.py"), "--quick"],
        cwd=root, capture_output=True, text=True, timeout=900, check=True,
        env={**__import__("os").environ, "PYTHONPATH": str(root)},
    ).stdout  # fmt: skip
    rows = [line for line in out.splitlines() if line.startswith("| paper-like")]
    assert len(rows) == 1 and "%" in rows[0]
    assert out.count("| kNN (k=3) |") == 1
    assert "Frenzel-Pompe (ours)" in out
