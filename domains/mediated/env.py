"""The mediated-interaction task of Fleer & Ritter (2017) as a Gymnasium environment.

The environment's contract (constructor, ``reset``, ``step``, observation, info) lives here; it
inherits the start placements from :mod:`.placement` and the learner's step table from
:mod:`.steptable`; the fixed numbers (actions, scenarios, worlds) are :mod:`.spec`'s. Imports
run one way: ``env`` -> ``steptable`` -> ``_cstep`` -> ``spec``, ``frames``, ``_ccall``.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from .frames import FRAMES, PICKS, Frame, push_vector, salient_points
from .physics import DISC, HOOK, PhysicsConfig, TablePhysics
from .placement import PlacementMixin
from .spec import (
    _BUFFER,
    _HOOK_PICKS,
    _OBS_PICK,
    N_ACTIONS,
    SCENARIOS,
    WORLDS,
    _as_action,
    action_meaning,
)
from .steptable import StepTableMixin, compiled_step, probe_step

__all__ = ["MediatedInteractionEnv", "SCENARIOS", "N_ACTIONS", "WORLDS", "action_meaning"]


class MediatedInteractionEnv(PlacementMixin, StepTableMixin, gymnasium.Env):
    """A disc, an L-shaped hook and a goal on a table; bring the disc into the goal area.

    The agent picks one of four locations on the objects (the disc centre, the hook's tip,
    corner and end) and pushes it along one of four directions of its coordinate frame, or
    rests. It reaches only locations inside the interaction range (radius 2 m around the
    origin); when the disc lies outside it (``mediated`` scenario), the hook must pull it in.
    All numbers are the defaults of the project's DOMAIN.md; changed defaults and their reasons
    are in paper/DOMAIN_CHANGES.md. ``world="v1"`` is the world of DOMAIN.md, bit for bit; the
    default ``world="v2"`` turns the hook about its held end on actions 15 and 16 and starts the
    ``mediated`` disc closer to the range (:data:`WORLDS`; calibrated by
    paper/calibrate_world.py).

    Parameters
    ----------
    frame : str or Frame, default "world"
        The action set: one of :data:`FRAMES` or a user :class:`Frame`.
    world : {"v2", "v1"}, default "v2"
        The preset (:data:`WORLDS`) that supplies ``mediated_band``, ``turn_picks``,
        ``turn_angle`` and ``turn_substeps`` when they are not given.
    scenario : {"single", "mediated", "mixed"}, default "mixed"
        ``single``: disc and hook inside the range; ``mediated``: hook inside, disc outside it at
        ``interaction_radius < |D| <= interaction_radius + mediated_band``; ``mixed``: either, with
        probability 1/2, drawn per episode.
    action_noise : float, default 0.1
        Probability that a uniformly random action (of all 17) is executed instead.
    max_steps : int, default 100
        Episode length; the episode is truncated after that many actions.
    interaction_radius : float, default 2.0
        Radius R [m] of the interaction range around the origin.
    goal_radius : float, default 0.4
        Radius [m] of the goal area around the origin.
    mediated_band : float, optional
        Width [m] of the ring outside the range where the ``mediated`` disc starts. World
        preset: 1.0 in v1, 0.5 in v2.
    goal_reward : float, default 10.0
        Reward on success (the disc centre inside the goal area), which also terminates.
    include_goal_distance : bool, default False
        Append |D - O| to the observation (12 values instead of 11).
    placement_clearance : float, default 0.02
        Minimum gap [m] between disc and hook at the start of an episode.
    turn_picks : tuple of str, optional
        Hook picks (of ``hook_tip``, ``corner``, ``hook_end``; at most two, so that the frame
        defines at least 12 of the 16 push actions) whose ``+e2`` / ``-e2`` actions are turns
        instead of pushes: the picked point is held and the hook turned about it,
        counter-clockwise for ``+e2``, clockwise for ``-e2``, whatever the frame. World preset:
        ``()`` in v1, ``("hook_end",)`` in v2.
    turn_angle : float, optional
        How far a turn rotates a free hook [rad], in (0, pi]; the torque is calibrated from it.
        World preset: pi.
    turn_substeps : int, optional
        Engine steps per substep during a turn (finer steps for the fast-moving far end).
        World preset: 8.
    dt, n_push, n_settle, linear_damping, push_distance, wall_half_size, disc_radius, hook_long, \
hook_short, hook_thickness, density, hook_mass_ratio, hook_turn_friction, collision_slop, \
solver_iterations
        The physics; see :class:`~domains.mediated.physics.PhysicsConfig` (defaults 0.05 s, 5, 5,
        30 /s, 0.2 m, 4.0 m, 0.15 m, 1.5 m, 0.5 m, 0.1 m, 10 kg/m^2, 1.0, 3.0 N m, 0.005 m, 10).
    fast_physics : bool, default True
        Call Chipmunk through pymunk's cffi handle (bit-identical to the public API, faster).
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns a uint8 (H, W, 3) picture.
    render_size : int, default 400
        Side [px] of the rendered picture.

    Attributes
    ----------
    compiled_step : bool
        True (the default): :meth:`noop_table` offers a learner's kernel the compiled push and
        turn (``domains.mediated._cstep``) where the compiled physics runs; False: the no-op
        steps only. Either gives the same transitions bit for bit.

    Notes
    -----
    Actions (a public contract): 0 is rest; ``1 + 4*k + j`` picks ``k`` in (disc, hook_tip, corner,
    hook_end) and pushes along ``j`` in (+e1, -e1, +e2, -e2) of the frame, computed at the start of
    the action with the executed pick as fixpoint P; for a pick in ``turn_picks``, ``+e2`` /
    ``-e2`` turn the hook about the held pick instead (:meth:`action_kind`). The force is fixed in
    the world for the action, applied at a point fixed on the body, and calibrated so that a free
    disc moves ``push_distance``. Picking a location outside the range does nothing but set the
    pick to ``center``; a no-op runs no physics (the objects are at rest).

    Observation (11 floats): the distances |H-D|, |K-D|, |E-D|, |H-O|, |K-O|, |E-O| [m], then a
    one-hot of the current pick in the order (center, disc, hook_tip, corner, hook_end); with
    ``include_goal_distance``, |D-O| follows. The pick persists: the last executed pick,
    ``center`` after a rest or a refused pick.

    ``info``: ``disc_position`` (2,), ``hook_points`` (3, 2) rows H, K, E, ``hook_angle``,
    ``pick`` (name), ``executed_action`` (after noise), ``noise`` (the action was replaced),
    ``success``, ``scenario`` (of the episode).

    Randomness: ``reset(seed=...)`` reseeds ``self.np_random``; placement and action noise draw
    from it, so a seed and an action sequence give bit-identical observations (every episode is
    simulated in a freshly built pymunk space). A ``copy.deepcopy`` or pickle taken mid-episode
    replays the episode's pushes and continues bit-identically to the original.

    Cost: a rest or an unreachable pick runs no physics and only updates the pick (~1-2 us); a
    push is ~10 substeps of Chipmunk (~10-15 us); a reset builds a fresh space (~0.05 ms).
    :meth:`step_into` is :meth:`step` without the info dict and the observation copy, for
    training loops; :meth:`noop_table` lets a compiled learner loop make the steps itself,
    the no-ops and (through ``_cstep``) the pushes and turns, leaving only the resets to Python
    (:func:`infocontrol.learning.run_learning` does). See benchmarks/bench_env.py and
    benchmarks/bench_learning_unit.py.

    References
    ----------
    Fleer, S., & Ritter, H. (2017). Comparing action sets: mutual information as a measure of
    control. ICANN 2017, LNCS 10613, 68-75. doi:10.1007/978-3-319-68600-4_9

    Examples
    --------
    >>> env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="single")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["pick"]
    ((11,), 'center')
    >>> obs, reward, terminated, truncated, info = env.step(3)  # disc along +e2: to the goal
    >>> info["pick"], info["executed_action"]
    ('disc', 3)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        frame: str | Frame = "world",
        scenario: str = "mixed",
        *,
        world: str = "v2",
        action_noise: float = 0.1,
        max_steps: int = 100,
        interaction_radius: float = 2.0,
        goal_radius: float = 0.4,
        mediated_band: float | None = None,
        goal_reward: float = 10.0,
        include_goal_distance: bool = False,
        placement_clearance: float = 0.02,
        turn_picks: tuple[str, ...] | None = None,
        turn_angle: float | None = None,
        turn_substeps: int | None = None,
        dt: float = 0.05,
        n_push: int = 5,
        n_settle: int = 5,
        linear_damping: float = 30.0,
        push_distance: float = 0.2,
        wall_half_size: float = 4.0,
        disc_radius: float = 0.15,
        hook_long: float = 1.5,
        hook_short: float = 0.5,
        hook_thickness: float = 0.1,
        density: float = 10.0,
        hook_mass_ratio: float = 1.0,
        hook_turn_friction: float = 3.0,
        collision_slop: float = 0.005,
        solver_iterations: int = 10,
        fast_physics: bool = True,
        render_mode: str | None = None,
        render_size: int = 400,
    ):
        owner = "MediatedInteractionEnv"
        if isinstance(frame, Frame):
            self.frame = frame
        elif isinstance(frame, str) and frame in FRAMES:
            self.frame = FRAMES[frame]
        else:
            raise ValueError(
                f"The 'frame' parameter of {owner} must be a Frame or one of "
                f"{tuple(FRAMES)}. Got {frame!r} instead."
            )
        if scenario not in SCENARIOS:
            raise ValueError(
                f"The 'scenario' parameter of {owner} must be one of {SCENARIOS}. "
                f"Got {scenario!r} instead."
            )
        self.scenario = scenario
        if not isinstance(world, str) or world not in WORLDS:
            raise ValueError(
                f"The 'world' parameter of {owner} must be one of {tuple(WORLDS)}. "
                f"Got {world!r} instead."
            )
        self.world = world
        preset = WORLDS[world]
        mediated_band = preset["mediated_band"] if mediated_band is None else mediated_band
        turn_picks = preset["turn_picks"] if turn_picks is None else turn_picks
        turn_angle = preset["turn_angle"] if turn_angle is None else turn_angle
        turn_substeps = preset["turn_substeps"] if turn_substeps is None else turn_substeps
        self.turn_picks = _check_turn_picks(turn_picks)
        turn_angle = _check_float(turn_angle, "turn_angle", 0.0, math.pi)
        if turn_angle == 0.0:
            raise ValueError(
                f"The 'turn_angle' parameter of {owner} must be a float in the range (0, pi]. "
                f"Got {turn_angle!r} instead."
            )
        if (
            not isinstance(turn_substeps, int | np.integer)
            or isinstance(turn_substeps, bool)
            or turn_substeps < 1
        ):
            raise ValueError(
                f"The 'turn_substeps' parameter of {owner} must be an int in the range "
                f"[1, inf). Got {turn_substeps!r} instead."
            )
        self.action_noise = _check_float(action_noise, "action_noise", 0.0, 1.0)
        if not isinstance(max_steps, int | np.integer) or isinstance(max_steps, bool):
            raise TypeError(
                f"The 'max_steps' parameter of {owner} must be an int in the range [1, inf). "
                f"Got {max_steps!r} instead."
            )
        if max_steps < 1:
            raise ValueError(
                f"The 'max_steps' parameter of {owner} must be an int in the range [1, inf). "
                f"Got {max_steps!r} instead."
            )
        self.max_steps = int(max_steps)
        self.interaction_radius = _check_float(interaction_radius, "interaction_radius", 0.0)
        self.goal_radius = _check_float(goal_radius, "goal_radius", 0.0)
        self.mediated_band = _check_float(mediated_band, "mediated_band", 0.0)
        self.goal_reward = float(goal_reward)
        self.include_goal_distance = bool(include_goal_distance)
        self.placement_clearance = _check_float(placement_clearance, "placement_clearance", 0.0)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"The 'render_mode' parameter of {owner} must be None or 'rgb_array'. "
                f"Got {render_mode!r} instead."
            )
        self.render_mode = render_mode
        self.render_size = int(render_size)
        config = PhysicsConfig(
            dt=dt,
            n_push=n_push,
            n_settle=n_settle,
            linear_damping=linear_damping,
            push_distance=push_distance,
            wall_half_size=wall_half_size,
            disc_radius=disc_radius,
            hook_long=hook_long,
            hook_short=hook_short,
            hook_thickness=hook_thickness,
            density=density,
            hook_mass_ratio=hook_mass_ratio,
            hook_turn_friction=hook_turn_friction,
            collision_slop=collision_slop,
            iterations=solver_iterations,
            turn_angle=turn_angle,
            turn_substeps=int(turn_substeps),
        )
        if self.goal_radius >= self.interaction_radius:
            raise ValueError(
                f"The 'goal_radius' parameter of {owner} must be smaller than "
                f"'interaction_radius' ({self.interaction_radius}). Got {goal_radius!r} instead."
            )
        if self.interaction_radius + self.mediated_band + disc_radius >= wall_half_size:
            raise ValueError(
                f"The 'mediated_band' parameter of {owner} puts the disc beyond the walls: "
                f"interaction_radius + mediated_band + disc_radius must be < wall_half_size "
                f"({wall_half_size}). Got mediated_band={mediated_band!r}."
            )
        self.physics = TablePhysics(config, fast=fast_physics)
        self._reach2 = self.interaction_radius**2
        self._goal2 = self.goal_radius**2
        geometry = self.physics.hook_geometry
        self._hook_local = geometry.points  # H, K, E in the hook's body frame
        self._pick_local = ((0.0, 0.0), (0.0, 0.0)) + geometry.points
        # Per action: None (rest or a push) or the turn's (hook point index, sign).
        self._turns = [None] * N_ACTIONS
        for name in self.turn_picks:
            k = 1 + _HOOK_PICKS.index(name)  # index into (disc, hook_tip, corner, hook_end)
            self._turns[1 + 4 * k + 2] = (k - 1, 1.0)
            self._turns[1 + 4 * k + 3] = (k - 1, -1.0)
        n_obs = 12 if self.include_goal_distance else 11
        far = 2.0 * math.sqrt(2.0) * wall_half_size  # no two points inside the walls are farther
        high = np.array([far] * 6 + [1.0] * 5 + [far] * (n_obs - 11), dtype=np.float64)
        self.observation_space = spaces.Box(0.0, high, dtype=np.float64)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self._uniforms: list[float] = []
        self._next_uniform = 0
        self._state = None
        self._obs = np.zeros(n_obs)  # the current observation, updated in place
        self._obs_view = memoryview(self._obs)  # item writes ~3x cheaper than numpy's
        self._pick = 0
        self._steps = 0
        self._executed = -1
        self._noise = False
        self._episode_scenario = scenario
        self._noop = None  # the no-op table, built on the first noop_table()
        self._table_stale = True  # the table's copy of the state is out of date
        #: Let the learner's kernel make pushes and turns through the compiled step
        #: (``_cstep``) where it is available; False: only the no-op steps.
        self.compiled_step = True
        # Per set of objects out of reach (bit k - 1 for pick k): the bit mask of the actions
        # that are no-ops (rest, and the picks of those objects).
        self._noop_masks = tuple(
            sum(1 << a for a in range(1, N_ACTIONS) if out >> ((a - 1) // 4) & 1) | 1
            for out in range(16)
        )
        self._noop_actions, self._in_goal = 0, False  # set by _read_state

    def __getstate__(self):
        # A memoryview cannot be pickled, and the no-op table's views would come back as
        # copies: both are rebuilt (the table on the next noop_table()).
        state = self.__dict__.copy()
        del state["_obs_view"]
        state["_noop"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._obs_view = memoryview(self._obs)

    def _check_options(self, options):
        """The scenario and the placement (None: sampled) that ``reset``'s options ask for."""
        if options is None:
            options = {}
        elif isinstance(options, Mapping):
            options = dict(options)
        else:
            raise TypeError(
                "The 'options' parameter of MediatedInteractionEnv.reset must be a dict or None "
                "(keys 'scenario', or 'disc_position', 'hook_position' and 'hook_angle'; e.g. "
                f"options={{'scenario': 'single'}}). Got {options!r} instead."
            )
        scenario = options.pop("scenario", self.scenario)
        if not isinstance(scenario, str) or scenario not in SCENARIOS:
            raise ValueError(
                f"The 'scenario' option of MediatedInteractionEnv.reset must be one of "
                f"{SCENARIOS}. Got {scenario!r} instead."
            )
        placement = [options.pop(k, None) for k in ("disc_position", "hook_position", "hook_angle")]
        if options:
            raise ValueError(
                f"Unknown option(s) for MediatedInteractionEnv.reset: {sorted(options, key=repr)}. "
                "Expected 'scenario', 'disc_position', 'hook_position', 'hook_angle'."
            )
        if all(p is None for p in placement):
            return scenario, None
        if any(p is None for p in placement):
            raise ValueError(
                "The options 'disc_position', 'hook_position' and 'hook_angle' of "
                "MediatedInteractionEnv.reset must be given together."
            )
        return scenario, self._check_placement(*placement)

    # -- randomness -----------------------------------------------------------------------
    def reseed_noise(self, generator) -> None:
        """Discard the uniforms already drawn, after a copy's generator was replaced.

        The action noise comes from a buffer of uniforms drawn from ``np_random`` ahead of
        use, so a copy whose generator is replaced (as
        :func:`infocontrol.reach_control_information` does for every rollout) would otherwise
        repeat the original's noise until the buffer runs out. The next uniform comes from the
        new ``np_random``; ``generator`` is not used (the caller has already replaced it).

        Parameters
        ----------
        generator : numpy.random.Generator
            The caller's generator (unused: the buffer refills from ``np_random``).

        Examples
        --------
        >>> import copy, numpy as np
        >>> from domains.mediated import MediatedInteractionEnv
        >>> env = MediatedInteractionEnv()
        >>> _ = env.reset(seed=0)
        >>> twin = copy.deepcopy(env)
        >>> twin.np_random = np.random.default_rng(5)
        >>> twin.reseed_noise(None)
        >>> twin._uniform() == np.random.default_rng(5).random()
        True
        """
        self._uniforms, self._next_uniform = [], 0

    def _uniform(self) -> float:
        i = self._next_uniform
        if i >= len(self._uniforms):
            self._uniforms = self.np_random.random(_BUFFER).tolist()
            i = 0
        self._next_uniform = i + 1
        return self._uniforms[i]

    # -- geometry -------------------------------------------------------------------------
    def _read_state(self, bodies=None):
        """Read the bodies after physics ran (or take ``bodies``, what ``physics.read()``
        returns): the points of the state, the observation's distances and the set of no-op
        actions (:meth:`noop_table`), computed here only (no-op actions move nothing and skip
        this)."""
        dx, dy, hx, hy, angle = self.physics.read() if bodies is None else bodies
        self._table_stale = True
        c, s = math.cos(angle), math.sin(angle)
        (tx, ty), (kx, ky), (ex, ey) = self._hook_local
        tip_x, tip_y = hx + c * tx - s * ty, hy + s * tx + c * ty
        corner_x, corner_y = hx + c * kx - s * ky, hy + s * kx + c * ky
        end_x, end_y = hx + c * ex - s * ey, hy + s * ex + c * ey
        self._state = (
            (dx, dy), (tip_x, tip_y), (corner_x, corner_y), (end_x, end_y), (hx, hy), angle
        )  # fmt: skip
        hypot = math.hypot
        obs = self._obs_view
        obs[0] = hypot(tip_x - dx, tip_y - dy)
        obs[1] = hypot(corner_x - dx, corner_y - dy)
        obs[2] = hypot(end_x - dx, end_y - dy)
        obs[3] = hypot(tip_x, tip_y)
        obs[4] = hypot(corner_x, corner_y)
        obs[5] = hypot(end_x, end_y)
        if self.include_goal_distance:
            obs[11] = hypot(dx, dy)
        # Reach, per object (the disc, hook_tip, corner, hook_end): the actions that are no-ops
        # here (rest, and picks out of reach); and success, which ends the episode.
        d2 = dx * dx + dy * dy
        r2 = self._reach2
        self._noop_actions = self._noop_masks[
            (not d2 <= r2)
            | (not tip_x * tip_x + tip_y * tip_y <= r2) << 1
            | (not corner_x * corner_x + corner_y * corner_y <= r2) << 2
            | (not end_x * end_x + end_y * end_y <= r2) << 3
        ]
        self._in_goal = d2 <= self._goal2

    # -- gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; reseed only when ``seed`` is given.

        ``options`` may hold ``scenario`` (for this episode only) or an explicit placement:
        ``disc_position`` (x, y), ``hook_position`` (x, y) of the hook's centre of mass and
        ``hook_angle`` [rad], all three together. A placement must keep both objects inside the
        walls and the disc clear of the hook (touching is allowed); otherwise a ValueError names
        the option, and the environment must be reset again before it steps.

        Options are checked before anything changes: a refused reset leaves the environment
        needing a reset (the episode it ran is over) and its generator as it was (a ``seed``
        takes effect only with a reset that succeeds), so the next reset continues as if the
        refused one had never been made.
        """
        try:
            scenario, placement = self._check_options(options)
            if placement is not None:
                # The physics draws nothing: placed before the seed, an overlap is refused
                # with the generator untouched too.
                self.physics.place(*placement)
                if self.physics.overlap() > 0.0:
                    disc, hook_xy, angle = placement
                    raise ValueError(
                        "The 'disc_position' option of MediatedInteractionEnv.reset puts the disc "
                        f"into the hook (overlap {self.physics.overlap():.3g} m). Got "
                        f"disc_position={disc}, hook_position={hook_xy}, hook_angle={angle}."
                    )
            super().reset(seed=seed)  # a bad seed is refused here, the generator unchanged
        except Exception:
            self._state = None
            raise
        if seed is not None:
            self._uniforms, self._next_uniform = [], 0
        if scenario == "mixed":  # drawn with a placement too: the same numbers as ever
            scenario = "single" if self._uniform() < 0.5 else "mediated"
        if placement is None:
            self.physics.place(*self._place(scenario))
        else:
            scenario = "custom"
        self._episode_scenario = scenario
        self._steps = 0
        self._executed, self._noise = -1, False
        self._read_state()
        self._obs[_OBS_PICK : _OBS_PICK + 5] = 0.0
        self._obs[_OBS_PICK] = 1.0
        self._pick = 0
        return self._obs.copy(), self._info()

    def step(self, action):
        reward, terminated, truncated = self._advance(action)
        return self._obs.copy(), reward, terminated, truncated, self._info()

    def step_into(self, action, out) -> tuple[float, bool, bool]:
        """:meth:`step` without the info dict, writing the observation into ``out``.

        The lean path of :func:`infocontrol.learning.run_learning` and
        :func:`infocontrol.random_walk`, which use it whenever an environment offers it: the
        same transition as ``step`` (one implementation), bit for bit, without allocating.

        Parameters
        ----------
        action : int
            An action number in [0, 16].
        out : ndarray of shape (n_obs,), float64
            Receives the observation (11 or 12 values), overwritten in place.

        Returns
        -------
        reward : float
        terminated, truncated : bool
            As returned by :meth:`step`.

        Examples
        --------
        >>> import numpy as np
        >>> env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="single")
        >>> _ = env.reset(seed=0)
        >>> obs = np.empty(11)
        >>> env.step_into(3, obs)  # the disc along +e2 reaches the goal
        (10.0, True, False)
        >>> obs[6:].tolist()  # the pick: disc
        [0.0, 1.0, 0.0, 0.0, 0.0]
        """
        reward, terminated, truncated = self._advance(action)
        out[:] = self._obs
        return reward, terminated, truncated

    def noop_table(self):
        """The step table of the current state, for a learner's compiled loop.

        A rest, or a pick whose location lies out of reach, runs no physics: the next
        observation is the current one with the pick ``center``, the reward 0, and the episode
        is truncated after ``max_steps`` steps. :func:`infocontrol.learning.run_learning` lets
        its numba kernel make such steps itself from this table (layout and transition:
        ``infocontrol._lean``), drawing the action noise from this environment's own buffered
        numbers, then calls :meth:`noop_commit`; the environment must not be used in between.
        Pushes and turns too, where the compiled physics runs and :attr:`compiled_step` is
        True: the table then carries the address of ``domains.mediated._cstep.step``, the
        whole push or turn in compiled code (used once a probe in this process found it
        bit-identical to :meth:`step_into`). The result is the transition of :meth:`step`,
        bit for bit.

        Returns
        -------
        ftab : ndarray, float64
            The noise probability, the observation after a no-op, the buffered uniforms.
        itab : ndarray, int64
            Counts, the episode's step count, the buffer cursor, the bit mask of the actions
            that are no-ops now (none while the disc is in the goal: that step terminates).

        Examples
        --------
        >>> env = MediatedInteractionEnv(frame="world", scenario="single", world="v1")
        >>> _ = env.reset(seed=0)
        >>> ftab, itab = env.noop_table()
        >>> from infocontrol import _lean
        >>> bool(itab[_lean.I_NOOP_MASK] & 1)  # a rest is always a no-op
        True
        >>> env.noop_commit()  # no step was made in the table
        0
        """
        if self._state is None:
            raise RuntimeError("MediatedInteractionEnv.noop_table called before reset.")
        return self._table(_compiled_step() if self.compiled_step else 0)

    def action_meaning(self, action: int) -> tuple[str, str]:
        """The (pick, direction) of an action number; see :func:`action_meaning`.

        Examples
        --------
        >>> MediatedInteractionEnv().action_meaning(5)
        ('hook_tip', '+e1')
        """
        return action_meaning(action)

    def _advance(self, action) -> tuple[float, bool, bool]:
        """One transition, shared by :meth:`step` and :meth:`step_into`: noise, pick, push,
        observation; a rest or an unreachable pick runs no physics and touches only the pick."""
        if self._state is None:
            raise RuntimeError(
                "MediatedInteractionEnv.step called before reset (or after a refused reset)."
            )
        a = action if type(action) is int else _as_action(action)
        if not 0 <= a < N_ACTIONS:
            raise ValueError(
                f"The 'action' of MediatedInteractionEnv.step must be an int in the range "
                f"[0, 16]. Got {action!r} instead."
            )
        noise = False
        if self.action_noise > 0.0:
            # self._uniform(), inlined: this runs on every step
            i = self._next_uniform
            if i < len(self._uniforms):
                u = self._uniforms[i]
                self._next_uniform = i + 1
            else:
                u = self._uniform()
            if u < self.action_noise:
                a = min(int(self._uniform() * N_ACTIONS), N_ACTIONS - 1)
                noise = True
        pick = 0
        if not self._noop_actions >> a & 1:  # a push or turn of a location within reach
            pick = k = 1 + (a - 1) // 4
            turn = self._turns[a]
            if turn is None:
                self._push(k, (a - 1) % 4)
            else:
                self._read_state(self.physics.turn_read(*turn))
        if pick != self._pick:
            obs = self._obs_view
            obs[_OBS_PICK + self._pick] = 0.0
            obs[_OBS_PICK + pick] = 1.0
            self._pick = pick
        self._executed, self._noise = a, noise
        self._steps = steps = self._steps + 1
        if self._in_goal:
            return self.goal_reward, True, False
        return 0.0, False, steps >= self.max_steps

    def _directions(self, k, frame):
        """The frame's (e1x, e1y, e2x, e2y) at pick ``k`` in the current configuration."""
        if frame.fixed is not None:
            return frame.fixed
        disc, tip, corner, end, centroid, angle = self._state
        body_angle = self.physics.disc_angle() if k == 1 else (angle if k > 1 else 0.0)
        return frame.directions(salient_points(disc, tip, corner, end, centroid, k), body_angle)

    def action_kind(self, action: int) -> str:
        """What an action does in this world: ``"rest"``, ``"disc_push"``, ``"hook_push"`` or
        ``"hook_turn"`` (a pick in ``turn_picks``, direction +e2 or -e2).

        Parameters
        ----------
        action : int
            An action number in [0, 16].

        Returns
        -------
        str

        Raises
        ------
        ValueError
            If ``action`` is outside [0, 16].

        Examples
        --------
        >>> env = MediatedInteractionEnv(world="v2")
        >>> env.action_kind(15), env.action_kind(16), env.action_kind(13)
        ('hook_turn', 'hook_turn', 'hook_push')
        >>> MediatedInteractionEnv(world="v1").action_kind(15)
        'hook_push'
        """
        pick, _ = action_meaning(action)
        if pick == "center":
            return "rest"
        if pick == "disc":
            return "disc_push"
        return "hook_push" if self._turns[action] is None else "hook_turn"

    def _push(self, k, j):
        """Push pick ``k`` along direction ``j`` of the frame (+e1, -e1, +e2, -e2), then read."""
        fx, fy = push_vector(self.physics.push_force, j, *self._directions(k, self.frame))
        self._read_state(
            self.physics.push_read(DISC if k == 1 else HOOK, self._pick_local[k], fx, fy)
        )

    def _info(self):
        disc, tip, corner, end, _, angle = self._state
        # One allocation, two views: cheaper than two arrays on the hot path.
        points = np.array((disc, tip, corner, end))
        return {
            "disc_position": points[0],
            "hook_points": points[1:],
            "hook_angle": angle,
            "pick": PICKS[self._pick],
            "executed_action": self._executed,
            "noise": self._noise,
            "success": self._executed >= 0 and self._obs_success(),
            "scenario": self._episode_scenario,
        }

    def _obs_success(self) -> bool:
        dx, dy = self._state[0]
        return dx * dx + dy * dy <= self._goal2

    # -- introspection helpers (used by the figures, the scripted controller, the tests) ---
    def pick_position(self, pick: str | int) -> tuple[float, float]:
        """World position [m] of a picking location in the current configuration."""
        k = PICKS.index(pick) if isinstance(pick, str) else operator.index(pick)
        disc, tip, corner, end, _, _ = self._state
        return ((0.0, 0.0), disc, tip, corner, end)[k]

    def frame_directions(self, pick: str | int, frame: Frame | None = None):
        """The frame's (e1, e2) at a pick in the current configuration, as two (x, y) tuples."""
        k = PICKS.index(pick) if isinstance(pick, str) else operator.index(pick)
        e1x, e1y, e2x, e2y = self._directions(k, self.frame if frame is None else frame)
        return (e1x, e1y), (e2x, e2y)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import draw_world

        return draw_world(self, size=self.render_size)


def _compiled_step() -> int:
    """The address of ``_cstep.step`` if, in this process, it makes every probed step bit for
    bit as :meth:`MediatedInteractionEnv.step_into` does; else 0 (probed once)."""
    return compiled_step(MediatedInteractionEnv)


def _probe_step(address) -> bool:
    """Whether the compiled step at ``address`` passes the probe (:func:`steptable.probe_step`)."""
    return probe_step(address, MediatedInteractionEnv)


def _check_float(value, name, low, high=math.inf):
    owner = "MediatedInteractionEnv"
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(
            f"The '{name}' parameter of {owner} must be a float in the range [{low}, {high}]. "
            f"Got {value!r} instead."
        )
    value = float(value)
    if not (low <= value <= high) or math.isnan(value):
        raise ValueError(
            f"The '{name}' parameter of {owner} must be a float in the range [{low}, {high}]. "
            f"Got {value!r} instead."
        )
    return value


def _check_turn_picks(value):
    message = (
        "The 'turn_picks' parameter of MediatedInteractionEnv must be a tuple of at most two "
        f"distinct names from {_HOOK_PICKS} (the frame must define at least 12 of the 16 push "
        f"actions). Got {value!r} instead."
    )
    if isinstance(value, str) or not isinstance(value, tuple | list):
        raise ValueError(message)
    picks = tuple(value)
    if (
        len(picks) > 2
        or len(set(picks)) != len(picks)
        or any(not isinstance(p, str) or p not in _HOOK_PICKS for p in picks)
    ):
        raise ValueError(message)
    return tuple(sorted(picks, key=_HOOK_PICKS.index))
