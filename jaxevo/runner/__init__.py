"""The runner: ``evolve`` / ``resume`` a task into a run directory, ``replay`` its best
individual, ``show`` its results (see ``jaxevo.runner.evolve`` for the loop)."""

from jaxevo.runner.config import Plan, RunConfig, make_config, resolve
from jaxevo.runner.evolve import (
    ChunkInfo,
    RunResult,
    evolve,
    load_config,
    resume,
    run,
)

__all__ = [
    "ChunkInfo",
    "Plan",
    "RunConfig",
    "RunResult",
    "evolve",
    "load_config",
    "make_config",
    "resolve",
    "resume",
    "run",
]
