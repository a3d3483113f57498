"""Weak and strong scaling of the runner over 1, 2, 4, 8 devices.

For each task (``obstacle-avoidance``, the 2D world; ``organism-snake``, MJX, when it
is registered) and each device count n, one compiled chunk of generations of the real
runner program (``jaxevo.runner.compiled.build_chunk``: ask, evaluation sharded along
the population over a 1-d ``Mesh``, all-gather, tell) is timed, compile excluded:

* strong scaling: a fixed population P; efficiency ``E_n = (g_n / g_1) / n``;
* weak scaling: ``B * n`` individuals (B per device); efficiency ``E_n = g_n / g_1``;

with g the generations per second. The peer of each row is the same program on one
device, measured in the same run. On a machine with accelerators the counts run in
this process (the first n devices, n up to ``jax.device_count()``). On CPU each count
runs in a subprocess with n fake host devices
(``XLA_FLAGS=--xla_force_host_platform_device_count=n``): those share the same cores,
so CPU efficiencies measure the sharding overhead, not a speed-up. ``--quick`` (CPU)
times the 2D world only, with 100-step single-trial rollouts and 1, 2, 4 devices; the
organism's MJX programs take about a minute each to compile on CPU, so it runs at full
sizes only, strong scaling on 1 and the largest device count.

Usage::

    python bench/scaling.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.common import Report, Row, arg_parser, finish, time_call  # noqa: E402

DEVICE_COUNTS = (1, 2, 4, 8)
WORKER_MARK = "SCALING-RESULT "


@dataclasses.dataclass(frozen=True)
class Sizes:
    """One task's benchmark sizes and timing.

    Attributes:
        per_device: B, individuals per device (weak scaling; x the largest count =
            the strong-scaling population).
        fields: static task fields to override (shorter rollouts for --quick).
        generations: generations per timed chunk.
        repeats, min_time: ``time_call``'s.
        weak: measure weak scaling too (every count compiles a second program).
        ends_only: only 1 and the largest count (each count is a new compile).
    """

    per_device: int
    fields: dict
    generations: int
    repeats: int
    min_time: float = 0.0
    weak: bool = True
    ends_only: bool = False


# Full sizes (GPU): the tasks' own evaluation lengths. Quick (CPU): short rollouts.
FULL = {
    "obstacle-avoidance": Sizes(1024, {}, 2, 3),
    # MJX compiles take about a minute per program: strong scaling, 1 and max only.
    "organism-snake": Sizes(256, {}, 1, 2, weak=False, ends_only=True),
}
QUICK = {
    "obstacle-avoidance": Sizes(8, {"n_steps": 100, "n_trials": 1}, 1, 3, 0.1),
}
QUICK_COUNTS = (1, 2, 4)


def _task(name: str, sizes: Sizes):
    from jaxevo.runner.config import load_task

    task = load_task(name)
    fields = {k: v for k, v in sizes.fields.items() if hasattr(task, k)}
    return dataclasses.replace(task, **fields) if fields else task


def measure(name: str, n_devices: int, pops: list[int], sizes: Sizes) -> dict:
    """Generations/s of ``name`` at each population on the first ``n_devices``."""
    import jax
    import numpy as np

    from jaxevo.runner import compiled, sharding
    from jaxevo.runner.config import make_config, resolve

    task = _task(name, sizes)
    out = {}
    for pop in pops:
        config = make_config(
            task,
            pop_size=pop,
            seeds=1,
            generations=sizes.generations,
            chunk=sizes.generations,
            devices=n_devices,
        )
        plan = resolve(config, task)
        mesh = sharding.make_mesh(plan.n_devices)
        replicated = sharding.replicated(mesh)
        states = compiled.build_init(plan.task, plan.strategy, mesh)(
            plan.strategy_params, plan.seeds
        )
        run_chunk = compiled.build_chunk(plan.task, plan.strategy, mesh, config.chunk)
        params = jax.device_put(plan.task_params, replicated)
        seeds = jax.device_put(plan.seeds, replicated)
        chunk = (states, params, seeds, np.int32(0), np.int32(config.chunk))

        def one_chunk(fn=run_chunk, chunk_args=chunk):
            return fn(*chunk_args)[1]

        first, seconds = time_call(
            one_chunk, repeats=sizes.repeats, min_time=sizes.min_time
        )
        out[pop] = {"gen_per_s": config.chunk / seconds, "first_s": first}
    return out


def _worker(spec: str) -> None:
    job = json.loads(spec)
    sizes = Sizes(**job["sizes"])
    result = measure(job["task"], job["devices"], job["pops"], sizes)
    print(WORKER_MARK + json.dumps({str(k): v for k, v in result.items()}), flush=True)


def _in_subprocess(name: str, n_devices: int, pops: list[int], sizes: Sizes) -> dict:
    from jaxevo.runner import sharding

    job = {
        "task": name,
        "devices": n_devices,
        "pops": pops,
        "sizes": dataclasses.asdict(sizes),
    }
    env = sharding.host_device_env(n_devices)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    for line in proc.stdout.splitlines():
        if line.startswith(WORKER_MARK):
            return {int(k): v for k, v in json.loads(line[len(WORKER_MARK) :]).items()}
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
    raise RuntimeError(f"{n_devices}-device worker failed: {tail[0][:200]}")


def _registered(name: str) -> bool:
    from jaxevo.runner.config import load_task

    try:
        load_task(name)
    except ValueError:
        return False
    return True


def _rows(name: str, sizes: Sizes, results: dict, strong_pop: int, where: str):
    """Report rows of one task: generations/s per count, the 1-device peer, E_n."""
    base = results[1]
    for n, res in sorted(results.items()):
        strong = res[strong_pop]["gen_per_s"]
        yield Row(
            f"{name} strong n={n} (pop {strong_pop})",
            strong,
            peer=base[strong_pop]["gen_per_s"],
            peer_name="1 device",
            unit="gen/s",
            note=f"efficiency {strong / base[strong_pop]['gen_per_s'] / n:.2f} "
            f"({n} {where})",
        )
        if sizes.weak:
            weak = res[sizes.per_device * n]["gen_per_s"]
            yield Row(
                f"{name} weak n={n} (pop {sizes.per_device}/device)",
                weak,
                peer=base[sizes.per_device]["gen_per_s"],
                peer_name="1 device",
                unit="gen/s",
                note=f"efficiency {weak / base[sizes.per_device]['gen_per_s']:.2f} "
                f"({n} {where})",
            )


def main(argv: list[str] | None = None) -> Report:
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument(
        "--tasks", default=None, help="comma-separated subset of the benchmark's tasks"
    )
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args.worker)
        return Report(name="scaling-worker")
    import jax

    on_cpu = jax.default_backend() == "cpu"
    table = QUICK if args.quick else FULL
    names = args.tasks.split(",") if args.tasks else list(FULL)
    unknown = sorted(set(names) - set(FULL))
    if unknown:
        parser.error(f"unknown task(s) {unknown}; valid: {', '.join(FULL)}")
    available = QUICK_COUNTS if args.quick else DEVICE_COUNTS
    if not on_cpu:
        available = tuple(n for n in available if n <= jax.device_count())
    where = "fake CPU devices sharing the cores" if on_cpu else "devices"
    report = Report(name="scaling")
    for name in names:
        sizes = table.get(name)
        if sizes is None:
            report.add(Row(name, None, note="full sizes only (MJX compile on CPU)"))
            continue
        if not _registered(name):
            report.add(Row(name, None, note="task not registered: skipped"))
            continue
        counts = (1, max(available)) if sizes.ends_only else available
        strong_pop = sizes.per_device * max(counts)
        results = {}
        for n in sorted(set(counts)):
            pops = sorted(
                {strong_pop, sizes.per_device * n} if sizes.weak else {strong_pop}
            )
            try:
                if on_cpu:
                    results[n] = _in_subprocess(name, n, pops, sizes)
                else:
                    results[n] = measure(name, n, pops, sizes)
            except (RuntimeError, ValueError, subprocess.TimeoutExpired) as err:
                report.add(Row(f"{name} n={n}", None, note=str(err)[:200]))
        if 1 in results:
            for row in _rows(name, sizes, results, strong_pop, where):
                report.add(row)
    print("# scaling efficiency (1 = ideal)")
    for row in report.rows:
        if row.note.startswith("efficiency"):
            print(f"  {row.figure}: {row.note}")
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
