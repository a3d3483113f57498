"""Ask/tell evolution on device: GAs with the papers' operators, the ES family, evosax.

Every strategy follows the contract of :mod:`jaxevo.strategies.base`::

    strategy = jaxevo.strategies.make("cmaes", pop_size=16, genome_size=10)
    params = strategy.default_params()
    state = strategy.init(key, params)
    genomes, state = strategy.ask(key, state)
    state, metrics = strategy.tell(state, genomes, fitness)  # fitness maximised

Registered names (``names()``): ``ga`` (generic, composable), ``ga-paper002`` (paper
002's GA on bit strings), ``openes`` (Salimans 2017), ``snes`` (Schaul 2011), ``cmaes``
(Hansen 2016), ``sep-cmaes`` (Ros & Hansen 2008), ``pgpe`` (Sehnke 2010 with ClipUp,
Toklu 2020) and ``evosax`` (any evosax algorithm through an adapter); structure
evolution ``ens3`` / ``eant``; per-module populations ``per-module``; quality-diversity
``map-elites`` / ``cvt-map-elites`` (``jaxevo.strategies.map_elites``), ``novelty``
(``jaxevo.strategies.novelty``) and multi-objective ``nsga2``
(``jaxevo.strategies.nsga2``), whose ``tell`` also takes ``descriptors=`` /
``objectives=``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, NamedTuple

from jaxevo.strategies.base import Strategy, StrategyState
from jaxevo.strategies.cma_es import CMAES, CMAESParams, CMAESState
from jaxevo.strategies.evosax_adapter import EvosaxParams, EvosaxState, EvosaxStrategy
from jaxevo.strategies.ga import GA, GAParams, GAState
from jaxevo.strategies.open_es import OpenES, OpenESParams, OpenESState
from jaxevo.strategies.pgpe import PGPE, PGPEParams, PGPEState
from jaxevo.strategies.sep_cma_es import SepCMAES, SepCMAESParams, SepCMAESState
from jaxevo.strategies.snes import SNES, SNESParams, SNESState


class Entry(NamedTuple):
    """A registered strategy: its class, preset static options, default pop size, a
    one-line summary and ``example``: ``make`` keyword arguments of a small valid
    instance, used by registry-wide tests (None: pop_size=8, genome_size=6)."""

    cls: type[Strategy]
    preset: Mapping[str, Any]
    pop_size: int | None
    summary: str
    example: Mapping[str, Any] | None = None


REGISTRY: dict[str, Entry] = {}


def register(
    name: str,
    cls: type[Strategy],
    *,
    preset: Mapping[str, Any] | None = None,
    pop_size: int | None = None,
    summary: str = "",
    example: Mapping[str, Any] | None = None,
) -> None:
    """Register a strategy class (optionally with preset options) under ``name``.

    ``example``: ``make`` keyword arguments (pop_size, genome_size, options) of a small
    valid instance, for the registry-wide contract tests; give it when the default
    (pop_size=8, genome_size=6) is not a valid configuration.
    """
    if name in REGISTRY:
        raise ValueError(f"strategy {name!r} is already registered")
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise ValueError(f"{cls!r} is not a jaxevo Strategy subclass")
    REGISTRY[name] = Entry(
        cls, dict(preset or {}), pop_size, summary, dict(example) if example else None
    )


def names() -> list[str]:
    """Registered strategy names, sorted."""
    return sorted(REGISTRY)


def options(name: str) -> list[str]:
    """Static options that ``make(name, ...)`` accepts besides pop_size/genome_size."""
    entry = _entry(name)
    return sorted(
        f.name
        for f in dataclasses.fields(entry.cls)
        if f.init
        and not f.name.startswith("_")
        and f.name not in ("pop_size", "genome_size")
    )


def make(
    name: str,
    *,
    pop_size: int | None = None,
    genome_size: int | None = None,
    **opts: Any,
) -> Strategy:
    """Build a registered strategy.

    Args:
        name: one of ``names()``.
        pop_size: individuals per generation (default: the preset's, else the
            strategy's rule, e.g. 4 + 3 ln D for the ES family, 100 for GAs).
        genome_size: genes per individual (required).
        **opts: static options of that strategy (see ``options(name)``).
    """
    entry = _entry(name)
    valid = options(name)
    unknown = sorted(set(opts) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown option(s) {', '.join(unknown)} for strategy {name!r}; "
            f"valid: pop_size, genome_size, {', '.join(valid)}"
        )
    if genome_size is None:
        raise ValueError(f"make({name!r}) needs genome_size=<int >= 1>")
    if pop_size is None:
        pop_size = entry.pop_size or entry.cls.default_pop_size(genome_size)
    return entry.cls(
        pop_size=pop_size, genome_size=genome_size, **{**entry.preset, **opts}
    )


def _entry(name: str) -> Entry:
    if name not in REGISTRY:
        raise ValueError(f"unknown strategy {name!r}; valid: {', '.join(names())}")
    return REGISTRY[name]


register("ga", GA, summary="composable GA: selection, crossover, mutation, elitism")
register(
    "ga-paper002",
    GA,
    preset=dict(
        genome_kind="bits",
        selection="truncation",
        crossover="single_point",
        mutation="bitflip",
    ),
    pop_size=100,
    summary="paper 002 GA: bits, best 20 x 5 copies, 1 elite, 1-point 0.04, flip 0.02",
)
register("openes", OpenES, summary="OpenAI-ES (Salimans 2017), antithetic, Adam")
register("snes", SNES, summary="separable NES (Schaul 2011)")
register("cmaes", CMAES, summary="CMA-ES, full covariance (Hansen 2016 tutorial)")
register("sep-cmaes", SepCMAES, summary="separable CMA-ES (Ros & Hansen 2008)")
register("pgpe", PGPE, summary="PGPE (Sehnke 2010) with ClipUp (Toklu 2020)")
register(
    "evosax",
    EvosaxStrategy,
    summary="any evosax algorithm via an adapter",
    example=dict(pop_size=8, genome_size=6, algorithm="SNES"),
)

__all__ = [
    "CMAES",
    "GA",
    "PGPE",
    "REGISTRY",
    "SNES",
    "CMAESParams",
    "CMAESState",
    "Entry",
    "EvosaxParams",
    "EvosaxState",
    "EvosaxStrategy",
    "GAParams",
    "GAState",
    "OpenES",
    "OpenESParams",
    "OpenESState",
    "PGPEParams",
    "PGPEState",
    "SNESParams",
    "SNESState",
    "SepCMAES",
    "SepCMAESParams",
    "SepCMAESState",
    "Strategy",
    "StrategyState",
    "make",
    "names",
    "options",
    "register",
]

from jaxevo.strategies import (  # noqa: E402, F401  (each registers its names)
    map_elites,
    novelty,
    nsga2,
    structure,
)
from jaxevo.strategies import modules as _modules  # noqa: E402, F401  (per-module)
