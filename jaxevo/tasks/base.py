"""The task contract: one evolutionary-robotics experiment as pure functions of arrays.

A task bundles one experiment's whole definition: environment and its
params, network and genome encoding, the sensor / motor mapping, the named fitness terms
and their reduction, trials and steps, and the default strategy settings. The runner
(``jaxevo.runner``) only ever calls the methods below, vmapped over the population,
replications and sweep points, so everything a sweep may vary lives in the params pytree
returned by ``default_params`` and everything that fixes array shapes lives on the task
object itself (static).

A paper task is typically a frozen dataclass subclassing ``Task``::

    @dataclasses.dataclass(frozen=True)
    class Reach(Task):
        name = "reach"                      # class attributes: metadata
        description = "drive a point to a target"
        n_steps: int = 50                   # dataclass fields: static sizes
        quick = {"generations": 20, "pop_size": 32, "n_steps": 20}

        @property
        def genome_size(self): ...
        def default_params(self): ...       # flax.struct.dataclass of numbers
        def evaluate(self, key, genome, params): ...   # -> EvalResult
        def rollout(self, key, genome, params): ...    # -> {"pose": (T, 3), ...}

Fitness follows ``jaxevo.types``: maximised, non-finite = invalid.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import jax

from jaxevo.types import Genome, PRNGKey, PyTree

GENOME_KINDS = ("real", "bits")
# Keys of ``Task.quick`` that set runner defaults; every other key replaces a dataclass
# field of the task (a static size such as the number of steps).
RUNNER_DEFAULT_KEYS = ("generations", "pop_size", "seeds")

_EMPTY: Mapping[str, Any] = MappingProxyType({})


class EvalResult(NamedTuple):
    """What one evaluation of one genome returns (all scalars, float32).

    Attributes:
        fitness: the maximised fitness; non-finite marks the individual invalid.
        terms: each named fitness term (logged as a ``term_<name>`` metrics column).
        network_size: a size measure of the decoded network (e.g. active connections).
        module_fitness: optional (n_modules,) credit of each module, for a strategy
            with one population per module (``per-module``): an organism that has
            undocked credits each module its own part's fitness. Other strategies use
            ``fitness`` only.
        descriptor: optional (n_descriptors,) behaviour descriptor (final position,
            time in zones, mean sensor / motor values, ...), read by quality-diversity
            strategies (MAP-Elites, novelty search); a non-finite entry makes the
            individual invalid for them.
        objectives: optional (n_objectives,) separate objectives, each maximised, read
            by multi-objective strategies (NSGA-II); ``fitness`` stays the scalar
            logged as ``best`` / ``mean``.
        team_fitness: optional scalar, the team's fitness returned by a team task's
            ``evaluate_team`` beside its per-member ``fitness`` (K,)
            (``jaxevo.tasks.teams``); None: the mean of the members' fitness.
    """

    fitness: jax.Array
    terms: Mapping[str, jax.Array]
    network_size: jax.Array
    module_fitness: jax.Array | None = None
    descriptor: jax.Array | None = None
    objectives: jax.Array | None = None
    team_fitness: jax.Array | None = None


class Task:
    """Base class of every task; subclasses set the metadata and the three methods.

    Class attributes (override them in the subclass, as class attributes or fields):
        name: registry name, lowercase words joined by ``-``.
        description: one line, shown by ``jaxevo list``.
        genome_kind: ``"real"`` (float32 vector) or ``"bits"`` (uint8 0/1 vector).
        low, high: gene bounds for real genomes (passed to the strategy), or None.
        strategy: default strategy name (``jaxevo.strategies.make``).
        strategy_options: static options for ``make`` (selection, operators, ...).
        strategy_params: overrides of the strategy's ``default_params()`` fields.
        generations, pop_size, seeds: runner defaults.
        quick: overrides used by ``--quick`` (a run of about a minute on 2 CPU cores):
            ``generations`` / ``pop_size`` / ``seeds``, plus dataclass fields of the task.
    """

    name: str = ""
    description: str = ""
    genome_kind: str = "real"
    low: float | None = -1.0
    high: float | None = 1.0
    strategy: str = "openes"
    strategy_options: Mapping[str, Any] = _EMPTY
    strategy_params: Mapping[str, Any] = _EMPTY
    generations: int = 100
    pop_size: int = 64
    seeds: int = 1
    quick: Mapping[str, Any] = _EMPTY

    @property
    def genome_size(self) -> int:
        """Length of the flat genome."""
        raise NotImplementedError(f"{type(self).__name__} must define genome_size")

    def default_params(self) -> PyTree:
        """Sweepable numbers (env params, fitness weights, noise): a pytree of arrays."""
        raise NotImplementedError(f"{type(self).__name__} must define default_params")

    def evaluate(self, key: PRNGKey, genome: Genome, params: PyTree) -> EvalResult:
        """Fitness of one genome: trials, steps and the final reduction."""
        raise NotImplementedError(f"{type(self).__name__} must define evaluate")

    def at_generation(self, params: PyTree, generation: jax.Array) -> PyTree:
        """The params generation ``generation`` (int32 scalar, traced) is evaluated
        with; the runner calls it every generation. Default: unchanged. A task whose
        conditions change during a run (an organism that undocks at generation 10)
        overrides it."""
        del generation
        return params

    def rollout(self, key: PRNGKey, genome: Genome, params: PyTree) -> dict[str, Any]:
        """One replayable episode as a dict of per-step arrays (leading axis = time)."""
        raise NotImplementedError(f"{type(self).__name__} defines no rollout to replay")

    def validate_params(self, params: PyTree) -> None:
        """Raise ValueError (one line) if ``params`` holds an out-of-range value."""

    def render_replay(
        self, rollout: Mapping[str, Any], path: str | Path, params: PyTree
    ) -> None:
        """Draw a rollout to ``path`` (.png or .gif); default: plot every array."""
        from jaxevo.plot.curves import plot_rollout

        plot_rollout(rollout, path, title=self.name)

    def quick_task(self) -> Task:
        """The task with its ``quick`` static overrides applied (itself if none)."""
        fields = {k: v for k, v in self.quick.items() if k not in RUNNER_DEFAULT_KEYS}
        if not fields:
            return self
        if not dataclasses.is_dataclass(self):
            raise ValueError(
                f"task {self.name!r}: quick keys {sorted(fields)} need the task to be a "
                f"dataclass with those fields; valid runner keys: {RUNNER_DEFAULT_KEYS}"
            )
        return dataclasses.replace(self, **fields)

    def runner_defaults(self, quick: bool = False) -> dict[str, int]:
        """Default generations / pop_size / seeds, with the quick ones if asked."""
        out = {k: int(getattr(self, k)) for k in RUNNER_DEFAULT_KEYS}
        if quick:
            out.update({k: int(v) for k, v in self.quick.items() if k in out})
        return out

    def static_fields(self) -> dict[str, Any]:
        """The task's dataclass fields as JSON-able values (recorded in config.json)."""
        if not dataclasses.is_dataclass(self):
            return {}
        return {
            f.name: _jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)
        }


def _jsonable(value: Any) -> Any:
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    return repr(value)


def check_int_fields(task: Task, names: Sequence[str], low: int = 1) -> None:
    """Raise ValueError (one line) unless every named field of ``task`` is an int >= low."""
    for name in names:
        value = getattr(task, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(
                f"{task.name}: {name} must be an int >= {low}, got {value!r}"
            )


def check_choice_fields(task: Task, choices: Mapping[str, Sequence[Any]]) -> None:
    """Raise ValueError (one line) unless each field named in ``choices`` is allowed."""
    for name, allowed in choices.items():
        value = getattr(task, name)
        if value not in allowed:
            raise ValueError(
                f"{task.name}: {name}={value!r}; choose one of {tuple(allowed)}"
            )


def check_task(task: Task) -> None:
    """Raise ValueError (one line) if a task's metadata breaks the contract."""
    if not isinstance(task, Task):
        raise ValueError(
            f"{task!r} is not a jaxevo Task; subclass jaxevo.tasks.Task and define "
            "name, description, genome_size, default_params and evaluate"
        )
    if not task.name or not isinstance(task.name, str) or " " in task.name:
        raise ValueError(
            f"task name {task.name!r} is invalid; use a non-empty name without spaces"
        )
    if not isinstance(task.description, str) or "\n" in task.description:
        raise ValueError(f"task {task.name!r}: description must be one line of text")
    if task.genome_kind not in GENOME_KINDS:
        raise ValueError(
            f"task {task.name!r}: genome_kind {task.genome_kind!r} is invalid; "
            f"valid: {', '.join(GENOME_KINDS)}"
        )
    size = task.genome_size
    if not isinstance(size, int) or size < 1:
        raise ValueError(
            f"task {task.name!r}: genome_size must be a positive int, got {size!r}"
        )
    for key in ("generations", "pop_size", "seeds"):
        value = getattr(task, key)
        if not isinstance(value, int) or value < 1:
            raise ValueError(
                f"task {task.name!r}: {key} must be a positive int, got {value!r}"
            )
