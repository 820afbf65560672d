"""The learning-curve protocol: learn, and evaluate the greedy policy at checkpoints."""

from __future__ import annotations

import copy
import json

import numpy as np
import xarray as xr
from tqdm.auto import tqdm

from infocontrol import _lean
from infocontrol._kernels import lean as _kl
from infocontrol._kernels import qlambda as _kq
from infocontrol._random import as_seed_sequence
from infocontrol._validation import check_int
from infocontrol.learning.qlambda import _N_UNIFORMS, _UNIFORMS_PER_STEP, QLambda
from infocontrol.sampling import lean_noops, lean_step_into

__all__ = ["run_learning"]

_TIE_BLOCK = 1024  # evaluation steps per block of tie-break numbers


def _make_envs(env):
    """(learning env, evaluation env); the evaluation env is a deep copy taken before any step."""
    if isinstance(env, type) or (callable(env) and not hasattr(env, "step")):
        return env(), env(), "factory"
    if not hasattr(env, "step") or not hasattr(env, "reset"):
        raise TypeError(
            "The 'env' parameter of run_learning must be a Gymnasium environment or a "
            f"zero-argument callable returning one. Got {type(env).__name__} instead."
        )
    try:
        eval_env = copy.deepcopy(env)
    except Exception as exc:  # e.g. an environment holding a live window or socket
        raise TypeError(
            "run_learning evaluates on a copy.deepcopy of 'env', which failed "
            f"({type(exc).__name__}: {exc}); pass a zero-argument factory instead."
        ) from exc
    return env, eval_env, "deepcopy"


def _check_spaces(env, agent):
    space = getattr(env, "action_space", None)
    n = getattr(space, "n", None)
    if space is None or type(space).__name__ != "Discrete" or n is None:
        raise TypeError(
            "run_learning needs an environment with a Discrete action space (QLambda picks "
            f"one of n_actions actions). Got {space!r} instead."
        )
    if int(n) != agent.n_actions or int(getattr(space, "start", 0)) != 0:
        raise ValueError(
            f"The environment's action space {space!r} does not match the agent's "
            f"n_actions={agent.n_actions} (actions 0 .. n_actions - 1)."
        )
    obs_space = getattr(env, "observation_space", None)
    shape = getattr(obs_space, "shape", None)
    if shape is not None and tuple(shape) != (agent.representation.n_dims,):
        raise ValueError(
            f"The environment's observations have shape {tuple(shape)} but the agent's "
            f"representation expects ({agent.representation.n_dims},)."
        )


class _Stepper:
    """One environment step for the protocol's loops: the environment's lean ``step_into``
    (observation written into one preallocated float64 array, no info dict) when it offers
    one, Gymnasium's ``step`` otherwise; both give the same transitions.

    ``step(action) -> (obs, reward, terminated, truncated, info)``; on the lean path ``obs``
    is the same array every time (overwritten by the next step) and ``info`` is None.
    """

    def __init__(self, env, n_obs):
        self.env = env
        self.step_into = lean_step_into(env, n_obs)
        self.noops = lean_noops(env, n_obs)  # (noop_table, noop_commit) or None
        self.obs = np.empty(n_obs)
        self.step = self._step if self.step_into is None else self._lean_step

    def _lean_step(self, action):
        reward, terminated, truncated = self.step_into(action, self.obs)
        return self.obs, float(reward), terminated, truncated, None

    def _step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        return obs, float(reward), terminated, truncated, info


def _evaluate(agent, env, n_episodes, seed_seq, max_steps):
    """Greedy (epsilon 0) episodes without learning; tie-breaks from ``seed_seq`` only."""
    stepper = _Stepper(env, agent.representation.n_dims)
    env_seq, tie_seq = seed_seq.spawn(2)  # independent streams for the env and the tie-breaks
    rng = np.random.default_rng(tie_seq)
    # Three tie-break numbers per step, drawn in blocks: the same stream as one draw per step.
    ties, t = rng.random(3 * _TIE_BLOCK), 0
    act, step = agent._act, stepper.step
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    success = np.zeros(n_episodes, dtype=np.int64)
    seed = int(env_seq.generate_state(1)[0])
    if stepper.noops is not None:  # the no-op steps inside the kernel (infocontrol._lean)
        table, commit = stepper.noops
        fbuf, ibuf, greedy = agent._fbuf, agent._ibuf, _kl.greedy
        pos = np.zeros(3, dtype=np.int64)  # next tie-break, episode steps, step limit
        pos[2] = 0 if max_steps is None else max_steps
        pos_view = memoryview(pos)  # item access from Python ~3x cheaper than numpy's
    for k in range(n_episodes):
        obs, info = env.reset(seed=seed if k == 0 else None)
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        total, steps, terminated = 0.0, 0, False
        while True:
            if stepper.noops is not None:
                ftab, itab = table()
                pos_view[0], pos_view[1] = t, steps
                ftab[_lean.F_RETURN] = total
                a = greedy(fbuf, ibuf, obs, ties, pos, ftab, itab)
                made = commit()
                t, steps = pos_view[0], pos_view[1]
                if made:
                    total = float(ftab[_lean.F_RETURN])
                    if itab[_lean.I_KIND] == 1:  # went on from the no-op observation
                        obs = ftab[_lean.F_OBS : _lean.F_OBS + obs.shape[0]].copy()
                if a == -2:  # the block is used up
                    ties, t = rng.random(3 * _TIE_BLOCK), 0
                    continue
                if a == -1:  # ended on a table step (or the step limit)
                    terminated, info = bool(itab[_lean.I_FLAGS] & 1), None
                    break
                if a < 0:
                    agent._raise(a, obs)
            else:
                if t == 3 * _TIE_BLOCK:
                    ties, t = rng.random(3 * _TIE_BLOCK), 0
                a = act(obs, ties[t : t + 3], True)
                t += 3
            obs, r, terminated, truncated, info = step(a)
            total += r
            steps += 1
            if terminated or truncated or (max_steps is not None and steps >= max_steps):
                break
        returns[k] = total
        lengths[k] = steps
        success[k] = int(bool(terminated if info is None else info.get("is_success", terminated)))
    return returns.mean(), returns.std(), success.mean(), lengths.mean()


def run_learning(
    env,
    agent,
    *,
    total_steps,
    n_checkpoints,
    eval_episodes,
    rng,
    progress=True,
    eval_max_episode_steps=None,
) -> xr.Dataset:
    """Learn for ``total_steps`` steps and evaluate the greedy policy at regular checkpoints.

    Checkpoint k (k = 0 .. n_checkpoints) is taken when ``round(k * total_steps /
    n_checkpoints)`` learning steps have been made -- at step 0, then every
    ``total_steps / n_checkpoints`` steps, possibly in the middle of a learning episode, which
    then continues. An evaluation runs ``eval_episodes`` episodes of the greedy policy
    (epsilon 0, random tie-breaking, no learning) on a separate copy of the environment,
    with the environment's own noise on.

    Parameters
    ----------
    env : gymnasium.Env or callable
        The environment, or a zero-argument factory. An environment is ``copy.deepcopy``-ed
        once, before it is reset or stepped, to give the evaluation environment; a factory is
        called twice. The learning environment must not be used elsewhere while this runs.
    agent : QLambda
        Learns in place (pass a fresh one per run); its own ``rng`` drives exploration.
    total_steps : int
        Learning steps (environment steps of the learning env), >= 1.
    n_checkpoints : int
        Evaluations after step 0 (so ``n_checkpoints + 1`` points), in [1, total_steps].
    eval_episodes : int
        Episodes per evaluation, >= 1.
    rng : None, int, SeedSequence or Generator
        Seeds the environments: the learning env is reset with ``seed`` once, then without;
        evaluation k reseeds the evaluation env with its own child seed (and draws its
        tie-breaks from it), so evaluations never consume the learner's random numbers.
    progress : bool, default True
        Show a tqdm bar over the learning steps.
    eval_max_episode_steps : int, optional
        Cut evaluation episodes after this many steps (counted as unsuccessful) -- useful when
        an early greedy policy may never end an episode. By default only the environment's
        own time limit ends them.

    Returns
    -------
    xarray.Dataset
        Dim ``checkpoint`` (coords 0..n_checkpoints, plus ``step``): ``mean_return``,
        ``success_rate`` (fraction of evaluation episodes that terminated, or that reported
        ``info["is_success"]`` if the environment does), ``mean_episode_length``, and
        ``std_return`` (over the evaluation episodes, for error bars: SEM = std / sqrt(n)).
        Dim ``episode`` (the completed learning episodes; the one cut by ``total_steps`` is
        left out): ``episode_return``, ``episode_length``, ``episode_end_step``,
        ``episode_terminated``. Attributes: ``config`` (JSON: the agent's and this protocol's
        parameters), ``eval_env_source`` ("deepcopy" or "factory").

    Raises
    ------
    TypeError
        ``agent`` is not a QLambda, ``env`` is not an environment, the action space is not
        Discrete.
    ValueError
        Bad counts; action or observation spaces that do not match the agent.

    Notes
    -----
    Evaluation never changes the agent (weights, traces, step size, random stream): it only
    calls the agent's action selection with its own numbers. Cost: ``total_steps`` learning
    steps plus ``(n_checkpoints + 1) * eval_episodes`` evaluation episodes; the environment's
    ``step`` usually dominates (the learner's own cost is a few microseconds per step).

    Lean path: an unwrapped environment that offers ``step_into(action, out) -> (reward,
    terminated, truncated)`` (``step`` without the info dict, writing the observation into a
    preallocated float64 array, as ``domains.mediated.MediatedInteractionEnv`` does) is stepped
    through it, in learning and in evaluation; any other environment through ``step``. Both
    give the same transitions. On the lean path ``info["is_success"]`` is not consulted (such an
    environment reports success by terminating). An environment that also offers the no-op
    table (``noop_table()`` / ``noop_commit()``, see ``infocontrol._lean``; the mediated
    environment does) has its no-op steps -- a rest, a pick out of reach -- made inside the
    learner's numba kernel, with the learning update, and its other steps too if the table
    carries the environment's compiled step function (the mediated environment's pushes and
    turns), returning to Python only for a step that needs the environment itself and for
    resets: the same learner calls in the same order and the same environment numbers, so the
    same results bit for bit.

    References
    ----------
    RLPy ``Experiment`` (``checks_per_policy``, ``num_policy_checks``); Fleer & Ritter (2017),
    Sect. 4: 500,000 steps, 25 checkpoints of 100 greedy episodes.

    Examples
    --------
    >>> import gymnasium as gym
    >>> from infocontrol.learning import FixedSparse, QLambda, run_learning
    >>> env = gym.make("CartPole-v1")
    >>> rep = FixedSparse([-2.4, -3, -0.21, -3], [2.4, 3, 0.21, 3], bins=6)
    >>> agent = QLambda(rep, 2, lam=0.9, gamma=0.99, epsilon=0.1, step_size=0.05, rng=0)
    >>> ds = run_learning(env, agent, total_steps=400, n_checkpoints=2, eval_episodes=2,
    ...                   rng=0, progress=False)
    >>> ds["step"].values.tolist()
    [0, 200, 400]
    """
    owner = "run_learning"
    if not isinstance(agent, QLambda):
        raise TypeError(
            f"The 'agent' parameter of run_learning must be a QLambda. "
            f"Got {type(agent).__name__} instead."
        )
    total_steps = check_int(total_steps, "total_steps", low=1, owner=owner)
    n_checkpoints = check_int(n_checkpoints, "n_checkpoints", low=1, high=total_steps,
                              owner=owner)  # fmt: skip
    eval_episodes = check_int(eval_episodes, "eval_episodes", low=1, owner=owner)
    if eval_max_episode_steps is not None:
        eval_max_episode_steps = check_int(
            eval_max_episode_steps, "eval_max_episode_steps", low=1, owner=owner
        )
    seed_seq = as_seed_sequence(rng, "run_learning")
    learn_seq, eval_seq = seed_seq.spawn(2)
    eval_seqs = eval_seq.spawn(n_checkpoints + 1)

    learn_env, eval_env, source = _make_envs(env)
    _check_spaces(learn_env, agent)
    _check_spaces(eval_env, agent)

    check_steps = [round(k * total_steps / n_checkpoints) for k in range(n_checkpoints + 1)]
    mean_return = np.zeros(n_checkpoints + 1)
    std_return = np.zeros(n_checkpoints + 1)
    success_rate = np.zeros(n_checkpoints + 1)
    mean_length = np.zeros(n_checkpoints + 1)
    ep_return, ep_length, ep_end, ep_term = [], [], [], []

    def evaluate(k):
        mean_return[k], std_return[k], success_rate[k], mean_length[k] = _evaluate(
            agent, eval_env, eval_episodes, eval_seqs[k], eval_max_episode_steps
        )

    as_obs = np.ascontiguousarray
    f64 = np.float64
    stepper = _Stepper(learn_env, agent.representation.n_dims)
    env_step, step_into, buf = stepper.step, stepper.step_into, stepper.obs
    agent_step = agent._step
    # Stretches of at most 1000 steps between the evaluations and progress updates, so that
    # the inner loop checks neither.
    checks = {s: k for k, s in enumerate(check_steps)}
    bounds = sorted(set(check_steps) | set(range(0, total_steps, 1000)))
    episodes = (ep_return, ep_length, ep_end, ep_term)
    with tqdm(total=total_steps, disable=not progress, desc="learning", unit="step",
              mininterval=0.5) as bar:  # fmt: skip
        obs, _ = learn_env.reset(seed=int(learn_seq.generate_state(1)[0]))
        action = agent._begin(as_obs(obs, dtype=f64))
        total, length = 0.0, 0
        evaluate(0)
        for start, stop in zip(bounds, bounds[1:], strict=False):
            if stepper.noops is not None:
                action, total, length = _learn_stretch(
                    learn_env, agent, stepper, action, total, length, start, stop, episodes
                )
                bar.update(stop - bar.n)
                if stop in checks:
                    evaluate(checks[stop])
                continue
            for step in range(start + 1, stop + 1):
                if step_into is not None:  # the lean path, inlined: it runs every step
                    reward, terminated, truncated = step_into(action, buf)
                    obs = buf
                else:
                    obs, reward, terminated, truncated, _ = env_step(action)
                action = agent_step(obs, reward, terminated, truncated)
                total += reward
                length += 1
                if terminated or truncated:
                    ep_return.append(total)
                    ep_length.append(length)
                    ep_end.append(step)
                    ep_term.append(int(bool(terminated)))
                    total, length = 0.0, 0
                    obs, _ = learn_env.reset()
                    action = agent._begin(as_obs(obs, dtype=f64))
            bar.update(stop - bar.n)
            if stop in checks:
                evaluate(checks[stop])

    config = {
        "agent": agent.get_config(),
        "total_steps": total_steps,
        "n_checkpoints": n_checkpoints,
        "eval_episodes": eval_episodes,
        "eval_max_episode_steps": eval_max_episode_steps,
        "eval_env_source": source,
        "seed_entropy": str(seed_seq.entropy),
        "seed_spawn_key": list(seed_seq.spawn_key),
        "env": str(getattr(getattr(learn_env, "spec", None), "id", type(learn_env).__name__)),
    }
    return _as_dataset(
        check_steps, mean_return, std_return, success_rate, mean_length,
        ep_return, ep_length, ep_end, ep_term, config, source,
    )  # fmt: skip


def _learn_stretch(env, agent, stepper, action, total, length, start, stop, episodes):
    """Learning steps ``start + 1 .. stop`` with the table steps inside the kernel.

    The same calls of the learner kernel, in the same order, as the plain loop of
    :func:`run_learning`: each call of ``_kl.learn`` learns the pending transition (the last
    step the environment made itself), then makes the steps that follow from the
    environment's table (no-ops, and the environment's compiled step where it has one) and
    learns from them, until the environment must step in Python, an episode ends, or ``stop``
    is reached. Returns the next action and the running episode's return and length.
    """
    table, commit = stepper.noops
    step_into, buf = stepper.step_into, stepper.obs
    fbuf, ibuf, learn = agent._fbuf, agent._ibuf, _kl.learn
    upos = memoryview(agent._upos)  # item reads from Python ~3x cheaper than numpy's
    ep_return, ep_length, ep_end, ep_term = episodes
    step, code, reward = start, -1, 0.0
    _f_return, _i_flags = _lean.F_RETURN, _lean.I_FLAGS
    while True:
        if upos[0] > _N_UNIFORMS - _UNIFORMS_PER_STEP:  # as QLambda._step does
            agent._refill()
        ftab, itab = table()
        ftab[_f_return] = total
        action = learn(fbuf, ibuf, buf, reward, code, action, ftab, itab, stop - step)
        n = commit()
        if n:
            step += n
            length += n
            total = float(ftab[_f_return])
            code = int(itab[_i_flags])  # the flags of the last step, made in the kernel
        if action < _kq.ENDED:
            agent._raise(action, buf)
        if action == _kq.ENDED:
            ep_return.append(total)
            ep_length.append(length)
            ep_end.append(step)
            ep_term.append(code & 1)
            total, length = 0.0, 0
            obs, _ = env.reset()
            action = agent._begin(np.ascontiguousarray(obs, dtype=np.float64))
            code = -1
            if step == stop:
                return action, total, length
            continue  # the kernel makes the new episode's first steps where it can
        code = -1
        if step == stop:
            return action, total, length
        reward, terminated, truncated = step_into(action, buf)
        reward = float(reward)
        step += 1
        total += reward
        length += 1
        code = (1 if terminated else 0) | (2 if truncated else 0)


def _as_dataset(check_steps, mean_return, std_return, success_rate, mean_length,
                ep_return, ep_length, ep_end, ep_term, config, source):  # fmt: skip
    n_check = len(check_steps)
    n_ep = len(ep_return)

    def var(dim, data, units, long_name, dtype):
        return (dim, np.asarray(data, dtype=dtype), {"units": units, "long_name": long_name})

    return xr.Dataset(
        {
            "mean_return": var("checkpoint", mean_return, "reward",
                               "mean undiscounted return of the greedy policy", float),
            "std_return": var("checkpoint", std_return, "reward",
                              "standard deviation of the evaluation returns", float),
            "success_rate": var("checkpoint", success_rate, "1",
                                "fraction of evaluation episodes that succeeded", float),
            "mean_episode_length": var("checkpoint", mean_length, "steps",
                                       "mean length of the evaluation episodes", float),
            "episode_return": var("episode", ep_return, "reward",
                                  "undiscounted return of the learning episode", float),
            "episode_length": var("episode", ep_length, "steps",
                                  "length of the learning episode", np.int64),
            "episode_end_step": var("episode", ep_end, "steps",
                                    "learning steps made when the episode ended", np.int64),
            "episode_terminated": var("episode", ep_term, "1",
                                      "1 if the episode terminated, 0 if truncated", np.int64),
        },
        coords={
            "checkpoint": ("checkpoint", np.arange(n_check, dtype=np.int64)),
            "step": ("checkpoint", np.asarray(check_steps, dtype=np.int64),
                     {"units": "steps", "long_name": "learning steps before the evaluation"}),
            "episode": ("episode", np.arange(n_ep, dtype=np.int64)),
        },
        attrs={
            "config": json.dumps(config),
            "eval_env_source": source,
            "title": "Q(lambda) learning curve",
        },
    )  # fmt: skip
