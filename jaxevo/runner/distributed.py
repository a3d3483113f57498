"""Several processes (hosts) in one run through ``jax.distributed``.

One process per host runs the same ``jaxevo run`` command; ``initialize`` connects it to
the coordinator (process 0's ``host:port``) before JAX creates its backends, after which
``jax.devices()`` lists every process's devices and the runner's mesh
(``jaxevo.runner.sharding.make_mesh``) spans them all. Every process computes the same
SPMD program; only process 0 (``is_primary``) writes the run directory and prints.

Where the three numbers come from, first found wins: the command-line flags
(``--coordinator HOST:PORT --num-processes N --process-id I``), the environment
(``JAXEVO_COORDINATOR``, ``JAXEVO_NUM_PROCESSES``, ``JAXEVO_PROCESS_ID``), or, with the
coordinator ``auto``, JAX's cluster detection (SLURM, Open MPI, ...). docs/DISTRIBUTED.md
gives the launch.

Joining waits at most ``--distributed-timeout`` seconds (``JAXEVO_DISTRIBUTED_TIMEOUT``,
default 300) for every process. JAX's own timeout aborts the whole process from C++ with
a stack trace, so ``initialize`` can run a watchdog that fires first (``on_timeout``)
and JAX's deadline is set a little later.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import threading
from collections.abc import Callable, Mapping
from typing import Any

import jax

from jaxevo.runner import sharding

ENV_COORDINATOR = "JAXEVO_COORDINATOR"
ENV_NUM_PROCESSES = "JAXEVO_NUM_PROCESSES"
ENV_PROCESS_ID = "JAXEVO_PROCESS_ID"
ENV_TIMEOUT = "JAXEVO_DISTRIBUTED_TIMEOUT"
AUTO = "auto"
DEFAULT_TIMEOUT_S = 300
# Seconds JAX's own join deadline (a C++ abort) is set after the watchdog's.
_JAX_GRACE_S = 30


@dataclasses.dataclass(frozen=True)
class Cluster:
    """Where this process sits in a multi-process run.

    Attributes:
        coordinator: process 0's ``host:port``, or ``"auto"`` for JAX's detection.
        num_processes: processes in the run (None only with ``"auto"``).
        process_id: this process's index, 0 .. num_processes - 1 (None with ``"auto"``).
    """

    coordinator: str
    num_processes: int | None = None
    process_id: int | None = None


def _as_int(name: str, value: Any) -> int | None:
    if value is None or value == "":
        return None
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        return int(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an integer, got {value!r}") from None


def make_cluster(
    coordinator: str | None,
    num_processes: int | str | None = None,
    process_id: int | str | None = None,
) -> Cluster | None:
    """A validated Cluster, or None when nothing asks for several processes.

    Raises ValueError (one line) for a missing coordinator, a malformed ``host:port``,
    ``num_processes < 1`` or a process id outside ``0 .. num_processes - 1``.
    """
    num = _as_int("--num-processes", num_processes)
    pid = _as_int("--process-id", process_id)
    if not coordinator:
        if num is None and pid is None:
            return None
        raise ValueError(
            "--num-processes / --process-id need --coordinator HOST:PORT (process 0's "
            f"address) or {ENV_COORDINATOR}; use --coordinator auto on SLURM / MPI"
        )
    if coordinator != AUTO:
        host, _, port = coordinator.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(
                f"--coordinator must be HOST:PORT (e.g. 10.0.0.1:1234) or {AUTO}, "
                f"got {coordinator!r}"
            )
        if num is None or pid is None:
            raise ValueError(
                f"--coordinator {coordinator} needs --num-processes N and --process-id "
                f"I (or {ENV_NUM_PROCESSES} / {ENV_PROCESS_ID})"
            )
    if num is not None and num < 1:
        raise ValueError(f"--num-processes must be >= 1, got {num}")
    if pid is not None and (pid < 0 or (num is not None and pid >= num)):
        top = "N - 1" if num is None else str(num - 1)
        raise ValueError(f"--process-id must be in 0..{top}, got {pid}")
    return Cluster(coordinator, num, pid)


def from_env(env: Mapping[str, str] | None = None) -> Cluster | None:
    """The Cluster that ``JAXEVO_COORDINATOR`` / ``_NUM_PROCESSES`` / ``_PROCESS_ID``
    describe, or None when they are unset."""
    env = os.environ if env is None else env
    return make_cluster(
        env.get(ENV_COORDINATOR) or None,
        env.get(ENV_NUM_PROCESSES),
        env.get(ENV_PROCESS_ID),
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--coordinator``, ``--num-processes``, ``--process-id`` to a parser."""
    parser.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help=f"process 0's address for a multi-process run, or {AUTO} (SLURM, MPI); "
        f"default ${ENV_COORDINATOR}",
    )
    parser.add_argument(
        "--num-processes",
        type=int,
        metavar="N",
        help=f"processes in the run (one per host); default ${ENV_NUM_PROCESSES}",
    )
    parser.add_argument(
        "--process-id",
        type=int,
        metavar="I",
        help=f"this process's index 0..N-1; default ${ENV_PROCESS_ID}",
    )
    parser.add_argument(
        "--distributed-timeout",
        type=int,
        metavar="SECONDS",
        help="seconds to wait for every process to join; default "
        f"${ENV_TIMEOUT} or {DEFAULT_TIMEOUT_S}",
    )


def from_args(
    args: argparse.Namespace, env: Mapping[str, str] | None = None
) -> Cluster | None:
    """The Cluster from ``add_arguments``'s flags, each unset flag from the env."""
    env = os.environ if env is None else env

    def pick(flag: str, name: str) -> Any:
        value = getattr(args, flag, None)
        return env.get(name) if value is None else value

    return make_cluster(
        pick("coordinator", ENV_COORDINATOR) or None,
        pick("num_processes", ENV_NUM_PROCESSES),
        pick("process_id", ENV_PROCESS_ID),
    )


def timeout_from_args(
    args: argparse.Namespace, env: Mapping[str, str] | None = None
) -> int:
    """Seconds to wait for the processes to join: ``--distributed-timeout``, else
    ``JAXEVO_DISTRIBUTED_TIMEOUT``, else 300; ValueError unless an int >= 1."""
    env = os.environ if env is None else env
    value = getattr(args, "distributed_timeout", None)
    name = "--distributed-timeout"
    if value is None:
        value, name = env.get(ENV_TIMEOUT) or DEFAULT_TIMEOUT_S, ENV_TIMEOUT
    seconds = _as_int(name, value)
    if seconds is None or seconds < 1:
        raise ValueError(f"{name} must be an integer >= 1 (seconds), got {value!r}")
    return seconds


def check_coordinator_host(cluster: Cluster) -> None:
    """ValueError (one line) when the coordinator's host name does not resolve."""
    if cluster.coordinator == AUTO:
        return
    host, _, port = cluster.coordinator.rpartition(":")
    try:
        socket.getaddrinfo(host.strip("[]"), int(port))
    except (OSError, UnicodeError) as err:
        raise ValueError(
            f"--coordinator {cluster.coordinator}: host {host!r} does not resolve "
            f"({err}); give process 0's address as HOST:PORT"
        ) from None


def timeout_message(cluster: Cluster, timeout_s: int) -> str:
    """The one line that says the processes did not join in time, and the fix."""
    where = (
        "JAX's cluster detection"
        if cluster.coordinator == AUTO
        else f"coordinator {cluster.coordinator}"
    )
    who = (
        "this process"
        if cluster.process_id is None
        else f"process {cluster.process_id} of {cluster.num_processes}"
    )
    return (
        f"{who} found no complete run through {where} within {timeout_s} s: start "
        "every process with the same --coordinator (process 0's HOST:PORT, reachable "
        "from every host) and --num-processes, or wait longer with "
        f"--distributed-timeout SECONDS / {ENV_TIMEOUT}"
    )


def is_initialized() -> bool:
    """True once ``jax.distributed.initialize`` has connected this process."""
    from jax._src import distributed as jax_distributed

    return jax_distributed.global_state.client is not None


def initialize(
    cluster: Cluster | None,
    *,
    timeout_s: int = DEFAULT_TIMEOUT_S,
    on_timeout: Callable[[str], None] | None = None,
) -> bool:
    """Connect this process to the run's coordinator; True if it is now connected.

    Must run before anything creates JAX's backends (importing ``tasks``, any array
    operation). None does nothing; a second call is a no-op.

    Args:
        cluster: from ``make_cluster`` / ``from_env`` / ``from_args``.
        timeout_s: seconds to wait for every process to join.
        on_timeout: called from a watchdog thread with ``timeout_message`` once
            ``timeout_s`` passes without every process joined; it should end the
            process (``os._exit``), as JAX aborts it ``_JAX_GRACE_S`` later. None:
            JAX's abort at ``timeout_s``.
    """
    if cluster is None:
        return False
    if is_initialized():
        return True
    if sharding.backend_started():
        raise ValueError(
            "jax.distributed must start before JAX runs anything: call "
            "jaxevo.runner.distributed.initialize before importing tasks or using jax"
        )
    if getattr(jax.config, "jax_cpu_collectives_implementation", "") is None:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")  # jax < 0.5
    check_coordinator_host(cluster)
    auto = cluster.coordinator == AUTO
    watchdog = None
    if on_timeout is not None:
        message = timeout_message(cluster, timeout_s)
        watchdog = threading.Timer(timeout_s, on_timeout, args=(message,))
        watchdog.daemon = True
        watchdog.start()
    try:
        jax.distributed.initialize(
            coordinator_address=None if auto else cluster.coordinator,
            num_processes=cluster.num_processes,
            process_id=cluster.process_id,
            initialization_timeout=timeout_s + (_JAX_GRACE_S if watchdog else 0),
        )
    finally:
        if watchdog is not None:
            watchdog.cancel()
    return True


def initialize_from_env(env: Mapping[str, str] | None = None) -> bool:
    """``initialize(from_env(env))``: the environment-variable launch."""
    return initialize(from_env(env))


def is_primary() -> bool:
    """True in process 0, the one that writes the run directory (and alone)."""
    return jax.process_index() == 0


def describe() -> str:
    """One line: this process, the process count, global and local devices."""
    return (
        f"process {jax.process_index()} of {jax.process_count()}, "
        f"{jax.device_count()} device(s), {jax.local_device_count()} local"
    )
