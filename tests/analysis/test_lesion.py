"""Lesion analysis on known small networks, against float64 NumPy references.

References: the discrete-time additive tanh net of paper 000 (inputs written into their
buffers, then every other node ``o_i = tanh(sum_j w_ij o_j + b_i)``) and the paper-002
CTRNN (forward Euler, ``A = sigma(y - theta)``), both evaluated in float64 with the
lesioned weights set to 0 by hand; compared at 1e-4 (float32 over 15 steps).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.analysis import lesion as L
from jaxevo.genome import GraphSpec, to_additive, to_ctrnn

T = 15
XS = np.asarray(jax.random.uniform(jax.random.key(1), (T, 2)), np.float32)
SPEC = GraphSpec(max_nodes=7, n_inputs=2, n_outputs=1)
OUT = SPEC.first_output  # slot 2


def _known_graph():
    """in0, in1 -> h3 -> out; in1 -> h4 (self-loop) -> out; out self-loop; h5 live but
    unconnected; slot 6 dead with a link into the output (inert)."""
    g = SPEC.empty()
    w = np.zeros((7, 7), np.float32)
    w[3, 0], w[3, 1], w[OUT, 3] = 1.5, -2.0, 1.2
    w[4, 1], w[OUT, 4], w[4, 4], w[OUT, OUT] = 0.8, -0.7, 0.5, 0.3
    w[OUT, 6] = 5.0
    live = np.asarray(g.node_mask) | np.isin(np.arange(7), [3, 4, 5])
    return g.replace(
        node_mask=jnp.asarray(live),
        conn_mask=jnp.asarray(w != 0),
        weight=jnp.asarray(w),
    )


G = _known_graph()


def _evaluate_graph(g):
    net, p = to_additive(SPEC, g)
    out = nets.rollout(net, p, jax.random.key(0), jnp.asarray(XS))[1]
    return jnp.sum(out[:, OUT])


def _additive_reference(w, live):
    w = np.where(live[:, None] & live[None, :], w, 0.0).astype(np.float64)
    o = np.zeros(7)
    total = 0.0
    for x in XS.astype(np.float64):
        o[:2] = x
        new = np.tanh(w @ o)
        new[:2] = x
        o = new
        total += o[OUT]
    return total


@pytest.fixture(scope="module")
def graph_result():
    lesions = L.graph_unit_lesions(SPEC, G) + L.graph_link_lesions(SPEC, G)
    return lesions, L.graph_lesion_study(_evaluate_graph, SPEC, G, lesions)


def test_graph_lesions_match_the_reference(graph_result):
    lesions, result = graph_result
    labels = [les.label for les in lesions]
    assert labels[:6] == [
        "unit in0",
        "unit in1",
        "unit out0",
        "unit h0",
        "unit h1",
        "unit h2",
    ]  # live nodes only: the dead slot 6 is not lesioned
    assert sum(les.kind == "link" for les in lesions) == 7  # the dead node's link: no
    w = np.asarray(G.weight)
    live = np.asarray(G.node_mask)
    np.testing.assert_allclose(result.baseline, _additive_reference(w, live), atol=1e-4)
    for les, fit in zip(result.lesions[1:], result.fitness[1:], strict=True):
        w_l = np.array(w)
        if les.kind == "unit":
            u = les.target[0]
            w_l[u, :] = 0.0
            w_l[:, u] = 0.0
        else:
            w_l[les.target] = 0.0
        np.testing.assert_allclose(
            fit, _additive_reference(w_l, live), atol=1e-4, err_msg=les.label
        )


def test_lesion_of_an_unconnected_neuron_changes_nothing(graph_result):
    _, result = graph_result
    rows = {r["lesion"]: r for r in result.rows()}
    assert rows["unit h2"]["drop"] == 0.0  # exactly: same program, same trials
    assert rows["unit h2"]["fitness"] == result.baseline
    assert rows["unit h0"]["drop"] != 0.0


def test_table_sorted_by_drop(graph_result):
    _, result = graph_result
    lines = result.table().splitlines()
    assert lines[0].split() == ["lesion", "fitness", "drop", "drop", "%"]
    assert lines[1].startswith("intact")
    drops = [r["drop"] for r in result.rows()]
    first = lines[2].split("  ")[0].strip()
    assert first == result.rows()[int(np.argmax(drops))]["lesion"]
    assert len(result.table(top=3).splitlines()) == 5


def test_batched_evaluation_gives_the_same_fitness(graph_result):
    lesions, result = graph_result
    again = L.graph_lesion_study(_evaluate_graph, SPEC, G, lesions, batch_size=4)
    np.testing.assert_array_equal(again.fitness, result.fitness)
    with pytest.raises(ValueError, match="batch_size"):
        L.graph_lesion_study(_evaluate_graph, SPEC, G, lesions, batch_size=0)


CTRNN = nets.CTRNN(3, 2)
CTRNN_PARAMS = nets.CTRNNParams(
    tau=jnp.asarray([2.0, 3.0, 1.5]),
    theta=jnp.asarray([0.2, -0.4, 0.1]),
    w=jnp.asarray([[0.5, 0.0, -1.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.3]]),
    w_in=jnp.asarray([[1.0, -2.0], [0.0, 0.0], [0.0, 1.5]]),
    gain=jnp.ones(3),
)


def _evaluate_net(net, params):
    out = nets.rollout(net, params, jax.random.key(0), jnp.asarray(XS))[1]
    return jnp.sum(out[:, -1])


_evaluate_jit = jax.jit(_evaluate_net, static_argnums=0)


def _ctrnn_reference(p):
    tau, theta = np.asarray(p.tau, np.float64), np.asarray(p.theta, np.float64)
    w, w_in = np.asarray(p.w, np.float64), np.asarray(p.w_in, np.float64)
    y, total = np.zeros(3), 0.0
    for x in XS.astype(np.float64):
        a = 1.0 / (1.0 + np.exp(-(y - theta)))
        y = y + (-y + w @ a + w_in @ x) / tau
        total += 1.0 / (1.0 + np.exp(-(y[-1] - theta[-1])))
    return total


def test_net_lesions_are_weight_zeroing():
    assert L.units(CTRNN) == ["in0", "in1", "n0", "n1", "n2"]
    lesions = L.unit_lesions(CTRNN) + L.link_lesions(CTRNN, CTRNN_PARAMS)
    assert len(lesions) == 5 + 7
    result = L.lesion_study(_evaluate_net, CTRNN, CTRNN_PARAMS, lesions)
    rows = {r["lesion"]: r for r in result.rows()}
    assert rows["unit n1"]["drop"] == 0.0  # neuron 1 has no links
    assert rows["unit in0"]["drop"] != 0.0
    np.testing.assert_allclose(
        result.baseline, _ctrnn_reference(CTRNN_PARAMS), atol=1e-4
    )
    w_full = L.weight_matrix(CTRNN, CTRNN_PARAMS)
    for les, fit in zip(result.lesions[1:], result.fitness[1:], strict=True):
        keep = np.ones_like(w_full, bool)
        if les.kind == "unit":
            keep[les.target[0], :] = keep[:, les.target[0]] = False
        else:
            keep[les.target] = False
        w = np.where(keep, w_full, 0.0)
        ref = CTRNN_PARAMS.replace(
            w=jnp.asarray(w[2:, 2:]), w_in=jnp.asarray(w[2:, :2])
        )
        np.testing.assert_allclose(
            fit, _ctrnn_reference(ref), atol=1e-4, err_msg=les.label
        )


def test_pnn_lesions_mask_the_plastic_synapses():
    pnn = nets.PNN(5, 2)
    params = pnn.random_params(jax.random.key(3))
    assert L.units(pnn) == ["in0", "in1", "bias", "n3", "n4"]
    lesioned, lp = L.lesioned(pnn, params, L.Lesion("unit", (3,), "unit n3"))
    mask = np.ones((5, 5), np.float32)
    mask[3, :] = mask[:, 3] = 0.0
    np.testing.assert_array_equal(np.asarray(lp.mask), mask)
    result = L.lesion_study(
        _evaluate_net, pnn, params, [L.Lesion("link", (4, 1), "link in1->n4")]
    )
    link_mask = np.ones((5, 5), np.float32)
    link_mask[4, 1] = 0.0
    masked_net, _ = L.lesioned(pnn, params, L.INTACT)
    manual = _evaluate_jit(masked_net, lp.replace(mask=jnp.asarray(link_mask)))
    np.testing.assert_allclose(result.fitness[1], float(manual), rtol=1e-6)
    intact = _evaluate_jit(pnn, params)
    assert result.baseline == pytest.approx(float(intact), abs=1e-6)


def test_bias_input_units_and_bad_lesions():
    spec = GraphSpec(max_nodes=5, n_inputs=2, n_outputs=1, has_bias=True)
    net, params = to_ctrnn(spec, spec.minimal(jax.random.key(0)))
    assert L.units(net) == ["in0", "in1", "bias", "n0", "n1"]
    lesioned, lp = L.lesioned(net, params, L.Lesion("unit", (2,), "unit bias"))
    assert float(jnp.abs(lp.w_in[:, 2]).sum()) == 0.0
    assert type(lesioned) is type(net)
    with pytest.raises(ValueError, match="out of range"):
        L.unit_lesions(net, [9])
    with pytest.raises(ValueError, match="unknown lesion kind"):
        L.lesion_masks(5, [L.Lesion("cut", (1,), "x")])
    with pytest.raises(ValueError, match="target"):
        L.lesion_masks(5, [L.Lesion("link", (1,), "x")])
    with pytest.raises(ValueError, match="lesions need"):
        L.units(object())
