"""Draw the mediated-interaction world (the paper's Fig. 1) and its six action sets (Fig. 2).

Fig. 1: (a) a `single` and (b) a `mediated` start: walls, interaction range, goal area, disc, hook,
the five picking locations and the six perceived distances. Fig. 2: for each of the six frames,
the directions e1 (red) and e2 (blue) at each of the four object picks, in one configuration.

    python examples/draw_domain.py [--out paper/figures]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from domains.mediated import FRAMES, PICKS, MediatedInteractionEnv  # noqa: E402

PAPER_LABELS = dict(
    zip(FRAMES, ("2a World", "2b Centroid-Fixpoint", "2c Fixpoint-Fixpoint",
                 "2d Disc-Hook-Goal", "2e Disc-Hook-Fixpoint", "2f Goal-Hook-Fixpoint"),
        strict=True)
)  # fmt: skip
SYMBOLS = {"center": "O", "disc": "D", "hook_tip": "H", "corner": "K", "hook_end": "E"}


def draw_world(ax, env, *, distances=True, labels=True, half=None):
    """Draw the current configuration of ``env`` on ``ax``; return ``ax``."""
    physics = env.physics
    cfg = physics.config
    w = cfg.wall_half_size
    half = w + 0.25 if half is None else half
    ax.add_patch(Rectangle((-w, -w), 2 * w, 2 * w, fill=False, lw=3, ec="0.3"))
    ax.add_patch(Circle((0, 0), env.goal_radius, color="#b8dcb8", zorder=0))
    ax.add_patch(Circle((0, 0), env.interaction_radius, fill=False, ls="--", ec="#5560b0"))
    disc, tip, corner, end, centroid, angle = env._state
    points = {"center": (0.0, 0.0), "disc": disc, "hook_tip": tip, "corner": corner,
              "hook_end": end}  # fmt: skip
    if distances:
        for p in (tip, corner, end):
            for q in (disc, (0.0, 0.0)):
                ax.plot([p[0], q[0]], [p[1], q[1]], ls=":", lw=1, color="0.35", zorder=1)
    ax.add_patch(Circle(disc, cfg.disc_radius, color="#dc6e28", zorder=2))
    c, s = math.cos(angle), math.sin(angle)
    for box in physics.hook_geometry.boxes:
        world = [(centroid[0] + c * x - s * y, centroid[1] + s * x + c * y) for x, y in box]
        ax.add_patch(Polygon(world, closed=True, color="#3c5aaa", zorder=2))
    for name in PICKS:
        x, y = points[name]
        ax.plot(x, y, "o", color="k", ms=4, zorder=4)
        if labels:
            ax.annotate(SYMBOLS[name], (x, y), xytext=(4, 4), textcoords="offset points",
                        fontsize=9, zorder=5)  # fmt: skip
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def world_figure():
    """Fig. 1: the world in the single and the mediated scenario."""
    # World v1: the figures illustrate the committed (v1) results of paper/README.md.
    env = MediatedInteractionEnv(scenario="single", world="v1")
    # Constrained layout keeps the panel titles clear of the suptitle (tight_layout does not).
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.9), layout="constrained")
    for ax, (scenario, seed, title) in zip(
        axes, (("single", 3, "(a) single"), ("mediated", 5, "(b) mediated")), strict=True
    ):
        env.reset(seed=seed, options={"scenario": scenario})
        draw_world(ax, env)
        ax.set_title(title)
    fig.suptitle("The simulation world: range (dashed), goal area (green), disc, hook, picks")
    fig.get_layout_engine().set(w_pad=0.15, h_pad=0.12)  # inches between titles and panels
    return fig


def frames_figure():
    """Fig. 2: the directions e1, e2 of each frame at each pick, in one configuration."""
    env = MediatedInteractionEnv(scenario="single", world="v1")  # v1: every e2 is a push
    # One configuration with every pick in reach and no two frames alike.
    env.reset(options={"disc_position": (1.0, 0.75), "hook_position": (-0.55, -0.45),
                       "hook_angle": 0.35})  # fmt: skip
    fig, axes = plt.subplots(2, 3, figsize=(11, 8.0), layout="constrained")
    for ax, name in zip(axes.flat, FRAMES, strict=True):
        draw_world(ax, env, distances=False, half=2.2)
        for pick in PICKS[1:]:
            p = env.pick_position(pick)
            e1, e2 = env.frame_directions(pick, FRAMES[name])
            for e, colour in ((e1, "#c81e1e"), (e2, "#1e50c8")):
                tip = (p[0] + 0.5 * e[0], p[1] + 0.5 * e[1])
                style = dict(arrowstyle="->", color=colour, lw=1.8)
                ax.annotate("", xy=tip, xytext=p, arrowprops=style, zorder=6)
        ax.set_title(f"{PAPER_LABELS[name]}  ({name})", fontsize=10)
    fig.suptitle("The six action sets: e1 (red) and e2 (blue) at each pick")
    fig.get_layout_engine().set(w_pad=0.1, h_pad=0.12)
    return fig


def figure_world(path):
    _save(world_figure(), path)


def figure_frames(path):
    _save(frames_figure(), path)


def _save(fig, path):
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper/figures", type=Path)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    figure_world(args.out / "fig1_world.png")
    figure_frames(args.out / "fig2_frames.png")
    print(f"wrote {args.out / 'fig1_world.png'} and {args.out / 'fig2_frames.png'}")


if __name__ == "__main__":
    main()
