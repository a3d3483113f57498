"""The ``jaxevo`` command line: list tasks, run / resume / sweep evolution, replay the
best individual, show a run's results.

Every bad input (unknown task or key, a value of the wrong type or range, a missing or
corrupt run directory, an ``--out`` that already holds a run, an unwritable or full
disk, a population too large for the device) prints ONE line to stderr naming the
problem and the valid choices or the fix, and exits with code 2, without a traceback and
without touching what is already on disk. An unexpected failure (a bug) prints one line
and exits with code 1. Set ``JAXEVO_DEBUG=1`` to see tracebacks.
"""

from __future__ import annotations

import argparse
import datetime
import errno
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from jaxevo.determinism import request_deterministic_gpu

EXIT_BUG = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
_DISK_FULL = (errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC))


class UsageError(Exception):
    """Bad command-line input: one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        command = self.prog.partition(" ")[2]  # "jaxevo run" -> "run"
        raise UsageError(f"{command}: {message}" if command else message)


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="evolve a task (or --resume a run directory)")
    p.add_argument(
        "task", nargs="?", help="task name (see `jaxevo list`) or a .py file"
    )
    p.add_argument("--generations", type=int, help="total generations")
    p.add_argument("--pop", type=int, help="population size")
    p.add_argument("--seeds", type=int, help="number of replications")
    p.add_argument("--seed", type=int, help="first seed (default 0)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a param: task.<field>, env.<field> or strategy.<field>",
    )
    p.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="run every value in the same call (several --sweep: their product)",
    )
    p.add_argument("--strategy", help="strategy name (default: the task's)")
    p.add_argument("--out", help="new run directory (default runs/<task>-<time>)")
    p.add_argument("--resume", metavar="DIR", help="continue this run directory")
    p.add_argument("--quick", action="store_true", help="small sizes (~1 min on CPU)")
    p.add_argument("--chunk", type=int, help="generations per compiled chunk")
    p.add_argument("--devices", type=int, help="local devices to shard over (all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--log",
        default="",
        help="metric loggers beside metrics.csv, comma-separated: tensorboard, wandb "
        "(pip install jaxevo[tensorboard] / jaxevo[wandb]; wandb is offline unless "
        "WANDB_MODE=online)",
    )
    from jaxevo.runner import distributed

    distributed.add_arguments(p)  # --coordinator, --num-processes, --process-id
    p.set_defaults(func=_cmd_run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``jaxevo`` command."""
    from jaxevo import __version__

    parser = _Parser(prog="jaxevo", description=_description())
    parser.add_argument("--version", action="version", version=f"jaxevo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    p = sub.add_parser(
        "list", help="list the tasks, one per line; with TASK: its parameters"
    )
    p.add_argument(
        "task",
        nargs="?",
        help="a task name or .py file: print its parameters (types, defaults, which "
        "--set can change)",
    )
    p.set_defaults(func=_cmd_list)
    _add_run(sub)
    p = sub.add_parser("replay", help="re-run and draw a run's best individual")
    p.add_argument("run_dir", metavar="DIR")
    p.add_argument("--replication", type=int, default=0)
    p.add_argument("--sweep-point", type=int, default=0)
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change the environment for the replay: task.<field> or env.<field>",
    )
    p.add_argument("--seed", type=int, default=0, help="key of the replayed episode")
    p.add_argument(
        "--out",
        required=True,
        help="FILE.png, FILE.gif or FILE.mp4 (needs imageio-ffmpeg); organism tasks "
        "also write FILE_joints.png, every module's commanded and actual hinge angle",
    )
    p.set_defaults(func=_cmd_replay)
    p = sub.add_parser(
        "show", help="a table of a run's results (QD / MO: metrics and plots too)"
    )
    p.add_argument("run_dir", metavar="DIR")
    p.set_defaults(func=_cmd_show)
    from jaxevo import reproduce

    p = sub.add_parser(
        "reproduce", help="run the papers' experiments, write the report"
    )
    reproduce.add_arguments(p)
    p.set_defaults(func=reproduce.main)
    return parser


def _description() -> str:
    """The module docstring's first paragraph, on one line (the ``--help`` text)."""
    return " ".join(__doc__.split("\n\n")[0].split())


def _cmd_list(args) -> int:
    check_backend()
    if args.task:
        from jaxevo.runner.inspect import task_parameters

        print(task_parameters(args.task))
        return 0
    import jaxevo_tasks as builtin_tasks
    from jaxevo.tasks import tasks

    entries = tasks()
    width = max((len(t.name) for t in entries), default=0)
    for task in entries:
        print(f"{task.name.ljust(width)}  {task.description}")
    for module, reason in sorted(getattr(builtin_tasks, "SKIPPED", {}).items()):
        print(f"jaxevo: note: tasks.{module} not loaded: {reason}", file=sys.stderr)
    return 0


def _assignments(texts: Sequence[str], parse) -> dict:
    out = {}
    for text in texts:
        key, value = parse(text)
        if key in out:
            raise UsageError(f"{key!r} is given twice; give each key once")
        out[key] = value
    return out


def _default_out(task: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{Path(task).stem}-{stamp}"
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def _warn(message: str) -> None:
    print(f"jaxevo: warning: {message}", file=sys.stderr)


class _RunLoggers:
    """The ``--log`` loggers as a runner callback, opened on the first chunk (when the
    run directory exists) and closed by ``close``."""

    def __init__(self, text: str):
        from jaxevo.runner import loggers

        try:
            self.names = loggers.check_names(text)
        except ValueError as err:
            raise UsageError(str(err)) from None
        self.callback = None

    def __call__(self, info) -> None:
        from jaxevo.runner import loggers, rundir

        if info.run_dir is None:
            return
        if self.callback is None:
            config = rundir.read_json(Path(info.run_dir) / "config.json")
            self.callback = loggers.LoggerCallback(
                loggers.make_loggers(self.names, info.run_dir, config)
            )
        self.callback(info)

    def close(self) -> None:
        if self.callback is not None:
            self.callback.close()


def _callbacks(args) -> list:
    """Host callbacks of a run (``ChunkInfo`` after every chunk): the ``--log``
    loggers."""
    return [_RunLoggers(args.log)] if getattr(args, "log", "") else []


def _close(callbacks) -> None:
    for callback in callbacks:
        callback.close()


def _cmd_run(args) -> int:
    callbacks = _callbacks(args)
    try:
        return _run_or_resume(args, callbacks)
    finally:
        _close(callbacks)


# The run directory of this command once known, for the resume hints of Ctrl-C and a
# full disk.
_RUN_DIR: list[Path | None] = [None]


def _resume_hint() -> str:
    """How to continue: ``--resume`` the run directory once it holds a run."""
    where = _RUN_DIR[0]
    if where is not None and (where / "config.json").is_file():
        return f"continue with `jaxevo run --resume {where}`"
    return "run the command again"


def _connect(args) -> None:
    """Join a multi-process run (``--coordinator``): say what it waits for, and end
    with one line (exit code 2) when the processes do not all join in time."""
    from jaxevo.runner import distributed

    cluster = distributed.from_args(args)
    timeout_s = distributed.timeout_from_args(args)
    if cluster is None:
        return
    distributed.check_coordinator_host(cluster)
    who = (
        "" if cluster.process_id is None else f" (this is process {cluster.process_id})"
    )
    print(
        f"jaxevo: waiting up to {timeout_s} s for {cluster.num_processes or 'all'} "
        f"process(es) to join through {cluster.coordinator}{who}",
        file=sys.stderr,
        flush=True,
    )

    def give_up(message: str) -> None:
        print(f"jaxevo: error: {message}", file=sys.stderr, flush=True)
        os._exit(EXIT_USAGE)

    distributed.initialize(cluster, timeout_s=timeout_s, on_timeout=give_up)


def check_backend(*, xla_flags: bool = True) -> None:
    """Start JAX's backend; UsageError (one line) naming ``JAX_PLATFORMS`` or
    ``XLA_FLAGS`` (checked first unless ``xla_flags`` is False) and the fix when the
    user's setting cannot work here."""
    from jaxevo.runner import sharding

    if sharding.backend_started():
        return
    if xla_flags:
        _check_xla_flags()
    import jax

    platforms = os.environ.get("JAX_PLATFORMS", "")
    try:
        jax.devices()
    except (RuntimeError, AssertionError) as err:
        reason = _one_line(err) if str(err).strip() else "no such backend here"
        reason = reason.split(" (set JAX_PLATFORMS")[0].rstrip(".")
        if platforms:
            raise UsageError(
                f"JAX_PLATFORMS={platforms} cannot start on this machine ({reason}); "
                "unset JAX_PLATFORMS or set JAX_PLATFORMS=cpu (a GPU needs the cuda "
                "extra: pip install -e '.[cuda]')"
            ) from err
        raise UsageError(
            f"JAX could not start a backend ({reason}); set JAX_PLATFORMS=cpu"
        ) from err


def _check_xla_flags() -> None:
    """XLA aborts the process (C++) on a bad ``XLA_FLAGS``: parse them in a forked
    child first, and turn its fatal message into a UsageError."""
    from jaxevo.runner import sharding

    flags = os.environ.get("XLA_FLAGS", "").strip()
    if not flags or not hasattr(os, "fork") or sharding.backend_started():
        return
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: parse the flags (a bad one aborts), nothing else
        try:
            os.dup2(write, 2)
            from jax._src.lib import xla_client

            xla_client.CompileOptions()
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        text = pipe.read().decode(errors="replace")
    _, status = os.waitpid(pid, 0)
    if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0:
        return
    lines = [line for line in text.splitlines() if "XLA_FLAGS" in line]
    reason = lines[0].split("] ", 1)[-1] if lines else text.strip()[:200]
    raise UsageError(
        f"XLA_FLAGS={flags!r} is not valid ({reason}); fix the flag or unset XLA_FLAGS"
    )


def _run_or_resume(args, callbacks) -> int:
    from jaxevo.runner import (
        inspect,
        load_config,
        make_config,
        resume,
        run,
    )
    from jaxevo.runner.params import parse_assignment, parse_sweep

    if args.out is not None and not args.out.strip():
        raise UsageError(
            "--out is empty; give a directory name, or leave --out out for "
            "runs/<task>-<time>"
        )
    _check_xla_flags()  # before the coordination service starts threads
    _connect(args)  # before JAX starts
    check_backend(xla_flags=False)
    progress = not args.no_progress
    if args.resume:
        fixed = {
            "--pop": args.pop,
            "--seeds": args.seeds,
            "--seed": args.seed,
            "--strategy": args.strategy,
            "--set": args.set or None,
            "--sweep": args.sweep or None,
            "--quick": args.quick or None,
        }
        given = [flag for flag, value in fixed.items() if value is not None]
        if given:
            raise UsageError(
                f"{', '.join(given)} cannot change when resuming (the run's config is "
                "fixed); only --generations, --chunk and --devices may be given"
            )
        config = load_config(args.resume)
        if (
            args.task
            and args.task != config.task
            and Path(args.task).resolve() != Path(config.task)
        ):
            raise UsageError(
                f"task {args.task!r} does not match the run's task {config.task!r}"
            )
        if args.out and Path(args.out).resolve() != Path(args.resume).resolve():
            raise UsageError("give either --out (a new run) or --resume DIR, not both")
        _RUN_DIR[0] = Path(args.resume)
        result = resume(
            args.resume,
            generations=args.generations,
            chunk=args.chunk,
            devices=args.devices,
            progress=progress,
            callbacks=callbacks,
            warn=_warn,
        )
    else:
        if not args.task:
            raise UsageError(
                "run needs TASK (a name from `jaxevo list` or a .py file) or --resume DIR"
            )
        config = make_config(
            args.task,
            generations=args.generations,
            pop_size=args.pop,
            seeds=args.seeds,
            seed=0 if args.seed is None else args.seed,
            strategy=args.strategy,
            overrides=_assignments(args.set, parse_assignment),
            sweep=_assignments(args.sweep, parse_sweep),
            chunk=args.chunk,
            quick=args.quick,
            devices=args.devices,
        )
        out = Path(args.out) if args.out else _default_out(config.task)
        _RUN_DIR[0] = out
        result = run(config, out=out, progress=progress, callbacks=callbacks)
    if result.run_dir is None:  # a process other than 0 of a multi-process run
        return 0
    _warn_if_all_invalid(result)
    print(inspect.table(result.run_dir))
    print(f"run directory: {result.run_dir}")
    return 0


def _warn_if_all_invalid(result) -> None:
    """One warning line when no individual of a (sweep point, replication) was ever
    valid: its fitness was NaN / inf in every generation."""
    import numpy as np

    invalid = ~np.isfinite(np.asarray(result.best_fitness))
    if invalid.any():
        _warn(
            f"every individual was invalid (non-finite fitness) in {int(invalid.sum())} "
            f"of {invalid.size} (sweep point, replication) run(s): check the task's "
            "evaluate for NaN / inf (a division by zero, an unstable network)"
        )


def _cmd_replay(args) -> int:
    from jaxevo.runner.inspect import replay
    from jaxevo.runner.params import parse_assignment

    check_backend()
    replay(
        args.run_dir,
        args.out,
        replication=args.replication,
        sweep_point=args.sweep_point,
        overrides=_assignments(args.set, parse_assignment),
        seed=args.seed,
    )
    print(f"wrote {args.out}")
    return 0


def _cmd_show(args) -> int:
    from jaxevo.plot.qd import qd_plots
    from jaxevo.runner.inspect import table

    print(table(args.run_dir))
    for path in qd_plots(args.run_dir, overwrite=False):  # QD / MO runs only
        print(f"plot: {path}")
    return 0


def _one_line(err: BaseException) -> str:
    if isinstance(err, OSError) and err.strerror:
        where = f": {err.filename}" if err.filename else ""
        hint = ""
        if err.errno in _DISK_FULL:
            hint = (
                "; free some space (the run directory keeps its last checkpoint) and "
                f"{_resume_hint()}"
            )
        return f"{err.strerror}{where}{hint}"
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0]


def _task_file_message(err: BaseException) -> str | None:
    """One line for an error raised by the user's task file (not a jaxevo bug)."""
    from jaxevo.tasks.registry import user_code_frame

    frame = user_code_frame(err)
    if frame is None or isinstance(err, UsageError):
        return None
    raised, path, line, function = frame
    return (
        f"the task file raised {type(raised).__name__} in {function} ({path}:{line}): "
        f"{_one_line(raised)}; fix the task (JAXEVO_DEBUG=1 shows the traceback)"
    )


def _resource_message(err: BaseException) -> str | None:
    from jaxevo.runner.compiled import DeviceMemoryError, is_out_of_memory

    if isinstance(err, DeviceMemoryError):
        return _one_line(err)
    if isinstance(err, MemoryError):
        return (
            "the host ran out of memory; use a smaller --pop, fewer --seeds or fewer "
            "--sweep values"
        )
    if is_out_of_memory(err):
        return (
            "the device ran out of memory; use a smaller --pop, fewer --seeds or fewer "
            "--sweep values (memory grows with pop x seeds x sweep points)"
        )
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``jaxevo``; returns the exit code (2 for bad input)."""
    request_deterministic_gpu()  # before JAX starts: same key, same GPU result
    _RUN_DIR[0] = None
    parser = build_parser()
    debug = os.environ.get("JAXEVO_DEBUG", "") not in ("", "0")
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            raise UsageError("give a command: list, run, replay or show")
        return args.func(args)
    except (UsageError, ValueError, OSError) as err:
        if debug:
            raise
        print(
            f"jaxevo: error: {_task_file_message(err) or _one_line(err)}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"jaxevo: interrupted; {_resume_hint()}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:
        if debug:
            raise
        message = _task_file_message(err) or _resource_message(err)
        if message is not None:
            print(f"jaxevo: error: {message}", file=sys.stderr)
            return EXIT_USAGE
        print(
            f"jaxevo: internal error: {type(err).__name__}: {_one_line(err)} (a bug: "
            "rerun with JAXEVO_DEBUG=1 for the traceback and report it)",
            file=sys.stderr,
        )
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
