"""The table-top world of the mediated-interaction domain: a disc and an L-shaped hook in pymunk.

The world is seen from above: no gravity, four thick walls around |x|, |y| <= 4 m, and table
friction that brings every object to rest before an action ends (the perception has no velocities,
so the task is only Markov if motion stops when the push stops). One action is ``n_push`` substeps
of ``space.step(dt)`` with a constant force at a point fixed on the pushed body, followed by
``n_settle`` substeps without force. A turn (world ``v2``) holds one hook point fixed and applies
a torque about it instead (:meth:`TablePhysics.turn`).

Friction is viscous (``Space.damping``, the same rate for translation and rotation), as
``linearDamping`` / ``angularDamping`` in a top-down Box2D world such as the paper's. It has no
static regime, so every push moves what it pushes, the displacement of a free body is linear in the
force, and all velocities shrink by the same factor ``exp(-linear_damping * dt)`` each substep
whatever the contacts, which bounds the residual speed after the settle phase.
paper/DOMAIN_CHANGES.md compares it with the pivot + gear joint friction of pymunk's tank
example.

Speed: the substep loop calls Chipmunk through pymunk's own cffi handle (``pymunk._chipmunk_cffi``),
which is 2-3x cheaper per call than the public wrappers and calls the very same C functions, so
both paths give bit-identical trajectories (a test checks it). The space of every episode is built
through the same handle too, with the very calls, in the same order, that pymunk's constructors
make (5x cheaper than creating pymunk's Python objects). If that private module is missing in
some pymunk version, the public API is used instead. On top of it, a whole push or turn and the
read after it run in one numba call that calls the same C functions by address
(``domains.mediated._ccall``), wherever a probe finds that bit-identical to the cffi path;
``benchmarks/bench_env.py`` measures both against bare loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from domains.mediated import _ccall

try:  # the same C functions as pymunk's public methods, without the wrapper overhead
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib

    # the actions' functions (those the compiled path calls too), then the scene builder's
    _BUILD = ("cpSpaceNew", "cpBodyNewStatic", "cpSegmentShapeNew", "cpCircleShapeNew",
              "cpPolyShapeNew", "cpGearJointNew", "cpShapePointQuery")  # fmt: skip
    _FAST = all(hasattr(_lib, name) for name in _ccall.FUNCTIONS + _BUILD)
    _PUSH_CALLS = (_lib.cpSpaceStep, _lib.cpBodyApplyForceAtWorldPoint, _lib.cpBodyLocalToWorld)
except ImportError:  # pragma: no cover - depends on the installed pymunk
    _lib = _ffi = None
    _FAST = False

_COMPILED = None  # the C function table once its probe passed, or False

# pymunk.Transform.identity(), as pymunk.Poly passes it
_IDENTITY = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)

__all__ = ["PhysicsConfig", "TablePhysics", "DISC", "HOOK"]

#: Body indices used by :meth:`TablePhysics.push`.
DISC = 0
HOOK = 1


@dataclass(frozen=True)
class PhysicsConfig:
    """Every number of the simulated table (SI units: m, kg, s).

    Attributes
    ----------
    dt : float
        Substep length [s].
    n_push : int
        Substeps during which the push force acts.
    n_settle : int
        Substeps without force that follow, so that the objects come to rest.
    linear_damping : float
        Viscous table friction [1/s]: every velocity decays as ``exp(-linear_damping * t)``.
        The default leaves ``exp(-30 * 0.05 * 5) = 5.5e-4`` of the peak speed after the settle
        phase (~4e-4 m/s after a full push).
    push_distance : float
        How far a push moves a free disc from rest [m]; the force magnitude is calibrated from it
        against the engine itself (:attr:`TablePhysics.push_force`).
    wall_half_size : float
        The walls are the square |x|, |y| <= wall_half_size [m].
    wall_thickness : float
        Thickness of the static walls [m]; much larger than any substep displacement.
    disc_radius : float
        The target object [m].
    hook_long, hook_short, hook_thickness : float
        The mediator: an L of a long arm (outer length ``hook_long``) and a short arm (outer length
        ``hook_short``) of width ``hook_thickness`` [m], one rigid body.
    density : float
        Areal density of the disc [kg/m^2]. Only mass ratios matter: the force is calibrated on
        the disc.
    hook_mass_ratio : float
        Hook mass over disc mass (mass spread uniformly over the L).
    hook_turn_friction : float
        Coulomb table friction against the hook's rotation [N m]: a pymunk ``GearJoint`` to the
        static body with ``max_bias = 0`` whose ``max_force`` is this torque (pymunk's tank
        example). It adds to the viscous friction, so that a slender hook does not spin far when
        pushed at an end, and a push nearly through its centre of mass does not turn it at all.
    collision_slop : float
        Allowed overlap [m] (pymunk's default 0.1 is far too large for these sizes).
    iterations : int
        Chipmunk solver iterations per substep.
    turn_angle : float
        How far a turn (:meth:`TablePhysics.turn`) rotates a free hook about the held point
        [rad], in (0, pi]; the torque is calibrated from it against the engine itself, per hook
        point (:attr:`TablePhysics.turn_torques`). Used only by worlds with turn actions.
    turn_substeps : int
        Each substep of a turn is split into this many engine steps, so that no hook point moves
        more than ~0.12 m per engine step even in a half turn (a point 1.5 m from the held one).
    """

    dt: float = 0.05
    n_push: int = 5
    n_settle: int = 5
    linear_damping: float = 30.0
    push_distance: float = 0.2
    wall_half_size: float = 4.0
    wall_thickness: float = 1.0
    disc_radius: float = 0.15
    hook_long: float = 1.5
    hook_short: float = 0.5
    hook_thickness: float = 0.1
    density: float = 10.0
    hook_mass_ratio: float = 1.0
    hook_turn_friction: float = 3.0
    collision_slop: float = 0.005
    iterations: int = 10
    turn_angle: float = math.pi
    turn_substeps: int = 8

    @property
    def disc_mass(self) -> float:
        """Disc mass [kg]."""
        return self.density * math.pi * self.disc_radius**2

    @property
    def hook_mass(self) -> float:
        """Hook mass [kg]."""
        return self.hook_mass_ratio * self.disc_mass

    def __post_init__(self):
        positive = (
            "dt",
            "linear_damping",
            "push_distance",
            "wall_half_size",
            "wall_thickness",
            "disc_radius",
            "hook_long",
            "hook_short",
            "hook_thickness",
            "density",
            "hook_mass_ratio",
        )
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise TypeError(
                    f"The '{name}' parameter of PhysicsConfig must be a float. "
                    f"Got {value!r} instead."
                )
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"The '{name}' parameter of PhysicsConfig must be a float in the range "
                    f"(0, inf). Got {value!r} instead."
                )
        if not (isinstance(self.hook_turn_friction, int | float) and self.hook_turn_friction >= 0):
            raise ValueError(
                "The 'hook_turn_friction' parameter of PhysicsConfig must be a float in the "
                f"range [0, inf). Got {self.hook_turn_friction!r} instead."
            )
        if not (
            isinstance(self.turn_angle, int | float)
            and not isinstance(self.turn_angle, bool)
            and 0.0 < self.turn_angle <= math.pi
        ):
            raise ValueError(
                "The 'turn_angle' parameter of PhysicsConfig must be a float in the range "
                f"(0, pi]. Got {self.turn_angle!r} instead."
            )
        for name, low in (("n_push", 1), ("n_settle", 0), ("iterations", 1),
                          ("turn_substeps", 1)):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(
                    f"The '{name}' parameter of PhysicsConfig must be an int in the range "
                    f"[{low}, inf). Got {value!r} instead."
                )
        if not (isinstance(self.collision_slop, int | float) and self.collision_slop >= 0):
            raise ValueError(
                "The 'collision_slop' parameter of PhysicsConfig must be a float in the range "
                f"[0, inf). Got {self.collision_slop!r} instead."
            )
        if self.hook_short <= self.hook_thickness or self.hook_long <= self.hook_thickness:
            raise ValueError(
                "The hook arms of PhysicsConfig must be longer than 'hook_thickness'. "
                f"Got hook_long={self.hook_long}, hook_short={self.hook_short}, "
                f"hook_thickness={self.hook_thickness} instead."
            )


class HookGeometry:
    """The L-shaped hook in its body frame, whose origin is the centre of mass.

    Before centring, the corner K sits at (0, 0), the long arm runs along +x to the end E and the
    short arm along +y to the tip H; both picking points on an arm lie on its centre line at the
    free end face. The two boxes do not overlap, so the mass is spread uniformly.
    """

    def __init__(self, long: float, short: float, thickness: float):
        half = 0.5 * thickness
        long_box = [(-half, -half), (long - half, -half), (long - half, half), (-half, half)]
        short_box = [(-half, half), (half, half), (half, short - half), (-half, short - half)]
        area_long = long * thickness
        area_short = (short - thickness) * thickness
        cx = (area_long * (0.5 * long - half) + area_short * 0.0) / (area_long + area_short)
        cy = (area_long * 0.0 + area_short * 0.5 * short) / (area_long + area_short)
        self.boxes = (
            [(x - cx, y - cy) for x, y in long_box],
            [(x - cx, y - cy) for x, y in short_box],
        )
        self.areas = (area_long, area_short)
        #: Local coordinates of hook_tip H, corner K, hook_end E (centre of mass at the origin).
        self.points = ((0.0 - cx, short - half - cy), (-cx, -cy), (long - half - cx, -cy))
        #: Capsules (segment end points, radius) that contain each box; used for placement.
        r = half * math.sqrt(2.0)
        self.capsules = (
            ((-half - cx, -cy), (long - half - cx, -cy), r),
            ((-cx, half - cy), (-cx, short - half - cy), r),
        )
        self.thickness = thickness

    def moment(self, mass: float) -> float:
        """Moment of inertia about the centre of mass of a uniform L of the given mass."""
        total = sum(self.areas)
        return sum(
            pymunk.moment_for_poly(mass * area / total, box)
            for area, box in zip(self.areas, self.boxes, strict=True)
        )


class TablePhysics:
    """A pymunk space holding the disc, the hook and the walls; pushes and reads them.

    Parameters
    ----------
    config : PhysicsConfig, optional
        All numbers of the world; the defaults are those of DOMAIN.md.
    fast : bool, default True
        Call Chipmunk through pymunk's cffi handle in the substep loop (bit-identical to the
        public API, 2-3x cheaper per call). ``False`` uses only pymunk's public methods.
    compiled : bool, default True
        With ``fast``, make each push and turn, and the read after it, in one numba call that
        calls the same Chipmunk functions directly (``domains.mediated._ccall``: no Python
        between the engine steps). Used only where a probe finds it bit-identical to the cffi
        path, once per process; elsewhere the cffi path runs.

    Notes
    -----
    :meth:`place` builds a fresh space every time (~30 us in fast mode, through the cffi handle;
    ~0.15 ms with pymunk's objects): a reused space keeps cached
    contact impulses and a spatial index shaped by its history, and would not replay
    bit-identically. For the same reason a pickled (or ``copy.deepcopy``-ed) ``TablePhysics``
    stores the episode's placement and the pushes made since, and its copy replays them in a
    fresh space: the engine is deterministic, so the copy continues bit-identically to the
    original (at the cost of up to one episode of pushes when it is made).

    Bodies: the disc's position is its centre D; the hook's position is its centre of mass, and
    its points H, K, E are given by :attr:`hook_geometry`. After :meth:`place`, ``space``,
    ``bodies`` (disc, hook) and ``shapes`` (the hook's two boxes) are pymunk objects with
    ``fast=False`` and Chipmunk handles (cffi pointers) in fast mode; the methods here work with
    either.

    Examples
    --------
    >>> physics = TablePhysics()
    >>> physics.place((1.0, 0.0), (-1.0, 0.0), 0.0)
    >>> physics.push(DISC, (0.0, 0.0), physics.push_force, 0.0)  # a free disc moves 0.2 m
    >>> round(physics.disc_position()[0], 2)
    1.2
    """

    def __init__(
        self, config: PhysicsConfig | None = None, *, fast: bool = True, compiled: bool = True
    ):
        self.config = config if config is not None else PhysicsConfig()
        self.fast = bool(fast) and _FAST
        self.compiled = bool(compiled) and self.fast
        self._table = None  # _ccall's function table, looked up by the first place()
        self._addr = None  # (space, static body, disc, hook) as integers, for self._table
        self.hook_geometry = HookGeometry(
            self.config.hook_long, self.config.hook_short, self.config.hook_thickness
        )
        self.hook_moment = self.hook_geometry.moment(self.config.hook_mass)
        self.disc_moment = pymunk.moment_for_circle(
            self.config.disc_mass, 0.0, self.config.disc_radius
        )
        self.space = None
        self._history = None  # [placement, pushes ...] of the episode, for copies
        self._vectors = _new_vectors() if self.fast else None
        self.push_force = self._calibrate_force()
        self._turn_torques = None  # calibrated on first use: worlds without turns never pay

    def __getstate__(self):
        # cffi handles cannot be pickled: keep the configuration and the episode's history.
        state = self.__dict__.copy()
        for name in ("space", "bodies", "shapes", "_handles", "_vectors"):
            state.pop(name, None)
        state["_addr"] = state["_table"] = None  # this process's addresses
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.space = None
        self._vectors = _new_vectors() if self.fast else None
        history, self._history = self._history, None
        if history is not None:  # replay the episode so far: the same space, bit for bit
            self.place(*history[0])
            for action in history[1:]:
                if action[0] == "turn":
                    self.turn(action[1], action[2])
                else:
                    self.push(*action)

    # -- building -------------------------------------------------------------------------
    def _scene(self, disc_xy, hook_xy, hook_angle, hook):
        """The scene, in the order it is built and added: space settings, walls (segments
        of the static body), the disc, then the hook and its turn friction."""
        cfg = self.config
        w, r = cfg.wall_half_size, 0.5 * cfg.wall_thickness
        c = w + r
        walls = (
            ((-c - r, -c), (c + r, -c), r),
            ((c, -c - r), (c, c + r), r),
            ((c + r, c), (-c - r, c), r),
            ((-c, c + r), (-c, -c - r), r),
        )
        disc = (cfg.disc_mass, self.disc_moment, disc_xy, cfg.disc_radius)
        hook = (cfg.hook_mass, self.hook_moment, hook_xy, hook_angle,
                self.hook_geometry.boxes) if hook else None  # fmt: skip
        turn = cfg.hook_turn_friction if hook and cfg.hook_turn_friction > 0 else None
        return math.exp(-cfg.linear_damping), walls, disc, hook, turn

    def _build(self, disc_xy, hook_xy, hook_angle, *, hook=True):
        """The scene with pymunk's public API: (space, bodies, shapes) of pymunk objects."""
        cfg = self.config
        damping, walls, (m, moment, xy, radius), hook, turn = self._scene(
            disc_xy, hook_xy, hook_angle, hook
        )
        space = pymunk.Space(threaded=False)
        space.gravity = (0.0, 0.0)
        space.damping = damping
        space.collision_slop = cfg.collision_slop
        space.iterations = cfg.iterations
        static = space.static_body
        walls = [pymunk.Segment(static, a, b, r) for a, b, r in walls]
        disc = pymunk.Body(m, moment)
        disc.position = xy
        disc_shape = pymunk.Circle(disc, radius)
        space.add(*walls, disc, disc_shape)
        bodies = [disc]
        shapes = [disc_shape]
        if hook is not None:
            m, moment, xy, angle, boxes = hook
            body = pymunk.Body(m, moment)
            body.angle = angle  # angle before position: pymunk rotates about the cog
            body.position = xy
            boxes = [pymunk.Poly(body, box, radius=0.0) for box in boxes]
            space.add(body, *boxes)
            if turn is not None:
                joint = pymunk.GearJoint(static, body, 0.0, 1.0)
                joint.max_bias = 0.0  # friction only resists motion, never corrects position
                joint.max_force = turn
                space.add(joint)
            bodies.append(body)
            shapes.extend(boxes)
        return space, bodies, shapes

    def _build_raw(self, disc_xy, hook_xy, hook_angle, *, hook=True):
        """The same scene through the cffi handle: the very calls, in the very order, that
        pymunk's constructors and ``Space.add`` make (bodies before shapes), without their
        Python objects (~10x cheaper). Returns a :class:`_RawScene`."""
        cfg = self.config
        damping, walls, (m, moment, xy, radius), hook, turn = self._scene(
            disc_xy, hook_xy, hook_angle, hook
        )
        lib = _lib
        scene = _RawScene(lib.cpSpaceNew())
        space = scene.space
        lib.cpSpaceSetGravity(space, (0.0, 0.0))
        lib.cpSpaceSetDamping(space, damping)
        lib.cpSpaceSetCollisionSlop(space, cfg.collision_slop)
        lib.cpSpaceSetIterations(space, cfg.iterations)
        static = scene.static = scene.body(lib.cpBodyNewStatic())
        lib.cpSpaceAddBody(space, static)
        walls = [scene.shape(lib.cpSegmentShapeNew(static, a, b, r)) for a, b, r in walls]
        disc = scene.body(lib.cpBodyNew(m, moment))
        lib.cpBodySetPosition(disc, xy)
        disc_shape = scene.shape(lib.cpCircleShapeNew(disc, radius, (0.0, 0.0)))
        lib.cpSpaceAddBody(space, disc)
        for shape in walls + [disc_shape]:
            lib.cpSpaceAddShape(space, shape)
        scene.dynamic.append(disc)
        scene.hook_shapes = []
        if hook is not None:
            m, moment, xy, angle, boxes = hook
            body = scene.body(lib.cpBodyNew(m, moment))
            lib.cpBodySetAngle(body, angle)
            lib.cpBodySetPosition(body, xy)
            boxes = [scene.shape(lib.cpPolyShapeNew(body, len(box), box, _IDENTITY, 0.0))
                     for box in boxes]  # fmt: skip
            lib.cpSpaceAddBody(space, body)
            for shape in boxes:
                lib.cpSpaceAddShape(space, shape)
            if turn is not None:
                joint = scene.constraint(lib.cpGearJointNew(static, body, 0.0, 1.0))
                lib.cpConstraintSetMaxBias(joint, 0.0)
                lib.cpConstraintSetMaxForce(joint, turn)
                lib.cpSpaceAddConstraint(space, joint)
            scene.dynamic.append(body)
            scene.hook_shapes = boxes
        return scene

    def _calibrate_force(self) -> float:
        # The engine's own integrator (positions before velocities, damping per substep) decides
        # how far a unit force carries a free disc; the displacement is linear in the force.
        self._set_scene((0.0, 0.0), None, 0.0, hook=False)
        self._run(self.bodies[0], (0.0, 0.0), 1.0, 0.0)
        moved = self.disc_position()[0]
        self.space = self.bodies = self.shapes = self._addr = None
        return self.config.push_distance / moved

    def _set_scene(self, disc_xy, hook_xy, hook_angle, *, hook=True):
        self._addr = None
        if self.fast:
            scene = self._build_raw(disc_xy, hook_xy, hook_angle, hook=hook)
            # fast: the cpSpace / cpBody / hook cpShape handles stand in for pymunk's objects
            self.space, self.bodies, self.shapes = scene, scene.dynamic, scene.hook_shapes
            if self.compiled and hook:
                if self._table is None:
                    self._table = _compiled_table()
                if self._table is not None:
                    handles = (scene.space, scene.static, *scene.dynamic)
                    self._addr = tuple(_ccall.address(_ffi, h) for h in handles)
        else:
            self.space, self.bodies, self.shapes = self._build(
                disc_xy, hook_xy, hook_angle, hook=hook
            )
            self.shapes = self.shapes[1:]
        self._handles = self.bodies if self.fast else [b._body for b in self.bodies]

    @property
    def turn_torques(self) -> tuple[float, float, float]:
        """The torques [N m] that turn a free hook held at H, K, E by ``turn_angle``.

        Found by the secant method on the engine itself (the hook alone, the disc parked in a
        far corner); the friction makes the angle slightly nonlinear in the torque, so a few
        iterations are needed. Computed once, on the first turn."""
        if self._turn_torques is None:
            probe = TablePhysics(self.config, fast=self.fast)  # leaves this episode untouched
            self._turn_torques = tuple(probe._calibrate_turn(p) for p in self.hook_geometry.points)
        return self._turn_torques

    def _calibrate_turn(self, local_point) -> float:
        target = self.config.turn_angle
        corner = self.config.wall_half_size - 2.0 * self.config.disc_radius

        def angle_for(torque):
            self.place((corner, corner), (0.0, 0.0), 0.0)
            self._turn(local_point, torque)
            return self.hook_pose()[2]

        t0, t1 = 10.0, 100.0
        a0, a1 = angle_for(t0), angle_for(t1)
        for _ in range(20):
            if abs(a1 - target) < 1e-12 or a1 == a0:
                break
            t0, a0, t1 = t1, a1, t1 + (target - a1) * (t1 - t0) / (a1 - a0)
            a1 = angle_for(t1)
        self.space = self.bodies = self.shapes = self._addr = None
        return t1

    def place(self, disc_xy, hook_xy, hook_angle, disc_angle=0.0) -> None:
        """Start afresh: disc centre at ``disc_xy``, hook centre of mass at ``hook_xy`` with
        angle ``hook_angle`` [rad], everything at rest, in a newly built space."""
        self._set_scene(
            (float(disc_xy[0]), float(disc_xy[1])),
            (float(hook_xy[0]), float(hook_xy[1])),
            float(hook_angle),
        )
        if disc_angle:
            if self.fast:
                _lib.cpBodySetAngle(self._handles[0], float(disc_angle))
            else:
                self.bodies[0].angle = float(disc_angle)
        self._history = [(disc_xy, hook_xy, hook_angle, disc_angle)]

    # -- acting ---------------------------------------------------------------------------
    def _run(self, body, local_point, fx, fy):
        cfg = self.config
        dt = cfg.dt
        if self.fast:
            step, apply, to_world = _PUSH_CALLS
            space = self.space.space
            # cffi structs filled in place: cheaper to pass than tuples converted on every call.
            force, point, _ = self._vectors
            force.x, force.y = fx, fy
            point.x, point.y = local_point
            # Forces are cleared by every step, so the push is re-applied each substep.
            for _ in range(cfg.n_push):
                apply(body, force, to_world(body, point))
                step(space, dt)
            for _ in range(cfg.n_settle):
                step(space, dt)
        else:
            space = self.space
            for _ in range(cfg.n_push):
                body.apply_force_at_world_point((fx, fy), body.local_to_world(local_point))
                space.step(dt)
            for _ in range(cfg.n_settle):
                space.step(dt)

    def _turn(self, local_point, torque):
        cfg = self.config
        h = cfg.dt / cfg.turn_substeps
        n_push, n_settle = cfg.n_push * cfg.turn_substeps, cfg.n_settle * cfg.turn_substeps
        # The held point: a pivot to the static body at the point's current place. Its drift
        # correction acts only while the torque does; in the settle phase it would leave a
        # correcting velocity behind (~0.04 m/s), so it is switched off there.
        if self.fast:
            lib, scene, body = _lib, self.space, self.bodies[1]
            space = scene.space
            anchor = lib.cpBodyLocalToWorld(body, tuple(local_point))
            pin = lib.cpPivotJointNew2(scene.static, body, anchor, tuple(local_point))
            lib.cpSpaceAddConstraint(space, pin)
            step, set_torque = lib.cpSpaceStep, lib.cpBodySetTorque
            for _ in range(n_push):  # torques are cleared by every step, like forces
                set_torque(body, torque)
                step(space, h)
            lib.cpConstraintSetMaxBias(pin, 0.0)
            for _ in range(n_settle):
                step(space, h)
            lib.cpSpaceRemoveConstraint(space, pin)
            lib.cpConstraintFree(pin)
            return
        space, body = self.space, self.bodies[1]
        pin = pymunk.PivotJoint(space.static_body, body, body.local_to_world(local_point),
                                local_point)  # fmt: skip
        space.add(pin)
        for _ in range(n_push):
            body.torque = torque
            space.step(h)
        pin.max_bias = 0.0
        for _ in range(n_settle):
            space.step(h)
        space.remove(pin)

    def turn(self, point_index: int, sign: float) -> None:
        """One turn action: hold hook point ``point_index`` (0 H, 1 K, 2 E) where it is and
        apply ``sign`` times its calibrated torque (:attr:`turn_torques`; ``sign`` +1 turns
        counter-clockwise) for ``n_push`` substeps, then ``n_settle`` without, each split into
        ``turn_substeps`` engine steps; then let go. A free hook turns by ``turn_angle`` and the
        held point drifts by at most ~4.5 cm (a half turn); a disc in the way is swept along."""
        self.turn_read(point_index, sign)

    def turn_read(self, point_index: int, sign: float) -> tuple[float, float, float, float, float]:
        """:meth:`turn`, then :meth:`read` (in one compiled call where available)."""
        local = self.hook_geometry.points[point_index]
        torque = sign * self.turn_torques[point_index]
        self._history.append(("turn", point_index, sign))
        if self._addr is None:
            self._turn(local, torque)
            return self.read()
        cfg = self.config
        n = cfg.turn_substeps
        space, static, disc, hook = self._addr
        return _ccall.turn(self._table, space, static, disc, hook, local[0], local[1], torque,
                           cfg.n_push * n, cfg.n_settle * n, cfg.dt / n)  # fmt: skip

    def push(self, body_index: int, local_point, fx: float, fy: float) -> None:
        """One action: the force (fx, fy) [N], fixed in the world, at ``local_point`` (body
        frame) of body ``DISC`` or ``HOOK`` for ``n_push`` substeps, then ``n_settle`` without."""
        self.push_read(body_index, local_point, fx, fy)

    def push_read(self, body_index: int, local_point, fx: float, fy: float):
        """:meth:`push`, then :meth:`read` (in one compiled call where available)."""
        self._history.append((body_index, local_point, fx, fy))
        if self._addr is None:
            self._run(self.bodies[body_index], local_point, fx, fy)
            return self.read()
        cfg = self.config
        space, _, disc, hook = self._addr
        return _ccall.push(self._table, space, disc, hook, hook if body_index else disc,
                           local_point[0], local_point[1], fx, fy, cfg.n_push, cfg.n_settle,
                           cfg.dt)  # fmt: skip

    # -- reading --------------------------------------------------------------------------
    def read(self) -> tuple[float, float, float, float, float]:
        """Disc centre, hook centre of mass and hook angle in one call: (dx, dy, hx, hy, angle)."""
        if self.fast:
            disc, hook = self._handles
            get = _lib.cpBodyGetPosition
            d = get(disc)
            h = get(hook)
            return d.x, d.y, h.x, h.y, _lib.cpBodyGetAngle(hook)
        disc, hook = self.bodies
        d, h = disc.position, hook.position
        return d.x, d.y, h.x, h.y, hook.angle

    def disc_position(self) -> tuple[float, float]:
        """Disc centre D [m]."""
        if self.fast:
            p = _lib.cpBodyGetPosition(self._handles[0])
            return p.x, p.y
        p = self.bodies[0].position
        return p.x, p.y

    def hook_pose(self) -> tuple[float, float, float]:
        """Hook centre of mass [m] and angle [rad]."""
        if self.fast:
            h = self._handles[1]
            p = _lib.cpBodyGetPosition(h)
            return p.x, p.y, _lib.cpBodyGetAngle(h)
        b = self.bodies[1]
        return b.position.x, b.position.y, b.angle

    def disc_angle(self) -> float:
        """Disc orientation [rad] (it turns only through contacts)."""
        if self.fast:
            return _lib.cpBodyGetAngle(self._handles[0])
        return self.bodies[0].angle

    def max_point_speed(self) -> float:
        """Largest speed [m/s] of any point of either body (translation plus rotation at the
        body's farthest point)."""
        cfg = self.config
        reach = (cfg.disc_radius, cfg.hook_long)  # hook_long bounds every hook point's lever
        speed = 0.0
        for body, lever in zip(self.bodies, reach, strict=False):
            if self.fast:
                v, w = _lib.cpBodyGetVelocity(body), _lib.cpBodyGetAngularVelocity(body)
            else:
                v, w = body.velocity, body.angular_velocity
            speed = max(speed, math.hypot(v.x, v.y) + abs(w) * lever)
        return speed

    def overlap(self) -> float:
        """Deepest penetration [m] between the disc and the hook (0 if they do not touch)."""
        radius = self.config.disc_radius
        # Circle against polygon: the depth is the radius minus the centre's signed distance.
        if self.fast:
            centre, info = _lib.cpBodyGetPosition(self._handles[0]), _ffi.new("cpPointQueryInfo *")
            depths = [radius - _lib.cpShapePointQuery(box, centre, info) for box in self.shapes]
        else:
            centre = self.bodies[0].position
            depths = [radius - box.point_query(centre).distance for box in self.shapes]
        return max([0.0] + depths)

    def hook_extent(self) -> float:
        """Largest |x| or |y| [m] of the hook's bounding boxes (the walls are at
        ``wall_half_size``)."""
        if self.fast:
            bbs = [_lib.cpShapeGetBB(box) for box in self.shapes]
            return max(max(abs(b.l), abs(b.b), abs(b.r), abs(b.t)) for b in bbs)
        return max(abs(c) for box in self.shapes for c in box.bb[:])

    def set_pose(self, disc_xy, hook_xy, hook_angle) -> None:
        """Move both bodies to a configuration at rest in the current space (for planners that
        try actions on a model; unlike :meth:`place` this keeps the space and its history)."""
        disc, hook = self.bodies
        if self.fast:
            lib, space = _lib, self.space.space
            lib.cpBodySetAngle(disc, 0.0)
            lib.cpBodySetPosition(disc, tuple(disc_xy))
            lib.cpBodySetVelocity(disc, (0.0, 0.0))
            lib.cpBodySetAngularVelocity(disc, 0.0)
            lib.cpBodySetAngle(hook, hook_angle)
            lib.cpBodySetPosition(hook, tuple(hook_xy))
            lib.cpBodySetVelocity(hook, (0.0, 0.0))
            lib.cpBodySetAngularVelocity(hook, 0.0)
            lib.cpSpaceReindexShapesForBody(space, disc)
            lib.cpSpaceReindexShapesForBody(space, hook)
            return
        disc.angle = 0.0
        disc.position = tuple(disc_xy)
        disc.velocity = (0.0, 0.0)
        disc.angular_velocity = 0.0
        hook.angle = hook_angle
        hook.position = tuple(hook_xy)
        hook.velocity = (0.0, 0.0)
        hook.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(disc)
        self.space.reindex_shapes_for_body(hook)


def _compiled_table():
    """The C function table of ``_ccall``, if its push and turn are bit-identical to the cffi
    path on a probe (checked once per process); else None."""
    global _COMPILED
    if _COMPILED is None:
        _COMPILED = False  # also while probing: the probe's own objects use the cffi path
        table = _ccall.table(_ffi, _lib) if _FAST else None
        if table is not None and _probe(table):
            _COMPILED = table
    return None if _COMPILED is False else _COMPILED


def _probe(table) -> bool:
    # Pushes of both bodies at several points, hook-disc contacts and turns about each point.
    reference = TablePhysics(fast=True, compiled=False)
    compiled = TablePhysics(fast=True, compiled=False)
    compiled.compiled, compiled._table = True, table
    reference._turn_torques = compiled._turn_torques = (40.0, 60.0, 80.0)  # any will do
    f = reference.push_force
    actions = [(DISC, (0.0, 0.0), -f, 0.3 * f), (HOOK, reference.hook_geometry.points[2], 0.0, f),
               (HOOK, reference.hook_geometry.points[0], -0.7 * f, -0.7 * f), ("turn", 1, 1.0),
               (DISC, (0.0, 0.0), -f, 0.0), ("turn", 0, -1.0), ("turn", 2, 1.0)]  # fmt: skip
    for physics in (reference, compiled):
        physics.place((0.6, 0.2), (-0.4, 0.0), 0.4)
    for action in actions:
        if action[0] == "turn":
            reference.turn(*action[1:])
            state = compiled.turn_read(*action[1:])
        else:
            reference.push(*action)
            state = compiled.push_read(*action)
        if state != reference.read() or compiled.read() != state:
            return False
    return compiled.max_point_speed() == reference.max_point_speed()


def _new_vectors():
    # Two cpVect structs (force, point) and the array that owns them (kept alive with them).
    pair = _ffi.new("cpVect[2]")
    return pair[0], pair[1], pair


class _RawScene:
    """Chipmunk objects made through the cffi handle, freed together when the scene is dropped
    (the space first: destroying it touches its bodies)."""

    def __init__(self, space):
        self.space = space
        self.bodies, self.shapes, self.constraints = [], [], []
        self.dynamic, self.hook_shapes = [], []

    def body(self, handle):
        self.bodies.append(handle)
        return handle

    def shape(self, handle):
        self.shapes.append(handle)
        return handle

    def constraint(self, handle):
        self.constraints.append(handle)
        return handle

    def __del__(self):
        lib = _lib
        if lib is None:  # pragma: no cover - interpreter shutdown
            return
        lib.cpSpaceFree(self.space)
        for shape in self.shapes:
            lib.cpShapeFree(shape)
        for joint in self.constraints:
            lib.cpConstraintFree(joint)
        for body in self.bodies:
            lib.cpBodyFree(body)
