"""Drawings of evolved networks and of network size over generations.

``draw_network``: one graph genome; ``draw_net``: any decoded network (CTRNN, PNN,
Izhikevich, Additive, or their ``BiasInput`` / ``MaskedPNN`` wrappers; a PNN's
synapses drawn with the magnitudes of a given state, e.g. after learning). Both go
through ``draw_graph``: inputs (and the bias) in a left column, outputs in a right
column, live hidden neurons on an arc between them; each acting link an arrow, blue
excitatory (w >= 0), red inhibitory, width by |w| (optionally labelled with w);
self-loops as small circles; node colours by role (the ENS3 paper's figures 3-5 and
the EANT networks of paper 003, figures 4.1 and 4.3). Every drawn element carries a
``gid`` (``node:<i>``, ``edge:<j>-><i>``, ``loop:<i>``) so a drawing can be checked.
``plot_network_size``: the paper-000 figure 1 layout, performance and network size
(hidden neurons, connections) of the best individual against the generation, from a
run's metrics. Matplotlib with the Agg backend, imported lazily.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from jaxevo.analysis.lesion import output_unit, unit_roles, weight_matrix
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

ROLE_COLOURS = {INPUT: "#dddddd", BIAS: "#bbbbbb", OUTPUT: "#ffd27f", HIDDEN: "#9fd39f"}
ROLE_LABELS = {INPUT: "input", BIAS: "bias", OUTPUT: "output", HIDDEN: "hidden"}
EXCITATORY, INHIBITORY = "tab:blue", "tab:red"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


NODE_SPACING = 0.12  # minimal vertical distance between nodes of a column


def _height(role: np.ndarray) -> float:
    """Height of the drawing: 1, or more when a column holds many nodes."""
    sources = int(np.sum((role == INPUT) | (role == BIAS)))
    outputs = int(np.sum(role == OUTPUT))
    return max(1.0, NODE_SPACING * max(sources, outputs))


def _positions(role: np.ndarray, live: np.ndarray) -> dict[int, tuple[float, float]]:
    pos: dict[int, tuple[float, float]] = {}
    m = len(role)
    height = _height(role)
    sources = [i for i in range(m) if role[i] in (INPUT, BIAS)]
    outputs = [i for i in range(m) if role[i] == OUTPUT]
    hidden = [i for i in range(m) if role[i] == HIDDEN and live[i]]
    for column, x in ((sources, 0.0), (outputs, 2.0)):
        n = len(column)
        for k, i in enumerate(column):
            pos[i] = (x, height * (1.0 - (k + 0.5) / max(n, 1)))
    n = len(hidden)
    for k, i in enumerate(hidden):
        angle = 2.0 * np.pi * k / max(n, 1) + np.pi / 2
        pos[i] = (1.0 + 0.45 * np.cos(angle), height * (0.5 + 0.4 * np.sin(angle)))
    return pos


def node_positions(spec: GraphSpec, g: GraphGenome) -> dict[int, tuple[float, float]]:
    """Slot -> (x, y) of every live node: inputs x=0, outputs x=2, hidden on an arc."""
    return _positions(np.asarray(g.role), np.asarray(live_nodes(g)))


def default_labels(spec: GraphSpec, g: GraphGenome) -> dict[int, str]:
    """I0.., B, O0.., H0.. by role."""
    return _role_labels(np.asarray(g.role))


def _role_labels(role: np.ndarray) -> dict[int, str]:
    labels, counts = {}, {INPUT: 0, OUTPUT: 0, HIDDEN: 0}
    for i, r in enumerate(role):
        r = int(r)
        if r == BIAS:
            labels[i] = "B"
            continue
        labels[i] = {INPUT: "I", OUTPUT: "O", HIDDEN: "H"}[r] + str(counts[r])
        counts[r] += 1
    return labels


class Edge(NamedTuple):
    """One drawn link: from ``source`` to ``target`` with ``weight``."""

    source: int
    target: int
    weight: float

    @property
    def excitatory(self) -> bool:
        """True for w >= 0 (drawn blue), False for inhibitory (red)."""
        return self.weight >= 0

    @property
    def self_loop(self) -> bool:
        """True when the link returns to its own node (drawn as a circle)."""
        return self.source == self.target


def graph_edges(
    weight: np.ndarray, links: np.ndarray, live: np.ndarray | None = None
) -> list[Edge]:
    """The edges ``draw_graph`` draws: every link ``[i, j]`` (from j to i) whose two
    ends are live, in row-major order."""
    weight, links = np.asarray(weight), np.asarray(links, bool)
    live = np.ones(links.shape[0], bool) if live is None else np.asarray(live, bool)
    acting = links & live[:, None] & live[None, :]
    return [
        Edge(int(j), int(i), float(weight[i, j]))
        for i, j in zip(*np.nonzero(acting), strict=True)
    ]


def draw_graph(
    weight: np.ndarray,
    links: np.ndarray,
    role: np.ndarray,
    *,
    live: np.ndarray | None = None,
    labels: Mapping[int, str] | None = None,
    path: str | Path | None = None,
    title: str = "",
    ax=None,
    show_weights: bool = False,
    legend: bool = True,
):
    """Draw a network given as arrays (the common core of the drawings).

    Args:
        weight: (M, M) weights, ``[i, j]`` from node j to node i.
        links: (M, M) bool, the links to draw.
        role: (M,) INPUT / BIAS / OUTPUT / HIDDEN per node.
        live: (M,) bool, the nodes that exist (default all); dead hidden nodes and
            their links are not drawn.
        labels: node -> label (default I0.., B, O0.., H0.. by role).
        path: write a PNG here.
        title: axes title (default: counts of hidden nodes and links).
        ax: draw on this axes (default: a new figure).
        show_weights: write each weight next to its edge.
        legend: add a legend of node roles and edge signs.
    Returns:
        the matplotlib axes.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, FancyArrowPatch

    role = np.asarray(role)
    m = role.shape[0]
    weight, links = np.asarray(weight, np.float64), np.asarray(links, bool)
    if weight.shape != (m, m) or links.shape != (m, m):
        raise ValueError(
            f"draw_graph: weight and links must be ({m}, {m}) for {m} roles, got "
            f"{weight.shape} and {links.shape}"
        )
    live = np.ones(m, bool) if live is None else np.asarray(live, bool)
    live = live | (role != HIDDEN)
    pos = _positions(role, live)
    labels = dict(_role_labels(role) if labels is None else labels)
    edges = graph_edges(weight, links, live)
    height = _height(role)
    own = ax is None
    if own:
        fig = Figure(figsize=(6, 1.0 + 4.0 * height))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
    finite = [abs(e.weight) for e in edges if np.isfinite(e.weight)]
    w_max = max(finite) if finite else 1.0
    for e in edges:
        colour = EXCITATORY if e.excitatory else INHIBITORY
        size = abs(e.weight) if np.isfinite(e.weight) else w_max
        width = 0.5 + 2.5 * size / max(w_max, 1e-9)
        if e.self_loop:
            x, y = pos[e.target]
            loop = Circle(
                (x + 0.06, y + 0.06), 0.05, fill=False, color=colour, lw=width
            )
            loop.set_gid(f"loop:{e.target}")
            ax.add_patch(loop)
            if show_weights:
                ax.text(x + 0.13, y + 0.12, f"{e.weight:.2g}", fontsize=6, color=colour)
            continue
        (x0, y0), (x1, y1) = pos[e.source], pos[e.target]
        arrow = FancyArrowPatch(
            (x0, y0),
            (x1, y1),
            arrowstyle="-|>",
            mutation_scale=10,
            color=colour,
            lw=width,
            alpha=0.8,
            shrinkA=9,
            shrinkB=9,
            connectionstyle="arc3,rad=0.12",
        )
        arrow.set_gid(f"edge:{e.source}->{e.target}")
        ax.add_patch(arrow)
        if show_weights:
            xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            ax.text(xm, ym, f"{e.weight:.2g}", fontsize=6, color=colour, zorder=5)
    for i, (x, y) in pos.items():
        dot = ax.scatter(
            [x], [y], s=420, c=ROLE_COLOURS[int(role[i])], edgecolors="k", zorder=3
        )
        dot.set_gid(f"node:{i}")
        ax.text(
            x, y, labels.get(i, str(i)), ha="center", va="center", fontsize=8, zorder=4
        )
    ax.set_xlim(-0.25, 2.25)
    ax.set_ylim(-0.05, height + 0.1)
    ax.set_aspect("equal")
    ax.axis("off")
    n_h = int(np.sum(live & (role == HIDDEN)))
    n_links = len(edges)
    ax.set_title(title or f"{n_h} hidden, {n_links} links (blue +, red -)")
    if legend:
        drawn = role[list(pos)]
        present = [r for r in (INPUT, BIAS, HIDDEN, OUTPUT) if np.any(drawn == r)]
        handles = [
            Line2D(
                [],
                [],
                marker="o",
                ls="",
                markersize=9,
                markerfacecolor=ROLE_COLOURS[r],
                markeredgecolor="k",
                label=ROLE_LABELS[r],
            )
            for r in present
        ]
        handles += [
            Line2D([], [], color=EXCITATORY, label="excitatory"),
            Line2D([], [], color=INHIBITORY, label="inhibitory"),
        ]
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, 0.0),
            ncol=3,
            fontsize=7,
            frameon=False,
        )
    if own and path is not None:
        ax.figure.savefig(path, dpi=110, bbox_inches="tight")
    return ax


def draw_network(
    spec: GraphSpec,
    genome: GraphGenome | np.ndarray,
    path: str | Path | None = None,
    *,
    title: str = "",
    labels: Mapping[int, str] | None = None,
    ax=None,
    show_weights: bool = False,
    legend: bool = True,
):
    """Draw one genome (a ``GraphGenome`` or its ``graph_to_vector`` vector).

    Args:
        spec: the genome layout.
        genome: the genome.
        path: write a PNG here (None: only draw on ``ax``).
        title: figure title.
        labels: slot -> label (default ``default_labels``).
        ax: a matplotlib axes to draw on (default: a new figure).
        show_weights: write each weight next to its edge.
        legend: add a legend of node roles and edge signs.
    Returns:
        the matplotlib axes.
    """
    g = (
        genome
        if isinstance(genome, GraphGenome)
        else vector_to_graph(spec, np.asarray(genome))
    )
    return draw_graph(
        np.asarray(g.weight),
        np.asarray(link_mask(g)),
        np.asarray(g.role),
        live=np.asarray(live_nodes(g)),
        labels=labels if labels is not None else default_labels(spec, g),
        path=path,
        title=title,
        ax=ax,
        show_weights=show_weights,
        legend=legend,
    )


class NetGraph(NamedTuple):
    """A decoded network as drawable arrays (unit numbering of ``analysis.lesion``)."""

    weight: np.ndarray
    links: np.ndarray
    role: np.ndarray
    labels: dict[int, str]


def net_graph(
    net: Any,
    params: Any,
    *,
    state: Any = None,
    outputs: int | Sequence[int] = 1,
    min_abs: float = 0.0,
) -> NetGraph:
    """The drawable graph of a decoded network.

    Args:
        net, params: a CTRNN, PNN, Izhikevich or Additive net (or a wrapper) and its
            params.
        state: a PNN state whose synaptic magnitudes ``w`` are drawn (default: every
            existing synapse with magnitude 1, i.e. only the signs).
        outputs: the output neurons, as indices into the step's outputs; an int k
            means the last k (the paper tasks put their motor neurons last).
        min_abs: draw only links with ``|w| > min_abs``.
    """
    weight = weight_matrix(net, params, state)
    role = unit_roles(net)
    neurons = [u for u in range(len(role)) if role[u] == HIDDEN]
    if isinstance(outputs, int | np.integer):
        if not 0 <= int(outputs) <= len(neurons):
            raise ValueError(
                f"net_graph: outputs={outputs} but the net has {len(neurons)} neurons"
            )
        chosen = neurons[len(neurons) - int(outputs) :]
    else:
        chosen = [output_unit(net, int(k)) for k in outputs]
    role = role.copy()
    role[chosen] = OUTPUT
    labels = {}
    first = output_unit(net, 0)
    for u, r in enumerate(role):
        if r == INPUT:
            labels[u] = f"I{u}"
        elif r == BIAS:
            labels[u] = "B"
        else:
            labels[u] = f"n{u - first}"
    return NetGraph(weight, np.abs(weight) > min_abs, role, labels)


def draw_net(
    net: Any,
    params: Any,
    path: str | Path | None = None,
    *,
    state: Any = None,
    outputs: int | Sequence[int] = 1,
    min_abs: float = 0.0,
    title: str = "",
    ax=None,
    show_weights: bool = False,
    legend: bool = True,
):
    """Draw a decoded network (see ``net_graph`` for the arguments); returns the axes.

    Neurons are labelled ``n<k>`` (= ``outputs[k]`` of the step), inputs ``I<k>``.
    """
    graph = net_graph(net, params, state=state, outputs=outputs, min_abs=min_abs)
    return draw_graph(
        graph.weight,
        graph.links,
        graph.role,
        labels=graph.labels,
        path=path,
        title=title,
        ax=ax,
        show_weights=show_weights,
        legend=legend,
    )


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
