"""Drawings of evolved graph genomes and of network size over generations (issue 7).

``draw_network``: inputs (and the bias) in a left column, outputs in a right column,
live hidden neurons on an arc between them; each acting link an arrow, blue excitatory,
red inhibitory, width by |w|; self-loops as small circles (the ENS3 paper's figures
3-5 and the EANT networks of paper 003, figures 4.1 and 4.3). ``plot_network_size``:
the paper-000 figure 1 layout, performance and network size (hidden neurons,
connections) of the best individual against the generation, from a run's metrics.
Matplotlib with the Agg backend, imported lazily.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from jaxevo.genome import (
    BIAS,
    HIDDEN,
    INPUT,
    OUTPUT,
    GraphGenome,
    GraphSpec,
    link_mask,
    live_nodes,
    vector_to_graph,
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def node_positions(spec: GraphSpec, g: GraphGenome) -> dict[int, tuple[float, float]]:
    """Slot -> (x, y) of every live node: inputs x=0, outputs x=2, hidden on an arc."""
    role = np.asarray(g.role)
    live = np.asarray(live_nodes(g))
    pos: dict[int, tuple[float, float]] = {}
    sources = [i for i in range(spec.max_nodes) if role[i] in (INPUT, BIAS)]
    outputs = [i for i in range(spec.max_nodes) if role[i] == OUTPUT]
    hidden = [i for i in range(spec.max_nodes) if role[i] == HIDDEN and live[i]]
    for column, x in ((sources, 0.0), (outputs, 2.0)):
        n = len(column)
        for k, i in enumerate(column):
            pos[i] = (x, 1.0 - (k + 0.5) / max(n, 1))
    n = len(hidden)
    for k, i in enumerate(hidden):
        angle = 2.0 * np.pi * k / max(n, 1) + np.pi / 2
        pos[i] = (1.0 + 0.45 * np.cos(angle), 0.5 + 0.4 * np.sin(angle))
    return pos


def default_labels(spec: GraphSpec, g: GraphGenome) -> dict[int, str]:
    """I0.., B, O0.., H0.. by role."""
    role = np.asarray(g.role)
    labels, counts = {}, {INPUT: 0, OUTPUT: 0, HIDDEN: 0}
    for i in range(spec.max_nodes):
        r = int(role[i])
        if r == BIAS:
            labels[i] = "B"
            continue
        labels[i] = {INPUT: "I", OUTPUT: "O", HIDDEN: "H"}[r] + str(counts[r])
        counts[r] += 1
    return labels


def draw_network(
    spec: GraphSpec,
    genome: GraphGenome | np.ndarray,
    path: str | Path | None = None,
    *,
    title: str = "",
    labels: Mapping[int, str] | None = None,
    ax=None,
):
    """Draw one genome (a ``GraphGenome`` or its ``graph_to_vector`` vector).

    Args:
        spec: the genome layout.
        genome: the genome.
        path: write a PNG here (None: only draw on ``ax``).
        title: figure title.
        labels: slot -> label (default ``default_labels``).
        ax: a matplotlib axes to draw on (default: a new figure).
    Returns:
        the matplotlib axes.
    """
    plt = _pyplot()
    g = (
        genome
        if isinstance(genome, GraphGenome)
        else vector_to_graph(spec, np.asarray(genome))
    )
    links = np.asarray(link_mask(g))
    w = np.asarray(g.weight)
    pos = node_positions(spec, g)
    labels = dict(default_labels(spec, g) if labels is None else labels)
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6, 5))
    w_max = float(np.max(np.abs(w[links]))) if links.any() else 1.0
    role = np.asarray(g.role)
    for i, j in zip(*np.nonzero(links), strict=True):
        if i not in pos or j not in pos:
            continue
        color = "tab:blue" if w[i, j] >= 0 else "tab:red"
        width = 0.5 + 2.5 * abs(w[i, j]) / max(w_max, 1e-9)
        if i == j:
            x, y = pos[i]
            ax.add_patch(
                plt.Circle(
                    (x + 0.06, y + 0.06), 0.05, fill=False, color=color, lw=width
                )
            )
            continue
        (x0, y0), (x1, y1) = pos[j], pos[i]
        ax.annotate(
            "",
            xy=(x1, y1),
            xytext=(x0, y0),
            arrowprops=dict(
                arrowstyle="-|>",
                color=color,
                lw=width,
                alpha=0.8,
                shrinkA=9,
                shrinkB=9,
                connectionstyle="arc3,rad=0.12",
            ),
        )
    face = {INPUT: "#dddddd", BIAS: "#bbbbbb", OUTPUT: "#ffd27f", HIDDEN: "#9fd39f"}
    for i, (x, y) in pos.items():
        ax.scatter([x], [y], s=420, c=face[int(role[i])], edgecolors="k", zorder=3)
        ax.text(
            x, y, labels.get(i, str(i)), ha="center", va="center", fontsize=8, zorder=4
        )
    ax.set_xlim(-0.25, 2.25)
    ax.set_ylim(-0.05, 1.05)
    ax.set_aspect("equal")
    ax.axis("off")
    n_h = int(np.sum(np.asarray(g.node_mask) & (role == HIDDEN)))
    ax.set_title(title or f"{n_h} hidden, {int(links.sum())} links (blue +, red -)")
    if own and path is not None:
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
    return ax


def plot_network_size(
    metrics: Mapping[str, np.ndarray],
    path: str | Path,
    *,
    title: str = "",
    sweep_point: int = 0,
    replications: Sequence[int] | None = None,
    cost_start: int | None = None,
):
    """Figure-1 style: best fitness, hidden neurons and connections per generation.

    Args:
        metrics: a run's metrics, name -> (G, S, R) (``RunResult.metrics``); uses
            ``best``, ``strategy_best_hidden``, ``strategy_best_links`` and, when
            present, ``term_*`` columns are ignored.
        path: PNG path.
        sweep_point: which sweep point to draw.
        replications: which replications (default all; their mean is drawn).
        cost_start: draw a vertical line where the size costs start.
    """
    plt = _pyplot()
    for name in ("best", "strategy_best_hidden", "strategy_best_links"):
        if name not in metrics:
            raise ValueError(
                f"plot_network_size: metrics lack {name!r} (a run of the ens3/eant "
                "strategies logs it)"
            )
    reps = slice(None) if replications is None else list(replications)

    def series(name):
        return np.nanmean(np.asarray(metrics[name])[:, sweep_point, reps], axis=-1)

    gens = np.arange(len(metrics["best"]))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gens, series("best"), color="k", label="performance (best)")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax2 = ax.twinx()
    ax2.plot(
        gens, series("strategy_best_hidden"), color="tab:green", label="hidden neurons"
    )
    ax2.plot(
        gens, series("strategy_best_links"), color="tab:purple", label="connections"
    )
    ax2.set_ylabel("network size of the best")
    if cost_start is not None:
        ax.axvline(cost_start, color="grey", ls="--", lw=1, label="size costs on")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
