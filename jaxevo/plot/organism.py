"""Organism plots and videos: tracking, joint angles, fitness per module, MuJoCo render.

Paper 003 (papers/snn-cpg-organisms.txt, section 4.3) shows for every run the tracking
of the organism's centre in the arena (figures 4.18, 4.39, 4.74), the commanded (solid)
and actual (dashed) hinge positions per module (figures 4.9 ff.) and the fitness per
generation. matplotlib is imported lazily and used through ``Figure`` + the Agg canvas
(no pyplot). Videos use MuJoCo's offscreen renderer, which needs an OpenGL context: set
``MUJOCO_GL=egl`` (or ``osmesa``) before ``mujoco`` is first imported on a headless
machine; without one ``render_video`` raises a ``RuntimeError`` saying so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _figure(width: float, height: float, rows: int = 1, cols: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _save(fig, path: str | Path | None):
    if path is not None:
        fig.tight_layout()
        fig.savefig(path, dpi=100)
    return fig


def tracking(
    com_xy,
    *,
    labels: Sequence[str] | None = None,
    title: str = "tracking",
    path: str | Path | None = None,
):
    """x-y path of one or more centres of mass, start dot and end cross.

    Args:
      com_xy: (T, 2) array, or a sequence of them (e.g. the organism, then each part
        after undocking, as the paper's figure 4.74).
      labels: one legend label per path.
      path: write a PNG here when given.

    Returns:
      the matplotlib Figure.
    """
    paths = (
        [np.asarray(com_xy)]
        if np.ndim(com_xy) == 2
        else [np.asarray(p) for p in com_xy]
    )
    for p in paths:
        if p.ndim != 2 or p.shape[-1] != 2:
            raise ValueError(
                f"tracking: each path must have shape (T, 2), got {p.shape}."
            )
    if labels is not None and len(labels) != len(paths):
        raise ValueError(f"tracking: {len(paths)} paths but {len(labels)} labels.")
    fig, axes = _figure(5, 5)
    ax = axes[0, 0]
    for k, p in enumerate(paths):
        colour = COLOURS[k % len(COLOURS)]
        ax.plot(
            p[:, 0], p[:, 1], color=colour, label=None if labels is None else labels[k]
        )
        ax.plot(p[0, 0], p[0, 1], "o", color=colour)
        ax.plot(p[-1, 0], p[-1, 1], "x", color=colour)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if labels is not None:
        ax.legend()
    return _save(fig, path)


def joint_angles(
    commands,
    hinge,
    *,
    dt: float = 0.1,
    module_names: Sequence[str] | None = None,
    path: str | Path | None = None,
):
    """Per module: commanded (solid, held per frame) and actual (dashed) hinge position.

    Args:
      commands, hinge: (T, n_modules) in command units (-1..1 = -90..+90 degrees).
      dt: seconds per frame.
      module_names: subplot titles (default "module 1".."module n", the paper's ids).
    """
    commands, hinge = np.asarray(commands), np.asarray(hinge)
    if commands.shape != hinge.shape or commands.ndim != 2:
        raise ValueError(
            f"joint_angles: commands and hinge must both be (T, n_modules), got "
            f"{commands.shape} and {hinge.shape}."
        )
    n = commands.shape[1]
    names = module_names or [f"module {i + 1}" for i in range(n)]
    fig, axes = _figure(8, 1.6 * n, rows=n)
    t = np.arange(commands.shape[0]) * dt
    for i in range(n):
        ax = axes[i, 0]
        ax.step(t, commands[:, i], where="pre", color="tab:blue", label="command")
        ax.plot(t, hinge[:, i], "--", color="tab:red", label="actual")
        ax.set_ylim(-1.1, 1.1)
        ax.set_ylabel(names[i])
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def fitness_per_generation(
    fitness,
    *,
    labels: Sequence[str] | None = None,
    ylabel: str = "fitness",
    path: str | Path | None = None,
):
    """Fitness (G,) or (G, n_modules) per generation, one line per module."""
    fitness = np.asarray(fitness, dtype=np.float64)
    if fitness.ndim == 1:
        fitness = fitness[:, None]
    if fitness.ndim != 2:
        raise ValueError(
            f"fitness_per_generation: want (G,) or (G, k), got {fitness.shape}."
        )
    fig, axes = _figure(6, 3.5)
    ax = axes[0, 0]
    gens = np.arange(fitness.shape[0])
    for k in range(fitness.shape[1]):
        label = None if labels is None else labels[k]
        ax.plot(
            gens,
            np.where(np.isfinite(fitness[:, k]), fitness[:, k], np.nan),
            label=label,
        )
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if labels is not None:
        ax.legend()
    return _save(fig, path)


def render_frames(
    env, qpos, *, width: int = 320, height: int = 240, distance: float = 1.2
):
    """RGB frames (T, height, width, 3) uint8 of the organism at each qpos (T, nq).

    The camera follows the centre of mass from above and behind (azimuth 90 degrees,
    elevation -35 degrees). Needs an OpenGL context (see the module docstring).
    """
    import mujoco

    qpos = np.asarray(qpos, dtype=np.float64)
    model = env.mj_model
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(
            f"render_frames: qpos must be (T, {model.nq}), got {qpos.shape}."
        )
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # no OpenGL context on this machine
        raise RuntimeError(
            "render_frames: MuJoCo could not create an OpenGL context ("
            f"{type(err).__name__}: {err}); set MUJOCO_GL=egl or osmesa before "
            "importing mujoco, or skip the video (the plots need no OpenGL)."
        ) from err
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.distance, camera.azimuth, camera.elevation = distance, 90.0, -35.0
    weights = np.asarray(env.body_weight, dtype=np.float64)
    frames = []
    try:
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            camera.lookat[:] = weights @ data.xipos
            renderer.update_scene(data, camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames)


def render_video(env, qpos, path: str | Path, *, fps: float = 10.0, **kwargs) -> int:
    """Write the frames of ``render_frames`` to ``path`` (.gif or .mp4); returns count."""
    import imageio.v2 as imageio

    frames = render_frames(env, qpos, **kwargs)
    path = Path(path)
    if path.suffix == ".gif":
        imageio.mimsave(path, list(frames), duration=1.0 / fps, loop=0)
        return len(frames)
    try:
        imageio.mimsave(path, list(frames), fps=fps)
    except Exception as err:  # e.g. .mp4 without the imageio-ffmpeg plugin
        raise RuntimeError(
            f"render_video: could not write {path.name} ({err}); write a .gif "
            "instead, or install imageio-ffmpeg for .mp4."
        ) from err
    return len(frames)


def try_render_video(env, qpos, path: str | Path, **kwargs) -> str | None:
    """``render_video``, but a missing OpenGL context gives one line instead of raising.

    Returns:
      None when the video was written, else the one-line reason it was not.
    """
    try:
        render_video(env, qpos, path, **kwargs)
    except RuntimeError as err:
        return f"no video written to {Path(path).name}: {str(err).splitlines()[0]}"
    return None
