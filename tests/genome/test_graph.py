"""Padded masked graph genome: dense equivalence, exact zero effect, consistency, vmap."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.genome import (
    BIAS,
    DYNAMICS,
    HIDDEN,
    INPUT,
    GraphGenome,
    GraphSpec,
    effective_weights,
    embed_graph,
    graph_to_vector,
    graph_vector_size,
    is_consistent,
    link_mask,
    n_connections,
    n_hidden,
    neuron_slots,
    output_indices,
    prune,
    slot_map,
    to_net,
    vector_to_graph,
    violations,
)

SPECS = {
    "bias": GraphSpec(max_nodes=12, n_inputs=3, n_outputs=2, has_bias=True),
    "plain": GraphSpec(max_nodes=11, n_inputs=3, n_outputs=2, has_bias=False),
}
STEPS = 50
WEIGHT_SCALE = {"additive": 1.5, "ctrnn": 4.0, "izhikevich": 15.0, "pnn": 1.0}


def messy_genome(seed, spec, dynamics):
    """Every other hidden slot live; links drawn everywhere (also into inputs and dead
    nodes, which decoders must ignore); weights nonzero even where no link exists;
    random per-node parameters. Drawn with NumPy (no compilation)."""
    rng = np.random.default_rng(seed)
    m = spec.max_nodes
    role = spec.roles()
    node_mask = role != HIDDEN
    node_mask[np.flatnonzero(role == HIDDEN)[::2]] = True
    presets = np.asarray(list(nets.IZHIKEVICH_PRESETS.values()), np.float32)
    abcd = presets[rng.integers(0, len(presets), m)]

    def f32(x):
        return jnp.asarray(np.asarray(x, np.float32))

    return GraphGenome(
        node_mask=jnp.asarray(node_mask),
        role=jnp.asarray(role),
        conn_mask=jnp.asarray(rng.random((m, m)) < 0.6),
        weight=f32(rng.uniform(-1, 1, (m, m)) * WEIGHT_SCALE[dynamics]),
        bias=f32(rng.uniform(-1, 1, m)),
        tau=f32(rng.uniform(1, 5, m)),
        theta=f32(rng.uniform(-1, 1, m)),
        gain=f32(rng.uniform(0.5, 2, m)),
        izh_a=f32(abcd[:, 0]),
        izh_b=f32(abcd[:, 1]),
        izh_c=f32(abcd[:, 2]),
        izh_d=f32(abcd[:, 3]),
        rule=jnp.asarray(rng.integers(0, 4, m).astype(np.int32)),
        eta=f32(rng.choice([0.0, 0.3, 0.6, 1.0], m)),
        sign=f32(np.where(rng.random(m) < 0.6, 1.0, -1.0)),
        activation=jnp.asarray(rng.integers(0, 2, m).astype(np.int32)),
    )


def reference_masks(spec, g):
    """NumPy: live nodes and acting links, from the rules in the module docstring."""
    role = spec.roles()
    live = np.asarray(g.node_mask) | (role != HIDDEN)
    receives = (role != INPUT) & (role != BIAS)
    links = np.asarray(g.conn_mask) & np.outer(live, live) & receives[:, None]
    return live, links


def inputs_for(spec, seed, dynamics):
    scale = 1.0 if dynamics != "izhikevich" else 5.0
    rng = np.random.default_rng(seed)
    return jnp.asarray(rng.uniform(0, scale, (STEPS, spec.n_inputs)).astype(np.float32))


@functools.partial(jax.jit, static_argnames=("spec", "dynamics"))
def run_graph(spec, dynamics, g, key, inputs):
    net, params = to_net(spec, g, dynamics)
    return nets.rollout(net, params, key, inputs)[1]


@functools.partial(jax.jit, static_argnames="net")
def run_dense(net, params, key, inputs):
    return nets.rollout(net, params, key, inputs)[1]


def dense_equivalent(spec, g, dynamics):
    """The same network built by hand on the live nodes only (compact, no masks)."""
    live, links = reference_masks(spec, g)
    w = np.where(links, np.asarray(g.weight), 0.0).astype(np.float32)
    n_in = spec.first_output  # inputs plus the bias fed as a constant input
    if dynamics == "additive":
        keep = np.flatnonzero(live)
        net = nets.Additive(n_nodes=keep.size, n_inputs=n_in)
        params = nets.AdditiveParams(
            w=jnp.asarray(w[keep][:, keep]),
            b=g.bias[keep],
            activation=g.activation[keep],
        )
        return net, params, keep
    keep = np.flatnonzero(live[spec.first_output :]) + spec.first_output
    w_rec, w_in = jnp.asarray(w[keep][:, keep]), jnp.asarray(w[keep][:, :n_in])
    if dynamics == "ctrnn":
        net = nets.CTRNN(n_neurons=keep.size, n_inputs=n_in)
        params = nets.CTRNNParams(
            tau=g.tau[keep], theta=g.theta[keep], w=w_rec, w_in=w_in, gain=g.gain[keep]
        )
    else:
        net = nets.Izhikevich(n_neurons=keep.size, n_inputs=n_in)
        params = nets.IzhikevichParams(
            a=g.izh_a[keep],
            b=g.izh_b[keep],
            c=g.izh_c[keep],
            d=g.izh_d[keep],
            w=w_rec,
            w_in=w_in,
        )
    return net, params, keep - spec.first_output


@pytest.mark.parametrize(
    ("spec_name", "dynamics"),
    [
        ("bias", "additive"),
        ("bias", "ctrnn"),
        ("bias", "izhikevich"),
        ("plain", "ctrnn"),
    ],
)
def test_masked_graph_equals_dense_equivalent(spec_name, dynamics):
    spec = SPECS[spec_name]
    key = jax.random.key(11)
    g = messy_genome(11, spec, dynamics)
    inputs = inputs_for(spec, 12, dynamics)
    padded = np.asarray(run_graph(spec, dynamics, g, key, inputs))
    net, params, index = dense_equivalent(spec, g, dynamics)
    dense_inputs = jnp.concatenate(
        [inputs, jnp.ones((STEPS, spec.n_bias), jnp.float32)], axis=1
    )
    dense = np.asarray(run_dense(net, params, key, dense_inputs))
    assert padded.shape[0] == STEPS and np.all(np.isfinite(padded))
    if dynamics == "izhikevich":
        assert dense.sum() > 10, "the test network should spike"
        np.testing.assert_array_equal(padded[:, index], dense)
    else:
        np.testing.assert_allclose(padded[:, index], dense, rtol=1e-5, atol=1e-6)
    # the outputs sit where output_indices says
    out = output_indices(spec, dynamics)
    assert np.array_equal(
        neuron_slots(spec, dynamics)[out], np.arange(3 + spec.n_bias, 5 + spec.n_bias)
    )


def pnn_reference(spec, g, w0, inputs):
    """Float64 NumPy PNN on the graph's links (paper 002 eq. 3-4, masked synapses)."""
    _, links = reference_masks(spec, g)
    mask = links.astype(np.float64)
    n_in = spec.n_inputs
    sign = np.where(np.asarray(g.sign) >= 0, 1.0, -1.0)
    rule = np.asarray(g.rule)[:, None]
    eta = np.asarray(g.eta, np.float64)[:, None]
    w = np.asarray(w0, np.float64) * mask
    a = np.zeros(spec.max_nodes)
    if spec.has_bias:
        a[n_in] = 1.0
    outs = []
    for inp in np.asarray(inputs, np.float64):
        ext = np.zeros(spec.max_nodes)
        ext[:n_in] = inp
        a = 1.0 / (1.0 + np.exp(-((w * sign[None, :]) @ a))) + ext
        if spec.has_bias:
            a[n_in] = 1.0
        h = a.copy()
        h[:n_in] /= 2.0
        x, y = h[None, :], h[:, None]
        grow = (1 - w) * x * y
        f = np.tanh(4 * (1 - np.abs(x - y)) - 2)
        dw = np.select(
            [rule == 0, rule == 1, rule == 2],
            [grow, w * (-1 + x) * y + grow, w * x * (-1 + y) + grow],
            np.where(f > 0, (1 - w) * f, w * f),
        )
        w = np.clip(w + eta * dw, 0.0, 1.0) * mask
        outs.append(a.copy())
    return np.asarray(outs)


def test_masked_pnn_matches_reference():
    spec = SPECS["bias"]
    key = jax.random.key(21)
    g = messy_genome(21, spec, "pnn")
    inputs = inputs_for(spec, 22, "pnn")
    out = np.asarray(run_graph(spec, "pnn", g, key, inputs))
    net, params = to_net(spec, g, "pnn")
    w0 = np.asarray(net.net.init(params.pnn, key).w)  # the PNN's own U[0, 0.1] draw
    ref = pnn_reference(spec, g, w0, inputs)
    np.testing.assert_allclose(out, ref, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("dynamics", DYNAMICS)
def test_masked_out_node_and_link_have_exactly_zero_effect(dynamics):
    spec = SPECS["bias"]
    key = jax.random.key(31)
    g = messy_genome(31, spec, dynamics)
    inputs = inputs_for(spec, 32, dynamics)
    base = np.asarray(run_graph(spec, dynamics, g, key, inputs))
    live, links = reference_masks(spec, g)
    dead = int(np.flatnonzero(~live)[0])
    absent = np.argwhere(
        ~links & np.outer(live, live) & (spec.roles() != INPUT)[:, None]
    )
    (i, j), (k, l) = absent[0], absent[-1]
    weight = g.weight.at[dead, :].set(1e3).at[:, dead].set(1e3)
    weight = weight.at[i, j].set(1e3).at[k, l].set(jnp.nan)
    conn = g.conn_mask.at[dead, :].set(True).at[:, dead].set(True)
    noisy = g.replace(
        weight=weight,
        conn_mask=conn,
        tau=g.tau.at[dead].set(1e-3),
        theta=g.theta.at[dead].set(1e3),
        bias=g.bias.at[dead].set(1e3),
        izh_c=g.izh_c.at[dead].set(1e3),
        izh_d=g.izh_d.at[dead].set(-1e3),
        eta=g.eta.at[dead].set(1.0),
        sign=g.sign.at[dead].set(-1.0),
        activation=g.activation.at[dead].set(2),
    )
    out = np.asarray(run_graph(spec, dynamics, noisy, key, inputs))
    np.testing.assert_array_equal(out, base)
    # the same dead node brought to life does change the network (the test can fail)
    alive = noisy.replace(
        node_mask=noisy.node_mask.at[dead].set(True), weight=jnp.nan_to_num(weight)
    )
    assert not np.array_equal(
        np.asarray(run_graph(spec, dynamics, alive, key, inputs)), base
    )


def test_effective_weights_and_counts_match_numpy():
    spec = SPECS["bias"]
    g = messy_genome(41, spec, "additive")
    live, links = reference_masks(spec, g)
    np.testing.assert_array_equal(
        effective_weights(g), np.where(links, np.asarray(g.weight), 0.0)
    )
    np.testing.assert_array_equal(link_mask(g), links)
    _, hidden, n_links = summary(g, spec)
    assert int(n_links) == links.sum()
    assert int(hidden) == (live & (spec.roles() == HIDDEN)).sum() == 3


POP = 1000
_pop_keys = jax.random.split(jax.random.key(51), POP)


@functools.partial(jax.jit, static_argnames="spec")
def dense_pop(spec, keys, n_hidden, p):
    return jax.vmap(lambda k: spec.dense_random(k, n_hidden, p))(keys)


def dense_one(spec, index, n_hidden, p):
    """Member ``index`` of a population drawn from the shared keys (one compilation)."""
    return jax.tree.map(lambda x: x[index], dense_pop(spec, _pop_keys, n_hidden, p))


@functools.partial(jax.jit, static_argnames="spec")
def summary(g, spec):
    return is_consistent(g, spec), n_hidden(g), n_connections(g)


check_violations = jax.jit(violations, static_argnames="spec")
check_consistent = jax.jit(is_consistent, static_argnames="spec")


def test_constructors_are_consistent_and_have_the_right_counts():
    spec = SPECS["bias"]
    pop = dense_pop(spec, _pop_keys, 4, 0.3)
    consistent, hidden, links = jax.jit(jax.vmap(lambda g: summary(g, spec)))(pop)
    assert bool(jnp.all(consistent))
    np.testing.assert_array_equal(hidden, np.full(POP, 4))
    # allowed links: into the 2 outputs + 4 hidden, from the 10 live nodes
    allowed = (2 + 4) * (4 + 2 + 4)
    frac = float(links.sum()) / (allowed * POP)
    assert abs(frac - 0.3) < 0.01, frac  # 60000 Bernoulli(0.3): sigma 0.0019
    full = dense_one(spec, 0, 6, 1.0)
    assert summary(full, spec) == (True, 6, (2 + 6) * 12)
    minimal = jax.jit(spec.minimal)(jax.random.key(1))
    assert summary(minimal, spec) == (True, 0, (3 + 1) * 2)
    empty = spec.empty()
    assert summary(empty, spec) == (True, 0, 0)
    unconnected = spec.minimal(jax.random.key(1), connect=False)
    assert summary(unconnected, spec) == (True, 0, 0)
    # self-loops are allowed
    loop = empty.replace(conn_mask=empty.conn_mask.at[4, 4].set(True))
    assert summary(loop, spec) == (True, 0, 1)


def test_same_key_same_genome():
    spec = SPECS["bias"]
    a = dense_one(spec, 3, 2, 0.5)
    reversed_pop = dense_pop(spec, _pop_keys[::-1], 2, 0.5)  # same key, other slot
    b = jax.tree.map(lambda x: x[POP - 1 - 3], reversed_pop)
    c = dense_one(spec, 4, 2, 0.5)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.weight, c.weight)
    minimal = jax.jit(spec.minimal)
    np.testing.assert_array_equal(
        minimal(jax.random.key(5)).weight, minimal(jax.random.key(5)).weight
    )
    assert not np.array_equal(
        minimal(jax.random.key(5)).weight, minimal(jax.random.key(6)).weight
    )


def test_planted_violations_are_caught():
    spec = SPECS["bias"]
    g = dense_one(spec, 6, 2, 0.5)
    dead = spec.first_hidden + 3
    planted = {
        "link_into_input": g.replace(conn_mask=g.conn_mask.at[1, 4].set(True)),
        "dead_link": g.replace(conn_mask=g.conn_mask.at[4, dead].set(True)),
        "missing_fixed_node": g.replace(
            node_mask=g.node_mask.at[4].set(False),
            conn_mask=g.conn_mask.at[4, :].set(False).at[:, 4].set(False),
        ),
        "bad_code": g.replace(rule=g.rule.at[5].set(4)),
        "wrong_roles": g.replace(role=g.role.at[5].set(HIDDEN)),
    }
    into_bias = g.replace(conn_mask=g.conn_mask.at[spec.n_inputs, 5].set(True))
    from_dead = g.replace(conn_mask=g.conn_mask.at[dead, 4].set(True))
    bad_activation = g.replace(activation=g.activation.at[7].set(-1))
    assert bool(check_consistent(g, spec))
    for rule, bad in planted.items():
        found = check_violations(bad, spec)
        assert bool(found[rule]), rule
        assert not any(bool(v) for r, v in found.items() if r != rule), rule
        assert not bool(check_consistent(bad, spec))
    assert bool(check_violations(into_bias, spec)["link_into_input"])
    assert bool(check_violations(from_dead, spec)["dead_link"])
    assert bool(check_violations(bad_activation, spec)["bad_code"])
    repair = jax.jit(prune)
    for bad in (planted["link_into_input"], planted["dead_link"], into_bias, from_dead):
        assert bool(check_consistent(repair(bad), spec))
    assert bool(check_consistent(repair(planted["missing_fixed_node"]), spec))


@pytest.mark.parametrize("dynamics", DYNAMICS)
def test_decoders_jit_and_vmap_over_1000_genomes(dynamics):
    spec = SPECS["bias"]
    pop = dense_pop(spec, _pop_keys, 3, 0.4)
    params = jax.jit(jax.vmap(lambda g: to_net(spec, g, dynamics)[1]))(pop)
    one = to_net(spec, jax.tree.map(lambda x: x[123], pop), dynamics)[1]
    for batched, single in zip(
        jax.tree.leaves(params), jax.tree.leaves(one), strict=True
    ):
        assert batched.shape == (POP, *single.shape)
        np.testing.assert_array_equal(batched[123], single)


def test_graph_vector_round_trip():
    spec = SPECS["bias"]
    g = messy_genome(61, spec, "ctrnn")
    v = jax.jit(lambda g: graph_to_vector(spec, g))(g)
    assert v.shape == (graph_vector_size(spec),) == (2 * 144 + 13 * 12,)
    to_graph = jax.jit(lambda v: vector_to_graph(spec, v))
    back = to_graph(v)
    for x, y in zip(jax.tree.leaves(g), jax.tree.leaves(back), strict=True):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)
    # a vector strategy's noise flips masks only across 0.5 and keeps codes integral
    noisy = to_graph(v + 0.3)
    np.testing.assert_array_equal(noisy.conn_mask, g.conn_mask)
    assert noisy.rule.dtype == jnp.int32


def test_embed_graph_adds_unconnected_inputs_without_changing_behaviour():
    src = GraphSpec(max_nodes=8, n_inputs=2, n_outputs=1, has_bias=True)
    dst = GraphSpec(max_nodes=14, n_inputs=4, n_outputs=2, has_bias=True)
    g = messy_genome(71, src, "additive")
    embed = jax.jit(
        functools.partial(embed_graph, src, dst, output_map=(1,), hidden_offset=2)
    )
    big = embed(g)
    index = slot_map(src, dst, output_map=(1,), hidden_offset=2)
    np.testing.assert_array_equal(index, [0, 1, 4, 6, 9, 10, 11, 12])
    np.testing.assert_array_equal(
        effective_weights(big)[index][:, index], effective_weights(g)
    )
    assert summary(jax.jit(prune)(big), dst)[0]
    x = inputs_for(src, 72, "additive")
    new_inputs = inputs_for(dst, 73, "additive")[:, :2] * 100.0
    key = jax.random.key(0)
    small = run_graph(src, "additive", g, key, x)
    large = run_graph(dst, "additive", big, key, jnp.concatenate([x, new_inputs], 1))
    np.testing.assert_allclose(large[:, index[2:]], small[:, 2:], rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="hidden_offset"):
        embed_graph(src, dst, g, hidden_offset=4)
    with pytest.raises(ValueError, match="input_map"):
        embed_graph(src, dst, g, input_map=(0, 0))


def test_bad_input_raises():
    with pytest.raises(ValueError, match="max_nodes"):
        GraphSpec(max_nodes=4, n_inputs=3, n_outputs=2)
    with pytest.raises(ValueError, match="n_outputs"):
        GraphSpec(max_nodes=8, n_inputs=3, n_outputs=0)
    spec = SPECS["plain"]
    with pytest.raises(ValueError, match="n_hidden"):
        spec.dense_random(jax.random.key(0), spec.max_hidden + 1, 0.5)
    with pytest.raises(ValueError, match="p_connect"):
        spec.dense_random(jax.random.key(0), 1, 1.5)
    with pytest.raises(ValueError, match="choose one of"):
        to_net(spec, spec.empty(), "lstm")
    with pytest.raises(ValueError, match="GraphSpec"):
        to_net(spec, SPECS["bias"].empty(), "ctrnn")
    with pytest.raises(ValueError, match="shape"):
        vector_to_graph(spec, jnp.zeros(3))
