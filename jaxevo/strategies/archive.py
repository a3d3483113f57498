"""Fixed-size archives for quality-diversity search, as pure functions of arrays.

An ``Archive`` is a pytree of fixed-size arrays (jittable, vmappable over replications
and sweep points, saved whole in checkpoints): ``n_cells`` slots, each with a genome, a
fitness, the descriptor of its occupant and a ``filled`` flag, plus the ``centroids``
(n_cells, n_descriptors) of the cells. An empty cell holds fitness 0 and a zero genome
(never -inf or NaN, so every float of a state stays finite); ``filled`` says which
cells count.

Cells:

- grid (MAP-Elites, Mouret & Clune 2015): descriptor bounds ``[low, high]`` and a
  static number of cells per dimension; dimension ``i`` of descriptor ``d`` falls in
  bin ``clip(floor((d_i - low_i) / (high_i - low_i) * n_i), 0, n_i - 1)`` (a descriptor
  outside the bounds goes to the border cell) and the flat cell index is row-major
  (the last dimension varies fastest), so ``fitness.reshape(cells)`` is the grid;
- CVT (Vassiliades, Chatzilygeroudis & Mouret 2018): ``n_cells`` centroids from
  Lloyd's k-means on uniform samples of the descriptor box (``cvt_centroids``); a
  descriptor belongs to its nearest centroid (squared Euclidean distance, the lowest
  index on a tie).

Insertion (``insert``) of a batch: per cell the best candidate of the batch (highest
fitness; on a fitness tie the lowest batch index) replaces the occupant if the cell is
empty or the candidate is strictly better (on a tie the occupant stays). Invalid
candidates (``valid`` False: non-finite fitness, genome or descriptor) are never
inserted. ``improvement_fitness`` turns a batch into the CMA-ME ranking (Fontaine et
al. 2020): candidates that would open a new cell first (by fitness), then those that
would improve an occupied cell (by the improvement), then the others (by fitness minus
the occupant's), invalid ones last; the returned scalar is the candidate's position in
that order (higher is better), ready to be told to any ranking strategy.

Novelty (Lehman & Stanley 2011): ``knn_novelty`` is the mean Euclidean distance of a
descriptor to its ``k`` nearest neighbours among the other valid members of the
population and the filled slots of a bounded novelty archive (fewer than ``k``
neighbours: the mean over those there are; none: 0). ``ring_add`` adds descriptors to
that archive (a ring buffer of fixed capacity: when full the oldest entry is
overwritten).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.types import WORST_FITNESS

QD_METRICS = ("qd_score", "coverage", "max_fitness", "archive_size")


@struct.dataclass
class Archive:
    """A MAP-Elites archive: one elite per cell (see the module docstring)."""

    genomes: jax.Array  # (C, D) genome of each cell's elite (zeros where empty)
    fitness: jax.Array  # (C,) float32 elite fitness (0 where empty)
    descriptors: jax.Array  # (C, n_descriptors) float32 elite descriptor
    filled: jax.Array  # (C,) bool
    centroids: jax.Array  # (C, n_descriptors) float32 cell centres


def empty_archive(centroids: jax.Array, genome_size: int, dtype) -> Archive:
    """An archive with every cell empty, cells centred on ``centroids`` (C, n)."""
    n_cells, n_desc = centroids.shape
    return Archive(
        genomes=jnp.zeros((n_cells, genome_size), dtype),
        fitness=jnp.zeros((n_cells,), jnp.float32),
        descriptors=jnp.zeros((n_cells, n_desc), jnp.float32),
        filled=jnp.zeros((n_cells,), bool),
        centroids=jnp.asarray(centroids, jnp.float32),
    )


# ----------------------------------------------------------------------- cells
def grid_centroids(
    low: Sequence[float], high: Sequence[float], cells: Sequence[int]
) -> np.ndarray:
    """(prod(cells), n) centres of the grid cells, row-major (float32)."""
    axes = [
        lo + (np.arange(n) + 0.5) * (hi - lo) / n
        for lo, hi, n in zip(low, high, cells, strict=True)
    ]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1).astype(np.float32)


def grid_index(
    descriptors: jax.Array,
    low: Sequence[float],
    high: Sequence[float],
    cells: Sequence[int],
) -> jax.Array:
    """(P,) int32 row-major grid cell of each descriptor (P, n)."""
    lo = jnp.asarray(low, jnp.float32)
    hi = jnp.asarray(high, jnp.float32)
    n = jnp.asarray(cells, jnp.int32)
    unit = (descriptors.astype(jnp.float32) - lo) / (hi - lo)
    bins = jnp.floor(unit * n.astype(jnp.float32))
    bins = jnp.clip(jnp.nan_to_num(bins), 0, n - 1).astype(jnp.int32)
    strides = np.cumprod((1, *tuple(cells)[::-1]))[:-1][::-1].astype(np.int32)
    return jnp.sum(bins * jnp.asarray(strides), axis=-1).astype(jnp.int32)


def nearest_index(descriptors: jax.Array, centroids: jax.Array) -> jax.Array:
    """(P,) int32 nearest centroid of each descriptor (lowest index on a tie)."""
    d = descriptors.astype(jnp.float32)
    dist = (
        jnp.sum(d**2, axis=1)[:, None]
        - 2.0 * matmul(d, centroids.T)
        + jnp.sum(centroids**2, axis=1)[None, :]
    )
    return jnp.argmin(dist, axis=1).astype(jnp.int32)


def cvt_centroids(
    key: jax.Array,
    n_centroids: int,
    low: Sequence[float],
    high: Sequence[float],
    n_samples: int,
    n_iterations: int,
) -> jax.Array:
    """Lloyd's k-means on ``n_samples`` uniform samples of the box [low, high].

    Starts from the first ``n_centroids`` samples and runs ``n_iterations`` Lloyd steps
    (a centroid left without samples stays where it is). Returns (n_centroids, n).
    """
    lo = jnp.asarray(low, jnp.float32)
    hi = jnp.asarray(high, jnp.float32)
    samples = lo + (hi - lo) * jax.random.uniform(key, (n_samples, lo.shape[0]))

    def step(_, centroids):
        assign = nearest_index(samples, centroids)
        one_hot = jax.nn.one_hot(assign, n_centroids, dtype=jnp.float32)  # (N, C)
        counts = jnp.sum(one_hot, axis=0)
        sums = matmul(one_hot.T, samples)
        moved = sums / jnp.maximum(counts, 1.0)[:, None]
        return jnp.where(counts[:, None] > 0, moved, centroids)

    return jax.lax.fori_loop(0, n_iterations, step, samples[:n_centroids])


# ------------------------------------------------------------------- insertion
def _batch_winners(
    cell: jax.Array, fitness: jax.Array, valid: jax.Array, n_cells: int
) -> tuple[jax.Array, jax.Array]:
    """(best fitness per cell (C,), winning batch index per cell (C,), P if none)."""
    pop = fitness.shape[0]
    target = jnp.where(valid, cell, n_cells)  # invalid ones dropped
    best = jnp.full((n_cells,), WORST_FITNESS, jnp.float32)
    best = best.at[target].max(fitness, mode="drop")
    top = valid & (fitness == best[jnp.minimum(cell, n_cells - 1)])
    index = jnp.where(top, jnp.arange(pop, dtype=jnp.int32), pop)
    winner = jnp.full((n_cells,), pop, jnp.int32).at[target].min(index, mode="drop")
    return best, winner


def insert(
    archive: Archive,
    genomes: jax.Array,
    fitness: jax.Array,
    descriptors: jax.Array,
    cell: jax.Array,
    valid: jax.Array,
) -> tuple[Archive, jax.Array]:
    """Insert a batch (see the module docstring for the rule).

    Args:
        archive: the archive.
        genomes: (P, D) candidates.
        fitness: (P,) their fitness (read where ``valid`` only).
        descriptors: (P, n) their descriptors.
        cell: (P,) int32 cell of each candidate.
        valid: (P,) bool, False for candidates never to insert.
    Returns:
        (new archive, (P,) bool: the candidate now holds its cell).
    """
    n_cells = archive.fitness.shape[0]
    pop = fitness.shape[0]
    fitness = jnp.where(valid, fitness.astype(jnp.float32), WORST_FITNESS)
    best, winner = _batch_winners(cell, fitness, valid, n_cells)
    replace = (winner < pop) & (~archive.filled | (best > archive.fitness))
    source = jnp.minimum(winner, pop - 1)
    new = archive.replace(
        genomes=jnp.where(
            replace[:, None], genomes[source].astype(archive.genomes.dtype),
            archive.genomes,
        ),
        fitness=jnp.where(replace, best, archive.fitness),
        descriptors=jnp.where(
            replace[:, None], descriptors[source].astype(jnp.float32),
            archive.descriptors,
        ),
        filled=archive.filled | replace,
    )  # fmt: skip
    held = valid & replace[jnp.minimum(cell, n_cells - 1)]
    held = held & (winner[jnp.minimum(cell, n_cells - 1)] == jnp.arange(pop))
    return new, held


def improvement_fitness(
    archive: Archive, fitness: jax.Array, cell: jax.Array, valid: jax.Array
) -> jax.Array:
    """CMA-ME improvement ranking of a batch against ``archive`` (before insertion).

    Returns (P,) float32: the candidate's position in the order of the module
    docstring counted from the worst (0) to the best (P - 1), invalid candidates
    counted as the worst; invalid candidates themselves get -inf.
    """
    pop = fitness.shape[0]
    occupied = archive.filled[cell]
    delta = fitness - jnp.where(occupied, archive.fitness[cell], 0.0)
    tier = jnp.where(~occupied, 2, jnp.where(delta > 0, 1, 0))
    value = jnp.where(~occupied, fitness, delta)
    tier = jnp.where(valid, tier, -1)
    value = jnp.where(valid, value, 0.0)
    index = jnp.arange(pop, dtype=jnp.int32)
    order = jnp.lexsort((-index, value, tier))  # ascending: worst first
    position = (
        jnp.zeros((pop,), jnp.float32).at[order].set(jnp.arange(pop, dtype=jnp.float32))
    )
    return jnp.where(valid, position, WORST_FITNESS)


def qd_metrics(archive: Archive, min_fitness: float) -> dict[str, jax.Array]:
    """qd_score (sum over filled cells of fitness - min_fitness), coverage (filled
    share), max_fitness (-inf when empty) and archive_size (filled cells)."""
    filled = archive.filled
    size = jnp.sum(filled)
    return {
        "qd_score": jnp.sum(jnp.where(filled, archive.fitness - min_fitness, 0.0)),
        "coverage": size.astype(jnp.float32) / filled.shape[0],
        "max_fitness": jnp.max(jnp.where(filled, archive.fitness, WORST_FITNESS)),
        "archive_size": size.astype(jnp.float32),
    }


# --------------------------------------------------------------------- novelty
def knn_novelty(
    descriptors: jax.Array,
    valid: jax.Array,
    archive: jax.Array,
    archive_filled: jax.Array,
    k: int,
) -> jax.Array:
    """(P,) mean distance to the k nearest other valid descriptors and archive entries.

    Args:
        descriptors: (P, n) population descriptors.
        valid: (P,) which of them count (an invalid one gets novelty 0).
        archive: (A, n) novelty-archive descriptors.
        archive_filled: (A,) which archive slots are filled.
        k: neighbours (static).
    """
    pop = descriptors.shape[0]
    others = jnp.concatenate([descriptors, archive], axis=0).astype(jnp.float32)
    present = jnp.concatenate([valid, archive_filled])
    diff = descriptors[:, None, :].astype(jnp.float32) - others[None, :, :]
    dist = jnp.sqrt(jnp.sum(diff**2, axis=-1))  # (P, P + A)
    self_mask = jnp.arange(others.shape[0])[None, :] == jnp.arange(pop)[:, None]
    usable = present[None, :] & ~self_mask
    k = min(k, others.shape[0] - 1)
    nearest = -jax.lax.top_k(-jnp.where(usable, dist, jnp.inf), k)[0]  # (P, k)
    counted = jnp.isfinite(nearest)
    total = jnp.sum(jnp.where(counted, nearest, 0.0), axis=1)
    count = jnp.sum(counted, axis=1)
    novelty = total / jnp.maximum(count, 1).astype(jnp.float32)
    return jnp.where(valid, novelty, 0.0)


def ring_add(
    archive: jax.Array,
    filled: jax.Array,
    pointer: jax.Array,
    descriptors: jax.Array,
    add: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Write the descriptors with ``add`` True (in batch order) into a ring buffer.

    Returns (archive, filled, pointer): the next write goes to slot ``pointer``; when
    more are added in one call than the buffer holds, the later ones win.
    """
    capacity = archive.shape[0]
    offset = jnp.cumsum(add.astype(jnp.int32)) - 1
    n_add = jnp.sum(add.astype(jnp.int32))
    slot = (pointer + offset) % capacity
    # only the last `capacity` additions can survive; earlier ones are dropped
    keep = add & (offset >= n_add - capacity)
    slot = jnp.where(keep, slot, capacity)
    archive = archive.at[slot].set(descriptors.astype(archive.dtype), mode="drop")
    filled = filled.at[slot].set(True, mode="drop")
    return archive, filled, ((pointer + n_add) % capacity).astype(jnp.int32)


def n_grid_cells(cells: Sequence[int]) -> int:
    """Number of cells of a grid."""
    return int(math.prod(cells))


__all__ = [
    "QD_METRICS",
    "Archive",
    "cvt_centroids",
    "empty_archive",
    "grid_centroids",
    "grid_index",
    "improvement_fitness",
    "insert",
    "knn_novelty",
    "n_grid_cells",
    "nearest_index",
    "qd_metrics",
    "ring_add",
]
