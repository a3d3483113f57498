"""A composable generational GA on flat genomes (real float32 or uint8 bit strings).

Order of operators per generation (Nolfi & Floreano's evorobot GA as used in paper 002,
Blynel & Floreano 2002, Sect. "Evolution"): selection -> crossover -> mutation, with
elite copies exempt. ``ask`` returns the current population (the first ``ask`` returns the
initial one); ``tell`` selects and varies it into the next one, using the key given to
the preceding ``ask`` (kept in ``state.rng``).

Elitism variants:

- parent-selection schemes (truncation, rank, tournament, roulette): the best
  ``n_elites`` occupy the first slots unchanged (paper 002: "one copy of the best
  individual remains unchanged"; with truncation the elite is one of the best's copies);
- ``"elitism"`` (paper 003, ELITISM): the best ``elite_fraction`` are copied over the
  worst, then every individual is mutated;
- ``"elitism_remain"`` (paper 003, ELITISM-AND-REMAIN): the same, but the copies get no
  structural mutation; on a flat genome they are not varied at all.

``state.is_elite_copy`` (pop_size,) marks the elite copies of the current population, for
operators that treat structure and parameters apart: pass ``mutation=fn`` with
``fn(key, genomes, is_elite_copy, generation, params) -> genomes`` to replace the built-in
mutation (it then decides itself what the flag protects).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.strategies import operators as ops
from jaxevo.strategies.base import (
    GENOME_KINDS,
    Strategy,
    StrategyState,
    descending_order,
)


@struct.dataclass
class GAParams:
    truncation_fraction: jax.Array  # share of the population that reproduces
    rank_pressure: jax.Array  # linear-ranking pressure s in [1, 2]
    n_elites: jax.Array  # int32, best kept unchanged (parent-selection schemes)
    elite_fraction: jax.Array  # paper 003 ELITISM share copied over the worst
    crossover_rate: jax.Array  # probability that a child is crossed with a mate
    swap_prob: jax.Array  # uniform crossover: per-gene probability of the mate's gene
    mutation_rate: jax.Array  # per bit / per gene
    mutation_sigma: jax.Array  # Gaussian mutation standard deviation (real genomes)


@struct.dataclass
class GAState(StrategyState):
    population: jax.Array  # (P, D) to be evaluated by the next ask/tell
    is_elite_copy: jax.Array  # (P,) bool
    rng: jax.Array  # key for the next tell's variation (set by ask)


@dataclasses.dataclass(frozen=True)
class GA(Strategy):
    """Generic GA. Options: genome_kind, selection, tournament_size, crossover, mutation.

    Defaults are paper 002's operators: truncation (best 20% reproduce), one elite,
    single-point crossover with probability 0.04, mutation 0.02 per gene.
    Real genomes mutate by Gaussian noise (``mutation_sigma``) clipped to [low, high];
    the initial population is uniform in the bounds (standard normal where unbounded).
    """

    genome_kind: str = "real"
    selection: str = "truncation"
    tournament_size: int = 2
    crossover: str = "single_point"
    mutation: str | Callable[..., jax.Array] = "auto"

    skip_update_if_all_invalid = False
    guard_non_finite = False

    def __post_init__(self) -> None:
        if self.genome_kind not in GENOME_KINDS:
            raise ValueError(
                f"unknown genome_kind {self.genome_kind!r}; valid: {', '.join(GENOME_KINDS)}"
            )
        super().__post_init__()

    def _validate(self) -> None:
        if self.selection not in ops.SELECTIONS:
            raise ValueError(
                f"unknown selection {self.selection!r}; valid: {', '.join(ops.SELECTIONS)}"
            )
        if self.crossover not in ops.CROSSOVERS:
            raise ValueError(
                f"unknown crossover {self.crossover!r}; valid: {', '.join(ops.CROSSOVERS)}"
            )
        if isinstance(self.tournament_size, bool) or not isinstance(
            self.tournament_size, int
        ):
            raise ValueError(
                f"tournament_size must be an int, got {self.tournament_size!r}"
            )
        if not 1 <= self.tournament_size <= self.pop_size:
            raise ValueError(
                f"tournament_size must be in [1, pop_size={self.pop_size}], "
                f"got {self.tournament_size}"
            )
        min_genes = {"single_point": 2, "two_point": 3}.get(self.crossover, 1)
        if self.genome_size < min_genes:
            raise ValueError(
                f"{self.crossover} crossover needs genome_size >= {min_genes}, "
                f"got {self.genome_size}"
            )
        if callable(self.mutation):
            return
        allowed = {
            "bits": ("auto", "bitflip", "none"),
            "real": ("auto", "gaussian", "none"),
        }
        if self.mutation not in allowed[self.genome_kind]:
            raise ValueError(
                f"unknown mutation {self.mutation!r} for {self.genome_kind} genomes; "
                f"valid: {', '.join(allowed[self.genome_kind])} or a callable"
            )

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 100

    @property
    def mutation_kind(self) -> str | Callable[..., jax.Array]:
        """The mutation operator actually used ("auto" resolved by genome kind)."""
        if self.mutation == "auto":
            return "bitflip" if self.genome_kind == "bits" else "gaussian"
        return self.mutation

    def default_params(self) -> GAParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return GAParams(
            truncation_fraction=f(0.2),
            rank_pressure=f(2.0),
            n_elites=jnp.asarray(1, jnp.int32),
            elite_fraction=f(0.2),
            crossover_rate=f(0.04),
            swap_prob=f(0.5),
            mutation_rate=f(0.02),
            mutation_sigma=f(0.1),
        )

    def _param_ranges(self):
        return {
            "truncation_fraction": (1.0 / self.pop_size, 1.0),
            "rank_pressure": (1.0, 2.0),
            "n_elites": (0, self.pop_size),
            "elite_fraction": (0.0, 0.5),
            "crossover_rate": (0.0, 1.0),
            "swap_prob": (0.0, 1.0),
            "mutation_rate": (0.0, 1.0),
            "mutation_sigma": (0.0, float("inf")),
        }

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        k_uniform, k_normal, k_mut, k_rng = jax.random.split(key, 4)
        shape = (self.pop_size, self.genome_size)
        no_elite = jnp.zeros((self.pop_size,), bool)
        if init_population is not None:
            population = init_population
        elif init_genome is not None:
            copies = jnp.broadcast_to(init_genome, shape)
            mutated = self._mutate(k_mut, copies, no_elite, jnp.int32(0), params)
            population = mutated.at[0].set(init_genome)
        elif self.genome_kind == "bits":
            population = jax.random.bernoulli(k_uniform, 0.5, shape).astype(jnp.uint8)
        else:
            low, high = self.bounds()
            finite = jnp.isfinite(low) & jnp.isfinite(high)
            u = jax.random.uniform(k_uniform, shape)
            n = jax.random.normal(k_normal, shape)
            span = jnp.where(finite, high - low, 1.0)
            base = jnp.where(finite, low, 0.0)
            population = jnp.where(finite, base + u * span, jnp.clip(n, low, high))
        population = population.astype(self.dtype)
        return GAState(
            **self._base_state(params, population[0]),
            population=population,
            is_elite_copy=no_elite,
            rng=k_rng,
        )

    def _ask(self, key, state):
        return state.population, state.replace(rng=key)

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        k_sel, k_mate, k_do, k_mask, k_mut = jax.random.split(state.rng, 5)
        parents, is_copy = self._select(k_sel, fitness, valid, p)
        population = genomes[parents]
        protected = is_copy if self.selection != "elitism" else jnp.zeros_like(is_copy)
        if self.crossover != "none":
            mates = parents[
                jax.random.randint(k_mate, (self.pop_size,), 0, self.pop_size)
            ]
            do = (jax.random.uniform(k_do, (self.pop_size,)) < p.crossover_rate) & (
                ~protected
            )
            mask = ops.crossover_mask(
                k_mask, self.crossover, self.pop_size, self.genome_size, p.swap_prob
            )
            population = jnp.where(do[:, None] & mask, genomes[mates], population)
        if callable(self.mutation_kind):
            population = self.mutation_kind(
                k_mut, population, is_copy, state.generation, p
            )
        else:
            mutated = self._mutate(k_mut, population, protected, state.generation, p)
            population = jnp.where(protected[:, None], population, mutated)
        return state.replace(
            population=population.astype(self.dtype), is_elite_copy=is_copy
        )

    # ---------------------------------------------------------------- operators
    def _select(self, key, fitness, valid, p) -> tuple[jax.Array, jax.Array]:
        pop = self.pop_size
        order = descending_order(fitness)
        if self.selection in ("elitism", "elitism_remain"):
            m = jnp.round(p.elite_fraction * pop).astype(jnp.int32)
            return ops.copy_best_over_worst(fitness, m, order=order)
        if self.selection == "truncation":
            k = jnp.round(p.truncation_fraction * pop).astype(jnp.int32)
            parents = ops.truncation_selection(fitness, k, order=order)
        elif self.selection == "rank":
            parents = ops.rank_selection(key, fitness, p.rank_pressure, order=order)
        elif self.selection == "tournament":
            parents = ops.tournament_selection(
                key, fitness, self.tournament_size, order=order
            )
        else:
            parents = ops.roulette_selection(key, fitness, valid)
        slots = jnp.arange(pop, dtype=jnp.int32)
        is_elite = slots < jnp.clip(p.n_elites, 0, pop)
        return jnp.where(is_elite, order, parents), is_elite

    def _mutate(self, key, population, protected, generation, p: Any) -> jax.Array:
        kind = self.mutation_kind
        if callable(kind):
            return kind(key, population, protected, generation, p)
        if kind == "bitflip":
            return ops.bitflip_mutation(key, population, p.mutation_rate)
        if kind == "gaussian":
            low, high = self.bounds() if self.bounded else (None, None)
            return ops.gaussian_mutation(
                key, population, p.mutation_rate, p.mutation_sigma, low, high
            )
        return population
