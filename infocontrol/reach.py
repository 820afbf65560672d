"""n-step control information: I(A_1..A_n ; S_{t+n} | S_t) of uniformly random action sequences.

The paper's M (Fleer & Ritter 2017, eqs. 1-4) is the one-step case. Rolled out from copies of
the environment at states drawn from a uniformly random walk, M_n sees how far the actions reach
within ``horizon`` steps and, read at an explicit resolution for continuous observations, how far
apart their effects land (Jung, Polani & Stone 2011 read continuous empowerment the same way).
The walk-and-copy machinery here is shared with :mod:`infocontrol.baselines`.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import pickle
from dataclasses import dataclass

import numpy as np
import xarray as xr

from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_float, check_int, check_option
from infocontrol.estimators import ENTROPY_ESTIMATORS
from infocontrol.sampling import _flat

__all__ = ["REACH_METHODS", "ReachControlInformation", "reach_control_information"]

#: Names accepted by the ``method`` parameter of :func:`reach_control_information`.
REACH_METHODS = ("auto", "labels", "monte_carlo", "pairwise")

_OWNER = "reach_control_information"
# Rollouts of a stochastic environment per sequence when n_repeats=None.
_STOCHASTIC_REPEATS = 8


# --- the walk, its snapshots and rollouts from copies (shared with baselines.py) ----------------


def _check_factory(make_env, owner: str):
    if not callable(make_env):
        raise TypeError(
            f"The 'make_env' parameter of {owner} must be a callable returning a fresh Gymnasium "
            f"environment. Got {make_env!r} of type {type(make_env).__name__} instead."
        )
    env = make_env()
    from gymnasium.spaces import Discrete

    space = getattr(env, "action_space", None)
    if not isinstance(space, Discrete) or not callable(getattr(env, "step", None)):
        raise TypeError(
            f"The 'make_env' parameter of {owner} must return a Gymnasium environment with a "
            f"Discrete action space; it returned {type(env).__name__} with action space "
            f"{space!r}. Wrap continuous actions in infocontrol.DiscreteActionSet first."
        )
    return env, int(space.n), int(space.start)


class _Snapshot:
    """A copy of an environment mid-episode that hands out fresh copies of itself: pickled once
    and unpickled per copy (cheaper than ``copy.deepcopy`` of Gymnasium's wrapper chains:
    ``benchmarks/bench_predictors.py`` measures both), or deep-copied if it does not pickle."""

    def __init__(self, env, owner: str):
        self.owner = owner
        try:
            self.blob, self.env = pickle.dumps(env, protocol=pickle.HIGHEST_PROTOCOL), None
        except Exception:  # not picklable: deep copies, checked now
            self.blob, self.env = None, _deepcopy(env, owner)

    def copy(self):
        if self.blob is not None:
            return pickle.loads(self.blob)
        return _deepcopy(self.env, self.owner)


def _deepcopy(env, owner: str):
    try:
        return copy.deepcopy(env)
    except Exception as err:  # any failure: the user must make the environment copyable
        raise TypeError(
            f"The environment of {owner} can be copied neither by pickle nor with copy.deepcopy "
            f"({type(err).__name__}: {err}). {owner} steps copies of the environment taken "
            "mid-episode; make it picklable or give it a __deepcopy__ that copies its full "
            "simulator state."
        ) from err


def _reseed(env, gen: np.random.Generator) -> None:
    """Give every numpy Generator held by the environment or one of its wrappers a fresh stream.

    A copy also copies the generators' states, so without this every rollout of a stochastic
    environment from the same snapshot would draw the same noise. A layer that keeps numbers
    already drawn (a buffer) can define ``reseed_noise(generator)``, called after its
    generators are replaced, to discard them."""
    seen = set()
    while env is not None and id(env) not in seen:
        seen.add(id(env))
        for name, value in list(vars(env).items()):
            if isinstance(value, np.random.Generator):
                setattr(env, name, np.random.Generator(np.random.PCG64(int(gen.integers(2**63)))))
        hook = getattr(type(env), "reseed_noise", None)
        if callable(hook):
            hook(env, gen)
        env = getattr(env, "env", None)


@dataclass
class _Walk:
    snapshots: list  # _Snapshot of the environment before each chosen step
    start_obs: np.ndarray  # (n_starts, d) observations at the snapshots
    scale: np.ndarray  # (d,) spread of each dimension under the walk (1 where constant)
    n_actions: int
    start: int  # action_space.start


def _check_scale(scale, n_features: int, owner: str) -> np.ndarray:
    try:
        arr = np.asarray(scale, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.full(0, np.nan)
    if arr.shape != (n_features,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(
            f"The 'scale' parameter of {owner} must be None or {n_features} positive finite "
            f"spreads, one per observation dimension. Got {scale!r} instead."
        )
    return arr


def _walk(make_env, n_starts: int, n_transitions: int, seed, owner: str, scale=None) -> _Walk:
    """A uniformly random walk; copies of the environment before ``n_starts`` distinct steps
    drawn uniformly among its steps (so the starts follow the walk's visits, eq. 4)."""
    env, n_actions, start = _check_factory(make_env, owner)
    gen = np.random.default_rng(seed)
    when = np.sort(gen.choice(n_transitions, size=n_starts, replace=False))
    actions = gen.integers(n_actions, size=n_transitions)
    obs = _flat(env.reset(seed=int(gen.integers(2**32)))[0], owner=owner)
    if scale is not None:  # checked before the walk's work
        scale = _check_scale(scale, obs.size, owner)
    observations = np.empty((n_transitions, obs.size))
    snapshots, start_obs, k = [], [], 0
    for t in range(n_transitions):
        observations[t] = obs
        if k < n_starts and when[k] == t:
            snapshots.append(_Snapshot(env, owner))
            start_obs.append(obs)
            k += 1
        obs, _, terminated, truncated, _ = env.step(start + int(actions[t]))
        obs = _flat(obs, owner=owner)
        if obs.size != observations.shape[1]:
            raise ValueError(f"The environment of {owner} changed its observation's size.")
        if terminated or truncated:
            obs = _flat(env.reset()[0], owner=owner)
    if scale is None:
        sd = observations.std(axis=0)
        scale = np.where(sd > 0, sd, 1.0)
    return _Walk(snapshots, np.array(start_obs), scale, n_actions, start)


def _rollout(snapshot, actions, start: int, gen, owner: str) -> np.ndarray:
    """The observation after ``actions`` from a copy of ``snapshot``; an episode that terminates
    on the way stays at its final observation (the end is absorbing); truncation is ignored."""
    env = snapshot.copy()
    _reseed(env, gen)
    obs = None
    for a in actions:
        obs, _, terminated, _, _ = env.step(start + int(a))
        if terminated:
            break
    return _flat(obs, owner=owner)


# --- mixture information of Gaussian components ---------------------------------------------


def _logsumexp(x: np.ndarray, axis: int) -> np.ndarray:
    top = np.max(x, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    return np.log(np.sum(np.exp(x - top), axis=axis)) + np.squeeze(top, axis=axis)


def _sqdist(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    d2 = (x * x).sum(1)[:, None] + (y * y).sum(1)[None, :] - 2.0 * x @ y.T
    return np.maximum(d2, 0.0)


def _gaussian_entropy(d: int, sigma: float) -> float:
    return 0.5 * d * math.log(2.0 * math.pi * math.e * sigma * sigma)


def _mixture_mi_mc(means, groups, sigma, n_mc, gen, chunk=512):
    """(I(G; Y), its Monte Carlo standard error, H(Y), H(Y|G)) for Y = mean_C + N(0, sigma^2 I),
    C uniform over the components and G = groups[C], from about ``n_mc`` draws of Y with the
    exact mixture densities. The draws are stratified (the same number from every component,
    at least one), which removes the variance of picking components."""
    C, d = means.shape
    sizes = np.bincount(groups)
    const = -0.5 * d * math.log(2.0 * math.pi * sigma * sigma)
    every = np.repeat(np.arange(C), -(-n_mc // C))
    n_mc = every.size
    terms = np.empty(n_mc)
    log_py = np.empty(n_mc)
    for lo in range(0, n_mc, chunk):
        hi = min(lo + chunk, n_mc)
        comp = every[lo:hi]
        y = means[comp] + sigma * gen.standard_normal((hi - lo, d))
        L = -_sqdist(y, means) / (2.0 * sigma * sigma)
        lp = _logsumexp(L, 1) - math.log(C)
        same = groups[None, :] == groups[comp][:, None]
        lpg = _logsumexp(np.where(same, L, -np.inf), 1) - np.log(sizes[groups[comp]])
        terms[lo:hi] = lpg - lp
        log_py[lo:hi] = lp
    h = -(log_py.mean() + const)
    mi = float(terms.mean())
    # Within-stratum variance: the strata are fixed, not drawn.
    per = terms.reshape(C, -1)
    within = per.var(axis=1, ddof=1).mean() if per.shape[1] > 1 else terms.var(ddof=1)
    se = float(math.sqrt(within / n_mc))
    return mi, se, float(h), float(h - mi)


def _pairwise_term(d2: np.ndarray, groups, factor: float, within: bool) -> float:
    """-sum_i w_i log sum_j w_j exp(-d2_ij / factor), over all components or within groups."""
    K = np.exp(-d2 / factor)
    if within:
        K = np.where(groups[:, None] == groups[None, :], K, 0.0)
        sizes = np.bincount(groups)[groups]
        return float(-np.mean(np.log(K.sum(1) / sizes)))
    return float(-np.mean(np.log(K.mean(1))))


def _mixture_mi_pairwise(means, groups, sigma):
    """Kolchinsky & Tracey (2017) bounds on I(G; Y) from pairwise distances of the components:
    the Bhattacharyya distance ||mu_i - mu_j||^2 / (8 sigma^2) bounds H(Y) below, the KL
    divergence ||mu_i - mu_j||^2 / (2 sigma^2) above. Returns (lower, upper)."""
    d2 = _sqdist(means, means)
    s2 = sigma * sigma
    lower = _pairwise_term(d2, groups, 8 * s2, False) - _pairwise_term(d2, groups, 2 * s2, True)
    upper = _pairwise_term(d2, groups, 2 * s2, False) - _pairwise_term(d2, groups, 8 * s2, True)
    return max(lower, 0.0), max(upper, 0.0)


# --- the public function ------------------------------------------------------------------------


@dataclass(frozen=True)
class ReachControlInformation:
    """Result of :func:`reach_control_information`.

    Attributes
    ----------
    expected : float
        Mean of the per-start M_n over the starts (eq. 4 with the walk's visits), in nats.
    stderr : float
        Standard error of ``expected`` over the starts (their sample standard deviation over
        sqrt(n_starts)); it includes the Monte Carlo error of each start's value.
    ci : tuple of float
        Normal 95% interval, ``expected`` +- 1.96 ``stderr``.
    per_state : xarray.Dataset
        Over dim ``state`` (one row per start, in walk order): ``mutual_information`` (M_n of
        the start), ``entropy`` and ``conditional_entropy`` (of the final observation: labels'
        plug-in entropies, or differential entropies in standardised coordinates),
        ``n_sequences`` (distinct sequences rolled out), ``weight`` (1 / n_starts), with
        ``mc_stderr`` (``monte_carlo``) or ``lower`` and ``upper`` (``pairwise``); and
        ``observation`` over (``state``, ``feature``), the start's observation.
    horizon : int
        Number n of steps of each action sequence.
    resolution : float or None
        Standard deviation of the Gaussian read-out noise in standardised coordinates; None
        for exact labels.
    scale : ndarray of shape (n_features,)
        Each observation dimension's spread under the walk, or the ``scale`` given (what
        standardises the observations).
    method : str
        ``"labels"``, ``"monte_carlo"`` or ``"pairwise"`` (what ``"auto"`` resolved to).
    n_starts, n_sequences, n_repeats : int
        Starts, sequences per start (all |A|^n when that is at most the ``n_sequences`` asked
        for), rollouts per sequence.
    exhaustive : bool
        Whether every sequence was enumerated (else they were drawn uniformly).
    units : str
        ``"nats"``.
    """

    expected: float
    stderr: float
    ci: tuple[float, float]
    per_state: xr.Dataset
    horizon: int
    resolution: float | None
    scale: np.ndarray
    method: str
    n_starts: int
    n_sequences: int
    n_repeats: int
    exhaustive: bool
    units: str = "nats"


def _sequences(n_actions: int, horizon: int, n_sequences: int, gen) -> tuple[np.ndarray, bool]:
    if horizon * math.log(n_actions) <= math.log(n_sequences) + 1e-12:
        seqs = np.array(list(itertools.product(range(n_actions), repeat=horizon)), np.int64)
        return seqs.reshape(-1, horizon), True
    return gen.integers(n_actions, size=(n_sequences, horizon)), False


def _codes(rows: np.ndarray) -> np.ndarray:
    return np.unique(rows, axis=0, return_inverse=True)[1].ravel().astype(np.int64)


def _probe_repeats(walk: _Walk, horizon: int, gen, owner: str) -> int:
    """1 if two independently seeded rollouts of a few sequences from a few starts agree."""
    for snap in walk.snapshots[:8]:
        for seq in gen.integers(walk.n_actions, size=(8, horizon)):
            first = _rollout(snap, seq, walk.start, gen, owner)
            if not np.array_equal(first, _rollout(snap, seq, walk.start, gen, owner)):
                return _STOCHASTIC_REPEATS
    return 1


def reach_control_information(
    make_env,
    *,
    horizon,
    resolution=None,
    n_starts=32,
    n_sequences=128,
    method="auto",
    rng=None,
    n_repeats=None,
    n_transitions=None,
    n_monte_carlo=1024,
    estimator="plugin",
    scale=None,
) -> ReachControlInformation:
    """n-step control information M_n = I(A_1..A_n ; S_{t+n} | S_t) of random action sequences.

    Parameters
    ----------
    make_env : callable
        Returns a fresh Gymnasium environment with a ``Discrete`` action space (an action set).
        Copies of it taken mid-episode (by pickle, else ``copy.deepcopy``) must continue the
        episode independently, with the same state; numpy Generators it or its wrappers hold
        as attributes (its ``np_random``, the noise of :class:`infocontrol.DiscreteActionSet`)
        are reseeded in every copy, so repeated rollouts draw independent noise; a layer that
        buffers numbers already drawn must define ``reseed_noise(generator)`` to discard them
        (else its noise repeats across copies and it is taken for deterministic).
    horizon : int >= 1
        Length n of the action sequences. ``horizon=1`` is the paper's M at this resolution.
    resolution : float > 0, optional
        Standard deviation of the Gaussian noise through which the final observation is read,
        in standardised coordinates. ``None`` reads exact labels (each distinct observation
        vector is one outcome): for discrete observations, or for the infinite-resolution M_n
        of continuous ones (then log of the number of distinct outcomes for a deterministic
        environment).
    n_starts : int >= 1, default=32
        Start states, copies of the environment before distinct steps drawn uniformly among the
        steps of one uniformly random walk of ``n_transitions`` steps.
    n_sequences : int >= 1, default=128
        Sequences per start: all |A|^n if that is at most ``n_sequences``, else ``n_sequences``
        drawn uniformly (with replacement, new ones per start).
    method : {"auto", "labels", "monte_carlo", "pairwise"}, default="auto"
        ``"labels"``: plug-in (or ``estimator``) information of the exact labels (needs
        ``resolution=None``). ``"monte_carlo"``: the Gaussian channel's information by Monte
        Carlo with the exact mixture densities. ``"pairwise"``: the midpoint of the Kolchinsky
        & Tracey (2017) pairwise-distance bounds (``per_state.lower``, ``upper``). ``"auto"``:
        ``"labels"`` without a resolution, else ``"monte_carlo"`` (see Notes).
    rng : None, int, SeedSequence or Generator, optional
        Fixes the walk, the starts, the sequences, the rollouts' noise and the Monte Carlo.
    n_repeats : int >= 1, optional
        Rollouts per sequence (for the conditional term of a stochastic environment). Default:
        1 if a probe (8 random sequences from each of the first 8 starts, each rolled out
        twice with fresh noise) finds every pair identical, else 8. The probe can miss rare
        noise: give ``n_repeats`` for an environment known to be stochastic.
    n_transitions : int, optional
        Length of the random walk; default ``max(5000, 20 * n_starts)`` (the spread that
        standardises the observations is that of this walk: a short walk of an environment
        with long episodes gives a noisy one).
    n_monte_carlo : int >= 2, default=1024
        Draws of the read-out per start (``"monte_carlo"``).
    scale : array_like of shape (n_features,), optional
        Positive spreads to standardise the observations with, instead of the walk's (e.g.
        one action set's, to compare a family on a common scale).
    estimator : str, default="plugin"
        Entropy estimator of the ``"labels"`` method (one of ``ENTROPY_ESTIMATORS``); the
        plug-in value is exact when every sequence is enumerated and the environment is
        deterministic.

    Returns
    -------
    ReachControlInformation
        ``expected`` (nats), ``stderr``, ``ci``, ``per_state`` (one row per start), and what
        was measured (``horizon``, ``resolution``, ``scale``, ``method``, ...).

    Raises
    ------
    TypeError
        ``make_env`` not callable or not returning an environment with a Discrete action
        space; an environment that neither pickle nor ``copy.deepcopy`` can copy; parameters
        of the wrong type.
    ValueError
        A parameter out of its range (the message names it); ``method="labels"`` with a
        resolution, or a Gaussian method without one; NaN observations.

    Notes
    -----
    For start s and sequence a = (a_1..a_n), the rollout steps a copy of the environment n
    times; an episode that terminates on the way keeps its final observation (the end is
    absorbing); truncation by a time limit is ignored (a time limit is not dynamics). With
    observation x, the read-out is Y = x / scale + N(0, resolution^2 I), ``scale`` being each
    dimension's standard deviation over the walk's observations (ddof 0; 1 for a dimension
    constant along the walk), unless ``scale`` is given. Each action set's own walk sets its
    scale, so a family of action sets whose walks spread differently is read on different
    scales; pass one ``scale`` (e.g. the standard set's ``result.scale``) to compare them on
    a common one. Given the rollouts mu_(a, r) (r = 1..R repeats), p(y | a) is the
    mixture of their R Gaussians and p(y) that of all of them, so M_n(s) = E[log p(Y | A) /
    p(Y)]: ``"monte_carlo"`` averages it over ``n_monte_carlo`` draws (unbiased for the
    rollouts' mixture; bounded by log of the number of sequences draw by draw; the draws are
    stratified over the rollouts). The pairwise bounds are tight for well separated or
    coincident effects but far apart in between. Measured on a one-dimensional linear system
    at resolutions 0.01-0.3 and horizons 1 and 3 (``python benchmarks/bench_predictors.py
    --accuracy``: 8 starts, truth by 10^6 draws of the exact densities), the midpoint errs by
    up to +30%, Monte Carlo by at most 0.6% where M_n >= 0.1 nats and by 8.8% at
    M_n = 0.009 (run of 2026-12-18): hence ``"auto"`` is Monte Carlo.

    M_n <= n log |A|, and, by data processing, a coarser resolution or noisier dynamics never
    add control (in expectation). Each start's value is the information of its rollouts: with
    drawn sequences or few repeats it is an estimate. With stochastic dynamics the R rollouts'
    Gaussians stand in for p(y | a): a lumpier conditional than the truth, which biases M_n
    upward when the dynamics' spread exceeds the resolution; raise ``n_repeats`` until M_n
    stops falling (``tests/test_reach.py``: within 2% of the truth at 96 repeats for noise
    0.02 per step, resolution 0.1). Labels: the plug-in bias, ~(K - 1) / (2R) per sequence for
    K outcomes (``estimator="miller_madow"`` corrects most of it).

    Cost: n_starts x n_sequences x n_repeats copies (unpickled from one pickle per start) and
    n steps each, plus O(n_monte_carlo x n_sequences x n_repeats x n_features) per start
    (``benchmarks/bench_predictors.py`` measures it per action set).

    References
    ----------
    .. [1] T. Jung, D. Polani, P. Stone, "Empowerment for continuous agent-environment
       systems", Adaptive Behavior 19 (2011).
    .. [2] A. Kolchinsky, B. D. Tracey, "Estimating mixture entropy with pairwise distances",
       Entropy 19 (2017).

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import GridWorldEnv
    >>> res = ic.reach_control_information(lambda: GridWorldEnv(5, "4", start=(2, 2),
    ...                                    max_episode_steps=1), horizon=2, n_starts=4, rng=0)
    >>> round(res.expected, 4)   # the 16 sequences from the centre reach 9 cells, not uniformly
    2.0794
    >>> res.method, res.n_sequences, res.exhaustive
    ('labels', 16, True)
    >>> from domains.classic import make_mountain_car
    >>> mc = ic.reach_control_information(lambda: make_mountain_car([-1.0, 0.0, 1.0]), horizon=3,
    ...                                   resolution=0.05, n_starts=8, rng=0)
    >>> bool(0.0 < mc.expected <= 3 * np.log(3)), mc.method
    (True, 'monte_carlo')
    """
    horizon = check_int(horizon, "horizon", low=1, owner=_OWNER)
    if resolution is not None:
        resolution = check_float(resolution, "resolution", low=0.0, low_open=True, owner=_OWNER)
    n_starts = check_int(n_starts, "n_starts", low=1, owner=_OWNER)
    n_sequences = check_int(n_sequences, "n_sequences", low=1, owner=_OWNER)
    check_option(method, "method", REACH_METHODS, owner=_OWNER)
    if n_repeats is not None:
        n_repeats = check_int(n_repeats, "n_repeats", low=1, owner=_OWNER)
    if n_transitions is None:
        n_transitions = max(5000, 20 * n_starts)
    n_transitions = check_int(n_transitions, "n_transitions", low=n_starts, owner=_OWNER)
    n_monte_carlo = check_int(n_monte_carlo, "n_monte_carlo", low=2, owner=_OWNER)
    check_option(estimator, "estimator", ENTROPY_ESTIMATORS, owner=_OWNER)
    if method == "auto":
        method = "labels" if resolution is None else "monte_carlo"
    if method == "labels" and resolution is not None:
        raise ValueError(
            f"The 'method' parameter of {_OWNER} is 'labels', which reads exact observations; "
            f"'resolution' must then be None. Got resolution={resolution!r} instead."
        )
    if method != "labels" and resolution is None:
        raise ValueError(
            f"The 'resolution' parameter of {_OWNER} must be a float in the range (0, inf) for "
            f"method={method!r} (the Gaussian read-out's standard deviation). Got None instead."
        )
    walk_seed, probe_seed, start_seed = as_seed_sequence(rng, _OWNER).spawn(3)
    walk = _walk(make_env, n_starts, n_transitions, walk_seed, _OWNER, scale)
    if n_repeats is None:
        n_repeats = _probe_repeats(walk, horizon, np.random.default_rng(probe_seed), _OWNER)

    rows = []
    for snap, seed in zip(walk.snapshots, start_seed.spawn(n_starts), strict=True):
        gen = np.random.default_rng(seed)
        seqs, exhaustive = _sequences(walk.n_actions, horizon, n_sequences, gen)
        groups = _codes(seqs)
        finals = np.array([
            _rollout(snap, seq, walk.start, gen, _OWNER) for seq in seqs for _ in range(n_repeats)
        ])  # fmt: skip
        rows.append((finals, np.repeat(groups, n_repeats), gen, exhaustive))

    names = ("mutual_information", "entropy", "conditional_entropy", "n_sequences")
    per = {name: np.empty(n_starts) for name in names}
    extra = {}
    if method == "labels":
        from infocontrol.control import control_information

        labels = _codes(np.vstack([r[0] for r in rows]))
        states = np.concatenate([np.full(r[1].size, i) for i, r in enumerate(rows)])
        ci = control_information(states, np.concatenate([r[1] for r in rows]), labels,
                                 estimator=estimator, state_weights="uniform",
                                 n_states=max(n_starts, int(labels.max()) + 1))  # fmt: skip
        ps = ci.per_state.isel(state=slice(0, n_starts))
        per["mutual_information"] = ps.mutual_information.values
        per["entropy"] = ps.entropy.values
        per["conditional_entropy"] = ps.conditional_entropy.values
    else:
        key = "mc_stderr" if method == "monte_carlo" else "lower"
        extra = {key: np.empty(n_starts)}
        if key == "lower":
            extra["upper"] = np.empty(n_starts)
    for i, (finals, groups, gen, _) in enumerate(rows):
        per["n_sequences"][i] = np.unique(groups).size
        if method == "labels":
            continue
        means = finals / walk.scale
        if method == "monte_carlo":
            mi, se, h, hc = _mixture_mi_mc(means, groups, resolution, n_monte_carlo, gen)
            extra["mc_stderr"][i] = se
        else:
            lo, hi = _mixture_mi_pairwise(means, groups, resolution)
            extra["lower"][i], extra["upper"][i] = lo, hi
            mi = 0.5 * (lo + hi)
            h = hc = math.nan
        per["mutual_information"][i], per["entropy"][i], per["conditional_entropy"][i] = mi, h, hc

    m = per["mutual_information"]
    expected = float(m.mean())
    stderr = float(m.std(ddof=1) / math.sqrt(n_starts)) if n_starts > 1 else math.nan
    long = {
        "mutual_information": ("n-step control information of the start, M_n(s)", "nats"),
        "entropy": ("entropy of the read-out of the final observation", "nats"),
        "conditional_entropy": ("its entropy given the action sequence", "nats"),
        "n_sequences": ("distinct action sequences rolled out", "1"),
        "mc_stderr": ("Monte Carlo standard error of M_n(s)", "nats"),
        "lower": ("Kolchinsky-Tracey lower bound of M_n(s) (Bhattacharyya)", "nats"),
        "upper": ("Kolchinsky-Tracey upper bound of M_n(s) (KL)", "nats"),
    }
    data = {k: ("state", v, {"long_name": long[k][0], "units": long[k][1]})
            for k, v in (per | extra).items()}  # fmt: skip
    weight_attrs = {"long_name": "weight of the start in the expectation", "units": "1"}
    data["weight"] = ("state", np.full(n_starts, 1.0 / n_starts), weight_attrs)
    obs_attrs = {"long_name": "observation at the start", "units": "observation"}
    data["observation"] = (("state", "feature"), walk.start_obs, obs_attrs)
    config = {"horizon": horizon, "resolution": resolution, "n_starts": n_starts,
              "n_sequences": n_sequences, "n_repeats": n_repeats, "method": method,
              "n_transitions": n_transitions, "n_monte_carlo": n_monte_carlo,
              "estimator": estimator}  # fmt: skip
    attrs = {"quantity": "n-step control information", "units": "nats", "horizon": horizon,
             "method": method, "expected": expected, "config": json.dumps(config)}  # fmt: skip
    per_state = xr.Dataset(data, coords={"state": np.arange(n_starts)}, attrs=attrs)
    return ReachControlInformation(
        expected=expected,
        stderr=stderr,
        ci=(expected - 1.96 * stderr, expected + 1.96 * stderr),
        per_state=per_state,
        horizon=horizon,
        resolution=resolution,
        scale=walk.scale,
        method=method,
        n_starts=n_starts,
        n_sequences=int(per["n_sequences"].max()),
        n_repeats=n_repeats,
        exhaustive=rows[0][3],
    )
