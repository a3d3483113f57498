"""Shared helpers for the strategy tests: benchmark functions and cached strategies."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

import jaxevo.strategies as S

# Small shapes for the contract tests (one compile per strategy and shape).
POP, DIM = 8, 6


@functools.cache
def small(name: str) -> S.Strategy:
    """The registered strategy ``name`` at its small example size (cached): the
    registry entry's ``example`` if any, else pop_size=POP, genome_size=DIM."""
    example = S.REGISTRY[name].example or {"pop_size": POP, "genome_size": DIM}
    return S.make(name, **example)


def sphere(x: jax.Array) -> jax.Array:
    """Negated sphere (maximised; optimum 0 at the origin)."""
    return -jnp.sum(jnp.square(x.astype(jnp.float32)), axis=-1)


def rosenbrock(x: jax.Array) -> jax.Array:
    """Negated Rosenbrock (optimum 0 at ones)."""
    return -jnp.sum(
        100.0 * jnp.square(x[..., 1:] - x[..., :-1] ** 2)
        + jnp.square(1.0 - x[..., :-1]),
        axis=-1,
    )


def rastrigin(x: jax.Array) -> jax.Array:
    """Negated Rastrigin (optimum 0 at the origin)."""
    n = x.shape[-1]
    return -(10.0 * n + jnp.sum(x**2 - 10.0 * jnp.cos(2.0 * jnp.pi * x), axis=-1))


def run_scan(strategy, params, fitness_fn, gens, key, init_genome=None):
    """Whole run in lax.scan; returns (final state, stacked metrics)."""
    k_init, k_run = jax.random.split(key)
    state = strategy.init(k_init, params, init_genome=init_genome)

    def body(state, k):
        genomes, state = strategy.ask(k, state)
        return strategy.tell(state, genomes, fitness_fn(genomes))

    return jax.lax.scan(body, state, jax.random.split(k_run, gens))


def descriptors_of(strategy: S.Strategy, genomes: jax.Array) -> jax.Array:
    """A deterministic behaviour descriptor for QD strategies: tanh of the first genes."""
    n = strategy.n_descriptors
    return jnp.tanh(genomes[:, :n].astype(jnp.float32))


def tell(strategy: S.Strategy, state, genomes, fitness):
    """``strategy.tell``, with descriptors (``descriptors_of``) where it reads them
    (objectives default to the fitness)."""
    if strategy.accepts_descriptors:
        return strategy.tell(
            state, genomes, fitness, descriptors=descriptors_of(strategy, genomes)
        )
    return strategy.tell(state, genomes, fitness)


def leaves_np(tree) -> list[np.ndarray]:
    """Leaves as NumPy arrays (PRNG keys as their raw data)."""
    out = []
    for x in jax.tree_util.tree_leaves(tree):
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x = jax.random.key_data(x)
        out.append(np.asarray(x))
    return out
