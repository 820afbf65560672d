"""Mountain Car with tile coding: does infocontrol's Q(lambda) learn at Sutton & Barto's level?

Sutton & Barto (2nd ed., Fig. 12.10) run Sarsa(lambda) with replacing traces on Mountain Car,
8 tilings of 8x8 tiles, epsilon 0 (optimistic zero start), gamma 1, and average the steps per
episode over the first 50 episodes: ~180 steps at their best (lambda ~0.9-0.95, alpha ~1/8 per
tiling), ~210-230 at lambda 0-0.5. With epsilon 0 and random tie-breaking, QLambda's naive
Q(lambda) is exactly that Sarsa(lambda) (the target action is the behaviour action).

This script
1. runs ``run_learning`` (the learning-curve protocol) for several runs at lambda 0.9,
   alpha 0.5/8, and reports the mean episode length over the first 50 learning episodes;
2. sweeps alpha for a few lambdas (first 50 episodes each), as in S&B's Fig. 12.10;
3. writes a three-panel figure (default examples/figures/mountain_car.png, the user guide's; a
   ``--quick`` run writes results/mountain_car_quick.png instead, never the guide's figure).

Run:  python examples/mountain_car.py            (about 1-2 minutes on 2 cores)
      python examples/mountain_car.py --quick    (seconds; a smoke test)
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from infocontrol.learning import QLambda, TileCoding, run_learning

# S&B's tile-coding box for Mountain Car: position in [-1.2, 0.5], velocity in [-0.07, 0.07].
LOW, HIGH = [-1.2, -0.07], [0.5, 0.07]
SB_RANGE = (180.0, 230.0)  # S&B Fig. 12.10, steps per episode over the first 50 episodes
# A smoke test's near-empty figure must not replace the guide's (results/ is not committed):
# the checkout's results/, or the current directory's when the script runs outside a checkout.
ROOT = Path(__file__).resolve().parents[1]
QUICK_OUT = (
    (ROOT if (ROOT / "infocontrol").is_dir() else Path.cwd()) / "results" / "mountain_car_quick.png"
)


@dataclass
class Config:
    """What the script runs (defaults: the full version)."""

    runs: int = 10
    """Independent runs per setting (S&B average 100)."""
    lam: float = 0.9
    """Trace decay of the main runs."""
    alpha_times_tilings: float = 0.5
    """Step size of the main runs, times the number of tilings (8)."""
    total_steps: int = 20_000
    """Learning steps of each run_learning call (>= 50 episodes at S&B's level)."""
    n_checkpoints: int = 10
    """Greedy evaluations after step 0."""
    eval_episodes: int = 10
    """Episodes per greedy evaluation."""
    eval_cap: int = 2_000
    """Evaluation episodes are cut after this many steps (the untrained greedy policy wanders)."""
    sweep_lams: list[float] = field(default_factory=lambda: [0.0, 0.5, 0.9, 0.95])
    """Lambdas of the sweep."""
    sweep_alphas: list[float] = field(
        default_factory=lambda: [0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5, 1.8]
    )
    """Alphas of the sweep, times the number of tilings."""
    sweep_runs: int = 5
    """Runs per point of the sweep."""
    seed: int = 2017
    out: Path = Path(__file__).parent / "figures" / "mountain_car.png"


def make_env():
    return gym.make("MountainCar-v0", max_episode_steps=10_000)


def make_agent(lam, alpha_times_tilings, seed):
    rep = TileCoding(LOW, HIGH, n_tilings=8, tiles_per_dim=8)
    return QLambda(
        rep,
        3,
        lam=lam,
        gamma=1.0,
        epsilon=0.0,
        step_size=alpha_times_tilings / 8,
        traces="replacing",
        rng=seed,
    )


def first_episodes(lam, alpha_times_tilings, agent_seed, env_seed, n_episodes=50):
    """Episode lengths of the first ``n_episodes`` episodes (step-by-step API)."""
    env = make_env()
    agent = make_agent(lam, alpha_times_tilings, agent_seed)
    obs, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    lengths = []
    for _ in range(n_episodes):
        a, n = agent.reset(obs), 0
        while a >= 0:
            obs, r, terminated, truncated, _ = env.step(a)
            a = agent.update(obs, r, terminated, truncated)
            n += 1
        lengths.append(n)
        obs, _ = env.reset()
    return np.array(lengths)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=Config.runs)
    parser.add_argument("--quick", action="store_true", help="tiny budget (smoke test)")
    parser.add_argument(
        "--out", type=Path, default=None,
        help=f"figure to write (default {Config.out}; with --quick {QUICK_OUT})",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.out is None:
        args.out = QUICK_OUT if args.quick else Config.out
    cfg = Config(runs=args.runs, out=args.out)
    if args.quick:
        cfg = Config(
            runs=1,
            total_steps=8_000,
            n_checkpoints=2,
            eval_episodes=1,
            eval_cap=200,
            sweep_lams=[0.9],
            sweep_alphas=[0.5],
            sweep_runs=1,
            out=args.out,
        )
    n_first = 3 if args.quick else 50
    seeds = np.random.SeedSequence(cfg.seed).spawn(3)
    t0 = time.perf_counter()

    # 1. The protocol, several runs.
    datasets = []
    for run_seed in seeds[0].spawn(cfg.runs):
        agent_seed, env_seed = run_seed.spawn(2)
        agent = make_agent(cfg.lam, cfg.alpha_times_tilings, agent_seed)
        datasets.append(
            run_learning(
                make_env,
                agent,
                total_steps=cfg.total_steps,
                n_checkpoints=cfg.n_checkpoints,
                eval_episodes=cfg.eval_episodes,
                rng=env_seed,
                progress=False,
                eval_max_episode_steps=cfg.eval_cap,
            )
        )
    n_common = min(ds.sizes["episode"] for ds in datasets)
    lengths = np.array([ds["episode_length"].values[:n_common] for ds in datasets])
    if n_common < n_first:
        raise SystemExit(f"only {n_common} episodes in {cfg.total_steps} steps; raise total_steps")
    per_run = lengths[:, :n_first].mean(axis=1)
    sem = per_run.std(ddof=1) / np.sqrt(len(per_run)) if len(per_run) > 1 else float("nan")
    print(
        f"Q(lambda) lambda={cfg.lam}, alpha={cfg.alpha_times_tilings}/8, {cfg.runs} runs: "
        f"mean steps per episode over the first {n_first} episodes = "
        f"{per_run.mean():.1f} +- {sem:.1f} (SEM); Sutton & Barto Fig. 12.10: "
        f"~{SB_RANGE[0]:.0f}-{SB_RANGE[1]:.0f}"
    )

    # 2. The alpha x lambda sweep of S&B's Fig. 12.10.
    sweep = np.zeros((len(cfg.sweep_lams), len(cfg.sweep_alphas)))
    # The same (agent, env) seeds at every point of the sweep: common random numbers.
    sweep_seeds = [run.spawn(2) for run in seeds[1].spawn(cfg.sweep_runs)]
    for i, lam in enumerate(cfg.sweep_lams):
        for j, alpha in enumerate(cfg.sweep_alphas):
            sweep[i, j] = np.mean(
                [first_episodes(lam, alpha, *pair, n_first).mean() for pair in sweep_seeds]
            )
        best = int(np.argmin(sweep[i]))
        print(
            f"  sweep lambda={lam}: best alpha={cfg.sweep_alphas[best]}/8 -> "
            f"{sweep[i, best]:.1f} steps per episode"
        )
    print(f"({time.perf_counter() - t0:.0f} s)")

    # 3. The figure.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    ax = axes[0]
    episodes = np.arange(1, n_common + 1)
    ax.plot(episodes, lengths.mean(axis=0), color="C0")
    ax.fill_between(
        episodes,
        np.percentile(lengths, 25, axis=0),
        np.percentile(lengths, 75, axis=0),
        color="C0",
        alpha=0.25,
    )
    ax.set(
        yscale="log",
        xlabel="episode",
        ylabel="steps per episode (log)",
        title=f"learning episodes, mean of {cfg.runs} runs (IQR shaded)",
    )
    ax = axes[1]
    steps = datasets[0]["step"].values
    evals = np.array([ds["mean_episode_length"].values for ds in datasets])
    ax.plot(steps / 1000, evals.mean(axis=0), marker="o", color="C1")
    ax.set(
        yscale="log",
        xlabel="learning steps (thousands)",
        ylabel="greedy episode length (log)",
        title=f"checkpoints: {cfg.eval_episodes} greedy episodes, cap {cfg.eval_cap}",
    )
    ax = axes[2]
    for i, lam in enumerate(cfg.sweep_lams):
        ax.plot(cfg.sweep_alphas, sweep[i], marker="o", label=f"lambda={lam}")
    ax.axhspan(*SB_RANGE, color="0.85", zorder=0, label="S&B Fig. 12.10 range")
    ax.set(
        xlabel="alpha x number of tilings (8)",
        ylabel=f"steps/episode, first {n_first}",
        title=f"first {n_first} episodes, {cfg.sweep_runs} runs per point",
        ylim=(150, 400),
    )
    ax.legend(fontsize=8)
    fig.suptitle("Mountain Car, 8 tilings of 8x8, epsilon 0, gamma 1, replacing traces")
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(cfg.out, dpi=110)
    print(f"wrote {cfg.out}")
    return per_run.mean()


if __name__ == "__main__":
    main()
