"""``evolve``: run a task's evolution as compiled chunks of generations with host
callbacks between them (progress bar, metrics.csv, best genomes, checkpoint), and
``resume`` a run directory bit-exactly.

One call runs R replications (seeds) x S sweep points (values of task or strategy
params) at once; see ``jaxevo.runner.compiled`` for the compiled part and
``jaxevo.runner.rundir`` for the files.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

import jaxevo
from jaxevo import checkpoint
from jaxevo.runner import compiled, distributed, rundir, sharding
from jaxevo.runner.config import (
    Plan,
    RunConfig,
    _is_path,
    load_run_task,
    make_config,
    resolve,
)
from jaxevo.strategies.coevolution import Pair
from jaxevo.tasks import Task
from jaxevo.types import PyTree

# Config fields that may change on resume without changing any result.
RESUMABLE_FIELDS = ("generations", "chunk", "devices")


@dataclasses.dataclass
class ChunkInfo:
    """What a host callback receives after each chunk.

    Attributes:
        generation: generations finished so far (the next one to run).
        total: the run's total generations.
        metrics: this chunk's metrics, name -> array (n, S, R).
        states: strategy states (S, R, ...) after the chunk (on device).
        run_dir: the run directory, or None for an in-memory run.
        elapsed_s: wall seconds since this process started the run.
    """

    generation: int
    total: int
    metrics: dict[str, np.ndarray]
    states: PyTree
    run_dir: Path | None
    elapsed_s: float


@dataclasses.dataclass
class RunResult:
    """A finished (or resumed-and-finished) run.

    Attributes:
        config: the run's config.
        points: the sweep points (key -> value), index = sweep_point.
        metrics: name -> array (G, S, R) over every generation.
        best_genomes: (S, R, D) best genome so far per sweep point and replication.
        best_fitness: (S, R) its fitness.
        states: final strategy states (S, R, ...).
        run_dir: the run directory, or None.
        wall_s: wall seconds of this call.
        generation_best: co-evolution runs: population name -> (G, S, R, D) every
            generation's best individual (as in generation_best.npz); else empty.
    """

    config: RunConfig
    points: list[dict[str, Any]]
    metrics: dict[str, np.ndarray]
    best_genomes: np.ndarray
    best_fitness: np.ndarray
    states: PyTree
    run_dir: Path | None
    wall_s: float
    generation_best: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


def fingerprint(config: RunConfig) -> str:
    """Hash of the config fields that determine results (checked on resume)."""
    data = config.to_json()
    for name in (*RESUMABLE_FIELDS, "task_file", "jaxevo_version"):
        data.pop(name, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def evolve(
    task: Task | str,
    *,
    out: str | Path | None = None,
    progress: bool = False,
    callbacks: Sequence[Callable[[ChunkInfo], None]] = (),
    checkpoint_every: int = 1,
    **config: Any,
) -> RunResult:
    """Evolve ``task`` (a Task, registered name or .py path); see ``make_config``.

    Args:
        task: what to evolve.
        out: run directory to create (must not hold anything), or None for in-memory.
        progress: show a tqdm progress bar on stderr.
        callbacks: called with a ChunkInfo after every chunk.
        checkpoint_every: write a checkpoint every this many chunks (and at the end).
        **config: ``make_config`` keywords: generations, pop_size, seeds, seed,
            strategy, strategy_options, overrides, sweep, chunk, quick, devices.
    Returns:
        the RunResult.
    """
    run_config = make_config(task, **config)
    return run(
        run_config,
        out=out,
        task=task if isinstance(task, Task) else None,
        progress=progress,
        callbacks=callbacks,
        checkpoint_every=checkpoint_every,
    )


def run(
    config: RunConfig,
    *,
    out: str | Path | None = None,
    task: Task | None = None,
    progress: bool = False,
    callbacks: Sequence[Callable[[ChunkInfo], None]] = (),
    checkpoint_every: int = 1,
) -> RunResult:
    """Run a RunConfig from generation 0 (into a new ``out`` directory if given)."""
    plan = resolve(config, task)
    _check_task_outputs(plan)
    primary = distributed.is_primary()  # process 0 alone writes the run directory
    progress = progress and primary
    if out is None or not primary:
        return _loop(plan, None, None, progress, callbacks, checkpoint_every)
    created = not Path(out).exists()
    run_dir = rundir.prepare_new(out)
    with rundir.locked(run_dir):
        rundir.remove_leftovers(run_dir)
        try:
            config = _keep_task_file(config, run_dir)
            plan = dataclasses.replace(plan, config=config)
            rundir.write_json(run_dir / rundir.CONFIG, config.to_json())
            return _loop(plan, run_dir, None, progress, callbacks, checkpoint_every)
        except Exception:
            # Failed before its first checkpoint (out of memory, a bad task, ...):
            # leave nothing that blocks the same --out next time.
            if not rundir.has_checkpoint(run_dir):
                rundir.discard_new(run_dir, remove_folder=created)
            raise


def _keep_task_file(config: RunConfig, run_dir: Path) -> RunConfig:
    """Copy a task file into the run directory and record it (``task_file``), so
    that ``--resume`` and ``replay`` work after the original moves."""
    if not _is_path(config.task) or not Path(config.task).is_file():
        return config
    shutil.copyfile(config.task, run_dir / rundir.TASK_FILE)
    return dataclasses.replace(config, task_file=rundir.TASK_FILE)


def load_config(run_dir: str | Path) -> RunConfig:
    """The RunConfig recorded in a run directory (ValueError if missing / corrupt)."""
    path = rundir.existing(run_dir)
    data = rundir.read_json(path / rundir.CONFIG)
    try:
        return RunConfig.from_json(data, source=str(path / rundir.CONFIG))
    except TypeError as err:
        raise ValueError(f"{path / rundir.CONFIG} is corrupt ({err})") from err


def resume(
    run_dir: str | Path,
    *,
    generations: int | None = None,
    chunk: int | None = None,
    devices: int | None = None,
    task: Task | None = None,
    progress: bool = False,
    callbacks: Sequence[Callable[[ChunkInfo], None]] = (),
    checkpoint_every: int = 1,
    warn: Callable[[str], None] | None = None,
) -> RunResult:
    """Continue a run directory from its last good checkpoint, bit-exactly.

    Args:
        run_dir: the run directory.
        generations: a new total (>= generations done) to extend a run.
        chunk, devices: may change without changing results.
        task: the Task object when the run's task is neither registered nor a file.
        warn: receives one line when ``latest`` is corrupt and ``previous`` is used.
    """
    path = rundir.existing(run_dir)
    config = load_config(path)
    changes = {"generations": generations, "chunk": chunk, "devices": devices}
    config = dataclasses.replace(
        config, **{k: v for k, v in changes.items() if v is not None}
    )
    if task is None:
        task = load_run_task(config, path)
    new_config = make_config(
        task,
        **{
            f.name: getattr(config, f.name)
            for f in dataclasses.fields(config)
            if f.name not in ("task", "task_file")
        },
    )
    config = dataclasses.replace(
        new_config, task=config.task, task_file=config.task_file
    )
    plan = resolve(config, task)
    _check_task_outputs(plan)
    primary = distributed.is_primary()  # process 0 alone locks and writes
    progress = progress and primary
    with rundir.locked(path) if primary else contextlib.nullcontext():
        start = _restore(plan, path, warn)
        done = start[0]
        if config.generations < done:
            raise ValueError(
                f"the run already has {done} generations; --generations must be >= {done}"
            )
        if primary:
            rundir.write_json(path / rundir.CONFIG, config.to_json())
        out = path if primary else None
        return _loop(plan, out, start, progress, callbacks, checkpoint_every)


def _check_task_outputs(plan: Plan) -> None:
    dtype = np.uint8 if plan.task.genome_kind == "bits" else np.float32
    compiled.check_evaluate(plan.task, plan.task.genome_size, dtype, plan.task_params)
    compiled.check_strategy_inputs(
        plan.task, plan.strategy, plan.task.genome_size, dtype, plan.task_params
    )


def _init_states(plan: Plan, mesh) -> PyTree:
    init = compiled.build_init(plan.task, plan.strategy, mesh)
    return _on_device(plan, init, plan.strategy_params, plan.seeds)


def _on_device(plan: Plan, fn: Callable, *args: Any) -> Any:
    """``fn(*args)``, with a device out-of-memory error turned into one line that
    names a population that fits (``compiled.DeviceMemoryError``)."""
    try:
        return fn(*args)
    except RuntimeError as err:
        if not compiled.is_out_of_memory(err):
            raise
        message = compiled.memory_advice(
            pop_size=plan.config.pop_size,
            n_points=plan.n_points,
            n_seeds=plan.n_seeds,
            n_devices=plan.n_devices if plan.shard_axis == 2 else 1,
            used_bytes=compiled.program_bytes(fn, *args),
            limit_bytes=compiled.device_memory_limit(),
            accepts=lambda pop: _strategy_accepts(plan.strategy, pop),
        )
        raise compiled.DeviceMemoryError(message) from None


def _strategy_accepts(strategy: Any, pop_size: int) -> bool:
    parts = (strategy.a, strategy.b) if isinstance(strategy, Pair) else (strategy,)
    try:
        for part in parts:
            dataclasses.replace(part, pop_size=pop_size)
    except ValueError:
        return False
    return True


def _restore(plan: Plan, run_dir: Path, warn) -> tuple[int, PyTree, dict, float]:
    """(generation, states, metrics history, elapsed) from the last good checkpoint."""
    ckpt_dir = run_dir / rundir.CHECKPOINTS
    if distributed.is_primary():
        rundir.remove_leftovers(run_dir)
    names = [checkpoint.LATEST, checkpoint.PREVIOUS]
    if not ckpt_dir.is_dir() or not any((ckpt_dir / n).exists() for n in names):
        if (run_dir / rundir.BEST).exists() or (run_dir / rundir.SUMMARY).exists():
            raise ValueError(
                f"{ckpt_dir} holds no checkpoint but the run has results: resuming "
                "would restart it at generation 0 and overwrite metrics.csv; restore "
                f"{ckpt_dir}, or start a new run with another --out"
            )
        return 0, None, {}, 0.0  # killed before its first checkpoint: start again
    mesh = sharding.make_mesh(plan.n_devices)
    template = jax.eval_shape(lambda: _init_states(plan, mesh))
    ckpt = checkpoint.load_latest(
        ckpt_dir, template, warn=warn or (lambda m: warnings.warn(m, stacklevel=3))
    )
    if ckpt.meta.get("fingerprint") != fingerprint(plan.config):
        raise checkpoint.CheckpointError(
            f"{ckpt.path} was written by a different run config than "
            f"{run_dir / rundir.CONFIG}; restore the original config.json"
        )
    generation, elapsed = ckpt.meta.get("generation"), ckpt.meta.get("elapsed_s")
    if (
        isinstance(generation, bool)
        or not isinstance(generation, int)
        or generation < 0
        or not isinstance(elapsed, int | float)
    ):
        raise checkpoint.CheckpointError(
            f"{ckpt.path} is corrupt (bad generation / elapsed_s metadata)"
        )
    for name, values in ckpt.arrays.items():
        expected = (generation, plan.n_points, plan.n_seeds)
        if values.shape[: len(expected)] != expected or (
            values.ndim != len(expected) + name.startswith(compiled.RECORD_PREFIX)
        ):
            raise checkpoint.CheckpointError(
                f"{ckpt.path} is corrupt (metrics {name!r} have shape {values.shape}, "
                f"expected {expected})"
            )
    return generation, ckpt.state, ckpt.arrays, float(elapsed)


def _loop(
    plan: Plan,
    run_dir: Path | None,
    start: tuple[int, PyTree, dict, float] | None,
    progress: bool,
    callbacks: Sequence[Callable[[ChunkInfo], None]],
    checkpoint_every: int,
) -> RunResult:
    config = plan.config
    t_start = time.perf_counter()
    if progress and (start or (0,))[0] < config.generations:
        _progress_line("compiling the run (once; the generations follow)...")
    mesh = sharding.make_mesh(plan.n_devices)
    replicated = NamedSharding(mesh, PartitionSpec())
    task_params = jax.device_put(plan.task_params, replicated)
    seeds = jax.device_put(plan.seeds, replicated)
    generation, states, history, elapsed_before = start or (0, None, {}, 0.0)
    if states is None:
        states = _init_states(plan, mesh)
    else:
        states = jax.device_put(states, replicated)
    run_chunk = compiled.build_chunk(
        plan.task, plan.strategy, mesh, config.chunk, plan.shard_axis
    )
    names, record_names = _metric_names(plan, states, task_params, seeds, run_chunk)
    if history and set(history) != {*names, *record_names}:
        raise checkpoint.CheckpointError(
            f"checkpoint metrics {sorted(history)} differ from the run's "
            f"{sorted([*names, *record_names])}"
        )
    history = MetricsHistory(
        [*names, *record_names], plan.n_points, plan.n_seeds, history
    )
    if run_dir is not None:
        rundir.rewrite_metrics(run_dir / rundir.METRICS, names, history.arrays())
        _write_generation_best(run_dir, plan, history, record_names)
    bar = _progress_bar(progress, config.generations, generation, config.task)
    chunks_done = 0
    try:
        while generation < config.generations:
            n = min(config.chunk, config.generations - generation)
            states, chunk_metrics = _on_device(
                plan, run_chunk, states, task_params, seeds, np.int32(generation),
                np.int32(n),
            )  # fmt: skip
            chunk_metrics = {
                k: np.asarray(v)[:n] for k, v in jax.device_get(chunk_metrics).items()
            }
            first, generation = generation, generation + n
            chunks_done += 1
            history.append(chunk_metrics)
            elapsed = elapsed_before + time.perf_counter() - t_start
            if run_dir is not None:
                _write_generation_best(run_dir, plan, history, record_names)
                rundir.append_metrics(
                    run_dir / rundir.METRICS,
                    rundir.format_rows(chunk_metrics, names, first),
                )
                final = generation >= config.generations
                if final or chunks_done % checkpoint_every == 0:
                    _save(run_dir, plan, states, history, generation, elapsed)
            _update_bar(bar, n, chunk_metrics)
            shown = {k: v for k, v in chunk_metrics.items() if k in names}
            info = ChunkInfo(
                generation, config.generations, shown, states, run_dir, elapsed
            )
            for callback in callbacks:
                callback(info)
    finally:
        if bar is not None:
            bar.close()
    arrays = history.arrays()
    metrics = {name: arrays[name].copy() for name in names}
    generation_best = {
        name[len(compiled.RECORD_PREFIX) :]: arrays[name].copy()
        for name in record_names
    }
    best_genomes, best_fitness = _best(states)
    wall = time.perf_counter() - t_start
    if run_dir is not None:
        summary = make_summary(plan, metrics, best_fitness, elapsed_before + wall)
        rundir.write_json(run_dir / rundir.SUMMARY, summary)
        _plot(run_dir, plan, metrics, generation_best)
    return RunResult(
        config=config,
        points=plan.points,
        metrics=metrics,
        best_genomes=best_genomes,
        best_fitness=best_fitness,
        states=states,
        run_dir=run_dir,
        wall_s=wall,
        generation_best=generation_best,
    )


def _write_generation_best(run_dir, plan, history, record_names) -> None:
    """generation_best.npz of a co-evolution run (every generation's best genomes)."""
    if not record_names or history.length == 0:
        return
    arrays = history.arrays()
    rundir.write_generation_best(
        run_dir / rundir.GENERATION_BEST,
        {n[len(compiled.RECORD_PREFIX) :]: arrays[n] for n in record_names},
        plan.seeds,
    )


def _metric_names(
    plan, states, task_params, seeds, run_chunk
) -> tuple[list[str], list[str]]:
    """(metrics.csv columns, per-generation record names) of the compiled chunk."""
    shapes = jax.eval_shape(
        run_chunk, states, task_params, seeds, np.int32(0), np.int32(1)
    )
    found = list(shapes[1])
    records = sorted(n for n in found if n.startswith(compiled.RECORD_PREFIX))
    order = [*compiled.STANDARD_METRICS, "network_size"]
    terms = sorted(n for n in found if n.startswith("term_"))
    extra = sorted(set(found) - {*order, *terms, *records})
    return order + terms + extra, records


class MetricsHistory:
    """Every generation's metrics so far, name -> array (G, S, R).

    Held in buffers that grow by doubling: appending a chunk copies just its rows, so
    a long run keeps neither one object per chunk nor the chunk buffers fetched from
    the device (slices of those pin their whole allocation); host memory grows by the
    metrics' own bytes only.
    """

    def __init__(
        self,
        names: Sequence[str],
        n_points: int,
        n_seeds: int,
        initial: Mapping[str, np.ndarray] | None = None,
    ):
        self.names = list(names)
        self.shape = (n_points, n_seeds)  # leading axes; a record adds its own
        self.length = 0
        self._buffers: dict[str, np.ndarray] = {}
        if initial:
            self.append({name: np.asarray(initial[name]) for name in self.names})

    def append(self, chunk: Mapping[str, np.ndarray]) -> None:
        """Add a chunk's metrics, name -> (n, S, R)."""
        n = len(chunk[self.names[0]])
        needed = self.length + n
        for name in self.names:
            values = np.asarray(chunk[name])
            buffer = self._buffers.get(name)
            if buffer is None or len(buffer) < needed:
                grown = np.zeros(
                    (max(needed, 2 * self.length, 16), *values.shape[1:]), values.dtype
                )
                if buffer is not None:
                    grown[: self.length] = buffer[: self.length]
                self._buffers[name] = buffer = grown
            buffer[self.length : needed] = values
        self.length = needed

    def arrays(self) -> dict[str, np.ndarray]:
        """name -> (G, S, R) views of the rows so far (float32 zeros (0, S, R) before
        the first chunk)."""
        if not self._buffers:
            return {n: np.zeros((0, *self.shape), np.float32) for n in self.names}
        return {n: self._buffers[n][: self.length] for n in self.names}


def _best(states: PyTree) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(jax.device_get(states.best_genome)), np.asarray(
        jax.device_get(states.best_fitness)
    )


def _save(run_dir, plan, states, history, generation, elapsed) -> None:
    genomes, fitness = _best(states)
    rundir.write_best(run_dir / rundir.BEST, genomes, fitness, plan.seeds)
    export = getattr(plan.strategy, "export_archive", None)
    if export is not None:  # QD / MO: the archive or parents, for plots and analysis
        rundir.write_archive(run_dir / rundir.ARCHIVE, export(states))
    meta = {
        "generation": int(generation),
        "elapsed_s": float(elapsed),
        "fingerprint": fingerprint(plan.config),
        "jaxevo_version": jaxevo.__version__,
    }
    checkpoint.save_rotating(
        run_dir / rundir.CHECKPOINTS,
        jax.device_get(states),
        history.arrays(),
        meta,
    )


def _progress_line(text: str) -> None:
    """One line of the progress display (stderr, as the bar)."""
    from tqdm.auto import tqdm

    tqdm.write(f"jaxevo: {text}", file=sys.stderr)


def _progress_bar(enabled: bool, total: int, initial: int, name: str):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="gen",
        desc=Path(name).stem,
        file=sys.stderr,
        dynamic_ncols=True,
    )


def _update_bar(bar, n: int, metrics: Mapping[str, np.ndarray]) -> None:
    if bar is None:
        return
    with np.errstate(all="ignore"):
        best = float(np.nanmax(metrics["best_so_far"][-1]))
        mean = float(np.nanmean(metrics["mean"][-1]))
    bar.set_postfix(best=f"{best:.4g}", mean=f"{mean:.4g}", refresh=False)
    bar.update(n)


def make_summary(
    plan: Plan,
    metrics: Mapping[str, np.ndarray],
    best_fitness: np.ndarray,
    wall_s: float,
) -> dict[str, Any]:
    """summary.json: per sweep point the final best-so-far across replications."""
    done = len(metrics["best"])
    points = []
    for s, values in enumerate(plan.points):
        final = np.asarray(best_fitness[s], np.float64)
        finite = final[np.isfinite(final)]
        stats = {
            "mean": float(finite.mean()) if finite.size else None,
            "std": float(finite.std()) if finite.size else None,
            "min": float(finite.min()) if finite.size else None,
            "max": float(finite.max()) if finite.size else None,
        }
        points.append(
            {
                "sweep_point": s,
                "values": values,
                "best_so_far": stats,
                "per_replication": [
                    float(x) if np.isfinite(x) else None for x in final
                ],
                "best_replication": int(
                    np.argmax(np.where(np.isfinite(final), final, -np.inf))
                ),
            }
        )
    return {
        "task": plan.config.task,
        "strategy": plan.config.strategy,
        "generations_done": done,
        "generations": plan.config.generations,
        "pop_size": plan.config.pop_size,
        "seeds": list(plan.config.seeds),
        "devices": plan.n_devices,
        "sharded_over": sharding.BATCH_AXES[plan.shard_axis],
        "device_kind": jax.local_devices()[0].device_kind,
        "wall_s": round(wall_s, 3),
        "jaxevo_version": jaxevo.__version__,
        "points": points,
    }


def _plot(
    run_dir: Path,
    plan: Plan,
    metrics: Mapping[str, np.ndarray],
    generation_best: Mapping[str, np.ndarray],
) -> None:
    from jaxevo.plot.curves import plot_fitness

    (run_dir / rundir.PLOTS).mkdir(exist_ok=True)
    labels = [
        ", ".join(f"{k}={v}" for k, v in point.items()) or "run"
        for point in plan.points
    ]
    plot_fitness(
        metrics, run_dir / rundir.PLOTS / "fitness.png", labels, plan.config.task
    )
    if hasattr(plan.strategy, "export_archive"):
        from jaxevo.plot.qd import qd_plots

        qd_plots(run_dir)
    if generation_best:
        from jaxevo.analysis.coevolution import tournament_files

        tournament_files(run_dir, plan, generation_best)
