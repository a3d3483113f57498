"""Repeatable GPU runs: the same key gives the same result on a GPU too.

XLA's GPU scatter-adds (MuJoCo MJX's contact and inertia sums, archive insertions) use
atomics by default, whose order varies from run to run, so the same key gave other
trajectories. ``request_deterministic_gpu`` adds ``--xla_gpu_deterministic_ops=true`` to
``XLA_FLAGS``; the ``jaxevo`` command does so before JAX starts
(``JAXEVO_GPU_DETERMINISTIC=0`` opts out), and a Python user calls it before the first
JAX computation. It changes nothing on a CPU. This module imports nothing but the
standard library, so the command line starts without loading JAX.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

DETERMINISTIC_GPU_FLAG = "--xla_gpu_deterministic_ops=true"


def request_deterministic_gpu(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Add ``DETERMINISTIC_GPU_FLAG`` to ``XLA_FLAGS`` unless the user set a GPU
    determinism flag already or ``JAXEVO_GPU_DETERMINISTIC=0``; returns whether it was
    added. Only a JAX backend started afterwards sees it (call before computing)."""
    if environ.get("JAXEVO_GPU_DETERMINISTIC", "1") == "0":
        return False
    flags = environ.get("XLA_FLAGS", "")
    if "deterministic_ops" in flags or "exclude_nondeterministic_ops" in flags:
        return False
    environ["XLA_FLAGS"] = f"{flags} {DETERMINISTIC_GPU_FLAG}".strip()
    return True
