"""The learner and an environment's table steps in one numba loop (see ``infocontrol._lean``).

``learn`` and ``greedy`` make the very calls of the learner kernel (``qlambda.agent``) that the
Python loops of ``infocontrol.learning.protocol`` make, in the same order, with the same
arguments; what they save is the Python between them. An environment step is made here when
the environment's table says it is a no-op, or by the environment's own compiled step where it
offers one; anything else (a step only its Python can make, an episode's reset, a refill of
either random buffer) returns to Python, which then makes that step exactly as before.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from infocontrol import _lean as L
from infocontrol._kernels import JIT, JIT_STEP
from infocontrol._kernels import qlambda as Q

_I64 = ir.IntType(64)
_F64P = ir.DoubleType().as_pointer()


@intrinsic
def _call_step(typingctx, address, action, ftab, itab, obs):
    """The environment's ``int64 step(int64, double *, int64 *, double *)`` at ``address``."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(_I64, [_I64, _F64P, _I64.as_pointer(), _F64P])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        data = [context.make_array(t)(context, builder, v).data
                for t, v in zip(signature.args[2:], args[2:], strict=True)]  # fmt: skip
        return builder.call(fn, [args[1], *data])

    return types.int64(types.int64, types.int64, ftab, itab, obs), codegen


@njit(**JIT)
def _noop_step(action, ftab, itab, obs):
    """Make the environment's step for ``action`` from the table: 1 if it was a no-op, 2 if the
    environment's compiled step made it (its observation in ``obs``), 0 if neither (then nothing
    was drawn). ``itab[L.I_STEPS]`` counts it, ``itab[L.I_FLAGS]`` holds its flags."""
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
    if (itab[L.I_NOOP_MASK] >> executed) & 1:
        kind = 1
        flags = 2 if itab[L.I_STEPS] + 1 >= itab[L.I_MAX_STEPS] else 0
    elif itab[L.I_STEP_FN] != 0:
        flags = _call_step(itab[L.I_STEP_FN], executed, ftab, itab, obs)
        if flags < 0:
            return 0
        kind = 2
        ftab[L.F_RETURN] += ftab[L.F_REWARD]
    else:
        return 0
    itab[L.I_CURSOR] = cursor + used
    itab[L.I_STEPS] += 1
    itab[L.I_N_DONE] += 1
    itab[L.I_EXECUTED] = executed
    itab[L.I_NOISE] = noise
    itab[L.I_KIND] = kind
    itab[L.I_FLAGS] = flags
    return kind


@njit(**JIT_STEP)
def learn(fbuf, ibuf, obs, reward, code, action, ftab, itab, limit):
    """Learn from a pending transition, then make up to ``limit`` table steps with learning.

    ``code`` >= 0: the transition to ``obs`` with ``reward`` (bit 0 terminated, bit 1
    truncated) is learnt first, as ``QLambda._step`` does; -1: none is pending and ``action``
    is the learner's current action. Returns the learner's next action (to be made by the
    environment), ``qlambda.ENDED`` when an episode ended, or an error code of the learner.
    ``itab[I_N_DONE]`` counts the steps made; a compiled step's observation is left in ``obs``.
    """
    a = action
    if code >= 0:
        a = Q.agent(fbuf, ibuf, obs, reward, Q.OP_STEP, code)
    n_obs = itab[L.I_N_OBS]
    noop_obs = ftab[L.F_OBS : L.F_OBS + n_obs]
    done = 0
    while a >= 0 and done < limit:
        # QLambda._step refills the learner's numbers in Python first: leave that step to it.
        if ibuf[Q.H_UPOS] > ibuf[Q.H_N_UNIFORMS] - 3:
            break
        kind = _noop_step(a, ftab, itab, obs)
        if kind == 0:
            break
        done += 1
        if kind == 1:
            a = Q.agent(fbuf, ibuf, noop_obs, 0.0, Q.OP_STEP, itab[L.I_FLAGS])
        else:
            a = Q.agent(fbuf, ibuf, obs, ftab[L.F_REWARD], Q.OP_STEP, itab[L.I_FLAGS])
    return a


@njit(**JIT_STEP)
def greedy(fbuf, ibuf, obs, ties, pos, ftab, itab):
    """Greedy actions of an evaluation episode and its table steps, from the tie-break block
    ``ties`` (three numbers per step, ``pos[0]`` the next).

    ``pos = [next tie-break, episode steps made, step limit (0: none)]``. Chooses the action for
    ``obs`` as ``QLambda._act(obs, ties[t : t + 3], True)``, then while the table can make the
    environment's step for it (a no-op, or the compiled step, which writes its observation into
    ``obs``) makes it and chooses again. Returns the action for the environment to make, -1 when
    the episode ended on a table step (its flags in ``itab[I_FLAGS]``, or the step limit), -2
    when the block is used up (Python draws the next one and calls again), or a learner error
    code.
    """
    n_obs = itab[L.I_N_OBS]
    noop_obs = ftab[L.F_OBS : L.F_OBS + n_obs]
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
        kind = _noop_step(a, ftab, itab, obs)
        if kind == 0:
            return a
        pos[1] += 1
        if kind == 1:
            on_noop = x_noop
            x = noop_obs
            x_noop = True
        else:
            on_noop = x_noop = False
            x = obs
        if itab[L.I_FLAGS] != 0 or (pos[2] > 0 and pos[1] >= pos[2]):
            return -1


@njit(**JIT_STEP)
def walk(actions, offset, t, stop, ftab, itab, observations, next_observations, rewards, flags):
    """Transitions ``t, t + 1, ...`` of ``infocontrol.random_walk`` made from the table.

    Row ``t`` of ``observations`` holds the current observation; each step made (action
    ``offset + actions[t]``) writes its next observation, reward and flags (bit 0 terminated,
    bit 1 truncated) into row ``t`` and carries the observation over into row ``t + 1``.
    Stops before a step the table cannot make, after a step that ends the episode (the caller
    resets), or at ``stop``; returns the index of the next transition.
    """
    n_obs = itab[L.I_N_OBS]
    noop_obs = ftab[L.F_OBS : L.F_OBS + n_obs]
    while t < stop:
        nxt = next_observations[t]
        kind = _noop_step(offset + actions[t], ftab, itab, nxt)
        if kind == 0:
            break
        if kind == 1:
            nxt[:] = noop_obs
            rewards[t] = 0.0
        else:
            rewards[t] = ftab[L.F_REWARD]
        flags[t] = itab[L.I_FLAGS]
        t += 1
        if flags[t - 1] != 0:
            break
        if t < stop:
            observations[t] = nxt
    return t
