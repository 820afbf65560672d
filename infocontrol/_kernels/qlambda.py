"""Linear Q(lambda) with sparse eligibility traces: one numba call per environment step.

State lives in preallocated arrays owned by ``infocontrol.learning.QLambda``:

- ``theta``, ``trace``: float64 ``[n_actions * n_features]``, action-major (block a holds
  ``w[a, :]``).
- ``tlist``/``tmark``: the positions of ``trace`` that are non-zero since the traces were last
  cleared (a list plus a membership mark), so decay, update and reset cost O(touched entries),
  never O(n_actions * n_features) unless every entry was touched.
- ``cur_idx``/``cur_val``: the active features of the current state s; ``nxt_*`` a scratch
  buffer for s' (also used by ``act``/``q`` so those never disturb an episode).
- ``istate``/``fstate``: integer and float scalars, layout below.
- ``uniforms``/``upos``: pre-drawn U[0, 1) numbers and a cursor; the kernels own no randomness.

The wrappers ``rbf_agent``, ``sparse_agent``, ``tile_agent`` compute the features of ``obs`` and
then run one operation (``OP_*``). They return the chosen action (>= 0), ``-1`` when the
transition ended the episode, or a negative error code that the Python wrapper turns into an
exception. Validation of hyper-parameters happens in Python before any of this runs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from infocontrol._kernels import JIT
from infocontrol._kernels.features import rbf_features, sparse_features, tile_features

# istate layout
I_N_ACTIONS = 0
I_N_FEATURES = 1
I_TRACES = 2  # 0 replacing, 1 accumulating, 2 capped accumulating
I_WATKINS = 3
I_STEP_MODE = 4  # 0 constant, 1 boyan, 2 dabney
I_ACTION = 5
I_N_CUR = 6
I_N_LIST = 7
I_EPISODES = 8  # completed episodes (boyan's schedule counts them)
I_IN_EPISODE = 9
I_N_DIMS = 10
I_STEPS = 11
I_SIZE = 12

# fstate layout
F_GAMMA = 0
F_LAMBDA = 1
F_EPSILON = 2
F_A0 = 3
F_N0 = 4
F_ALPHA = 5  # the step size of the last update (dabney: the running bound)
F_LAST_TD = 6
F_SIZE = 7

OP_RESET = 0
OP_STEP = 1
OP_ACT = 2  # epsilon-greedy with the fstate epsilon, or greedy if code == 1; no state change
OP_Q = 3  # only fill q

ENDED = -1
ERR_SIZE = -2
ERR_NONFINITE = -3
ERR_NOT_STARTED = -4
ERR_DIVERGED = -5


@njit(**JIT)
def _next_uniform(uniforms, upos):
    u = uniforms[upos[0]]
    upos[0] += 1
    return u


@njit(**JIT)
def _q_all(theta, idx, val, n, n_actions, n_features, q):
    for b in range(n_actions):
        base = b * n_features
        s = 0.0
        for j in range(n):
            s += theta[base + idx[j]] * val[j]
        q[b] = s


@njit(**JIT)
def _greedy(q, n_actions, uniforms, upos):
    """Index of a maximal entry, ties broken uniformly at random (one uniform, only on ties)."""
    best = q[0]
    n_ties = 1
    for b in range(1, n_actions):
        if q[b] > best:
            best = q[b]
            n_ties = 1
        elif q[b] == best:
            n_ties += 1
    if n_ties == 1:
        for b in range(n_actions):
            if q[b] == best:
                return b
    k = int(_next_uniform(uniforms, upos) * n_ties)
    if k >= n_ties:
        k = n_ties - 1
    for b in range(n_actions):
        if q[b] == best:
            if k == 0:
                return b
            k -= 1
    return n_actions - 1  # unreachable


@njit(**JIT)
def _epsilon_greedy(q, n_actions, epsilon, uniforms, upos):
    """(behaviour action, greedy action); the greedy one is drawn first, then the coin."""
    greedy = _greedy(q, n_actions, uniforms, upos)
    if epsilon > 0.0 and _next_uniform(uniforms, upos) < epsilon:
        a = int(_next_uniform(uniforms, upos) * n_actions)
        if a >= n_actions:
            a = n_actions - 1
        return a, greedy
    return greedy, greedy


@njit(**JIT)
def _clear_traces(trace, tlist, tmark, istate):
    for k in range(istate[I_N_LIST]):
        p = tlist[k]
        trace[p] = 0.0
        tmark[p] = 0
    istate[I_N_LIST] = 0


@njit(**JIT)
def _copy_next_to_current(cur_idx, cur_val, nxt_idx, nxt_val, n, istate):
    for j in range(n):
        cur_idx[j] = nxt_idx[j]
        cur_val[j] = nxt_val[j]
    istate[I_N_CUR] = n


@njit(**JIT)
def _td_step(
    n_nxt, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
    istate, fstate, uniforms, upos, reward, code,
):  # fmt: skip
    """One transition (s, a, r, s'); ``code``: bit 0 terminated, bit 1 truncated."""
    n_actions = istate[I_N_ACTIONS]
    n_features = istate[I_N_FEATURES]
    gamma = fstate[F_GAMMA]
    terminated = (code & 1) != 0
    ended = code != 0
    a = istate[I_ACTION]
    n_cur = istate[I_N_CUR]
    base_a = a * n_features

    q_sa = 0.0
    l1 = 0.0
    for j in range(n_cur):
        q_sa += theta[base_a + cur_idx[j]] * cur_val[j]
        l1 += abs(cur_val[j])

    next_action = 0
    greedy = 0
    if terminated:
        target = reward
    else:
        _q_all(theta, nxt_idx, nxt_val, n_nxt, n_actions, n_features, q)
        if ended:
            # Truncation bootstraps; the greedy action matters only to dabney's bound.
            greedy = _greedy(q, n_actions, uniforms, upos)
            next_action = greedy
        else:
            next_action, greedy = _epsilon_greedy(q, n_actions, fstate[F_EPSILON], uniforms, upos)
        target = reward + gamma * q[greedy]
    delta = target - q_sa
    if not np.isfinite(delta):
        return ERR_DIVERGED

    # Traces: decay every touched entry, then mark phi(s, a).
    decay = gamma * fstate[F_LAMBDA]
    n_list = istate[I_N_LIST]
    for k in range(n_list):
        trace[tlist[k]] *= decay
    mode = istate[I_TRACES]
    for j in range(n_cur):
        p = base_a + cur_idx[j]
        v = cur_val[j]
        if tmark[p] == 0:
            tmark[p] = 1
            tlist[n_list] = p
            n_list += 1
        if mode == 0:
            if v > trace[p]:
                trace[p] = v
        elif mode == 1:
            trace[p] += v
        else:
            e = trace[p] + v
            trace[p] = 1.0 if e > 1.0 else e
    istate[I_N_LIST] = n_list

    step_mode = istate[I_STEP_MODE]
    if step_mode == 0:
        alpha = fstate[F_A0]
    elif step_mode == 1:
        n0 = fstate[F_N0]
        alpha = fstate[F_A0] * (n0 + 1.0) / (n0 + (istate[I_EPISODES] + 1.0) ** 1.1)
        alpha = alpha / l1 if l1 > 0.0 else 0.0
    else:
        alpha = fstate[F_ALPHA]
        if not terminated:
            # Dabney & Barto (2012): alpha <= 1 / |e . (gamma phi(s', a*) - phi(s, a))|.
            d = 0.0
            base_g = greedy * n_features
            for j in range(n_nxt):
                d += gamma * trace[base_g + nxt_idx[j]] * nxt_val[j]
            for j in range(n_cur):
                d -= trace[base_a + cur_idx[j]] * cur_val[j]
            d = abs(d)
            if d > 0.0 and 1.0 / d < alpha:
                alpha = 1.0 / d
    fstate[F_ALPHA] = alpha
    fstate[F_LAST_TD] = delta

    if l1 > 0.0:  # as RLPy: an all-zero phi(s) carries no information to learn from
        scale = alpha * delta
        for k in range(n_list):
            p = tlist[k]
            theta[p] += scale * trace[p]
    istate[I_STEPS] += 1

    if ended:
        _clear_traces(trace, tlist, tmark, istate)
        istate[I_EPISODES] += 1
        istate[I_IN_EPISODE] = 0
        return ENDED
    if istate[I_WATKINS] != 0 and q[next_action] < q[greedy]:
        _clear_traces(trace, tlist, tmark, istate)
    _copy_next_to_current(cur_idx, cur_val, nxt_idx, nxt_val, n_nxt, istate)
    istate[I_ACTION] = next_action
    return next_action


@njit(**JIT)
def _agent_op(
    op, n_nxt, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
    istate, fstate, uniforms, upos, reward, code,
):  # fmt: skip
    n_actions = istate[I_N_ACTIONS]
    n_features = istate[I_N_FEATURES]
    if op == OP_STEP:
        if istate[I_IN_EPISODE] == 0:
            return ERR_NOT_STARTED
        return _td_step(
            n_nxt, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
            istate, fstate, uniforms, upos, reward, code,
        )  # fmt: skip
    _q_all(theta, nxt_idx, nxt_val, n_nxt, n_actions, n_features, q)
    if op == OP_Q:
        return 0
    if op == OP_ACT:
        epsilon = 0.0 if code == 1 else fstate[F_EPSILON]
        a, _ = _epsilon_greedy(q, n_actions, epsilon, uniforms, upos)
        return a
    # OP_RESET: a new episode starts in s.
    _clear_traces(trace, tlist, tmark, istate)
    a, _ = _epsilon_greedy(q, n_actions, fstate[F_EPSILON], uniforms, upos)
    _copy_next_to_current(cur_idx, cur_val, nxt_idx, nxt_val, n_nxt, istate)
    istate[I_ACTION] = a
    istate[I_IN_EPISODE] = 1
    return a


@njit(**JIT)
def _check_obs(obs, istate):
    if obs.shape[0] != istate[I_N_DIMS]:
        return ERR_SIZE
    for j in range(obs.shape[0]):
        if not np.isfinite(obs[j]):
            return ERR_NONFINITE
    return 0


@njit(**JIT)
def rbf_agent(
    low, high, cont_cols, centers, inv_widths, cat_cols, cat_n, cat_offset, flags,
    op, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
    istate, fstate, uniforms, upos, obs, reward, code,
):  # fmt: skip
    err = _check_obs(obs, istate)
    if err != 0:
        return err
    n = rbf_features(
        obs, low, high, cont_cols, centers, inv_widths, cat_cols, cat_n, cat_offset, flags,
        nxt_idx, nxt_val,
    )  # fmt: skip
    return _agent_op(
        op, n, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
        istate, fstate, uniforms, upos, reward, code,
    )  # fmt: skip


@njit(**JIT)
def sparse_agent(
    low, high, bins, offset, categorical,
    op, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
    istate, fstate, uniforms, upos, obs, reward, code,
):  # fmt: skip
    err = _check_obs(obs, istate)
    if err != 0:
        return err
    n = sparse_features(obs, low, high, bins, offset, categorical, nxt_idx, nxt_val)
    return _agent_op(
        op, n, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
        istate, fstate, uniforms, upos, reward, code,
    )  # fmt: skip


@njit(**JIT)
def tile_agent(
    low, high, tiles, offsets, strides, params,
    op, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
    istate, fstate, uniforms, upos, obs, reward, code,
):  # fmt: skip
    err = _check_obs(obs, istate)
    if err != 0:
        return err
    n = tile_features(obs, low, high, tiles, offsets, strides, params, nxt_idx, nxt_val)
    return _agent_op(
        op, n, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
        istate, fstate, uniforms, upos, reward, code,
    )  # fmt: skip
