"""Plots of a co-evolution run: master tournament curves and CIAO heat maps.

``plot_master_tournament``: per generation, the mean score of each population's best
individual against the best opponents of every generation (Floreano & Nolfi 1997),
mean across replications per sweep point. ``plot_ciao``: current individual vs
ancestral opponents (Cliff & Miller 1995), one G x G heat map per population (row:
the generation of the individual, column: the generation of its opponent, j <= i),
for the first sweep point and replication. The data come from
``jaxevo.analysis.coevolution.run_tournament``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from jaxevo.analysis.coevolution import ciao, master_tournament
from jaxevo.plot.curves import _pyplot, _save_figure


def plot_master_tournament(
    data: Mapping[str, np.ndarray],
    populations: Sequence[str],
    path: str | Path,
    labels: Sequence[str],
    title: str = "",
) -> None:
    """PNG of both populations' master-tournament scores over generations."""
    plt = _pyplot()
    name_a, name_b = populations
    generations = np.asarray(data["generations"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), squeeze=False)
    score_a, score_b = master_tournament(
        data[f"fitness_{name_a}"], data[f"fitness_{name_b}"]
    )  # (S, R, Gs) each
    for ax, name, score in zip(axes[0], populations, (score_a, score_b), strict=True):
        for s in range(score.shape[0]):
            line = np.nanmean(score[s], axis=0)
            ax.plot(generations, line, label=labels[s] if s < len(labels) else None)
            if score.shape[1] > 1:
                ax.fill_between(
                    generations,
                    np.nanmin(score[s], axis=0),
                    np.nanmax(score[s], axis=0),
                    alpha=0.2,
                )
        ax.set_xlabel("generation")
        ax.set_ylabel(f"{name} score vs every generation's best")
        ax.set_title(f"master tournament: {name}")
        ax.grid(alpha=0.3)
    if len(labels) > 1:
        axes[0][0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)


def plot_ciao(
    data: Mapping[str, np.ndarray],
    populations: Sequence[str],
    path: str | Path,
    title: str = "",
    sweep_point: int = 0,
    replication: int = 0,
) -> None:
    """PNG of the two CIAO heat maps (lower triangles) of one replication."""
    plt = _pyplot()
    name_a, name_b = populations
    generations = np.asarray(data["generations"])
    f_a = np.asarray(data[f"fitness_{name_a}"])[sweep_point, replication]
    f_b = np.asarray(data[f"fitness_{name_b}"])[sweep_point, replication]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), squeeze=False)
    extent = (
        generations[0] - 0.5,
        generations[-1] + 0.5,
        generations[-1] + 0.5,
        generations[0] - 0.5,
    )
    for ax, name, other, matrix in (
        (axes[0][0], name_a, name_b, ciao(f_a)),
        (axes[0][1], name_b, name_a, ciao(f_b.T)),
    ):
        image = ax.imshow(matrix, cmap="viridis", extent=extent, aspect="auto")
        fig.colorbar(image, ax=ax, label=f"{name} fitness")
        ax.set_xlabel(f"{other} generation (ancestral opponent)")
        ax.set_ylabel(f"{name} generation (current)")
        ax.set_title(f"CIAO: {name}")
    fig.suptitle(f"{title} (sweep point {sweep_point}, replication {replication})")
    fig.tight_layout()
    _save_figure(fig, Path(path))
    plt.close(fig)
