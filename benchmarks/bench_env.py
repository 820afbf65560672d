"""Environment steps per second of the mediated-interaction domain against a bare pymunk loop.

The peer is the least any environment on this scene must do: a bare loop that replays the very same
pushes (body, point, force) and turns (held point, torque; world v2) on the same scene, with the
same substeps and force calls, and rebuilds the space at the same episode starts, but computes no
frame, observation, noise, reward or info. It is measured twice: with pymunk's public API (what a
user writes) and with raw cffi calls for the substeps (the environment's own fallback path; the
environment now makes each action in one compiled call, ``domains.mediated._ccall``, so it can
beat this loop). The environment's rate is reported per core (one process) and as a fraction of
each bare loop, measured in the same run.

    python benchmarks/bench_env.py [--steps 100000] [--frame world] [--scenario mixed] [--world v2]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from domains.mediated import MediatedInteractionEnv

try:
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib
except ImportError:  # pragma: no cover
    _lib = _ffi = None


def record(env, seed, actions):
    """Run the env once (untimed) and record every placement and push it made."""
    events = []
    physics = env.physics
    place, push_read, turn_read = physics.place, physics.push_read, physics.turn_read

    def recording_place(disc_xy, hook_xy, angle):
        events.append(("place", disc_xy, hook_xy, angle))
        place(disc_xy, hook_xy, angle)

    def recording_push(body, point, fx, fy):
        events.append(("push", body, point, fx, fy))
        return push_read(body, point, fx, fy)

    def recording_turn(index, sign):
        events.append(("turn", index, sign * physics.turn_torques[index]))
        return turn_read(index, sign)

    physics.place, physics.push_read, physics.turn_read = (
        recording_place, recording_push, recording_turn
    )  # fmt: skip
    try:
        run_env(env, seed, actions)
    finally:
        del physics.place, physics.push_read, physics.turn_read
    return events


def run_env(env, seed, actions):
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            reset()


def build_bare(physics, disc_xy, hook_xy, angle):
    """The same scene as the env's, built with pymunk's public API only."""
    import pymunk

    cfg = physics.config
    space = pymunk.Space(threaded=False)
    space.damping = math.exp(-cfg.linear_damping)
    space.collision_slop = cfg.collision_slop
    space.iterations = cfg.iterations
    w, r = cfg.wall_half_size, 0.5 * cfg.wall_thickness
    c = w + r
    s = space.static_body
    space.add(
        pymunk.Segment(s, (-c - r, -c), (c + r, -c), r),
        pymunk.Segment(s, (c, -c - r), (c, c + r), r),
        pymunk.Segment(s, (c + r, c), (-c - r, c), r),
        pymunk.Segment(s, (-c, c + r), (-c, -c - r), r),
    )
    disc = pymunk.Body(cfg.disc_mass, physics.disc_moment)
    disc.position = disc_xy
    space.add(disc, pymunk.Circle(disc, cfg.disc_radius))
    hook = pymunk.Body(cfg.hook_mass, physics.hook_moment)
    hook.angle = angle
    hook.position = hook_xy
    space.add(hook, *[pymunk.Poly(hook, box) for box in physics.hook_geometry.boxes])
    if cfg.hook_turn_friction > 0:
        turn = pymunk.GearJoint(s, hook, 0.0, 1.0)
        turn.max_bias = 0.0
        turn.max_force = cfg.hook_turn_friction
        space.add(turn)
    return space, (disc, hook)


def run_bare(physics, events, raw):
    cfg = physics.config
    dt, n_push, n_settle = cfg.dt, cfg.n_push, cfg.n_settle
    space = bodies = None
    for event in events:
        if event[0] == "place":
            space, bodies = build_bare(physics, *event[1:])
            handle = space._space
            continue
        if event[0] == "turn":
            bare_turn(space, bodies[1], physics.hook_geometry.points[event[1]], event[2], cfg, raw)
            continue
        _, body_index, point, fx, fy = event
        body = bodies[body_index]
        if raw:
            b = body._body
            vect = _ffi.new("cpVect[2]", [(fx, fy), tuple(point)])
            force, local = vect[0], vect[1]
            apply, to_world, step = (
                _lib.cpBodyApplyForceAtWorldPoint,
                _lib.cpBodyLocalToWorld,
                _lib.cpSpaceStep,
            )
            for _ in range(n_push):
                apply(b, force, to_world(b, local))
                step(handle, dt)
            for _ in range(n_settle):
                step(handle, dt)
        else:
            for _ in range(n_push):
                body.apply_force_at_world_point((fx, fy), body.local_to_world(point))
                space.step(dt)
            for _ in range(n_settle):
                space.step(dt)


def bare_turn(space, hook, local, torque, cfg, raw):
    """A turn: a pivot holding the point, the torque for n_push substeps, settle, let go."""
    import pymunk

    pin = pymunk.PivotJoint(space.static_body, hook, hook.local_to_world(local), local)
    space.add(pin)
    h = cfg.dt / cfg.turn_substeps
    n_push, n_settle = cfg.n_push * cfg.turn_substeps, cfg.n_settle * cfg.turn_substeps
    if raw:
        b, handle = hook._body, space._space
        step, set_torque = _lib.cpSpaceStep, _lib.cpBodySetTorque
        for _ in range(n_push):
            set_torque(b, torque)
            step(handle, h)
        pin.max_bias = 0.0
        for _ in range(n_settle):
            step(handle, h)
    else:
        for _ in range(n_push):
            hook.torque = torque
            space.step(h)
        pin.max_bias = 0.0
        for _ in range(n_settle):
            space.step(h)
    space.remove(pin)


def best_of(repeats, fn):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--frame", default="world")
    parser.add_argument("--scenario", default="mixed")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--world", default="v2")
    args = parser.parse_args()

    env = MediatedInteractionEnv(frame=args.frame, scenario=args.scenario, world=args.world)
    actions = np.random.default_rng(0).integers(0, 17, size=args.steps).tolist()
    events = record(env, 0, actions)
    n_push = sum(e[0] == "push" for e in events)
    n_turn = sum(e[0] == "turn" for e in events)
    n_place = len(events) - n_push - n_turn

    import gymnasium

    wrapped = gymnasium.make(
        "infocontrol/MediatedInteraction-v0",
        frame=args.frame,
        scenario=args.scenario,
        world=args.world,
    )
    t_env = best_of(args.repeats, lambda: run_env(env, 0, actions))
    t_made = best_of(args.repeats, lambda: run_env(wrapped, 0, actions))
    t_public = best_of(args.repeats, lambda: run_bare(env.physics, events, raw=False))
    t_raw = best_of(args.repeats, lambda: run_bare(env.physics, events, raw=True)) if _lib else None
    cfg = env.physics.config
    n = args.steps
    print(
        f"mediated-interaction env, world={args.world}, frame={args.frame}, "
        f"scenario={args.scenario}, {n} random actions ({n_push} pushes, {n_turn} turns of "
        f"{cfg.turn_substeps} engine steps per substep, {n - n_push - n_turn} no-ops, "
        f"{n_place} episodes), "
        f"{cfg.n_push}+{cfg.n_settle} substeps of {cfg.dt} s; best of {args.repeats}, one core"
    )
    print(f"  env.step (unwrapped)         {n / t_env:10,.0f} steps/s")
    print(f"  gymnasium.make (3 wrappers)  {n / t_made:10,.0f} steps/s")
    print(f"  bare pymunk loop, public API {n / t_public:10,.0f} steps/s")
    if t_raw is not None:
        print(f"  bare pymunk loop, raw cffi   {n / t_raw:10,.0f} steps/s")
    print(f"  ratio env / bare public API  {t_public / t_env:10.2f}   (goal >= 0.75)")
    if t_raw is not None:
        print(f"  ratio env / bare raw cffi    {t_raw / t_env:10.2f}")
    print(f"  ratio env / 15,000 steps/s   {n / t_env / 15_000:10.2f}   (goal >= 1)")


if __name__ == "__main__":
    main()
