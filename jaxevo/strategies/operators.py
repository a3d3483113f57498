"""Genetic operators on flat populations: selection, crossover and mutation.

Selection returns parent indices (pop_size,) from cleaned fitness (maximised, -inf where
invalid, so invalid individuals rank worst):

- truncation, "the best k make n copies each" (paper 002, Nolfi & Floreano's evorobot:
  the best 20 of 100 make 5 copies): slot ``i`` gets the ``(i mod k)``-th best;
- linear rank selection (Baker 1985), ``p(rank r) = (2 - s)/P + 2 r'(s - 1)/(P(P - 1))``
  with ``r' = P - 1 - r`` (r = 0 is the best) and selection pressure ``s`` in [1, 2];
- tournament selection (size t, with replacement), the best of t wins;
- fitness-proportional (roulette) selection on ``f - min(0, min_valid f)`` so negative
  fitness is shifted to zero; invalid individuals get probability 0, uniform if all zero;
- paper 003's ELITISM (EvoRoF, Schlachter; ch. 3.1.5 of the SNN-CPG organisms thesis):
  the best ``m`` are copied over the worst ``m``.

Crossover (one mate per child): single-point (cut uniform in 1..D-1), two-point (two
distinct cuts, the mate's genes between them) and uniform (each gene from the mate with
probability ``swap_prob``). Mutation: per-bit flip for bit strings; per-gene Gaussian for
real genomes, clipped to each gene's range.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxevo.strategies.base import descending_order, ranks_from_order

SELECTIONS = (
    "truncation",
    "rank",
    "tournament",
    "roulette",
    "elitism",
    "elitism_remain",
)
CROSSOVERS = ("none", "single_point", "two_point", "uniform")
MUTATIONS = ("bitflip", "gaussian", "none")


# ------------------------------------------------------------------- selection
def _order(fitness: jax.Array, order: jax.Array | None) -> jax.Array:
    return descending_order(fitness) if order is None else order


def truncation_selection(
    fitness: jax.Array, n_parents: jax.Array, *, order: jax.Array | None = None
) -> jax.Array:
    """Slot i gets the (i mod k)-th best: each of the best k makes ~P/k copies.

    ``order`` (best first) may be passed when already computed; likewise below.
    """
    pop = fitness.shape[0]
    k = jnp.clip(jnp.asarray(n_parents, jnp.int32), 1, pop)
    order = _order(fitness, order)
    return order[jnp.arange(pop, dtype=jnp.int32) % k]


def sample_proportional(key: jax.Array, weights: jax.Array, n: int) -> jax.Array:
    """``n`` indices drawn independently with probability proportional to ``weights``
    (non-negative; uniform if they sum to 0). Inverse CDF: O(P log P)."""
    total = jnp.sum(weights)
    weights = jnp.where(total > 0, weights, jnp.ones_like(weights))
    cdf = jnp.cumsum(weights)
    r = jax.random.uniform(key, (n,)) * cdf[-1]
    idx = jnp.searchsorted(cdf, r, side="right")
    return jnp.minimum(idx, weights.shape[0] - 1).astype(jnp.int32)


def rank_selection(
    key: jax.Array,
    fitness: jax.Array,
    pressure: jax.Array,
    *,
    order: jax.Array | None = None,
) -> jax.Array:
    """Linear ranking (Baker 1985) with selection pressure s in [1, 2]."""
    pop = fitness.shape[0]
    ranks = ranks_from_order(_order(fitness, order)).astype(jnp.float32)
    s = jnp.asarray(pressure, jnp.float32)
    probs = (2.0 - s) / pop + 2.0 * (pop - 1 - ranks) * (s - 1.0) / (pop * (pop - 1))
    return sample_proportional(key, jnp.maximum(probs, 0.0), pop)


def tournament_selection(
    key: jax.Array, fitness: jax.Array, size: int, *, order: jax.Array | None = None
) -> jax.Array:
    """Each slot: ``size`` contestants drawn with replacement, the best wins."""
    pop = fitness.shape[0]
    ranks = ranks_from_order(_order(fitness, order))
    contestants = jax.random.randint(key, (pop, size), 0, pop, dtype=jnp.int32)
    winner = jnp.argmin(ranks[contestants], axis=1)
    return jnp.take_along_axis(contestants, winner[:, None], axis=1)[:, 0]


def roulette_selection(
    key: jax.Array, fitness: jax.Array, valid: jax.Array
) -> jax.Array:
    """Fitness-proportional selection; negative fitness shifted so the minimum is 0."""
    safe = jnp.where(valid, fitness, 0.0)
    min_valid = jnp.min(jnp.where(valid, fitness, jnp.inf))
    shift = jnp.minimum(jnp.where(jnp.any(valid), min_valid, 0.0), 0.0)
    weights = jnp.where(valid, safe - shift, 0.0)
    return sample_proportional(key, weights, fitness.shape[0])


def copy_best_over_worst(
    fitness: jax.Array, n_copies: jax.Array, *, order: jax.Array | None = None
) -> tuple[jax.Array, jax.Array]:
    """Paper 003's ELITISM: the best m overwrite the worst m (m <= P/2).

    Returns:
        (parent indices, is_copy) where is_copy marks the slots that received a copy.
    """
    pop = fitness.shape[0]
    m = jnp.clip(jnp.asarray(n_copies, jnp.int32), 0, pop // 2)
    order = _order(fitness, order)
    slots = jnp.arange(pop, dtype=jnp.int32)
    is_copy = slots >= pop - m
    source = jnp.where(is_copy, slots - (pop - m), slots)
    return order[source], is_copy


# ------------------------------------------------------------------- crossover
def crossover_mask(
    key: jax.Array, kind: str, pop_size: int, genome_size: int, swap_prob: jax.Array
) -> jax.Array:
    """Boolean (pop_size, genome_size): True where a child takes its mate's gene."""
    genes = jnp.arange(genome_size, dtype=jnp.int32)[None, :]
    if kind == "single_point":
        cut = jax.random.randint(key, (pop_size, 1), 1, genome_size, dtype=jnp.int32)
        return genes >= cut
    if kind == "two_point":
        k1, k2 = jax.random.split(key)
        a = jax.random.randint(k1, (pop_size, 1), 1, genome_size, dtype=jnp.int32)
        b = jax.random.randint(k2, (pop_size, 1), 1, genome_size - 1, dtype=jnp.int32)
        b = jnp.where(b >= a, b + 1, b)  # uniform over distinct ordered pairs
        lo, hi = jnp.minimum(a, b), jnp.maximum(a, b)
        return (genes >= lo) & (genes < hi)
    if kind == "uniform":
        return bernoulli_mask(key, swap_prob, (pop_size, genome_size))
    raise ValueError(f"unknown crossover {kind!r}; valid: {', '.join(CROSSOVERS)}")


# -------------------------------------------------------------------- mutation
def _threshold(rate: jax.Array) -> jax.Array:
    """uint32 t with P(bits < t) = rate for uniform 32-bit ``bits`` (to 2^-32)."""
    scaled = jnp.clip(jnp.asarray(rate, jnp.float32), 0.0, 1.0) * jnp.float32(2.0**32)
    # float32 2^32 does not fit uint32: the top value saturates at 2^32 - 256.
    return jnp.minimum(scaled, jnp.float32(4294967040.0)).astype(jnp.uint32)


def bernoulli_mask(
    key: jax.Array, rate: jax.Array, shape: tuple[int, ...]
) -> jax.Array:
    """Boolean array, True with probability ``rate`` (one integer compare per entry)."""
    return jax.random.bits(key, shape, jnp.uint32) < _threshold(rate)


def bitflip_mutation(key: jax.Array, bits: jax.Array, rate: jax.Array) -> jax.Array:
    """Flip each bit independently with probability ``rate`` (bits are uint8 0/1)."""
    flip = bernoulli_mask(key, rate, bits.shape)
    return jnp.where(flip, 1 - bits, bits).astype(bits.dtype)


def gaussian_mutation(
    key: jax.Array,
    genomes: jax.Array,
    rate: jax.Array,
    sigma: jax.Array,
    low: jax.Array | None = None,
    high: jax.Array | None = None,
) -> jax.Array:
    """Add N(0, sigma^2) to each gene with probability ``rate``, then clip to [low, high]
    (no clipping where a bound is None).

    One 32-bit random word b per gene decides both: the gene mutates if ``b < t``
    (``t = rate * 2^32``), and then ``b / t`` is uniform on [0, 1), independent of that
    event, so ``Phi^{-1}(b / t)`` is a standard normal: half the random numbers of
    separate mask and noise draws.
    """
    bits = jax.random.bits(key, genomes.shape, jnp.uint32)
    threshold = _threshold(rate)
    # b >> 1 fits int32 (fast signed conversion); +0.5 keeps the quantile off 0.
    half = (bits >> 1).astype(jnp.int32).astype(jnp.float32) + 0.5
    scale = 2.0 / jnp.maximum(threshold.astype(jnp.float32), 1.0)
    t = 2.0 * (half * scale) - 1.0
    lo = jnp.nextafter(jnp.float32(-1.0), jnp.float32(0.0))
    hi = jnp.nextafter(jnp.float32(1.0), jnp.float32(0.0))
    z = jnp.sqrt(jnp.float32(2.0)) * jax.lax.erf_inv(jnp.clip(t, lo, hi))
    mutated = jnp.where(bits < threshold, genomes + sigma * z, genomes)
    if low is None and high is None:
        return mutated
    return jnp.clip(mutated, low, high)
