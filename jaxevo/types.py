"""Shared type aliases and the one fitness convention of jaxevo.

jaxevo **maximises** fitness. A fitness that is not finite (NaN, +Inf or -Inf) marks an
invalid individual (diverging dynamics, a broken genome): it ranks below every finite
fitness, never enters means, covariances or best-so-far, and is counted as ``n_invalid``.
So is an individual whose (real) genome holds a non-finite gene, whatever its fitness.
Population statistics of valid fitness stay finite even where the plain formulas
overflow float32 (``valid_mean_std``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

PRNGKey = jax.Array
Genome = jax.Array  # one individual's flat genome, shape (genome_size,)
Population = jax.Array  # a population of genomes, shape (pop_size, genome_size)
Fitness = jax.Array  # fitness per individual, shape (pop_size,), maximised
PyTree = Any

WORST_FITNESS = -jnp.inf


def is_valid_fitness(fitness: Fitness) -> jax.Array:
    """True where a fitness value is usable (finite)."""
    return jnp.isfinite(fitness)


def clean_fitness(fitness: Fitness) -> Fitness:
    """Replace every non-finite fitness by -inf so it ranks as the worst."""
    return jnp.where(is_valid_fitness(fitness), fitness, WORST_FITNESS)


def count_invalid(fitness: Fitness) -> jax.Array:
    """Number of individuals whose fitness is not finite."""
    return jnp.sum(~is_valid_fitness(fitness))


def valid_mean_std(
    fitness: Fitness, valid: jax.Array, axis: int = -1
) -> tuple[jax.Array, jax.Array]:
    """Mean and population std of the valid entries along ``axis`` (0 where none).

    The plain formulas are used wherever they are finite (so results are those of
    ``sum / n`` and ``sqrt(sum of squares / n)``); where a huge but finite fitness makes
    them overflow float32, the same statistics are computed on values scaled by their
    largest magnitude, which cannot overflow.
    """
    count = jnp.sum(valid, axis=axis)
    denom = jnp.maximum(count, 1).astype(jnp.float32)
    safe = jnp.where(valid, fitness, 0.0).astype(jnp.float32)

    def stats(values):
        mean = jnp.sum(values, axis=axis) / denom
        centred = jnp.where(valid, values - jnp.expand_dims(mean, axis), 0.0)
        return mean, jnp.sqrt(jnp.sum(jnp.square(centred), axis=axis) / denom)

    mean, std = stats(safe)
    scale = jnp.max(jnp.abs(safe), axis=axis)
    scale = jnp.where(scale > 0, scale, 1.0)
    mean_u, std_u = stats(safe / jnp.expand_dims(scale, axis))
    mean = jnp.where(jnp.isfinite(mean), mean, mean_u * scale)
    std = jnp.where(jnp.isfinite(std), std, std_u * scale)
    return mean, std
