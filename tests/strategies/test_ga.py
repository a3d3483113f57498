"""GA operators one by one (counts, distributions, rates within statistical bounds) and
the GA's learning: paper 002's GA on OneMax, a bit GA on a deceptive trap function."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import jaxevo.strategies as S
from jaxevo.strategies import operators as ops
from tests.strategies.helpers import run_scan

Z = 5.0  # statistical checks: |measured - expected| < 5 standard errors
ALPHA = 1e-4  # chi-square tests: reject uniformity only below this p-value


def _within(measured, p, n):
    return abs(measured - p) < Z * math.sqrt(p * (1 - p) / n)


def _id_genomes(pop, dim=4):
    """Real genomes whose every gene is the individual's index (to trace copies)."""
    return jnp.broadcast_to(jnp.arange(pop, dtype=jnp.float32)[:, None], (pop, dim))


# ------------------------------------------------------------------- selection
def test_truncation_best_20_make_5_copies_each():
    fitness = jax.random.permutation(jax.random.key(0), jnp.arange(100.0))
    parents = np.asarray(ops.truncation_selection(fitness, 20))
    counts = np.bincount(parents, minlength=100)
    best20 = np.argsort(-np.asarray(fitness))[:20]
    assert (counts[best20] == 5).all() and counts.sum() == 100
    assert counts[np.setdiff1d(np.arange(100), best20)].sum() == 0


def test_paper002_tell_makes_5_copies_and_keeps_one_best_unchanged():
    ga = S.make(
        "ga-paper002", genome_size=50, crossover="none", mutation="bitflip"
    )  # crossover off so copies are traceable
    params = ga.default_params().replace(mutation_rate=jnp.float32(0.3))
    state = ga.init(jax.random.key(0), params)
    genomes, state = ga.ask(jax.random.key(1), state)
    fitness = jax.random.permutation(jax.random.key(2), jnp.arange(100.0))
    new, _ = ga.tell(state, genomes, fitness)
    best = int(jnp.argmax(fitness))
    np.testing.assert_array_equal(new.population[0], genomes[best])  # elite unchanged
    assert bool(new.is_elite_copy[0]) and int(new.is_elite_copy.sum()) == 1
    # Every other child differs from its parent (30% flips of 50 bits).
    parents = np.asarray(ops.truncation_selection(fitness, 20))
    changed = np.any(np.asarray(new.population) != np.asarray(genomes)[parents], axis=1)
    assert not changed[0] and changed[1:].all()


def test_paper002_default_operators():
    ga = S.make("ga-paper002", genome_size=325)
    p = ga.default_params()
    assert (ga.pop_size, ga.genome_kind, ga.selection, ga.crossover) == (
        100,
        "bits",
        "truncation",
        "single_point",
    )
    assert float(p.truncation_fraction) * ga.pop_size == pytest.approx(20)
    assert int(p.n_elites) == 1
    assert float(p.crossover_rate) == pytest.approx(0.04)
    assert float(p.mutation_rate) == pytest.approx(0.02)


def test_elites_survive_many_generations_unchanged():
    ga = S.make(
        "ga", pop_size=20, genome_size=8, selection="tournament", tournament_size=3
    )
    params = ga.default_params().replace(
        n_elites=jnp.int32(3), mutation_rate=jnp.float32(1.0), mutation_sigma=1.0
    )
    state = ga.init(jax.random.key(0), params)
    for k in jax.random.split(jax.random.key(1), 6):
        genomes, state = ga.ask(k, state)
        fitness = -jnp.sum(genomes**2, axis=1)
        order = np.argsort(-np.asarray(fitness), kind="stable")[:3]
        state, _ = ga.tell(state, genomes, fitness)
        np.testing.assert_array_equal(state.population[:3], np.asarray(genomes)[order])
        assert np.asarray(state.is_elite_copy).tolist() == [True] * 3 + [False] * 17


def test_linear_rank_selection_probabilities():
    pop, s, draws = 10, 1.7, 400
    fitness = jnp.asarray(np.random.default_rng(0).permutation(pop), jnp.float32)
    keys = jax.random.split(jax.random.key(0), draws)
    parents = jax.vmap(lambda k: ops.rank_selection(k, fitness, s))(keys)
    counts = np.bincount(np.asarray(parents).ravel(), minlength=pop)
    rank = pop - 1 - np.asarray(fitness)  # 0 = best
    probs = (2 - s) / pop + 2 * (pop - 1 - rank) * (s - 1) / (pop * (pop - 1))
    assert stats.chisquare(counts, probs * counts.sum()).pvalue > ALPHA


def test_tournament_selection_probabilities():
    pop, t, draws = 10, 3, 400
    fitness = jnp.asarray(np.random.default_rng(1).permutation(pop), jnp.float32)
    keys = jax.random.split(jax.random.key(1), draws)
    parents = jax.vmap(lambda k: ops.tournament_selection(k, fitness, t))(keys)
    counts = np.bincount(np.asarray(parents).ravel(), minlength=pop)
    r = pop - 1 - np.asarray(fitness)  # rank 0 = best
    probs = ((pop - r) ** t - (pop - r - 1) ** t) / pop**t
    assert stats.chisquare(counts, probs * counts.sum()).pvalue > ALPHA


def test_roulette_shifts_negative_fitness_and_skips_invalid():
    fitness = jnp.array([-3.0, -1.0, 0.0, 2.0, -jnp.inf], jnp.float32)
    valid = jnp.isfinite(fitness)
    keys = jax.random.split(jax.random.key(2), 2000)
    parents = jax.vmap(lambda k: ops.roulette_selection(k, fitness, valid))(keys)
    counts = np.bincount(np.asarray(parents).ravel(), minlength=5)
    n = counts.sum()
    assert counts[0] == 0 and counts[4] == 0  # the minimum and the invalid one
    for i, p in zip((1, 2, 3), (0.2, 0.3, 0.5), strict=True):
        assert _within(counts[i] / n, p, n)
    all_bad = jnp.full((5,), -jnp.inf)
    uniform = ops.roulette_selection(jax.random.key(3), all_bad, jnp.zeros(5, bool))
    assert uniform.shape == (5,) and int(uniform.max()) < 5


@pytest.mark.parametrize("mode", ["elitism", "elitism_remain"])
def test_paper003_elitism_copies_best_over_worst(mode):
    pop, dim = 10, 4
    ga = S.make("ga", pop_size=pop, genome_size=dim, selection=mode, crossover="none")
    params = ga.default_params().replace(mutation_rate=jnp.float32(1.0))
    state = ga.init(jax.random.key(0), params, init_population=_id_genomes(pop, dim))
    genomes, state = ga.ask(jax.random.key(1), state)
    fitness = jnp.arange(pop, dtype=jnp.float32)  # individual 9 is the best
    new, _ = ga.tell(state, genomes, fitness)
    parents, is_copy = ops.copy_best_over_worst(fitness, 2)
    assert np.asarray(parents).tolist() == [9, 8, 7, 6, 5, 4, 3, 2, 9, 8]
    np.testing.assert_array_equal(new.is_elite_copy, is_copy)
    moved = np.any(np.asarray(new.population) != np.asarray(genomes)[parents], axis=1)
    if mode == "elitism":  # everyone mutated, copies included
        assert moved.all()
    else:  # ELITISM-AND-REMAIN: the copies stay as they were
        assert not moved[-2:].any() and moved[:-2].all()


def test_custom_mutation_hook_receives_elite_flag_and_generation():
    def tag(key, genomes, is_elite_copy, generation, params):
        return genomes + jnp.where(is_elite_copy[:, None], 0.0, 100.0 + generation)

    ga = S.make(
        "ga", pop_size=6, genome_size=3, selection="elitism_remain", mutation=tag
    )
    state = ga.init(jax.random.key(0), init_population=jnp.zeros((6, 3)))
    genomes, state = ga.ask(jax.random.key(1), state)
    state, _ = ga.tell(state, genomes, jnp.arange(6.0))
    genomes, state = ga.ask(jax.random.key(2), state)
    state, _ = ga.tell(state, genomes, -jnp.arange(6.0))  # individual 0 (100) is best
    flags = np.asarray(state.is_elite_copy)
    assert flags.tolist() == [False] * 5 + [True]
    # Non-copies got +100 then +101 (generations 0 and 1); the copy of the best of
    # generation 1 (a non-copy of generation 0, so 100) was left alone.
    np.testing.assert_array_equal(np.asarray(state.population)[~flags], 201.0)
    np.testing.assert_array_equal(np.asarray(state.population)[flags], 100.0)


# ------------------------------------------------------------------- crossover
def test_single_point_cut_is_uniform_over_1_to_D_minus_1():
    pop, dim = 20000, 10
    mask = np.asarray(
        ops.crossover_mask(jax.random.key(0), "single_point", pop, dim, 0.5)
    )
    cuts = dim - mask.sum(axis=1)  # first gene taken from the mate
    assert cuts.min() >= 1 and cuts.max() <= dim - 1
    # A single cut: the mask is False then True.
    assert (np.diff(mask.astype(int), axis=1) >= 0).all()
    counts = np.bincount(cuts, minlength=dim)[1:]
    assert stats.chisquare(counts).pvalue > ALPHA


def test_two_point_cuts_are_uniform_over_distinct_pairs():
    pop, dim = 30000, 6
    mask = np.asarray(ops.crossover_mask(jax.random.key(1), "two_point", pop, dim, 0.5))
    starts = mask.argmax(axis=1)
    lengths = mask.sum(axis=1)
    assert (
        (lengths >= 1).all()
        and (starts >= 1).all()
        and (starts + lengths <= dim - 1).all()
    )
    pairs = [(int(s), int(s + n)) for s, n in zip(starts, lengths, strict=True)]
    expected = [(a, b) for a in range(1, dim) for b in range(a + 1, dim)]
    counts = np.array([pairs.count(p) for p in expected])
    assert counts.sum() == pop and stats.chisquare(counts).pvalue > ALPHA


def test_uniform_crossover_swap_rate():
    pop, dim, p = 500, 40, 0.3
    mask = np.asarray(ops.crossover_mask(jax.random.key(2), "uniform", pop, dim, p))
    assert _within(mask.mean(), p, mask.size)


def test_crossover_rate_in_ga():
    pop, dim, rate = 2000, 30, 0.3
    ga = S.make(
        "ga", genome_kind="bits", pop_size=pop, genome_size=dim, mutation="none"
    )
    params = ga.default_params().replace(
        truncation_fraction=jnp.float32(1.0),
        n_elites=jnp.int32(0),
        crossover_rate=jnp.float32(rate),
    )
    half = jnp.repeat(jnp.array([0, 1], jnp.uint8), pop // 2)
    population = jnp.broadcast_to(half[:, None], (pop, dim))
    state = ga.init(jax.random.key(0), params, init_population=population)
    genomes, state = ga.ask(jax.random.key(1), state)
    new, _ = ga.tell(state, genomes, jnp.zeros(pop))
    pop_np = np.asarray(new.population)
    mixed = (pop_np.min(axis=1) != pop_np.max(axis=1)).mean()
    # Crossed with probability `rate`, with a mate of the other kind half the time.
    assert _within(mixed, rate / 2, pop)


# -------------------------------------------------------------------- mutation
def test_bitflip_rate():
    bits = jnp.zeros((200, 1000), jnp.uint8)
    out = np.asarray(ops.bitflip_mutation(jax.random.key(0), bits, 0.02))
    assert out.dtype == np.uint8 and set(np.unique(out)) <= {0, 1}
    assert _within(out.mean(), 0.02, out.size)
    again = np.asarray(ops.bitflip_mutation(jax.random.key(0), jnp.asarray(out), 1.0))
    np.testing.assert_array_equal(again, 1 - out)


def test_gaussian_mutation_rate_and_noise_distribution():
    rate, sigma = 0.3, 0.5
    x = jnp.zeros((400, 500), jnp.float32)
    inf = jnp.full((500,), jnp.inf)
    out = np.asarray(
        ops.gaussian_mutation(jax.random.key(0), x, rate, sigma, -inf, inf)
    )
    changed = out != 0
    assert _within(changed.mean(), rate, out.size)
    deltas = out[changed]
    n = deltas.size
    assert abs(deltas.mean()) < Z * sigma / math.sqrt(n)
    assert abs(deltas.std() - sigma) < Z * sigma / math.sqrt(2 * n)
    assert stats.kstest(deltas / sigma, "norm").pvalue > ALPHA
    # Clipped into each gene's range.
    low, high = jnp.full((500,), -0.1), jnp.full((500,), 0.2)
    clipped = np.asarray(
        ops.gaussian_mutation(jax.random.key(1), x, 1.0, 1.0, low, high)
    )
    assert clipped.min() >= -0.1 and clipped.max() <= 0.2
    assert (clipped == -0.1).any() and (clipped == 0.2).any()


def test_gaussian_mutation_rate_is_measured_at_small_rates():
    x = jnp.zeros((1000, 1000), jnp.float32)
    inf = jnp.full((1000,), jnp.inf)
    out = np.asarray(ops.gaussian_mutation(jax.random.key(2), x, 0.002, 1.0, -inf, inf))
    assert _within((out != 0).mean(), 0.002, out.size)
    assert np.isfinite(out).all()


# -------------------------------------------------------------------- learning
def onemax(bits):
    return jnp.sum(bits.astype(jnp.float32), axis=-1)


def trap4(bits):
    """10 concatenated 4-bit deceptive traps (Deb & Goldberg 1993): a block of u ones
    scores 4 if u == 4 else 3 - u; optimum 40, deceptive attractor (all zeros) 30."""
    u = jnp.sum(bits.reshape(bits.shape[0], -1, 4).astype(jnp.float32), axis=-1)
    return jnp.sum(jnp.where(u == 4, 4.0, 3.0 - u), axis=-1)


def _keys(seeds):
    return jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))


def onemax_best_curves(seeds):
    """The paper-002 GA (population 100) on 100-bit OneMax, 200 generations: per seed
    the best-so-far curve."""
    ga = S.make("ga-paper002", genome_size=100)
    run = jax.jit(
        jax.vmap(
            lambda k: run_scan(ga, ga.default_params(), onemax, 200, k)[1][
                "best_so_far"
            ]
        )
    )
    return np.asarray(run(_keys(seeds)))


def onemax_final_best(seeds):
    """Per seed the best-so-far after 200 generations (see ``onemax_best_curves``)."""
    return onemax_best_curves(seeds)[:, -1]


@pytest.mark.learning
def test_paper002_ga_solves_100_bit_onemax():
    """Every seed reaches 100 from a random start of about 50 + 3 * 5 (probe ga-onemax,
    seeds 1000-1019: all 20 reach 100, on AVX2 and SSE4.2)."""
    best = onemax_best_curves((0, 1, 2))
    assert (best[:, -1] == 100).all(), best[:, -1]
    assert (best[:, 0] < 80).all()


def trap_final_best(seeds):
    """Bit GA, population 200, 100 generations, tournament 4, two-point crossover 0.9,
    bit-flip 1/40, 2 elites on 10 concatenated 4-bit traps: per seed the final best."""
    ga = S.make(
        "ga",
        genome_kind="bits",
        pop_size=200,
        genome_size=40,
        selection="tournament",
        tournament_size=4,
        crossover="two_point",
    )
    params = ga.default_params().replace(
        crossover_rate=jnp.float32(0.9),
        mutation_rate=jnp.float32(1 / 40),
        n_elites=jnp.int32(2),
    )
    run = jax.jit(
        jax.vmap(lambda k: run_scan(ga, params, trap4, 100, k)[1]["best_so_far"][-1])
    )
    return np.asarray(run(_keys(seeds)))


@pytest.mark.learning
def test_bit_ga_beats_the_deceptive_trap():
    """Best >= 35 of 40 (at least 5 traps solved past the all-zeros attractor at 30) on
    every seed (probe ga-trap, seeds 1000-1019: min 37, median 38, max 40)."""
    best = trap_final_best((0, 1, 2))
    assert (best >= 35).all(), best


@pytest.mark.parametrize("selection", ops.SELECTIONS)
def test_every_selection_option_runs_a_whole_run(selection):
    """Every selection scheme through 10 generations of ask/tell (one jitted scan) on
    OneMax (rank selection used to raise a TypeError)."""
    ga = S.make(
        "ga", pop_size=16, genome_size=32, genome_kind="bits", selection=selection
    )
    params = ga.default_params()

    def onemax(genomes):
        return jnp.sum(genomes.astype(jnp.float32), axis=1)

    run = jax.jit(lambda k: run_scan(ga, params, onemax, 10, k))
    state, metrics = run(jax.random.key(0))
    best = np.asarray(metrics["best"])
    assert best.shape == (10,) and np.all(np.isfinite(best))
    if selection != "elitism":  # a kept elite (or unvaried copies): no drop
        assert np.all(np.diff(best) >= 0), best
    assert float(state.best_fitness) == pytest.approx(best.max())
    population = np.asarray(state.population)
    assert population.shape == (16, 32) and set(np.unique(population)) <= {0, 1}
