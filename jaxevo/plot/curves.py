"""Fitness curves of a run and the default replay drawing of a rollout (matplotlib, Agg).

``plot_fitness``: best-so-far and generation-mean fitness per sweep point, the line the
mean across replications and the band their min-max spread; above ``MAX_LINES`` sweep
points, a heat map (sweep point x generation, colour = mean across replications) and
the final best-so-far per sweep point instead, which stay readable at hundreds. ``plot_rollout``: every
per-step array of a rollout against time (a ``pose`` (T, >=2) array as an x-y path), as a
PNG, or as a GIF (or an MP4, with the ``imageio-ffmpeg`` package) whose frames reveal
the episode step by step.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.checkpoint import write_atomic

GIF_FRAMES = 12
MAX_LINES = 16


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig, path: Path, fmt: str = "png") -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=100)
    write_atomic(path, buffer.getvalue())


def plot_fitness(
    metrics: Mapping[str, np.ndarray],
    path: str | Path,
    labels: Sequence[str],
    title: str = "",
) -> None:
    """PNG of best-so-far and mean fitness over generations, one colour per sweep point.

    Args:
        metrics: name -> array (G, S, R); uses ``best_so_far`` and ``mean``.
        path: output .png.
        labels: one legend label per sweep point.
        title: figure title.
    """
    plt = _pyplot()
    if len(labels) > MAX_LINES:
        _plot_fitness_map(plt, metrics, Path(path), labels, title)
        return
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), squeeze=False)
    for ax, name in zip(axes[0], ("best_so_far", "mean"), strict=True):
        values = np.asarray(metrics[name], np.float64)
        values = np.where(np.isfinite(values), values, np.nan)
        generations = np.arange(values.shape[0])
        for s in range(values.shape[1] if values.ndim == 3 else 0):
            per_seed = values[:, s, :]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                centre = np.nanmean(per_seed, axis=1)
                low, high = np.nanmin(per_seed, axis=1), np.nanmax(per_seed, axis=1)
            (line,) = ax.plot(generations, centre, label=labels[s])
            ax.fill_between(generations, low, high, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("generation")
        ax.set_ylabel(name.replace("_", " ") + " fitness")
        ax.grid(alpha=0.3)
    if len(labels) > 1 or labels[:1] != ["run"]:
        axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{title}: mean across replications, band = min-max")
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)


def _mean_over_seeds(values: np.ndarray) -> np.ndarray:
    """(G, S, R) -> (G, S) mean over replications, NaN where none is finite."""
    values = np.asarray(values, np.float64)
    values = np.where(np.isfinite(values), values, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=2)


def _plot_fitness_map(plt, metrics, path: Path, labels: Sequence[str], title: str):
    """Many sweep points: heat maps of best-so-far and mean fitness (sweep point x
    generation) and the final best-so-far per sweep point."""
    n = len(labels)
    fig, axes = plt.subplots(
        1, 3, figsize=(15, 5), gridspec_kw={"width_ratios": [1, 1, 0.8]}
    )
    ticks = np.unique(np.linspace(0, n - 1, min(n, 12)).astype(int))
    for ax, name in zip(axes[:2], ("best_so_far", "mean"), strict=True):
        image = ax.imshow(
            _mean_over_seeds(metrics[name]).T,
            aspect="auto",
            origin="lower",
            interpolation="nearest",
            cmap="viridis",
        )
        fig.colorbar(image, ax=ax, label=name.replace("_", " ") + " fitness")
        ax.set_xlabel("generation")
        ax.set_yticks(ticks, [labels[i] for i in ticks], fontsize=7)
        ax.set_title(name.replace("_", " ") + ", mean across replications", fontsize=10)
    final = _mean_over_seeds(metrics["best_so_far"])[-1]
    axes[2].plot(final, np.arange(n), ".-", ms=3)
    axes[2].set_yticks(ticks, [labels[i] for i in ticks], fontsize=7)
    axes[2].set_ylim(-0.5, n - 0.5)
    axes[2].set_xlabel("final best so far")
    axes[2].grid(alpha=0.3)
    axes[2].set_title("final, per sweep point", fontsize=10)
    fig.suptitle(f"{title}: {n} sweep points")
    fig.tight_layout()
    _save_figure(fig, path)
    plt.close(fig)


def _series(rollout: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for name, value in rollout.items():
        array = np.asarray(value, np.float64)
        if array.ndim == 0:
            continue
        out[name] = array.reshape(array.shape[0], -1)[:, :MAX_LINES]
    if not out:
        raise ValueError("the rollout holds no per-step arrays to draw")
    return out


def _draw(axes, series: Mapping[str, np.ndarray], upto: int | None) -> None:
    for ax, (name, array) in zip(axes, series.items(), strict=False):
        ax.clear()
        t = np.arange(array.shape[0])
        shown = array if upto is None else array[:upto]
        if name == "pose" and array.shape[1] >= 2:
            ax.plot(array[:, 0], array[:, 1], color="0.85")
            ax.plot(shown[:, 0], shown[:, 1], color="C0")
            if len(shown):
                ax.plot(shown[-1, 0], shown[-1, 1], "o", color="C3")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x")
            ax.set_ylabel("y")
        else:
            for column in range(array.shape[1]):
                ax.plot(t[: len(shown)], shown[:, column], lw=1)
            ax.set_xlim(0, max(1, array.shape[0] - 1))
            finite = array[np.isfinite(array)]
            if finite.size:
                pad = 0.05 * (finite.max() - finite.min()) or 0.5
                ax.set_ylim(finite.min() - pad, finite.max() + pad)
            ax.set_xlabel("step")
        ax.set_title(name, fontsize=9)


def check_mp4() -> None:
    """ValueError (one line) unless ``imageio-ffmpeg`` (for ``.mp4``) is installed."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ValueError(
            "writing .mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg)"
            "; or write a .gif"
        ) from None


def plot_rollout(rollout: Mapping[str, Any], path: str | Path, title: str = "") -> None:
    """Draw every per-step array of a rollout to ``path`` (.png, or .gif / .mp4
    animated)."""
    path = Path(path)
    if path.suffix.lower() not in (".png", ".gif", ".mp4"):
        raise ValueError(f"replay output {path} must end in .png, .gif or .mp4")
    plt = _pyplot()
    series = _series(rollout)
    cols = min(3, len(series))
    rows = -(-len(series) // cols)
    scale = 1.0 if path.suffix.lower() == ".png" else 0.6
    fig, axes = plt.subplots(
        rows, cols, figsize=(4 * cols * scale, 3 * rows * scale), squeeze=False
    )
    flat = list(axes.reshape(-1))
    for ax in flat[len(series) :]:
        ax.axis("off")
    fig.suptitle(title)
    if path.suffix.lower() == ".png":
        _draw(flat, series, None)
        fig.tight_layout()
        _save_figure(fig, path)
        plt.close(fig)
        return
    from PIL import Image

    n_steps = max(a.shape[0] for a in series.values())
    frames = []
    _draw(flat, series, None)
    fig.tight_layout()  # once: every frame keeps the full episode's layout
    for upto in np.unique(
        np.linspace(1, n_steps, min(GIF_FRAMES, n_steps)).astype(int)
    ):
        _draw(flat, series, int(upto))
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames.append(
            Image.fromarray(rgba[..., :3]).convert("P", palette=Image.ADAPTIVE)
        )
    plt.close(fig)
    if path.suffix.lower() == ".mp4":
        import imageio.v2 as imageio

        check_mp4()
        imageio.mimsave(path, [np.asarray(f.convert("RGB")) for f in frames], fps=8)
        return
    out = io.BytesIO()
    frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=120, loop=0
    )
    write_atomic(path, out.getvalue())
