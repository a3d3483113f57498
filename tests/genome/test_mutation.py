"""Structural and parametric mutation of graph genomes: consistency after any
sequence, exact zero effect of deleted neurons, measured rates, hysteresis, jit/vmap."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.genome import (
    HIDDEN,
    GraphSpec,
    graph_to_vector,
    is_consistent,
    link_mask,
    n_connections,
    n_hidden,
    output_indices,
    to_additive,
    vector_to_graph,
    violations,
)
from jaxevo.genome import mutation as mut

SPEC = GraphSpec(max_nodes=12, n_inputs=3, n_outputs=2, has_bias=True)
CFG = mut.MutationConfig(
    SPEC,
    weight_range=(-4.0, 4.0),
    node_genes=("tau:1:70", "theta:-1:1", "rule=0,1,2,3", "eta=0,0.3,0.6,1.0"),
    izh_presets=True,
)
BUSY = mut.default_rates(
    p_add_neuron=0.3,
    p_del_neuron=0.2,
    p_add_link=0.2,
    p_del_link=0.2,
    n_events=3,
    neuron_link_ratio=0.5,
    p_delete=0.4,
    p_weight=0.5,
    sigma_weight=1.0,
    p_bias=0.5,
    p_node=0.5,
)
POP = 48
STEPS = 25


@functools.partial(jax.jit, static_argnums=2)
def _chain(keys, g, with_eant):
    """STEPS rounds of ENS3 + EANT + parametric mutation, every genome's history."""

    def body(g, k):
        k1, k2, k3 = k[0], k[1], k[2]
        g = mut.ens3_structural(k1, CFG, g, BUSY)
        if with_eant:
            g = mut.eant_structural(k2, CFG, g, BUSY)
        g = mut.parametric(k3, CFG, g, BUSY)
        return g, g

    return jax.lax.scan(body, g, keys)


@pytest.fixture(scope="module")
def histories():
    keys = jax.random.split(jax.random.key(0), (POP, STEPS, 3))
    starts = jax.vmap(lambda k: mut.initial_genome(k, CFG, BUSY, n_initial=4))(
        jax.random.split(jax.random.key(1), POP)
    )
    _, hist = jax.vmap(_chain, in_axes=(0, 0, None))(keys, starts, True)
    return starts, hist  # hist leaves: (POP, STEPS, ...)


def test_masks_stay_consistent_after_any_sequence(histories):
    _, hist = histories
    flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), hist)
    broken = jax.vmap(lambda g: jnp.stack(list(violations(g, SPEC).values())))(flat)
    assert not np.any(np.asarray(broken)), "some mutated genome violates a rule"
    assert np.all(np.asarray(jax.vmap(lambda g: is_consistent(g, SPEC))(flat)))
    # inputs and the bias never receive a link; sizes stay within the maximum
    into_inputs = np.asarray(flat.conn_mask)[:, : SPEC.first_output, :]
    assert not into_inputs.any()
    hidden = np.asarray(jax.vmap(n_hidden)(flat))
    assert hidden.max() <= SPEC.max_hidden
    # the operators actually changed the structure (the test can fail)
    assert hidden.max() > 0 and len(np.unique(hidden)) > 2
    links = np.asarray(jax.vmap(n_connections)(flat))
    assert links.max() > links.min()
    # every present link is an acting link: nothing touches a dead node
    acting = np.asarray(jax.vmap(link_mask)(flat))
    assert np.array_equal(acting, np.asarray(flat.conn_mask))
    # weights and node genes stay in their ranges
    assert np.all(np.abs(np.asarray(flat.weight)) <= 4.0)
    assert np.all((np.asarray(flat.tau) >= 1.0) & (np.asarray(flat.tau) <= 70.0))
    assert set(np.unique(np.asarray(flat.rule))) <= {0, 1, 2, 3}


def test_same_key_same_genome(histories):
    starts, hist = histories
    keys = jax.random.split(jax.random.key(0), (POP, STEPS, 3))
    _, again = jax.vmap(_chain, in_axes=(0, 0, None))(keys, starts, True)
    for a, b in zip(jax.tree.leaves(hist), jax.tree.leaves(again), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_packed_vector_round_trip(histories):
    _, hist = histories
    g = jax.tree.map(lambda x: x[3, 7], hist)
    vec = graph_to_vector(SPEC, g)
    assert np.array_equal(np.asarray(mut.to_vector(mut.from_vector(SPEC, vec))), vec)
    back = mut.unpack(SPEC, mut.pack(g))
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(g), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))


@jax.jit
def _run_additive(g, inputs):
    net, params = to_additive(SPEC, g)
    _, out = nets.rollout(net, params, jax.random.key(0), inputs)
    return out


def test_deleted_neuron_has_zero_effect():
    # a genome with two hidden neurons feeding the outputs; delete one of them
    g = SPEC.dense_random(
        jax.random.key(3), n_hidden=2, p_connect=0.8, weight_scale=2.0
    )
    h = SPEC.first_hidden
    kill = jnp.arange(SPEC.max_nodes) == h
    deleted = mut.delete_neurons(CFG, g, kill)
    assert not bool(deleted.node_mask[h])
    assert not np.any(np.asarray(deleted.conn_mask)[h]) and not np.any(
        np.asarray(deleted.conn_mask)[:, h]
    )
    # reference: the same genome with every link touching h removed by hand
    conn = np.asarray(g.conn_mask).copy()
    conn[h, :] = False
    conn[:, h] = False
    reference = g.replace(
        node_mask=g.node_mask.at[h].set(False),
        conn_mask=jnp.asarray(conn),
        weight=jnp.where(jnp.asarray(conn), g.weight, 0.0),
    )
    inputs = jax.random.uniform(jax.random.key(4), (40, SPEC.n_inputs), minval=-1)
    a, b = _run_additive(deleted, inputs), _run_additive(reference, inputs)
    assert np.array_equal(np.asarray(a), np.asarray(b))
    # and a huge weight planted on the dead neuron's old links changes nothing
    planted = deleted.replace(weight=deleted.weight.at[:, h].set(1e3).at[h, :].set(1e3))
    c = _run_additive(planted, inputs)
    assert np.array_equal(np.asarray(a), np.asarray(c))
    # while the neuron was live it did matter (the test can fail)
    assert not np.array_equal(np.asarray(_run_additive(g, inputs)), np.asarray(a))


def _binomial_ok(k, n, p, z=5.0):
    sd = np.sqrt(n * p * (1 - p))
    return abs(k - n * p) <= z * sd + 1


def test_ens3_per_connection_and_per_neuron_rates():
    spec = GraphSpec(max_nodes=20, n_inputs=4, n_outputs=2)
    cfg = mut.MutationConfig(spec)
    full = spec.dense_random(jax.random.key(5), n_hidden=8, p_connect=1.0)
    rates = mut.default_rates(
        p_del_link=0.15, p_add_link=0.0, p_add_neuron=0.0, p_del_neuron=0.25
    )
    out = jax.jit(jax.vmap(lambda k: mut.ens3_structural(k, cfg, full, rates)))(
        jax.random.split(jax.random.key(6), 400)
    )
    hidden_before = int(n_hidden(full))
    killed = hidden_before - np.asarray(jax.vmap(n_hidden)(out))
    assert _binomial_ok(killed.sum(), 400 * hidden_before, 0.25)
    # links whose ends both survived: each deleted with p_del_link
    live = np.asarray(out.node_mask)
    before = np.asarray(link_mask(full))
    both = before[None] & live[:, :, None] & live[:, None, :]
    kept = np.asarray(out.conn_mask) & both
    n, k = both.sum(), both.sum() - kept.sum()
    assert _binomial_ok(k, n, 0.15)
    # insertion: every absent allowed link appears with p_add_link
    empty = spec.dense_random(jax.random.key(7), n_hidden=8, p_connect=0.0)
    rates = mut.default_rates(
        p_add_link=0.07, p_del_link=0.0, p_add_neuron=0.0, p_del_neuron=0.0
    )
    out = jax.vmap(lambda k: mut.ens3_structural(k, cfg, empty, rates))(
        jax.random.split(jax.random.key(8), 200)
    )
    candidates = int(np.asarray(mut.candidate_links(cfg, empty)).sum())
    assert candidates == (2 + 8) * (
        4 + 2 + 8
    )  # receivers x live sources, loops included
    added = np.asarray(jax.vmap(n_connections)(out)).sum()
    assert _binomial_ok(added, 200 * candidates, 0.07)


def test_eant_new_neuron_to_link_ratio():
    spec = GraphSpec(max_nodes=40, n_inputs=2, n_outputs=2)
    cfg = mut.MutationConfig(spec)
    start = spec.minimal(jax.random.key(9))
    rates = mut.default_rates(neuron_link_ratio=0.3, p_delete=0.0, n_events=1)
    out = jax.jit(jax.vmap(lambda k: mut.eant_event(k, cfg, start, rates)))(
        jax.random.split(jax.random.key(10), 2000)
    )
    grew = np.asarray(jax.vmap(n_hidden)(out))
    links = np.asarray(jax.vmap(n_connections)(out)) - int(n_connections(start))
    assert set(np.unique(grew)) <= {0, 1}
    # a new neuron brings 2 links, a new link 1: every event did exactly one thing
    assert np.all(np.where(grew == 1, links == 2, links == 1))
    assert _binomial_ok(grew.sum(), 2000, 0.3)


def test_parametric_rates_and_sigma():
    spec = GraphSpec(max_nodes=16, n_inputs=4, n_outputs=2)
    cfg = mut.MutationConfig(
        spec, weight_range=(-100.0, 100.0), node_genes=("tau:1:70",)
    )
    g = spec.dense_random(jax.random.key(11), n_hidden=6, p_connect=1.0)
    g = g.replace(tau=jnp.full((16,), 30.0))
    rates = mut.default_rates(
        p_weight=0.2, sigma_weight=0.5, p_node=0.4, sigma_node=0.01
    )
    out = jax.jit(jax.vmap(lambda k: mut.parametric(k, cfg, g, rates)))(
        jax.random.split(jax.random.key(12), 300)
    )
    links = np.asarray(link_mask(g))
    dw = (np.asarray(out.weight) - np.asarray(g.weight))[:, links]
    changed = dw != 0
    assert _binomial_ok(changed.sum(), changed.size, 0.2)
    assert abs(dw[changed].std() - 0.5) < 0.05
    assert abs(dw[changed].mean()) < 0.05
    # structure untouched, absent links keep weight 0
    assert np.array_equal(
        np.asarray(out.conn_mask), np.broadcast_to(links, out.conn_mask.shape)
    )
    neurons = np.asarray(g.node_mask) & (np.asarray(g.role) != 0)
    dtau = (np.asarray(out.tau) - 30.0)[:, neurons]
    moved = dtau != 0
    assert _binomial_ok(moved.sum(), moved.size, 0.4)
    assert abs(dtau[moved].std() - 0.69) < 0.1  # sigma_node * (70 - 1)
    # inputs never change their parameters
    assert np.all(np.asarray(out.tau)[:, :4] == 30.0)


def test_constraints_protect_frozen_modules():
    g = SPEC.dense_random(jax.random.key(13), n_hidden=3, p_connect=0.5)
    frozen = mut.freeze(CFG, g, "all")
    rates = BUSY
    out = jax.jit(
        jax.vmap(
            lambda k: mut.parametric(
                k, CFG, mut.ens3_structural(k, CFG, g, rates, frozen), rates, frozen
            )
        )
    )(jax.random.split(jax.random.key(14), 64))
    links = np.asarray(link_mask(g))
    assert np.all(np.asarray(out.conn_mask)[:, links])  # no frozen link deleted
    assert np.all(np.asarray(out.weight)[:, links] == np.asarray(g.weight)[links])
    hidden = np.asarray(g.node_mask) & (np.asarray(g.role) == HIDDEN)
    assert np.all(np.asarray(out.node_mask)[:, hidden])
    # new links only where allowed
    allowed = np.zeros((12, 12), bool)
    allowed[SPEC.first_output, SPEC.first_hidden + 5] = True
    c = mut.free_constraints(SPEC).replace(
        link_allowed=jnp.asarray(allowed), hidden_allowed=jnp.zeros(12, bool)
    )
    empty = SPEC.empty()
    r = mut.default_rates(p_add_link=1.0, p_add_neuron=1.0, p_del_link=0.0)
    grown = jax.jit(lambda k: mut.ens3_structural(k, CFG, empty, r, c))(
        jax.random.key(15)
    )
    assert int(n_hidden(grown)) == 0
    assert int(n_connections(grown)) == 0  # the allowed link's source is not live


def test_self_loop_hysteresis_state_persists():
    """A tanh neuron with self-weight 2 is bistable: the same input gives different
    outputs depending on the past (the state is carried across steps)."""
    spec = GraphSpec(max_nodes=3, n_inputs=1, n_outputs=1)
    cfg = mut.MutationConfig(spec)
    g = mut.insert_links(jax.random.key(0), cfg, spec.empty(), jnp.zeros((3, 3), bool))
    conn = np.zeros((3, 3), bool)
    conn[1, 1] = conn[1, 0] = True
    w = np.zeros((3, 3), np.float32)
    w[1, 1], w[1, 0] = 2.0, 1.0
    g = g.replace(conn_mask=jnp.asarray(conn), weight=jnp.asarray(w))
    net, params = to_additive(spec, g)
    idx = int(output_indices(spec, "additive")[0])
    up = jnp.concatenate([jnp.full((20, 1), 2.0), jnp.zeros((20, 1))])
    down = jnp.concatenate([jnp.full((20, 1), -2.0), jnp.zeros((20, 1))])
    _, a = nets.rollout(net, params, jax.random.key(0), up)
    _, b = nets.rollout(net, params, jax.random.key(0), down)
    # same (zero) input for the last 20 steps, opposite remembered states
    assert float(a[-1, idx]) > 0.9 and float(b[-1, idx]) < -0.9
    # float64 reference of o(t+1) = tanh(2 o(t) + x(t))
    o = 0.0
    for x in np.asarray(up)[:, 0]:
        o = np.tanh(2.0 * o + x)
    assert abs(float(a[-1, idx]) - o) < 1e-5
    # without the self-loop the memory is gone
    g0 = g.replace(conn_mask=g.conn_mask.at[1, 1].set(False))
    net0, p0 = to_additive(spec, g0)
    _, c = nets.rollout(net0, p0, jax.random.key(0), up)
    assert abs(float(c[-1, idx])) < 1e-6


def test_initial_genome_and_vector_strategy_route():
    keys = jax.random.split(jax.random.key(16), 32)
    gs = jax.vmap(lambda k: mut.initial_genome(k, CFG, BUSY, n_initial=10))(keys)
    assert np.all(np.asarray(jax.vmap(lambda g: is_consistent(g, SPEC))(gs)))
    base = mut.initial_genome(keys[0], CFG, BUSY, start="minimal", n_initial=0)
    assert int(n_connections(base)) == (SPEC.n_inputs + 1) * SPEC.n_outputs
    assert int(n_hidden(base)) == 0
    vec = jax.vmap(lambda g: graph_to_vector(SPEC, g))(gs)
    back = jax.vmap(lambda v: vector_to_graph(SPEC, v))(vec)
    assert np.array_equal(np.asarray(back.conn_mask), np.asarray(gs.conn_mask))


def test_bad_input_raises_one_clear_line():
    with pytest.raises(ValueError, match="unknown per-node field"):
        mut.NodeGene("speed", 0, 1)
    with pytest.raises(ValueError, match="name:low:high"):
        mut.NodeGene.parse("tau-1-70")
    with pytest.raises(ValueError, match="unknown mutation rate"):
        mut.default_rates(p_flip=0.1)
    with pytest.raises(ValueError, match="must be in"):
        mut.default_rates(p_weight=1.5)
    with pytest.raises(ValueError, match="freeze mode"):
        mut.freeze(CFG, SPEC.empty(), "some")
    with pytest.raises(ValueError, match="start genome"):
        mut.initial_genome(jax.random.key(0), CFG, BUSY, start="dense")
