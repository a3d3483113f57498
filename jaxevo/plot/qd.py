"""Quality-diversity and multi-objective plots of a run (matplotlib, Agg).

Drawn from a run directory's ``archive.npz`` (the final archive / parent population
that the runner saves beside each checkpoint; ``jaxevo.runner.rundir.write_archive``)
and ``metrics.csv``:

- ``plot_archive``: the elites of one replication. A 2-D grid archive is a heat map of
  the elite fitness per cell (empty cells blank); a CVT archive (or a grid of another
  dimension) is a scatter of the cell centroids (first two descriptor dimensions)
  coloured by elite fitness, empty cells as grey dots, a Voronoi-like picture; a
  novelty archive is a scatter of its stored descriptors;
- ``plot_qd_curves``: QD score, coverage (MAP-Elites), archive size and mean novelty
  (novelty search) or hypervolume and front size (NSGA-II) against evaluations
  (generation x pop_size), the line the mean across replications, the band min-max;
- ``plot_pareto``: the parents' first two objectives, front 0 highlighted.

``qd_plots(run_dir)`` writes whichever apply into ``DIR/plots`` (``archive.png``,
``pareto.png``, ``qd.png``) and returns their paths; the runner calls it at the end
of a run and ``jaxevo show`` when they are missing.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from jaxevo.plot.curves import _pyplot, _save_figure

CURVES = {
    "qd_score": "QD score",
    "coverage": "coverage",
    "archive_size": "archive size",
    "novelty_mean": "mean novelty",
    "hypervolume": "hypervolume",
    "front_size": "front size",
}


def _pick(arrays: Mapping[str, np.ndarray], name: str, s: int, r: int) -> np.ndarray:
    return np.asarray(arrays[name])[s, r]


def plot_archive(
    arrays: Mapping[str, np.ndarray],
    path: str | Path,
    *,
    sweep_point: int = 0,
    replication: int = 0,
    title: str = "",
) -> None:
    """PNG of one replication's archive (see the module docstring).

    Args:
        arrays: ``archive.npz`` contents (leading axes (S, R)).
        path: output .png.
        sweep_point, replication: which archive.
        title: figure title.
    """
    plt = _pyplot()
    kind = str(arrays["kind"])
    s, r = sweep_point, replication
    fig, ax = plt.subplots(figsize=(6, 5))
    if kind == "novelty":
        d = _pick(arrays, "descriptors", s, r)[_pick(arrays, "filled", s, r)]
        if d.shape[1] >= 2:
            ax.scatter(d[:, 0], d[:, 1], s=8)
        else:
            ax.plot(d[:, 0], np.zeros(len(d)), "|")
        ax.set_title(f"novelty archive: {len(d)} descriptors")
    else:
        fitness = _pick(arrays, "fitness", s, r).astype(np.float64)
        filled = _pick(arrays, "filled", s, r)
        shown = np.where(filled, fitness, np.nan)
        cells = tuple(int(c) for c in np.atleast_1d(arrays["cells"]))
        low, high = arrays["descriptor_low"], arrays["descriptor_high"]
        if kind == "grid" and len(cells) == 2:
            image = ax.imshow(
                shown.reshape(cells).T,
                origin="lower",
                extent=(low[0], high[0], low[1], high[1]),
                aspect="auto",
                interpolation="nearest",
            )
        else:
            c = _pick(arrays, "centroids", s, r)
            y = c[:, 1] if c.shape[1] >= 2 else np.zeros(len(c))
            ax.scatter(c[~filled, 0], y[~filled], s=6, color="0.8")
            image = ax.scatter(
                c[filled, 0], y[filled], c=fitness[filled], s=40, marker="s"
            )
            ax.set_xlim(low[0], high[0])
            if c.shape[1] >= 2:
                ax.set_ylim(low[1], high[1])
        fig.colorbar(image, ax=ax, label="elite fitness")
        ax.set_title(f"{kind} archive: {int(filled.sum())}/{filled.size} cells filled")
    ax.set_xlabel("descriptor 0")
    ax.set_ylabel("descriptor 1")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)


def plot_pareto(
    arrays: Mapping[str, np.ndarray],
    path: str | Path,
    *,
    sweep_point: int = 0,
    title: str = "",
) -> None:
    """PNG of the parents' first two objectives of every replication of a sweep point,
    front 0 filled, the rest hollow."""
    plt = _pyplot()
    objectives = np.asarray(arrays["objectives"])[sweep_point]  # (R, P, M)
    valid = np.asarray(arrays["valid"])[sweep_point]
    rank = np.asarray(arrays["rank"])[sweep_point]
    fig, ax = plt.subplots(figsize=(6, 5))
    for r in range(objectives.shape[0]):
        f, ok = objectives[r], valid[r]
        y = f[:, 1] if f.shape[1] >= 2 else np.zeros(len(f))
        front = ok & (rank[r] == 0)
        (dots,) = ax.plot(f[front, 0], y[front], "o", ms=4, label=f"replication {r}")
        rest = ok & ~front
        ax.plot(f[rest, 0], y[rest], "o", ms=4, mfc="none", color=dots.get_color())
    ax.set_xlabel("objective 0 (maximised)")
    ax.set_ylabel("objective 1 (maximised)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "final parents: front 0 filled")
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)


def plot_qd_curves(
    metrics: Mapping[str, np.ndarray],
    path: str | Path,
    labels: Sequence[str],
    pop_size: int,
    title: str = "",
) -> bool:
    """PNG of the QD / MO metrics (``strategy_<name>`` columns, (G, S, R)) against
    evaluations; False (nothing written) when the run has none of them."""
    names = [n for n in CURVES if f"strategy_{n}" in metrics]
    if not names:
        return False
    plt = _pyplot()
    fig, axes = plt.subplots(
        1, len(names), figsize=(4 * len(names), 3.6), squeeze=False
    )
    for ax, name in zip(axes[0], names, strict=True):
        values = np.asarray(metrics[f"strategy_{name}"], np.float64)
        values = np.where(np.isfinite(values), values, np.nan)
        evaluations = (np.arange(values.shape[0]) + 1) * pop_size
        for s in range(values.shape[1]):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                centre = np.nanmean(values[:, s], axis=1)
                low, high = np.nanmin(values[:, s], axis=1), np.nanmax(values[:, s], 1)
            (line,) = ax.plot(evaluations, centre, label=labels[s])
            ax.fill_between(evaluations, low, high, color=line.get_color(), alpha=0.2)
        ax.set_xlabel("evaluations")
        ax.set_ylabel(CURVES[name])
        ax.grid(alpha=0.3)
    if len(labels) > 1:
        axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{title}: mean across replications, band = min-max")
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)
    return True


def qd_plots(run_dir: str | Path, *, overwrite: bool = True) -> list[Path]:
    """Write the QD / MO plots of a run directory into ``DIR/plots`` (those that
    apply; existing ones kept unless ``overwrite``). Returns the plot paths."""
    from jaxevo.runner import rundir
    from jaxevo.runner.evolve import load_config
    from jaxevo.runner.params import sweep_points

    path = rundir.existing(run_dir)
    config = load_config(path)
    plots = path / rundir.PLOTS
    out: list[Path] = []
    archive_file = path / rundir.ARCHIVE
    wanted = []
    if archive_file.is_file():
        arrays = rundir.read_archive(archive_file)
        kind = str(arrays["kind"])
        wanted.append("pareto.png" if kind == "pareto" else "archive.png")
    names, metrics = rundir.read_metrics(path / rundir.METRICS)
    if any(f"strategy_{n}" in names for n in CURVES) and metrics[names[0]].size:
        wanted.append("qd.png")
    if not wanted:
        return out
    plots.mkdir(exist_ok=True)
    title = f"{config.task} / {config.strategy}"
    for name in wanted:
        target = plots / name
        out.append(target)
        if target.exists() and not overwrite:
            continue
        if name == "archive.png":
            plot_archive(arrays, target, title=title)
        elif name == "pareto.png":
            plot_pareto(arrays, target, title=title)
        else:
            labels = [
                ", ".join(f"{k}={v}" for k, v in p.items()) or "run"
                for p in sweep_points(config.sweep)
            ]
            plot_qd_curves(metrics, target, labels, config.pop_size, title)
    return out


__all__ = ["plot_archive", "plot_pareto", "plot_qd_curves", "qd_plots"]
