"""Paper 002 at the paper's full settings in one process: the "time to science".

All four tasks of ``tasks/paper002.py`` (rl-ctrnn, rl-pnn, lightswitch-ctrnn,
lightswitch-pnn), each run through the runner's library API (``jaxevo.runner.evolve``)
with 10 replications x 100 generations x population 100 in one call, in memory (no run
directory). Target: the four runs in < 60 s of wall time on one H100.

Per task the wall time of ``evolve`` is split with a chunk callback: the first chunk
(10 generations) includes tracing and compilation, so ``compile = first chunk - median
later chunk`` and ``run = wall - compile``. The final best fitness (best so far, mean
and range over the replications) is printed next to the paper's result.

Peer, in the same run: the same evaluation one individual per call (a jitted
``task.evaluate`` of a single genome, i.e. a serial simulator's schedule), timed and
extrapolated to the run's 10 x 100 x 100 evaluations per task.

``--quick`` (CPU smoke run, < 2 minutes): the tasks' ``quick`` sizes, 2 replications x
3 generations x population 8, chunks of 1 generation, the peer for rl-ctrnn only.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from bench.common import Report, Row, arg_parser, finish, time_call

TASKS = ("rl-ctrnn", "rl-pnn", "lightswitch-ctrnn", "lightswitch-pnn")
FULL = {"generations": 100, "pop_size": 100, "seeds": 10, "chunk": 10}
QUICK = {"generations": 3, "pop_size": 8, "seeds": 2, "chunk": 1}
TARGET_S = 60.0
PAPER = {
    "rl-ctrnn": "paper: CTRNNs reach a stable level in ~40 generations",
    "rl-pnn": "paper: PNNs lower; 1 of 10 replications solves it reliably",
    "lightswitch-ctrnn": "paper: all replications solve it (fitness < 1)",
    "lightswitch-pnn": "paper: all solve it, lower fitness than CTRNNs",
}


def run_task(name: str, quick: bool, sizes: dict) -> dict:
    """Evolve one task; returns wall, compile and run seconds and the final best."""
    from jaxevo.runner import evolve

    marks: list[float] = []
    t0 = time.perf_counter()
    result = evolve(
        name,
        quick=quick,
        callbacks=[lambda info: marks.append(time.perf_counter() - t0)],
        **sizes,
    )
    wall = time.perf_counter() - t0
    steps = np.diff([0.0, *marks])
    later = statistics.median(steps[1:]) if len(steps) > 1 else 0.0
    compile_s = max(float(steps[0] - later), 0.0)
    best = np.asarray(result.best_fitness, np.float64).reshape(-1)
    return {
        "wall": wall,
        "compile": compile_s,
        "run": wall - compile_s,
        "best_mean": float(best.mean()),
        "best_min": float(best.min()),
        "best_max": float(best.max()),
    }


def serial_seconds(name: str, quick: bool, n_evaluations: int) -> float:
    """Extrapolated seconds to evaluate ``n_evaluations`` genomes one per call."""
    from jaxevo import tasks

    task = tasks.get(name)
    task = task.quick_task() if quick else task
    params = jax.tree_util.tree_map(jnp.asarray, task.default_params())
    genome = jnp.zeros((task.genome_size,), jnp.uint8)
    evaluate = jax.jit(lambda k: task.evaluate(k, genome, params).fitness)
    _, per_call = time_call(lambda: evaluate(jax.random.key(0)), repeats=3)
    return per_call * n_evaluations


def main(argv=None) -> Report:
    """Run the four tasks; print and return the report."""
    parser = arg_parser(__doc__.split("\n")[0])
    parser.add_argument(
        "--tasks", default=",".join(TASKS), help="comma-separated subset of the tasks"
    )
    args = parser.parse_args(argv)
    names = [n for n in args.tasks.split(",") if n]
    unknown = sorted(set(names) - set(TASKS))
    if unknown:
        parser.error(f"unknown task(s) {unknown}; choose from {', '.join(TASKS)}")
    sizes = QUICK if args.quick else FULL
    n_evaluations = sizes["generations"] * sizes["pop_size"] * sizes["seeds"]
    report = Report("paper002_full")
    shape = f"{sizes['seeds']} seeds x {sizes['generations']} gens x pop {sizes['pop_size']}"
    total = {"wall": 0.0, "compile": 0.0, "run": 0.0, "serial": 0.0}
    for i, name in enumerate(names):
        out = run_task(name, args.quick, sizes)
        serial = None
        if not args.quick or i == 0:
            serial = serial_seconds(name, args.quick, n_evaluations)
            total["serial"] += serial
        for key in ("wall", "compile", "run"):
            total[key] += out[key]
        report.add(Row(f"{name} wall ({shape})", out["wall"], unit="s"))
        report.add(Row(f"{name} compile", out["compile"], unit="s"))
        report.add(
            Row(
                f"{name} run, compile excluded",
                out["run"],
                serial,
                "serial: 1 individual per call, extrapolated" if serial else "",
                "s",
            )
        )
        for stat in ("mean", "min", "max"):
            report.add(
                Row(
                    f"{name} final best fitness, {stat} over seeds",
                    out[f"best_{stat}"],
                    unit="fitness",
                    note=PAPER[name],
                )
            )
    full_set = names == list(TASKS) and not args.quick
    report.add(
        Row(
            "paper 002, all tasks: wall",
            total["wall"],
            total["serial"] if full_set else None,
            "serial, extrapolated, compile excluded" if full_set else "",
            "s",
            target=f"< {TARGET_S:.0f} s on one H100" if full_set else "",
            met=(total["wall"] < TARGET_S) if full_set else None,
            note=f"compile {total['compile']:.1f} s + run {total['run']:.1f} s",
        )
    )
    report.add(Row("paper 002, all tasks: compile", total["compile"], unit="s"))
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
