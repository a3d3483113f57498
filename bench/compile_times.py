"""Time to the first generation of every registered paper task (compile time).

For each paper task (``jaxevo list`` entries whose description starts with "paper":
the toy and brax tasks are skipped) the exact program ``jaxevo run`` executes is built
(``jaxevo.runner``: strategy init, then a chunk of ONE generation, i.e. ask, the
vmapped evaluation, tell and metrics inside the runner's ``lax.while_loop``) and timed
in phases:

- init: resolving the config (task and strategy params) and the jitted strategy init,
- trace + lower (Python tracing of task, strategy and environment to StableHLO),
- XLA compile,
- first generation = init + trace + lower + compile + the first run,
- a warm generation (the same compiled program run again; best of 3).

JAX's persistent compilation cache is switched OFF and every task gets fresh jitted
functions, so each first generation pays its full compile; tasks measured in one
process still share Python-level state (imports, jitted helpers of the task modules),
so ``--only NAME`` in a fresh process gives the slightly larger stand-alone figure.

Settings: ``paper`` is the task's own sizes (its generations / population / seeds
defaults), ``quick`` its ``--quick`` sizes. The full run measures the paper settings
of every paper task (``--settings paper,quick`` adds the quick ones); ``--quick``
measures the quick settings of obstacle-avoidance and snn-sine only, to finish in
under 2 minutes on 2 CPU cores. Targets: the first generation starts within
60 s on 2 CPU cores and 30 s on a GPU.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from bench.common import Report, Row, arg_parser, finish
from jaxevo import tasks as task_registry
from jaxevo.runner import compiled, sharding
from jaxevo.runner.config import make_config, resolve

UNIT = "s"
PAPER_PREFIX = "paper"
QUICK_TASKS = ("obstacle-avoidance", "snn-sine")
SETTINGS = ("paper", "quick")


def disable_persistent_cache() -> None:
    """Switch JAX's on-disk compilation cache off for this process."""
    jax.config.update("jax_enable_compilation_cache", False)
    jax.config.update("jax_compilation_cache_dir", None)


def target_seconds() -> float:
    """60 s on CPU, 30 s on an accelerator."""
    return 60.0 if jax.devices()[0].platform == "cpu" else 30.0


def time_task(name: str, quick: bool) -> dict[str, float]:
    """Phases (seconds) of the first generation of task ``name`` and a warm one."""
    config = make_config(name, quick=quick, generations=1, chunk=1)
    t0 = time.perf_counter()
    plan = resolve(config, None)
    mesh = sharding.make_mesh(plan.n_devices)
    init = compiled.build_init(plan.task, plan.strategy, mesh)
    states = jax.block_until_ready(init(plan.strategy_params, plan.seeds))
    t_init = time.perf_counter()
    run_chunk = compiled.build_chunk(plan.task, plan.strategy, mesh, 1)
    args = (states, plan.task_params, plan.seeds, np.int32(0), np.int32(1))
    lowered = run_chunk.lower(*args)
    t_lower = time.perf_counter()
    executable = lowered.compile()
    t_compile = time.perf_counter()
    jax.block_until_ready(executable(*args))
    t_first = time.perf_counter()
    warm = np.inf
    for _ in range(3):
        t = time.perf_counter()
        jax.block_until_ready(executable(*args))
        warm = min(warm, time.perf_counter() - t)
    return {
        "init": t_init - t0,
        "trace_lower": t_lower - t_init,
        "compile": t_compile - t_lower,
        "first_generation": t_first - t0,
        "warm_generation": warm,
        "pop_size": plan.config.pop_size,
        "seeds": len(plan.seeds),
    }


def paper_tasks() -> list[str]:
    """Names of the registered tasks that reproduce a paper experiment."""
    return [
        t.name
        for t in task_registry.tasks()
        if t.description.lower().startswith(PAPER_PREFIX)
    ]


def _row(name: str, label: str, phases: dict[str, float], target: float) -> Row:
    first = phases["first_generation"]
    note = (
        f"pop {phases['pop_size']} x {phases['seeds']} seeds; "
        f"init {phases['init']:.1f} s, trace+lower {phases['trace_lower']:.1f} s, "
        f"XLA compile {phases['compile']:.1f} s; "
        f"warm generation {phases['warm_generation'] * 1e3:.3g} ms"
    )
    if phases.get("fresh_process"):
        note += "; own process"
    return Row(
        f"{name} ({label}) time to first generation",
        first,
        unit=UNIT,
        target=f"<= {target:.0f} s",
        met=first <= target,
        note=note,
    )


def _in_subprocess(name: str, label: str) -> dict[str, float]:
    """``time_task`` in a fresh Python process (its phases, or an error)."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]);"
        "from bench.compile_times import disable_persistent_cache, time_task;"
        "disable_persistent_cache();"
        "print(json.dumps(time_task(sys.argv[2], sys.argv[3] == 'quick')))"
    )
    root = str(Path(__file__).resolve().parents[1])
    done = subprocess.run(
        [sys.executable, "-c", code, root, name, label],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"{name} ({label}) failed: {tail[0]}")
    phases = json.loads(done.stdout.strip().splitlines()[-1])
    phases["fresh_process"] = 1.0
    return phases


def default_jobs() -> int:
    """Parallel task processes: 1 on small hosts, up to 4 with >= 8 CPU cores."""
    return max(1, min(4, (os.cpu_count() or 1) // 4))


def main(argv: list[str] | None = None) -> Report:
    """Measure the paper tasks (``--quick``: two tasks, quick settings)."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument(
        "--only", default=None, help="comma-separated task names (default: all)"
    )
    parser.add_argument(
        "--settings",
        default=None,
        help="comma-separated subset of paper,quick (default: paper; quick with --quick)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="tasks measured at once, each in its own process (default: 1 in this "
        "process with --quick, else 1 per 4 CPU cores, at most 4)",
    )
    args = parser.parse_args(argv)
    disable_persistent_cache()
    names = paper_tasks()
    if args.only:
        wanted = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise ValueError(
                f"unknown paper task(s) {unknown}; valid: {', '.join(names)}"
            )
        names = wanted
    elif args.quick:
        names = [n for n in QUICK_TASKS if n in names]
    default = "quick" if args.quick else "paper"
    settings = [s.strip() for s in (args.settings or default).split(",") if s.strip()]
    if not settings or set(settings) - set(SETTINGS):
        raise ValueError(
            f"--settings must be a comma-separated subset of {','.join(SETTINGS)}, "
            f"got {args.settings!r}"
        )
    jobs = args.jobs if args.jobs is not None else (1 if args.quick else default_jobs())
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    target = target_seconds()
    report = Report(name="compile_times")
    work = [(name, label) for name in names for label in settings]
    if jobs == 1:
        for name, label in work:
            report.add(_row(name, label, time_task(name, label == "quick"), target))
    else:
        with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
            futures = [pool.submit(_in_subprocess, n, lb) for n, lb in work]
            for (name, label), future in zip(work, futures, strict=True):
                try:
                    row = _row(name, label, future.result(), target)
                    row.note += f", {jobs} tasks compiled at once (an upper bound)"
                except RuntimeError as err:
                    row = Row(f"{name} ({label})", None, unit=UNIT, note=str(err))
                report.add(row)
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
