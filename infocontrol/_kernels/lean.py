"""The learner and an environment's no-op steps in one numba loop (see ``infocontrol._lean``).

``learn`` and ``greedy`` make the very calls of the learner kernel (``qlambda.agent``) that the
Python loops of ``infocontrol.learning.protocol`` make, in the same order, with the same
arguments; what they save is the Python between them. An environment step is made here only
when the environment's no-op table says it is a no-op; anything else (physics, an episode end
the environment decides, a refill of either random buffer) returns to Python, which then makes
that step exactly as before.
"""

from __future__ import annotations

from numba import njit

from infocontrol import _lean as L
from infocontrol._kernels import JIT, JIT_STEP
from infocontrol._kernels import qlambda as Q


@njit(**JIT)
def _noop_step(action, ftab, itab):
    """Make the environment's step for ``action`` if it is a no-op: 1 if made, else 0 (then
    nothing was drawn). ``itab[L.I_STEPS]`` counts it; truncation is the caller's test."""
    p = ftab[L.F_NOISE]
    cursor = itab[L.I_CURSOR]
    n_uniforms = itab[L.I_N_UNIFORMS]
    executed = action
    noise = 0
    used = 0
    if p > 0.0:
        if cursor >= n_uniforms:
            return 0
        used = 1
        if ftab[L.F_OBS + itab[L.I_N_OBS] + cursor] < p:
            if cursor + 1 >= n_uniforms:
                return 0
            n_actions = itab[L.I_N_ACTIONS]
            executed = int(ftab[L.F_OBS + itab[L.I_N_OBS] + cursor + 1] * n_actions)
            if executed > n_actions - 1:
                executed = n_actions - 1
            noise = 1
            used = 2
    if (itab[L.I_NOOP_MASK] >> executed) & 1 == 0:
        return 0
    itab[L.I_CURSOR] = cursor + used
    itab[L.I_STEPS] += 1
    itab[L.I_N_DONE] += 1
    itab[L.I_EXECUTED] = executed
    itab[L.I_NOISE] = noise
    return 1


@njit(**JIT_STEP)
def learn(fbuf, ibuf, obs, reward, code, action, ftab, itab, limit):
    """Learn from a pending transition, then make up to ``limit`` no-op steps with learning.

    ``code`` >= 0: the transition to ``obs`` with ``reward`` (bit 0 terminated, bit 1
    truncated) is learnt first, as ``QLambda._step`` does; -1: none is pending and ``action``
    is the learner's current action. Returns the learner's next action (to be made by the
    environment), ``qlambda.ENDED`` when an episode ended, or an error code of the learner.
    ``itab[I_N_DONE]`` counts the no-op steps made.
    """
    a = action
    if code >= 0:
        a = Q.agent(fbuf, ibuf, obs, reward, Q.OP_STEP, code)
    n_obs = itab[L.I_N_OBS]
    noop_obs = ftab[L.F_OBS : L.F_OBS + n_obs]
    max_steps = itab[L.I_MAX_STEPS]
    done = 0
    while a >= 0 and done < limit:
        # QLambda._step refills the learner's numbers in Python first: leave that step to it.
        if ibuf[Q.H_UPOS] > ibuf[Q.H_N_UNIFORMS] - 3:
            break
        if _noop_step(a, ftab, itab) == 0:
            break
        done += 1
        a = Q.agent(fbuf, ibuf, noop_obs, 0.0, Q.OP_STEP, 2 if itab[L.I_STEPS] >= max_steps else 0)
    return a


@njit(**JIT_STEP)
def greedy(fbuf, ibuf, obs, ties, pos, ftab, itab):
    """Greedy actions of an evaluation episode and its no-op steps, from the tie-break block
    ``ties`` (three numbers per step, ``pos[0]`` the next).

    ``pos = [next tie-break, episode steps made, step limit (0: none)]``. Chooses the action for
    ``obs`` as ``QLambda._act(obs, ties[t : t + 3], True)``, then while the environment's step
    for it is a no-op makes it and chooses again. Returns the action for the environment to
    make, -1 when the episode ended on a no-op (truncated, or the step limit), -2 when the
    block is used up (Python draws the next one and calls again), or a learner error code.
    """
    n_obs = itab[L.I_N_OBS]
    noop_obs = ftab[L.F_OBS : L.F_OBS + n_obs]
    max_steps = itab[L.I_MAX_STEPS]
    act_u = fbuf[ibuf[Q.H_ACT_UNIFORMS] : ibuf[Q.H_ACT_UNIFORMS] + 3]
    n_actions = ibuf[Q.H_N_ACTIONS]
    q = fbuf[ibuf[Q.H_Q] : ibuf[Q.H_Q] + n_actions]
    upos = ibuf[Q.H_ACT_POS : Q.H_ACT_POS + 1]
    x = obs
    x_noop = False  # x is the no-op observation
    on_noop = False  # ... and q holds q(x) already
    while True:
        t = pos[0]
        if t + 3 > ties.shape[0]:
            return -2
        act_u[0] = ties[t]
        act_u[1] = ties[t + 1]
        act_u[2] = ties[t + 2]
        pos[0] = t + 3
        if on_noop:
            # A repeated no-op leaves the observation as it was: the learner's own greedy
            # choice on the q it has (what OP_ACT would recompute), with this step's numbers.
            ibuf[Q.H_ACT_POS] = 0
            a = Q._greedy(q, n_actions, act_u, upos)
        else:
            a = Q.agent(fbuf, ibuf, x, 0.0, Q.OP_ACT, 1)
            if a < 0:
                return a
        if _noop_step(a, ftab, itab) == 0:
            return a
        pos[1] += 1
        on_noop = x_noop
        x = noop_obs
        x_noop = True
        if itab[L.I_STEPS] >= max_steps or (pos[2] > 0 and pos[1] >= pos[2]):
            return -1
