"""The numba learner against the dense numpy reference in tests/naive_learning.py."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from infocontrol.learning import RBF, FixedSparse, QLambda, TileCoding
from tests.naive_learning import NaiveQLambda, phi_of

LOW = np.array([-1.0, 0.0, 0.0])
HIGH = np.array([1.0, 2.0, 3.0])


def make_rep(kind, seed=0):
    if kind == "rbf":
        return RBF(LOW, HIGH, n_centers=7, categorical=[2], rng=seed)
    if kind == "rbf_normalized":
        return RBF(LOW[:2], HIGH[:2], n_centers=5, resolution=(1.0, 3.0), normalize=True,
                   bias=False, rng=seed)  # fmt: skip
    if kind == "sparse":
        return FixedSparse(LOW, HIGH, bins=[4, 3, 1], categorical=[2])
    if kind == "tiles":
        return TileCoding(LOW[:2], HIGH[:2], n_tilings=4, tiles_per_dim=[3, 2])
    if kind == "tiles_random":
        return TileCoding(LOW[:2], HIGH[:2], n_tilings=3, tiles_per_dim=2, offsets="random",
                          rng=seed)  # fmt: skip
    raise AssertionError(kind)


def transitions(rep, n, seed):
    """Observations partly outside the box (clipping), rewards, ends of both kinds."""
    rng = np.random.default_rng(seed)
    span = rep.high - rep.low
    obs = rng.uniform(rep.low - 0.1 * span, rep.high + 0.1 * span, size=(n + 1, rep.n_dims))
    rewards = rng.normal(size=n)
    ends = rng.choice(3, size=n, p=[0.9, 0.05, 0.05])  # 0 continue, 1 terminated, 2 truncated
    return obs, rewards, ends


def run_both(rep, n_steps, seed, **hyper):
    agent = QLambda(rep, 3, rng=seed, **hyper)
    naive = NaiveQLambda(rep, 3, uniforms=agent._uniforms.copy(), **hyper)
    obs, rewards, ends = transitions(rep, n_steps, seed + 1)
    a, b = agent.reset(obs[0]), naive.reset(obs[0])
    actions = []
    for t in range(n_steps):
        assert a == b, f"step {t}: kernel chose {a}, reference {b}"
        actions.append(a)
        term, trunc = ends[t] == 1, ends[t] == 2
        a = agent.update(obs[t + 1], rewards[t], term, trunc)
        b = naive.update(obs[t + 1], rewards[t], term, trunc)
        np.testing.assert_allclose(agent.weights_, naive.W, rtol=1e-9, atol=1e-12)
        if a == -1:
            assert b == -1
            a, b = agent.reset(obs[t + 1]), naive.reset(obs[t + 1])
    assert agent._upos[0] < 4096 - 3, "test too long for one buffer of uniforms"
    np.testing.assert_allclose(agent.step_size_, naive.alpha, rtol=1e-12)
    return agent, naive, actions


@pytest.mark.parametrize("kind", ["rbf", "sparse", "tiles"])
@pytest.mark.parametrize("traces", ["replacing", "accumulating", "capped"])
@pytest.mark.parametrize("watkins", [False, True])
def test_kernel_matches_reference_for_every_trace_type(kind, traces, watkins):
    rep = make_rep(kind)
    agent, naive, actions = run_both(
        rep, 150, 3, lam=0.8, gamma=0.9, epsilon=0.3, step_size=0.05, traces=traces,
        watkins=watkins,
    )  # fmt: skip
    assert np.abs(agent.weights_).sum() > 0
    assert len(set(actions)) == 3


@pytest.mark.parametrize("kind", ["rbf", "rbf_normalized", "sparse", "tiles", "tiles_random"])
@pytest.mark.parametrize("step_size", [0.1, "boyan", "dabney"])
def test_kernel_matches_reference_for_every_step_size(kind, step_size):
    rep = make_rep(kind, seed=5)
    run_both(rep, 120, 11, lam=0.6, gamma=0.95, epsilon=0.2, step_size=step_size,
             traces="capped", watkins=False)  # fmt: skip


@given(
    seed=st.integers(0, 2**32 - 1),
    lam=st.floats(0.0, 1.0),
    gamma=st.floats(0.0, 1.0),
    epsilon=st.sampled_from([0.0, 0.1, 1.0]),
    traces=st.sampled_from(["replacing", "accumulating", "capped"]),
    watkins=st.booleans(),
)
def test_kernel_matches_reference_on_random_hyperparameters(
    seed, lam, gamma, epsilon, traces, watkins
):
    rep = make_rep("sparse")
    run_both(rep, 60, seed % 1000, lam=lam, gamma=gamma, epsilon=epsilon, step_size=0.1,
             traces=traces, watkins=watkins)  # fmt: skip


@pytest.mark.parametrize("kind", ["rbf", "rbf_normalized", "sparse", "tiles", "tiles_random"])
def test_feature_maps_match_reference(kind):
    rep = make_rep(kind, seed=2)
    obs, _, _ = transitions(rep, 50, 9)
    expected = np.array([phi_of(rep)(rep, x) for x in obs])
    np.testing.assert_allclose(rep.transform(obs), expected, rtol=1e-12, atol=1e-300)


def test_watkins_cuts_traces_only_after_exploratory_actions():
    rep = make_rep("sparse")
    agent = QLambda(rep, 3, lam=1.0, gamma=1.0, epsilon=1.0, step_size=0.1, watkins=True, rng=0)
    obs, _, _ = transitions(rep, 40, 1)
    agent.reset(obs[0])
    for x in obs[1:]:
        q_before = agent.q_values(x)
        a = agent.update(x, 1.0, False, False)
        exploratory = q_before[a] < q_before.max()
        assert (np.count_nonzero(agent.traces_) == 0) == exploratory


def test_hashed_tiles_with_collisions_match_the_reference_on_their_dense_features():
    # A tiny table forces collisions: a state's feature vector then holds 2s, which the
    # accumulating kernel must treat exactly like the dense vector rep.transform returns.
    rep = TileCoding(LOW, HIGH, n_tilings=6, tiles_per_dim=3, memory_size=5)
    obs, _, _ = transitions(rep, 5, 0)
    assert rep.transform(obs).max() >= 2
    hyper = dict(lam=0.7, gamma=0.9, epsilon=0.2, step_size=0.01, traces="accumulating",
                 watkins=False)  # fmt: skip
    agent = QLambda(rep, 3, rng=4, **hyper)
    naive = NaiveQLambda(rep, 3, uniforms=agent._uniforms.copy(), **hyper)
    naive.phi = lambda rep, x: rep.transform(x)
    obs, rewards, ends = transitions(rep, 100, 8)
    a, b = agent.reset(obs[0]), naive.reset(obs[0])
    for t in range(100):
        assert a == b
        a = agent.update(obs[t + 1], rewards[t], ends[t] == 1, ends[t] == 2)
        b = naive.update(obs[t + 1], rewards[t], ends[t] == 1, ends[t] == 2)
        if a == -1:
            a, b = agent.reset(obs[t + 1]), naive.reset(obs[t + 1])
    np.testing.assert_allclose(agent.weights_, naive.W, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", ["rbf", "rbf_normalized"])
def test_rbf_cache_gives_the_features_it_would_compute(kind):
    # The learner reuses the Gaussians when only a categorical column (the pick) changed, and
    # recomputes them otherwise: in both cases the active features are those of the uncached
    # map, bit for bit (a stale cache would show as a mismatch here).
    from infocontrol._kernels import qlambda as kq

    rep = make_rep(kind)
    agent = QLambda(rep, 3, lam=0.5, gamma=0.9, epsilon=0.1, step_size=0.1, rng=0)
    rng = np.random.default_rng(4)
    x = rng.uniform(rep.low, rep.high)
    hits = 0
    for t in range(60):
        if t % 3 == 0:
            x = rng.uniform(rep.low, rep.high)  # a move: new continuous inputs
        elif rep.n_dims == 3:
            x = x.copy()
            x[2] = float(rng.integers(0, 4))  # only the categorical column changes
            hits += 1
        agent.q_values(x)
        h = agent._ibuf[: kq.H_SIZE_HEADER]
        n = rep.n_active
        idx = agent._ibuf[h[kq.H_NXT_IDX] : h[kq.H_NXT_IDX] + n]
        val = agent._fbuf[h[kq.H_NXT_VAL] : h[kq.H_NXT_VAL] + n]
        dense = np.zeros(rep.n_features)
        np.add.at(dense, idx, val)
        assert dense.tobytes() == rep.transform(x[None])[0].tobytes(), t
    assert hits > 0 or rep.n_dims == 2
