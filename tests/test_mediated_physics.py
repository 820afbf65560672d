"""The table physics: calibration, rest after every action, walls, no interpenetration, no NaN."""

import math

import numpy as np
import pytest

from domains.mediated import SCENARIOS, MediatedInteractionEnv, PhysicsConfig, TablePhysics
from domains.mediated.physics import DISC, HOOK


def test_a_free_disc_moves_the_push_distance_and_stops():
    for distance in (0.1, 0.2, 0.35):
        physics = TablePhysics(PhysicsConfig(push_distance=distance))
        physics.place((-1.0, 1.0), (2.0, -2.0), 0.3)
        physics.push(DISC, (0.0, 0.0), 0.0, -physics.push_force)
        x, y = physics.disc_position()
        assert x == pytest.approx(-1.0, abs=1e-12)
        assert y == pytest.approx(1.0 - distance, rel=1e-9)
        assert physics.max_point_speed() < 1e-2


def test_fast_and_public_paths_are_bit_identical():
    rng = np.random.default_rng(3)
    runs = []
    for fast in (True, False):
        physics = TablePhysics(fast=fast)
        physics.place((0.3, 0.0), (-0.2, -0.4), 0.5)
        trace = []
        for body, point, angle in zip(
            rng.integers(0, 2, 200), rng.integers(0, 3, 200), rng.uniform(0, 6.3, 200), strict=True
        ):
            local = (0.0, 0.0) if body == DISC else physics.hook_geometry.points[point]
            f = physics.push_force
            physics.push(int(body), local, f * math.cos(angle), f * math.sin(angle))
            trace.append(physics.disc_position() + physics.hook_pose())
        runs.append(np.array(trace))
        rng = np.random.default_rng(3)
    assert runs[0].tobytes() == runs[1].tobytes()


def _random_actions(physics, rng, n):
    """Pushes of both bodies at random points and directions and, for v2, turns."""
    f = physics.push_force
    for _ in range(n):
        if rng.uniform() < 0.25:
            yield ("turn", int(rng.integers(0, 3)), float(rng.choice((-1.0, 1.0))))
            continue
        body, angle = int(rng.integers(0, 2)), rng.uniform(0, 2 * math.pi)
        local = (0.0, 0.0) if body == DISC else physics.hook_geometry.points[rng.integers(0, 3)]
        yield (body, local, f * math.cos(angle), f * math.sin(angle))


def test_compiled_actions_equal_the_cffi_path_bit_for_bit():
    # The compiled push and turn call the same C functions: every body, every action, exactly.
    physics = {c: TablePhysics(fast=True, compiled=c) for c in (True, False)}
    placements = [((0.3, 0.0), (-0.2, -0.4), 0.5), ((0.5, 0.5), (0.0, 0.0), 2.0),
                  ((-3.6, 3.6), (-3.0, 3.2), -1.0)]  # fmt: skip
    for placement in placements:
        for p in physics.values():
            p.place(*placement)
        assert physics[True]._addr is not None and physics[False]._addr is None
        for action in _random_actions(physics[False], np.random.default_rng(7), 60):
            if action[0] == "turn":
                states = [p.turn_read(*action[1:]) for p in physics.values()]
            else:
                states = [p.push_read(*action) for p in physics.values()]
            assert states[0] == states[1] == physics[False].read()
            assert physics[True].max_point_speed() == physics[False].max_point_speed()


def test_compiled_physics_copies_continue_bit_for_bit():
    import copy
    import pickle

    physics = TablePhysics()
    physics.place((0.3, 0.0), (-0.2, -0.4), 0.5)
    actions = list(_random_actions(physics, np.random.default_rng(1), 20))
    for action in actions[:10]:
        physics.push(*action) if action[0] != "turn" else physics.turn(*action[1:])
    clones = [copy.deepcopy(physics), pickle.loads(pickle.dumps(physics))]
    for p in [physics] + clones:
        for action in actions[10:]:
            p.push(*action) if action[0] != "turn" else p.turn(*action[1:])
    assert all(c._addr is not None and c._addr != physics._addr for c in clones)
    assert clones[0].read() == clones[1].read() == physics.read()


def test_compiled_path_falls_back_where_its_probe_fails(monkeypatch):
    from domains.mediated import physics as module

    monkeypatch.setattr(module, "_COMPILED", None)
    monkeypatch.setattr(module, "_probe", lambda table: False)
    fallback = TablePhysics()
    fallback.place((0.3, 0.0), (-0.2, -0.4), 0.5)
    assert fallback._addr is None  # the cffi path
    monkeypatch.setattr(module, "_COMPILED", None)
    monkeypatch.setattr(module._ccall, "_supported_platform", lambda: False)
    assert module._ccall.table(module._ffi, module._lib) is None
    reference = TablePhysics(compiled=False)
    for p in (fallback, reference):
        p.place((0.3, 0.0), (-0.2, -0.4), 0.5)
    assert fallback.push_read(DISC, (0.0, 0.0), 1.0, 2.0) == reference.push_read(
        DISC, (0.0, 0.0), 1.0, 2.0
    )


def test_the_probe_passes_here():
    # On the platforms CI runs on the compiled path must be in use, not silently off.
    from domains.mediated import physics as module

    if module._ccall._supported_platform():
        assert module._compiled_table() is not None


def test_hook_cannot_be_pushed_through_the_wall_or_the_disc():
    physics = TablePhysics()
    physics.place((0.0, -3.5), (0.0, -3.0), 0.0)
    for _ in range(60):  # the hook pressed down on the disc pressed on the wall
        physics.push(HOOK, physics.hook_geometry.points[1], 0.0, -physics.push_force)
    x, y = physics.disc_position()
    assert y >= -4.0 + 0.15 - 0.01
    assert physics.overlap() < 0.03
    hx, hy, _ = physics.hook_pose()
    assert hy > y


def test_hook_geometry():
    physics = TablePhysics()
    tip, corner, end = physics.hook_geometry.points
    assert math.dist(corner, end) == pytest.approx(1.45)  # outer length 1.5, centre line
    assert math.dist(corner, tip) == pytest.approx(0.45)
    assert physics.config.disc_mass == pytest.approx(10.0 * math.pi * 0.15**2)
    assert physics.config.hook_mass == physics.config.disc_mass  # hook_mass_ratio = 1


def test_turn_friction_limits_the_hooks_spin():
    turns = []
    for friction in (0.0, 3.0):
        physics = TablePhysics(PhysicsConfig(hook_turn_friction=friction))
        physics.place((3.0, 3.0), (0.0, 0.0), 0.0)
        end = physics.hook_geometry.points[2]
        physics.push(HOOK, end, 0.0, physics.push_force)  # sideways at the long arm's end
        x, y, angle = physics.hook_pose()
        assert math.hypot(x, y) == pytest.approx(0.2, rel=1e-6)  # translation is viscous only
        turns.append(angle)
        physics.place((3.0, 3.0), (0.0, 0.0), 0.0)
        physics.push(HOOK, end, -physics.push_force, 0.0)  # along the arm: little torque
        assert abs(physics.hook_pose()[2]) < (0.05 if friction == 0 else 1e-12)
    assert 0.0 < turns[1] < 0.7 * turns[0]


def test_config_validation():
    with pytest.raises(ValueError, match="'dt' parameter of PhysicsConfig"):
        PhysicsConfig(dt=0.0)
    with pytest.raises(TypeError, match="'density'"):
        PhysicsConfig(density="heavy")
    with pytest.raises(ValueError, match="longer than 'hook_thickness'"):
        PhysicsConfig(hook_short=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("world", ["v1", "v2"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_random_walk_keeps_the_physics_right(scenario, world):
    """10^5 random actions: at rest after each, inside the walls, no overlap, no NaN (in v2
    also after its turns, of which there are thousands)."""
    env = MediatedInteractionEnv(frame="fixpoint_fixpoint", scenario=scenario, world=world)
    turns = 0
    env.reset(seed=2024)
    physics = env.physics
    limit = physics.config.wall_half_size
    actions = np.random.default_rng(2024).integers(0, 17, size=100_000).tolist()
    worst_speed = worst_overlap = worst_disc = worst_hook = 0.0
    for i, a in enumerate(actions):
        obs, _, terminated, truncated, info = env.step(a)
        if info["executed_action"] != 0 and info["pick"] != "center":
            worst_speed = max(worst_speed, physics.max_point_speed())
            turns += env.action_kind(info["executed_action"]) == "hook_turn"
        if i % 7 == 0:  # the shape queries cost more than a step
            worst_overlap = max(worst_overlap, physics.overlap())
            worst_hook = max(worst_hook, physics.hook_extent())
        worst_disc = max(worst_disc, abs(info["disc_position"]).max())
        assert np.isfinite(obs).all()
        if terminated or truncated:
            env.reset()
    assert (turns > 1000) if world == "v2" else (turns == 0)
    assert worst_speed < 1e-2
    assert worst_disc <= limit - physics.config.disc_radius + 0.01
    assert worst_hook <= limit + 0.01
    assert worst_overlap < 0.05


@pytest.mark.parametrize("world", ["v1", "v2"])
def test_no_engine_step_overlaps_deep_enough_to_pass_through(world):
    """Within actions too (pushes, and the turns of v2): after every engine step the disc is
    nowhere near crossing the hook's arm."""
    env = MediatedInteractionEnv(frame="world", scenario="single", world=world,
                                 fast_physics=False)  # fmt: skip
    physics = env.physics
    deepest = [0.0]
    place = physics.place

    def place_and_watch(*args):
        place(*args)
        space = physics.space
        step = space.step

        def watched_step(dt):
            step(dt)
            deepest[0] = max(deepest[0], physics.overlap())

        space.step = watched_step

    physics.place = place_and_watch
    env.reset(seed=8)
    for a in np.random.default_rng(8).integers(0, 17, size=4000).tolist():
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    # Passing through takes disc radius + half the arm width = 0.2 m of overlap.
    assert 0.0 < deepest[0] < 0.12
