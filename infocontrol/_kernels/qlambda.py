"""Linear Q(lambda) with sparse eligibility traces: one numba call per environment step.

All state lives in two preallocated buffers owned by ``infocontrol.learning.QLambda`` -- one
float64 (``fbuf``), one int64 (``ibuf``) -- because each array argument of a Python -> numba call
costs ~0.1-0.2 us to unbox, which with ~25 separate arrays was half the step. The header of
``ibuf`` (``H_*`` slots) holds the offsets of the regions:

- ``theta``, ``trace``: ``[n_features * n_actions]``, feature-major (entry ``i * n_actions + a``
  is ``w[a, i]``), so Q(s, .) for all actions is one pass over the active features whose inner
  loop over actions vectorises without reordering any sum.
- ``tlist``/``tmark``: the positions of ``trace`` that are non-zero since the traces were last
  cleared (a list plus a membership mark), so decay, update and clearing cost O(touched
  entries); past a third of the table a contiguous sweep takes over (same arithmetic).
- ``cur_idx``/``cur_val``: the active features of the current state s; ``nxt_*`` a scratch
  buffer for s' (also used by ``act``/``q`` so those never disturb an episode).
- ``istate``/``fstate``: integer and float scalars (``I_*``, ``F_*`` below).
- ``uniforms`` and the cursor ``ibuf[H_UPOS]``: pre-drawn U[0, 1) numbers (the Python side
  refills them from the learner's Generator); act/q get three numbers of their own. The
  kernels own no randomness.
- the representation's packed parameters (``infocontrol._kernels.features``) and the feature
  map's cache (an RBF reuses its Gaussians when only a categorical column changed).

``agent`` computes the features of ``obs`` and runs one operation (``OP_*``). It returns the
chosen action (>= 0), ``-1`` when the transition ended the episode, or a negative error code
that the Python wrapper turns into an exception. Hyper-parameters are validated in Python
before any of this runs; the kernel itself checks only what the environment hands it at run
time (observation length, finite observation and reward).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from infocontrol._kernels import JIT
from infocontrol._kernels.features import packed_features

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
F_BOYAN_EPISODES = 7  # the episode count the cached boyan numerator is for (-1: none yet)
F_BOYAN = 8  # a0 (N0 + 1) / (N0 + (episodes + 1) ** 1.1): a pow per episode, not per step
F_SIZE = 9

# ibuf header: offsets of the regions of fbuf (F) and ibuf (I), sizes, and the two cursors
H_KIND = 0
H_SIZE = 1  # n_features * n_actions
H_N_ACTIVE = 2
H_N_ACTIONS = 3
H_THETA = 4  # F
H_TRACE = 5  # F
H_CUR_VAL = 6  # F
H_NXT_VAL = 7  # F
H_Q = 8  # F
H_FSTATE = 9  # F
H_UNIFORMS = 10  # F
H_N_UNIFORMS = 11
H_ACT_UNIFORMS = 12  # F, 3 numbers
H_FREP = 13  # F, representation parameters ...
H_FREP_END = 14
H_TLIST = 15  # I
H_TMARK = 16  # I
H_CUR_IDX = 17  # I
H_NXT_IDX = 18  # I
H_ISTATE = 19  # I
H_IREP = 20  # I
H_IREP_END = 21
H_UPOS = 22  # cursor into the learner's uniforms
H_ACT_POS = 23
H_FCACHE = 24  # F, the feature map's cache (see features.rbf_features) ...
H_FCACHE_END = 25
H_SIZE_HEADER = 26

OP_RESET = 0
OP_STEP = 1
OP_ACT = 2  # epsilon-greedy with the fstate epsilon, or greedy if code == 1; no state change
OP_Q = 3  # only fill q

ENDED = -1
ERR_SIZE = -2
ERR_NONFINITE = -3
ERR_NOT_STARTED = -4
ERR_DIVERGED = -5
ERR_REWARD = -6


@njit(**JIT)
def _next_uniform(uniforms, upos):
    # The wrapper refills the buffer before every call; wrapping keeps a misuse memory-safe.
    if upos[0] >= uniforms.shape[0]:
        upos[0] = 0
    u = uniforms[upos[0]]
    upos[0] += 1
    return u


@njit(**JIT)
def _q_all(theta, idx, val, n, n_actions, q):
    # Each q[b] is summed over j in order: the same rounding as a per-action dot product.
    for b in range(n_actions):
        q[b] = 0.0
    # Four features per pass over the actions: each q[b] stays in a register for four terms
    # (added in the same order), a quarter of the loads and stores of q.
    j = 0
    while j + 4 <= n:
        b0, b1 = idx[j] * n_actions, idx[j + 1] * n_actions
        b2, b3 = idx[j + 2] * n_actions, idx[j + 3] * n_actions
        r0, r1 = theta[b0 : b0 + n_actions], theta[b1 : b1 + n_actions]
        r2, r3 = theta[b2 : b2 + n_actions], theta[b3 : b3 + n_actions]
        v0, v1, v2, v3 = val[j], val[j + 1], val[j + 2], val[j + 3]
        for b in range(n_actions):
            s = q[b]
            s += r0[b] * v0
            s += r1[b] * v1
            s += r2[b] * v2
            s += r3[b] * v3
            q[b] = s
        j += 4
    for j in range(j, n):  # noqa: B020 (range is built once: the tail after the blocks)
        base = idx[j] * n_actions
        # Indexing a slice with the range variable lets numba drop the negative-index
        # wraparound check, and LLVM vectorise the loop over actions (2x faster measured).
        row = theta[base : base + n_actions]
        v = val[j]
        for b in range(n_actions):
            q[b] += row[b] * v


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
def _dense(n_list, size):
    # Past a third of the table a contiguous sweep (vectorised) beats the indirect list.
    return 3 * n_list > size


@njit(**JIT)
def _clear_traces(trace, tlist, tmark, istate):
    n_list = istate[I_N_LIST]
    if _dense(n_list, trace.shape[0]):
        trace[:] = 0.0
        tmark[:] = 0
    else:
        for k in range(n_list):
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
    gamma = fstate[F_GAMMA]
    terminated = (code & 1) != 0
    ended = code != 0
    a = istate[I_ACTION]
    n_cur = istate[I_N_CUR]

    q_sa = 0.0
    l1 = 0.0
    for j in range(n_cur):
        q_sa += theta[cur_idx[j] * n_actions + a] * cur_val[j]
        l1 += abs(cur_val[j])

    next_action = 0
    greedy = 0
    if terminated:
        target = reward
    else:
        _q_all(theta, nxt_idx, nxt_val, n_nxt, n_actions, q)
        if ended:
            # Truncation bootstraps; the greedy action matters only to dabney's bound.
            greedy = _greedy(q, n_actions, uniforms, upos)
            next_action = greedy
        else:
            next_action, greedy = _epsilon_greedy(q, n_actions, fstate[F_EPSILON], uniforms, upos)
        target = reward + gamma * q[greedy]
    if not np.isfinite(reward):
        return ERR_REWARD
    delta = target - q_sa
    if not np.isfinite(delta):
        return ERR_DIVERGED

    # Traces: decay every touched entry, then mark phi(s, a).
    decay = gamma * fstate[F_LAMBDA]
    n_list = istate[I_N_LIST]
    size = trace.shape[0]
    if _dense(n_list, size):
        for p in range(size):
            trace[p] *= decay
    else:
        for k in range(n_list):
            trace[tlist[k]] *= decay
    mode = istate[I_TRACES]
    for j in range(n_cur):
        p = cur_idx[j] * n_actions + a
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
        if fstate[F_BOYAN_EPISODES] != istate[I_EPISODES]:
            n0 = fstate[F_N0]
            fstate[F_BOYAN] = fstate[F_A0] * (n0 + 1.0) / (n0 + (istate[I_EPISODES] + 1.0) ** 1.1)
            fstate[F_BOYAN_EPISODES] = istate[I_EPISODES]
        alpha = fstate[F_BOYAN]
        alpha = alpha / l1 if l1 > 0.0 else 0.0
    else:
        alpha = fstate[F_ALPHA]
        if not terminated:
            # Dabney & Barto (2012): alpha <= 1 / |e . (gamma phi(s', a*) - phi(s, a))|.
            d = 0.0
            for j in range(n_nxt):
                d += gamma * trace[nxt_idx[j] * n_actions + greedy] * nxt_val[j]
            for j in range(n_cur):
                d -= trace[cur_idx[j] * n_actions + a] * cur_val[j]
            d = abs(d)
            if d > 0.0 and 1.0 / d < alpha:
                alpha = 1.0 / d
    fstate[F_ALPHA] = alpha
    fstate[F_LAST_TD] = delta

    if l1 > 0.0:  # as RLPy: an all-zero phi(s) carries no information to learn from
        scale = alpha * delta
        if _dense(n_list, size):
            for p in range(size):
                theta[p] += scale * trace[p]
        else:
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
    if op == OP_STEP:
        if istate[I_IN_EPISODE] == 0:
            return ERR_NOT_STARTED
        return _td_step(
            n_nxt, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
            istate, fstate, uniforms, upos, reward, code,
        )  # fmt: skip
    _q_all(theta, nxt_idx, nxt_val, n_nxt, n_actions, q)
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
def agent(fbuf, ibuf, obs, reward, op, code):
    """One operation of the learner; all state in ``fbuf`` (float64) and ``ibuf`` (int64).

    Packing keeps the Python -> numba call at 6 arguments (each unboxed array costs ~0.1 us).
    The ``H_*`` slots at the start of ``ibuf`` give the offsets of the regions.
    """
    size = ibuf[H_SIZE]
    n_active = ibuf[H_N_ACTIVE]
    n_actions = ibuf[H_N_ACTIONS]
    theta = fbuf[ibuf[H_THETA] : ibuf[H_THETA] + size]
    trace = fbuf[ibuf[H_TRACE] : ibuf[H_TRACE] + size]
    cur_val = fbuf[ibuf[H_CUR_VAL] : ibuf[H_CUR_VAL] + n_active]
    nxt_val = fbuf[ibuf[H_NXT_VAL] : ibuf[H_NXT_VAL] + n_active]
    q = fbuf[ibuf[H_Q] : ibuf[H_Q] + n_actions]
    fstate = fbuf[ibuf[H_FSTATE] : ibuf[H_FSTATE] + F_SIZE]
    fp = fbuf[ibuf[H_FREP] : ibuf[H_FREP_END]]
    tlist = ibuf[ibuf[H_TLIST] : ibuf[H_TLIST] + size]
    tmark = ibuf[ibuf[H_TMARK] : ibuf[H_TMARK] + size]
    cur_idx = ibuf[ibuf[H_CUR_IDX] : ibuf[H_CUR_IDX] + n_active]
    nxt_idx = ibuf[ibuf[H_NXT_IDX] : ibuf[H_NXT_IDX] + n_active]
    istate = ibuf[ibuf[H_ISTATE] : ibuf[H_ISTATE] + I_SIZE]
    ip = ibuf[ibuf[H_IREP] : ibuf[H_IREP_END]]
    if op == OP_STEP or op == OP_RESET:
        uniforms = fbuf[ibuf[H_UNIFORMS] : ibuf[H_UNIFORMS] + ibuf[H_N_UNIFORMS]]
        upos = ibuf[H_UPOS : H_UPOS + 1]
    else:  # act / q draw from their own three numbers, never from the learner's stream
        uniforms = fbuf[ibuf[H_ACT_UNIFORMS] : ibuf[H_ACT_UNIFORMS] + 3]
        ibuf[H_ACT_POS] = 0
        upos = ibuf[H_ACT_POS : H_ACT_POS + 1]
    err = _check_obs(obs, istate)
    if err != 0:
        return err
    cache = fbuf[ibuf[H_FCACHE] : ibuf[H_FCACHE_END]]
    n = packed_features(ibuf[H_KIND], obs, fp, ip, nxt_idx, nxt_val, cache)
    return _agent_op(
        op, n, theta, trace, tlist, tmark, cur_idx, cur_val, nxt_idx, nxt_val, q,
        istate, fstate, uniforms, upos, reward, code,
    )  # fmt: skip
