"""Pendulum-v1 with five torque tables: what cells measure, what kNN measures, and the truth.

The worked example of ``infocontrol.measure_control``'s docstring (issue 22). Each table is an
action set (``DiscreteActionSet``); every one is walked with uniform random actions and its
control information is estimated three ways:

- **from the equations**: the dynamics are deterministic, so in a state s the torques of a table
  lead to distinct next states unless the speed limit (|thdot| <= 8) makes two of them equal;
  M_s is the entropy of the distinct outcomes under uniform actions, averaged over the walk's
  states. This is the continuous M = I(A; S' | S) of the dynamics.
- **kNN** (``method="knn"``, k = 3): an estimate of that continuous M.
- **cells** (``method="cells"``, Grassberger) at several numbers of cells: control at the
  resolution of the cells, which grows with the number of cells, not with the samples.

Run (8 min wall, 2.4 min CPU, on the shared 2-core machine at the defaults)::

    .venv/bin/python examples/pendulum_resolution.py
    .venv/bin/python examples/pendulum_resolution.py --n-transitions 3000 --cells 60 --runs 1
"""

from __future__ import annotations

import argparse
import functools

import gymnasium as gym
import numpy as np

import infocontrol as ic

TABLES = {
    "five": [-2.0, -1.0, 0.0, 1.0, 2.0],
    "weak_three": [-0.5, 0.0, 0.5],
    "three": [-2.0, 0.0, 2.0],
    "three+noop_dup": [-2.0, 0.0, 0.0, 2.0],
    "bang_bang": [-2.0, 2.0],
}


def pendulum(torques):
    return ic.DiscreteActionSet(gym.make("Pendulum-v1"), torques)


def continuous_m(observations: np.ndarray, torques) -> float:
    """Mean over the states of the entropy (nats) of the distinct next states, from Pendulum's
    equations (gymnasium's ``PendulumEnv.step``, its default g, m, l, dt, limits)."""
    base = gym.make("Pendulum-v1").unwrapped
    theta = np.arctan2(observations[:, 1], observations[:, 0])
    speed = observations[:, 2]
    u = np.clip(np.asarray(torques, dtype=np.float32), -base.max_torque, base.max_torque)
    accel = 3 * base.g / (2 * base.l) * np.sin(theta)[:, None] + 3.0 / (base.m * base.l**2) * u
    nxt = np.clip(speed[:, None] + accel * base.dt, -base.max_speed, base.max_speed)
    entropies = []
    for row in nxt:
        _, counts = np.unique(row, return_counts=True)
        p = counts / counts.sum()
        entropies.append(float(-(p * np.log(p)).sum()))
    return float(np.mean(entropies))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-transitions", type=int, default=50_000)
    parser.add_argument("--cells", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.n_transitions < 10 or args.runs < 1 or min(args.cells) < 1:
        parser.error("--n-transitions must be >= 10, --runs and every --cells >= 1")

    envs = {name: functools.partial(pendulum, t) for name, t in TABLES.items()}
    common = dict(n_transitions=args.n_transitions, n_runs=args.runs, rng=args.seed,
                  progress=False)  # fmt: skip
    truth = {
        name: continuous_m(ic.random_walk(envs[name](), args.n_transitions, rng=0).observations, t)
        for name, t in TABLES.items()
    }
    knn = ic.rank_action_sets(envs, method="knn", **common)
    cells = {
        n: ic.rank_action_sets(envs, method="cells", n_cells=n, check_resolution=False, **common)
        for n in args.cells
    }

    header = ["action set", "M from the equations", "kNN (k=3)"]
    header += [
        f"cells, {n} (diameter {float(cells[n].cell_diameter.mean()):.2f} sd)" for n in cells
    ]
    print(f"N = {args.n_transitions} transitions, {args.runs} runs; mean over runs (nats)\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name in TABLES:
        row = [name, f"{truth[name]:.3f}"]
        row.append(f"{float(knn.mean_expected_mutual_information.sel(action_set=name)):.3f}")
        for n in cells:
            row.append(
                f"{float(cells[n].mean_expected_mutual_information.sel(action_set=name)):.3f}"
            )
        print("| " + " | ".join(row) + " |")
    print("\norder by the equations:", " > ".join(sorted(truth, key=truth.get, reverse=True)))
    for label, ds in [("kNN", knn)] + [(f"cells {n}", cells[n]) for n in cells]:
        mean = ds.mean_expected_mutual_information.to_series()
        print(f"order by {label}:", " > ".join(mean.sort_values(ascending=False).index))


if __name__ == "__main__":
    main()
