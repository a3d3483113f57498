"""Any evosax strategy (Lange 2022, "evosax: JAX-based Evolution Strategies",
arXiv:2212.04180; evosax >= 0.2 API) behind the jaxevo ask/tell contract.

evosax minimises: the adapter negates the fitness, and replaces invalid (non-finite)
values by a finite value worse than every valid one, so evosax algorithms that use raw
fitness values stay finite. evosax's ``tell`` takes a key: the adapter keeps the one it
is given by the preceding ``ask``. Distribution-based algorithms start from
``init_genome`` (or the midpoint of the bounds); population-based ones from
``init_population`` (or a uniform / standard-normal population) with unknown (+inf, i.e.
worst) fitness, as evosax's own ``_init`` does. evosax is an optional dependency
(``pip install evosax`` or ``pip install jaxevo[refs]``); it is imported only when an
adapter is built.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.numerics import full_precision
from jaxevo.strategies.base import Strategy, StrategyState


def import_evosax() -> Any:
    """The evosax package, or an ImportError that says how to install it."""
    try:
        import evosax
        from evosax.algorithms import algorithms  # noqa: F401
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the evosax adapter needs evosax >= 0.2: pip install evosax "
            "(or pip install 'jaxevo[refs]')"
        ) from err
    return evosax


def evosax_algorithm_names() -> list[str]:
    """Names of the algorithms of the installed evosax (e.g. "CMA_ES", "Open_ES")."""
    import_evosax()
    from evosax.algorithms import algorithms

    return sorted(algorithms)


@struct.dataclass
class EvosaxParams:
    inner: Any  # the evosax algorithm's own params


@struct.dataclass
class EvosaxState(StrategyState):
    inner: Any  # the evosax algorithm's own state
    tell_key: jax.Array  # key given to the last ask, used by evosax's tell


@dataclasses.dataclass(frozen=True)
class EvosaxStrategy(Strategy):
    """Adapter. Options: ``algorithm`` (evosax class name), ``algorithm_options``
    (keyword arguments for its constructor, e.g. ``{"optimizer": optax.adam(1e-2)}``)."""

    algorithm: str = "CMA_ES"
    algorithm_options: Any = ()
    _algo: Any = dataclasses.field(default=None, compare=False, hash=False, repr=False)

    def _validate(self) -> None:
        names = evosax_algorithm_names()
        if self.algorithm not in names:
            raise ValueError(
                f"unknown evosax algorithm {self.algorithm!r}; valid: {', '.join(names)}"
            )
        options = self.algorithm_options
        if isinstance(options, dict):
            options = tuple(sorted(options.items()))
        try:
            options = tuple((str(k), v) for k, v in options)
            hash(options)
        except (TypeError, ValueError) as err:
            raise ValueError(
                "algorithm_options must be a dict of hashable values "
                "(keyword arguments of the evosax constructor)"
            ) from err
        object.__setattr__(self, "algorithm_options", options)
        from evosax.algorithms import algorithms

        cls = algorithms[self.algorithm]
        try:
            algo = cls(
                population_size=self.pop_size,
                solution=jnp.zeros((self.genome_size,), jnp.float32),
                **dict(options),
            )
        except (TypeError, AssertionError) as err:
            raise ValueError(
                f"evosax {self.algorithm} rejected the options: {err}"
            ) from err
        object.__setattr__(self, "_algo", algo)

    @property
    def population_based(self) -> bool:
        """True for evosax's population-based algorithms (GAs, DE, PSO...)."""
        from evosax.algorithms.population_based.base import PopulationBasedAlgorithm

        return isinstance(self._algo, PopulationBasedAlgorithm)

    @property
    def accepts_init_population(self) -> bool:
        return self.population_based

    def default_params(self) -> EvosaxParams:
        return EvosaxParams(inner=self._algo.default_params)

    def _init(self, key, params, init_genome, init_population):
        k_init, k_pop, k_tell = jax.random.split(key, 3)
        if self.population_based:
            if init_population is None:
                low, high = self.bounds()
                finite = jnp.isfinite(low) & jnp.isfinite(high)
                shape = (self.pop_size, self.genome_size)
                k_u, k_n = jax.random.split(k_pop)
                u = low + jax.random.uniform(k_u, shape) * jnp.where(
                    finite, high - low, 1.0
                )
                n = jax.random.normal(k_n, shape)
                init_population = jnp.where(finite, u, jnp.clip(n, low, high))
                if init_genome is not None:
                    init_population = init_population.at[0].set(init_genome)
            fitness = jnp.full((self.pop_size,), jnp.inf, jnp.float32)
            with full_precision():
                inner = self._algo.init(k_init, init_population, fitness, params.inner)
            start = init_population[0]
        else:
            start = self.default_mean() if init_genome is None else init_genome
            with full_precision():
                inner = self._algo.init(k_init, start, params.inner)
        return EvosaxState(
            **self._base_state(params, start), inner=inner, tell_key=k_tell
        )

    def _ask(self, key, state):
        k_ask, k_tell = jax.random.split(key)
        with full_precision():
            genomes, inner = self._algo.ask(k_ask, state.inner, state.params.inner)
        genomes = self.clip(jnp.asarray(genomes, jnp.float32))
        return genomes, state.replace(inner=inner, tell_key=k_tell)

    def _tell(self, state, genomes, fitness, valid):
        neg = jnp.where(valid, -fitness, 0.0)
        hi = jnp.max(jnp.where(valid, neg, -jnp.inf))
        lo = jnp.min(jnp.where(valid, neg, jnp.inf))
        worst = jnp.where(jnp.any(valid), hi + jnp.maximum(hi - lo, 1.0), 0.0)
        minimised = jnp.where(valid, neg, worst)
        with full_precision():
            inner, _ = self._algo.tell(
                state.tell_key, genomes, minimised, state.inner, state.params.inner
            )
        return state.replace(inner=inner)
