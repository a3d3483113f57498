"""ENS3 / EANT structure strategies: contract, schedule, selection, size
costs, module expansion, jit/scan, determinism."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import strategies
from jaxevo.genome import GraphSpec, graph_to_vector, graph_vector_size
from jaxevo.genome import mutation as mut
from jaxevo.strategies import structure

SPEC = GraphSpec(max_nodes=8, n_inputs=2, n_outputs=1, has_bias=True)
D = graph_vector_size(SPEC)
LAYOUT = dict(max_nodes=8, n_inputs=2, n_outputs=1, has_bias=True)
POP = 16


def _fitness(genomes):
    """A toy fitness: more links is better, one hidden neuron is best."""
    hidden, links = jax.vmap(
        lambda v: mut.packed_sizes(mut.MutationConfig(SPEC), mut.from_vector(SPEC, v))
    )(genomes)
    return links.astype(jnp.float32) - 3.0 * jnp.abs(hidden - 1).astype(jnp.float32)


@pytest.fixture(scope="module")
def eant():
    s = strategies.make("eant", pop_size=POP, genome_size=D, **LAYOUT)
    p = s.default_params()
    p = p.replace(exploitation_steps=jnp.int32(3), n_initial=jnp.int32(4))
    return s, p


def _run(s, state, gens, key=0):
    metrics = []
    for g in range(gens):
        x, state = s.ask(jax.random.fold_in(jax.random.key(key), g), state)
        state, m = s.tell(state, x, _fitness(x))
        metrics.append({k: float(v) for k, v in m.items()})
    return state, metrics


def test_registry_and_bad_options():
    assert {"ens3", "eant"} <= set(strategies.names())
    s = strategies.make("ens3", genome_size=D, **LAYOUT)
    assert s.pop_size == 100 and s.variation == "ens3" and s.selection == "ens3"
    with pytest.raises(ValueError, match="graph_vector_size"):
        strategies.make("eant", pop_size=8, genome_size=D + 1, **LAYOUT)
    with pytest.raises(ValueError, match="unknown selection"):
        strategies.make("eant", pop_size=8, genome_size=D, selection="best", **LAYOUT)
    with pytest.raises(ValueError, match="start='seed'"):
        strategies.make("ens3", pop_size=8, genome_size=D, freeze="all", **LAYOUT)
    with pytest.raises(ValueError, match="node gene"):
        strategies.make(
            "ens3", pop_size=8, genome_size=D, node_genes=("tau",), **LAYOUT
        )
    s = strategies.make("eant", pop_size=8, genome_size=D, **LAYOUT)
    with pytest.raises(ValueError, match="outside"):
        s.init(jax.random.key(0), s.default_params().replace(elite_fraction=0.9))


def test_contract_schedule_and_consistency(eant):
    s, p = eant
    state = s.init(jax.random.key(1), p)
    assert state.population.shape == (POP, D) and state.population.dtype == jnp.float32
    state, metrics = _run(s, state, 7)
    # every 3rd generation (2, 5) is structural, the others parametric
    assert [m["structural"] for m in metrics] == [0, 0, 1, 0, 0, 1, 0]
    assert metrics[-1]["best_so_far"] >= max(m["best"] for m in metrics) - 1e-6
    gs = jax.vmap(lambda v: mut.unpack(SPEC, mut.from_vector(SPEC, v)))(
        state.population
    )
    from jaxevo.genome import is_consistent

    assert np.all(np.asarray(jax.vmap(lambda g: is_consistent(g, SPEC))(gs)))


def test_parametric_generations_keep_structure_remain_keeps_elite(eant):
    s, p = eant
    state = s.init(jax.random.key(2), p)
    x, state = s.ask(jax.random.key(3), state)
    state, m = s.tell(state, x, _fitness(x))  # generation 0: parametric
    assert m["structural"] == 0.0
    masks = lambda pop: np.asarray(pop[:, : 8 + 64])  # noqa: E731  node + conn masks
    parents_masks = masks(x)
    kids = masks(state.population)
    # each child has the structure of some parent
    assert all(any(np.array_equal(k, q) for q in parents_masks) for k in kids)
    # generation 2 is structural; ELITISM-AND-REMAIN copies keep their structure
    for _ in range(2):
        x, state = s.ask(jax.random.key(4), state)
        state, m = s.tell(state, x, _fitness(x))
    assert m["structural"] == 1.0
    fit = np.asarray(_fitness(x))
    order = np.argsort(-fit, kind="stable")
    n_copy = int(round(0.2 * POP))
    copies = masks(state.population)[POP - n_copy :]
    best = masks(x)[order[:n_copy]]
    assert np.array_equal(copies, best)
    assert np.all(np.asarray(state.is_elite_copy)[POP - n_copy :])


def test_scan_equals_python_loop_and_same_key(eant):
    s, p = eant

    def gen(state, k):
        x, state = s.ask(k, state)
        state, m = s.tell(state, x, _fitness(x))
        return state, m["best"]

    keys = jax.random.split(jax.random.key(5), 4)
    init = s.init(jax.random.key(6), p)
    scanned, best = jax.jit(lambda st: jax.lax.scan(gen, st, keys))(init)
    loop = init
    for k in keys:
        loop, _ = gen(loop, k)
    assert np.array_equal(np.asarray(scanned.population), np.asarray(loop.population))
    again, _ = jax.jit(lambda st: jax.lax.scan(gen, st, keys))(
        s.init(jax.random.key(6), p)
    )
    assert np.array_equal(np.asarray(again.population), np.asarray(scanned.population))


def test_nan_fitness_never_selected(eant):
    s, p = eant
    p = p.replace(n_elites=jnp.int32(2))
    state = s.init(jax.random.key(7), p)
    x, state = s.ask(jax.random.key(8), state)
    fit = jnp.arange(POP, dtype=jnp.float32).at[POP - 1].set(jnp.nan)
    new, m = s.tell(state, x, fit)
    assert m["n_invalid"] == 1 and m["best"] == POP - 2
    # the two exact elites are the two best valid individuals, unchanged
    assert np.array_equal(np.asarray(new.population[0]), np.asarray(x[POP - 2]))
    assert np.array_equal(np.asarray(new.population[1]), np.asarray(x[POP - 3]))
    assert np.all(np.isfinite(np.asarray(new.population)))


def test_ens3_copies_depend_on_fitness():
    s = strategies.make("ens3", pop_size=40, genome_size=D, **LAYOUT)
    p = s.default_params().replace(
        n_elites=jnp.int32(0), selection_pressure=jnp.float32(1.0)
    )
    fit = jnp.linspace(0.0, 1.0, 40)
    parents, protected, exact = jax.jit(
        lambda k: s._select(k, fit, jnp.isfinite(fit), p)
    )(jax.random.key(9))
    counts = np.bincount(np.asarray(parents), minlength=40)
    expected = 40 * np.asarray(fit) / np.asarray(fit).sum()
    # stochastic universal sampling: floor or ceil of the expected number of copies
    assert np.all(counts >= np.floor(expected) - 1e-6) and np.all(
        counts <= np.ceil(expected) + 1e-6
    )
    assert counts[0] == 0 and counts[-1] >= 2
    assert not np.any(np.asarray(protected)) and not np.any(np.asarray(exact))


def test_size_costs_from_generation():
    s = strategies.make("ens3", pop_size=8, genome_size=D, **LAYOUT)
    p = s.default_params().replace(
        neuron_cost=jnp.float32(2.0),
        connection_cost=jnp.float32(0.5),
        cost_start=jnp.int32(3),
    )
    g = SPEC.dense_random(jax.random.key(10), n_hidden=2, p_connect=0.5)
    vec = jnp.stack([graph_to_vector(SPEC, g), graph_to_vector(SPEC, SPEC.empty())] * 4)
    fit = jnp.full((8,), 10.0)
    hidden, links = s.sizes(vec)
    before = s.selection_fitness(fit, vec, jnp.int32(2), p)
    after = s.selection_fitness(fit, vec, jnp.int32(3), p)
    assert np.all(np.asarray(before) == 10.0)
    expect = 10.0 - 2.0 * np.asarray(hidden) - 0.5 * np.asarray(links)
    assert np.allclose(np.asarray(after), expect) and after[0] < after[1] == 10.0
    nan = s.selection_fitness(fit.at[0].set(jnp.nan), vec, jnp.int32(3), p)
    assert np.isnan(float(nan[0]))
    # the second step: the costs times cost_raise_factor from cost_raise_start on
    p = p.replace(cost_raise_start=jnp.int32(5), cost_raise_factor=jnp.float32(3.0))
    still = s.selection_fitness(fit, vec, jnp.int32(4), p)
    raised = s.selection_fitness(fit, vec, jnp.int32(5), p)
    assert np.allclose(np.asarray(still), expect)
    assert np.allclose(np.asarray(raised), 10.0 - 3.0 * (10.0 - expect))
    levels = [float(s.cost_level(jnp.int32(g), p)) for g in (2, 3, 4, 5, 9)]
    assert levels == [0.0, 1.0, 1.0, 3.0, 3.0]


def test_module_expansion_seed_and_freeze():
    seed_g = SPEC.dense_random(jax.random.key(11), n_hidden=2, p_connect=0.6)
    seed = graph_to_vector(SPEC, seed_g)
    s = strategies.make(
        "ens3", pop_size=POP, genome_size=D, start="seed", freeze="all", **LAYOUT
    )
    p = s.default_params().replace(seed_genome=seed, n_initial=jnp.int32(3))
    state = s.init(jax.random.key(12), p)
    assert np.array_equal(np.asarray(state.population[0]), np.asarray(seed))
    state, _ = _run(s, state, 4, key=13)
    pop = np.asarray(state.population)
    links = np.asarray(seed_g.conn_mask).reshape(-1)
    conn = pop[:, 8 : 8 + 64] > 0.5
    weight = pop[:, 8 + 64 : 8 + 128]
    assert np.all(conn[:, links])  # the frozen links survive in everyone
    assert np.all(weight[:, links] == np.asarray(seed_g.weight).reshape(-1)[links])
    # init_genome argument seeds too
    other = s.init(jax.random.key(14), s.default_params(), init_genome=seed)
    assert np.array_equal(np.asarray(other.population[0]), np.asarray(seed))


def test_presets_listed():
    assert set(structure.PRESETS) == {"ens3", "eant"}
