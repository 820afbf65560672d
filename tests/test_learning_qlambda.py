"""QLambda: tabular convergence, determinism, pickling, episode handling and bad input."""

import pickle

import cloudpickle
import numpy as np
import pytest

from infocontrol.learning import RBF, FixedSparse, QLambda, TileCoding
from tests.naive_learning import ChainEnv, chain_q_star


def tabular(n_states):
    return FixedSparse([0.0], [n_states - 1.0], categorical=[0])


def learn(agent, env, n_steps, seed):
    obs, _ = env.reset(seed=seed)
    a = agent.reset(obs)
    for _ in range(n_steps):
        obs, r, term, trunc, _ = env.step(a)
        a = agent.update(obs, r, term, trunc)
        if a == -1:
            obs, _ = env.reset()
            a = agent.reset(obs)


@pytest.mark.parametrize(
    "lam, watkins, traces",
    [(0.0, False, "replacing"), (0.7, True, "replacing"), (0.7, True, "accumulating")],
)
def test_tabular_q_converges_to_exact_q_star_on_a_chain(lam, watkins, traces):
    n, gamma = 5, 0.9
    env = ChainEnv(n_states=n, max_steps=8)  # short episodes: truncation must bootstrap
    agent = QLambda(tabular(n), 2, lam=lam, gamma=gamma, epsilon=0.5, step_size=0.3,
                    traces=traces, watkins=watkins, rng=1)  # fmt: skip
    learn(agent, env, 20_000, seed=2)
    q = np.array([agent.q_values([s]) for s in range(n)])
    np.testing.assert_allclose(q, chain_q_star(n, gamma), atol=1e-6)


def test_stochastic_chain_converges_with_decaying_step_size():
    n, gamma, slip = 4, 0.8, 0.2
    env = ChainEnv(n_states=n, max_steps=6, slip=slip)
    agent = QLambda(tabular(n), 2, lam=0.0, gamma=gamma, epsilon=0.5, step_size="boyan",
                    a0=0.5, boyan_n0=100, rng=3)  # fmt: skip
    learn(agent, env, 60_000, seed=4)
    q = np.array([agent.q_values([s]) for s in range(n)])
    np.testing.assert_allclose(q, chain_q_star(n, gamma, slip), atol=0.03)


def test_truncation_bootstraps_and_termination_does_not():
    rep = tabular(3)
    agent = QLambda(rep, 2, lam=0.0, gamma=0.5, epsilon=0.0, step_size=1.0, rng=0)
    agent.weights_[:, 2] = 4.0  # Q(state 2, .) = 4
    a = agent.reset([1.0])
    assert agent.update([2.0], 1.0, terminated=False, truncated=True) == -1
    assert agent.weights_[a, 1] == pytest.approx(1.0 + 0.5 * 4.0)
    a = agent.reset([0.0])
    assert agent.update([2.0], 1.0, terminated=True, truncated=False) == -1
    assert agent.weights_[a, 0] == pytest.approx(1.0)


def test_traces_reset_at_episode_ends():
    agent = QLambda(tabular(3), 2, lam=0.9, gamma=1.0, epsilon=0.2, step_size=0.1, rng=0)
    agent.reset([0.0])
    agent.update([1.0], 0.0, False, False)
    assert np.count_nonzero(agent.traces_) > 0
    agent.update([2.0], 1.0, False, True)
    assert np.count_nonzero(agent.traces_) == 0
    agent.reset([0.0])
    agent.update([1.0], 0.0, False, False)
    agent.reset([2.0])  # an abandoned episode: reset clears the traces too
    assert np.count_nonzero(agent.traces_) == 0
    assert agent.n_episodes_ == 1


def run_rbf(agent, seed):
    rng = np.random.default_rng(seed)
    obs = rng.random((300, 4))
    agent.reset(obs[0])
    actions = []
    for t in range(1, 300):
        a = agent.update(obs[t], rng.normal(), t % 50 == 0, False)
        if a == -1:
            a = agent.reset(obs[t])
        actions.append(a)
    return actions


def make_agent(seed=0):
    rep = RBF(np.zeros(4), np.ones(4), n_centers=10, categorical=[3], rng=seed)
    return QLambda(rep, 5, lam=0.9, gamma=0.95, epsilon=0.1, step_size="boyan", rng=seed)


def test_same_rng_same_learner_and_pickled_copies_continue_identically():
    a, b = make_agent(7), make_agent(7)
    assert run_rbf(a, 1) == run_rbf(b, 1)
    np.testing.assert_array_equal(a.weights_, b.weights_)
    c = pickle.loads(pickle.dumps(a))
    d = cloudpickle.loads(cloudpickle.dumps(a))
    assert run_rbf(a, 2) == run_rbf(c, 2) == run_rbf(d, 2)
    np.testing.assert_array_equal(a.weights_, c.weights_)
    np.testing.assert_array_equal(a.weights_, d.weights_)
    assert run_rbf(make_agent(8), 1) != run_rbf(make_agent(7), 1)


def test_many_steps_refill_the_random_numbers_deterministically():
    a, b = make_agent(3), make_agent(3)
    for _ in range(8):  # > 4096 uniforms in total
        assert run_rbf(a, 5) == run_rbf(b, 5)


def test_act_and_q_values_do_not_change_the_learner():
    agent = make_agent(1)
    run_rbf(agent, 0)
    w, e = agent.weights_.copy(), agent.traces_.copy()
    state = agent._istate.copy(), agent._cur_idx.copy(), agent._cur_val.copy()
    q = agent.q_values([0.2, 0.3, 0.4, 1.0])
    a = agent.act([0.2, 0.3, 0.4, 1.0], rng=5)
    assert q[a] == q.max()
    agent.act([0.5, 0.5, 0.5, 0.0], greedy=False)
    np.testing.assert_array_equal(agent.weights_, w)
    np.testing.assert_array_equal(agent.traces_, e)
    for before, after in zip(state, (agent._istate, agent._cur_idx, agent._cur_val), strict=True):
        np.testing.assert_array_equal(before, after)


def test_random_tie_breaking_picks_every_tied_action():
    agent = QLambda(tabular(2), 4, lam=0.0, gamma=1.0, epsilon=0.0, step_size=0.1, rng=0)
    agent.weights_[:] = [[1.0, 0.0], [3.0, 0.0], [3.0, 0.0], [2.0, 0.0]]
    picks = [agent.act([0.0]) for _ in range(400)]
    assert set(picks) == {1, 2}
    assert 150 < picks.count(1) < 250


def test_observations_outside_the_box_are_clipped():
    rep = TileCoding([0.0, 0.0], [1.0, 1.0], n_tilings=2, tiles_per_dim=4)
    np.testing.assert_array_equal(rep.transform([-5.0, 7.0]), rep.transform([0.0, 1.0]))
    rep = FixedSparse([0.0, 0.0], [1.0, 2.0], bins=3, categorical=[1])
    np.testing.assert_array_equal(rep.transform([1.5, 9.0]), rep.transform([1.0, 2.0]))
    rep = RBF([0.0], [1.0], n_centers=3, rng=0)
    np.testing.assert_array_equal(rep.transform([3.0]), rep.transform([1.0]))


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"lam": 1.5}, ValueError, "'lam' parameter of QLambda must be a float in the range"),
        ({"lam": -0.1}, ValueError, "'lam'"),
        ({"gamma": 1.01}, ValueError, "'gamma'"),
        ({"epsilon": -1}, ValueError, "'epsilon'"),
        ({"step_size": -0.1}, ValueError, "'step_size' parameter of QLambda"),
        ({"step_size": 0.0}, ValueError, "'step_size'"),
        ({"step_size": "adam"}, ValueError, "'step_size'.*'boyan', 'dabney'"),
        ({"step_size": None}, TypeError, "'step_size'"),
        ({"traces": "dutch"}, ValueError, "'traces'.*'replacing'"),
        ({"watkins": "yes"}, TypeError, "'watkins'"),
        ({"a0": -1.0, "step_size": "boyan"}, ValueError, "'a0'"),
    ],
)
def test_bad_hyperparameters_are_named(kwargs, error, match):
    base = dict(lam=0.5, gamma=0.9, epsilon=0.1, step_size=0.1)
    base.update(kwargs)
    with pytest.raises(error, match=match):
        QLambda(tabular(3), 2, **base)


def test_bad_constructor_arguments_and_observations():
    with pytest.raises(TypeError, match="'representation'"):
        QLambda("rbf", 2, lam=0.5, gamma=0.9, epsilon=0.1, step_size=0.1)
    with pytest.raises(ValueError, match="'n_actions'"):
        QLambda(tabular(3), 0, lam=0.5, gamma=0.9, epsilon=0.1, step_size=0.1)
    agent = QLambda(tabular(3), 2, lam=0.5, gamma=0.9, epsilon=0.1, step_size=0.1)
    with pytest.raises(RuntimeError, match="reset"):
        agent.update([0.0], 0.0, False, False)
    with pytest.raises(ValueError, match="must have 1 entries.*Got 2"):
        agent.reset([0.0, 1.0])
    with pytest.raises(ValueError, match="1-D"):
        agent.reset([[0.0]])
    with pytest.raises(ValueError, match="NaN or inf"):
        agent.reset([np.nan])
    agent.reset([0.0])
    with pytest.raises(ValueError, match="reward"):
        agent.update([1.0], np.inf, False, False)
    with pytest.raises(ValueError, match="must have 1 entries"):
        agent.update([1.0, 2.0], 0.0, False, False)


def test_divergence_is_reported_not_hidden():
    agent = QLambda(tabular(2), 1, lam=0.0, gamma=1.0, epsilon=0.0, step_size=1e300, rng=0)
    agent.reset([0.0])
    with pytest.raises(FloatingPointError, match="diverged"):
        for _ in range(10):
            agent.update([0.0], 1e300, False, False)


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: RBF([0.0], [1.0], n_centers=0), "'n_centers' parameter of RBF"),
        (lambda: RBF([0.0, 0], [1.0], n_centers=2), "'high'.*shape"),
        (lambda: RBF([0.0], [0.0], n_centers=2), "must exceed 'low'"),
        (lambda: RBF([0.0], [np.inf], n_centers=2), "finite"),
        (lambda: RBF([0.0, 0.0], [1.0, 1.0], n_centers=5, centers="grid"), "k \\*\\* 2"),
        (lambda: RBF([0.0], [1.0], n_centers=2, widths=-1.0), "'widths'"),
        (lambda: RBF([0.0], [1.0], n_centers=2, categorical=[0]), "continuous"),
        (lambda: FixedSparse([0.0], [1.0], bins=0), "'bins' parameter of FixedSparse"),
        (lambda: FixedSparse([0.0], [1.5], categorical=[0]), "whole-number"),
        (lambda: FixedSparse([0.0], [1.0], categorical=[3]), "'categorical'"),
        (lambda: FixedSparse([0.0, 0.0], [1, 1], categorical=[1, 1]), "repeat"),
        (lambda: TileCoding([0.0], [1.0], n_tilings=0, tiles_per_dim=2), "'n_tilings'"),
        (lambda: TileCoding([0.0], [1.0], n_tilings=2, tiles_per_dim=[2, 2]), "tiles_per_dim"),
        (
            lambda: TileCoding(np.zeros(11), np.ones(11), n_tilings=8, tiles_per_dim=8),
            "memory_size",
        ),
        (
            lambda: TileCoding([0.0], [1.0], n_tilings=2, tiles_per_dim=2, offsets="even"),
            "'offsets'",
        ),
    ],
)
def test_bad_representation_arguments_are_named(factory, match):
    with pytest.raises((ValueError, TypeError), match=match):
        factory()


def test_hashed_tile_coding_in_eleven_dimensions():
    rep = TileCoding(np.zeros(11), np.ones(11), n_tilings=8, tiles_per_dim=8, memory_size=4096)
    phi = rep.transform(np.random.default_rng(0).random((20, 11)))
    assert phi.shape == (20, 4096)
    np.testing.assert_array_equal(phi.sum(axis=1), 8)
    # Nearby points share most tiles, distant ones few.
    x = np.full(11, 0.5)
    near = rep.transform(x) @ rep.transform(x + 0.01)
    far = rep.transform(x) @ rep.transform(x + 0.4)
    assert near > far


def test_rbf_grid_centres_and_contract_names():
    rep = RBF([0.0, 0.0], [1.0, 2.0], n_centers=9, centers="grid")
    np.testing.assert_allclose(np.unique(rep.centers_[:, 0]), [1 / 6, 0.5, 5 / 6])
    np.testing.assert_allclose(np.unique(rep.centers_[:, 1]), [1 / 3, 1.0, 5 / 3])
    rep = RBF(np.zeros(11), np.ones(11), n_centers=200, categorical=[6, 7, 8, 9, 10],
              bias=True, normalize=True, rng=0)  # fmt: skip
    assert rep.n_features == 200 + 10 + 1
    phi = rep.transform(np.r_[np.full(6, 0.5), [0, 0, 1, 0, 0]])
    assert phi[:200].sum() == pytest.approx(1.0)
    assert phi[200:].tolist() == [1, 0, 1, 0, 0, 1, 1, 0, 1, 0, 1]
