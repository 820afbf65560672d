"""Task-aware baselines for comparing action sets: the uniform random policy's return, and how
well an action set imitates a reference controller.

M (and M_n, :mod:`infocontrol.reach`) knows nothing of the task. These two do, cheaply and
before any learning: the random policy's return says how often random actions already solve
the task; imitation says whether the action set can do what a good controller does, and with
how many distinct actions.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_int, check_option
from infocontrol.estimators import entropy
from infocontrol.reach import _check_factory, _reseed, _walk
from infocontrol.sampling import _flat

__all__ = ["Imitation", "RandomPolicyReturn", "imitation", "random_policy_return"]


@dataclass(frozen=True)
class RandomPolicyReturn:
    """Result of :func:`random_policy_return`.

    Attributes
    ----------
    mean : float
        Mean undiscounted return per episode.
    sem : float
        Its standard error (sample standard deviation over sqrt(n_episodes)); NaN for one
        episode.
    success_rate : float
        Fraction of successful episodes: by default those that terminated before truncation
        (``success="terminated"``), with ``success="truncated"`` those that reached the time
        limit without terminating.
    expected, stderr : float
        ``mean`` and ``sem`` under the names every predictor's result shares.
    returns, lengths : ndarray of shape (n_episodes,)
        Return and length of each episode.
    terminated : ndarray of shape (n_episodes,), bool
        Whether each episode terminated (rather than being truncated).
    """

    mean: float
    sem: float
    success_rate: float
    returns: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray

    @property
    def expected(self) -> float:
        """The mean return (the name the other predictors' results use)."""
        return self.mean

    @property
    def stderr(self) -> float:
        """The standard error of the mean return."""
        return self.sem


#: What a successful episode of :func:`random_policy_return` is.
SUCCESS = ("terminated", "truncated")


def random_policy_return(
    make_env, *, n_episodes, rng, max_steps=100_000, success="terminated"
) -> RandomPolicyReturn:
    """Return and success rate of the uniformly random policy, from the environment's resets.

    Parameters
    ----------
    make_env : callable
        Returns a fresh Gymnasium environment with a ``Discrete`` action space.
    n_episodes : int >= 1
        Episodes to run; the first reset is seeded from ``rng``, the later ones continue the
        environment's own generator (as :func:`infocontrol.random_walk` does).
    rng : None, int, SeedSequence or Generator
        Fixes the actions and the first reset.
    max_steps : int >= 1, default=100000
        Safety bound on one episode's length for environments without a time limit; an
        episode that reaches it counts as truncated.
    success : {"terminated", "truncated"}, default="terminated"
        What a successful episode is: one that ends in the task's own termination (a goal
        reached: Mountain Car, Acrobot, a gridworld), or one that lasts to the time limit
        without terminating (a task whose termination is a failure: CartPole's fall).

    Returns
    -------
    RandomPolicyReturn
        ``mean``, ``sem``, ``success_rate`` and the per-episode ``returns``, ``lengths`` and
        ``terminated``.

    Raises
    ------
    TypeError
        ``make_env`` not callable or not returning an environment with a Discrete action space.
    ValueError
        ``n_episodes`` or ``max_steps`` below 1, or an unknown ``success`` (the message names
        it); a bad ``rng``.

    Notes
    -----
    The naive task-aware baseline of issue 24: an action set under which random actions
    already reach the goal gives an epsilon-greedy learner that starts from zero values the
    successes it needs. By default "success" is Gymnasium's ``terminated`` (the task's own end:
    a goal, or a failure such as CartPole's fall, whose rate is then a failure rate: pass
    ``success="truncated"`` there). Cost: one ``env.step`` per step of every episode.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import GridWorldEnv
    >>> res = ic.random_policy_return(lambda: GridWorldEnv(4, "4", max_episode_steps=50),
    ...                               n_episodes=200, rng=0)
    >>> -50 <= res.mean < 0, 0 < res.success_rate < 1, res.sem > 0
    (True, True, True)

    CartPole ends in failure: success is lasting to the time limit, which a random policy
    never does.

    >>> import gymnasium as gym
    >>> res = ic.random_policy_return(lambda: gym.make("CartPole-v1"), n_episodes=20, rng=0,
    ...                               success="truncated")
    >>> res.success_rate, bool(res.terminated.all())
    (0.0, True)
    """
    owner = "random_policy_return"
    n_episodes = check_int(n_episodes, "n_episodes", low=1, owner=owner)
    max_steps = check_int(max_steps, "max_steps", low=1, owner=owner)
    check_option(success, "success", SUCCESS, owner=owner)
    gen = np.random.default_rng(as_seed_sequence(rng, owner))
    env, n_actions, start = _check_factory(make_env, owner)
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    terminated = np.zeros(n_episodes, dtype=bool)
    for k in range(n_episodes):
        env.reset(seed=int(gen.integers(2**32)) if k == 0 else None)
        while lengths[k] < max_steps:
            _, reward, term, trunc, _ = env.step(start + int(gen.integers(n_actions)))
            returns[k] += float(reward)
            lengths[k] += 1
            if term or trunc:
                terminated[k] = bool(term)
                break
    sem = float(returns.std(ddof=1) / math.sqrt(n_episodes)) if n_episodes > 1 else math.nan
    return RandomPolicyReturn(
        mean=float(returns.mean()),
        sem=sem,
        success_rate=float((terminated if success == "terminated" else ~terminated).mean()),
        returns=returns,
        lengths=lengths,
        terminated=terminated,
    )


@dataclass(frozen=True)
class Imitation:
    """Result of :func:`imitation`.

    Attributes
    ----------
    fidelity : float
        Sum over states of the best imitation's distance to the reference's next observation
        over the sum of the reference's own displacements (standardised coordinates): 0 is a
        perfect imitation, 1 is as far off as not moving in the reference's direction at all.
    fidelity_stderr : float
        Its standard error over the states (delta method for a ratio of means).
    policy_entropy : float
        Plug-in entropy of the best-imitating action A* over the states, in nats.
    policy_entropy_grassberger : float
        Its Grassberger estimate, in nats.
    expected, stderr : float
        ``fidelity`` and ``fidelity_stderr`` under the names every predictor's result shares.
    per_state : xarray.Dataset
        Over dim ``state``: ``distance`` (best imitation to reference), ``reference_displacement``
        and ``best_action``.
    scale : ndarray of shape (n_features,)
        The standardisation (each dimension's spread under the random walk).
    n_states : int
        States sampled.
    """

    fidelity: float
    fidelity_stderr: float
    policy_entropy: float
    policy_entropy_grassberger: float
    per_state: xr.Dataset
    scale: np.ndarray
    n_states: int

    @property
    def expected(self) -> float:
        """The fidelity (the name the other predictors' results use)."""
        return self.fidelity

    @property
    def stderr(self) -> float:
        """The standard error of the fidelity."""
        return self.fidelity_stderr


def imitation(make_env, reference, *, n_states, rng, n_transitions=None, scale=None) -> Imitation:
    """How closely an action set can follow a reference controller, and with how many actions.

    Parameters
    ----------
    make_env : callable
        Returns a fresh Gymnasium environment with a ``Discrete`` action space (the candidate
        action set). It must pickle or deep-copy mid-episode (as for
        :func:`infocontrol.reach_control_information`).
    reference : callable
        ``reference(env) -> observation``: given a copy of the environment at a sampled state
        (the candidate's environment; the reference may step it, its unwrapped base, or its
        own action set on it), the observation a good controller would produce next.
        ``domains/references.py`` has references for the study's domains.
    n_states : int >= 1
        States sampled, copies of the environment before distinct steps of one uniformly random
        walk (as the starts of :func:`infocontrol.reach_control_information`).
    rng : None, int, SeedSequence or Generator
        Fixes the walk, the sampled states and the copies' noise.
    n_transitions : int, optional
        Length of the random walk; default ``max(5000, 20 * n_states)``.
    scale : array_like of shape (n_features,), optional
        Positive spreads to standardise the observations with, instead of the walk's.

    Returns
    -------
    Imitation
        ``fidelity`` (0 = perfect), ``fidelity_stderr``, ``policy_entropy`` (plug-in) and
        ``policy_entropy_grassberger`` (nats), ``per_state``.

    Raises
    ------
    TypeError
        ``make_env`` or ``reference`` not callable; an environment without a Discrete action
        space or that cannot be copied; a reference returning a non-numeric observation.
    ValueError
        ``n_states`` or ``n_transitions`` out of range (the message names it); a reference's
        observation of the wrong size, or with NaN.

    Notes
    -----
    At each sampled state s (observation o), the reference's next observation r and, for
    every action a of the set, the next observation o_a of one step from a fresh copy are
    standardised (divided by each dimension's spread under the walk; 1 where constant). The
    best imitation is A* = argmin_a ||o_a - r|| (the lowest index among ties), its distance
    d(s) = ||o_A* - r|| and the reference's displacement D(s) = ||r - o||; fidelity =
    sum d / sum D. The policy complexity H(A*) says how many distinct actions the imitating
    policy needs: 0 when one action does the job everywhere. Stochastic environments: one
    rollout per action, with fresh noise (the copies' generators are reseeded). Cost:
    n_states x (n_actions + 1) copies and one step each, plus the reference's own work.

    Examples
    --------
    >>> import infocontrol as ic
    >>> from infocontrol.testing import GridWorldEnv
    >>> from domains.references import gridworld_shortest_path
    >>> make = lambda: GridWorldEnv(5, "4", max_episode_steps=50)
    >>> res = ic.imitation(make, gridworld_shortest_path, n_states=20, rng=0)
    >>> res.fidelity, res.policy_entropy > 0     # four moves contain the shortest path's
    (0.0, True)
    >>> stay = ic.imitation(lambda: GridWorldEnv(5, [(0, 0)], max_episode_steps=50),
    ...                     gridworld_shortest_path, n_states=20, rng=0)
    >>> round(stay.fidelity, 6), stay.policy_entropy    # staying put imitates nothing
    (1.0, 0.0)
    """
    owner = "imitation"
    if not callable(reference):
        raise TypeError(
            f"The 'reference' parameter of {owner} must be a callable env -> next observation. "
            f"Got {reference!r} of type {type(reference).__name__} instead."
        )
    n_states = check_int(n_states, "n_states", low=1, owner=owner)
    if n_transitions is None:
        n_transitions = max(5000, 20 * n_states)
    n_transitions = check_int(n_transitions, "n_transitions", low=n_states, owner=owner)
    walk_seed, roll_seed = as_seed_sequence(rng, owner).spawn(2)
    walk = _walk(make_env, n_states, n_transitions, walk_seed, owner, scale)
    gen = np.random.default_rng(roll_seed)
    dist = np.empty(n_states)
    disp = np.empty(n_states)
    best = np.empty(n_states, dtype=np.int64)
    for i, (snap, obs) in enumerate(zip(walk.snapshots, walk.start_obs, strict=True)):
        env = snap.copy()
        _reseed(env, gen)
        target = _flat(reference(env), owner=f"{owner}'s reference")
        if target.size != obs.size:
            raise ValueError(
                f"The 'reference' parameter of {owner} returned an observation of {target.size} "
                f"values; the environment's have {obs.size}."
            )
        nexts = np.empty((walk.n_actions, obs.size))
        for a in range(walk.n_actions):
            env = snap.copy()
            _reseed(env, gen)
            nexts[a] = _flat(env.step(walk.start + a)[0], owner=owner)
        d = np.linalg.norm((nexts - target) / walk.scale, axis=1)
        best[i] = int(np.argmin(d))
        dist[i] = d[best[i]]
        disp[i] = np.linalg.norm((target - obs) / walk.scale)
    total = disp.sum()
    fidelity = float(dist.sum() / total) if total > 0 else math.nan
    se = math.nan
    if n_states > 1 and total > 0:
        se = float(np.std(dist - fidelity * disp, ddof=1) / math.sqrt(n_states) / disp.mean())
    counts = np.bincount(best, minlength=walk.n_actions)
    per_state = xr.Dataset(
        {
            "distance": ("state", dist, {"long_name": "best imitation to the reference",
                                         "units": "standardised"}),
            "reference_displacement": ("state", disp, {"long_name": "the reference's step",
                                                       "units": "standardised"}),
            "best_action": ("state", best, {"long_name": "best-imitating action", "units": "1"}),
        },
        coords={"state": np.arange(n_states)},
        attrs={"quantity": "imitation", "config": json.dumps({"n_states": n_states,
                                                              "n_transitions": n_transitions})},
    )  # fmt: skip
    return Imitation(
        fidelity=fidelity,
        fidelity_stderr=se,
        policy_entropy=entropy(counts),
        policy_entropy_grassberger=entropy(counts, estimator="grassberger"),
        per_state=per_state,
        scale=walk.scale,
        n_states=n_states,
    )
