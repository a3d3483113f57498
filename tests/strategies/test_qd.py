"""Quality-diversity and multi-objective strategies: archive insertion, cells, CVT,
improvement ranking and k-NN novelty equal plain NumPy (float64) references; NSGA-II
ranks, crowding and hypervolume equal pymoo's; every genome kind (real, bits, graphs)
and emitter runs; bad configuration and NaN descriptors are handled."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.strategies as S
from jaxevo.genome import GraphSpec, graph_vector_size, is_consistent, vector_to_graph
from jaxevo.genome.graph import n_connections, n_hidden
from jaxevo.strategies import archive as arc
from jaxevo.strategies import nsga2 as N
from jaxevo.strategies import variation as V
from tests.strategies.helpers import leaves_np, small, sphere


# --------------------------------------------------------------- NumPy references
def ref_grid_index(d, low, high, cells):
    d = np.asarray(d, np.float64)
    bins = np.floor((d - low) / (np.asarray(high) - low) * cells)
    bins = np.clip(bins, 0, np.asarray(cells) - 1).astype(int)
    return np.ravel_multi_index(tuple(bins.T), cells)


def ref_insert(fit, filled, genomes, batch_g, batch_f, cell, valid):
    """Per cell: best of the batch (lowest index on a tie) replaces an empty cell or a
    strictly worse occupant."""
    fit, filled, genomes = fit.copy(), filled.copy(), genomes.copy()
    for c in np.unique(cell[valid]):
        idx = [i for i in range(len(cell)) if valid[i] and cell[i] == c]
        best = max(batch_f[i] for i in idx)
        winner = min(i for i in idx if batch_f[i] == best)
        if not filled[c] or best > fit[c]:
            fit[c], filled[c], genomes[c] = best, True, batch_g[winner]
    return fit, filled, genomes


def ref_knn(desc, valid, archive, filled, k):
    others = np.concatenate([desc, archive])
    present = np.concatenate([valid, filled])
    out = np.zeros(len(desc))
    for i in range(len(desc)):
        if not valid[i]:
            continue
        d = [
            np.linalg.norm(desc[i] - others[j])
            for j in range(len(others))
            if present[j] and j != i
        ]
        d = sorted(d)[:k]
        out[i] = np.mean(d) if d else 0.0
    return out


# --------------------------------------------------------------- archive functions
def test_grid_index_matches_numpy_including_out_of_bounds():
    rng = np.random.default_rng(0)
    low, high, cells = (-1.0, 0.0, 2.0), (1.0, 5.0, 3.0), (4, 5, 3)
    d = rng.uniform(-1.5, 6.0, (300, 3)).astype(np.float32)
    d[:, 2] = rng.uniform(1.5, 3.5, 300)
    got = np.asarray(arc.grid_index(jnp.asarray(d), low, high, cells))
    np.testing.assert_array_equal(got, ref_grid_index(d, low, high, cells))
    centres = arc.grid_centroids(low, high, cells)
    np.testing.assert_array_equal(
        np.asarray(arc.grid_index(jnp.asarray(centres), low, high, cells)),
        np.arange(60),
    )


def test_insertion_equals_numpy_reference_over_batches_with_ties():
    """Integer fitness makes ties within a batch and with the occupant; few cells make
    many candidates per cell; 20 % invalid candidates are never inserted."""
    rng = np.random.default_rng(1)
    n_cells, pop, dim = 6, 24, 3
    archive = arc.empty_archive(jnp.zeros((n_cells, 2)), dim, jnp.float32)
    fit, filled = np.zeros(n_cells), np.zeros(n_cells, bool)
    genomes = np.zeros((n_cells, dim))
    insert = jax.jit(arc.insert)
    for _ in range(6):
        g = rng.normal(size=(pop, dim)).astype(np.float32)
        f = rng.integers(0, 4, pop).astype(np.float32)
        cell = rng.integers(0, n_cells, pop).astype(np.int32)
        valid = rng.random(pop) > 0.2
        archive, held = insert(
            archive, jnp.asarray(g), jnp.asarray(f), jnp.zeros((pop, 2)),
            jnp.asarray(cell), jnp.asarray(valid),
        )  # fmt: skip
        fit, filled, genomes = ref_insert(fit, filled, genomes, g, f, cell, valid)
        np.testing.assert_array_equal(np.asarray(archive.filled), filled)
        np.testing.assert_array_equal(np.asarray(archive.fitness), fit)
        np.testing.assert_array_equal(np.asarray(archive.genomes), genomes)
        for i in np.flatnonzero(np.asarray(held)):  # a holder is its cell's elite
            np.testing.assert_array_equal(genomes[cell[i]], g[i])
    assert filled.all()


def test_improvement_ranking_orders_new_then_improving_then_rest():
    archive = arc.empty_archive(jnp.zeros((4, 1)), 1, jnp.float32)
    archive = archive.replace(
        fitness=jnp.array([5.0, 1.0, 0.0, 0.0]),
        filled=jnp.array([True, True, False, False]),
    )
    fitness = jnp.array([6.0, 0.5, -3.0, 1.5, 7.0, -3.0, 9.0])
    cell = jnp.array([0, 1, 2, 1, 0, 3, 1], jnp.int32)
    valid = jnp.array([True, True, True, True, True, True, False])
    got = np.asarray(arc.improvement_fitness(archive, fitness, cell, valid))
    # new cells (2: -3 and 3: -3, tie -> lower index better), improving (4: +2,
    # 0: +1, 3: +0.5), the rest (1: -0.5); invalid last.
    best_first = [2, 5, 4, 0, 3, 1]
    np.testing.assert_array_equal(got[best_first], np.arange(1, 7)[::-1])
    assert got[6] == -np.inf


def test_cvt_centroids_equal_numpy_lloyd_and_nearest_index():
    key, n_c, n_s, iters = jax.random.key(3), 7, 400, 6
    low, high = (0.0, -1.0), (2.0, 1.0)
    got = np.asarray(arc.cvt_centroids(key, n_c, low, high, n_s, iters))
    u = np.asarray(jax.random.uniform(key, (n_s, 2)), np.float64)
    samples = np.asarray(low) + u * (np.asarray(high) - low)
    c = samples[:n_c].copy()
    for _ in range(iters):
        assign = np.argmin(((samples[:, None] - c[None]) ** 2).sum(-1), axis=1)
        for j in range(n_c):
            if (assign == j).any():
                c[j] = samples[assign == j].mean(0)
    np.testing.assert_allclose(got, c, atol=2e-5)
    d = np.random.default_rng(0).uniform(-1, 2, (50, 2)).astype(np.float32)
    near = np.argmin(((d[:, None] - got[None]) ** 2).sum(-1), axis=1)
    np.testing.assert_array_equal(np.asarray(arc.nearest_index(d, got)), near)


def test_knn_novelty_and_ring_archive_equal_numpy():
    rng = np.random.default_rng(2)
    desc = rng.normal(size=(10, 2)).astype(np.float32)
    valid = rng.random(10) > 0.3
    store = rng.normal(size=(6, 2)).astype(np.float32)
    filled = np.array([True, True, True, False, False, False])
    for k in (1, 3, 20):
        got = np.asarray(arc.knn_novelty(desc, valid, store, filled, k))
        np.testing.assert_allclose(
            got, ref_knn(desc, valid, store, filled, k), rtol=1e-5
        )
    buf, full, ptr = jnp.zeros((4, 2)), jnp.zeros((4,), bool), jnp.int32(3)
    add = np.array([1, 0, 1, 1, 1, 1, 1, 0, 0, 0], bool)  # 6 additions, capacity 4
    buf, full, ptr = arc.ring_add(buf, full, ptr, desc, add)
    writes = np.flatnonzero(add)
    expect = np.zeros((4, 2), np.float32)
    for n, i in enumerate(writes):
        expect[(3 + n) % 4] = desc[i]
    np.testing.assert_array_equal(np.asarray(buf), expect)
    assert np.asarray(full).all() and int(ptr) == (3 + 6) % 4


def test_isoline_sbx_and_polynomial_operators():
    """Iso+LineDD equals its equation on the same normal draws (float64 NumPy); SBX
    children stay in the bounds and, with the bounds far away (a symmetric spread),
    keep the parents' per-gene sum; polynomial mutation stays in the bounds and
    mutates about rate x genes."""
    key = jax.random.key(8)
    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, (64, 5)).astype(np.float32)
    y = rng.uniform(-1, 1, (64, 5)).astype(np.float32)
    got = np.asarray(V.isoline(key, x, y, 0.05, 0.3))
    k_iso, k_line = jax.random.split(key)
    iso = np.asarray(jax.random.normal(k_iso, x.shape), np.float64)
    line = np.asarray(jax.random.normal(k_line, (64, 1)), np.float64)
    np.testing.assert_allclose(got, x + 0.05 * iso + 0.3 * line * (y - x), atol=1e-6)
    low, high = jnp.full(5, -1.0), jnp.full(5, 1.0)
    c1, c2 = V.sbx(key, x, y, 15.0, 1.0, 0.5, low, high)
    assert np.all(np.abs(np.asarray(c1)) <= 1) and np.all(np.abs(np.asarray(c2)) <= 1)
    assert not np.allclose(np.asarray(c1), x)
    far = jnp.full(5, 1e4)  # bounds far away: the spread is symmetric, sums kept
    c1, c2 = V.sbx(key, x, y, 15.0, 1.0, 0.5, -far, far)
    np.testing.assert_allclose(np.asarray(c1 + c2), x + y, atol=1e-3)
    m = np.asarray(V.polynomial(key, jnp.asarray(x), 20.0, 0.2, low, high))
    assert np.all(np.abs(m) <= 1)
    assert 0.1 < np.mean(m != x) < 0.3


# ------------------------------------------------------------------ NSGA-II parity
def test_ranks_and_crowding_equal_pymoo_on_random_fronts():
    pytest.importorskip("pymoo")
    from pymoo.operators.survival.rank_and_crowding.metrics import (
        get_crowding_function,
    )
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rng = np.random.default_rng(4)
    crowd = get_crowding_function("cd")
    ranks_fn = jax.jit(N.non_dominated_ranks)
    crowding_fn = jax.jit(N.crowding_distance)
    for n, m in ((40, 2), (40, 3), (40, 2)):
        f = rng.normal(size=(n, m)).astype(np.float32)
        if m == 2:
            f = np.round(f, 1)  # ties and duplicate points
        valid = np.ones(n, bool)
        rank = np.asarray(ranks_fn(jnp.asarray(f), jnp.asarray(valid)))
        fronts = NonDominatedSorting().do(-f.astype(np.float64))  # pymoo minimises
        expect = np.zeros(n, int)
        for r, front in enumerate(fronts):
            expect[front] = r
        np.testing.assert_array_equal(rank, expect)
        cd = np.asarray(crowding_fn(jnp.asarray(f), jnp.asarray(rank)))
        for front in fronts:
            np.testing.assert_allclose(
                cd[front], crowd.do(-f[front].astype(np.float64)), rtol=1e-5
            )
    invalid = np.zeros(n, bool)
    invalid[::3] = True
    rank = np.asarray(ranks_fn(jnp.asarray(f), jnp.asarray(~invalid)))
    assert np.all(rank[invalid] == n) and np.all(rank[~invalid] < n)


def test_hypervolume_exact_2d_and_monte_carlo_3d_equal_pymoo():
    pytest.importorskip("pymoo")
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(5)
    f2 = rng.uniform(0, 1, (30, 2)).astype(np.float32)
    valid = rng.random(30) > 0.2
    ref2 = np.array([-0.1, 0.2], np.float32)  # some points lie below the reference
    keep = valid & np.all(f2 > ref2, axis=1)
    expect = HV(ref_point=-ref2.astype(np.float64))(-f2[keep].astype(np.float64))
    got = float(N.hypervolume(jnp.asarray(f2), jnp.asarray(valid), jnp.asarray(ref2)))
    assert got == pytest.approx(expect, rel=1e-5)
    f3 = rng.uniform(0, 1, (12, 3)).astype(np.float32)
    ref3 = np.zeros(3, np.float32)
    expect3 = HV(ref_point=-ref3.astype(np.float64))(-f3.astype(np.float64))
    samples = 40_000
    got3 = float(
        N.hypervolume(
            jnp.asarray(f3), jnp.ones(12, bool), jnp.asarray(ref3),
            key=jax.random.key(0), n_samples=samples,
        )
    )  # fmt: skip
    box = float(np.prod(f3.max(0) - ref3))
    q = expect3 / box
    assert abs(got3 - expect3) < 4 * box * np.sqrt(q * (1 - q) / samples)


# ------------------------------------------------------------- strategies, options
def _run(strategy, gens, fitness_fn, descriptor_fn=None, objective_fn=None, key=0):
    state = strategy.init(jax.random.key(key))
    metrics = None
    for k in jax.random.split(jax.random.key(key + 1), gens):
        genomes, state = strategy.ask(k, state)
        extra = {}
        if descriptor_fn is not None:
            extra["descriptors"] = descriptor_fn(genomes)
        if objective_fn is not None:
            extra["objectives"] = objective_fn(genomes)
        state, metrics = strategy.tell(state, genomes, fitness_fn(genomes), **extra)
    return state, metrics


@pytest.mark.parametrize(
    ("options", "match"),
    [
        (dict(descriptor_low=(1.0, 0.0), descriptor_high=(0.0, 1.0)), "reversed"),
        (dict(cells=0), "cells must be an int >= 1"),
        (dict(cells=(3, 0)), "cells must be an int >= 1"),
        (dict(descriptor_low=(np.nan, 0.0)), "finite"),
        (dict(descriptor_low=(0.0,)), "one bound per descriptor"),
        (dict(archive="voronoi"), "valid: grid, cvt"),
        (dict(emitter="nope"), "unknown emitter"),
        (dict(emitter="isoline", genome_kind="bits"), "needs real genomes"),
        (dict(emitter="gaussian", emitter_options={"sigma": 1}), "no emitter_options"),
        (dict(emitter="novelty"), "single-objective"),
        (dict(archive="cvt", n_centroids=50, cvt_samples=10), "cvt_samples"),
    ],
)
def test_bad_map_elites_config_raises_one_line(options, match):
    with pytest.raises(ValueError, match=match) as err:
        S.make("map-elites", pop_size=8, genome_size=4, **options)
    assert "\n" not in str(err.value)


def test_bad_novelty_and_nsga2_config_and_missing_descriptors():
    for name, options, match in (
        ("novelty", dict(k=0), "k must be >= 1"),
        ("novelty", dict(combine="sum"), "valid: novelty, weighted"),
        ("novelty", dict(base="nsga2"), "single-objective"),
        ("nsga2", dict(hv_reference=(0.0,)), "hv_reference"),
        ("nsga2", dict(variation="sbx"), "finite low/high"),
    ):
        with pytest.raises(ValueError, match=match):
            S.make(name, pop_size=8, genome_size=4, **options)
    me = small("map-elites")  # the contract test's instance: compiled once
    state = me.init(jax.random.key(0))
    genomes, state = me.ask(jax.random.key(1), state)
    with pytest.raises(ValueError, match="needs descriptors="):
        me.tell(state, genomes, sphere(genomes))
    with pytest.raises(ValueError, match=r"descriptors must have shape \(8, 2\)"):
        me.tell(state, genomes, sphere(genomes), descriptors=jnp.zeros((8, 3)))


def test_nan_descriptor_is_invalid_never_inserted_and_state_stays_finite():
    me = small("map-elites")
    state = me.init(jax.random.key(0))
    genomes, state = me.ask(jax.random.key(1), state)
    desc = np.tanh(np.asarray(genomes[:, :2], np.float32))
    desc[[1, 4], 0] = np.nan
    desc[6, 1] = np.inf
    state, m = me.tell(state, genomes, sphere(genomes), descriptors=jnp.asarray(desc))
    assert int(m["n_invalid"]) == 3
    stored = np.asarray(state.archive.genomes)[np.asarray(state.archive.filled)]
    for i in (1, 4, 6):
        assert not any(np.array_equal(row, genomes[i]) for row in stored)
    for leaf in leaves_np(state.replace(best_fitness=jnp.zeros(()))):
        if np.issubdtype(leaf.dtype, np.floating):
            assert np.isfinite(leaf).all()
    assert float(m["archive_size"]) == len({tuple(r) for r in np.asarray(stored)})


def _first_genes(genomes):
    return (jnp.clip(genomes[:, :2].astype(jnp.float32), -1, 1) + 1) / 2


def test_cmaes_emitter_fills_the_archive():
    """A strategy as emitter, CMA-ES told the improvement ranking (the Gaussian emitter
    and the CVT run in the contract, runner and learning tests): archive grows, every
    elite sits in the cell of its descriptor, QD score / coverage agree with the
    archive; the emitter's mean moves."""
    common = dict(pop_size=16, genome_size=4, low=-1.0, high=1.0)
    for name, options in (("map-elites", dict(cells=(4, 4), emitter="cmaes")),):
        me = S.make(name, **common, **options)
        state, m = _run(me, 6, sphere, _first_genes)
        a = jax.device_get(state.archive)
        assert (
            m["archive_size"] >= 4 and m["coverage"] == m["archive_size"] / me.n_cells
        )
        cells = np.asarray(me.cell_index(state.archive, a.descriptors))
        assert np.all(cells[a.filled] == np.flatnonzero(a.filled))
        np.testing.assert_allclose(
            m["qd_score"],
            a.fitness[a.filled].sum() - me.min_fitness * a.filled.sum(),
            rtol=1e-5,
        )
        assert m["max_fitness"] == a.fitness[a.filled].max()
        if options.get("emitter") == "cmaes":
            assert not np.allclose(np.asarray(state.emitter.mean), 0.0)


def test_bit_genomes_map_elites():
    """Bit strings (uint8) stay bits in the archive. (Novelty search on bits is its GA
    base with genome_kind="bits"; NSGA-II's bit variation is the GA's uniform crossover
    and bit flips, ``operators``.)"""
    d = 12

    def bits_desc(g):
        g = g.astype(jnp.float32)
        return jnp.stack([g[:, :6].mean(1), g[:, 6:].mean(1)], axis=1)

    def ones(g):
        return jnp.sum(g.astype(jnp.float32), axis=1)

    me = S.make(
        "map-elites", pop_size=16, genome_size=d, genome_kind="bits", cells=(7, 7),
        descriptor_low=(0.0, 0.0), descriptor_high=(1.0001, 1.0001),
    )  # fmt: skip
    state, m = _run(me, 8, ones, bits_desc)
    assert state.archive.genomes.dtype == jnp.uint8 and m["archive_size"] >= 10


GRAPH = dict(max_nodes=5, n_inputs=2, n_outputs=1)
GSPEC = GraphSpec(**GRAPH)


@pytest.mark.slow
def test_graph_genomes_evolve_topology_under_map_elites():
    """QD with topology evolution: the descriptor is (hidden neurons, links) of the
    decoded graph; the archive fills cells of several sizes, every genome stays a
    consistent graph. (NSGA-II's variation="graph" calls the same ``GraphOps.mutate``;
    novelty search on graphs is ``base="ens3"``, the registered structure strategy.)"""
    size = graph_vector_size(GSPEC)
    opts = dict(GRAPH, variation="ens3")

    def sizes(genomes):
        def one(v):
            g = vector_to_graph(GSPEC, v)
            return jnp.stack([n_hidden(g), n_connections(g)]).astype(jnp.float32)

        return jax.vmap(one)(genomes)

    def fit(genomes):
        return -jnp.sum(jnp.abs(genomes), axis=1) * 0.01

    me = S.make(
        "map-elites", pop_size=16, genome_size=size, emitter="graph",
        emitter_options=opts, descriptor_low=(0, 0), descriptor_high=(2, 12),
        cells=(2, 6),
    )  # fmt: skip
    state, m = _run(me, 8, fit, sizes)
    a = jax.device_get(state.archive)
    assert len(np.unique(a.descriptors[a.filled][:, 0])) >= 2  # several topologies
    ok = jax.vmap(lambda v: is_consistent(vector_to_graph(GSPEC, v), GSPEC))(
        jnp.asarray(a.genomes[a.filled])
    )
    assert np.all(np.asarray(ok))


def test_novelty_scores_told_to_the_ga_equal_numpy_for_each_combination():
    """The base GA is told novelty (k-NN against batch + archive, NumPy reference),
    or ``w * novelty + (1 - w) * fitness``: its next population equals the GA told
    that score directly."""
    rng = np.random.default_rng(6)
    ns = S.make("novelty", pop_size=12, genome_size=3, k=3, archive_size=8,
                combine="weighted")  # fmt: skip
    for w in (1.0, 0.3):  # weight 1: pure novelty, as combine="novelty" tells
        params = ns.default_params().replace(novelty_weight=jnp.float32(w))
        state = ns.init(jax.random.key(0), params)
        for gen in range(3):
            genomes, state = ns.ask(jax.random.key(gen + 1), state)
            fitness = jnp.asarray(rng.normal(size=12), jnp.float32)
            desc = genomes[:, :2]
            nov = ref_knn(
                np.asarray(desc, np.float64), np.ones(12, bool),
                np.asarray(state.archive, np.float64), np.asarray(state.filled), 3,
            )  # fmt: skip
            score = w * nov + (1 - w) * np.asarray(fitness, np.float64)
            expect, _ = ns.base_strategy.tell(
                state.base, genomes, jnp.asarray(score, jnp.float32)
            )
            state, m = ns.tell(state, genomes, fitness, descriptors=desc)
            np.testing.assert_array_equal(
                np.asarray(state.base.population), np.asarray(expect.population)
            )
            np.testing.assert_allclose(m["novelty_max"], nov.max(), rtol=1e-5)
        assert int(m["archive_size"]) == int(np.asarray(state.filled).sum()) > 0


def test_dynamic_threshold_follows_lehman_and_stanley_rule():
    """``archive_add="dynamic"``: entries are individuals above the current threshold;
    after a generation with >= raise_at entries the threshold grows by raise_factor,
    after lower_after empty generations in a row it shrinks by lower_factor (never
    below the floor). A plain Python reference of the rule, fed the same novelties
    (k-NN, NumPy), predicts the threshold and archive size of every generation."""
    rng = np.random.default_rng(3)
    pop, k = 10, 3
    ns = S.make("novelty", pop_size=pop, genome_size=2, k=k, archive_size=64,
                archive_add="dynamic", lower_after=3, raise_at=4)  # fmt: skip
    params = ns.default_params().replace(
        add_threshold=jnp.float32(0.05),
        threshold_floor=jnp.float32(0.04),
        lower_factor=jnp.float32(0.8),
    )
    state = ns.init(jax.random.key(0), params)
    threshold, idle, n_archive = 0.05, 0, 0
    raised = lowered = 0
    for gen in range(40):
        genomes, state = ns.ask(jax.random.key(gen + 1), state)
        # spread behaviours early (many entries), then one tight cluster (none)
        spread = 1.0 if gen < 4 else 1e-3
        desc = jnp.asarray(0.5 + spread * rng.uniform(-0.5, 0.5, (pop, 2)), jnp.float32)
        nov = ref_knn(
            np.asarray(desc, np.float64), np.ones(pop, bool),
            np.asarray(state.archive, np.float64), np.asarray(state.filled), k,
        )  # fmt: skip
        entries = int(np.sum(nov > threshold))
        n_archive = min(n_archive + entries, 64)
        idle = idle + 1 if entries == 0 else 0
        if idle >= 3:
            threshold, idle, lowered = max(threshold * 0.8, 0.04), 0, lowered + 1
        if entries >= 4:
            threshold, raised = threshold * 1.2, raised + 1
        state, m = ns.tell(state, genomes, jnp.zeros(pop), descriptors=desc)
        np.testing.assert_allclose(float(m["novelty_threshold"]), threshold, rtol=1e-5)
        assert int(m["archive_size"]) == n_archive
    assert raised >= 1 and lowered >= 2  # both branches ran
    assert threshold == pytest.approx(0.04)  # and the floor held


def test_fixed_threshold_never_moves():
    ns = S.make("novelty", pop_size=8, genome_size=2, k=3, archive_size=16)
    state = ns.init(jax.random.key(0), ns.default_params())
    for gen in range(5):
        genomes, state = ns.ask(jax.random.key(gen + 1), state)
        state, m = ns.tell(state, genomes, jnp.zeros(8), descriptors=genomes)
        assert float(m["novelty_threshold"]) == pytest.approx(0.1)
