"""Drawing the 2D world: arenas, trajectories, sensor rays, rollout animations.

matplotlib is imported lazily and used through ``Figure`` + the Agg canvas (no pyplot,
no global backend switch). Inputs are one unbatched ``Arena`` and poses as (T, 3)
(x, y, heading) arrays, e.g. ``info.pose`` stacked by ``lax.scan``. Shades and floor
levels are drawn as grey levels (1 white, 0 black); lights are yellow when on.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

TRAJECTORY_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _np(tree):
    import jax

    return jax.tree_util.tree_map(np.asarray, tree)


def _check_arena(arena):
    if np.ndim(arena.walls) != 2:
        raise ValueError(
            "plot: give one unbatched arena (walls (W, 4)); index a batch first, "
            "e.g. jax.tree.map(lambda x: x[0], arenas)"
        )
    return _np(arena)


def _grey(level: float) -> str:
    return str(float(np.clip(level, 0.0, 1.0)))


def _new_figure(arena, size: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x0, y0, x1, y1 = (float(v) for v in arena.bounds)
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    fig = Figure(figsize=(size, max(size * aspect, 1.5)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    return fig, ax


def draw_arena(ax, arena, *, light_on: Sequence[bool] | None = None) -> None:
    """Draw floor, zones, walls, cylinders and lights of an unbatched arena on ``ax``."""
    from matplotlib.patches import Circle, Rectangle

    arena = _check_arena(arena)
    x0, y0, x1, y1 = (float(v) for v in arena.bounds)
    margin = 0.03 * max(x1 - x0, y1 - y0)
    ax.add_patch(
        Rectangle((x0, y0), x1 - x0, y1 - y0, color=_grey(arena.floor_level), zorder=0)
    )
    for rect, level, on in zip(
        arena.rect_zones, arena.rect_level, arena.rect_mask, strict=True
    ):
        if on:
            ax.add_patch(
                Rectangle(
                    (rect[0], rect[1]),
                    rect[2] - rect[0],
                    rect[3] - rect[1],
                    facecolor=_grey(level),
                    edgecolor="0.6",
                    linestyle=":",
                    zorder=1,
                )
            )
    for circ, level, on in zip(
        arena.circle_zones, arena.circle_level, arena.circle_mask, strict=True
    ):
        if on:
            ax.add_patch(
                Circle(
                    (circ[0], circ[1]),
                    circ[2],
                    facecolor=_grey(level),
                    edgecolor="0.6",
                    linestyle=":",
                    zorder=1,
                )
            )
    for wall, shade, on in zip(
        arena.walls, arena.wall_shade, arena.wall_mask, strict=True
    ):
        if on:
            xs, ys = [wall[0], wall[2]], [wall[1], wall[3]]
            ax.plot(xs, ys, color="k", linewidth=4.5, solid_capstyle="round", zorder=3)
            ax.plot(xs, ys, color=_grey(shade), linewidth=3, zorder=4)
    for cyl, shade, on in zip(
        arena.cylinders, arena.cylinder_shade, arena.cylinder_mask, strict=True
    ):
        if on:
            ax.add_patch(
                Circle(
                    (cyl[0], cyl[1]),
                    cyl[2],
                    facecolor=_grey(shade),
                    edgecolor="k",
                    zorder=4,
                )
            )
    lit = arena.light_on if light_on is None else np.asarray(light_on)
    for pos, on, used in zip(arena.lights, lit, arena.light_mask, strict=True):
        if used:
            ax.plot(
                pos[0],
                pos[1],
                marker="*",
                markersize=14,
                markerfacecolor="gold" if on else "none",
                markeredgecolor="darkorange",
                zorder=6,
            )
    ax.set_xlim(x0 - margin, x1 + margin)
    ax.set_ylim(y0 - margin, y1 + margin)
    ax.set_aspect("equal")


def draw_robot(ax, pose, radius: float, *, colour: str = "tab:blue", alpha=1.0):
    """Draw a robot body (circle) with a heading tick at ``pose`` (x, y, heading)."""
    from matplotlib.patches import Circle

    x, y, h = (float(v) for v in np.asarray(pose)[:3])
    ax.add_patch(
        Circle(
            (x, y),
            radius,
            facecolor="none",
            edgecolor=colour,
            lw=1.5,
            alpha=alpha,
            zorder=7,
        )
    )
    ax.plot(
        [x, x + radius * np.cos(h)],
        [y, y + radius * np.sin(h)],
        color=colour,
        lw=1.5,
        alpha=alpha,
        zorder=7,
    )


def _as_trajectories(trajectories) -> list[np.ndarray]:
    if trajectories is None:
        return []
    if isinstance(trajectories, (list, tuple)):
        return [np.asarray(t) for t in trajectories]
    arr = np.asarray(trajectories)
    if arr.ndim == 2:
        return [arr]
    if arr.ndim == 3:
        return list(arr)
    raise ValueError(f"trajectories: expected (T, 3) or (N, T, 3), got {arr.shape}")


def _draw_rays(ax, segments, colour, alpha):
    for seg in np.asarray(segments):
        ax.plot(
            [seg[0], seg[2]],
            [seg[1], seg[3]],
            color=colour,
            lw=0.8,
            alpha=alpha,
            zorder=5,
        )


def plot_world(
    arena,
    trajectories=None,
    *,
    radius: float = 0.0275,
    params=None,
    state=None,
    config=None,
    camera_rays: bool = False,
    title: str | None = None,
    path: str | Path | None = None,
    size: float = 6.0,
):
    """Arena with trajectories (one (T, 3) array, an (N, T, 3) batch or a list), the
    robot drawn at each trajectory's end, and optionally the sensor rays of ``state``
    (give ``params``, ``state`` and ``config``). Saves a PNG to ``path`` if given.

    Returns:
        the matplotlib ``Figure``.
    """
    arena = _check_arena(arena)
    fig, ax = _new_figure(arena, size)
    draw_arena(ax, arena, light_on=None if state is None else state.light_on)
    for i, traj in enumerate(_as_trajectories(trajectories)):
        if traj.ndim != 2 or traj.shape[-1] < 2:
            raise ValueError(f"trajectory {i}: expected (T, 3), got {traj.shape}")
        colour = TRAJECTORY_COLOURS[i % len(TRAJECTORY_COLOURS)]
        ax.plot(traj[:, 0], traj[:, 1], color=colour, lw=1.2, zorder=5)
        ax.plot(traj[0, 0], traj[0, 1], "o", color=colour, ms=4, zorder=6)
        if traj.shape[-1] >= 3:
            draw_robot(ax, traj[-1], radius, colour=colour)
    if state is not None:
        if params is None or config is None:
            raise ValueError("plot_world: drawing rays needs params, state and config")
        from jaxevo.envs.world2d.world import sensor_rays

        rays = sensor_rays(state, params, config)
        _draw_rays(ax, rays["ir"], "tab:red", 0.9)
        if camera_rays:
            _draw_rays(ax, rays["camera"], "tab:cyan", 0.4)
        draw_robot(ax, np.asarray(state.pose), float(params.robot.radius), colour="k")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


def animate_rollout(
    arena,
    poses,
    path: str | Path,
    *,
    radius: float = 0.0275,
    light_on=None,
    fps: int = 10,
    stride: int = 1,
    size: float = 5.0,
) -> Path:
    """Animate a rollout's poses (T, 3) to a GIF (pillow) or, for ``.mp4``, an MP4
    (needs ffmpeg). ``light_on`` (T, L) shows lights switching. Returns the path."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    arena = _check_arena(arena)
    path = Path(path)
    poses = np.asarray(poses)
    if poses.ndim != 2 or poses.shape[-1] != 3:
        raise ValueError(f"animate_rollout: poses must be (T, 3), got {poses.shape}")
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animate_rollout: path must end in .gif or .mp4, got {path}")
    if suffix == ".mp4" and not FFMpegWriter.isAvailable():
        raise ValueError("animate_rollout: .mp4 needs ffmpeg on PATH; write a .gif")
    frames = list(range(0, poses.shape[0], max(1, stride)))
    fig, ax = _new_figure(arena, size)
    draw_arena(ax, arena)
    (trail,) = ax.plot([], [], color="tab:blue", lw=1.0, zorder=5)
    body = Circle(
        (poses[0, 0], poses[0, 1]),
        radius,
        facecolor="none",
        edgecolor="tab:blue",
        lw=1.5,
        zorder=7,
    )
    ax.add_patch(body)
    (tick,) = ax.plot([], [], color="tab:blue", lw=1.5, zorder=7)
    np_arena = arena
    stars = [
        ax.plot(
            p[0],
            p[1],
            marker="*",
            markersize=14,
            markeredgecolor="darkorange",
            markerfacecolor="none",
            zorder=8,
        )[0]
        for p, used in zip(np_arena.lights, np_arena.light_mask, strict=True)
        if used
    ]
    lit = None if light_on is None else np.asarray(light_on)[:, np_arena.light_mask]

    def update(frame):
        x, y, h = poses[frame]
        trail.set_data(poses[: frame + 1, 0], poses[: frame + 1, 1])
        body.center = (x, y)
        tick.set_data([x, x + radius * np.cos(h)], [y, y + radius * np.sin(h)])
        if lit is not None:
            for star, on in zip(stars, lit[frame], strict=True):
                star.set_markerfacecolor("gold" if on else "none")
        return [trail, body, tick, *stars]

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    writer = PillowWriter(fps=fps) if suffix == ".gif" else FFMpegWriter(fps=fps)
    anim.save(str(path), writer=writer, dpi=80)
    return path


def _swarm_poses(poses) -> np.ndarray:
    arr = np.asarray(poses)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise ValueError(
            f"swarm poses: expected (T, K, 3) x, y, heading per step and robot, got "
            f"{arr.shape}"
        )
    return arr


def _robot_colour(i: int) -> str:
    return TRAJECTORY_COLOURS[i % len(TRAJECTORY_COLOURS)] if i < 5 else f"C{i % 10}"


def _draw_body(ax, pose, radius, shade, edge, led=0.0, led_colour=1.0, zorder=7):
    """A swarm robot: body filled with its grey shade, outline in its trajectory
    colour, a heading tick, and a gold halo of its LED intensity when lit."""
    from matplotlib.patches import Circle

    x, y, h = (float(v) for v in pose[:3])
    if led > 0:
        ax.add_patch(
            Circle(
                (x, y),
                1.45 * radius,
                facecolor="gold",
                edgecolor="none",
                alpha=0.25 + 0.6 * float(np.clip(led, 0, 1)),
                zorder=zorder - 1,
            )
        )
    fill = shade if led <= 0 else (1 - led) * shade + led * led_colour
    ax.add_patch(
        Circle(
            (x, y),
            radius,
            facecolor=_grey(fill),
            edgecolor=edge,
            lw=1.6,
            zorder=zorder,
        )
    )
    ax.plot(
        [x, x + radius * np.cos(h)],
        [y, y + radius * np.sin(h)],
        color=edge,
        lw=1.5,
        zorder=zorder + 1,
    )


def plot_swarm(
    arena,
    poses,
    *,
    radius: float = 0.0275,
    shade=0.5,
    led=None,
    led_colour=1.0,
    title: str | None = None,
    path: str | Path | None = None,
    size: float = 6.0,
):
    """K robots' trajectories (poses (T, K, 3)), each in its own colour from a start
    dot to its body at the last step (filled with its grey ``shade``, (K,) or a
    scalar; a gold halo where ``led`` (K,) of the last step is lit). Saves a PNG to
    ``path`` if given.

    Returns:
        the matplotlib ``Figure``.
    """
    arena = _check_arena(arena)
    poses = _swarm_poses(poses)
    k = poses.shape[1]
    shades = np.broadcast_to(np.asarray(shade, np.float64), (k,))
    leds = np.zeros(k) if led is None else np.broadcast_to(np.asarray(led), (k,))
    led_colours = np.broadcast_to(np.asarray(led_colour, np.float64), (k,))
    fig, ax = _new_figure(arena, size)
    draw_arena(ax, arena)
    for i in range(k):
        colour = _robot_colour(i)
        ax.plot(poses[:, i, 0], poses[:, i, 1], color=colour, lw=1.0, zorder=5)
        ax.plot(poses[0, i, 0], poses[0, i, 1], "o", color=colour, ms=3, zorder=6)
        _draw_body(ax, poses[-1, i], radius, shades[i], colour, leds[i], led_colours[i])
    if title:
        ax.set_title(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


def animate_swarm(
    arena,
    poses,
    path: str | Path,
    *,
    radius: float = 0.0275,
    shade=0.5,
    led=None,
    led_colour=1.0,
    fps: int = 10,
    stride: int = 1,
    trail: int = 30,
    size: float = 5.0,
) -> Path:
    """Animate K robots (poses (T, K, 3); ``led`` (T, K) optional) to a GIF, each
    robot with its colour, grey body and the last ``trail`` steps of its path."""
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animate_swarm: path must end in .gif, got {path}")
    from matplotlib.animation import FuncAnimation, PillowWriter

    arena = _check_arena(arena)
    poses = _swarm_poses(poses)
    n_steps, k = poses.shape[:2]
    shades = np.broadcast_to(np.asarray(shade, np.float64), (k,))
    leds = (
        np.zeros((n_steps, k))
        if led is None
        else np.broadcast_to(np.asarray(led, np.float64), (n_steps, k))
    )
    led_colours = np.broadcast_to(np.asarray(led_colour, np.float64), (k,))
    fig, ax = _new_figure(arena, size)
    draw_arena(ax, arena)
    frames = list(range(0, n_steps, max(1, stride)))
    drawn: list = []

    def update(frame):
        for artist in drawn:
            artist.remove()
        drawn.clear()
        before = set(ax.patches) | set(ax.lines)
        lo = max(0, frame - trail)
        for i in range(k):
            colour = _robot_colour(i)
            ax.plot(
                poses[lo : frame + 1, i, 0],
                poses[lo : frame + 1, i, 1],
                color=colour,
                lw=1.0,
                zorder=5,
            )
            _draw_body(
                ax,
                poses[frame, i],
                radius,
                shades[i],
                colour,
                leds[frame, i],
                led_colours[i],
            )
        drawn.extend((set(ax.patches) | set(ax.lines)) - before)
        return drawn

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=80)
    return path
