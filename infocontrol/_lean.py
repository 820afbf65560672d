"""The no-op table: how an environment lets the learner's compiled loop make its no-op steps.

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
numbers from the environment's own stream, so results are bit-identical to ``step``.

The transition the table describes, for the chosen action ``a``:

1. Action noise: if ``ftab[F_NOISE] > 0``, one uniform ``u`` is drawn from the environment's
   buffer; if ``u < ftab[F_NOISE]``, a second one ``v`` gives the executed action
   ``min(int(v * n_actions), n_actions - 1)``.
2. If bit ``e`` of ``itab[I_NOOP_MASK]`` is set for the executed action ``e``, the step is a
   no-op: the next observation is ``ftab[F_OBS : F_OBS + n_obs]``, the reward 0.0, not
   terminated, truncated once the episode's step count reaches ``itab[I_MAX_STEPS]``. Otherwise
   the environment itself must make the step (the kernel stops before drawing anything).
3. The kernel stops, leaving the step to the environment, when the buffer holds fewer uniforms
   than the step needs (the environment refills it in Python).

After ``noop_commit()`` returned n > 0 the episode's current observation is the table's no-op
observation, not the one the loop last received from ``step_into``: a caller that chooses the
next action itself must take it from the table.

Layout. ``itab`` (int64): the slots ``I_*``; the kernel updates cursor, steps, count, last
executed action and noise flag. ``ftab`` (float64): the noise probability, the no-op
observation, then the environment's buffered uniforms (``itab[I_N_UNIFORMS]`` of them).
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
I_SIZE = 10

F_NOISE = 0
F_OBS = 1  # the observation after a no-op: n_obs values, then the uniforms
