"""Two strategies evolving two co-evolving populations, with a hall of fame each.

``Pair`` holds the strategies of the two populations of a competitive co-evolution
(Floreano & Nolfi 1997; ``jaxevo.tasks.coevolution``) and a hall of fame per population:
a ring buffer of the best individual of each of its last ``hall_of_fame`` generations
(Rosin & Belew 1997), from which opponents of the other population may be drawn. Its
``ask`` / ``tell`` step both strategies::

    (genomes_a, genomes_b), state = pair.ask(key, state)
    state, (metrics_a, metrics_b) = pair.tell(state, genomes_a, fitness_a,
                                              genomes_b, fitness_b)

``tell`` then writes each population's best valid individual of the generation into its
hall (no entry in a generation where none is valid). Params are the two strategies'
params keyed by population name (``strategy.<name>.<field>`` on the command line).
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.strategies.base import Strategy
from jaxevo.types import PRNGKey, clean_fitness


@struct.dataclass
class PairState:
    """Both strategy states and both halls of fame.

    Attributes:
        a, b: the two strategies' states.
        hall_a, hall_b: (hall_of_fame, genome_size) best individuals of past
            generations, ring buffers (row ``count % hall_of_fame`` is written next).
        count_a, count_b: int32, entries ever written into each hall.
    """

    a: Any
    b: Any
    hall_a: jax.Array
    hall_b: jax.Array
    count_a: jax.Array
    count_b: jax.Array

    @property
    def best_genome(self) -> jax.Array:
        """Both best-so-far genomes concatenated (first population first)."""
        return jnp.concatenate(
            [self.a.best_genome, self.b.best_genome.astype(self.a.best_genome.dtype)],
            axis=-1,
        )

    @property
    def best_fitness(self) -> jax.Array:
        """The first population's best-so-far fitness."""
        return self.a.best_fitness


@dataclasses.dataclass(frozen=True)
class Pair:
    """The strategies of two co-evolving populations.

    Attributes:
        a, b: the first and the second population's strategy (same pop_size).
        names: the populations' names (keys of the params).
        hall_of_fame: rows of each hall of fame (>= 1).
    """

    a: Strategy
    b: Strategy
    names: tuple[str, str] = ("a", "b")
    hall_of_fame: int = 10

    #: matches credit each individual its mean score: no per-module credit,
    #: descriptors or objectives are read (the runner gathers none of them).
    accepts_module_fitness: ClassVar[bool] = False
    accepts_descriptors: ClassVar[bool] = False
    accepts_objectives: ClassVar[bool] = False

    def __post_init__(self) -> None:
        if self.a.pop_size != self.b.pop_size:
            raise ValueError(
                f"both populations need the same pop_size, got {self.a.pop_size} and "
                f"{self.b.pop_size}"
            )
        if self.a.genome_kind != self.b.genome_kind:
            raise ValueError("both populations need the same genome kind")
        h = self.hall_of_fame
        if isinstance(h, bool) or not isinstance(h, int) or h < 1:
            raise ValueError(f"hall_of_fame must be an int >= 1, got {h!r}")

    @property
    def pop_size(self) -> int:
        return self.a.pop_size

    @property
    def genome_kind(self) -> str:
        return self.a.genome_kind

    @property
    def dtype(self) -> jnp.dtype:
        return self.a.dtype

    @property
    def genome_size(self) -> int:
        """Both genomes concatenated."""
        return self.a.genome_size + self.b.genome_size

    def default_params(self) -> dict[str, Any]:
        """Each strategy's default params, keyed by population name."""
        return {
            self.names[0]: self.a.default_params(),
            self.names[1]: self.b.default_params(),
        }

    def check_params(self, params: dict[str, Any]) -> None:
        """Each strategy's range checks on its own params."""
        for strategy, name in zip((self.a, self.b), self.names, strict=True):
            for method in ("check_params", "validate_params"):
                validate = getattr(strategy, method, None)
                if callable(validate):
                    validate(params[name])

    def init(self, key: PRNGKey, params: dict[str, Any] | None = None) -> PairState:
        """Both strategies' initial states and empty halls of fame."""
        params = self.default_params() if params is None else params
        k_a, k_b = jax.random.split(key)
        a = self.a.init(k_a, params[self.names[0]])
        b = self.b.init(k_b, params[self.names[1]])
        h = self.hall_of_fame
        return PairState(
            a=a,
            b=b,
            hall_a=jnp.zeros((h, self.a.genome_size), self.a.dtype),
            hall_b=jnp.zeros((h, self.b.genome_size), self.b.dtype),
            count_a=jnp.zeros((), jnp.int32),
            count_b=jnp.zeros((), jnp.int32),
        )

    @partial(jax.jit, static_argnums=0)
    def ask(self, key: PRNGKey, state: PairState):
        """((genomes_a, genomes_b), state): both populations to evaluate."""
        k_a, k_b = jax.random.split(key)
        genomes_a, a = self.a.ask(k_a, state.a)
        genomes_b, b = self.b.ask(k_b, state.b)
        return (genomes_a, genomes_b), state.replace(a=a, b=b)

    @partial(jax.jit, static_argnums=0)
    def tell(self, state: PairState, genomes_a, fitness_a, genomes_b, fitness_b):
        """Tell both strategies and add each generation's best to its hall of fame.

        Returns:
            (state, (metrics_a, metrics_b)), each as ``Strategy.tell`` returns them.
        """
        a, metrics_a = self.a.tell(state.a, genomes_a, fitness_a)
        b, metrics_b = self.b.tell(state.b, genomes_b, fitness_b)
        hall_a, count_a = _push(state.hall_a, state.count_a, genomes_a, fitness_a)
        hall_b, count_b = _push(state.hall_b, state.count_b, genomes_b, fitness_b)
        state = state.replace(
            a=a, b=b, hall_a=hall_a, hall_b=hall_b, count_a=count_a, count_b=count_b
        )
        return state, (metrics_a, metrics_b)


def _push(hall, count, genomes, fitness):
    """Write the generation's best valid genome into row ``count % len(hall)``."""
    clean = clean_fitness(jnp.asarray(fitness, jnp.float32))
    if jnp.issubdtype(genomes.dtype, jnp.inexact):
        clean = jnp.where(jnp.all(jnp.isfinite(genomes), axis=-1), clean, -jnp.inf)
    best = jnp.argmax(clean)
    ok = jnp.isfinite(clean[best])
    row = count % hall.shape[0]
    written = hall.at[row].set(genomes[best].astype(hall.dtype))
    return jnp.where(ok, written, hall), count + ok.astype(jnp.int32)
