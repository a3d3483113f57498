"""Run configuration: what a run directory's ``config.json`` records, and its resolution
into the objects one compiled run needs (task, strategy, stacked params, seeds).

Everything is validated here, before any file is written, so bad input fails with one
``ValueError`` line and never touches an existing run.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import jaxevo
from jaxevo import tasks as task_registry
from jaxevo.checkpoint import format_message
from jaxevo.runner import params as P
from jaxevo.tasks import Task
from jaxevo.tasks.coevolution import is_coevolution
from jaxevo.tasks.teams import check_team_pop, is_heterogeneous_team
from jaxevo.types import PyTree

CONFIG_FORMAT = 1  # run-directory format written here (config.json "format")
MIN_CONFIG_FORMAT = 1  # oldest run-directory format this jaxevo still reads
MAX_SEED = 2**31 - 1
MAX_COUNT = 2**31 - 1  # generations, pop, seeds, chunk: int32 on the device
# RunConfig fields that a config.json may lack (their default applies). A new field that
# does not change results (e.g. a logger choice) belongs here, so that run directories
# written before it existed still resume.
OPTIONAL_FIELDS = frozenset({"devices", "task_file"})


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """The resolved, JSON-serialisable description of a run.

    Attributes:
        task: registered task name, or the path of a ``.py`` task file.
        generations: total number of generations.
        pop_size: individuals per population (static).
        seeds: one seed per replication.
        strategy: strategy name for ``jaxevo.strategies.make``.
        strategy_options: static options for ``make``.
        overrides: params key -> value (``--set``), applied to every sweep point.
        sweep: params key -> values (``--sweep``); the points are their product.
        chunk: generations per compiled chunk between host callbacks.
        quick: whether the task's ``quick`` overrides apply.
        devices: how many local devices shard the population (None = all).
        task_file: for a ``.py`` task, its copy in the run directory (relative path),
            which ``--resume`` and ``replay`` load when present.
    """

    task: str
    generations: int
    pop_size: int
    seeds: tuple[int, ...]
    strategy: str
    strategy_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    sweep: Mapping[str, Sequence[Any]] = dataclasses.field(default_factory=dict)
    chunk: int = 10
    quick: bool = False
    devices: int | None = None
    task_file: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The config as a JSON object (with format and jaxevo version)."""
        out = dataclasses.asdict(self)
        out["seeds"] = list(self.seeds)
        out["strategy_options"] = dict(self.strategy_options)
        out["overrides"] = dict(self.overrides)
        out["sweep"] = {k: list(v) for k, v in self.sweep.items()}
        return {"format": CONFIG_FORMAT, "jaxevo_version": jaxevo.__version__, **out}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], *, source: str = "config.json"):
        """Rebuild a config written by ``to_json``; ValueError naming the problem.

        A config.json of another run format names the jaxevo version that reads it;
        unknown keys and values of the wrong JSON type are refused (one line each).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source} is not a JSON object")
        refusal = format_message(
            source,
            "run",
            data.get("format"),
            data.get("jaxevo_version"),
            MIN_CONFIG_FORMAT,
            CONFIG_FORMAT,
        )
        if refusal:
            raise ValueError(refusal)
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names) - {"format", "jaxevo_version"})
        if unknown:
            raise ValueError(
                f"{source} has unknown key(s) {', '.join(unknown)}; valid keys: "
                + ", ".join(names)
            )
        missing = [n for n in names if n not in data and n not in OPTIONAL_FIELDS]
        if missing:
            raise ValueError(f"{source} lacks {', '.join(missing)}")
        kwargs = {k: data[k] for k in names if k in data}
        for name, value in kwargs.items():
            _check_json_type(source, name, value)
        kwargs["seeds"] = tuple(int(s) for s in kwargs["seeds"])
        return cls(**kwargs)


# The JSON type of every config.json field: (check, description).
_JSON_TYPES: dict[str, tuple[Any, str]] = {
    "task": (lambda v: isinstance(v, str) and bool(v), "a non-empty string"),
    "generations": (lambda v: _is_int(v), "an integer"),
    "pop_size": (lambda v: _is_int(v), "an integer"),
    "seeds": (
        lambda v: isinstance(v, list) and all(_is_int(s) for s in v),
        "a list of integers",
    ),
    "strategy": (lambda v: isinstance(v, str) and bool(v), "a non-empty string"),
    "strategy_options": (lambda v: isinstance(v, dict), "an object"),
    "overrides": (lambda v: isinstance(v, dict), "an object"),
    "sweep": (
        lambda v: isinstance(v, dict) and all(isinstance(x, list) for x in v.values()),
        "an object of lists",
    ),
    "chunk": (lambda v: _is_int(v), "an integer"),
    "quick": (lambda v: isinstance(v, bool), "true or false"),
    "devices": (lambda v: v is None or _is_int(v), "an integer or null"),
    "task_file": (
        lambda v: v is None or (isinstance(v, str) and bool(v) and "/" not in v),
        "a file name in the run directory or null",
    ),
}


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_json_type(source: str, name: str, value: Any) -> None:
    check, description = _JSON_TYPES.get(name, (lambda v: True, ""))
    if not check(value):
        raise ValueError(f"{source}: {name} must be {description}, got {value!r}")


def make_config(
    task: Task | str,
    *,
    generations: int | None = None,
    pop_size: int | None = None,
    seeds: int | Sequence[int] | None = None,
    seed: int = 0,
    strategy: str | None = None,
    strategy_options: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
    sweep: Mapping[str, Sequence[Any]] | None = None,
    chunk: int | None = None,
    quick: bool = False,
    devices: int | None = None,
) -> RunConfig:
    """A config from user choices, the rest from the task's defaults.

    Args:
        task: a Task, a registered name or a path to a ``.py`` task file.
        seeds: number of replications (seeds ``seed, seed+1, ...``) or explicit seeds.
    """
    task_obj = load_task(task) if not isinstance(task, Task) else task
    defaults = task_obj.runner_defaults(quick)
    generations = defaults["generations"] if generations is None else generations
    pop_size = defaults["pop_size"] if pop_size is None else pop_size
    seeds = defaults["seeds"] if seeds is None else seeds
    check_int("generations", generations, 1)
    check_int("pop", pop_size, 2)
    check_int("seed", seed, 0, MAX_SEED, interval=True)
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        check_int("seeds", seeds, 1)
        if seed + seeds - 1 > MAX_SEED:
            raise ValueError(f"seed + seeds must stay <= {MAX_SEED}")
        seed_list = tuple(range(seed, seed + seeds))
    else:
        seed_list = tuple(seeds)
        if not seed_list:
            raise ValueError("seeds must name at least one seed")
        for s in seed_list:
            check_int("seed", s, 0, MAX_SEED, interval=True)
        if len(set(seed_list)) != len(seed_list):
            raise ValueError(f"seeds {list(seed_list)} repeat a value")
    if chunk is None:
        chunk = min(10, generations)
    check_int("chunk", chunk, 1)
    if devices is not None:
        check_int("devices", devices, 1)
    name = task if isinstance(task, str) else task_obj.name
    if isinstance(task, str) and _is_path(task):
        name = str(Path(task).resolve())
    strategy = strategy or task_obj.strategy
    task_options = task_obj.strategy_options if strategy == task_obj.strategy else {}
    config = RunConfig(
        task=name,
        generations=int(generations),
        pop_size=int(pop_size),
        seeds=seed_list,
        strategy=strategy,
        strategy_options={**task_options, **(strategy_options or {})},
        overrides=dict(overrides or {}),
        sweep={k: list(v) for k, v in (sweep or {}).items()},
        chunk=int(chunk),
        quick=bool(quick),
        devices=devices,
    )
    try:
        json.dumps(config.to_json())
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"the run config must be JSON (numbers, strings, lists): {err}"
        ) from None
    return config


def _is_path(text: str) -> bool:
    return text.endswith(".py") or "/" in text


def check_int(
    name: str, value: Any, low: int, high: int = MAX_COUNT, *, interval: bool = False
) -> None:
    """ValueError unless ``value`` is an int in [low, high]; the message names the
    violated bound, or the whole interval when ``interval``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if low <= value <= high:
        return
    if interval:
        bound = f"in [{low}, {high}]"
    else:
        bound = f">= {low}" if value < low else f"<= {high}"
    raise ValueError(f"{name} must be {bound}, got {value}")


def load_task(name_or_path: str) -> Task:
    """A registered task name or a ``.py`` task file."""
    return task_registry.resolve(name_or_path)


def load_run_task(config: RunConfig, run_dir: str | Path) -> Task:
    """The task of a run directory: the copy of its task file when the run keeps one
    (the original's folder stays on the import path for modules beside it), else
    ``load_task(config.task)``."""
    if config.task_file and (Path(run_dir) / config.task_file).is_file():
        return task_registry.load_task_file(
            Path(run_dir) / config.task_file, folder=Path(config.task).parent
        )
    return load_task(config.task)


@dataclasses.dataclass(frozen=True)
class Plan:
    """Everything one compiled run needs, built from a RunConfig.

    Attributes:
        task: the task (quick overrides applied).
        strategy: the strategy object.
        task_params: task params stacked over sweep points, leading axis S.
        strategy_params: strategy params stacked over sweep points, leading axis S.
        points: the sweep points, key -> value, one dict per point.
        seeds: int32 array (R,).
        n_devices: devices sharding the evaluation (along ``shard_axis``).
    """

    config: RunConfig
    task: Task
    strategy: Any
    task_params: PyTree
    strategy_params: PyTree
    points: list[dict[str, Any]]
    seeds: np.ndarray
    n_devices: int

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    @property
    def shard_axis(self) -> int:
        """Evaluation batch axis split over the devices: 0 sweep points, 1 seeds, 2 pop
        (of a heterogeneous team task: its teams)."""
        from jaxevo.runner import sharding

        per = team_members(self.task)
        return sharding.shard_axis(
            self.n_devices, self.config.pop_size // per, self.n_seeds, self.n_points
        )


def team_members(task: Task) -> int:
    """Individuals per evaluation: K for a heterogeneous team task, else 1."""
    return task.team_size if is_heterogeneous_team(task) else 1


def make_strategy(config: RunConfig, task: Task) -> Any:
    """Build the strategy for a task's genome (ValueError for unknown names/options);
    for a co-evolution task, a ``Pair`` of that strategy for each population."""
    if is_coevolution(task):
        from jaxevo.strategies.coevolution import Pair

        size_a, size_b = task.genome_sizes
        a, b = (_make_one(config, task, size) for size in (size_a, size_b))
        return Pair(a, b, tuple(task.populations), task.hall_of_fame)
    return _make_one(config, task, task.genome_size)


def _make_one(config: RunConfig, task: Task, genome_size: int) -> Any:
    from jaxevo import strategies

    options = dict(config.strategy_options)
    accepted = strategies.options(config.strategy)  # ValueError for unknown names
    if task.genome_kind == "real":
        if task.low is not None:
            options.setdefault("low", task.low)
        if task.high is not None:
            options.setdefault("high", task.high)
    elif "genome_kind" in accepted:
        options.setdefault("genome_kind", task.genome_kind)
    for name in ("descriptor_low", "descriptor_high"):  # a QD task's descriptor box
        if name in accepted and getattr(task, name, None) is not None:
            options.setdefault(name, tuple(getattr(task, name)))
    if "n_descriptors" in accepted and getattr(task, "descriptor_low", None):
        options.setdefault("n_descriptors", len(task.descriptor_low))
    if "n_objectives" in accepted and getattr(task, "objective_reference", None):
        options.setdefault("n_objectives", len(task.objective_reference))
        options.setdefault("hv_reference", tuple(task.objective_reference))
    strategy = strategies.make(
        config.strategy,
        pop_size=config.pop_size,
        genome_size=genome_size,
        **options,
    )
    if strategy.genome_kind != task.genome_kind:
        fits = (
            [n for n in strategies.names() if n == "ga" or n.startswith("ga-")]
            if task.genome_kind == "bits"
            else ["openes", "cmaes", "ga", "..."]
        )
        raise ValueError(
            f"strategy {config.strategy!r} evolves {strategy.genome_kind} genomes but "
            f"task {task.name!r} has {task.genome_kind} genomes; use --strategy "
            f"{' or '.join(fits)}"
        )
    return strategy


def params_for_point(
    task: Task,
    strategy: Any,
    config: RunConfig,
    point: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> tuple[PyTree, PyTree]:
    """Task and strategy params of one sweep point (defaults, task's strategy params,
    ``--set`` overrides, the point's values, then ``extra``), validated."""
    task_params = P.normalize(task.default_params())
    strategy_params = P.normalize(strategy.default_params())
    task_defaults = {f"strategy.{k}": v for k, v in task.strategy_params.items()}
    if config.strategy == task.strategy:
        task_params, strategy_params = P.apply(
            task_params, strategy_params, task_defaults
        )
    for values in (config.overrides, point, extra or {}):
        check_not_static(task, config, task_params, values)
        task_params, strategy_params = P.apply(task_params, strategy_params, values)
    task.validate_params(task_params)
    check = getattr(strategy, "check_params", None)
    if callable(check):
        check(strategy_params)
    return task_params, strategy_params


def check_not_static(
    task: Task, config: RunConfig, task_params: PyTree, values: Mapping[str, Any]
) -> None:
    """ValueError (one line) for a ``task.<field>`` key naming a static dataclass
    field of the task (a size, not a params leaf): it says how to change it."""
    fields = (
        {f.name for f in dataclasses.fields(task)}
        if dataclasses.is_dataclass(task)
        else set()
    )
    paths = P.leaf_paths(task_params)
    for key in values:
        base, _ = P.split_index(key)
        scope, _, path = base.partition(".")
        name = path.split(".")[0]
        if scope != "task" or path in paths or name not in fields:
            continue
        current = getattr(task, name)
        if _is_path(config.task):
            how = f"change its default in {config.task}"
        else:
            how = (
                "write a task file with TASK = dataclasses.replace(jaxevo.tasks.get("
                f"{task.name!r}), {name}=...) and run `jaxevo run FILE.py` (see "
                "docs/TASKS.md)"
            )
        raise ValueError(
            f"{key!r} is a static field of task {task.name!r} (= {current!r}; it fixes "
            f"array shapes or loop lengths), not a --set / --sweep parameter: {how}"
        )


def resolve(config: RunConfig, task: Task | None = None) -> Plan:
    """Build the Plan of a config; every bad input raises ValueError (one line).

    Args:
        config: the run config.
        task: the Task object when it is not in the registry nor in a file.
    """
    from jaxevo.runner import sharding

    if task is None:
        task = load_task(config.task)
    elif task.name != config.task and not _is_path(config.task):
        raise ValueError(f"task {task.name!r} does not match the run's {config.task!r}")
    task_registry.check_task(task)
    if config.quick:
        task = task.quick_task()
    if is_heterogeneous_team(task):
        check_team_pop(task, config.pop_size)
    strategy = make_strategy(config, task)
    keys = list(config.sweep)
    for key in keys:
        if key in config.overrides:
            raise ValueError(f"{key!r} is both set and swept; give it once")
        if key in P.STATIC_KEYS or key.split(".")[-1] in ("pop_size", "generations"):
            raise ValueError(P.static_message(key.split(".")[-1]))
        if not config.sweep[key]:
            raise ValueError(f"sweep of {key!r} has no values")
    points = P.sweep_points(config.sweep)
    per_point = [params_for_point(task, strategy, config, pt) for pt in points]
    n_devices = sharding.check_devices(
        config.devices,
        config.pop_size,
        len(config.seeds),
        len(points),
        per_evaluation=team_members(task),
    )
    return Plan(
        config=config,
        task=task,
        strategy=strategy,
        task_params=P.stack([tp for tp, _ in per_point]),
        strategy_params=P.stack([sp for _, sp in per_point]),
        points=points,
        seeds=np.asarray(config.seeds, np.int32),
        n_devices=n_devices,
    )
