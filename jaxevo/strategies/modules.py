"""Per-module populations: distributed, on-board evolution of a modular organism.

Paper 003 (the SNN-CPG organisms thesis, section 4.3.3: "each robot has its own
population of individuals", 10 per module, "a distributed heterogeneous approach with
hard on-board evolution"). Every module keeps its own population,
evolved by any registered base strategy (``base``, e.g. ``"ga"`` with ELITISM or
``"eant"``); the base state is ``vmap``-ed over the ``n_modules`` modules.

The standard ask/tell contract holds on the *organism* level, so ``jaxevo.runner``
runs it unchanged: an organism genome is the concatenation of one genome per module
(module 0 first), ``genome_size = n_modules * module_genome_size``, and ``pop_size``
organisms are evaluated per generation (``pop_size`` individuals per module). The
pairing says which individual of every module organism ``j`` carries:

- ``"index"`` (the paper: slot ``j`` of the evaluation schedule runs individual ``j``
  of every module): ``pairing[m, j] = j``;
- ``"shuffle"``: an independent random permutation per module and generation.

``tell`` credits an organism's fitness to each of its module individuals: module
``m``'s individual ``pairing[m, j]`` receives ``fitness[j]``, and the base strategy of
module ``m`` is told its own population in its own order. ``tell`` also accepts a
per-module fitness of shape ``(pop_size, n_modules)`` (e.g. after an organism undocks,
each part's modules get the part's fitness); the organism fitness used for the
metrics and the best-so-far is then the mean over modules. Importing this module
registers ``"per-module"`` in ``jaxevo.strategies``.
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

from jaxevo.strategies.base import (
    GENOME_KINDS,
    Strategy,
    StrategyState,
    fitness_metrics,
    record_best,
)
from jaxevo.types import WORST_FITNESS, is_valid_fitness

PAIRINGS = ("index", "shuffle")


@struct.dataclass
class PerModuleParams:
    """The base strategy's params, shared by every module (sweep ``strategy.base.*``)."""

    base: Any


@struct.dataclass
class PerModuleState(StrategyState):
    modules: Any  # base strategy state, every leaf with a leading n_modules axis
    pairing: jax.Array  # (n_modules, pop_size) int32: organism j runs pairing[m, j]


def _hashable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return tuple(sorted((str(k), _hashable(v)) for k, v in value.items()))
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    return value


@dataclasses.dataclass(frozen=True)
class PerModule(Strategy):
    """One population per module, evolved by a base strategy, paired into organisms.

    Static options:
        n_modules: number of modules (the genome splits into this many equal parts).
        base: registered name of the per-module strategy (not ``"per-module"``).
        base_options: static options of the base strategy (a mapping; ``low`` /
            ``high`` come from this strategy's bounds, sliced per module).
        pairing: ``"index"`` or ``"shuffle"`` (see the module docstring).
        genome_kind: ``"real"`` or ``"bits"`` (passed to a base that takes it).
    """

    n_modules: int = 1
    base: str = "ga"
    base_options: Any = ()
    pairing: str = "index"
    genome_kind: str = "real"

    skip_update_if_all_invalid = False  # the base strategies guard their own states
    guard_non_finite = False
    accepts_module_fitness = True  # tell takes (pop_size, n_modules) credit

    def __post_init__(self) -> None:
        if self.genome_kind not in GENOME_KINDS:
            raise ValueError(
                f"unknown genome_kind {self.genome_kind!r}; valid: "
                f"{', '.join(GENOME_KINDS)}"
            )
        options = self.base_options
        if isinstance(options, Mapping):
            options = _hashable(options)
        elif not isinstance(options, tuple):
            raise ValueError(
                f"base_options must be a mapping of option -> value, got {options!r}"
            )
        object.__setattr__(self, "base_options", options)
        super().__post_init__()

    def _validate(self) -> None:
        from jaxevo import strategies

        n = self.n_modules
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n_modules must be an int >= 1, got {n!r}")
        if self.genome_size % n:
            raise ValueError(
                f"genome_size {self.genome_size} is not a multiple of n_modules={n}: "
                "give n_modules genomes of equal size, concatenated"
            )
        if self.pairing not in PAIRINGS:
            raise ValueError(
                f"unknown pairing {self.pairing!r}; valid: {', '.join(PAIRINGS)}"
            )
        if self.base == "per-module":
            raise ValueError("base must be another strategy than 'per-module'")
        options = dict(self.base_options)
        accepted = strategies.options(self.base)  # ValueError for unknown names
        for name in ("low", "high", "genome_kind"):
            if name in options:
                raise ValueError(
                    f"base_options must not set {name!r}: give it to per-module itself"
                )
        if self.genome_kind == "real":
            low, high = self._module_bound(self.low), self._module_bound(self.high)
            options.update(low=low, high=high)
        if "genome_kind" in accepted:
            options["genome_kind"] = self.genome_kind
        base = strategies.make(
            self.base,
            pop_size=self.pop_size,
            genome_size=self.module_genome_size,
            **options,
        )
        if base.genome_kind != self.genome_kind:
            raise ValueError(
                f"base strategy {self.base!r} evolves {base.genome_kind} genomes, not "
                f"{self.genome_kind}; set genome_kind={base.genome_kind!r}"
            )
        object.__setattr__(self, "_base", base)

    def _module_bound(self, bound: Any) -> Any:
        if not isinstance(bound, tuple):
            return bound
        rows = np.asarray(bound, np.float64).reshape(self.n_modules, -1)
        if not np.all(rows == rows[0]):
            raise ValueError(
                "per-gene low/high must repeat identically for every module "
                "(one base strategy serves all modules)"
            )
        return tuple(float(v) for v in rows[0])

    # ----------------------------------------------------------------- static info
    @property
    def base_strategy(self) -> Strategy:
        """The base strategy of one module (pop_size individuals, one module's genes)."""
        return self._base

    @property
    def module_genome_size(self) -> int:
        """Genes of one module's genome."""
        return self.genome_size // self.n_modules

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 10  # the paper's population per module

    def default_params(self) -> PerModuleParams:
        return PerModuleParams(base=self._base.default_params())

    def check_params(self, params: Any) -> None:
        """The base strategy's range checks on ``params.base``."""
        self._base.check_params(params.base)

    # ------------------------------------------------------------ genome layout
    def split(self, genomes: jax.Array) -> jax.Array:
        """Organism genomes (..., genome_size) -> module genomes (..., n_modules, d)."""
        return genomes.reshape(*genomes.shape[:-1], self.n_modules, -1)

    def join(self, module_genomes: jax.Array) -> jax.Array:
        """Module genomes (..., n_modules, d) -> organism genomes (..., genome_size)."""
        return module_genomes.reshape(*module_genomes.shape[:-2], self.genome_size)

    def module_credit(self, pairing: jax.Array, fitness: jax.Array) -> jax.Array:
        """(n_modules, pop_size) fitness of every module's individuals, own order.

        Args:
            pairing: (n_modules, pop_size) individual of module m in organism j.
            fitness: (pop_size,) organism fitness or (pop_size, n_modules) per module.
        """
        per_module = fitness if fitness.ndim == 2 else fitness[:, None]
        per_module = jnp.broadcast_to(per_module, (self.pop_size, self.n_modules))

        def one(order, values):
            return jnp.zeros((self.pop_size,), values.dtype).at[order].set(values)

        return jax.vmap(one)(pairing, per_module.T)

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        keys = jax.random.split(key, self.n_modules)
        base = self._base
        if init_population is not None:
            pops = jnp.moveaxis(self.split(init_population), 1, 0)  # (M, P, d)
            modules = jax.vmap(
                lambda k, pop: base.init(k, params.base, init_population=pop)
            )(keys, pops)
        elif init_genome is not None:
            modules = jax.vmap(lambda k, g: base.init(k, params.base, init_genome=g))(
                keys, self.split(init_genome)
            )
        else:
            modules = jax.vmap(lambda k: base.init(k, params.base))(keys)
        pairing = jnp.broadcast_to(
            jnp.arange(self.pop_size, dtype=jnp.int32), (self.n_modules, self.pop_size)
        )
        return PerModuleState(
            **self._base_state(params, self.join(modules.best_genome)),
            modules=modules,
            pairing=pairing,
        )

    def _ask(self, key, state):
        k_modules, k_pair = jax.random.split(key)
        pops, modules = jax.vmap(self._base.ask)(
            jax.random.split(k_modules, self.n_modules), state.modules
        )  # (M, P, d)
        if self.pairing == "shuffle":
            pairing = jax.vmap(lambda k: jax.random.permutation(k, self.pop_size))(
                jax.random.split(k_pair, self.n_modules)
            ).astype(jnp.int32)
        else:
            pairing = state.pairing
        chosen = jnp.take_along_axis(pops, pairing[:, :, None], axis=1)  # (M, P, d)
        genomes = self.join(jnp.moveaxis(chosen, 0, 1))
        return genomes, state.replace(modules=modules, pairing=pairing)

    def _module_populations(self, pairing: jax.Array, genomes: jax.Array) -> jax.Array:
        """(n_modules, pop_size, d) each module's asked population in its own order."""
        by_module = jnp.moveaxis(self.split(genomes), 1, 0)  # (M, P, d) organism order

        def one(order, pop):
            return jnp.zeros_like(pop).at[order].set(pop)

        return jax.vmap(one)(pairing, by_module)

    def _tell(self, state, genomes, fitness, valid):
        del valid
        credit = self.module_credit(state.pairing, fitness)
        pops = self._module_populations(state.pairing, genomes)
        modules, _ = jax.vmap(self._base.tell)(state.modules, pops, credit)
        return state.replace(modules=modules)

    @partial(jax.jit, static_argnums=0)
    def tell(self, state, genomes, fitness):
        """``Strategy.tell``; ``fitness`` is (pop_size,) or (pop_size, n_modules).

        With per-module fitness, module m's individual in organism j is credited
        ``fitness[j, m]`` and the organism's fitness (metrics, best-so-far) is the
        mean over its modules (non-finite if any module's is).
        """
        shape = (self.pop_size, self.genome_size)
        if genomes.shape != shape:
            raise ValueError(f"genomes must have shape {shape}, got {genomes.shape}")
        fitness = jnp.asarray(fitness, jnp.float32)
        if fitness.shape not in ((self.pop_size,), (self.pop_size, self.n_modules)):
            raise ValueError(
                f"fitness must have shape ({self.pop_size},) or "
                f"({self.pop_size}, {self.n_modules}), got {fitness.shape}"
            )
        genomes = genomes.astype(self.dtype)
        organism = fitness if fitness.ndim == 1 else jnp.mean(fitness, axis=1)
        valid, finite_genome, update_genomes = self.screen(genomes, organism)
        clean = jnp.where(valid, organism, WORST_FITNESS)
        metrics = fitness_metrics(clean, valid)
        per_module = jnp.where(is_valid_fitness(fitness), fitness, WORST_FITNESS)
        ok = finite_genome if per_module.ndim == 1 else finite_genome[:, None]
        per_module = jnp.where(ok, per_module, WORST_FITNESS)
        new = self._tell(state, update_genomes, per_module, valid)
        return record_best(state, new, genomes, clean, metrics)


def _register() -> None:
    from jaxevo import strategies

    if "per-module" not in strategies.REGISTRY:
        strategies.register(
            "per-module",
            PerModule,
            pop_size=10,
            summary="one population per module (paper 003), any base strategy",
            example=dict(pop_size=8, genome_size=6, n_modules=2, base="ga"),
        )


_register()

__all__ = ["PAIRINGS", "PerModule", "PerModuleParams", "PerModuleState"]
