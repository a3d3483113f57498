"""Reproduction rows of papers 000 and 003, all replications in one call each.

Rows: snn-sine best over R replications vs the paper's 991.79 / 1000 and the
generation where the replication mean of the best reaches 900 ("acceptable"); the
variable sine vs 2151.62 / 2400; ENS3 obstacle avoidance: generations until the best
reaches a satisfactory fitness (half the maximum 2 alpha T); the smallest network found
once size costs are raised (generation ``g_cost``). Writes the figures
``docs/img/sine_*.png`` and ``docs/img/ens3_*.png`` (network drawings, network size over
generations like paper 000's figure 1) when ``--img DIR`` is given.

    python bench/topology_full.py --quick --img docs/img   # CPU: reduced, labelled
    python bench/topology_full.py --img docs/img           # GPU: the papers' settings

Full settings: sine pop 100 x 200 generations x 40 replications (D1 and D2);
obstacle avoidance pop 50 x 100 generations x 10 replications, T = 1000 steps, 2 trials,
size costs from generation 60 (neuron 20, connection 2). ``--quick``: sine 8
replications x 100 generations; obstacle 4 replications x 60 generations of 200 steps.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.common import Report, Row, arg_parser, finish  # noqa: E402
from jaxevo.runner import evolve  # noqa: E402


def _first_reaching(curve: np.ndarray, level: float) -> int | None:
    hit = np.nonzero(curve >= level)[0]
    return int(hit[0]) if hit.size else None


def sine_rows(report: Report, quick: bool, img: str | None) -> None:
    from jaxevo_tasks.snn_sine import SNN_SINE, SNN_VARIABLE_SINE

    gens, reps = (100, 8) if quick else (200, 40)
    label = " (CPU-reduced)" if quick else ""
    for task, paper in ((SNN_SINE, 991.79), (SNN_VARIABLE_SINE, 2151.62)):
        t0 = time.perf_counter()
        res = evolve(task, generations=gens, pop_size=100, seeds=reps, chunk=gens // 4)
        wall = time.perf_counter() - t0
        final = res.best_fitness[0]
        curve = res.metrics["best_so_far"][:, 0, :].mean(axis=1)
        acceptable = _first_reaching(curve, 0.9 * task.max_fitness)
        report.add(
            Row(
                figure=f"{task.name} best of {reps} replications, {gens} gens{label}",
                jaxevo=float(final.max()),
                peer=paper,
                peer_name="paper 003",
                unit=f"/ {task.max_fitness:.0f}",
                note=(
                    f"mean {final.mean():.1f} +- {final.std():.1f}; replication-mean best "
                    f"reaches 90% of max at gen {acceptable}; one call {wall:.0f}s"
                ),
            )
        )
        if img:
            _sine_figures(task, res, img)


def _sine_figures(task, res, img: str) -> None:
    from jaxevo.plot.network import draw_network, plot_network_size

    plt = _pyplot()
    best = int(np.argmax(res.best_fitness[0]))
    genome = jnp.asarray(res.best_genomes[0, best])
    short = "sine" if not task.variable else "vsine"
    draw_network(
        task.spec,
        genome,
        os.path.join(img, f"sine_{short}_network.png"),
        title=f"{task.name}: best network ({res.best_fitness[0, best]:.1f})",
    )
    rec = jax.jit(task.rollout)(jax.random.key(0), genome, task.default_params())
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.step(
        np.arange(task.n_steps),
        np.asarray(rec["target"]),
        label="sin(phase)",
        where="post",
    )
    ax.step(
        np.arange(task.n_steps),
        np.asarray(rec["output"]),
        label="decoded output",
        where="post",
    )
    if task.variable:
        ax.plot(np.asarray(rec["input"]) / 14.0, "k:", lw=1, label="input / 14")
    ax.set_xlabel("step")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(f"{task.name}: output of the best network")
    fig.tight_layout()
    fig.savefig(os.path.join(img, f"sine_{short}_output.png"), dpi=110)
    plt.close(fig)
    plot_network_size(
        res.metrics,
        os.path.join(img, f"sine_{short}_size.png"),
        title=f"{task.name}: best fitness and network size (mean of replications)",
    )


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def ens3_rows(report: Report, quick: bool, img: str | None) -> None:
    from jaxevo_tasks.ens3 import ENS3_OBSTACLE_AVOIDANCE

    if quick:
        task = dataclasses.replace(ENS3_OBSTACLE_AVOIDANCE, n_steps=200, n_trials=1)
        gens, reps, pop, g_cost = 60, 4, 50, 40
    else:
        task = ENS3_OBSTACLE_AVOIDANCE
        gens, reps, pop, g_cost = 100, 10, 50, 60
    label = " (CPU-reduced)" if quick else ""
    satisfactory = 0.5 * task.max_fitness
    t0 = time.perf_counter()
    res = evolve(
        task,
        generations=gens,
        pop_size=pop,
        seeds=reps,
        chunk=10,
        overrides={
            "strategy.neuron_cost": 20.0 * task.n_steps / 1000,
            "strategy.connection_cost": 2.0 * task.n_steps / 1000,
            "strategy.cost_start": g_cost,
        },
    )
    wall = time.perf_counter() - t0
    best = res.metrics["best_so_far"][:, 0, :]
    reached = [_first_reaching(best[:, r], satisfactory) for r in range(reps)]
    done = [g for g in reached if g is not None]
    report.add(
        Row(
            figure=f"ens3 obstacle avoidance: generations to F >= {satisfactory:.0f}{label}",
            jaxevo=float(np.median(done)) if done else None,
            peer=100.0,
            peer_name="paper 000 (~100, simple arena)",
            unit="generations",
            note=f"{len(done)}/{reps} replications reached it; per replication {reached}; "
            f"pop {pop}, T={task.n_steps}; {wall:.0f}s",
        )
    )
    # the smallest network that still performs, among every final population
    from jaxevo.strategies import structure as _  # noqa: F401

    pop_final = jnp.asarray(res.states.population[0]).reshape(-1, task.genome_size)
    keys = jax.random.split(jax.random.key(7), pop_final.shape[0])
    ev = jax.jit(jax.vmap(task.evaluate, in_axes=(0, 0, None)))
    fit = np.asarray(ev(keys, pop_final, task.default_params()).fitness)
    from jaxevo.genome import GraphSpec
    from jaxevo.genome import mutation as mut

    spec: GraphSpec = task.spec
    cfg = mut.MutationConfig(spec)
    hidden, links = (
        np.asarray(x)
        for x in jax.vmap(lambda v: mut.packed_sizes(cfg, mut.from_vector(spec, v)))(
            pop_final
        )
    )
    good = fit >= satisfactory
    pick = np.flatnonzero(good) if good.any() else np.argsort(-fit)[:1]
    smallest = pick[np.lexsort((links[pick], hidden[pick]))[0]]
    report.add(
        Row(
            figure=f"ens3 smallest network under size costs (from gen {g_cost}){label}",
            jaxevo=float(hidden[smallest]),
            peer=0.0,
            peer_name="paper 000 (no hidden neuron)",
            unit="hidden neurons",
            note=f"{int(links[smallest])} links, fitness {fit[smallest]:.0f} "
            f"(>= {satisfactory:.0f}: {bool(good.any())}); {int(good.sum())} of "
            f"{fit.size} final individuals reach it",
        )
    )
    if img:
        from jaxevo.plot.network import draw_network, plot_network_size

        plot_network_size(
            res.metrics,
            os.path.join(img, "ens3_size.png"),
            title="ENS3 obstacle avoidance: performance and network size",
            cost_start=g_cost,
        )
        r = int(np.argmax(res.best_fitness[0]))
        draw_network(
            spec,
            res.best_genomes[0, r],
            os.path.join(img, "ens3_best_network.png"),
            title=f"best obstacle avoider ({res.best_fitness[0, r]:.0f})",
        )
        draw_network(
            spec,
            np.asarray(pop_final[smallest]),
            os.path.join(img, "ens3_smallest_network.png"),
            title=f"smallest network with F >= {satisfactory:.0f} ({fit[smallest]:.0f})",
        )


def main(argv=None) -> Report:
    parser = arg_parser(__doc__.split("\n")[0])
    parser.add_argument(
        "--img", default=None, help="write the figures into this folder"
    )
    parser.add_argument("--only", choices=("sine", "ens3"), default=None)
    args = parser.parse_args(argv)
    if args.img:
        os.makedirs(args.img, exist_ok=True)
    report = Report(name="topology_full")
    if args.only in (None, "sine"):
        sine_rows(report, args.quick, args.img)
    if args.only in (None, "ens3"):
        ens3_rows(report, args.quick, args.img)
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
