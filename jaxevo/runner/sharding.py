"""Device meshes for the runner: the population axis over every device of every process.

One ``jax.sharding.Mesh`` with axis ``"pop"`` and ``NamedSharding``
along the population. In a single process the mesh holds the first ``n`` local devices;
after ``jax.distributed.initialize`` (``jaxevo.runner.distributed``) it holds the same
number of devices from every process, ordered by process, so one SPMD program spans all
hosts. The compiled run (``jaxevo.runner.compiled``) shards only the evaluation, whose
batch is (sweep points S, replications R, population P); ask / tell run replicated.
The mesh axis splits P when the device count divides it, else R, else S
(``shard_axis``): a population of 100 with 8 replications runs on 8 devices, one
replication each.

CPU fake devices (``XLA_FLAGS=--xla_force_host_platform_device_count=N``, the tests' way
to simulate several devices) share one XLA:CPU thread pool whose size defaults to the
number of cores. jaxlib 0.10's batched LAPACK kernels (``eigh`` in CMA-ES: ``syevd``
through ``ParallelBatchMap``) run on a pool thread and block it waiting for sub-tasks
queued on the same pool; with N devices each inside such a kernel at once no thread is
left to run the sub-tasks and the run hangs. Measured on 2 cores with 4 fake devices and
CMA-ES on a batch of 4 (S x R): hangs with ``NPROC`` 2 to 5 (gdb: every device thread in
``EigenvalueDecompositionSymmetricKernel`` -> ``ParallelBatchMap`` ->
``BlockingCounter::Wait``), finishes with 6 or more; the flag
``--xla_cpu_enable_concurrency_optimized_scheduler=false`` does not help. So it is not
a collective or sharding bug; strategies without batched LAPACK calls (SNES, OpenES,
the GA) are not affected.
``ensure_cpu_thread_pool`` (called when this module is imported, before any backend
exists) sets ``NPROC``, which XLA:CPU reads once to size that pool, to
``cpu_pool_size(N)``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

POP_AXIS = "pop"
# The evaluation batch's axes, in array order (S, R, P), as the CLI names them.
BATCH_AXES = ("sweep points", "seeds", "pop")
_FORCE_DEVICES = re.compile(r"--xla_force_host_platform_device_count=(\d+)")


def forced_host_devices(xla_flags: str | None = None) -> int:
    """The CPU device count forced by ``XLA_FLAGS`` (1 when not forced)."""
    flags = os.environ.get("XLA_FLAGS", "") if xla_flags is None else xla_flags
    found = _FORCE_DEVICES.findall(flags)
    return int(found[-1]) if found else 1


def cpu_pool_size(n_devices: int, cores: int | None = None) -> int:
    """XLA:CPU threads that let ``n_devices`` fake devices each block one in a
    batched LAPACK kernel and still run every sub-task: ``max(cores, 2 n + 2)``, a
    margin over the measured need (4 devices: 6; 8 devices: 9)."""
    if cores is None:
        cores = _cores()
    return max(cores, 2 * n_devices + 2)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def backend_started() -> bool:
    """True once JAX has created its backends (XLA flags and NPROC are then fixed)."""
    from jax._src import xla_bridge

    started = getattr(xla_bridge, "backends_are_initialized", None)
    if started is None:  # an older or newer JAX without the helper
        return bool(getattr(xla_bridge, "_backends", None))
    return bool(started())


def ensure_cpu_thread_pool() -> bool:
    """Set ``NPROC`` for fake CPU devices before the backend starts; True if set.

    Leaves an explicit ``NPROC`` alone, and does nothing without forced host devices
    or once a backend exists (XLA reads ``NPROC`` only when it creates the CPU client).
    """
    n_devices = forced_host_devices()
    if n_devices <= 1 or "NPROC" in os.environ or backend_started():
        return False
    os.environ["NPROC"] = str(cpu_pool_size(n_devices))
    return True


def host_device_env(
    n_devices: int, env: Mapping[str, str] | None = None
) -> dict[str, str]:
    """A subprocess environment with ``n_devices`` CPU devices (XLA_FLAGS, NPROC).

    Args:
        n_devices: fake CPU devices the subprocess sees.
        env: the environment to start from (default ``os.environ``); its own
            ``--xla_force_host_platform_device_count`` is replaced.
    """
    if n_devices < 1:
        raise ValueError(f"n_devices must be >= 1, got {n_devices}")
    out = dict(os.environ if env is None else env)
    flags = _FORCE_DEVICES.sub("", out.get("XLA_FLAGS", "")).split()
    flags.append(f"--xla_force_host_platform_device_count={n_devices}")
    out["XLA_FLAGS"] = " ".join(flags)
    out["JAX_PLATFORMS"] = out.get("JAX_PLATFORMS") or "cpu"
    out["NPROC"] = str(cpu_pool_size(n_devices))
    return out


def shard_axis(
    n_devices: int, pop_size: int, n_seeds: int = 1, n_points: int = 1
) -> int | None:
    """The evaluation batch axis (0 = sweep points, 1 = seeds, 2 = population) that
    ``n_devices`` split evenly: the population first, None if no axis divides."""
    for axis, size in ((2, pop_size), (1, n_seeds), (0, n_points)):
        if size % n_devices == 0:
            return axis
    return None


def plan_devices(
    requested: int | None,
    pop_size: int,
    *,
    n_global: int,
    n_local: int,
    n_processes: int,
    n_seeds: int = 1,
    n_points: int = 1,
    per_evaluation: int = 1,
) -> int:
    """How many devices shard the evaluation; ValueError (one line).

    Args:
        requested: ``RunConfig.devices`` (None = every device of every process).
        pop_size, n_seeds, n_points: the evaluation batch (P, R, S); one of them must
            be divisible by the device count (see ``shard_axis``).
        per_evaluation: individuals evaluated together (a team's K): the batch's
            population axis holds ``pop_size / per_evaluation`` evaluations.
        n_global, n_local, n_processes: ``jax.device_count()``,
            ``jax.local_device_count()``, ``jax.process_count()``.
    Returns:
        the total device count of the mesh (the same share of it on every process).
    """
    n_devices = n_global if requested is None else requested
    if n_processes == 1 and n_devices > n_local:
        raise ValueError(
            f"devices={n_devices} but only {n_local} local device(s) exist; "
            f"use --devices 1..{n_local}"
        )
    if n_processes > 1 and (n_devices % n_processes or n_devices > n_global):
        counts = range(n_processes, n_global + 1, n_processes)
        raise ValueError(
            f"devices={n_devices} must be a multiple of the {n_processes} processes "
            f"and at most their {n_global} devices; use --devices "
            f"{', '.join(str(c) for c in counts)} or leave it unset"
        )
    batch = pop_size // per_evaluation
    if shard_axis(n_devices, batch, n_seeds, n_points) is None:
        unit = n_devices * per_evaluation
        lower = pop_size - pop_size % unit
        step = n_processes  # a mesh takes the same number from every process
        fits = [
            d
            for d in range(step, n_devices, step)
            if shard_axis(d, batch, n_seeds, n_points) is not None
        ]
        fewer = f" or --devices {max(fits)}" if fits else ""
        what = f"pop {pop_size}"
        if per_evaluation > 1:
            what = f"pop {pop_size} ({batch} teams of {per_evaluation})"
        raise ValueError(
            f"{what} is not divisible by the {n_devices} devices it is "
            f"sharded over, nor are the {n_seeds} seeds or {n_points} sweep points; "
            f"use a multiple of {unit} (e.g. --pop {max(lower, unit)} or "
            f"{lower + unit}, or --seeds {n_devices}){fewer}"
        )
    return n_devices


def check_devices(
    requested: int | None,
    pop_size: int,
    n_seeds: int = 1,
    n_points: int = 1,
    per_evaluation: int = 1,
) -> int:
    """``plan_devices`` for this process's JAX runtime (see there)."""
    return plan_devices(
        requested,
        pop_size,
        n_global=jax.device_count(),
        n_local=jax.local_device_count(),
        n_processes=jax.process_count(),
        n_seeds=n_seeds,
        n_points=n_points,
        per_evaluation=per_evaluation,
    )


def mesh_devices(n_devices: int) -> list:
    """``n_devices`` devices, the same number from every process, ordered by process."""
    n_processes = jax.process_count()
    if n_processes == 1:
        return list(jax.local_devices()[:n_devices])
    per_process = n_devices // n_processes
    chosen = []
    for process in range(n_processes):
        own = [d for d in jax.devices() if d.process_index == process]
        chosen += sorted(own, key=lambda d: d.id)[:per_process]
    return chosen


def make_mesh(n_devices: int) -> Mesh:
    """A 1-d mesh, axis ``"pop"``, over ``mesh_devices(n_devices)``."""
    return Mesh(np.asarray(mesh_devices(n_devices)), (POP_AXIS,))


def replicated(mesh: Mesh) -> NamedSharding:
    """Every device holds the whole array."""
    return NamedSharding(mesh, PartitionSpec())


def along_population(mesh: Mesh, axis: int) -> NamedSharding:
    """Array axis ``axis`` (the population) split over the mesh's ``"pop"`` axis."""
    return NamedSharding(mesh, PartitionSpec(*([None] * axis), POP_AXIS))


ensure_cpu_thread_pool()
