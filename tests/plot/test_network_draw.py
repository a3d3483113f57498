"""Network drawings: the drawn graph has exactly the genome's / net's acting links."""

import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.patches import Circle, FancyArrowPatch

from jaxevo import nets
from jaxevo.genome import GraphSpec, graph_to_vector
from jaxevo.plot.network import (
    EXCITATORY,
    INHIBITORY,
    draw_net,
    draw_network,
    graph_edges,
    net_graph,
)

SPEC = GraphSpec(max_nodes=6, n_inputs=2, n_outputs=1, has_bias=True)
# slots: 0, 1 inputs; 2 bias; 3 output; 4, 5 hidden


def _genome():
    w = np.zeros((6, 6), np.float32)
    w[4, 0] = 1.0  # in0 -> h0, excitatory
    w[4, 1] = -2.0  # in1 -> h0, inhibitory
    w[3, 4] = 0.5  # h0 -> out
    w[3, 2] = -0.3  # bias -> out
    w[4, 4] = -1.5  # self-loop, inhibitory
    w[3, 5] = 3.0  # from the dead hidden slot 5: not drawn
    w[0, 3] = 2.0  # into an input: never acts, not drawn
    g = SPEC.empty()
    node_mask = np.asarray(g.node_mask).copy()
    node_mask[4] = True
    return g.replace(
        node_mask=jnp.asarray(node_mask),
        conn_mask=jnp.asarray(w != 0),
        weight=jnp.asarray(w),
    )


def _drawn(ax):
    arrows = {p.get_gid(): p for p in ax.patches if isinstance(p, FancyArrowPatch)}
    loops = {p.get_gid(): p for p in ax.patches if isinstance(p, Circle)}
    nodes = {
        c.get_gid() for c in ax.collections if (c.get_gid() or "").startswith("node")
    }
    return arrows, loops, nodes


def _rgb(colour):
    from matplotlib.colors import to_rgb

    return to_rgb(colour)


def test_drawn_graph_has_the_right_edges(tmp_path):
    g = _genome()
    ax = draw_network(SPEC, g, tmp_path / "g.png", show_weights=True)
    assert (tmp_path / "g.png").stat().st_size > 3000
    arrows, loops, nodes = _drawn(ax)
    assert set(arrows) == {"edge:0->4", "edge:1->4", "edge:4->3", "edge:2->3"}
    assert set(loops) == {"loop:4"}
    assert nodes == {"node:0", "node:1", "node:2", "node:3", "node:4"}  # 5 is dead
    assert _rgb(arrows["edge:0->4"].get_edgecolor()[:3]) == _rgb(EXCITATORY)
    assert _rgb(arrows["edge:1->4"].get_edgecolor()[:3]) == _rgb(INHIBITORY)
    assert _rgb(loops["loop:4"].get_edgecolor()[:3]) == _rgb(INHIBITORY)
    # width grows with |w|: |-2| > |1| > |0.5|
    widths = [
        arrows[k].get_linewidth() for k in ("edge:1->4", "edge:0->4", "edge:4->3")
    ]
    assert widths[0] > widths[1] > widths[2]
    texts = {t.get_text() for t in ax.texts}
    assert {"I0", "I1", "B", "O0", "H0"} <= texts  # node roles
    assert {"1", "-2", "0.5", "-0.3", "-1.5"} <= texts  # weights
    assert "1 hidden, 5 links" in ax.get_title()
    # the vector form draws the same graph
    ax2 = draw_network(SPEC, graph_to_vector(SPEC, g))
    assert set(_drawn(ax2)[0]) == set(arrows)


def test_graph_edges_skips_dead_nodes():
    w = np.array([[0.0, 1.0], [-1.0, 2.0]])
    edges = graph_edges(w, w != 0, live=np.array([True, False]))
    assert edges == []
    edges = graph_edges(w, w != 0)
    assert [(e.source, e.target, e.excitatory, e.self_loop) for e in edges] == [
        (1, 0, True, False),
        (0, 1, False, False),
        (1, 1, True, True),
    ]


def test_draw_any_decoded_net():
    ctrnn = nets.CTRNN(3, 2)
    params = nets.CTRNNParams(
        tau=jnp.ones(3),
        theta=jnp.zeros(3),
        w=jnp.asarray([[0.0, 0.0, 0.0], [1.0, -1.0, 0.0], [0.0, 2.0, 0.0]]),
        w_in=jnp.asarray([[0.5, 0.0], [0.0, 0.0], [0.0, -0.5]]),
        gain=jnp.ones(3),
    )
    graph = net_graph(ctrnn, params, outputs=1)
    assert graph.labels == {0: "I0", 1: "I1", 2: "n0", 3: "n1", 4: "n2"}
    assert graph.role.tolist() == [0, 0, 1, 1, 2]  # inputs, hidden, hidden, output
    ax = draw_net(ctrnn, params)
    arrows, loops, _ = _drawn(ax)
    # w[i, j] is from neuron j to neuron i; units: inputs 0-1, neurons 2-4
    assert set(arrows) == {"edge:0->2", "edge:1->4", "edge:2->3", "edge:3->4"}
    assert set(loops) == {"loop:3"}
    assert _rgb(loops["loop:3"].get_edgecolor()[:3]) == _rgb(INHIBITORY)


def test_draw_pnn_with_learned_weights():
    pnn = nets.PNN(4, 1)
    params = nets.PNNParams(
        sign=jnp.asarray([1.0, 1.0, -1.0, 1.0]),
        rule=jnp.zeros(4, jnp.int32),
        eta=jnp.zeros(4),
    )
    w = np.zeros((4, 4), np.float32)
    w[3, 2], w[2, 0] = 0.7, 0.2
    state = nets.PNNState(a=jnp.zeros(4), w=jnp.asarray(w))
    ax = draw_net(pnn, params, state=state)
    arrows, _, _ = _drawn(ax)
    assert set(arrows) == {"edge:2->3", "edge:0->2"}
    assert _rgb(arrows["edge:2->3"].get_edgecolor()[:3]) == _rgb(INHIBITORY)  # sign
    structure = net_graph(pnn, params)  # no state: every synapse, sign only
    assert structure.links.sum() == 16
    with pytest.raises(ValueError, match="outputs=9"):
        net_graph(pnn, params, outputs=9)
