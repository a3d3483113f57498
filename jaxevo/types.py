"""Shared type aliases and the one fitness convention of jaxevo.

jaxevo **maximises** fitness. A fitness that is not finite (NaN, +Inf or -Inf) marks an
invalid individual (diverging dynamics, a broken genome): it ranks below every finite
fitness, never enters means, covariances or best-so-far, and is counted as ``n_invalid``.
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
