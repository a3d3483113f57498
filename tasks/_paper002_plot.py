"""Replay drawings of the paper-002 tasks (Blynel & Floreano 2002, figures 7 and 13).

``render(task, rollout, path, params)`` draws a rollout of ``jaxevo_tasks.paper002``:

- RL task (figure 7): the arena with the robot's line, and the robot's x position
  against time over the epoch's trials, each trial shaded on the side of its reward
  area, the steps on the reward area marked.
- Light-switch task (figure 13): one panel per trial with that trial's arena, the path
  before the light went on (blue) and after (orange), the switch point starred.

A ``.gif`` path animates the first trial with ``jaxevo.plot.world.animate_rollout``.
matplotlib is used through ``Figure`` and the Agg canvas (no pyplot).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.plot.world import animate_rollout, draw_arena, draw_robot

MAX_PANELS = 5


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def render(task: Any, rollout: Mapping[str, Any], path: Path, params: Any) -> None:
    """Draw a paper-002 rollout to ``path`` (.png, or .gif animating trial 0)."""
    rollout = {k: np.asarray(v) for k, v in rollout.items()}
    suffix = path.suffix.lower()
    if suffix not in (".png", ".gif"):
        raise ValueError(f"replay output {path} must end in .png or .gif")
    if task.family == "rl":
        arenas = [task.trial_arena(int(s), params.env) for s in _per_trial(rollout)]
    else:
        arenas = [_lightswitch_arena(task, rollout, i) for i in range(task.n_trials)]
    if suffix == ".gif":
        first = rollout["trial"] == 0
        light = rollout.get("light_on")
        animate_rollout(
            arenas[0],
            rollout["pose"][first],
            path,
            radius=float(np.asarray(params.env.robot.radius)),
            light_on=None if light is None else light[first][:, None],
            stride=2,
        )
        return
    if task.family == "rl":
        fig = _draw_rl(task, rollout, arenas, params)
    else:
        fig = _draw_lightswitch(task, rollout, arenas, params)
    fig.savefig(path, dpi=90)


def _per_trial(rollout: Mapping[str, np.ndarray]) -> np.ndarray:
    """Reward side of each trial (RL rollouts)."""
    trial = rollout["trial"]
    starts = np.flatnonzero(np.r_[True, trial[1:] != trial[:-1]])
    return rollout["reward_side"][starts]


def _lightswitch_arena(task: Any, rollout: Mapping[str, np.ndarray], trial: int):
    first = int(np.flatnonzero(rollout["trial"] == trial)[0])
    base = task.base_arena
    return base.replace(
        walls=rollout["walls"][first],
        wall_shade=rollout["wall_shade"][first],
        rect_zones=rollout["rect_zones"][first],
        lights=rollout["light_xy"][first][None, :],
    )


def _draw_rl(task, rollout, arenas, params):
    fig = _figure(8.0, 6.0)
    top, bottom = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1, 1.3]})
    draw_arena(top, arenas[0])
    pose = rollout["pose"]
    top.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=2, alpha=0.6, zorder=5)
    draw_robot(top, pose[0], float(np.asarray(params.env.robot.radius)))
    top.set_title(f"{task.name}: arena of trial 1 (reward {_side(arenas, 0)})")
    n_steps, sides = task.n_steps, _per_trial(rollout)
    t = np.arange(len(pose))
    length = task.arena_length
    for i, side in enumerate(sides):
        lo, hi = (
            (0.0, task.area_depth) if side == 0 else (length - task.area_depth, length)
        )
        bottom.fill_between(
            [i * n_steps, (i + 1) * n_steps], lo, hi, color="0.8", lw=0, zorder=0
        )
        bottom.axvline(i * n_steps, color="0.6", lw=0.8, ls=":")
    bottom.plot(t, pose[:, 0], color="tab:blue", lw=1.2, label="x")
    on = rollout["on_reward"].astype(bool)
    bottom.plot(t[on], pose[on, 0], ".", color="tab:green", ms=2, label="on reward")
    bottom.set_xlim(0, len(pose))
    bottom.set_ylim(0.0, length)
    bottom.set_xlabel("step (trials separated by dotted lines)")
    bottom.set_ylabel("x (m); grey = reward area")
    left = int(on[np.repeat(sides == 0, n_steps)].sum())
    right = int(on[np.repeat(sides == 1, n_steps)].sum())
    bottom.set_title(
        f"steps on the reward area: left trials {left}, right trials {right}"
    )
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def _side(arenas, i) -> str:
    level = np.asarray(arenas[i].rect_level)
    return "left" if level[0] < level[1] else "right"


def _draw_lightswitch(task, rollout, arenas, params):
    n = min(task.n_trials, MAX_PANELS)
    aspect = task.arena_width / task.arena_length
    fig = _figure(4.2 * n, 4.2 * aspect + 1.0)
    axes = np.atleast_1d(fig.subplots(1, n))
    radius = float(np.asarray(params.env.robot.radius))
    for i, ax in enumerate(axes):
        sel = rollout["trial"] == i
        pose, light = rollout["pose"][sel], rollout["light_on"][sel].astype(bool)
        draw_arena(ax, arenas[i], light_on=[bool(light[-1])])
        dark = np.r_[~light[1:], False] | ~light
        ax.plot(pose[dark, 0], pose[dark, 1], color="tab:blue", lw=1.2, zorder=5)
        ax.plot(pose[light, 0], pose[light, 1], color="tab:orange", lw=1.2, zorder=5)
        if light.any():
            k = int(np.argmax(light))
            ax.plot(pose[k, 0], pose[k, 1], "*", color="red", ms=10, zorder=8)
        draw_robot(ax, pose[-1], radius)
        lit = int(rollout["lit_area"][sel].sum())
        ax.set_title(
            f"trial {i + 1}: {lit}/{task.n_steps} lit steps on grey", fontsize=9
        )
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{task.name}: blue = light off, orange = light on, * = switched")
    fig.tight_layout()
    return fig


def plot_curves(run_dir: str | Path, path: str | Path, note: str = "") -> dict:
    """Figure 6/8/11/12-style fitness curves of a run directory's ``metrics.csv``.

    Thick line: the generation's best individual, mean over the replications (band:
    min-max over them); thin line: population mean; dotted: the best replication's
    best individual. Returns the numbers drawn, per generation.
    """
    from jaxevo.runner import rundir
    from jaxevo.runner.evolve import load_config

    config = load_config(run_dir)
    _, metrics = rundir.read_metrics(Path(run_dir) / rundir.METRICS)
    best = np.asarray(metrics["best"][:, 0, :], np.float64)  # (G, R)
    mean = np.asarray(metrics["mean"][:, 0, :], np.float64)
    top = int(np.argmax(best[-1]))
    g = np.arange(best.shape[0])
    fig = _figure(5.0, 3.4)
    ax = fig.subplots()
    ax.fill_between(g, best.min(axis=1), best.max(axis=1), color="tab:blue", alpha=0.2)
    ax.plot(g, best.mean(axis=1), color="tab:blue", lw=2.2, label="best (mean, band)")
    ax.plot(g, mean.mean(axis=1), color="tab:blue", lw=0.8, label="population mean")
    ax.plot(g, best[:, top], ":", color="k", lw=1.2, label="best replication")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    title = f"{config.task}: {len(config.seeds)} seeds, pop {config.pop_size}"
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(Path(path), dpi=80)
    return {
        "best_mean": best.mean(axis=1),
        "best_min": best.min(axis=1),
        "best_max": best.max(axis=1),
        "population_mean": mean.mean(axis=1),
    }


def main(argv=None) -> int:
    """``python -m jaxevo_tasks._paper002_plot RUN_DIR OUT.png``: draw a run's curves."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m jaxevo_tasks._paper002_plot")
    parser.add_argument("run_dir")
    parser.add_argument("out", help="the .png to write")
    parser.add_argument("--note", default="", help="second title line")
    args = parser.parse_args(argv)
    try:
        plot_curves(args.run_dir, args.out, args.note)
    except ValueError as err:
        print(f"plot: error: {str(err).splitlines()[0]}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
