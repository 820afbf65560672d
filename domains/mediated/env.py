"""The mediated-interaction task of Fleer & Ritter (2017) as a Gymnasium environment."""

from __future__ import annotations

import math
import operator
from types import MappingProxyType

import gymnasium
import numpy as np
from gymnasium import spaces

from .frames import FRAMES, PICKS, Frame, push_vector, salient_points
from .physics import DISC, HOOK, PhysicsConfig, TablePhysics

__all__ = ["MediatedInteractionEnv", "SCENARIOS", "N_ACTIONS", "WORLDS", "action_meaning"]

SCENARIOS = ("single", "mediated", "mixed")
N_ACTIONS = 17
_DIRECTIONS = ("+e1", "-e1", "+e2", "-e2")
_OBS_PICK = 6  # index of the pick's one-hot in the observation
_BUFFER = 1024  # uniforms drawn per refill; plain floats are cheaper to use than Generator calls
_HOOK_PICKS = ("hook_tip", "corner", "hook_end")
_lean = _cstep = None  # infocontrol._lean and ._cstep, imported by the first noop_table()

#: The worlds as named presets: frozen constructor values of :class:`MediatedInteractionEnv`
#: (an explicit argument overrides its preset value). ``v1`` is the world of DOMAIN.md, kept
#: bit for bit; ``v2`` (the default) adds a half turn about the held hook end and starts the
#: ``mediated`` disc within 0.5 m of the range, chosen by the calibration study
#: ``paper/calibrate_world.py`` (reasons: paper/DOMAIN_CHANGES.md).
WORLDS = MappingProxyType(
    {
        "v1": MappingProxyType(
            {"mediated_band": 1.0, "turn_picks": (), "turn_angle": math.pi, "turn_substeps": 8}
        ),
        "v2": MappingProxyType(
            {
                "mediated_band": 0.5,
                "turn_picks": ("hook_end",),
                "turn_angle": math.pi,
                "turn_substeps": 8,
            }
        ),
    }
)


def action_meaning(action: int) -> tuple[str, str]:
    """The (pick, direction) of an action number.

    Action 0 is rest (pick ``center``, no force); action ``1 + 4*k + j`` picks ``k`` in
    (disc, hook_tip, corner, hook_end) and pushes along ``j`` in (+e1, -e1, +e2, -e2).

    Parameters
    ----------
    action : int
        An action number in [0, 16].

    Returns
    -------
    tuple of str
        The pick name and the direction (``"rest"`` for action 0).

    Raises
    ------
    ValueError
        If ``action`` is outside [0, 16].

    Examples
    --------
    >>> action_meaning(0)
    ('center', 'rest')
    >>> action_meaning(1 + 4 * 2 + 3)
    ('corner', '-e2')
    """
    a = operator.index(action)
    if not 0 <= a < N_ACTIONS:
        raise ValueError(f"The 'action' must be an int in the range [0, 16]. Got {action!r}.")
    if a == 0:
        return "center", "rest"
    return PICKS[1 + (a - 1) // 4], _DIRECTIONS[(a - 1) % 4]


class MediatedInteractionEnv(gymnasium.Env):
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

    # -- randomness -----------------------------------------------------------------------
    def _uniform(self) -> float:
        i = self._next_uniform
        if i >= len(self._uniforms):
            self._uniforms = self.np_random.random(_BUFFER).tolist()
            i = 0
        self._next_uniform = i + 1
        return self._uniforms[i]

    # -- geometry -------------------------------------------------------------------------
    def _hook_points(self, x, y, angle):
        c, s = math.cos(angle), math.sin(angle)
        return tuple((x + c * lx - s * ly, y + s * lx + c * ly) for lx, ly in self._hook_local)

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

    def _disc_clear_of_hook(self, disc, hook_xy, angle) -> bool:
        c, s = math.cos(angle), math.sin(angle)
        limit = self.physics.config.disc_radius + self.placement_clearance
        for (ax, ay), (bx, by), radius in self.physics.hook_geometry.capsules:
            a = (hook_xy[0] + c * ax - s * ay, hook_xy[1] + s * ax + c * ay)
            b = (hook_xy[0] + c * bx - s * by, hook_xy[1] + s * bx + c * by)
            if _point_segment_distance(disc, a, b) < limit + radius:
                return False
        return True

    def _sample_hook(self):
        R = self.interaction_radius
        for _ in range(10_000):
            angle = math.tau * self._uniform() - math.pi
            radius = R * math.sqrt(self._uniform())
            phi = math.tau * self._uniform()
            xy = (radius * math.cos(phi), radius * math.sin(phi))
            if all(math.hypot(*p) <= R for p in self._hook_points(xy[0], xy[1], angle)):
                return xy, angle
        raise RuntimeError(  # pragma: no cover - only for absurd geometries
            "Could not place the hook inside the interaction range; is it longer than the range?"
        )

    def _sample_disc(self, hook_xy, angle, r_low, r_high):
        for _ in range(10_000):
            radius = math.sqrt(r_low**2 + (r_high**2 - r_low**2) * self._uniform())
            phi = math.tau * self._uniform()
            disc = (radius * math.cos(phi), radius * math.sin(phi))
            if radius > r_low and self._disc_clear_of_hook(disc, hook_xy, angle):
                return disc
        return None

    def _place(self, scenario):
        R = self.interaction_radius
        while True:
            hook_xy, angle = self._sample_hook()
            if scenario == "single":
                disc = self._sample_disc(hook_xy, angle, self.goal_radius, R)
            else:
                disc = self._sample_disc(hook_xy, angle, R, R + self.mediated_band)
            if disc is not None:
                return disc, hook_xy, angle

    # -- gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; reseed only when ``seed`` is given.

        ``options`` may hold ``scenario`` (for this episode only) or an explicit placement:
        ``disc_position`` (x, y), ``hook_position`` (x, y) of the hook's centre of mass and
        ``hook_angle`` [rad], all three together. A placement must keep both objects inside the
        walls and the disc clear of the hook (touching is allowed); otherwise a ValueError names
        the option, and the environment must be reset again before it steps.
        """
        super().reset(seed=seed)
        if seed is not None:
            self._uniforms, self._next_uniform = [], 0
        options = {} if options is None else dict(options)
        scenario = options.pop("scenario", self.scenario)
        if scenario not in SCENARIOS:
            raise ValueError(
                f"The 'scenario' option of MediatedInteractionEnv.reset must be one of "
                f"{SCENARIOS}. Got {scenario!r} instead."
            )
        placement = [options.pop(k, None) for k in ("disc_position", "hook_position", "hook_angle")]
        if options:
            raise ValueError(
                f"Unknown option(s) for MediatedInteractionEnv.reset: {sorted(options)}. "
                "Expected 'scenario', 'disc_position', 'hook_position', 'hook_angle'."
            )
        if scenario == "mixed":
            scenario = "single" if self._uniform() < 0.5 else "mediated"
        if any(p is not None for p in placement):
            if any(p is None for p in placement):
                raise ValueError(
                    "The options 'disc_position', 'hook_position' and 'hook_angle' of "
                    "MediatedInteractionEnv.reset must be given together."
                )
            disc, hook_xy, angle = self._check_placement(*placement)
            scenario = "custom"
        else:
            disc, hook_xy, angle = self._place(scenario)
        self.physics.place(disc, hook_xy, angle)
        if scenario == "custom" and self.physics.overlap() > 0.0:
            self._state = None
            raise ValueError(
                "The 'disc_position' option of MediatedInteractionEnv.reset puts the disc into "
                f"the hook (overlap {self.physics.overlap():.3g} m). Got disc_position={disc}, "
                f"hook_position={hook_xy}, hook_angle={angle}."
            )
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
            raise RuntimeError("MediatedInteractionEnv.step called before reset.")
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

    def _check_placement(self, disc, hook_xy, angle):
        """Validate the explicit placement options of :meth:`reset` (finite, inside walls)."""
        disc = _check_point(disc, "disc_position")
        hook_xy = _check_point(hook_xy, "hook_position")
        angle = _check_option_float(angle, "hook_angle")
        cfg = self.physics.config
        w = cfg.wall_half_size
        if max(abs(disc[0]), abs(disc[1])) > w - cfg.disc_radius:
            raise ValueError(
                "The 'disc_position' option of MediatedInteractionEnv.reset must keep the disc "
                f"inside the walls (|x|, |y| <= {w - cfg.disc_radius:g} m). Got {disc} instead."
            )
        c, s = math.cos(angle), math.sin(angle)
        for box in self.physics.hook_geometry.boxes:
            for lx, ly in box:
                x, y = hook_xy[0] + c * lx - s * ly, hook_xy[1] + s * lx + c * ly
                if max(abs(x), abs(y)) > w:
                    raise ValueError(
                        "The 'hook_position' and 'hook_angle' options of "
                        "MediatedInteractionEnv.reset must keep the hook inside the walls "
                        f"(|x|, |y| <= {w:g} m). Got hook_position={hook_xy}, "
                        f"hook_angle={angle} instead."
                    )
        return disc, hook_xy, angle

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


_STEP = None  # the compiled step's address once probed; 0 where it is not used


def _compiled_step() -> int:
    """The address of ``_cstep.step`` if, in this process, it makes every probed step bit for
    bit as :meth:`MediatedInteractionEnv.step_into` does; else 0 (probed once)."""
    global _STEP
    if _STEP is None:
        _STEP = 0  # also while probing: the probe's reference uses no compiled step
        from . import _cstep

        if _probe_step(_cstep.step.address):
            _STEP = _cstep.step.address
    return _STEP


def _probe_step(address) -> bool:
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
            reference, compiled = MediatedInteractionEnv(**kwargs), MediatedInteractionEnv(**kwargs)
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


def _as_action(action) -> int:
    try:
        return operator.index(action)
    except TypeError:
        return -1


def _check_option_float(value, name) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a finite float. "
            f"Got {value!r} instead."
        )
    if not math.isfinite(value):
        raise ValueError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a finite float. "
            f"Got {value!r} instead."
        )
    return float(value)


def _check_point(value, name) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise TypeError(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a pair (x, y) of "
            f"finite floats [m]. Got {value!r} instead."
        ) from None
    try:
        return _check_option_float(x, name), _check_option_float(y, name)
    except (TypeError, ValueError) as exc:
        raise type(exc)(
            f"The '{name}' option of MediatedInteractionEnv.reset must be a pair (x, y) of "
            f"finite floats [m]. Got {value!r} instead."
        ) from None


def _point_segment_distance(p, a, b):
    abx, aby = b[0] - a[0], b[1] - a[1]
    apx, apy = p[0] - a[0], p[1] - a[1]
    length2 = abx * abx + aby * aby
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, (apx * abx + apy * aby) / length2))
    return math.hypot(apx - t * abx, apy - t * aby)
