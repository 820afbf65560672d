"""How close is the kNN estimate of M to its true value in the study's deterministic domains?

    .venv/bin/python paper/study/knn_convergence.py [--sizes 25000 50000 100000 200000 400000]
        [--sets mountain_car/standard mountain_car/quarter acrobot/standard ...] [--seed 0]
        [--out paper/study/knn_convergence.md]

Descriptive, added after the pre-registration (it is none of H1-H3 and uses no learning
result). In Mountain Car and Acrobot without action noise the next state is a deterministic
function of (state, action), so an action set whose distinct forces (torques) move the system
to distinct next states has M = H(executed force): the entropy of the distinct values under a
uniform choice (ln 3 = 1.099 nats for three distinct forces, whatever their size), less only
where two forces happen to lead to the same next state (Mountain Car's left wall, where the car
stops). For each action set this script runs one uniformly random walk of the largest size
(the study's environment and resets, seeded from ``--seed``) and estimates M with
``ic.knn_control_information`` (the study's k = 3, standardised) on its first n transitions
for every size n, next to that entropy. The study's own walks have 10^5 transitions.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))

import validation_study as vs  # noqa: E402

import infocontrol as ic  # noqa: E402

DETERMINISTIC = ("mountain_car", "acrobot")  # the mediated world has action noise 0.1
DEFAULT_SETS = ["mountain_car/standard", "mountain_car/quarter", "acrobot/standard",
                "acrobot/quarter", "acrobot/strong"]  # fmt: skip


def entropy_of_values(values) -> float:
    """H of the distinct values of a uniformly chosen entry: ln 3 for (-1, 0, 1)."""
    _, counts = np.unique(np.asarray(values, dtype=float), return_counts=True)
    return ic.entropy(counts)  # plug-in, nats: the exact entropy of these proportions


def check_sets(names, protocol) -> list[tuple[str, str, dict]]:
    out = []
    for name in names:
        domain, _, action_set = name.partition("/")
        if domain not in DETERMINISTIC:
            raise SystemExit(f"--sets: {name!r} is not of {' or '.join(DETERMINISTIC)}.")
        spec = protocol["domains"][domain]["action_sets"].get(action_set)
        if spec is None or set(spec) - {"forces", "torques"}:  # noise makes M < H(values)
            raise SystemExit(f"--sets: {name!r} is not a noise-free action set of the protocol.")
        out.append((domain, action_set, spec))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+",
                        default=[25_000, 50_000, 100_000, 200_000, 400_000])  # fmt: skip
    parser.add_argument("--sets", nargs="+", default=DEFAULT_SETS, help="domain/action_set")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args(argv)
    if min(args.sizes) < 100:
        parser.error("--sizes must be at least 100 transitions each")
    protocol = vs.load_protocol()
    sets = check_sets(args.sets, protocol)
    sizes = sorted(set(args.sizes))
    k = protocol["predictors"]["knn"]["k"]
    units = vs.build_units(protocol, vs.SCALES["full"], domains=DETERMINISTIC)
    lines = ["| action set | H(force) | " + " | ".join(f"kNN, n = {n:,}" for n in sizes)
             + " |", "|---|---|" + "---|" * len(sizes)]  # fmt: skip
    seeds = np.random.SeedSequence(args.seed).spawn(len(sets))
    t0 = time.perf_counter()
    for (domain, action_set, spec), seed in zip(sets, seeds, strict=True):
        unit = next(u for u in units if u["key"] == f"{domain}/{action_set}")
        walk_seed, knn_seed = seed.spawn(2)
        tr = ic.random_walk(vs.make_env(unit), sizes[-1], rng=walk_seed, progress=False)
        values = [ic.knn_control_information(tr.observations[:n], tr.actions[:n],
                                             tr.next_observations[:n], k=k,
                                             rng=knn_seed).expected for n in sizes]  # fmt: skip
        truth = entropy_of_values(next(iter(spec.values())))
        lines.append(f"| {domain}/{action_set} | {truth:.3f} | "
                     + " | ".join(f"{v:.3f}" for v in values) + " |")  # fmt: skip
        print(lines[-1], flush=True)
    command = "python paper/study/knn_convergence.py " + " ".join(argv or sys.argv[1:])
    text = (f"Produced by `{command.strip()}` ({time.perf_counter() - t0:.0f} s). "
            f"M in nats. H(force), the entropy of the executed force or torque, is M wherever "
            "distinct forces lead to distinct next states (where they do not, as at Mountain "
            "Car's left wall, M is a little smaller).\n\n" + "\n".join(lines) + "\n")  # fmt: skip
    if args.out is not None:
        args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
