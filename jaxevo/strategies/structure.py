"""Structure evolution on padded masked graph genomes: ENS3 and EANT-style strategies.

Two algorithms that evolve topology and weights together, on flat genome vectors
(``jaxevo.genome.graph_to_vector``, length ``2 M^2 + 13 M``) so that the runner stays
generic: ``ask`` returns ``(pop_size, genome_size)`` float32 vectors, ``tell`` decodes
them (``vector_to_graph``), selects, varies (``jaxevo.genome.mutation``) and encodes
the next population.

- ``"ens3"`` (paper 000, the ENS3 paper, section 2):
  ``p(t+1) = S E V p(t)``. Continuous variation: every offspring goes through the
  per-neuron / per-connection structural operator and the parametric one each
  generation. Selection S is differential survival: the number of copies an individual
  passes on depends on its fitness, here expected copies
  ``c_i = P w_i / sum_j w_j`` with ``w_i = ((f_i - f_min) / (f_max - f_min))^pressure``
  realised by stochastic universal sampling (each individual gets ``floor(c_i)`` or
  ``ceil(c_i)`` copies; the paper's variable population size, ~50 on average, becomes a
  fixed ``P``). ``n_elites`` best pass on one unvaried copy.
- ``"eant"`` (paper 003, the SNN-CPG organisms thesis, ch. 2.2.2, 3.1.5, tables 4.1-4.2;
  Kassahun & Sommer 2005): exploitation / exploration schedule, ``exploitation_steps``
  (k) generations of parametric mutation, then one structural mutation of
  ``n_events`` EANT events instead (generations k, 2k, ... are structurally mutated);
  selection ELITISM (the best ``elite_fraction`` copied over the worst, then every
  individual mutated) or ELITISM-AND-REMAIN (the copies are not structurally mutated:
  they get the parametric mutation in structural generations too). The start
  population is a minimal genome with ``n_initial`` structural mutations each.

Both accept the selection of the other (``selection`` option) and share:

- size costs (ENS3's "cost terms for neurons and connections"): selection ranks
  ``f - cost_on * (neuron_cost * hidden + connection_cost * links)`` with
  ``cost_on`` 0 before ``cost_start``, 1 from it and ``cost_raise_factor`` from
  ``cost_raise_start`` on (ENS3 raised its costs in steps; < 0: no second step); the
  logged fitness stays the task's, and ``strategy_*`` metrics log network sizes;
- module expansion: ``start="seed"`` seeds the population from one genome (the
  ``init_genome`` of ``init`` or ``params.seed_genome``): one exact copy, the others
  with ``n_initial`` structural mutations; ``freeze`` locks the seed's structure
  (``"structure"``) or also its weights and neuron parameters (``"all"``);
- module fusion: ``params.link_allowed`` / ``params.hidden_allowed`` say where new
  links and neurons may appear (e.g. only between two frozen modules).

Importing this module registers ``"ens3"`` and ``"eant"`` in ``jaxevo.strategies``.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.genome import GraphSpec, graph_vector_size, vector_to_graph
from jaxevo.genome import mutation as mut
from jaxevo.strategies import operators as ops
from jaxevo.strategies.base import Strategy, StrategyState, descending_order

VARIATIONS = ("ens3", "eant")
SELECTIONS = ("ens3", "elitism", "elitism_remain")
STARTS = ("minimal", "empty", "seed")


@struct.dataclass
class StructureParams:
    """Tunable numbers: mutation rates, selection, schedule, size costs, seeding."""

    rates: mut.MutationRates
    n_initial: jax.Array  # int32, structural mutations of each start genome
    exploitation_steps: jax.Array  # int32 k: every k-th generation is structural (EANT)
    elite_fraction: jax.Array  # ELITISM share copied over the worst
    n_elites: jax.Array  # int32, best passed on unvaried
    selection_pressure: jax.Array  # ENS3 exponent of the normalised fitness
    neuron_cost: jax.Array  # per live hidden neuron
    connection_cost: jax.Array  # per acting link
    cost_start: jax.Array  # int32, generation from which the costs apply
    cost_raise_start: jax.Array  # int32, generation of the second step (< 0: none)
    cost_raise_factor: jax.Array  # the costs' multiplier from cost_raise_start on
    seed_genome: jax.Array  # (genome_size,) used when start == "seed"
    link_allowed: jax.Array  # (M, M) bool, where new links may appear
    hidden_allowed: jax.Array  # (M,) bool, hidden slots that may become neurons


@struct.dataclass
class StructureState(StrategyState):
    population: jax.Array  # (P, D) flat genomes to evaluate next
    is_elite_copy: jax.Array  # (P,) bool, protected from structural mutation
    constraints: mut.Constraints  # locks derived from the seed and params
    rng: jax.Array  # key of the next tell's variation (set by ask)


def _tuple(value: Any) -> tuple:
    if isinstance(value, str):
        return (value,)
    return tuple(value)


@dataclasses.dataclass(frozen=True)
class StructureStrategy(Strategy):
    """ENS3 / EANT structure evolution over flat graph-genome vectors.

    Static options (JSON-friendly, so a run's config.json records them):
        max_nodes, n_inputs, n_outputs, has_bias: the ``GraphSpec``;
        ``genome_size`` must equal ``graph_vector_size`` of it.
        variation: ``"ens3"`` (continuous) or ``"eant"`` (k parametric, 1 structural).
        selection: ``"ens3"``, ``"elitism"`` or ``"elitism_remain"``.
        start: ``"minimal"``, ``"empty"`` or ``"seed"``.
        freeze: ``"none"``, ``"structure"`` or ``"all"`` (with ``start="seed"``).
        weight_low, weight_high, init_weight, bias_low, bias_high: ranges.
        node_genes: evolvable node fields as text, e.g. ``("tau:1:70", "rule=0,1,2,3")``.
        izh_presets: mutate Izhikevich (a, b, c, d) by drawing presets.
        log_sizes: add the network-size metrics to ``tell`` (the runner logs them as
            ``strategy_*`` columns); False gives only the standard five.
    """

    max_nodes: int = 16
    n_inputs: int = 1
    n_outputs: int = 1
    has_bias: bool = False
    variation: str = "ens3"
    selection: str = "ens3"
    start: str = "minimal"
    freeze: str = "none"
    weight_low: float = -5.0
    weight_high: float = 5.0
    init_weight: float = 1.0
    bias_low: float = -1.0
    bias_high: float = 1.0
    node_genes: tuple = ()
    izh_presets: bool = False
    log_sizes: bool = True

    skip_update_if_all_invalid = False
    guard_non_finite = False

    def _validate(self) -> None:
        for name, valid in (
            ("variation", VARIATIONS),
            ("selection", SELECTIONS),
            ("start", STARTS),
            ("freeze", mut.FREEZE_MODES),
        ):
            if getattr(self, name) not in valid:
                raise ValueError(
                    f"unknown {name} {getattr(self, name)!r}; valid: {', '.join(valid)}"
                )
        if self.freeze != "none" and self.start != "seed":
            raise ValueError(
                f"freeze={self.freeze!r} locks a seed genome: use start='seed'"
            )
        object.__setattr__(self, "node_genes", _tuple(self.node_genes))
        spec = self.spec  # GraphSpec validates the sizes
        expected = graph_vector_size(spec)
        if self.genome_size != expected:
            raise ValueError(
                f"genome_size={self.genome_size} does not match the graph layout "
                f"(max_nodes={self.max_nodes}, n_inputs={self.n_inputs}, "
                f"n_outputs={self.n_outputs}, has_bias={self.has_bias}): use "
                f"genome_size={expected} (graph_vector_size)"
            )
        _ = self.mutation_config  # validates the ranges and node genes

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 100

    @property
    def spec(self) -> GraphSpec:
        """The static graph layout of the genomes."""
        return GraphSpec(
            max_nodes=self.max_nodes,
            n_inputs=self.n_inputs,
            n_outputs=self.n_outputs,
            has_bias=self.has_bias,
        )

    @property
    def mutation_config(self) -> mut.MutationConfig:
        """The static mutation settings built from the options."""
        return mut.MutationConfig(
            spec=self.spec,
            weight_range=(self.weight_low, self.weight_high),
            init_weight=self.init_weight,
            bias_range=(self.bias_low, self.bias_high),
            node_genes=self.node_genes,
            izh_presets=self.izh_presets,
        )

    def default_params(self) -> StructureParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        i = lambda v: jnp.asarray(v, jnp.int32)  # noqa: E731
        m = self.max_nodes
        return StructureParams(
            rates=mut.default_rates(),
            n_initial=i(10 if self.variation == "eant" else 0),
            exploitation_steps=i(10),
            elite_fraction=f(0.2),
            n_elites=i(1 if self.selection == "ens3" else 0),
            selection_pressure=f(2.0),
            neuron_cost=f(0.0),
            connection_cost=f(0.0),
            cost_start=i(0),
            cost_raise_start=i(-1),
            cost_raise_factor=f(2.0),
            seed_genome=jnp.zeros((self.genome_size,), jnp.float32),
            link_allowed=jnp.ones((m, m), bool),
            hidden_allowed=jnp.ones((m,), bool),
        )

    def _param_ranges(self):
        probs = {f"rates.{n}": (0.0, 1.0) for n in mut.PROBABILITY_FIELDS}
        return {
            "elite_fraction": (0.0, 0.5),
            "n_elites": (0, self.pop_size),
            "selection_pressure": (0.0, 100.0),
            "n_initial": (0, 10_000),
            "exploitation_steps": (1, 1_000_000),
            **probs,
            "rates.n_events": (0, 10_000),
            "rates.sigma_weight": (0.0, float("inf")),
            "rates.sigma_bias": (0.0, float("inf")),
            "rates.sigma_node": (0.0, float("inf")),
            "cost_raise_factor": (0.0, float("inf")),
        }

    def check_params(self, params: Any) -> None:
        """Raise ValueError if a concrete param is outside its range (dotted names)."""
        for name, (lo, hi) in self._param_ranges().items():
            value = params
            for part in name.split("."):
                value = getattr(value, part)
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (jax.errors.TracerArrayConversionError, TypeError):
                continue
            except jax.errors.ConcretizationTypeError:
                continue
            if np.any(np.isnan(arr)) or not np.all((arr >= lo) & (arr <= hi)):
                raise ValueError(
                    f"{self.name} param {name}={arr.tolist()} is outside [{lo}, {hi}]"
                )
        m = self.max_nodes
        for name, shape in (
            ("seed_genome", (self.genome_size,)),
            ("link_allowed", (m, m)),
            ("hidden_allowed", (m,)),
        ):
            if np.shape(getattr(params, name)) != shape:
                raise ValueError(
                    f"{self.name} param {name} must have shape {shape}, "
                    f"got {np.shape(getattr(params, name))}"
                )

    # ----------------------------------------------------------------- helpers
    def decode(self, vector: jax.Array) -> mut.Packed:
        """One flat genome -> the packed genome the operators work on."""
        return mut.from_vector(self.spec, vector)

    def encode(self, p: mut.Packed) -> jax.Array:
        """One packed genome -> flat float32 vector."""
        return mut.to_vector(p)

    def graph(self, vector: jax.Array):
        """One flat genome -> ``GraphGenome`` (for decoding into a net)."""
        return vector_to_graph(self.spec, vector)

    def sizes(self, genomes: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(hidden neurons (P,), acting links (P,)) of flat genomes, int32."""
        cfg = self.mutation_config
        return jax.vmap(lambda v: mut.packed_sizes(cfg, self.decode(v)))(genomes)

    def _base_constraints(self, params: StructureParams) -> mut.Constraints:
        return mut.free_constraints(self.spec).replace(
            link_allowed=jnp.asarray(params.link_allowed, bool),
            hidden_allowed=jnp.asarray(params.hidden_allowed, bool),
        )

    def is_structural(self, generation: jax.Array, params: StructureParams):
        """True where the variation after ``generation`` is structural (EANT)."""
        if self.variation == "ens3":
            return jnp.asarray(True)
        k = jnp.maximum(params.exploitation_steps, 1)
        return (generation + 1) % k == 0

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        k_pop, k_rng = jax.random.split(key)
        cfg, rates = self.mutation_config, params.rates
        constraints = self._base_constraints(params)
        shape = (self.pop_size, self.genome_size)
        if init_population is not None:
            population = init_population.astype(jnp.float32)
        elif self.start == "seed":
            seed_vec = params.seed_genome if init_genome is None else init_genome
            seed = mut.prune_packed(
                cfg, self.decode(jnp.asarray(seed_vec, jnp.float32))
            )
            constraints = mut.freeze(cfg, seed, self.freeze, constraints)

            def one(k):
                return self.encode(
                    mut.eant_structural(
                        k, cfg, seed, rates, constraints, params.n_initial
                    )
                )

            population = jax.vmap(one)(jax.random.split(k_pop, self.pop_size))
            population = population.at[0].set(self.encode(seed))
        else:
            seed_vec = init_genome

            def one(k):
                return self.encode(
                    mut.initial_genome(
                        k,
                        cfg,
                        rates,
                        start=self.start,
                        n_initial=params.n_initial,
                        constraints=constraints,
                        packed=True,
                    )
                )

            population = jax.vmap(one)(jax.random.split(k_pop, self.pop_size))
            if seed_vec is not None:
                population = population.at[0].set(seed_vec.astype(jnp.float32))
        population = population.reshape(shape).astype(jnp.float32)
        return StructureState(
            **self._base_state(params, population[0]),
            population=population,
            is_elite_copy=jnp.zeros((self.pop_size,), bool),
            constraints=constraints,
            rng=k_rng,
        )

    def _ask(self, key, state):
        return state.population, state.replace(rng=key)

    @staticmethod
    def cost_level(generation, params) -> jax.Array:
        """The costs' multiplier at ``generation``: 0 before ``cost_start``, 1 from
        it, ``cost_raise_factor`` from ``cost_raise_start`` on (if >= 0)."""
        on = (generation >= params.cost_start).astype(jnp.float32)
        raised = (params.cost_raise_start >= 0) & (
            generation >= params.cost_raise_start
        )
        return jnp.where(raised, params.cost_raise_factor, on)

    def selection_fitness(
        self, fitness: jax.Array, genomes: jax.Array, generation, params
    ) -> jax.Array:
        """Fitness minus the size costs (``cost_level`` times the costs), -inf stays
        -inf."""
        hidden, links = self.sizes(genomes)
        cost = self.cost_level(generation, params) * (
            params.neuron_cost * hidden.astype(jnp.float32)
            + params.connection_cost * links.astype(jnp.float32)
        )
        return jnp.where(jnp.isfinite(fitness), fitness - cost, fitness)

    def _select(self, key, fitness, valid, params):
        """(parents (P,), protected (P,), exact (P,)) from cleaned fitness."""
        pop = self.pop_size
        order = descending_order(fitness)
        slots = jnp.arange(pop, dtype=jnp.int32)
        if self.selection == "ens3":
            f_max = jnp.max(jnp.where(valid, fitness, -jnp.inf))
            f_min = jnp.min(jnp.where(valid, fitness, jnp.inf))
            span = jnp.where(f_max > f_min, f_max - f_min, 1.0)
            x = jnp.clip((fitness - f_min) / span, 0.0, 1.0)
            w = jnp.where(valid, jnp.power(x, params.selection_pressure), 0.0)
            w = jnp.where(jnp.sum(w) > 0, w, jnp.where(valid, 1.0, 0.0))
            w = jnp.where(jnp.sum(w) > 0, w, 1.0)
            cdf = jnp.cumsum(w / jnp.sum(w))
            u = jax.random.uniform(key, ())
            points = (u + slots.astype(jnp.float32)) / pop
            parents = jnp.searchsorted(cdf, points, side="right").astype(jnp.int32)
            parents = jnp.minimum(parents, pop - 1)
            protected = jnp.zeros((pop,), bool)
        else:
            m = jnp.round(params.elite_fraction * pop).astype(jnp.int32)
            parents, protected = ops.copy_best_over_worst(fitness, m, order=order)
            if self.selection == "elitism":
                protected = jnp.zeros((pop,), bool)
        exact = slots < jnp.clip(params.n_elites, 0, pop)
        parents = jnp.where(exact, order, parents)
        return parents, protected & ~exact, exact

    def _vary(self, keys, g, protected, exact, structural, constraints, params):
        cfg, rates = self.mutation_config, params.rates
        k_s, k_p = keys[0], keys[1]
        if self.variation == "ens3":
            out = mut.parametric(
                k_p,
                cfg,
                mut.ens3_structural(k_s, cfg, g, rates, constraints),
                rates,
                constraints,
            )
        else:
            structured = mut.eant_structural(k_s, cfg, g, rates, constraints)
            tuned = mut.parametric(k_p, cfg, g, rates, constraints)
            use_structure = structural & ~protected
            out = jax.tree.map(
                lambda a, b: jnp.where(use_structure, a, b), structured, tuned
            )
        return jax.tree.map(lambda a, b: jnp.where(exact, a, b), g, out)

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        k_sel, k_var = jax.random.split(state.rng)
        ranked = self.selection_fitness(fitness, genomes, state.generation, p)
        parents, protected, exact = self._select(k_sel, ranked, valid, p)
        graphs = jax.vmap(self.decode)(genomes[parents])
        structural = self.is_structural(state.generation, p)
        keys = jax.random.split(k_var, (self.pop_size, 2))
        children = jax.vmap(self._vary, in_axes=(0, 0, 0, 0, None, None, None))(
            keys, graphs, protected, exact, structural, state.constraints, p
        )
        population = jax.vmap(self.encode)(children)
        return state.replace(population=population, is_elite_copy=protected | exact)

    @partial(jax.jit, static_argnums=0)
    def tell(self, state, genomes, fitness):
        """As ``Strategy.tell``, plus network-size metrics: ``mean_hidden``,
        ``mean_links``, ``best_hidden``, ``best_links`` (of the individual with the best
        task fitness), ``structural`` (1 if this generation's variation was
        structural) and ``cost_on`` (the costs' multiplier: 0 before they apply, 1,
        then ``cost_raise_factor`` once raised)."""
        new, metrics = super().tell(state, genomes, fitness)
        if not self.log_sizes:
            return new, metrics
        hidden, links = self.sizes(genomes.astype(jnp.float32))
        clean = jnp.where(jnp.isfinite(fitness), fitness, -jnp.inf)
        best = jnp.argmax(clean)
        p = state.params
        metrics.update(
            mean_hidden=jnp.mean(hidden.astype(jnp.float32)),
            mean_links=jnp.mean(links.astype(jnp.float32)),
            best_hidden=hidden[best].astype(jnp.float32),
            best_links=links[best].astype(jnp.float32),
            structural=self.is_structural(state.generation, p).astype(jnp.float32),
            cost_on=self.cost_level(state.generation, p),
        )
        return new, metrics


PRESETS = {
    "ens3": (
        dict(variation="ens3", selection="ens3"),
        "ENS3 (paper 000): continuous structural + parametric variation, "
        "fitness-dependent copies, size costs",
    ),
    "eant": (
        dict(variation="eant", selection="elitism_remain"),
        "EANT-style (paper 003): k parametric generations then 1 structural, "
        "ELITISM-AND-REMAIN",
    ),
}


EXAMPLE = dict(
    pop_size=8,
    genome_size=graph_vector_size(GraphSpec(max_nodes=4, n_inputs=2, n_outputs=1)),
    max_nodes=4,
    n_inputs=2,
    n_outputs=1,
    log_sizes=False,
)


def _register() -> None:
    import inspect

    from jaxevo import strategies

    extra = {}
    if "example" in inspect.signature(strategies.register).parameters:
        extra["example"] = EXAMPLE
    for name, (preset, summary) in PRESETS.items():
        if name not in strategies.REGISTRY:
            strategies.register(
                name,
                StructureStrategy,
                preset=preset,
                pop_size=100,
                summary=summary,
                **extra,
            )


_register()

__all__ = [
    "PRESETS",
    "SELECTIONS",
    "STARTS",
    "VARIATIONS",
    "StructureParams",
    "StructureState",
    "StructureStrategy",
]
