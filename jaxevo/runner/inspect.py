"""Looking at a run directory: ``replay`` the best individual (optionally in a changed
environment) through the task's drawing hook, and ``table`` the results for ``jaxevo
show``. Both work on finished, running and killed runs (they read metrics.csv and
best_genomes.npz, never the checkpoint).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxevo.runner import rundir
from jaxevo.runner.config import load_task, make_strategy, params_for_point
from jaxevo.runner.evolve import load_config
from jaxevo.runner.params import split_key, sweep_points
from jaxevo.tasks import Task

REPLAY_SUFFIXES = (".png", ".gif")
# Quality-diversity / multi-objective metrics shown (mean over seeds) when logged.
QD_COLUMNS = ("qd_score", "coverage", "archive_size", "novelty_mean", "hypervolume")


def replay(
    run_dir: str | Path,
    out: str | Path,
    *,
    replication: int = 0,
    sweep_point: int = 0,
    overrides: Mapping[str, Any] | None = None,
    seed: int = 0,
    task: Task | None = None,
) -> dict[str, np.ndarray]:
    """Re-run one best genome and draw it to ``out`` (.png or .gif).

    Args:
        run_dir: the run directory.
        out: the picture to write.
        replication, sweep_point: which best genome.
        overrides: task / env keys changed for the replay only (e.g. a darker wall).
        seed: the key of the replayed episode.
        task: the Task object when the run's task is neither registered nor a file.
    Returns:
        the rollout (name -> per-step array).
    """
    out = Path(out)
    if out.suffix.lower() not in REPLAY_SUFFIXES:
        raise ValueError(f"--out {out} must end in {' or '.join(REPLAY_SUFFIXES)}")
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: directory {out.parent} does not exist")
    path = rundir.existing(run_dir)
    config = load_config(path)
    task = task or load_task(config.task)
    if config.quick:
        task = task.quick_task()
    best = rundir.read_best(path / rundir.BEST)
    n_points, n_seeds = best["fitness"].shape
    _check_index("--replication", replication, n_seeds)
    _check_index("--sweep-point", sweep_point, n_points)
    points = sweep_points(config.sweep)
    if len(points) != n_points:
        raise ValueError(f"{path / rundir.BEST} does not match {path / rundir.CONFIG}")
    overrides = dict(overrides or {})
    for key in overrides:
        scope, _ = split_key(key)
        if scope != "task":
            raise ValueError(
                f"replay changes only task./env. keys (the environment), not {key!r}"
            )
    strategy = make_strategy(config, task)
    task_params, _ = params_for_point(
        task, strategy, config, points[sweep_point], overrides
    )
    genome = best["genomes"][sweep_point, replication]
    try:
        rollout = jax.jit(task.rollout)(jax.random.key(seed), genome, task_params)
    except NotImplementedError as err:
        raise ValueError(f"cannot replay: {err}") from None
    rollout = {k: np.asarray(v) for k, v in jax.device_get(rollout).items()}
    task.render_replay(rollout, out, task_params)
    return rollout


def _check_index(flag: str, value: int, n: int) -> None:
    if not 0 <= value < n:
        raise ValueError(f"{flag} {value} is out of range; valid: 0..{n - 1}")


def table(run_dir: str | Path) -> str:
    """A plain-text table of a run: per sweep point the best-so-far across seeds, and
    the final QD / MO metrics (``QD_COLUMNS``, mean over seeds) when the run logs them."""
    path = rundir.existing(run_dir)
    config = load_config(path)
    names, metrics = rundir.read_metrics(path / rundir.METRICS)
    for needed in ("best_so_far", "mean", "network_size"):
        if needed not in names:
            raise ValueError(f"{path / rundir.METRICS} is corrupt (no {needed} column)")
    done = metrics["best_so_far"].shape[0]
    status = "finished" if done >= config.generations else "unfinished"
    lines = [
        f"run {path}: task {config.task}, strategy {config.strategy}, pop "
        f"{config.pop_size}, {len(config.seeds)} seed(s), {done}/{config.generations} "
        f"generations ({status})"
    ]
    if done == 0:
        lines.append("no generation finished yet")
        return "\n".join(lines)
    points = sweep_points(config.sweep)
    header = [
        "point",
        *config.sweep,
        "best mean",
        "best std",
        "best max",
        "seed",
        "pop mean",
        "net size",
    ]
    rows = []
    last = {n: metrics[n][-1] for n in metrics}
    if len(points) != last["best_so_far"].shape[0]:
        raise ValueError(
            f"{path / rundir.METRICS} does not match {path / rundir.CONFIG}"
        )
    for s, point in enumerate(points):
        best = last["best_so_far"][s].astype(np.float64)
        finite = np.where(np.isfinite(best), best, -np.inf)
        top = int(np.argmax(finite))
        rows.append(
            [str(s), *(str(point[k]) for k in config.sweep)]
            + [
                _num(np.nanmean(best)),
                _num(np.nanstd(best)),
                _num(best[top]),
                str(config.seeds[top]),
                _num(np.nanmean(last["mean"][s])),
                _num(last["network_size"][s, top]),
            ]
        )
    extra = [n for n in QD_COLUMNS if f"strategy_{n}" in last]
    header += [n.replace("_", " ") for n in extra]
    for s, row in enumerate(rows):
        row += [_num(np.nanmean(last[f"strategy_{n}"][s])) for n in extra]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        lines.append("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)))
    return "\n".join(lines)


def _num(x: Any) -> str:
    return f"{float(x):.5g}"
