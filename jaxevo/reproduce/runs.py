"""Run the reproduction's experiments into run directories, one after the other.

Each experiment (``jaxevo.reproduce.experiments``) becomes the run directory
``OUT/<paper>/<name>``, written by the runner (config, metrics, best genomes,
checkpoints, summary), plus:

- ``final_population.npz``: the strategy's population after the last generation,
  ``population`` (S, R, P, D). For the GAs its first member is the elite, i.e. the best
  individual of the last generation (the genome paper 002 tests after evolution).
- ``c3.json`` (paper 002 light switch): the tests after evolution
  (``jaxevo_tasks._paper002_c3``) of the last generation's best and of the best so far.
- ``reeval.json`` (paper 002 RL task): the last generation's best scored again on
  fresh evaluations (the GA's own score of it is one noisy evaluation).
- ``generation_test.jsonl`` (paper 001): the per-generation test of the elite.
- ``lamp.json`` (paper 000 A2): ``jaxevo_tasks.ens3.lamp_tests`` of every
  replication's best and of the A1 seed network.
- ``reproduce.json``: the experiment, the machine, the commit of the code (taken when
  the process ran its first experiment), start and end time (UTC), wall seconds and
  the host's 1-minute load average at the start and the end; written last, so a directory without it is an unfinished run
  (it is moved aside to ``NAME.unfinished-<time>`` and run again); a finished one
  whose settings differ from the experiment's today is moved to ``NAME.stale-<time>``
  and run again, and the report never reads it.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import platform
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.reproduce.experiments import Experiment

MARKER = "reproduce.json"
FINAL_POPULATION = "final_population.npz"
C3 = "c3.json"
REEVAL = "reeval.json"
REEVAL_TRIALS = 20
LAMP = "lamp.json"
LAMP_TRIALS = 12
C3_TRIALS = 10


def run_dir(out: str | Path, exp: Experiment) -> Path:
    """The run directory of ``exp`` under ``out``."""
    return Path(out) / exp.paper / exp.name


def is_done(path: Path) -> bool:
    """Whether the run directory holds a finished experiment."""
    return (path / MARKER).is_file()


def settings(exp: Experiment) -> dict[str, Any]:
    """The experiment's settings as its marker stores them (JSON values)."""
    return json.loads(json.dumps(dataclasses.asdict(exp)))


def is_current(path: Path, exp: Experiment) -> bool:
    """Whether the finished run directory ran ``exp`` with today's settings (a marker
    written before a field existed counts as that field's default)."""
    stored = json.loads((path / MARKER).read_text()).get("settings", {})
    defaults = settings(
        Experiment(exp.paper, exp.name, exp.task, exp.seeds, exp.generations)
    )
    return all(
        stored.get(key, defaults[key]) == value for key, value in settings(exp).items()
    )


def _repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=_repo_root(), capture_output=True, text=True, check=True
    ).stdout.strip()


def commit() -> str:
    """The git commit of the code that runs (``+dirty`` if tracked files changed)."""
    try:
        head = _git("rev-parse", "--short=10", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


_STARTED_AT: str | None = None


def code_commit() -> str:
    """The commit of the code this process runs: ``commit()`` at its first call (the
    process imports the task modules once, so later commits do not change them)."""
    global _STARTED_AT
    if _STARTED_AT is None:
        _STARTED_AT = commit()
    return _STARTED_AT


def machine() -> str:
    """Host name, CPU model and core count, JAX device kind."""
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    device = jax.local_devices()[0]
    return (
        f"{platform.node()}: {cpu}, {os.cpu_count()} cores; jax {jax.__version__} "
        f"on {device.platform} ({device.device_kind})"
    )


def _load() -> float | None:
    """The host's 1-minute load average (None where the OS has none)."""
    try:
        return round(os.getloadavg()[0], 1)
    except (AttributeError, OSError):
        return None


def utc() -> str:
    """Now, to the minute (UTC), as the markers store it."""
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def move_aside(path: Path, why: str) -> Path:
    """Rename a run directory to ``NAME.<why>-<time>`` beside it; returns the new path."""
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%d-%H%M%S")
    aside = path.with_name(f"{path.name}.{why}-{stamp}")
    path.rename(aside)
    return aside


class FinalPopulation:
    """Runner callback: after the last chunk, save the strategy's population."""

    def __init__(self, total: int):
        self.total = total

    def __call__(self, info: Any) -> None:
        population = getattr(info.states, "population", None)
        if info.run_dir is None or population is None:
            return
        if info.generation >= self.total:
            np.savez(
                Path(info.run_dir) / FINAL_POPULATION,
                population=np.asarray(population),
            )


def experiment_task(exp: Experiment) -> Any:
    """The task ``exp`` runs: the registered one with ``exp.task_fields`` applied."""
    from jaxevo import tasks

    task = tasks.get(exp.task)
    return dataclasses.replace(task, **exp.task_fields) if exp.task_fields else task


def task_file(out: str | Path, exp: Experiment) -> Path:
    """Write the task file of an experiment with static task fields (the runner
    copies it into the run directory)."""
    path = Path(out) / exp.paper / f"{exp.name}.task.py"
    folder = str(Path(out).resolve())
    values = {
        k: v.replace("{out}", folder) if isinstance(v, str) else v
        for k, v in exp.task_fields.items()
    }
    fields = ", ".join(f"{k}={v!r}" for k, v in sorted(values.items()))
    path.write_text(
        f'"""{exp.key}: task {exp.task!r} with {fields} (written by jaxevo '
        'reproduce)."""\n\nimport dataclasses\n\nfrom jaxevo import tasks\n\n'
        f"TASK = dataclasses.replace(tasks.get({exp.task!r}), {fields})\n"
    )
    return path


def _callbacks(exp: Experiment, config: Any) -> list[Callable]:
    """The run's callbacks; the per-generation foraging test runs the run's own task
    and params (its ``--set`` and sweep values), as the runner resolves them."""
    callbacks: list[Callable] = [FinalPopulation(exp.generations)]
    if exp.post == "foraging":
        from jaxevo.runner.config import resolve
        from jaxevo_tasks.foraging import GenerationTest

        plan = resolve(config)
        callbacks.append(GenerationTest(plan.task, point_params=plan.task_params))
    return callbacks


def last_generation_best(path: Path) -> np.ndarray:
    """(S, R, D) elite of the final population (the last generation's best)."""
    with np.load(path / FINAL_POPULATION, allow_pickle=False) as data:
        return np.asarray(data["population"])[:, :, 0]


def _c3(path: Path) -> None:
    from jaxevo.runner import rundir
    from jaxevo_tasks._paper002_c3 import evaluate_run

    best = rundir.read_best(path / rundir.BEST)["genomes"][0]
    out = {}
    for label, genomes in (
        ("last_generation", last_generation_best(path)[0]),
        ("best_so_far", best),
    ):
        result = evaluate_run(path, trials=C3_TRIALS, genomes=genomes)
        out[label] = {k: np.asarray(v).tolist() for k, v in result.scores.items()}
    (path / C3).write_text(json.dumps({"trials": C3_TRIALS, **out}) + "\n")


def _lamp(path: Path) -> None:
    import jax

    from jaxevo.runner import load_config, rundir
    from jaxevo.runner.config import load_run_task
    from jaxevo_tasks.ens3 import lamp_tests

    config = load_config(path)
    task = load_run_task(config, path)
    if config.quick:
        task = task.quick_task()
    best = rundir.read_best(path / rundir.BEST)["genomes"][0]
    seed = task.seed_genome()
    out = {"trials": LAMP_TRIALS, "replications": [], "seed": None}
    for r, genome in enumerate(best):
        result = lamp_tests(task, genome, jax.random.key(100 + r), LAMP_TRIALS)
        out["replications"].append({k: v.tolist() for k, v in result.items()})
    if seed is not None:
        result = lamp_tests(task, seed, jax.random.key(99), LAMP_TRIALS)
        out["seed"] = {k: v.tolist() for k, v in result.items()}
    (path / LAMP).write_text(json.dumps(out) + "\n")


def _reeval(path: Path) -> None:
    import jax

    from jaxevo.runner import load_config
    from jaxevo.runner.config import load_task

    config = load_config(path)
    task = load_task(config.task)
    if config.quick:
        task = task.quick_task()
    genomes = last_generation_best(path)[0]
    params = task.default_params()
    one = jax.vmap(lambda k, g: task.evaluate(k, g, params).fitness, in_axes=(0, None))
    score = jax.jit(jax.vmap(one, in_axes=(0, 0)))
    keys = jax.random.split(jax.random.key(1), genomes.shape[0] * REEVAL_TRIALS)
    keys = keys.reshape(genomes.shape[0], REEVAL_TRIALS)
    fitness = np.asarray(score(keys, genomes))
    (path / REEVAL).write_text(
        json.dumps({"trials": REEVAL_TRIALS, "fitness": fitness.tolist()}) + "\n"
    )


def _run(path: Path, exp: Experiment, out: str | Path, progress: bool) -> None:
    from jaxevo.runner import make_config, run

    task = str(task_file(out, exp).resolve()) if exp.task_fields else exp.task
    config = make_config(
        task,
        generations=exp.generations,
        pop_size=exp.pop_size,
        seeds=exp.seeds,
        strategy_options=dict(exp.strategy_options),
        overrides=dict(exp.overrides),
        sweep={k: list(v) for k, v in exp.sweep.items()},
        chunk=exp.chunk,
        quick=exp.quick,
    )
    run(config, out=path, progress=progress, callbacks=_callbacks(exp, config))


def _online(path: Path, exp: Experiment) -> None:
    from jaxevo_tasks.organism import write_online_run

    task = experiment_task(exp)
    if exp.quick:
        task = task.quick_task()
    prefix = "strategy."
    unknown = sorted(k for k in exp.overrides if not k.startswith(prefix))
    if unknown:
        raise ValueError(f"{exp.key}: online runs take strategy.* overrides only")
    write_online_run(
        path,
        task,
        range(exp.seeds),
        exp.generations,
        pop_size=exp.pop_size,
        strategy_params={k[len(prefix) :]: v for k, v in exp.overrides.items()},
    )


def run_experiment(
    exp: Experiment, out: str | Path, *, progress: bool = False, log=print
) -> Path:
    """Run ``exp`` into its run directory unless it is already finished there."""
    code = code_commit()
    path = run_dir(out, exp)
    if is_done(path) and is_current(path, exp):
        log(f"reproduce: {exp.key}: finished before, kept ({path})")
        return path
    if path.exists():
        why = "stale" if is_done(path) else "unfinished"
        aside = move_aside(path, why)
        reason = " (run with other settings)" if why == "stale" else ""
        article = "a" if why == "stale" else "an"
        log(f"reproduce: {exp.key}: {article} {why} run{reason} moved to {aside}")
    path.parent.mkdir(parents=True, exist_ok=True)
    started, t0, load_start = utc(), time.perf_counter(), _load()
    log(f"reproduce: {exp.key}: running {exp.task} ({started})")
    if exp.post == "online":
        _online(path, exp)
    else:
        _run(path, exp, out, progress)
    if exp.post == "c3":
        _c3(path)
    elif exp.post == "lamp":
        _lamp(path)
    elif exp.task.startswith("rl-"):
        _reeval(path)
    wall = time.perf_counter() - t0
    marker = {
        "experiment": exp.key,
        "settings": settings(exp),
        "machine": machine(),
        "commit": code,
        "started": started,
        "finished": utc(),
        "wall_s": round(wall, 1),
        "load_average": [load_start, _load()],
    }
    (path / MARKER).write_text(json.dumps(marker, indent=1) + "\n")
    log(f"reproduce: {exp.key}: done in {wall:.0f} s")
    return path
