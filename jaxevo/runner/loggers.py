"""Optional logging integrations beside the run's metrics.csv: TensorBoard and
Weights & Biases. Both are off by default and optional extras:

- ``"tensorboard"``: scalars written with ``tensorboardX`` into ``<run_dir>/tensorboard``
  (``pip install jaxevo[tensorboard]``); the config is logged once as text.
- ``"wandb"``: a ``wandb`` run (``pip install jaxevo[wandb]``) with the config, in
  ``mode`` taken from ``config["wandb_mode"]``, else the ``WANDB_MODE`` environment
  variable, else ``"offline"`` (no network needed; ``wandb sync`` uploads later);
  ``config["wandb_project"]`` names the project (default ``"jaxevo"``).

``make_loggers(names, run_dir, config)`` builds them; each has ``log(generation,
metrics)`` and ``close()``. ``chunk_scalars`` turns a chunk's metrics (name -> (n, S, R)
arrays, as in ``ChunkInfo``) into one scalar dict per generation, and
``LoggerCallback`` is a runner callback that logs every chunk.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

LOGGERS = ("tensorboard", "wandb")
WANDB_MODES = ("offline", "online", "disabled")


class Logger(Protocol):
    """What a logger does: one dict of scalars per generation, then ``close``."""

    def log(self, generation: int, metrics: Mapping[str, float]) -> None: ...

    def close(self) -> None: ...


def _scalars(metrics: Mapping[str, Any]) -> dict[str, float]:
    out = {}
    for name, value in metrics.items():
        v = float(np.asarray(value))
        out[str(name)] = v
    return out


def _import(module: str, extra: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module.split(".")[0]:
            raise
        raise ValueError(
            f"--log {extra} needs the {module.split('.')[0]!r} package: "
            f"pip install jaxevo[{extra}]"
        ) from None


class TensorBoardLogger:
    """Scalars per generation into ``<run_dir>/tensorboard`` (tensorboardX)."""

    def __init__(self, run_dir: str | Path, config: Mapping[str, Any]):
        tbx = _import("tensorboardX", "tensorboard")
        self.log_dir = Path(run_dir) / "tensorboard"
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._writer = tbx.SummaryWriter(logdir=str(self.log_dir))
        text = json.dumps(dict(config), indent=1, sort_keys=True, default=str)
        self._writer.add_text("config", f"```\n{text}\n```", 0)

    def log(self, generation: int, metrics: Mapping[str, float]) -> None:
        """Add every metric as a scalar at step ``generation``."""
        for name, value in _scalars(metrics).items():
            self._writer.add_scalar(name, value, int(generation))

    def close(self) -> None:
        """Flush and close the event file."""
        self._writer.flush()
        self._writer.close()


class WandbLogger:
    """A Weights & Biases run; offline unless the config or WANDB_MODE say otherwise."""

    def __init__(self, run_dir: str | Path, config: Mapping[str, Any]):
        wandb = _import("wandb", "wandb")
        mode = config.get("wandb_mode") or os.environ.get("WANDB_MODE") or "offline"
        if mode not in WANDB_MODES:
            raise ValueError(
                f"wandb mode {mode!r} is invalid; choose one of {', '.join(WANDB_MODES)}"
            )
        self.mode = mode
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        self._run = wandb.init(
            project=str(config.get("wandb_project") or "jaxevo"),
            name=run_dir.name,
            dir=str(run_dir),
            config=dict(config),
            mode=mode,
        )

    def log(self, generation: int, metrics: Mapping[str, float]) -> None:
        """Log the metrics at step ``generation``."""
        self._run.log(_scalars(metrics), step=int(generation))

    def close(self) -> None:
        """Finish the run."""
        self._run.finish()


_BUILDERS = {"tensorboard": TensorBoardLogger, "wandb": WandbLogger}


PACKAGES = {"tensorboard": "tensorboardX", "wandb": "wandb"}  # logger -> its package


def _available(package: str) -> bool:
    """Importable without importing it (a module already in sys.modules counts)."""
    if package in sys.modules:
        return sys.modules[package] is not None
    return importlib.util.find_spec(package) is not None


def check_names(names: Sequence[str] | str) -> list[str]:
    """The cleaned logger names (a sequence or "a,b"), checked before any run starts.

    Raises:
        ValueError: an unknown name, a repeated one, or a missing optional package
            (naming the ``pip install jaxevo[...]`` that provides it).
    """
    if isinstance(names, str):
        names = names.split(",")
    cleaned = [n.strip() for n in names if n.strip()]
    unknown = [n for n in cleaned if n not in _BUILDERS]
    if unknown:
        raise ValueError(
            f"unknown logger(s) {unknown}; choose from {', '.join(LOGGERS)}"
        )
    if len(set(cleaned)) != len(cleaned):
        raise ValueError(f"logger names repeat in {cleaned}; give each once")
    for name in cleaned:
        if not _available(PACKAGES[name]):
            raise ValueError(
                f"--log {name} needs the {PACKAGES[name]!r} package: "
                f"pip install jaxevo[{name}]"
            )
    return cleaned


def make_loggers(
    names: Sequence[str], run_dir: str | Path, config_dict: Mapping[str, Any]
) -> list[Logger]:
    """One logger per name (``"tensorboard"``, ``"wandb"``); empty names give none.

    Raises:
        ValueError: an unknown name, a repeated one, or a missing optional package
            (naming the ``pip install jaxevo[...]`` that provides it).
    """
    cleaned = check_names(names)
    loggers: list[Logger] = []
    try:
        for name in cleaned:
            loggers.append(_BUILDERS[name](run_dir, config_dict))
    except BaseException:
        for logger in loggers:
            logger.close()
        raise
    return loggers


def chunk_scalars(
    metrics: Mapping[str, Any], first_generation: int
) -> list[tuple[int, dict[str, float]]]:
    """Per generation of a chunk, one scalar per metric and sweep point.

    Args:
        metrics: name -> (n, S, R) array (n generations, S sweep points, R
            replications), e.g. ``ChunkInfo.metrics``.
        first_generation: the generation of row 0.
    Returns:
        ``[(generation, {name: value})]``; the value is the mean over replications of
        the finite entries (NaN if none), ``name`` with ``/point<s>`` when S > 1, and
        for ``best_so_far`` also ``best_so_far_max`` (the best replication).
    """
    arrays = {k: np.asarray(v, np.float64) for k, v in metrics.items()}
    if not arrays:
        return []
    n = min(a.shape[0] for a in arrays.values())
    out = []
    for row in range(n):
        values: dict[str, float] = {}
        for name, a in arrays.items():
            a = (
                a.reshape(a.shape[0], -1, a.shape[-1])
                if a.ndim >= 2
                else a[:, None, None]
            )
            for s in range(a.shape[1]):
                suffix = f"/point{s}" if a.shape[1] > 1 else ""
                finite = a[row, s][np.isfinite(a[row, s])]
                values[name + suffix] = (
                    float(finite.mean()) if finite.size else math.nan
                )
                if name == "best_so_far":
                    values["best_so_far_max" + suffix] = (
                        float(finite.max()) if finite.size else math.nan
                    )
        out.append((first_generation + row, values))
    return out


class LoggerCallback:
    """A runner callback (``evolve(callbacks=[...])``) that logs every chunk."""

    def __init__(self, loggers: Sequence[Logger]):
        self.loggers = list(loggers)

    def __call__(self, info: Any) -> None:
        metrics = info.metrics
        n = min((np.shape(v)[0] for v in metrics.values()), default=0)
        for generation, values in chunk_scalars(metrics, info.generation - n):
            for logger in self.loggers:
                logger.log(generation, values)

    def close(self) -> None:
        """Close every logger."""
        for logger in self.loggers:
            logger.close()
