"""Calibrate the world of the mediated-interaction domain against frame-agnostic targets.

    python paper/calibrate_world.py [--candidates v1,v2,...] [--episodes 1000] [--scripted 40]
    python paper/calibrate_world.py --table-only

The protocol (issue 12, fixed before any candidate was measured, and the same for every candidate):
a candidate world is a set of constructor values of ``MediatedInteractionEnv`` (a preset
``world=`` plus overrides). For every frame of Fig. 2 and the scenarios ``single`` and
``mediated``, ``--episodes`` episodes of uniformly random actions (action noise 0.1, 100 actions)
give the fraction solved and, for ``mediated``, the fraction in which the disc was ever inside
the interaction range. The scripted controller (``domains/mediated/scripted.py``, frame
``fixpoint_fixpoint``, the frame it is documented with) runs ``--scripted`` episodes per
scenario. Every executed action that moves something adds to per-kind displacement statistics
(disc pushes, hook pushes, hook turns): how far the disc and the farthest-moving hook point went.
The targets, on the mean over the six frames:

- ``mediated``: random actions solve >= 1% and bring the disc into range in >= 5% of episodes;
- ``single``: random actions solve <= 25%;
- the scripted controller solves >= 90% of ``single`` and >= 60% of ``mediated`` episodes.

Nothing that learns or estimates M takes part. Every cell of a candidate uses the same random
streams (``SeedSequence(seed, spawn_key=(frame, scenario))``: common random numbers), so
candidates differ only by their world. Each candidate is written to
``paper/results/calibration/<name>.nc``; the table (``paper/CALIBRATION.md``) is generated from
those files alone.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

PAPER = Path(__file__).resolve().parent
sys.path.insert(0, str(PAPER.parent))

from domains.mediated import FRAMES, MediatedInteractionEnv  # noqa: E402
from domains.mediated.scripted import ScriptedController, run_episode  # noqa: E402

OUT = PAPER / "results" / "calibration"
TABLE = PAPER / "CALIBRATION.md"
SCENARIOS = ("single", "mediated")
KINDS = ("disc_push", "hook_push", "hook_turn")
STATS = ("count", "disc_mean", "disc_max", "hook_mean", "hook_max")
TARGETS = {"mediated_solved": 0.01, "mediated_in_range": 0.05, "single_solved": 0.25,
           "scripted_single": 0.90, "scripted_mediated": 0.60}  # fmt: skip
HALF_PI = math.pi / 2

# Candidate worlds, in the order they were probed. Each is a preset plus overrides; the names
# are stable (they name the result files). The scratch probe that led to them is summarised in
# paper/DOMAIN_CHANGES.md.
E = ("hook_end",)
CANDIDATES = {
    "v1": dict(world="v1"),
    "turnE_quarter": dict(world="v1", turn_picks=E, turn_angle=HALF_PI),
    "turnE_three_quarter": dict(world="v1", turn_picks=E, turn_angle=1.5 * HALF_PI),
    "turnE_half": dict(world="v1", turn_picks=E, turn_angle=math.pi),
    "turnE_quarter_band0.5": dict(world="v1", turn_picks=E, turn_angle=HALF_PI, mediated_band=0.5),
    "turnE_quarter_band0.25": dict(world="v1", turn_picks=E, turn_angle=HALF_PI,
                                   mediated_band=0.25),
    "turnKE_half": dict(world="v1", turn_picks=("corner", "hook_end"), turn_angle=math.pi),
    "v2": dict(world="v2"),  # = turnE_half with mediated_band=0.5
}  # fmt: skip


def random_cell(kwargs, frame, scenario, n_episodes, seed_seq):
    """Random-policy rates and displacement sums for one (frame, scenario) cell."""
    env = MediatedInteractionEnv(frame=frame, scenario=scenario, **kwargs)
    walk_seed, env_seed = seed_seq.spawn(2)
    rng = np.random.default_rng(walk_seed)
    _, info = env.reset(seed=int(env_seed.generate_state(1)[0]))
    r2 = env.interaction_radius**2
    kind_of = [env.action_kind(a) for a in range(env.action_space.n)]
    moves = {k: ([], []) for k in KINDS}
    solved = reached = by_turn = 0
    for episode in range(n_episodes):
        if episode:
            _, info = env.reset()
        disc, hook = info["disc_position"], info["hook_points"]
        in_range = False
        episode_start_outside = disc[0] * disc[0] + disc[1] * disc[1] > r2
        for a in rng.integers(env.action_space.n, size=env.max_steps).tolist():
            _, _, terminated, truncated, info = env.step(a)
            new_disc, new_hook = info["disc_position"], info["hook_points"]
            kind = kind_of[info["executed_action"]]
            if kind != "rest" and info["pick"] != "center":
                moves[kind][0].append(math.dist(new_disc, disc))
                moves[kind][1].append(float(np.max(np.hypot(*(new_hook - hook).T))))
            disc, hook = new_disc, new_hook
            if not in_range and disc[0] * disc[0] + disc[1] * disc[1] <= r2:
                in_range = True
                by_turn += episode_start_outside and kind == "hook_turn"
            if terminated or truncated:
                break
        solved += bool(terminated)
        reached += in_range
    return solved / n_episodes, reached / n_episodes, by_turn / max(reached, 1), moves


def scripted_rate(kwargs, scenario, n_episodes, first_seed=100):
    env = MediatedInteractionEnv(frame="fixpoint_fixpoint", scenario=scenario, **kwargs)
    controller = ScriptedController(env)
    wins = sum(run_episode(env, controller, seed=first_seed + i)[0] for i in range(n_episodes))
    return wins / n_episodes


def measure(name, n_episodes, n_scripted, seed):
    kwargs = CANDIDATES[name]
    shape = (len(FRAMES), len(SCENARIOS))
    solved, in_range, by_turn = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    moves = {k: ([], []) for k in KINDS}
    for i, frame in enumerate(FRAMES):
        for j, scenario in enumerate(SCENARIOS):
            cell_seed = np.random.SeedSequence(seed, spawn_key=(i, j))
            solved[i, j], in_range[i, j], by_turn[i, j], m = random_cell(
                kwargs, frame, scenario, n_episodes, cell_seed)  # fmt: skip
            for k in KINDS:
                moves[k][0].extend(m[k][0])
                moves[k][1].extend(m[k][1])
    scripted = np.array([scripted_rate(kwargs, s, n_scripted) for s in SCENARIOS])
    stats = np.zeros((len(KINDS), len(STATS)))
    for a, k in enumerate(KINDS):
        d, h = (np.asarray(v) for v in moves[k])
        if d.size:
            stats[a] = (d.size, d.mean(), d.max(), h.mean(), h.max())
    return xr.Dataset(
        {
            "solved": (("frame", "scenario"), solved,
                       {"long_name": "episodes solved by uniformly random actions"}),
            "in_range": (("frame", "scenario"), in_range,
                         {"long_name": "episodes in which the disc was ever in range"}),
            "entered_by_turn": (("frame", "scenario"), by_turn,
                                {"long_name": "of the episodes whose disc entered the range "
                                              "from outside: first entry on a turn action"}),
            "scripted": (("scenario",), scripted,
                         {"long_name": "episodes solved by the scripted controller "
                                       "(fixpoint_fixpoint)"}),
            "displacement": (("kind", "stat"), stats,
                             {"units": "m (count: actions)",
                              "long_name": "per-action displacement of the disc and of the "
                                           "farthest-moving hook point"}),
        },
        coords={"frame": list(FRAMES), "scenario": list(SCENARIOS), "kind": list(KINDS),
                "stat": list(STATS)},
        attrs={"candidate": name, "kwargs": repr(kwargs), "episodes": n_episodes,
               "scripted_episodes": n_scripted, "seed": seed},
    )  # fmt: skip


def summary(ds):
    """The five target quantities of a candidate (means over the frames)."""
    return {
        "mediated_solved": float(ds.solved.sel(scenario="mediated").mean()),
        "mediated_in_range": float(ds.in_range.sel(scenario="mediated").mean()),
        "single_solved": float(ds.solved.sel(scenario="single").mean()),
        "scripted_single": float(ds.scripted.sel(scenario="single")),
        "scripted_mediated": float(ds.scripted.sel(scenario="mediated")),
    }


def meets(values):
    return {k: (v <= TARGETS[k] if k == "single_solved" else v >= TARGETS[k])
            for k, v in values.items()}  # fmt: skip


def render(datasets) -> str:
    first = next(iter(datasets.values()))
    lines = [
        "# World calibration (generated; do not edit)",
        "",
        f"Produced by `.venv/bin/python paper/calibrate_world.py` (then `--table-only`) from "
        f"`paper/results/calibration/*.nc`: {first.attrs['episodes']} episodes of uniformly "
        "random actions per frame and scenario (action noise 0.1, 100 actions), the scripted "
        f"controller on {first.attrs['scripted_episodes']} episodes per scenario (frame "
        "`fixpoint_fixpoint`). Rates are means over the six frames of Fig. 2 (worst frame in "
        "brackets), ± the binomial standard error of the rate pooled over the frames; a bold "
        "value misses its target. The protocol and the targets are in the script's docstring; "
        "the reasons for the chosen world in `paper/DOMAIN_CHANGES.md`.",
        "",
        "| candidate | mediated solved (>= 1%) | mediated disc in range (>= 5%) | "
        "single solved (<= 25%) | scripted single (>= 90%) | scripted mediated (>= 60%) | "
        "all met | mediated: first entry on a turn |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, ds in datasets.items():
        values, ok = summary(ds), meets(summary(ds))
        worst = {"mediated_solved": float(ds.solved.sel(scenario="mediated").min()),
                 "mediated_in_range": float(ds.in_range.sel(scenario="mediated").min()),
                 "single_solved": float(ds.solved.sel(scenario="single").max())}  # fmt: skip
        cells = []
        n = ds.sizes["frame"] * ds.attrs["episodes"]  # episodes behind each mean
        for k, v in values.items():
            text = f"{100 * v:.1f}%"
            if k in worst:  # binomial standard error of the pooled rate, and the worst frame
                text += f" ± {100 * math.sqrt(v * (1 - v) / n):.2f} [{100 * worst[k]:.1f}%]"
            cells.append(text if ok[k] else f"**{text}**")
        entry = float(ds.entered_by_turn.sel(scenario="mediated").mean())
        met = "yes" if all(ok.values()) else "no"
        lines.append(f"| `{name}` | " + " | ".join(cells) + f" | {met} | {100 * entry:.0f}% |")
    lines += ["", "Candidates (constructor values of `MediatedInteractionEnv`):", ""]
    lines += [f"- `{name}`: `{ds.attrs['kwargs']}`" for name, ds in datasets.items()]
    for name in [n for n in ("v1", "v2") if n in datasets]:
        ds = datasets[name]
        lines += ["", f"## `{name}` per frame", "",
                  "| frame | mediated solved | mediated disc in range | single solved |",
                  "|---|---|---|---|"]  # fmt: skip
        for frame in ds.frame.values:
            m, s = ds.sel(frame=frame, scenario="mediated"), ds.sel(frame=frame, scenario="single")
            rates = (float(m.solved), float(m.in_range), float(s.solved))
            lines.append(f"| {frame} | " + " | ".join(f"{100 * r:.1f}%" for r in rates) + " |")
    lines += ["", "## Per-action displacement [m]", "",
              "Over every executed action that moved something, in all cells: how far the disc "
              "moved and how far the farthest-moving hook point moved.", "",
              "| candidate | kind | actions | disc mean | disc max | hook point mean | "
              "hook point max |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, ds in datasets.items():
        for kind in ds.kind.values:
            row = ds.displacement.sel(kind=kind).values
            if row[0]:
                lines.append(f"| `{name}` | {kind} | {int(row[0])} | " +
                             " | ".join(f"{x:.3f}" for x in row[1:]) + " |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--candidates", default=",".join(CANDIDATES))
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--scripted", type=int, default=40)
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--table-only", action="store_true", help="only regenerate the table")
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.table_only:
        for name in args.candidates.split(","):
            t = time.perf_counter()
            ds = measure(name, args.episodes, args.scripted, args.seed)
            ds.to_netcdf(OUT / f"{name}.nc")
            print(f"{name}: {summary(ds)} ({time.perf_counter() - t:.0f} s)", flush=True)
    datasets = {
        n: xr.load_dataset(OUT / f"{n}.nc") for n in CANDIDATES if (OUT / f"{n}.nc").exists()
    }
    TABLE.write_text(render(datasets))
    print(TABLE.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
