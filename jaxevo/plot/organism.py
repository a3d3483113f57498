"""Organism plots and videos: tracking, joint angles, fitness per module, MuJoCo render.

Paper 003 (the SNN-CPG organisms thesis, section 4.3) shows for every run the tracking
of the organism's centre in the arena (figures 4.18, 4.39, 4.74), the commanded (solid)
and actual (dashed) hinge positions per module (figures 4.9 ff.) and the fitness per
generation. matplotlib is imported lazily and used through ``Figure`` + the Agg canvas
(no pyplot). Videos use MuJoCo's offscreen renderer, which needs an OpenGL context: set
``MUJOCO_GL=egl`` (or ``osmesa``) before ``mujoco`` is first imported on a headless
machine; without one ``render_video`` raises a ``RuntimeError`` saying so. Frames are
640 x 480 with each module in its own bright colour over a dark floor marked by a 10 cm
grid (so the motion shows while the camera follows the organism), and a caption (title,
step, time, fitness so far); display frames between two control frames interpolate
``qpos`` linearly (``interpolate``). ``.mp4`` needs the ``imageio-ffmpeg`` package.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
# Module colours in the rendered video (RGBA), and the floor's.
MODULE_RGBA = (
    (1.0, 0.55, 0.1, 1.0),
    (0.2, 0.7, 1.0, 1.0),
    (0.4, 0.9, 0.3, 1.0),
    (1.0, 0.3, 0.4, 1.0),
    (0.8, 0.5, 1.0, 1.0),
    (1.0, 0.9, 0.2, 1.0),
)
FLOOR_RGBA = (0.16, 0.18, 0.22, 1.0)
GRID_RGBA = (0.45, 0.5, 0.58, 1.0)
GRID_STEP = 0.1  # metres between floor grid lines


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


def _colour_model(model):
    """A copy of ``model`` with bright per-module colours and a dark floor."""
    import mujoco

    model = copy.deepcopy(model)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        match = re.match(r"m(\d+)[ab]_box$", name)
        if match:
            model.geom_rgba[g] = MODULE_RGBA[int(match[1]) % len(MODULE_RGBA)]
        elif name == "floor":
            model.geom_rgba[g] = FLOOR_RGBA
    return model


def _add_grid(scene, centre, half: float = 1.0) -> None:
    """Thin floor lines every ``GRID_STEP`` metres around ``centre`` (x, y)."""
    import mujoco

    rgba = np.asarray(GRID_RGBA, np.float32)
    eye = np.eye(3).reshape(-1)
    lo = np.floor((np.asarray(centre[:2]) - half) / GRID_STEP) * GRID_STEP
    ticks = [lo + k * GRID_STEP for k in range(int(2 * half / GRID_STEP) + 2)]
    for axis in (0, 1):
        for tick in ticks:
            if scene.ngeom >= scene.maxgeom:
                return
            pos = np.array([centre[0], centre[1], 0.0005])
            pos[axis] = tick[axis]
            size = np.array([half, half, 0.0005])
            size[axis] = 0.002
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_BOX,
                size,
                pos,
                eye,
                rgba,
            )
            scene.ngeom += 1


def _interpolate(qpos: np.ndarray, factor: int) -> np.ndarray:
    """``factor`` display frames per control frame, linear in ``qpos``."""
    if factor <= 1 or len(qpos) < 2:
        return qpos
    t = np.arange((len(qpos) - 1) * factor + 1) / factor
    k = np.minimum(t.astype(int), len(qpos) - 2)
    w = (t - k)[:, None]
    return (1 - w) * qpos[k] + w * qpos[k + 1]


def render_frames(
    env, qpos, *, width: int = 640, height: int = 480, distance: float = 1.2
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
    model = _colour_model(model)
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
            _add_grid(renderer.scene, camera.lookat)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames)


def caption(frames: np.ndarray, lines: Sequence[Sequence[str]]) -> np.ndarray:
    """Frames with text lines (one list per frame) on a dark box, top left."""
    from PIL import Image, ImageDraw, ImageFont

    try:
        font = ImageFont.load_default(size=max(12, frames.shape[1] // 28))
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        font = ImageFont.load_default()
    out = []
    for frame, text in zip(frames, lines, strict=True):
        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image, "RGBA")
        box = draw.multiline_textbbox((10, 8), "\n".join(text), font=font)
        draw.rectangle(
            (box[0] - 6, box[1] - 4, box[2] + 6, box[3] + 4), fill=(0, 0, 0, 170)
        )
        draw.multiline_text((10, 8), "\n".join(text), font=font, fill="white")
        out.append(np.asarray(image))
    return np.stack(out)


def render_video(
    env,
    qpos,
    path: str | Path,
    *,
    fps: float = 10.0,
    title: str = "",
    fitness=None,
    interpolate: int = 1,
    **kwargs,
) -> int:
    """Write the frames of ``render_frames`` to ``path`` (.gif or .mp4); returns count.

    Args:
      env: the organism environment (``mj_model``, ``body_weight``, ``control_dt``).
      qpos: (T, nq) one row per control frame.
      path: ``.gif``, or ``.mp4`` with the ``imageio-ffmpeg`` package installed.
      fps: control frames per second of video (10 = real time at 0.1 s per frame).
      title: the caption's first line.
      fitness: optional (T,) fitness so far after each control frame, captioned.
      interpolate: display frames per control frame.
    """
    import imageio.v2 as imageio

    from jaxevo.plot.curves import check_mp4

    path = Path(path)
    if path.suffix.lower() == ".mp4":
        check_mp4()
    qpos = np.asarray(qpos, dtype=np.float64)
    shown = _interpolate(qpos, interpolate)
    frames = render_frames(env, shown, **kwargs)
    factor = max(1, interpolate)
    dt = float(getattr(env, "control_dt", 0.1))
    lines = []
    for i in range(len(frames)):
        step = min(len(qpos) - 1, i // factor)
        text = [title] if title else []
        text.append(f"step {step + 1}/{len(qpos)}   t = {(i / factor + 1) * dt:.1f} s")
        if fitness is not None:
            text.append(f"fitness so far {float(np.asarray(fitness)[step]):.4g}")
        lines.append(text)
    frames = caption(frames, lines)
    rate = fps * factor
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, list(frames), duration=1000.0 / rate, loop=0)
        return len(frames)
    try:
        imageio.mimsave(path, list(frames), fps=rate)
    except Exception as err:
        raise RuntimeError(
            f"render_video: could not write {path.name} ({err}); write a .gif instead"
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
