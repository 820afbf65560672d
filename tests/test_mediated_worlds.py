"""The world presets v1 and v2 of the mediated-interaction domain and the turn actions of v2."""

import hashlib
import math

import gymnasium
import numpy as np
import pytest

import domains.mediated  # noqa: F401  (registers the Gymnasium id)
from domains.mediated import N_ACTIONS, MediatedInteractionEnv, PhysicsConfig
from domains.mediated.env import WORLDS
from domains.mediated.physics import TablePhysics

# sha256 of the observations, disc positions and hook points of 600 random actions (seed 2017,
# actions from default_rng(12)), recorded with the code before issue 12 (commit 57ae47a), whose
# world is today's v1: v1 must replay them bit for bit.
V1_DIGESTS = {
    ("world", "single"): "b7a019cb0e5582d0b7705ce8b41ecc87602f498e9b9fb20beb33f795d8e4482e",
    ("world", "mediated"): "e8b2d57dbb6ad834f40f7343a6b057b6285021b8eb2cbb0684a44c7c4f39eee3",
    ("world", "mixed"): "2665cff4739a18196f910b39db8ea852750307d70832721abcc862bd93cf7b4a",
    (
        "disc_hook_goal",
        "single",
    ): "bb377e2f39ac080bfc046f0bfd81008b4dd3b7f7b4fba34b202900f22239cc6e",
    (
        "disc_hook_goal",
        "mediated",
    ): "9420b59428117df21fca6c489bfc0dff4382ae1477d29cc9c0e102b17524a7df",
    ("disc_hook_goal", "mixed"): "39e0221666204acb2c0e9381275c1338ba275730da7b4cd0d7e0a8ed8c2a38c8",
    (
        "goal_hook_fixpoint",
        "single",
    ): "6048b07f98eb360b548763be75ee01215fb9619ad8330498d5890bb2147c2085",
    (
        "goal_hook_fixpoint",
        "mediated",
    ): "a94c881a4ce72373d2f94af447d81bfb24e239d639bba145d001d2d8d4f1d13a",
    (
        "goal_hook_fixpoint",
        "mixed",
    ): "6082ddb847beb8b062d811279e90b588e587e383b95627fe0203be9284237c7e",
}


# The same digests of world v2, recorded at the commit that froze it (issue 12): nothing after
# the freeze may change v2.
V2_DIGESTS = {
    ("world", "single"): "a8d86ed5b6df3f3bdde76fa22f3405724a95a09992d16f48c6bc88f9e7dd613e",
    ("world", "mediated"): "1558938b3763d13873742886db62de45345ceb3e93930da4517058730eaf8d10",
    ("world", "mixed"): "85b43fbce27744e34292ed39e4f48e2afedc369c1ed4373e3ad82468180ee553",
    (
        "disc_hook_goal",
        "single",
    ): "cf60f3923eb9387d0ca21d456e9329d98910180fa0985639372f5f431387210f",
    (
        "disc_hook_goal",
        "mediated",
    ): "470d5646075b0e43b3b689e58b58e0f8ef44147f5e8b3e40775936a010b38d2c",
    ("disc_hook_goal", "mixed"): "1a0b6bef16167b08f216fc493fc9592148f57070e748c06bb5185e0baba78760",
    (
        "goal_hook_fixpoint",
        "single",
    ): "90103ec8aaf45603da92f2bfbb21c80c82f5102007ccfb3f1d371a55452af862",
    (
        "goal_hook_fixpoint",
        "mediated",
    ): "38820ad599f08a4420927d761689ff965ee980777c55691aeda15a7109a9278d",
    (
        "goal_hook_fixpoint",
        "mixed",
    ): "3c09ff5da9316a1b6061f006f73eb3355bc97cd1ee25d2381bf2945d174db903",
}


def _world_point(physics, local):
    x, y, angle = physics.hook_pose()
    c, s = math.cos(angle), math.sin(angle)
    return x + c * local[0] - s * local[1], y + s * local[0] + c * local[1]


def _digest(env):
    h = hashlib.sha256()
    obs, _ = env.reset(seed=2017)
    h.update(obs.tobytes())
    for a in np.random.default_rng(12).integers(17, size=600).tolist():
        obs, _, terminated, truncated, info = env.step(a)
        h.update(obs.tobytes())
        h.update(info["disc_position"].tobytes())
        h.update(info["hook_points"].tobytes())
        if terminated or truncated:
            h.update(env.reset()[0].tobytes())
    return h.hexdigest()


@pytest.mark.parametrize(("frame", "scenario"), list(V1_DIGESTS))
def test_v1_replays_the_world_of_before_bit_for_bit(frame, scenario):
    env = MediatedInteractionEnv(frame=frame, scenario=scenario, world="v1")
    assert _digest(env) == V1_DIGESTS[frame, scenario]


@pytest.mark.parametrize(("frame", "scenario"), list(V2_DIGESTS))
def test_v2_replays_the_frozen_world_bit_for_bit(frame, scenario):
    env = MediatedInteractionEnv(frame=frame, scenario=scenario, world="v2")
    assert _digest(env) == V2_DIGESTS[frame, scenario]


def test_v2_is_the_default_and_differs_from_v1():
    env = MediatedInteractionEnv(frame="world", scenario="mediated")
    assert env.world == "v2" and env.turn_picks == ("hook_end",) and env.mediated_band == 0.5
    assert _digest(env) != V1_DIGESTS["world", "mediated"]
    assert MediatedInteractionEnv(world="v1").turn_picks == ()
    assert MediatedInteractionEnv(world="v1").mediated_band == 1.0


def test_presets_are_frozen_and_every_value_can_be_overridden():
    with pytest.raises(TypeError):
        WORLDS["v2"]["turn_angle"] = 1.0  # type: ignore[index]
    with pytest.raises(TypeError):
        WORLDS["v3"] = {}  # type: ignore[index]
    assert set(WORLDS) == {"v1", "v2"}
    assert set(WORLDS["v1"]) == set(WORLDS["v2"])
    env = MediatedInteractionEnv(world="v1", turn_picks=("hook_end",), turn_angle=1.0)
    assert env.turn_picks == ("hook_end",) and env.physics.config.turn_angle == 1.0
    env = MediatedInteractionEnv(world="v2", turn_picks=())
    assert env.turn_picks == () and env.action_kind(15) == "hook_push"
    # v2 with v1's band and without turns is v1: these are the only differences.
    off = MediatedInteractionEnv(
        frame="world", scenario="mediated", world="v2", turn_picks=(), mediated_band=1.0
    )
    assert _digest(off) == V1_DIGESTS["world", "mediated"]


def test_gymnasium_make_takes_world():
    made = gymnasium.make("infocontrol/MediatedInteraction-v0", world="v1", frame="world",
                          scenario="mediated")  # fmt: skip
    assert made.unwrapped.world == "v1"
    assert _digest(made) == V1_DIGESTS["world", "mediated"]
    assert gymnasium.make("infocontrol/MediatedInteraction-v0").unwrapped.world == "v2"


def test_the_frame_defines_at_least_12_of_the_16_push_actions():
    for world in WORLDS:
        env = MediatedInteractionEnv(world=world)
        kinds = [env.action_kind(a) for a in range(N_ACTIONS)]
        assert kinds[0] == "rest"
        assert sum(k in ("disc_push", "hook_push") for k in kinds) >= 12
    kinds = [MediatedInteractionEnv(world="v2").action_kind(a) for a in range(N_ACTIONS)]
    assert [a for a, k in enumerate(kinds) if k == "hook_turn"] == [15, 16]  # hook_end +-e2


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("world", "v3"),
        ("world", 2),
        ("world", None),
        ("turn_picks", "hook_end"),
        ("turn_picks", ("disc",)),
        ("turn_picks", ("center",)),
        ("turn_picks", ("hook_end", "hook_end")),
        ("turn_picks", ("hook_tip", "corner", "hook_end")),
        ("turn_picks", 3),
        ("turn_picks", (1,)),
        ("turn_angle", 0.0),
        ("turn_angle", -1.0),
        ("turn_angle", 3.5),
        ("turn_angle", float("nan")),
        ("turn_angle", "half"),
        ("turn_substeps", 0),
        ("turn_substeps", 2.5),
        ("turn_substeps", True),
    ],
)
def test_bad_world_parameters_are_named(name, value):
    with pytest.raises((ValueError, TypeError), match=f"'{name}' parameter of Mediated"):
        MediatedInteractionEnv(**{name: value})


def test_bad_physics_turn_parameters_are_named():
    for bad in (0.0, -0.5, 4.0, float("nan"), True):
        with pytest.raises(ValueError, match="'turn_angle' parameter of PhysicsConfig"):
            PhysicsConfig(turn_angle=bad)
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="'turn_substeps' parameter of PhysicsConfig"):
            PhysicsConfig(turn_substeps=bad)


@pytest.mark.parametrize("angle", [math.pi / 2, math.pi])
@pytest.mark.parametrize("fast", [True, False])
def test_a_free_hook_turns_by_turn_angle_about_the_held_point_and_stops(angle, fast):
    physics = TablePhysics(PhysicsConfig(turn_angle=angle), fast=fast)
    for index in range(3):
        for sign in (1.0, -1.0):
            physics.place((-3.0, 3.0), (0.5, -0.5), 0.7)
            local = physics.hook_geometry.points[index]
            before = _world_point(physics, local)
            physics.turn(index, sign)
            _, _, angle_after = physics.hook_pose()
            assert angle_after - 0.7 == pytest.approx(sign * angle, abs=1e-9)
            assert math.dist(before, _world_point(physics, local)) < 0.05
            assert physics.max_point_speed() < 1e-6
            assert physics.disc_position() == (-3.0, 3.0)  # far away: untouched


def test_fast_and_public_turns_are_bit_identical():
    traces = []
    for fast in (True, False):
        physics = TablePhysics(fast=fast)
        physics.place((0.2, 0.9), (0.0, 0.0), 0.4)  # the disc in the way of the turns
        trace = []
        for index, sign in [(2, 1.0), (0, -1.0), (1, 1.0), (2, -1.0)]:
            physics.turn(index, sign)
            trace.append(physics.disc_position() + physics.hook_pose())
        traces.append(np.array(trace))
    assert traces[0].tobytes() == traces[1].tobytes()


def test_v2_turn_actions_turn_about_the_hook_end_in_every_frame():
    for frame in ("world", "disc_hook_goal", "goal_hook_fixpoint"):
        for action, sign in ((15, 1.0), (16, -1.0)):
            env = MediatedInteractionEnv(frame=frame, action_noise=0.0)
            env.reset(options={"disc_position": (-3.0, -3.0), "hook_position": (0.0, 0.5),
                               "hook_angle": 0.2})  # fmt: skip
            end = env.pick_position("hook_end")
            _, _, _, _, info = env.step(action)
            assert info["pick"] == "hook_end"
            assert info["hook_angle"] - 0.2 == pytest.approx(sign * math.pi, abs=1e-9)
            assert math.dist(end, info["hook_points"][2]) < 0.05
    # The hook end's +-e1 are still pushes along the frame.
    env = MediatedInteractionEnv(frame="world", action_noise=0.0)
    env.reset(options={"disc_position": (-3.0, -3.0), "hook_position": (0.0, 0.5),
                       "hook_angle": 0.0})  # fmt: skip
    end = env.pick_position("hook_end")
    _, _, _, _, info = env.step(13)  # hook_end +e1 = +x, along the long arm: no turn
    assert info["hook_points"][2][0] - end[0] == pytest.approx(0.2, abs=0.02)
    assert info["hook_angle"] == pytest.approx(0.0, abs=1e-9)


def test_a_turn_sweeps_the_disc_along():
    env = MediatedInteractionEnv(frame="world", action_noise=0.0)
    # The long arm along +x (K left, E right), the short arm up from K; the disc just above
    # the long arm's middle, between the two arms.
    env.reset(options={"disc_position": (3.0, 3.0), "hook_position": (0.0, 0.0),
                       "hook_angle": 0.0})  # fmt: skip
    (kx, ky), (ex, ey) = env.pick_position("corner"), env.pick_position("hook_end")
    disc = (0.5 * (kx + ex), 0.5 * (ky + ey) + 0.3)
    env.reset(options={"disc_position": disc, "hook_position": (0.0, 0.0), "hook_angle": 0.0})
    _, _, _, _, info = env.step(16)  # clockwise about E: the long arm sweeps up into the disc
    assert math.dist(disc, info["disc_position"]) > 0.3
    assert env.physics.overlap() < 0.03
    env.reset(options={"disc_position": disc, "hook_position": (0.0, 0.0), "hook_angle": 0.0})
    _, _, _, _, info = env.step(15)  # counter-clockwise: the arm swings down, away from it
    assert math.dist(disc, info["disc_position"]) < 1e-9


def test_v2_replays_bit_identically():
    actions = np.random.default_rng(5).integers(0, N_ACTIONS, size=800).tolist()

    def run(env, seed):
        out = [env.reset(seed=seed)[0]]
        for a in actions:
            obs, _, terminated, truncated, _ = env.step(a)
            out.append(obs)
            if terminated or truncated:
                out.append(env.reset()[0])
        return np.array(out).tobytes()

    first = run(MediatedInteractionEnv(frame="disc_hook_goal", scenario="mediated"), 3)
    env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="mediated")
    run(env, 4)  # an env with a history (and calibrated turn torques) replays the same
    assert run(env, 3) == first
    assert run(MediatedInteractionEnv(frame="disc_hook_goal", scenario="mediated"), 4) != first


def test_a_copy_made_after_turns_continues_bit_identically():
    import copy

    env = MediatedInteractionEnv(frame="world", scenario="single", action_noise=0.0)
    env.reset(options={"disc_position": (1.2, 0.9), "hook_position": (0.0, 0.0),
                       "hook_angle": 0.3})  # fmt: skip
    for a in (16, 13, 15, 1, 16):  # turns and pushes, some hitting the disc
        env.step(a)
    twin = copy.deepcopy(env)
    later = np.random.default_rng(1).integers(0, N_ACTIONS, size=50).tolist()
    first = [env.step(a)[0] for a in later]
    second = [twin.step(a)[0] for a in later]
    assert np.array(first).tobytes() == np.array(second).tobytes()
