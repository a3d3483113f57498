"""Novelty search (Lehman & Stanley 2011) over any jaxevo strategy, by default the GA.

Each told individual's novelty is the mean Euclidean distance of its behaviour
descriptor to its ``k`` nearest neighbours among the other valid individuals of the
batch and the filled slots of a bounded novelty archive (``archive.knn_novelty``). The
base strategy (``base``, default ``"ga"`` with its selection / crossover / mutation
options in ``base_options``; ``"ens3"`` / ``"eant"`` for graph genomes) is told a score
instead of the task fitness:

- ``combine="novelty"``: the novelty alone (pure novelty search);
- ``combine="weighted"``: ``novelty_weight * novelty + (1 - novelty_weight) * fitness``
  (a linear blend as in Cuccu & Gomez 2011; the two scales differ, so choose the weight
  for the task's fitness range).

The novelty archive is a ring buffer of ``archive_size`` descriptors (when full, the
oldest entry is overwritten). ``archive_add="threshold"``: an individual enters if its
novelty exceeds the threshold, which starts at ``params.add_threshold`` and stays
there; ``archive_add="dynamic"``: the same with Lehman & Stanley's adjustment of the
threshold after each generation (as in their novelty-search code): after
``lower_after`` generations in a row with no entry it is multiplied by
``params.lower_factor`` (0.95; never below ``params.threshold_floor``), and after a
generation with at least ``raise_at`` entries by ``params.raise_factor`` (1.2);
``archive_add="random"``: each valid individual enters with probability
``params.add_rate`` (Lehman & Stanley 2011's alternative, as in Gomes et al. 2015).
Invalid individuals (non-finite fitness, gene or descriptor) score -inf and never enter.

``tell(state, genomes, fitness, descriptors=...)`` returns the standard metrics (on the
task fitness) plus ``novelty_mean`` / ``novelty_max`` (over valid individuals) and
``archive_size`` (filled archive slots) and ``novelty_threshold`` (the threshold the
next generation meets). Importing this module registers ``"novelty"``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.strategies import archive as arc
from jaxevo.strategies.base import GENOME_KINDS, Strategy, StrategyState
from jaxevo.strategies.map_elites import DescriptorTell, hashable_options
from jaxevo.types import WORST_FITNESS

COMBINES = ("novelty", "weighted")
ARCHIVE_ADDS = ("threshold", "dynamic", "random")


@struct.dataclass
class NoveltyParams:
    novelty_weight: jax.Array  # weight of novelty in combine="weighted"
    add_threshold: jax.Array  # novelty above which an individual enters the archive
    add_rate: jax.Array  # archive_add="random": probability of entering
    threshold_floor: jax.Array  # "dynamic": the threshold never falls below this
    lower_factor: jax.Array  # "dynamic": factor after lower_after empty generations
    raise_factor: jax.Array  # "dynamic": factor after a generation of >= raise_at
    base: Any  # the base strategy's params


@struct.dataclass
class NoveltyState(StrategyState):
    base: Any  # the base strategy's state
    archive: jax.Array  # (A, n_descriptors) float32 descriptors
    filled: jax.Array  # (A,) bool
    pointer: jax.Array  # int32, next ring slot
    threshold: jax.Array  # float32, the novelty an individual must exceed to enter
    idle: jax.Array  # int32, generations in a row without an entry ("dynamic")
    rng: jax.Array  # key for archive_add="random" (set by ask)


@dataclasses.dataclass(frozen=True)
class NoveltySearch(DescriptorTell):
    """Novelty search over a base strategy (see the module docstring).

    Static options: n_descriptors, k, archive_size, archive_add, lower_after,
    raise_at, combine, base, base_options, genome_kind.
    """

    n_descriptors: int = 2
    k: int = 15
    archive_size: int = 256
    archive_add: str = "threshold"
    lower_after: int = 10
    raise_at: int = 4
    combine: str = "novelty"
    base: str = "ga"
    base_options: Any = ()
    genome_kind: str = "real"

    accepts_descriptors = True

    def __post_init__(self) -> None:
        if self.genome_kind not in GENOME_KINDS:
            raise ValueError(
                f"unknown genome_kind {self.genome_kind!r}; valid: "
                f"{', '.join(GENOME_KINDS)}"
            )
        object.__setattr__(
            self, "base_options", hashable_options(self.base_options, "base_options")
        )
        super().__post_init__()

    def _validate(self) -> None:
        from jaxevo import strategies

        for name, low in (
            ("n_descriptors", 1),
            ("k", 1),
            ("archive_size", 1),
            ("lower_after", 1),
            ("raise_at", 1),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an int, got {value!r}")
            if value < low:
                raise ValueError(f"{name} must be >= {low}, got {value}")
        for name, valid in (("archive_add", ARCHIVE_ADDS), ("combine", COMBINES)):
            if getattr(self, name) not in valid:
                raise ValueError(
                    f"unknown {name} {getattr(self, name)!r}; valid: {', '.join(valid)}"
                )
        if self.base not in strategies.REGISTRY:
            raise ValueError(
                f"unknown base {self.base!r}; valid: {', '.join(strategies.names())}"
            )
        cls = strategies.REGISTRY[self.base].cls
        if cls.accepts_descriptors or cls.accepts_objectives:
            raise ValueError(f"base {self.base!r} must be a single-objective strategy")
        options = dict(self.base_options)
        for name in ("low", "high", "genome_kind"):
            if name in options:
                raise ValueError(
                    f"base_options must not set {name!r}: give it to novelty itself"
                )
        if self.genome_kind == "real":
            options.update(low=self.low, high=self.high)
        if "genome_kind" in strategies.options(self.base):
            options["genome_kind"] = self.genome_kind
        inner = strategies.make(
            self.base, pop_size=self.pop_size, genome_size=self.genome_size, **options
        )
        if inner.genome_kind != self.genome_kind:
            raise ValueError(
                f"base {self.base!r} evolves {inner.genome_kind} genomes, not "
                f"{self.genome_kind}; set genome_kind={inner.genome_kind!r}"
            )
        object.__setattr__(self, "_base", inner)

    @property
    def base_strategy(self) -> Strategy:
        """The strategy that evolves the population."""
        return self._base

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 64

    def default_params(self) -> NoveltyParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return NoveltyParams(
            novelty_weight=f(0.5),
            add_threshold=f(0.1),
            add_rate=f(0.05),
            threshold_floor=f(0.01),
            lower_factor=f(0.95),
            raise_factor=f(1.2),
            base=self._base_defaults(),
        )

    def _base_defaults(self) -> Any:
        """The base strategy's default params; for the GA a stronger mutation (every
        real gene mutated with sigma 0.1, or 1/D per bit) so that a population cannot
        collapse onto one behaviour (the GA default mutates 2 % of the genes)."""
        params = self._base.default_params()
        if self.base == "ga":
            rate = 1.0 if self.genome_kind == "real" else 1.0 / self.genome_size
            params = params.replace(mutation_rate=jnp.asarray(rate, jnp.float32))
        return params

    def _param_ranges(self):
        return {
            "novelty_weight": (0.0, 1.0),
            "add_threshold": (0.0, float("inf")),
            "add_rate": (0.0, 1.0),
            "threshold_floor": (0.0, float("inf")),
            "lower_factor": (0.0, 1.0),
            "raise_factor": (1.0, float("inf")),
        }

    def check_params(self, params: Any) -> None:
        super().check_params(params)
        self._base.check_params(params.base)

    def export_archive(self, states: Any) -> dict[str, np.ndarray]:
        """The novelty archives of (batched) states for ``archive.npz``."""
        return {
            "kind": np.asarray("novelty"),
            "descriptors": np.asarray(jax.device_get(states.archive)),
            "filled": np.asarray(jax.device_get(states.filled)),
        }

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        k_base, k_rng = jax.random.split(key)
        base = self._base.init(
            k_base,
            params.base,
            init_genome=init_genome,
            init_population=init_population
            if self._base.accepts_init_population
            else None,
        )
        return NoveltyState(
            **self._base_state(params, base.best_genome),
            base=base,
            archive=jnp.zeros((self.archive_size, self.n_descriptors), jnp.float32),
            filled=jnp.zeros((self.archive_size,), bool),
            pointer=jnp.zeros((), jnp.int32),
            threshold=jnp.asarray(params.add_threshold, jnp.float32),
            idle=jnp.zeros((), jnp.int32),
            rng=k_rng,
        )

    def _ask(self, key, state):
        k_base, k_rng = jax.random.split(key)
        genomes, base = self._base.ask(k_base, state.base)
        return genomes, state.replace(base=base, rng=k_rng)

    def _tell_aux(self, state, genomes, clean, valid, descriptors, objectives):
        del objectives
        p = state.params
        novelty = arc.knn_novelty(
            descriptors, valid, state.archive, state.filled, self.k
        )
        if self.combine == "novelty":
            score = novelty
        else:
            score = p.novelty_weight * novelty + (1.0 - p.novelty_weight) * clean
        score = jnp.where(valid, score, WORST_FITNESS)
        base, _ = self._base.tell(state.base, genomes, score)
        if self.archive_add == "random":
            add = valid & (jax.random.uniform(state.rng, (self.pop_size,)) < p.add_rate)
        else:
            add = valid & (novelty > state.threshold)
        archive, filled, pointer = arc.ring_add(
            state.archive, state.filled, state.pointer, descriptors, add
        )
        threshold, idle = state.threshold, state.idle
        if self.archive_add == "dynamic":
            threshold, idle = self._adjust_threshold(p, threshold, idle, add)
        any_valid = jnp.any(valid)
        n_valid = jnp.maximum(jnp.sum(valid), 1).astype(jnp.float32)
        metrics = {
            "novelty_mean": jnp.where(
                any_valid, jnp.sum(jnp.where(valid, novelty, 0.0)) / n_valid, 0.0
            ),
            "novelty_max": jnp.max(jnp.where(valid, novelty, 0.0)),
            "archive_size": jnp.sum(filled).astype(jnp.float32),
            "novelty_threshold": threshold,
        }
        new = state.replace(
            base=base,
            archive=archive,
            filled=filled,
            pointer=pointer,
            threshold=threshold,
            idle=idle,
        )
        return new, metrics

    def _adjust_threshold(self, p, threshold, idle, add):
        """Lehman & Stanley's rule: lower the threshold after ``lower_after`` empty
        generations in a row (then count again), raise it after a generation with at
        least ``raise_at`` entries."""
        entries = jnp.sum(add)
        idle = jnp.where(entries == 0, idle + 1, 0)
        lower = idle >= self.lower_after
        threshold = jnp.where(
            lower, jnp.maximum(threshold * p.lower_factor, p.threshold_floor), threshold
        )
        idle = jnp.where(lower, 0, idle)
        threshold = jnp.where(
            entries >= self.raise_at, threshold * p.raise_factor, threshold
        )
        return threshold.astype(jnp.float32), idle.astype(jnp.int32)


def _register() -> None:
    from jaxevo import strategies

    if "novelty" not in strategies.REGISTRY:
        strategies.register(
            "novelty",
            NoveltySearch,
            pop_size=64,
            summary="novelty search (Lehman & Stanley 2011) over the GA / any strategy",
            example=dict(pop_size=8, genome_size=6, k=3, archive_size=16),
        )


_register()

__all__ = ["ARCHIVE_ADDS", "COMBINES", "NoveltyParams", "NoveltySearch", "NoveltyState"]
