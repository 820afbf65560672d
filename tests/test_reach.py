"""n-step control information: known truths (gridworld tensor, linear Gaussian system),
information inequalities and bad input."""

from __future__ import annotations

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import infocontrol as ic
from infocontrol.reach import _mixture_mi_mc, _mixture_mi_pairwise
from infocontrol.testing import GridWorldEnv


# --- naive references -----------------------------------------------------------------------
def _h(p):
    p = p[p > 0]
    return float(-np.sum(p * np.log(p)))


def tensor_reach(env: GridWorldEnv, state: int, horizon: int) -> float:
    """M_n(s) by enumerating all |A|^n sequences on the transition tensor (goal absorbing)."""
    P = env.transitions.copy()
    P[env.goal_state] = 0.0
    P[env.goal_state, :, env.goal_state] = 1.0
    k = P.shape[1]
    finals = []
    for seq in itertools.product(range(k), repeat=horizon):
        d = np.zeros(env.n_states)
        d[state] = 1.0
        for a in seq:
            d = d @ P[:, a, :]
        finals.append(d)
    finals = np.array(finals)
    return _h(finals.mean(axis=0)) - float(np.mean([_h(f) for f in finals]))


class LinearSystem(gym.Env):
    """x' = x + step * gains[a] + noise * N(0, I): M_n is that of the sum of n gains."""

    def __init__(self, gains=(-1.0, 0.0, 1.0), step=0.1, noise=0.0):
        self.gains = np.asarray(gains, dtype=float)
        self.step_size, self.noise = step, noise
        self.action_space = gym.spaces.Discrete(len(gains))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.0, 1.0, 1)
        return self.x.copy(), {}

    def step(self, a):
        noise = self.noise * self.np_random.standard_normal(1) if self.noise else 0.0
        self.x = self.x + self.step_size * self.gains[a] + noise
        return self.x.copy(), 0.0, False, False, {}


def linear_truth(gains, step, noise, n, scale, resolution, n_mc=10**7, seed=0):
    """I(A_1..A_n; Y) with Y = (step * sum gains)/scale + N(0, n noise^2/scale^2 + res^2): Monte
    Carlo of the exact mixture densities (the sum's exact distribution)."""
    sums = {0.0: 1.0}
    for _ in range(n):
        new: dict = {}
        for v, p in sums.items():
            for g in gains:
                key = round(v + g, 9)
                new[key] = new.get(key, 0.0) + p / len(gains)
        sums = new
    mu = np.array(list(sums)) * step / scale
    w = np.array(list(sums.values()))
    tau = math.sqrt(n * noise**2 / scale**2 + resolution**2)
    gen = np.random.default_rng(seed)
    total, chunk = 0.0, 500_000
    for _ in range(n_mc // chunk):
        c = gen.choice(mu.size, size=chunk, p=w)
        y = mu[c] + tau * gen.standard_normal(chunk)
        L = -((y[:, None] - mu[None]) ** 2) / (2 * tau * tau)
        top = L.max(1)
        total += float(np.sum(L[np.arange(chunk), c] - top - np.log(np.exp(L - top[:, None]) @ w)))
    return total / (n_mc // chunk * chunk)


# --- known truth: the gridworld ----------------------------------------------------------------
@pytest.mark.parametrize("horizon, n_starts", [(1, 8), (3, 4), (6, 1)])
def test_deterministic_gridworld_is_exact_per_start(horizon, n_starts):
    make = lambda: GridWorldEnv(5, "4", max_episode_steps=30)  # noqa: E731
    res = ic.reach_control_information(make, horizon=horizon, n_starts=n_starts,
                                       n_sequences=4096, rng=1)  # fmt: skip
    env = make()
    assert res.exhaustive and res.n_repeats == 1 and res.method == "labels"
    for obs, value in zip(res.per_state.observation.values,
                          res.per_state.mutual_information.values, strict=True):  # fmt: skip
        state = int(np.flatnonzero((env.positions == obs).all(axis=1))[0])
        assert value == pytest.approx(tensor_reach(env, state, horizon), abs=1e-12)
    assert res.expected <= horizon * math.log(4) + 1e-12


def test_slippery_gridworld_within_two_percent():
    make = lambda: GridWorldEnv(5, "slippery4", max_episode_steps=30)  # noqa: E731
    # Miller-Madow: the plug-in conditional entropy of 400 rollouts per sequence is biased low
    res = ic.reach_control_information(make, horizon=2, n_starts=2, n_repeats=400,
                                       estimator="miller_madow", rng=2)  # fmt: skip
    env = make()
    truth = []
    for obs in res.per_state.observation.values:
        state = int(np.flatnonzero((env.positions == obs).all(axis=1))[0])
        truth.append(tensor_reach(env, state, 2))
    assert res.n_repeats == 400
    assert res.expected == pytest.approx(np.mean(truth), rel=0.02)


def test_slip_is_detected_and_lowers_control():
    det = ic.reach_control_information(lambda: GridWorldEnv(5, "4"), horizon=2, n_starts=8, rng=3)
    slip = ic.reach_control_information(lambda: GridWorldEnv(5, "4", slip=0.5), horizon=2,
                                        n_starts=8, rng=3)  # fmt: skip
    assert det.n_repeats == 1 and slip.n_repeats > 1
    assert slip.expected < det.expected


# --- known truth: a linear system with Gaussian noise ---------------------------------------
@pytest.mark.parametrize(
    "noise, horizon, resolution, repeats",
    [(0.0, 1, 0.03, None), (0.0, 3, 0.1, None), (0.0, 6, 0.1, None), (0.02, 2, 0.1, 96)],
)
def test_linear_system_within_two_percent(noise, horizon, resolution, repeats):
    res = ic.reach_control_information(
        lambda: LinearSystem(noise=noise), horizon=horizon, resolution=resolution, n_starts=3,
        n_sequences=729, n_repeats=repeats, n_monte_carlo=20000, scale=[0.5], rng=4,
    )  # fmt: skip
    # the walk of this unbounded system spreads with its length: a fixed scale fixes the regime
    truth = linear_truth((-1.0, 0.0, 1.0), 0.1, noise, horizon, 0.5, resolution)
    assert res.method == "monte_carlo"
    assert res.expected == pytest.approx(truth, rel=0.02)


def test_pairwise_bounds_bracket_the_monte_carlo_value():
    res = ic.reach_control_information(lambda: LinearSystem(), horizon=2, resolution=0.05,
                                       n_starts=3, method="pairwise", rng=5)  # fmt: skip
    truth = linear_truth((-1.0, 0.0, 1.0), 0.1, 0.0, 2, res.scale[0], 0.05, n_mc=10**6)
    ps = res.per_state
    assert np.all(ps.lower.values <= truth + 1e-3) and np.all(truth - 1e-3 <= ps.upper.values)
    assert res.expected == pytest.approx(float((ps.lower + ps.upper).mean() / 2))


def test_horizon_one_is_the_paper_m_on_the_gridworld():
    env = GridWorldEnv(4, "8", max_episode_steps=20)
    res = ic.reach_control_information(lambda: GridWorldEnv(4, "8", max_episode_steps=20),
                                       horizon=1, n_starts=40, rng=6)
    per_state = env.per_state_control_information()
    states = [int(np.flatnonzero((env.positions == o).all(1))[0])
              for o in res.per_state.observation.values]  # fmt: skip
    np.testing.assert_allclose(res.per_state.mutual_information.values, per_state[states])


# --- properties -------------------------------------------------------------------------------
@settings(max_examples=6)
@given(perm=st.permutations(range(4)), horizon=st.integers(1, 2))
def test_relabelling_actions_changes_nothing(perm, horizon):
    moves = np.array(GridWorldEnv(5, "4").moves)
    base = ic.reach_control_information(
        lambda: GridWorldEnv(5, "4", start=(1, 2), max_episode_steps=1), horizon=horizon,
        n_starts=1, rng=0,
    )  # fmt: skip
    permuted = ic.reach_control_information(
        lambda: GridWorldEnv(5, [tuple(m) for m in moves[list(perm)]], start=(1, 2),
                             max_episode_steps=1), horizon=horizon, n_starts=1, rng=0,
    )  # fmt: skip
    assert permuted.expected == pytest.approx(base.expected, abs=1e-12)


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12), reps=st.integers(1, 4),
       d=st.integers(1, 3), sigma=st.floats(0.05, 2.0))  # fmt: skip
def test_mixture_information_properties(seed, n, reps, d, sigma):
    gen = np.random.default_rng(seed)
    means = gen.normal(size=(n * reps, d))
    groups = np.repeat(np.arange(n), reps)
    lo, hi = _mixture_mi_pairwise(means, groups, sigma)
    mi, se, _, _ = _mixture_mi_mc(means, groups, sigma, 256, np.random.default_rng(seed))
    # bounded by the log of the number of sequences, draw by draw
    assert -1e-9 <= lo <= hi + 1e-9 and mi <= math.log(n) + 1e-9
    # permuting the samples (components with their labels) changes neither bound
    order = gen.permutation(n * reps)
    relabel = gen.permutation(n)
    lo2, hi2 = _mixture_mi_pairwise(means[order], relabel[groups[order]], sigma)
    assert (lo2, hi2) == pytest.approx((lo, hi), abs=1e-9)
    # a coarser read-out never adds information (within the Monte Carlo error)
    mi_coarse, se_coarse, _, _ = _mixture_mi_mc(means, groups, 2 * sigma, 256,
                                                np.random.default_rng(seed + 1))  # fmt: skip
    assert mi_coarse <= mi + 4 * math.hypot(se, se_coarse) + 1e-9


@pytest.mark.parametrize("factor", [2.0, 4.0])
def test_coarser_resolution_and_more_noise_never_add_control(factor):
    fine = ic.reach_control_information(lambda: LinearSystem(), horizon=2, resolution=0.05,
                                        n_starts=3, rng=7)  # fmt: skip
    coarse = ic.reach_control_information(lambda: LinearSystem(), horizon=2,
                                          resolution=0.05 * factor, n_starts=3, rng=7)
    noisy = ic.reach_control_information(lambda: LinearSystem(noise=0.02 * factor), horizon=2,
                                         resolution=0.05, n_starts=3, n_repeats=16, rng=7)
    assert coarse.expected < fine.expected
    assert noisy.expected < fine.expected


def test_same_seed_same_result():
    kw = dict(horizon=2, resolution=0.1, n_starts=4, rng=8)
    a = ic.reach_control_information(lambda: LinearSystem(noise=0.05), **kw)
    b = ic.reach_control_information(lambda: LinearSystem(noise=0.05), **kw)
    assert a.expected == b.expected
    np.testing.assert_array_equal(a.per_state.mutual_information, b.per_state.mutual_information)


# --- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"horizon": 0}, ValueError, "'horizon' parameter of reach_control_information"),
        ({"horizon": 1.5}, TypeError, "'horizon'"),
        ({"horizon": 1, "resolution": 0.0}, ValueError, "'resolution'"),
        ({"horizon": 1, "resolution": "fine"}, TypeError, "'resolution'"),
        ({"horizon": 1, "n_starts": 0}, ValueError, "'n_starts'"),
        ({"horizon": 1, "n_sequences": -1}, ValueError, "'n_sequences'"),
        ({"horizon": 1, "method": "exact"}, ValueError, "'method'"),
        ({"horizon": 1, "method": "monte_carlo"}, ValueError, "'resolution'"),
        ({"horizon": 1, "method": "labels", "resolution": 0.1}, ValueError, "'resolution' must"),
        ({"horizon": 1, "n_repeats": 0}, ValueError, "'n_repeats'"),
        ({"horizon": 1, "n_transitions": 3}, ValueError, "'n_transitions'"),
        ({"horizon": 1, "n_monte_carlo": 1, "resolution": 0.1}, ValueError, "'n_monte_carlo'"),
        ({"horizon": 1, "estimator": "magic"}, ValueError, "'estimator'"),
        ({"horizon": 1, "rng": -1}, ValueError, "'rng'"),
    ],
)
def test_bad_parameters_are_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        ic.reach_control_information(lambda: GridWorldEnv(3, "4"), **kwargs)


def test_bad_environments_are_explained():
    with pytest.raises(TypeError, match="'make_env' parameter of reach_control_information"):
        ic.reach_control_information(GridWorldEnv(3, "4"), horizon=1)
    with pytest.raises(TypeError, match="Discrete action space"):
        ic.reach_control_information(lambda: gym.make("MountainCarContinuous-v0"), horizon=1)

    class Uncopyable(GridWorldEnv):
        def __deepcopy__(self, memo):
            raise RuntimeError("a live simulator handle")

        def __reduce_ex__(self, protocol):
            raise RuntimeError("a live simulator handle")

    with pytest.raises(TypeError, match="neither by pickle nor with copy.deepcopy"):
        ic.reach_control_information(lambda: Uncopyable(3, "4"), horizon=1, n_starts=2)


class BufferedNoise(LinearSystem):
    """Draws its noise from a buffer filled from np_random (as the mediated world does)."""

    def reset(self, *, seed=None, options=None):
        out = super().reset(seed=seed)
        self.buffer = list(self.np_random.standard_normal(64))
        return out

    def step(self, a):
        if not self.buffer:
            self.buffer = list(self.np_random.standard_normal(64))
        self.x = self.x + self.step_size * self.gains[a] + 0.05 * self.buffer.pop()
        return self.x.copy(), 0.0, False, False, {}


class BufferedNoiseWithHook(BufferedNoise):
    def reseed_noise(self, generator):
        self.buffer = list(self.np_random.standard_normal(64))


def test_a_buffer_of_noise_needs_the_reseed_hook():
    kw = dict(horizon=1, resolution=0.1, n_starts=4, rng=9)
    assert ic.reach_control_information(BufferedNoise, **kw).n_repeats == 1  # looks deterministic
    assert ic.reach_control_information(BufferedNoiseWithHook, **kw).n_repeats > 1


def test_a_given_scale_replaces_the_walks_and_is_checked():
    res = ic.reach_control_information(LinearSystem, horizon=1, resolution=0.1, n_starts=2,
                                       scale=[0.5], rng=10)  # fmt: skip
    np.testing.assert_array_equal(res.scale, [0.5])
    # a coarser scale (larger spread) brings the effects closer together: less control
    wide = ic.reach_control_information(LinearSystem, horizon=1, resolution=0.1, n_starts=2,
                                        scale=[2.0], rng=10)  # fmt: skip
    assert wide.expected < res.expected
    for bad in ([0.5, 1.0], [0.0], [np.nan], "wide"):
        with pytest.raises(ValueError, match="'scale' parameter of reach_control_information"):
            ic.reach_control_information(LinearSystem, horizon=1, resolution=0.1, scale=bad)
