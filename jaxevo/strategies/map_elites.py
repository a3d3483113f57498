"""MAP-Elites on a grid or a CVT, with variation emitters or any jaxevo strategy as one.

MAP-Elites (Mouret & Clune 2015, "Illuminating search spaces by mapping elites") keeps
one elite per cell of a behaviour-descriptor space; CVT-MAP-Elites (Vassiliades,
Chatzilygeroudis & Mouret 2018) uses ``n_centroids`` cells from Lloyd's k-means instead
of a grid. The archive (``jaxevo.strategies.archive``) is a fixed-size pytree in the
state, so runs vmap over replications / sweeps and checkpoints resume bit-exactly; the
CVT centroids are computed once in ``init`` (from the init key, or from ``cvt_seed``
when given, so that every replication shares one tessellation) and carried in the
state.

Contract (extends ``jaxevo.strategies.base``)::

    me = jaxevo.strategies.make("map-elites", pop_size=64, genome_size=8,
                                descriptor_low=(0, 0), descriptor_high=(1, 1),
                                cells=(10, 10))
    state = me.init(key)
    genomes, state = me.ask(key, state)
    state, metrics = me.tell(state, genomes, fitness, descriptors=descriptors)

``descriptors`` (pop_size, n_descriptors) is required (``accepts_descriptors``: the
runner passes the task's ``EvalResult.descriptor``). An individual with a non-finite
fitness, gene or descriptor entry is invalid: never inserted, counted in ``n_invalid``.
Besides the five standard metrics ``tell`` returns ``qd_score`` (sum over filled cells
of ``fitness - min_fitness``; ``min_fitness`` is a static option, a lower bound of the
task's fitness, default 0), ``coverage`` (filled share of the cells), ``max_fitness``
(best elite, -inf while empty), ``archive_size`` (filled cells) and ``n_inserted``
(candidates that took a cell this generation).

Emitters (``emitter``):

- ``"gaussian"``: parents drawn uniformly among the elites, each gene mutated by
  ``N(0, mutation_sigma^2)`` with probability ``mutation_rate`` (real genomes; bit
  strings: each bit flipped with probability ``mutation_rate``);
- ``"isoline"``: Iso+LineDD (Vassiliades & Mouret 2018) between two uniformly drawn
  elites, ``iso_sigma`` and ``line_sigma`` (real genomes only);
- ``"graph"``: the ENS3 / EANT structure mutation (``jaxevo.strategies.structure``) of
  uniformly drawn elites, configured by ``emitter_options`` (``max_nodes``,
  ``n_inputs``, ``n_outputs``, ``variation``, ...): QD with topology evolution;
- any other registered strategy name (``"cmaes"``, ``"openes"``, ``"ga"``, ...,
  options in ``emitter_options``): that strategy asks the whole batch and is told the
  CMA-ME improvement ranking (Fontaine et al. 2020, ``archive.improvement_fitness``)
  instead of the fitness, so ``emitter="cmaes"`` is CMA-ME's improvement emitter
  (without its restarts).

The first batch (asked while the archive is empty, ``state.start``) is ``init``'s
``init_population``, else mutated copies of ``init_genome`` (row 0 exact), else the start
distribution: uniform in finite bounds / standard normal, coin flips for bits, the
structure strategy's start genomes for graphs (a strategy emitter asks its own batches
from the start). Insertion rule and
ties: see ``jaxevo.strategies.archive``. Importing this module registers
``"map-elites"`` and ``"cvt-map-elites"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.strategies import archive as arc
from jaxevo.strategies import operators as ops
from jaxevo.strategies import variation as var
from jaxevo.strategies.base import (
    GENOME_KINDS,
    Strategy,
    StrategyState,
    fitness_metrics,
    record_best,
)
from jaxevo.types import WORST_FITNESS

ARCHIVES = ("grid", "cvt")
VARIATION_EMITTERS = ("gaussian", "isoline", "graph")


def hashable_options(value: Any, name: str) -> tuple:
    """A mapping of static options as a sorted tuple of pairs (hashable)."""
    if isinstance(value, Mapping):
        value = tuple(sorted((str(k), v) for k, v in value.items()))
    if not isinstance(value, tuple):
        raise ValueError(f"{name} must be a mapping of option -> value, got {value!r}")
    return tuple(
        (k, tuple(v) if isinstance(v, list) else v)
        for k, v in (tuple(p) for p in value)
    )


def _floats(value: Any, name: str) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(value, np.float64))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a sequence of numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite numbers, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


class DescriptorTell(Strategy):
    """A strategy whose ``tell`` also reads ``descriptors`` and / or ``objectives``.

    Subclasses implement ``_tell_aux(state, genomes, clean, valid, descriptors,
    objectives) -> (state, extra metrics)``; ``tell`` does the shared screening (a
    non-finite descriptor or objective makes an individual invalid) and bookkeeping.
    """

    skip_update_if_all_invalid = False
    guard_non_finite = False

    @property
    def n_descriptors(self) -> int:
        """Descriptor length the strategy expects (0: any)."""
        return 0

    def _tell_aux(self, state, genomes, clean, valid, descriptors, objectives):
        raise NotImplementedError

    @partial(jax.jit, static_argnums=0)
    def tell(
        self,
        state: Any,
        genomes: jax.Array,
        fitness: jax.Array,
        *,
        descriptors: jax.Array | None = None,
        objectives: jax.Array | None = None,
    ) -> tuple[Any, dict[str, jax.Array]]:
        """``Strategy.tell`` with ``descriptors`` (pop_size, n_descriptors) and / or
        ``objectives`` (pop_size, n_objectives; None: the fitness as one objective)."""
        shape = (self.pop_size, self.genome_size)
        if genomes.shape != shape:
            raise ValueError(f"genomes must have shape {shape}, got {genomes.shape}")
        if fitness.shape != (self.pop_size,):
            raise ValueError(
                f"fitness must have shape ({self.pop_size},), got {fitness.shape}"
            )
        genomes = genomes.astype(self.dtype)
        fitness = jnp.asarray(fitness, jnp.float32)
        valid, _, update_genomes = self.screen(genomes, fitness)
        if self.accepts_descriptors:
            n = self.n_descriptors
            if descriptors is None:
                raise ValueError(
                    f"{self.name}.tell needs descriptors=(pop_size, {n}) behaviour "
                    "descriptors (a task's EvalResult.descriptor)"
                )
            descriptors = jnp.asarray(descriptors, jnp.float32)
            if descriptors.shape != (self.pop_size, n):
                raise ValueError(
                    f"descriptors must have shape ({self.pop_size}, {n}), got "
                    f"{descriptors.shape}"
                )
            finite = jnp.all(jnp.isfinite(descriptors), axis=1)
            valid = valid & finite
            descriptors = jnp.where(finite[:, None], descriptors, 0.0)
        if self.accepts_objectives:
            if objectives is None:
                objectives = fitness[:, None]
            objectives = jnp.asarray(objectives, jnp.float32)
            if objectives.ndim != 2 or objectives.shape[0] != self.pop_size:
                raise ValueError(
                    f"objectives must have shape ({self.pop_size}, n_objectives), got "
                    f"{objectives.shape}"
                )
            finite = jnp.all(jnp.isfinite(objectives), axis=1)
            valid = valid & finite
            objectives = jnp.where(finite[:, None], objectives, 0.0)
        if self.genome_kind == "real":
            update_genomes = self.clip(update_genomes)
        clean = jnp.where(valid, fitness, WORST_FITNESS)
        metrics = fitness_metrics(clean, valid)
        new, extra = self._tell_aux(
            state, update_genomes, clean, valid, descriptors, objectives
        )
        metrics.update(extra)
        return record_best(state, new, genomes, clean, metrics)


@struct.dataclass
class MapElitesParams:
    """Tunable numbers: variation of the elites, or the strategy emitter's params."""

    mutation_rate: jax.Array  # per gene / per bit (gaussian emitter)
    mutation_sigma: jax.Array  # Gaussian standard deviation (gaussian emitter)
    iso_sigma: jax.Array  # Iso+LineDD isotropic sigma
    line_sigma: jax.Array  # Iso+LineDD directional sigma
    emitter: Any  # params of the strategy emitter / the graph mutation, else ()


@struct.dataclass
class MapElitesState(StrategyState):
    archive: arc.Archive
    emitter: Any  # the strategy emitter's state, else ()
    start: jax.Array  # (P, D) the first batch, asked while the archive is empty


@dataclasses.dataclass(frozen=True)
class MapElites(DescriptorTell):
    """MAP-Elites / CVT-MAP-Elites (see the module docstring).

    Static options:
        descriptor_low, descriptor_high: descriptor bounds, one per dimension.
        cells: grid cells per dimension (an int for every dimension), ``archive="grid"``.
        archive: ``"grid"`` or ``"cvt"``.
        n_centroids, cvt_samples, cvt_iterations, cvt_seed: the CVT (k-means on
            ``cvt_samples`` uniform samples, ``cvt_iterations`` Lloyd steps; ``cvt_seed``
            None draws them from the init key).
        emitter, emitter_options: see the module docstring.
        genome_kind: ``"real"`` or ``"bits"``.
        min_fitness: the offset of ``qd_score``.
    """

    descriptor_low: Any = (0.0, 0.0)
    descriptor_high: Any = (1.0, 1.0)
    cells: Any = 10
    archive: str = "grid"
    n_centroids: int = 100
    cvt_samples: int = 5000
    cvt_iterations: int = 20
    cvt_seed: int | None = None
    emitter: str = "gaussian"
    emitter_options: Any = ()
    genome_kind: str = "real"
    min_fitness: float = 0.0

    accepts_descriptors = True

    def __post_init__(self) -> None:
        if self.genome_kind not in GENOME_KINDS:
            raise ValueError(
                f"unknown genome_kind {self.genome_kind!r}; valid: "
                f"{', '.join(GENOME_KINDS)}"
            )
        object.__setattr__(
            self,
            "emitter_options",
            hashable_options(self.emitter_options, "emitter_options"),
        )
        super().__post_init__()

    def _validate(self) -> None:
        low = _floats(self.descriptor_low, "descriptor_low")
        high = _floats(self.descriptor_high, "descriptor_high")
        if len(low) != len(high):
            raise ValueError(
                f"descriptor_low has {len(low)} values and descriptor_high {len(high)}: "
                "give one bound per descriptor dimension"
            )
        if not all(lo < hi for lo, hi in zip(low, high, strict=True)):
            raise ValueError(
                f"descriptor bounds are reversed or empty (low {list(low)}, high "
                f"{list(high)}): every descriptor_low must be < its descriptor_high"
            )
        object.__setattr__(self, "descriptor_low", low)
        object.__setattr__(self, "descriptor_high", high)
        if self.archive not in ARCHIVES:
            raise ValueError(
                f"unknown archive {self.archive!r}; valid: {', '.join(ARCHIVES)}"
            )
        cells = np.atleast_1d(np.asarray(self.cells))
        if cells.size == 1:
            cells = np.repeat(cells, len(low))
        if (
            cells.ndim != 1
            or cells.size != len(low)
            or not np.issubdtype(cells.dtype, np.integer)
            or np.any(cells < 1)
        ):
            raise ValueError(
                f"cells must be an int >= 1 or one int >= 1 per descriptor dimension "
                f"({len(low)}), got {self.cells!r}"
            )
        object.__setattr__(self, "cells", tuple(int(c) for c in cells))
        for name in ("n_centroids", "cvt_samples", "cvt_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an int, got {value!r}")
        if self.archive == "cvt":
            if self.n_centroids < 1:
                raise ValueError(f"n_centroids must be >= 1, got {self.n_centroids}")
            if self.cvt_samples < self.n_centroids:
                raise ValueError(
                    f"cvt_samples ({self.cvt_samples}) must be >= n_centroids "
                    f"({self.n_centroids})"
                )
        if self.cvt_iterations < 0:
            raise ValueError(f"cvt_iterations must be >= 0, got {self.cvt_iterations}")
        self._build_emitter()

    def _build_emitter(self) -> None:
        from jaxevo import strategies

        options = dict(self.emitter_options)
        graph = inner = None
        if self.emitter in ("gaussian", "isoline"):
            if options:
                raise ValueError(
                    f"emitter {self.emitter!r} takes no emitter_options (its numbers "
                    "are params: mutation_rate, mutation_sigma, iso_sigma, line_sigma)"
                )
            if self.emitter == "isoline" and self.genome_kind != "real":
                raise ValueError("emitter 'isoline' needs real genomes; use 'gaussian'")
        elif self.emitter == "graph":
            if self.genome_kind != "real":
                raise ValueError("emitter 'graph' evolves real graph vectors")
            graph = var.GraphOps(self.pop_size, self.genome_size, options)
        else:
            if self.emitter not in strategies.REGISTRY:
                valid = (*VARIATION_EMITTERS, *strategies.names())
                raise ValueError(
                    f"unknown emitter {self.emitter!r}; valid: {', '.join(valid)}"
                )
            cls = strategies.REGISTRY[self.emitter].cls
            if cls.accepts_descriptors or cls.accepts_objectives:
                raise ValueError(
                    f"emitter {self.emitter!r} is itself a QD / MO strategy; use a "
                    "single-objective one (cmaes, openes, ga, ...)"
                )
            for name in ("low", "high", "genome_kind"):
                if name in options:
                    raise ValueError(
                        f"emitter_options must not set {name!r}: give it to "
                        f"{self.name} itself"
                    )
            if self.genome_kind == "real":
                options.update(low=self.low, high=self.high)
            if "genome_kind" in strategies.options(self.emitter):
                options["genome_kind"] = self.genome_kind
            inner = strategies.make(
                self.emitter,
                pop_size=self.pop_size,
                genome_size=self.genome_size,
                **options,
            )
            if inner.genome_kind != self.genome_kind:
                raise ValueError(
                    f"emitter {self.emitter!r} evolves {inner.genome_kind} genomes, "
                    f"not {self.genome_kind}; set genome_kind={inner.genome_kind!r}"
                )
        object.__setattr__(self, "_graph", graph)
        object.__setattr__(self, "_inner", inner)

    # ----------------------------------------------------------------- static info
    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 64

    @property
    def n_descriptors(self) -> int:
        return len(self.descriptor_low)

    @property
    def n_cells(self) -> int:
        """Cells of the archive."""
        if self.archive == "cvt":
            return self.n_centroids
        return arc.n_grid_cells(self.cells)

    @property
    def emitter_strategy(self) -> Strategy | None:
        """The strategy emitter (None for the variation emitters)."""
        return self._inner

    def default_params(self) -> MapElitesParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        if self._inner is not None:
            emitter = self._inner.default_params()
        elif self._graph is not None:
            emitter = self._graph.default_params()
        else:
            emitter = ()
        rate = 1.0 if self.genome_kind == "real" else 1.0 / self.genome_size
        return MapElitesParams(
            mutation_rate=f(rate),
            mutation_sigma=f(0.1),
            iso_sigma=f(0.01),
            line_sigma=f(0.2),
            emitter=emitter,
        )

    def _param_ranges(self):
        inf = float("inf")
        return {
            "mutation_rate": (0.0, 1.0),
            "mutation_sigma": (0.0, inf),
            "iso_sigma": (0.0, inf),
            "line_sigma": (0.0, inf),
        }

    def check_params(self, params: Any) -> None:
        super().check_params(params)
        if self._inner is not None:
            self._inner.check_params(params.emitter)
        elif self._graph is not None:
            self._graph.strategy.check_params(params.emitter)

    def export_archive(self, states: Any) -> dict[str, np.ndarray]:
        """The archives of (batched) states as NumPy arrays for ``archive.npz``:
        genomes, fitness, descriptors, filled, centroids (leading axes as the states),
        and the layout (``kind``, ``cells``, ``descriptor_low`` / ``_high``)."""
        a = jax.device_get(states.archive)
        return {
            "kind": np.asarray(self.archive),
            "genomes": np.asarray(a.genomes),
            "fitness": np.asarray(a.fitness),
            "descriptors": np.asarray(a.descriptors),
            "filled": np.asarray(a.filled),
            "centroids": np.asarray(a.centroids),
            "cells": np.asarray(
                self.cells if self.archive == "grid" else (self.n_cells,)
            ),
            "descriptor_low": np.asarray(self.descriptor_low, np.float32),
            "descriptor_high": np.asarray(self.descriptor_high, np.float32),
            "min_fitness": np.asarray(self.min_fitness, np.float32),
        }

    def cell_index(self, archive: arc.Archive, descriptors: jax.Array) -> jax.Array:
        """(P,) cell of each descriptor (P, n_descriptors)."""
        if self.archive == "cvt":
            return arc.nearest_index(descriptors, archive.centroids)
        return arc.grid_index(
            descriptors, self.descriptor_low, self.descriptor_high, self.cells
        )

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        k_cvt, k_emit, k_start = jax.random.split(key, 3)
        if self.archive == "cvt":
            if self.cvt_seed is not None:
                k_cvt = jax.random.key(self.cvt_seed)
            centroids = arc.cvt_centroids(
                k_cvt,
                self.n_centroids,
                self.descriptor_low,
                self.descriptor_high,
                self.cvt_samples,
                self.cvt_iterations,
            )
        else:
            centroids = jnp.asarray(
                arc.grid_centroids(
                    self.descriptor_low, self.descriptor_high, self.cells
                )
            )
        archive = arc.empty_archive(centroids, self.genome_size, self.dtype)
        emitter = ()
        if self._inner is not None:
            emitter = self._inner.init(
                k_emit,
                params.emitter,
                init_genome=init_genome,
                init_population=init_population
                if self._inner.accepts_init_population
                else None,
            )
        state = MapElitesState(
            **self._base_state(params, jnp.zeros((self.genome_size,), self.dtype)),
            archive=archive,
            emitter=emitter,
            start=jnp.zeros((self.pop_size, self.genome_size), self.dtype),
        )
        if self._inner is not None:
            return state
        if init_population is not None:
            start = init_population
        elif init_genome is not None:
            seeded = archive.replace(
                genomes=archive.genomes.at[0].set(init_genome),
                filled=archive.filled.at[0].set(True),
            )
            start = self._vary(k_start, state.replace(archive=seeded))
            start = start.at[0].set(init_genome)
        else:
            start = self._start(k_start, params)
        start = self.clip(start.astype(self.dtype))
        return state.replace(best_genome=start[0], start=start)

    def _start(self, key, params) -> jax.Array:
        """The first batch, drawn while the archive is empty."""
        if self._graph is not None:
            return self._graph.random(key, params.emitter, self.pop_size)
        low, high = self.bounds()
        return var.random_genomes(
            key, self.pop_size, self.genome_size, self.genome_kind, low, high
        )

    def _vary(self, key, state) -> jax.Array:
        p = state.params
        archive = state.archive
        k_a, k_b, k_mut = jax.random.split(key, 3)
        parents = archive.genomes[
            var.uniform_parents(k_a, archive.filled, self.pop_size)
        ]
        if self._graph is not None:
            return self._graph.mutate(k_mut, parents, p.emitter)
        if self.genome_kind == "bits":
            return ops.bitflip_mutation(k_mut, parents, p.mutation_rate)
        low, high = self.bounds()
        if self.emitter == "isoline":
            mates = archive.genomes[
                var.uniform_parents(k_b, archive.filled, self.pop_size)
            ]
            return var.isoline(
                k_mut, parents, mates, p.iso_sigma, p.line_sigma, low, high
            )
        return ops.gaussian_mutation(
            k_mut, parents, p.mutation_rate, p.mutation_sigma, low, high
        )

    def _ask(self, key, state):
        if self._inner is not None:
            genomes, emitter = self._inner.ask(key, state.emitter)
            return genomes, state.replace(emitter=emitter)
        started = jnp.any(state.archive.filled)
        genomes = jnp.where(started, self._vary(key, state), state.start)
        return self.clip(genomes.astype(self.dtype)), state

    def _tell_aux(self, state, genomes, clean, valid, descriptors, objectives):
        del objectives
        archive = state.archive
        cell = self.cell_index(archive, descriptors)
        new_archive, held = arc.insert(
            archive, genomes, clean, descriptors, cell, valid
        )
        emitter = state.emitter
        if self._inner is not None:
            score = arc.improvement_fitness(archive, clean, cell, valid)
            emitter, _ = self._inner.tell(state.emitter, genomes, score)
        metrics = arc.qd_metrics(new_archive, self.min_fitness)
        metrics["n_inserted"] = jnp.sum(held).astype(jnp.float32)
        return state.replace(archive=new_archive, emitter=emitter), metrics


def _register() -> None:
    from jaxevo import strategies

    example = dict(
        pop_size=8, genome_size=6, descriptor_low=(-2.0, -2.0),
        descriptor_high=(2.0, 2.0), cells=(4, 4),
    )  # fmt: skip
    if "map-elites" not in strategies.REGISTRY:
        strategies.register(
            "map-elites",
            MapElites,
            pop_size=64,
            summary="MAP-Elites (Mouret & Clune 2015): grid archive, any emitter",
            example=example,
        )
        strategies.register(
            "cvt-map-elites",
            MapElites,
            preset=dict(archive="cvt"),
            pop_size=64,
            summary="CVT-MAP-Elites (Vassiliades et al. 2018): k-means cells",
            example=dict(example, cells=1, n_centroids=12, cvt_samples=200),
        )


_register()

__all__ = [
    "ARCHIVES",
    "VARIATION_EMITTERS",
    "DescriptorTell",
    "MapElites",
    "MapElitesParams",
    "MapElitesState",
]
