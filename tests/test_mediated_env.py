"""The mediated-interaction environment: Gymnasium contract, scenarios, actions, determinism."""

import copy
import math
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from domains.mediated import (
    FRAMES,
    N_ACTIONS,
    SCENARIOS,
    Frame,
    MediatedInteractionEnv,
    action_meaning,
)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("frame", list(FRAMES))
def test_check_env_every_frame_and_scenario(frame, scenario):
    env = MediatedInteractionEnv(frame=frame, scenario=scenario)
    check_env(env, skip_render_check=True)


def test_frames_in_paper_order_and_scenarios():
    assert tuple(FRAMES) == (
        "world",
        "centroid_fixpoint",
        "fixpoint_fixpoint",
        "disc_hook_goal",
        "disc_hook_fixpoint",
        "goal_hook_fixpoint",
    )
    assert SCENARIOS == ("single", "mediated", "mixed")


def test_registered_id_and_module_prefixed_make():
    env = gymnasium.make("infocontrol/MediatedInteraction-v0", frame=Frame("disc", "corner"))
    assert env.spec.max_episode_steps == 100
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    code = (
        "import gymnasium; "
        "env = gymnasium.make('domains.mediated:infocontrol/MediatedInteraction-v0'); "
        "import sys; print(env.reset(seed=0)[0].shape, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["(11,)", "False"]


def test_spaces_and_info():
    env = MediatedInteractionEnv(include_goal_distance=True)
    assert env.action_space == gymnasium.spaces.Discrete(17)
    obs, info = env.reset(seed=3)
    assert obs.shape == (12,)
    assert obs[11] == pytest.approx(np.hypot(*info["disc_position"]))
    assert info["disc_position"].shape == (2,)
    assert info["hook_points"].shape == (3, 2)
    assert info["pick"] == "center"
    _, _, _, _, info = env.step(1)
    assert set(info) >= {"disc_position", "hook_points", "pick", "executed_action", "success"}


def test_observation_is_the_six_distances_and_the_pick():
    env = MediatedInteractionEnv(scenario="single", action_noise=0.0)
    env.reset(seed=5)
    obs, _, _, _, info = env.step(1)
    d = info["disc_position"]
    h = info["hook_points"]
    expected = [np.hypot(*(p - d)) for p in h] + [np.hypot(*p) for p in h]
    np.testing.assert_allclose(obs[:6], expected, rtol=1e-12)
    np.testing.assert_array_equal(obs[6:], [0, 1, 0, 0, 0])


def test_action_numbering():
    assert action_meaning(0) == ("center", "rest")
    picks = ("disc", "hook_tip", "corner", "hook_end")
    dirs = ("+e1", "-e1", "+e2", "-e2")
    for k, pick in enumerate(picks):
        for j, direction in enumerate(dirs):
            assert action_meaning(1 + 4 * k + j) == (pick, direction)
    with pytest.raises(ValueError, match="action"):
        action_meaning(17)


def test_world_frame_plus_e1_moves_each_picked_object_in_plus_x():
    env = MediatedInteractionEnv(frame="world", scenario="single", action_noise=0.0)
    env.reset(options={"disc_position": (0.8, 0.8), "hook_position": (-0.5, -0.5), "hook_angle": 0})
    before = env.pick_position("disc")
    _, _, _, _, info = env.step(1)  # disc +e1
    assert info["pick"] == "disc"
    assert info["disc_position"][0] - before[0] == pytest.approx(0.2, abs=0.01)
    assert info["disc_position"][1] == pytest.approx(before[1], abs=1e-9)
    for k, pick in ((2, "hook_tip"), (3, "corner"), (4, "hook_end")):
        start = env.pick_position(pick)
        _, _, _, _, info = env.step(1 + 4 * (k - 1))
        assert info["pick"] == pick
        assert env.pick_position(pick)[0] > start[0] + 0.05


def test_disc_hook_goal_plus_e2_on_the_disc_approaches_the_goal():
    env = MediatedInteractionEnv(frame="disc_hook_goal", scenario="single", action_noise=0.0)
    rng = np.random.default_rng(0)
    for seed in rng.integers(0, 2**31, size=20).tolist():
        _, info = env.reset(seed=seed)
        before = np.hypot(*info["disc_position"])
        _, _, _, _, info = env.step(3)  # disc along +e2
        assert np.hypot(*info["disc_position"]) < before - 0.1


def test_user_frame_behaves_as_declared():
    frame = Frame("corner", "disc")  # e1 from the corner to the disc, e2 = rot90(e1)
    env = MediatedInteractionEnv(frame=frame, scenario="single", action_noise=0.0)
    env.reset(options={"disc_position": (1.0, 0.0), "hook_position": (-0.3, 0.2), "hook_angle": 2})
    corner = np.array(env.pick_position("corner"))
    disc = np.array(env.pick_position("disc"))
    e1 = (disc - corner) / np.linalg.norm(disc - corner)
    got_e1, got_e2 = env.frame_directions("disc")
    np.testing.assert_allclose(got_e1, e1, atol=1e-12)
    np.testing.assert_allclose(got_e2, [-e1[1], e1[0]], atol=1e-12)
    _, _, _, _, info = env.step(1)  # disc along +e1: straight away from the corner
    step = info["disc_position"] - disc
    assert np.dot(step, e1) == pytest.approx(0.2, abs=0.01)
    assert abs(e1[0] * step[1] - e1[1] * step[0]) < 1e-6


def test_unreachable_pick_is_a_noop_setting_center():
    env = MediatedInteractionEnv(scenario="mediated", action_noise=0.0)
    obs, info = env.reset(seed=1)
    env.step(1 + 4 * 3)  # pick the hook end (inside the range) first
    assert env.step(1 + 4 * 3)[4]["pick"] == "hook_end"
    before = env.physics.disc_position(), env.physics.hook_pose()
    obs, _, _, _, info = env.step(2)  # the disc lies outside the range
    assert info["pick"] == "center"
    assert (env.physics.disc_position(), env.physics.hook_pose()) == before
    np.testing.assert_array_equal(obs[6:], [1, 0, 0, 0, 0])


def test_rest_sets_center_and_moves_nothing():
    env = MediatedInteractionEnv(scenario="single", action_noise=0.0)
    obs0, _ = env.reset(seed=2)
    env.step(1)
    before = env.step(0)
    assert before[4]["pick"] == "center"
    again = env.step(0)
    np.testing.assert_array_equal(before[0], again[0])


@pytest.mark.parametrize("scenario", ["single", "mediated"])
def test_scenario_placement(scenario):
    env = MediatedInteractionEnv(scenario=scenario)
    for seed in range(200):
        _, info = env.reset(seed=seed)
        d = np.hypot(*info["disc_position"])
        assert np.all(np.hypot(*info["hook_points"].T) <= 2.0)
        if scenario == "single":
            assert 0.4 < d <= 2.0
        else:
            assert 2.0 < d <= 3.0
        assert env.physics.overlap() == 0.0


def test_mixed_is_about_half_of_each():
    env = MediatedInteractionEnv(scenario="mixed")
    env.reset(seed=0)
    outside = [env.reset()[1]["scenario"] == "mediated" for _ in range(2000)]
    # Binomial(2000, 1/2): the standard deviation of the fraction is 0.011.
    assert abs(np.mean(outside) - 0.5) < 0.05
    for _ in range(50):
        _, info = env.reset()
        assert (np.hypot(*info["disc_position"]) > 2.0) == (info["scenario"] == "mediated")


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(a)
        out.append(obs)
        if terminated or truncated:
            out.append(env.reset()[0])
    return np.array(out)


def test_same_seed_and_actions_replay_bit_identically():
    actions = np.random.default_rng(7).integers(0, N_ACTIONS, size=600).tolist()
    first = _rollout(MediatedInteractionEnv(frame="fixpoint_fixpoint"), 11, actions)
    second = _rollout(MediatedInteractionEnv(frame="fixpoint_fixpoint"), 11, actions)
    env = MediatedInteractionEnv(frame="fixpoint_fixpoint")
    _rollout(env, 99, actions[:300])  # an env with a history replays the same too
    third = _rollout(env, 11, actions)
    assert first.tobytes() == second.tobytes() == third.tobytes()
    other = _rollout(MediatedInteractionEnv(frame="fixpoint_fixpoint"), 12, actions)
    assert other.tobytes() != first.tobytes()


def test_reset_reseeds_only_when_given_a_seed():
    env = MediatedInteractionEnv()
    a = env.reset(seed=4)[0]
    b = env.reset()[0]
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(env.reset(seed=4)[0], a)


def test_action_noise_rate():
    env = MediatedInteractionEnv(scenario="single", action_noise=0.3)
    env.reset(seed=0)
    replaced = []
    for _ in range(3000):
        _, _, terminated, truncated, info = env.step(0)
        replaced.append(info["noise"])
        if terminated or truncated:
            env.reset()
    # Binomial(3000, 0.3): the standard deviation of the fraction is 0.0084.
    assert abs(np.mean(replaced) - 0.3) < 0.04


def test_success_rewards_and_terminates():
    env = MediatedInteractionEnv(frame="world", scenario="single", action_noise=0.0)
    env.reset(options={"disc_position": (0.55, 0.0), "hook_position": (0, -1.2), "hook_angle": 0})
    _, reward, terminated, truncated, info = env.step(2)  # disc along -x, into the goal
    assert (reward, terminated, truncated, info["success"]) == (10.0, True, False, True)


def test_truncation_after_max_steps():
    env = MediatedInteractionEnv(scenario="mediated", max_steps=5, action_noise=0.0)
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="'frame' parameter"):
        MediatedInteractionEnv(frame="nope")
    with pytest.raises(ValueError, match="'scenario' parameter"):
        MediatedInteractionEnv(scenario="both")
    with pytest.raises(ValueError, match="'action_noise' parameter"):
        MediatedInteractionEnv(action_noise=1.5)
    with pytest.raises(ValueError, match="'n_push' parameter"):
        MediatedInteractionEnv(n_push=0)
    env = MediatedInteractionEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'action'"):
        env.step(17)
    with pytest.raises(ValueError, match="given together"):
        env.reset(options={"disc_position": (0, 0)})


def test_render_rgb_array():
    env = MediatedInteractionEnv(render_mode="rgb_array", render_size=120)
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (120, 120, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) >= 5  # table, walls, objects, ...
    assert MediatedInteractionEnv().render() is None


def test_pickled_env_replays_identically():
    import cloudpickle

    env = MediatedInteractionEnv(frame=Frame("goal", "hook_end"))
    clone = cloudpickle.loads(cloudpickle.dumps(env))
    actions = list(range(17)) * 3
    assert _rollout(env, 1, actions).tobytes() == _rollout(clone, 1, actions).tobytes()
    assert math.isfinite(clone.physics.push_force)


def _trajectory(env, actions):
    """Observations, rewards and flags of a continued run (resetting without a seed)."""
    rows = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        rows.append(np.r_[obs, reward, terminated, truncated, info["executed_action"]])
        if terminated or truncated:
            rows.append(np.r_[env.reset()[0], 0.0, 0.0, 0.0, -1.0])
    return np.array(rows)


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copy_mid_episode_continues_bit_identically(how):
    import copy
    import pickle

    # Item 9 of issue 10: a copy used to restart from rest in a fresh space (2.4e-4 m off
    # within one step); it now replays the episode's pushes and continues exactly.
    env = MediatedInteractionEnv(frame="disc_hook_fixpoint", scenario="mixed")
    env.reset(seed=12)
    rng = np.random.default_rng(3)
    pushes = 0
    for a in rng.integers(0, N_ACTIONS, size=40).tolist():  # pushes, contacts, noise
        pushes += env.step(a)[4]["pick"] != "center"
    assert pushes > 5
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    actions = rng.integers(0, N_ACTIONS, size=400).tolist()  # across episode ends
    assert _trajectory(clone, actions).tobytes() == _trajectory(env, actions).tobytes()


@pytest.mark.parametrize("include_goal_distance", [False, True])
def test_step_into_is_step_bit_for_bit(include_goal_distance):
    kw = dict(frame="goal_hook_fixpoint", include_goal_distance=include_goal_distance)
    a, b = MediatedInteractionEnv(**kw), MediatedInteractionEnv(**kw)
    a.reset(seed=4)
    b.reset(seed=4)
    out = np.full(12 if include_goal_distance else 11, np.nan)
    actions = np.random.default_rng(9).integers(0, N_ACTIONS, size=1500).tolist()
    for t, action in enumerate(actions):
        obs, reward, terminated, truncated, _ = a.step(action)
        lean = b.step_into(action, out)
        assert lean == (reward, terminated, truncated), t
        assert out.tobytes() == obs.tobytes(), t
        if terminated or truncated:
            assert a.reset()[0].tobytes() == b.reset()[0].tobytes()


@pytest.mark.parametrize(("world", "compiled"), [("v1", False), ("v2", False), ("v2", True)])
def test_table_steps_are_the_env_steps(world, compiled):
    # The kernel's table step (infocontrol._kernels.lean) against the env's own step: no-ops,
    # and with the compiled step (_cstep) pushes and turns too. Same observation, reward and
    # flags at every step, the same numbers drawn (noise on, refills included), and the env
    # continues from the committed steps as if it made them.
    from infocontrol import _lean
    from infocontrol._kernels.lean import _noop_step

    a = MediatedInteractionEnv(frame="world", scenario="mixed", world=world)
    b = MediatedInteractionEnv(frame="world", scenario="mixed", world=world)
    b.compiled_step = compiled
    a.reset(seed=7)
    b.reset(seed=7)
    out = np.empty(11)
    actions = np.random.default_rng(3).integers(0, N_ACTIONS, size=3000).tolist()
    made = [0, 0, 0]
    for t, action in enumerate(actions):
        obs, reward, terminated, truncated, info = a.step(action)
        ftab, itab = b.noop_table()
        ftab[_lean.F_RETURN] = 0.0
        kind = _noop_step(action, ftab, itab, out)
        made[kind] += 1
        if kind:
            flags = int(itab[_lean.I_FLAGS])
            got = (float(ftab[_lean.F_RETURN]), bool(flags & 1), bool(flags & 2))
            if kind == 1:
                out[:] = ftab[_lean.F_OBS : _lean.F_OBS + 11]
                assert info["pick"] == "center"
            assert b.noop_commit() == 1
        else:
            assert b.noop_commit() == 0
            got = b.step_into(action, out)
        assert got == (reward, terminated, truncated), t
        assert out.tobytes() == obs.tobytes(), t
        expected = (info["executed_action"], info["noise"], a._steps)
        assert (b._executed, b._noise, b._steps) == expected
        if terminated or truncated:
            assert a.reset()[0].tobytes() == b.reset()[0].tobytes()
        if t == 1500:  # a copy taken after table use continues identically
            b = copy.deepcopy(b)
    assert made[1] > 1000
    assert (made[2] > 500) if compiled else (made[2] == 0)


def test_no_op_table_needs_a_reset():
    env = MediatedInteractionEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.noop_table()
    assert env.noop_commit() == 0


def test_step_into_rejects_a_bad_action_like_step():
    env = MediatedInteractionEnv()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step_into(0, np.empty(11))
    env.reset(seed=0)
    for bad in (17, -1, 1.5, "a"):
        with pytest.raises(ValueError, match="'action'"):
            env.step_into(bad, np.empty(11))


def test_action_meaning_method_is_the_module_function():
    env = MediatedInteractionEnv()
    assert [env.action_meaning(a) for a in range(N_ACTIONS)] == [
        action_meaning(a) for a in range(N_ACTIONS)
    ]
    with pytest.raises(ValueError, match="'action'"):
        env.action_meaning(17)


GOOD = {"disc_position": (1.0, 0.0), "hook_position": (-0.3, 0.2), "hook_angle": 2.0}


@pytest.mark.parametrize(
    "change, name",
    [
        ({"disc_position": (3.95, 0.0)}, "disc_position"),  # beyond the wall at 4 m
        ({"disc_position": (np.nan, 0.0)}, "disc_position"),
        ({"disc_position": (1.0, np.inf)}, "disc_position"),
        ({"disc_position": (1.0,)}, "disc_position"),
        ({"hook_position": (np.nan, 0.0)}, "hook_position"),
        ({"hook_position": (3.9, 3.9)}, "hook_position"),  # the arms cross the walls
        ({"hook_angle": np.inf}, "hook_angle"),
        ({"hook_angle": np.nan}, "hook_angle"),
        ({"hook_angle": "0"}, "hook_angle"),
        # the disc centre 3 cm from the long arm's centre line, deep inside the hook
        ({"disc_position": (-0.3, 0.12), "hook_angle": 0.0}, "disc_position"),
    ],
)
def test_reset_rejects_impossible_placements_naming_the_option(change, name):
    env = MediatedInteractionEnv()
    with pytest.raises((ValueError, TypeError), match=f"'{name}'"):
        env.reset(options={**GOOD, **change})
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)  # a refused placement leaves no half-placed episode behind
    obs, info = env.reset(options=GOOD)
    assert np.isfinite(obs).all() and info["scenario"] == "custom"


def test_reset_accepts_a_disc_touching_the_hook():
    env = MediatedInteractionEnv()
    _, info = env.reset(options={"disc_position": (0.0, 0.45), "hook_position": (0.0, 0.2),
                                 "hook_angle": 0.0})  # fmt: skip
    assert env.physics.overlap() == 0.0 and info["scenario"] == "custom"


def test_check_env_with_rendering():
    env = gymnasium.make("infocontrol/MediatedInteraction-v0", render_mode="rgb_array")
    check_env(env.unwrapped)


def test_fast_physics_path_matches_the_public_pymunk_api_bit_for_bit():
    actions = np.random.default_rng(5).integers(0, N_ACTIONS, size=400).tolist()
    fast = _rollout(MediatedInteractionEnv(frame="centroid_fixpoint"), 3, actions)
    public = _rollout(
        MediatedInteractionEnv(frame="centroid_fixpoint", fast_physics=False), 3, actions
    )
    assert fast.tobytes() == public.tobytes()


def test_vector_env():
    envs = gymnasium.make_vec("infocontrol/MediatedInteraction-v0", num_envs=2, scenario="single")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 11)
    obs, reward, terminated, truncated, _ = envs.step(np.array([1, 5]))
    assert obs.shape == (2, 11) and reward.shape == (2,)
    envs.close()


OVERLAP = {"disc_position": (-0.3, 0.12), "hook_position": (-0.3, 0.2), "hook_angle": 0.0}


@pytest.mark.parametrize(
    "options, error, name",
    [
        ({"scenario": "bogus"}, ValueError, "'scenario'"),
        ({"scenario": ["single"]}, ValueError, "'scenario'"),
        ({"bogus": 1}, ValueError, "bogus"),
        ({"disc_position": (1.0, 0.0)}, ValueError, "together"),
        ({**GOOD, "hook_angle": np.nan}, ValueError, "'hook_angle'"),
        ({**GOOD, "disc_position": "near"}, TypeError, "'disc_position'"),
        ("single", TypeError, "'options'"),
        (OVERLAP, ValueError, "into the hook"),
    ],
)
def test_a_refused_reset_needs_a_reset_and_leaves_the_generator_untouched(options, error, name):
    actions = [1, 5, 0, 9, 13]
    refused, untouched = MediatedInteractionEnv(), MediatedInteractionEnv()
    for env in (refused, untouched):
        env.reset(seed=1)
        for a in actions:
            env.step(a)
    with pytest.raises(error, match=name):
        refused.reset(seed=99, options=options)  # not reseeded: the seed is refused with it
    with pytest.raises(RuntimeError, match="before reset"):
        refused.step(0)  # the old episode does not continue
    with pytest.raises(RuntimeError, match="before reset"):
        refused.noop_table()
    assert refused.np_random.bit_generator.state == untouched.np_random.bit_generator.state
    # The next reset continues as if the refused one had not been made.
    assert refused.reset()[0].tobytes() == untouched.reset()[0].tobytes()
    for a in actions:
        assert refused.step(a)[0].tobytes() == untouched.step(a)[0].tobytes()


def test_reset_options_must_be_a_dict_and_say_so():
    env = MediatedInteractionEnv()
    with pytest.raises(TypeError, match=r"'options' parameter .* must be a dict or None"):
        env.reset(options="single")
    with pytest.raises(TypeError, match="'options'"):
        env.reset(options=[("scenario", "single")])
    _, info = env.reset(options={"scenario": "single"})
    assert info["scenario"] == "single"


@pytest.mark.parametrize("bad", [True, False, np.True_])
def test_a_bool_is_not_an_action(bad):
    env = MediatedInteractionEnv(action_noise=0.0)
    env.reset(seed=0)
    before = env.physics.read()
    with pytest.raises(ValueError, match="'action'.*Got (np.)?(True|False)"):
        env.step(bad)
    with pytest.raises(ValueError, match="'action'"):
        env.step_into(bad, np.empty(11))
    with pytest.raises(ValueError, match="'action'"):
        action_meaning(bad)
    assert env.physics.read() == before and env._steps == 0  # nothing was executed


def test_reseed_noise_makes_a_copy_draw_from_its_new_generator():
    # reach_control_information replaces a copy's generators; the buffered uniforms must go too,
    # or every rollout from one snapshot repeats the same action noise.
    env = MediatedInteractionEnv(action_noise=0.5)
    env.reset(seed=0)
    env._uniform()  # fills the buffer from the old generator
    stale, fresh = copy.deepcopy(env), copy.deepcopy(env)
    for twin in (stale, fresh):
        twin.np_random = np.random.default_rng(5)
    fresh.reseed_noise(None)
    expected = np.random.default_rng(5).random(4).tolist()
    assert [fresh._uniform() for _ in range(4)] == expected
    assert [stale._uniform() for _ in range(4)] != expected  # the old buffer, without the hook
