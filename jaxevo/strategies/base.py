"""The ask/tell contract shared by every jaxevo strategy, and the helpers they share.

A strategy is a hashable frozen dataclass holding only static configuration (population
and genome sizes, bounds, operator choices). Tunable numbers live in a params pytree
(``default_params()``), stored in the state so that a sweep can ``vmap`` over ``init``::

    params = strategy.default_params()
    state = strategy.init(key, params)
    genomes, state = strategy.ask(key, state)               # (pop_size, genome_size)
    state, metrics = strategy.tell(state, genomes, fitness)  # fitness (pop_size,)

The public methods are thin jitted wrappers (the strategy is a static argument) that own
what every strategy shares, as in evosax's ``algorithms/base.py`` (Lange 2022): input
validation, the fitness convention of :mod:`jaxevo.types` (maximised; a non-finite fitness
or a genome with a non-finite gene is invalid, ranks worst and never enters means,
covariances or the best-so-far), the best-so-far genome, the generation counter and the
metrics ``best``, ``mean``, ``std`` (over valid individuals), ``best_so_far`` and
``n_invalid``. Subclasses implement ``_init``, ``_ask`` and ``_tell``. When no individual
is valid, ``best`` and ``mean`` are -inf and ``std`` is 0, and distribution strategies
keep their distribution unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.types import (
    WORST_FITNESS,
    Fitness,
    Genome,
    Population,
    PRNGKey,
    PyTree,
    is_valid_fitness,
    valid_mean_std,
)

GENOME_KINDS = ("real", "bits")


@struct.dataclass
class StrategyState:
    """Fields every strategy state has; strategies add their own after these."""

    params: Any
    generation: jax.Array  # int32, number of completed tells
    best_genome: Genome  # (genome_size,)
    best_fitness: jax.Array  # float32, -inf until a valid fitness is seen


def _as_bound(value: Any, size: int, name: str) -> float | tuple[float, ...]:
    """A scalar bound stays a float; a per-gene bound becomes a tuple (hashable)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        if np.isnan(arr):
            raise ValueError(f"{name} must be a number or an array of {size}, not NaN")
        return float(arr)
    if arr.shape != (size,):
        raise ValueError(
            f"{name} must be a scalar or have shape ({size},) (genome_size), "
            f"got shape {arr.shape}"
        )
    if np.isnan(arr).any():
        raise ValueError(f"{name} must not contain NaN")
    return tuple(float(v) for v in arr)


@dataclasses.dataclass(frozen=True)
class Strategy:
    """Base of all strategies: static config here, tunable numbers in ``Params``.

    Attributes:
        pop_size: individuals per generation.
        genome_size: genes per individual.
        low, high: gene bounds for real genomes (scalars or one value per gene);
            infinite means unbounded. Asked genomes are clipped into them.
    """

    pop_size: int
    genome_size: int
    low: Any = -math.inf
    high: Any = math.inf

    #: genome kind of this strategy ("real" or "bits"); the GA makes it a field.
    genome_kind: ClassVar[str] = "real"
    #: keep the strategy-specific state unchanged when every fitness is invalid.
    skip_update_if_all_invalid: ClassVar[bool] = True
    #: reject an update that makes any finite float of the state non-finite (floats
    #: that start non-finite, e.g. a wrapped library's "unknown" markers, may change).
    guard_non_finite: ClassVar[bool] = True
    #: whether ``init`` takes a whole first population (GAs); distribution strategies
    #: set it False and start from ``init_genome`` (their mean) only.
    accepts_init_population: ClassVar[bool] = True
    #: whether ``tell`` also takes fitness (pop_size, n_modules), one value per module
    #: (``per-module``); the runner then passes a task's ``module_fitness``.
    accepts_module_fitness: ClassVar[bool] = False
    #: whether ``tell`` also takes ``descriptors`` (pop_size, n_descriptors), the
    #: behaviour descriptors of a task's ``EvalResult.descriptor`` (quality-diversity).
    accepts_descriptors: ClassVar[bool] = False
    #: whether ``tell`` also takes ``objectives`` (pop_size, n_objectives), a task's
    #: ``EvalResult.objectives`` (multi-objective strategies).
    accepts_objectives: ClassVar[bool] = False

    def __post_init__(self) -> None:
        for name in ("pop_size", "genome_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be an int, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.pop_size < 2:
            raise ValueError(f"pop_size must be >= 2, got {self.pop_size}")
        if self.genome_size < 1:
            raise ValueError(f"genome_size must be >= 1, got {self.genome_size}")
        low = _as_bound(self.low, self.genome_size, "low")
        high = _as_bound(self.high, self.genome_size, "high")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        lo = np.broadcast_to(np.asarray(low), (self.genome_size,))
        hi = np.broadcast_to(np.asarray(high), (self.genome_size,))
        if not np.all(lo < hi):
            raise ValueError("every low bound must be strictly below its high bound")
        if self.genome_kind == "bits" and (
            np.isfinite(lo).any() or np.isfinite(hi).any()
        ):
            raise ValueError("low/high apply to real genomes only, not to bit strings")
        self._validate()

    # ----------------------------------------------------------------- static info
    @property
    def name(self) -> str:
        return type(self).__name__

    @property
    def dtype(self) -> jnp.dtype:
        """Genome dtype: float32 for real genomes, uint8 (0/1) for bit strings."""
        return jnp.dtype(jnp.uint8 if self.genome_kind == "bits" else jnp.float32)

    @property
    def bounded(self) -> bool:
        """True when some gene has a finite bound (asked genomes are then clipped)."""
        return bool(
            np.isfinite(np.asarray(self.low)).any()
            or np.isfinite(np.asarray(self.high)).any()
        )

    def bounds(self) -> tuple[jax.Array, jax.Array]:
        """(low, high) as float32 arrays of shape (genome_size,)."""
        shape = (self.genome_size,)
        low = jnp.broadcast_to(jnp.asarray(self.low, jnp.float32), shape)
        high = jnp.broadcast_to(jnp.asarray(self.high, jnp.float32), shape)
        return low, high

    def clip(self, genomes: jax.Array) -> jax.Array:
        """Clip real genomes into the bounds (a no-op when unbounded)."""
        if not self.bounded:
            return genomes
        low, high = self.bounds()
        return jnp.clip(genomes, low, high)

    def default_mean(self) -> Genome:
        """Initial mean: the midpoint of finite bounds, else 0 clipped into the bounds."""
        low, high = self.bounds()
        both = jnp.isfinite(low) & jnp.isfinite(high)
        mid = jnp.where(both, 0.5 * (low + high), jnp.clip(0.0, low, high))
        return mid.astype(jnp.float32)

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        """Population used when ``make`` is not given one (4 + 3 ln D, Hansen 2016)."""
        return 4 + int(3 * math.log(max(genome_size, 1)))

    # ------------------------------------------------------------- to override
    def _validate(self) -> None:
        """Check static options; raise ValueError with one clear line."""

    def _param_ranges(self) -> dict[str, tuple[float, float]]:
        """Allowed closed range of each scalar param, checked in ``init``."""
        return {}

    def default_params(self) -> Any:
        """Default tunable numbers (a flax.struct.dataclass)."""
        raise NotImplementedError

    def _init(
        self,
        key: PRNGKey,
        params: Any,
        init_genome: Genome | None,
        init_population: Population | None,
    ) -> StrategyState:
        raise NotImplementedError

    def _ask(self, key: PRNGKey, state: Any) -> tuple[Population, Any]:
        raise NotImplementedError

    def _tell(self, state: Any, genomes: Population, fitness: Fitness, valid) -> Any:
        """Update from cleaned fitness (-inf where invalid) and the validity mask."""
        raise NotImplementedError

    # ----------------------------------------------------------------- public API
    def init(
        self,
        key: PRNGKey,
        params: Any = None,
        *,
        init_genome: Genome | None = None,
        init_population: Population | None = None,
    ) -> Any:
        """Initial state.

        Args:
            key: PRNG key.
            params: tunable numbers; ``default_params()`` when None.
            init_genome: optional (genome_size,) start: the mean of a distribution
                strategy, or the seed of a GA population (one exact copy, the rest
                mutated copies).
            init_population: optional (pop_size, genome_size) first population (GAs).
        """
        params = self.default_params() if params is None else params
        self.check_params(params)
        if init_genome is not None:
            init_genome = jnp.asarray(init_genome)
            if init_genome.shape != (self.genome_size,):
                raise ValueError(
                    f"init_genome must have shape ({self.genome_size},), "
                    f"got {init_genome.shape}"
                )
            init_genome = init_genome.astype(self.dtype)
        if init_population is not None:
            if not self.accepts_init_population:
                raise ValueError(
                    f"{self.name} starts from a mean: pass init_genome, not "
                    "init_population (which population strategies such as the GA take)"
                )
            init_population = jnp.asarray(init_population)
            shape = (self.pop_size, self.genome_size)
            if init_population.shape != shape:
                raise ValueError(
                    f"init_population must have shape {shape}, "
                    f"got {init_population.shape}"
                )
            init_population = init_population.astype(self.dtype)
        return self._init_jit(key, params, init_genome, init_population)

    @partial(jax.jit, static_argnums=0)
    def _init_jit(self, key, params, init_genome, init_population):
        return self._init(key, params, init_genome, init_population)

    @partial(jax.jit, static_argnums=0)
    def ask(self, key: PRNGKey, state: Any) -> tuple[Population, Any]:
        """Genomes to evaluate, shape (pop_size, genome_size), and the new state."""
        genomes, state = self._ask(key, state)
        return genomes.astype(self.dtype), state

    @partial(jax.jit, static_argnums=0)
    def tell(
        self, state: Any, genomes: Population, fitness: Fitness
    ) -> tuple[Any, dict[str, jax.Array]]:
        """Update the state from the fitness (maximised) of the asked genomes.

        Returns:
            (new state, metrics) with metrics ``best``, ``mean``, ``std`` (over valid
            individuals), ``best_so_far`` and ``n_invalid``.
        """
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
        if self.genome_kind == "real":
            update_genomes = self.clip(update_genomes)  # asked genomes stay unchanged
        clean = jnp.where(valid, fitness, WORST_FITNESS)
        metrics = fitness_metrics(clean, valid)

        new = self._tell(state, update_genomes, clean, valid)
        keep = jnp.asarray(False)
        if self.skip_update_if_all_invalid:
            keep = ~jnp.any(valid)
        if self.guard_non_finite:
            shared = dict(params=(), best_genome=(), best_fitness=())
            keep = keep | introduces_non_finite(
                state.replace(**shared), new.replace(**shared)
            )
        if self.skip_update_if_all_invalid or self.guard_non_finite:
            new = tree_where(keep, state, new)
        return record_best(state, new, genomes, clean, metrics)

    def screen(
        self, genomes: Population, fitness: Fitness
    ) -> tuple[jax.Array, jax.Array, Population]:
        """(valid, finite_genome, update_genomes) of a told population.

        A genome with a NaN / inf gene is invalid whatever its fitness (real genomes);
        the update reads its finite genes only (non-finite ones as 0).
        """
        valid = is_valid_fitness(fitness)
        finite_genome = jnp.ones((genomes.shape[0],), bool)
        update_genomes = genomes
        if self.genome_kind == "real":
            finite = jnp.isfinite(genomes)
            finite_genome = jnp.all(finite, axis=1)
            valid = valid & finite_genome
            update_genomes = jnp.where(finite, genomes, 0.0)
        return valid, finite_genome, update_genomes

    def check_params(self, params: Any) -> None:
        """Raise ValueError if a concrete scalar param is outside its allowed range."""
        for field, (lo, hi) in self._param_ranges().items():
            value = getattr(params, field)
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (
                jax.errors.TracerArrayConversionError,
                jax.errors.ConcretizationTypeError,
                TypeError,
            ):
                continue  # traced inside jit / vmap: not checkable here
            if not (np.all(np.isfinite(arr)) and np.all((arr >= lo) & (arr <= hi))):
                raise ValueError(
                    f"{self.name} param {field}={arr.tolist()} is outside [{lo}, {hi}]"
                )

    def _base_state(self, params: Any, best_genome: Genome) -> dict[str, Any]:
        """Keyword arguments for the shared state fields."""
        return dict(
            params=params,
            generation=jnp.zeros((), jnp.int32),
            best_genome=best_genome.astype(self.dtype),
            best_fitness=jnp.full((), WORST_FITNESS, jnp.float32),
        )


# --------------------------------------------------------------------- helpers
def fitness_metrics(clean: Fitness, valid: jax.Array) -> dict[str, jax.Array]:
    """best / mean / std over valid individuals and n_invalid (see module docstring)."""
    n_valid = jnp.sum(valid)
    best = jnp.max(clean)
    mean, std = valid_mean_std(clean, valid)
    any_valid = n_valid > 0
    return {
        "best": best,
        "mean": jnp.where(any_valid, mean, WORST_FITNESS),
        "std": jnp.where(any_valid, std, 0.0),
        "n_invalid": (clean.shape[0] - n_valid).astype(jnp.int32),
    }


def record_best(state, new, genomes, clean, metrics):
    """``new`` with the generation counted and the best-so-far genome and fitness
    updated from this generation's ``clean`` fitness; ``metrics`` gains
    ``best_so_far``. Returns (new state, metrics)."""
    idx = jnp.argmax(clean)
    improved = clean[idx] > state.best_fitness
    best_fitness = jnp.where(improved, clean[idx], state.best_fitness)
    new = new.replace(
        generation=state.generation + 1,
        best_genome=jnp.where(improved, genomes[idx], state.best_genome),
        best_fitness=best_fitness,
    )
    metrics["best_so_far"] = best_fitness
    return new, metrics


def descending_order(clean: Fitness) -> jax.Array:
    """Indices from best to worst (stable: ties keep index order; -inf last)."""
    return jnp.argsort(-clean, stable=True).astype(jnp.int32)


def ranks_from_order(order: jax.Array) -> jax.Array:
    """Rank of each individual (0 = best) from a best-first order."""
    n = order.shape[0]
    return jnp.zeros((n,), jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32))


def centred_ranks(clean: Fitness, valid: jax.Array) -> jax.Array:
    """Centred-rank utilities in [-0.5, 0.5] (Salimans et al. 2017), best = 0.5.

    Invalid individuals rank worst and share one utility, the mean of the lowest
    ``n_invalid`` utilities, so their order (arbitrary) carries no signal.
    """
    n = clean.shape[0]
    ranks = ranks_from_order(descending_order(clean)).astype(jnp.float32)
    utility = (n - 1 - ranks) / (n - 1) - 0.5
    n_invalid = (n - jnp.sum(valid)).astype(jnp.float32)
    invalid_utility = (n_invalid - 1.0) / (2.0 * (n - 1)) - 0.5
    return jnp.where(valid, utility, invalid_utility)


def tree_where(cond: jax.Array, on_true: PyTree, on_false: PyTree) -> PyTree:
    """Select between two pytrees of the same structure with a scalar condition."""
    return jax.tree_util.tree_map(
        lambda a, b: jax.lax.select(cond, a, b), on_true, on_false
    )


def introduces_non_finite(old: PyTree, new: PyTree) -> jax.Array:
    """True if some float that is finite in ``old`` is not finite in ``new``.

    The float leaves are joined into one vector per tree and checked in one reduction
    (one fused kernel, where a reduction per leaf cost a kernel each).
    """
    pairs = [
        (a, b)
        for a, b in zip(
            jax.tree_util.tree_leaves(old), jax.tree_util.tree_leaves(new), strict=True
        )
        if hasattr(b, "dtype") and jnp.issubdtype(b.dtype, jnp.inexact)
    ]
    if not pairs:
        return jnp.asarray(False)

    def finite(leaves):
        return jnp.concatenate([jnp.ravel(jnp.isfinite(x)) for x in leaves])

    return jnp.any(finite([a for a, _ in pairs]) & ~finite([b for _, b in pairs]))
