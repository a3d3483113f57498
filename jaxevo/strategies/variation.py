"""Variation operators shared by the quality-diversity and multi-objective strategies.

- ``random_genomes``: a start population, uniform in finite bounds and standard normal
  (clipped) elsewhere for real genomes (as the GA), fair coin flips for bit strings;
- ``isoline``: the Iso+LineDD operator of Vassiliades & Mouret (2018, "Discovering the
  elite hypervolume by leveraging interspecies correlation", eq. 1):
  ``x' = x + sigma_iso N(0, I) + sigma_line N(0, 1) (y - x)`` for two elites x, y;
- ``sbx`` and ``polynomial``: simulated binary crossover and polynomial mutation (Deb &
  Agrawal 1995; Deb et al. 2002, NSGA-II; the bounded forms of pymoo's ``SBX`` and
  ``PM``), for genes with finite bounds;
- ``GraphOps``: the structural + parametric mutation of the ENS3 / EANT strategies
  (``jaxevo.strategies.structure``) applied to given parents, so a QD or MO strategy
  evolves padded masked graph genomes (topology and weights);
- Gaussian mutation and bit flips come from ``jaxevo.strategies.operators``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.strategies import operators as ops


def random_genomes(key, n: int, genome_size: int, kind: str, low, high) -> jax.Array:
    """(n, genome_size) start genomes of a real or bits kind (see the docstring)."""
    shape = (n, genome_size)
    if kind == "bits":
        return jax.random.bernoulli(key, 0.5, shape).astype(jnp.uint8)
    k_u, k_n = jax.random.split(key)
    finite = jnp.isfinite(low) & jnp.isfinite(high)
    u = jax.random.uniform(k_u, shape)
    z = jnp.clip(jax.random.normal(k_n, shape), low, high)
    span = jnp.where(finite, high - low, 1.0)
    return jnp.where(finite, jnp.where(finite, low, 0.0) + u * span, z).astype(
        jnp.float32
    )


def uniform_parents(key, filled: jax.Array, n: int) -> jax.Array:
    """(n,) indices drawn uniformly (with replacement) among the True slots of
    ``filled`` (uniformly among all slots if none is)."""
    return ops.sample_proportional(key, filled.astype(jnp.float32), n)


def isoline(key, x, y, iso_sigma, line_sigma, low=None, high=None) -> jax.Array:
    """Iso+LineDD: ``x + iso_sigma N(0, I) + line_sigma N(0, 1) (y - x)``, clipped."""
    k_iso, k_line = jax.random.split(key)
    iso = jax.random.normal(k_iso, x.shape)
    line = jax.random.normal(k_line, (x.shape[0], 1))
    child = x + iso_sigma * iso + line_sigma * line * (y - x)
    if low is None:
        return child
    return jnp.clip(child, low, high)


def sbx(key, a, b, eta, prob, swap, low, high) -> tuple[jax.Array, jax.Array]:
    """Bounded simulated binary crossover of parent rows ``a``, ``b`` (n, D).

    Each pair crosses with probability ``prob``, each gene of a crossed pair with
    probability 0.5 (where the parents differ by more than 1e-14); the two children
    swap genes with probability ``swap`` (0.5 in pymoo's SBX). Deb & Agrawal (1995) with
    the bounded spread factor of Deb's NSGA-II code.
    """
    k_pair, k_gene, k_u, k_swap = jax.random.split(key, 4)
    n, d = a.shape
    do = jax.random.uniform(k_pair, (n, 1)) < prob
    do = do & (jax.random.uniform(k_gene, (n, d)) < 0.5)
    do = do & (jnp.abs(a - b) > 1e-14)
    y1, y2 = jnp.minimum(a, b), jnp.maximum(a, b)
    delta = jnp.maximum(y2 - y1, 1e-14)
    u = jax.random.uniform(k_u, (n, d))

    def child(beta):
        alpha = 2.0 - jnp.power(beta, -(eta + 1.0))
        inv = 1.0 / (eta + 1.0)
        betaq = jnp.where(
            u <= 1.0 / alpha,
            jnp.power(u * alpha, inv),
            jnp.power(1.0 / jnp.maximum(2.0 - u * alpha, 1e-30), inv),
        )
        return betaq

    beta1 = 1.0 + 2.0 * (y1 - low) / delta
    beta2 = 1.0 + 2.0 * (high - y2) / delta
    c1 = 0.5 * ((y1 + y2) - child(beta1) * delta)
    c2 = 0.5 * ((y1 + y2) + child(beta2) * delta)
    c1, c2 = jnp.clip(c1, low, high), jnp.clip(c2, low, high)
    flip = jax.random.uniform(k_swap, (n, d)) < swap
    c1, c2 = jnp.where(flip, c2, c1), jnp.where(flip, c1, c2)
    return jnp.where(do, c1, a), jnp.where(do, c2, b)


def polynomial(key, x, eta, rate, low, high) -> jax.Array:
    """Bounded polynomial mutation (Deb's NSGA-II code / pymoo ``PM``), per gene with
    probability ``rate``."""
    k_do, k_u = jax.random.split(key)
    do = jax.random.uniform(k_do, x.shape) < rate
    u = jax.random.uniform(k_u, x.shape)
    span = jnp.maximum(high - low, 1e-14)
    d1, d2 = (x - low) / span, (high - x) / span
    p = 1.0 / (eta + 1.0)
    left = 2.0 * u + (1.0 - 2.0 * u) * jnp.power(1.0 - d1, eta + 1.0)
    right = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * jnp.power(1.0 - d2, eta + 1.0)
    dq = jnp.where(
        u < 0.5,
        jnp.power(jnp.maximum(left, 0.0), p) - 1.0,
        1.0 - jnp.power(jnp.maximum(right, 0.0), p),
    )
    return jnp.where(do, jnp.clip(x + dq * span, low, high), x)


class GraphOps:
    """Structure mutation of flat graph genomes, configured by ENS3 / EANT options.

    ``options``: static options of ``jaxevo.strategies.structure.StructureStrategy``
    (``max_nodes``, ``n_inputs``, ``n_outputs``, ``has_bias``, ``variation``, weight
    ranges, ``node_genes``, ...); ``genome_size`` must be ``graph_vector_size`` of that
    layout. Every call is structural (ENS3's per-element insertions and deletions, or
    EANT's ``n_events`` events) followed by the parametric mutation for ENS3; EANT
    alternates as its strategy does when ``eant_schedule`` is used by the caller.
    """

    def __init__(self, pop_size: int, genome_size: int, options: Mapping[str, Any]):
        from jaxevo.strategies.structure import StructureStrategy

        options = dict(options)
        for name in ("pop_size", "genome_size", "low", "high", "genome_kind"):
            if name in options:
                raise ValueError(f"emitter_options must not set {name!r} for graphs")
        self.strategy = StructureStrategy(
            pop_size=pop_size, genome_size=genome_size, log_sizes=False, **options
        )

    def default_params(self):
        """The structure strategy's params (mutation rates, ``n_initial``, ...)."""
        return self.strategy.default_params()

    def random(self, key, params, n: int) -> jax.Array:
        """(n, genome_size) start genomes as the structure strategy starts them."""
        state = self.strategy._init(key, params, None, None)
        pop = state.population
        reps = -(-n // pop.shape[0])
        return jnp.tile(pop, (reps, 1))[:n]

    def mutate(self, key, parents: jax.Array, params, structural=True) -> jax.Array:
        """(n, D) mutated copies of graph-vector parents (one variation each)."""
        s = self.strategy
        n = parents.shape[0]
        graphs = jax.vmap(s.decode)(parents.astype(jnp.float32))
        keys = jax.random.split(key, (n, 2))
        constraints = s._base_constraints(params)
        no = jnp.zeros((n,), bool)
        children = jax.vmap(s._vary, in_axes=(0, 0, 0, 0, None, None, None))(
            keys, graphs, no, no, jnp.asarray(structural), constraints, params
        )
        return jax.vmap(s.encode)(children)


__all__ = [
    "GraphOps",
    "isoline",
    "polynomial",
    "random_genomes",
    "sbx",
    "uniform_parents",
]
