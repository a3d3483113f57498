"""Looking at a run directory: ``replay`` the best individual (optionally in a changed
environment) through the task's drawing hook, and ``table`` the results for ``jaxevo
show``. Both work on finished, running and killed runs (they read metrics.csv and
best_genomes.npz, never the checkpoint).
"""

from __future__ import annotations

import dataclasses
import inspect as inspect_module
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxevo.runner import params as P
from jaxevo.runner import rundir
from jaxevo.runner.config import (
    MAX_SEED,
    check_int,
    load_run_task,
    load_task,
    make_config,
    make_strategy,
    params_for_point,
)
from jaxevo.runner.evolve import load_config
from jaxevo.runner.params import split_key, sweep_points
from jaxevo.tasks import Task

REPLAY_SUFFIXES = (".png", ".gif", ".mp4")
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
    """Re-run one best genome and draw it to ``out`` (.png, .gif or .mp4).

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
    check_int("seed", seed, 0, MAX_SEED, interval=True)
    out = Path(out)
    if out.suffix.lower() not in REPLAY_SUFFIXES:
        raise ValueError(f"--out {out} must end in {' or '.join(REPLAY_SUFFIXES)}")
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: directory {out.parent} does not exist")
    if out.suffix.lower() == ".mp4":
        from jaxevo.plot.curves import check_mp4

        check_mp4()
    path = rundir.existing(run_dir)
    config = load_config(path)
    task = task or load_run_task(config, path)
    if type(task).rollout is Task.rollout:
        raise ValueError(
            f"cannot replay: task {task.name!r} defines no rollout (add a rollout "
            "method to replay it, see docs/TASKS.md)"
        )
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
    with warnings.catch_warnings():  # all-NaN columns (every individual invalid)
        warnings.simplefilter("ignore", RuntimeWarning)
        last = _rows(rows, config, points, metrics, path)
        extra = [n for n in QD_COLUMNS if f"strategy_{n}" in last]
        header += [n.replace("_", " ") for n in extra]
        for point, row in enumerate(rows):
            row += [_num(np.nanmean(last[f"strategy_{n}"][point])) for n in extra]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        lines.append("  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)))
    lines += _coevolution_lines(path, names, last)
    return "\n".join(lines)


def _rows(rows, config, points, metrics, path) -> dict[str, np.ndarray]:
    """Append one table row per sweep point; returns the last generation's metrics."""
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
    return last


def _coevolution_lines(path: Path, names, last) -> list[str]:
    """A co-evolution run's second population and its tournament plots."""
    from jaxevo.analysis.coevolution import PLOT_FILES

    if not (path / rundir.GENERATION_BEST).is_file():
        return []
    seconds = [n[: -len("_best_so_far")] for n in names if n.endswith("_best_so_far")]
    lines = []
    for name in seconds:
        best = last[f"{name}_best_so_far"].astype(np.float64)
        lines.append(
            f"{name} (second population): best-so-far mean {_num(np.nanmean(best))}, "
            f"max {_num(np.nanmax(best))} (the first table is the first population)"
        )
    plots = [path / rundir.PLOTS / f for f in PLOT_FILES]
    found = [str(p) for p in plots if p.is_file()]
    if found:
        lines.append("co-evolution plots: " + ", ".join(found))
    else:
        lines.append("co-evolution plots: not written yet (the run is unfinished)")
    return lines


def _num(x: Any) -> str:
    return f"{float(x):.5g}"


def task_parameters(name_or_path: str) -> str:
    """Text for ``jaxevo list TASK``: every parameter of a task with its type, default
    and how to change it (params for ``--set`` / ``--sweep``, strategy params, static
    fields, ``--quick`` overrides, runner defaults)."""
    task = load_task(name_or_path)
    config = make_config(task)
    strategy = make_strategy(config, task)
    task_params, strategy_params = params_for_point(task, strategy, config, {})
    docs = {**_attribute_docs(type(task_params)), **_attribute_docs(type(task))}
    defaults = task.runner_defaults()
    quick = dict(task.quick)
    runner = ", ".join(
        f"{k} {v}" + (f" (--quick {quick[k]})" if k in quick else "")
        for k, v in defaults.items()
    )
    lines = [
        f"{task.name}: {task.description}",
        f"genome {task.genome_kind} x {task.genome_size}, strategy {config.strategy}; "
        f"{runner} (flags --generations, --pop, --seeds)",
        "",
        "params: --set KEY=VALUE or --sweep KEY=V1,V2,... (a vector: all elements, or "
        "one with KEY[i]=VALUE)",
    ]
    rows = []
    for key, leaf in zip(
        P.valid_keys(task_params, {}), P.leaf_paths(task_params).values(), strict=True
    ):
        doc = docs.get(key.split(".")[1], "") if key.startswith("task.") else ""
        rows.append((key, _type_name(leaf), _default_text(leaf), doc))
    lines += _columns(rows)
    lines += [
        "",
        f"strategy params of {config.strategy} (the task's settings applied): --set / "
        "--sweep strategy.KEY=...",
    ]
    lines += _columns(
        [
            (f"strategy.{k}", _type_name(v), _default_text(v), "")
            for k, v in P.leaf_paths(strategy_params).items()
        ]
    )
    fields = dataclasses.fields(task) if dataclasses.is_dataclass(task) else ()
    if fields:
        lines += [
            "",
            "static fields (fix shapes or loop lengths: not --set; change them in a "
            "task file, see docs/TASKS.md):",
        ]
        rows = []
        for field in fields:
            value = getattr(task, field.name)
            note = f"--quick: {quick[field.name]!r}; " if field.name in quick else ""
            rows.append(
                (
                    field.name,
                    str(field.type),
                    _short(repr(value)),
                    note + docs.get(field.name, ""),
                )
            )
        lines += _columns(rows)
    return "\n".join(lines)


def _attribute_docs(cls: type) -> dict[str, str]:
    """``name -> first line`` of the ``Attributes:`` section of a class docstring."""
    out: dict[str, str] = {}
    text = inspect_module.getdoc(cls) or ""
    if "Attributes:" not in text:
        return out
    for line in text.split("Attributes:", 1)[1].splitlines():
        match = re.match(r"^\s{4}([\w, ]+): (.*)$", line)
        if match:
            for name in match[1].split(","):
                out.setdefault(name.strip(), match[2].strip().replace("``", ""))
    return out


def _type_name(leaf: Any) -> str:
    array = np.asarray(leaf)
    shape = "" if array.ndim == 0 else f"[{','.join(map(str, array.shape))}]"
    return f"{P.canonical_dtype(leaf).name}{shape}"


def _default_text(leaf: Any) -> str:
    array = np.asarray(leaf)
    if array.ndim == 0:
        return f"{array.item():.6g}" if array.dtype.kind == "f" else str(array.item())
    flat = array.reshape(-1)
    if flat.size and np.all(flat == flat[0]):
        first = flat[0].item()
        first = f"{first:.6g}" if array.dtype.kind == "f" else str(first)
        return f"{first} (all {flat.size})"
    return _short(np.array2string(array.reshape(-1), precision=4, separator=", "))


def _short(text: str, width: int = 40) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _columns(rows: list[tuple[str, ...]]) -> list[str]:
    """Rows as aligned text lines, indented; the last column (a note) unpadded."""
    if not rows:
        return ["  (none)"]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    lines = []
    for row in rows:
        cells = [c.ljust(w) for c, w in zip(row[:-1], widths, strict=True)]
        lines.append(("  " + "  ".join([*cells, row[-1]])).rstrip())
    return lines
