"""The glue between the mediated environment and a learner's compiled loop: the step table.

:class:`StepTableMixin` holds the methods of
:class:`~domains.mediated.env.MediatedInteractionEnv` (which inherits them) that build the
step table (layout: ``infocontrol._lean``; the compiled step's part: ``_cstep``), fill it from
the environment's state and adopt the steps made in it. :func:`compiled_step` gives the address
of the compiled push and turn (``_cstep.step``) once a probe (:func:`probe_step`) found it bit
for bit equal to the environment's own step. ``infocontrol._lean`` and ``_cstep`` (numba) are
imported only by the first table: an environment that no learner's kernel drives never pays
for them.
"""

from __future__ import annotations

import numpy as np

from .frames import FRAMES
from .physics import DISC, HOOK
from .spec import _BUFFER, _OBS_PICK, N_ACTIONS, WORLDS

__all__ = ["StepTableMixin", "compiled_step", "probe_step"]

_lean = _cstep = None  # infocontrol._lean and ._cstep, imported by the first table


class StepTableMixin:
    """The step table of the environment's current state (see the module)."""

    def _table(self, step_fn):
        """:meth:`noop_table`, with the compiled step at address ``step_fn`` (0: none)."""
        global _lean, _cstep
        if self._noop is None:
            if _lean is None:  # imported only by the learner that reads the table
                from infocontrol import _lean

                from . import _cstep
            n_obs = self._obs.shape[0]
            itab = np.zeros(_lean.I_SIZE + _cstep.J_SIZE, dtype=np.int64)
            itab[_lean.I_N_ACTIONS], itab[_lean.I_MAX_STEPS] = N_ACTIONS, self.max_steps
            itab[_lean.I_N_OBS] = n_obs
            base = _lean.F_OBS + n_obs + _BUFFER  # the compiled step's part of ftab
            ftab = np.zeros(base + _cstep.S_SIZE)
            ftab[_lean.F_NOISE] = self.action_noise
            self._fill_step_constants(ftab, itab, base)
            # memoryviews: item writes from Python ~3x cheaper than numpy's
            view = memoryview(itab)
            self._noop = [ftab, itab, memoryview(ftab)[_lean.F_OBS : _lean.F_OBS + n_obs],
                          ftab[_lean.F_OBS + n_obs : base], view, None,
                          memoryview(ftab)[base : base + 11]]  # fmt: skip
            self._table_stale = True
        ftab, itab, obs, uniforms, view, copied, state = self._noop
        if copied is not self._uniforms:  # refilled since the last table
            uniforms[: len(self._uniforms)] = self._uniforms
            self._noop[5] = self._uniforms
            view[_lean.I_N_UNIFORMS] = len(self._uniforms)
        view[_lean.I_NOOP_MASK] = 0 if self._in_goal else self._noop_actions
        view[_lean.I_STEPS] = self._steps
        view[_lean.I_CURSOR] = self._next_uniform
        view[_lean.I_N_DONE] = 0
        j = _lean.I_SIZE
        view[j + _cstep.J_N_LOG] = 0
        addresses = self.physics._addr
        view[_lean.I_STEP_FN] = 0 if addresses is None else step_fn
        if self._table_stale and addresses is not None:
            (view[j + _cstep.J_SPACE], view[j + _cstep.J_STATIC], view[j + _cstep.J_DISC],
             view[j + _cstep.J_HOOK]) = addresses  # fmt: skip
            (d, t, k, e, c), state[10] = self._state[:5], self._state[5]
            state[0], state[1], state[2], state[3], state[4] = d[0], d[1], t[0], t[1], k[0]
            state[5], state[6], state[7], state[8], state[9] = k[1], e[0], e[1], c[0], c[1]
            view[j + _cstep.J_IN_GOAL] = 1 if self._in_goal else 0
            self._table_stale = False
        obs[:] = self._obs_view
        if self._pick:
            obs[_OBS_PICK + self._pick] = 0.0
            obs[_OBS_PICK] = 1.0
        return ftab, itab

    def _fill_step_constants(self, ftab, itab, base):
        """The compiled step's constants in a new table (``_cstep``'s layout)."""
        C, j = _cstep, _lean.I_SIZE
        physics, cfg, frame = self.physics, self.physics.config, self.frame
        itab[j + C.J_F] = base
        # physics._table is the process's probed function table (physics._compiled_table),
        # which lives as long as the process; None where the compiled physics is off.
        table = physics._table
        itab[j + C.J_FN] = 0 if table is None else table.ctypes.data
        itab[j + C.J_IO], itab[j + C.J_IX] = frame._io, frame._ix
        itab[j + C.J_IY] = -1 if frame._iy is None else frame._iy
        itab[j + C.J_FIXED] = frame.fixed is not None
        itab[j + C.J_N_PUSH], itab[j + C.J_N_SETTLE] = cfg.n_push, cfg.n_settle
        itab[j + C.J_SUBSTEPS] = cfg.turn_substeps
        itab[j + C.J_GOAL_DIST] = self.include_goal_distance
        itab[j + C.J_MASKS : j + C.J_MASKS + 16] = self._noop_masks
        ftab[base + C.S_LOCAL : base + C.S_LOCAL + 10] = np.ravel(self._pick_local)
        ftab[base + C.S_FORCE] = physics.push_force
        ftab[base + C.S_REACH2], ftab[base + C.S_GOAL2] = self._reach2, self._goal2
        ftab[base + C.S_GOAL_REWARD], ftab[base + C.S_DT] = self.goal_reward, cfg.dt
        if frame.fixed is not None:
            ftab[base + C.S_FIXED : base + C.S_FIXED + 4] = frame.fixed
        for a, turn in enumerate(self._turns):
            itab[j + C.J_TURN + a] = -1 if turn is None else turn[0]
            ftab[base + C.S_SIGN + a] = 0.0 if turn is None else turn[1]
        if any(turn is not None for turn in self._turns):
            ftab[base + C.S_TORQUE : base + C.S_TORQUE + 3] = physics.turn_torques

    def noop_commit(self) -> int:
        """Adopt the steps made in the table since :meth:`noop_table`; their number.

        Examples
        --------
        >>> from domains.mediated import MediatedInteractionEnv
        >>> env = MediatedInteractionEnv(world="v1")
        >>> _ = env.reset(seed=0)
        >>> _ = env.noop_table()
        >>> env.noop_commit()
        0
        """
        if self._noop is None:
            return 0
        view = self._noop[4]
        n = view[_lean.I_N_DONE]
        if n:
            self._steps, self._next_uniform = view[_lean.I_STEPS], view[_lean.I_CURSOR]
            self._executed, self._noise = view[_lean.I_EXECUTED], bool(view[_lean.I_NOISE])
            if view[_lean.I_SIZE + _cstep.J_N_LOG]:
                self._adopt_compiled_steps()
            if view[_lean.I_KIND] == 1 and self._pick:  # the last step was a no-op
                obs = self._obs_view
                obs[_OBS_PICK + self._pick] = 0.0
                obs[_OBS_PICK] = 1.0
                self._pick = 0
            view[_lean.I_N_DONE] = 0
        return n

    def _adopt_compiled_steps(self):
        """The state after the pushes and turns that the compiled step made, and their record
        in the physics history (for copies)."""
        C, j = _cstep, _lean.I_SIZE
        ftab, itab = self._noop[0], self._noop[1]
        base = int(itab[j + C.J_F])
        f = ftab[base : base + C.S_OBS].tolist()
        self._state = ((f[0], f[1]), (f[2], f[3]), (f[4], f[5]), (f[6], f[7]), (f[8], f[9]),
                       f[10])  # fmt: skip
        n_obs = self._obs.shape[0]
        self._obs[:] = ftab[base + C.S_OBS : base + C.S_OBS + n_obs]
        self._pick = int(itab[j + C.J_PICK])
        self._noop_actions, self._in_goal = int(itab[j + C.J_NOOP]), bool(itab[j + C.J_IN_GOAL])
        history, local = self.physics._history, self._pick_local
        n_log = int(itab[j + C.J_N_LOG])
        forces = ftab[base + C.S_LOG : base + C.S_LOG + 2 * n_log].tolist()
        for i, a in enumerate(itab[j + C.J_LOG : j + C.J_LOG + n_log].tolist()):
            turn = self._turns[a]
            if turn is None:
                k = 1 + (a - 1) // 4
                history.append((DISC if k == 1 else HOOK, local[k], forces[2 * i],
                                forces[2 * i + 1]))  # fmt: skip
            else:
                history.append(("turn", *turn))
        itab[j + C.J_N_LOG] = 0


_STEP = None  # the compiled step's address once probed; 0 where it is not used


def compiled_step(env_type) -> int:
    """The address of ``_cstep.step`` if, in this process, it makes every probed step bit for
    bit as ``env_type.step_into`` does; else 0 (probed once)."""
    global _STEP
    if _STEP is None:
        _STEP = 0  # also while probing: the probe's reference uses no compiled step
        from . import _cstep

        if probe_step(_cstep.step.address, env_type):
            _STEP = _cstep.step.address
    return _STEP


def probe_step(address, env_type) -> bool:
    """Whether the compiled step at ``address`` makes every probed step of ``env_type``
    (:class:`~domains.mediated.env.MediatedInteractionEnv`) bit for bit as its
    ``step_into`` does."""
    # Every frame in both worlds (pushes of each pick, turns in v2, the degenerate frames of
    # the disc), with action noise, episode ends and the goal distance: the compiled step
    # driven by the learner kernel's own table step against the Python one.
    from infocontrol import _lean as L
    from infocontrol._kernels.lean import _noop_step

    rng = np.random.default_rng(12345)
    for world in WORLDS:
        for i, frame in enumerate(FRAMES):
            kwargs = dict(frame=frame, scenario="single", world=world, max_steps=12,
                          include_goal_distance=i % 2 == 1)  # fmt: skip
            reference, compiled = env_type(**kwargs), env_type(**kwargs)
            reference.compiled_step = False
            if compiled.reset(seed=i)[0].tobytes() != reference.reset(seed=i)[0].tobytes():
                return False
            if compiled.physics._addr is None:
                return False
            n_obs = reference._obs.shape[0]
            out_r, out_c = np.empty(n_obs), np.empty(n_obs)
            for a in rng.integers(0, N_ACTIONS, 40).tolist():
                made = reference.step_into(a, out_r)
                ftab, itab = compiled._table(address)
                ftab[L.F_RETURN] = 0.0
                kind = _noop_step(a, ftab, itab, out_c)
                compiled.noop_commit()
                if kind == 0:
                    result = compiled.step_into(a, out_c)
                else:
                    flags = int(itab[L.I_FLAGS])
                    result = (float(ftab[L.F_RETURN]), bool(flags & 1), bool(flags & 2))
                    if kind == 1:
                        out_c[:] = ftab[L.F_OBS : L.F_OBS + n_obs]
                if (
                    result != made
                    or out_c.tobytes() != out_r.tobytes()
                    or compiled._state != reference._state
                    or compiled._obs.tobytes() != reference._obs.tobytes()
                    or (compiled._pick, compiled._noop_actions, compiled._in_goal)
                    != (reference._pick, reference._noop_actions, reference._in_goal)
                    or compiled.physics._history != reference.physics._history
                    or compiled.physics.read() != reference.physics.read()
                ):
                    return False
                if made[1] or made[2]:
                    reference.reset()
                    compiled.reset()
    return True
