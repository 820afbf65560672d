"""The step table: how an environment lets the learner's compiled loop make its steps.

Most actions of some environments change nothing but one observation column (in the
mediated-interaction domain two thirds: a rest, or a pick out of reach). Stepping them through
Python costs more than the learning update itself. An environment that offers

- ``noop_table() -> (ftab, itab)``: two arrays describing its current state (the layout below),
  valid until the environment is next stepped or reset, and
- ``noop_commit() -> int``: adopt the steps that the compiled loop made in the table since the
  last ``noop_table()`` (returns how many),

lets :func:`infocontrol.learning.run_learning` run those steps inside its numba kernel
(``infocontrol._kernels.lean``), returning to Python only for a step that needs the
environment itself. The kernel makes exactly the environment's own transition, drawing the same
numbers from the environment's own stream, so results are bit-identical to ``step``. An
environment whose other steps are compiled too can hand the kernel its step function
(``I_STEP_FN``, point 3 below): then only what it leaves to Python (in the mediated domain, the
reset that starts an episode) returns there.

The transition the table describes, for the chosen action ``a``:

1. Action noise: if ``ftab[F_NOISE] > 0``, one uniform ``u`` is drawn from the environment's
   buffer; if ``u < ftab[F_NOISE]``, a second one ``v`` gives the executed action
   ``min(int(v * n_actions), n_actions - 1)``.
2. If bit ``e`` of ``itab[I_NOOP_MASK]`` is set for the executed action ``e``, the step is a
   no-op: the next observation is ``ftab[F_OBS : F_OBS + n_obs]``, the reward 0.0, not
   terminated, truncated once the episode's step count reaches ``itab[I_MAX_STEPS]``.
3. Otherwise, if ``itab[I_STEP_FN]`` is not 0, it is the address of the environment's own
   compiled step, a C function ``int64 step(int64 e, double *ftab, int64 *itab, double *obs)``
   (e.g. a numba ``cfunc``): it makes the step of executed action ``e``, writes the next
   observation into ``obs`` and the reward into ``ftab[F_REWARD]``, brings the table up to
   date for the state it leads to (no-op mask, no-op observation) and returns the step's flags
   (bit 0 terminated, bit 1 truncated; ``itab[I_STEPS]`` still counts the steps before it); or
   it returns -1, having changed nothing, to leave the step to the environment's Python.
   The slots of ``itab`` from ``I_SIZE`` on and of ``ftab`` after the uniforms are the
   environment's own, for that function.
4. Otherwise the environment itself must make the step (the kernel stops before drawing
   anything); also when the buffer holds fewer uniforms than the step needs (the environment
   refills it in Python).

After a step made in the table the kernel adds its reward to ``ftab[F_RETURN]`` (the caller
sets it to the episode's running return first) and records the step's kind (``I_KIND``: 1 a
no-op, 2 the compiled step) and flags (``I_FLAGS``).

After ``noop_commit()`` returned n > 0 the episode's current observation is the one of the
table's last step: the no-op observation if ``itab[I_KIND]`` is 1, else the one the compiled
step wrote; a caller that chooses the next action itself must take it from there.

Layout. ``itab`` (int64): the slots ``I_*``; the kernel updates cursor, steps, count, last
executed action, noise flag, kind and flags. ``ftab`` (float64): the slots ``F_*`` (noise
probability, running return, reward), the no-op observation, then the environment's buffered
uniforms (``itab[I_N_UNIFORMS]`` of them).
"""

I_N_ACTIONS = 0
I_MAX_STEPS = 1
I_N_OBS = 2
I_NOOP_MASK = 3  # bit e set: executing action e now is a no-op
I_STEPS = 4  # steps made in the episode
I_CURSOR = 5  # index of the next unused uniform
I_N_UNIFORMS = 6  # uniforms in the buffer
I_N_DONE = 7  # no-op steps the kernel made since noop_table()
I_EXECUTED = 8  # executed action of the last of them
I_NOISE = 9  # 1 if that action was replaced by noise
I_STEP_FN = 10  # address of the environment's compiled step, or 0
I_KIND = 11  # kind of the last step made: 1 a no-op, 2 the compiled step
I_FLAGS = 12  # its flags: bit 0 terminated, bit 1 truncated
I_SIZE = 13

F_NOISE = 0
F_RETURN = 1  # the episode's running return, to which the kernel adds each step's reward
F_REWARD = 2  # the reward of the compiled step just made
F_OBS = 3  # the observation after a no-op: n_obs values, then the uniforms
