"""MAP-Elites on Kheperax's standard maze: jaxevo against QDax + Kheperax, same run.

Setup (both sides): Kheperax's ``KheperaxTask`` on the ``"standard"`` map as in its
MAP-Elites example: disk robot of radius 0.015 starting at (0.15, 0.15) facing +y, 3
lasers (range 0.2, -1 out of range) + 2 bumpers, 250 steps, MLP 5-8-2 (ReLU hidden,
tanh out, 66 parameters), fitness ``sum_t -||v_t||^2``, descriptor the final (x, y);
MAP-Elites on a 50 x 50 grid over [0, 1]^2, iso-line variation with
``iso_sigma = 0.2``, ``line_sigma = 0`` (Kheperax's example), QD-score offset 0.5
(``qd_score = sum over filled cells of fitness + 0.5``), coverage = filled share of
the 2500 cells. Budget: ``seeds`` replications of a first batch of ``batch`` random
policies and ``iterations`` batches of ``batch`` offspring, i.e. ``(iterations + 1) *
batch`` evaluations per replication.

jaxevo: ``jaxevo.runner.evolve`` of ``kheperax-maze`` with ``map-elites``, every
replication a vmapped axis of one compiled program (first batch: standard-normal
genes). Peer: QDax ``MAPElites`` + ``MixingEmitter(isoline_variation)`` and Kheperax's
scoring function, one replication after the other (its example's loop; first batch
from the MLP's lecun-uniform init); it runs in the Python given by ``--peer-python``
(a separate virtual environment with ``pip install -c constraints.txt "qdax==0.5.0"
"kheperax==0.2.0"``; both install alongside the pinned jax 0.10.2 / flax / numpy), in
a subprocess of this script. Kheperax 0.2.0 still calls ``jax.tree_leaves`` and
``jax.tree_map``, removed from jax; the peer worker aliases them to ``jax.tree.leaves``
/ ``jax.tree.map`` before importing it.

Timing: evaluations per second over the whole run (ask, evaluation, archive update),
compilation excluded (each side runs once with the same shapes first), wall clock and
``block_until_ready``. The two simulators differ in one rule: a Kheperax robot that
touches a wall stays at its previous pose for the rest of the episode, a jaxevo robot
stops at the wall and may turn away, so the reachable cells differ somewhat.

    python bench/qd.py --quick --peer-python /path/to/venv/bin/python [--json out.json]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

GRID = (50, 50)
QD_OFFSET = 0.5
ISO_SIGMA, LINE_SIGMA = 0.2, 0.0
EPISODE = 250
PEER_ENV = "JAXEVO_QD_PEER_PYTHON"


def archive_stats(fitness: np.ndarray, filled: np.ndarray) -> dict[str, float]:
    """QD-score (offset 0.5), coverage (%) and max fitness of one archive."""
    f = np.where(filled, fitness, 0.0)
    return {
        "qd_score": float(np.sum(np.where(filled, f + QD_OFFSET, 0.0))),
        "coverage": float(100.0 * np.mean(filled)),
        "max_fitness": float(np.max(np.where(filled, fitness, -np.inf))),
    }


def run_jaxevo(seeds: int, batch: int, iterations: int) -> dict:
    """jaxevo's run: per-seed archive stats and evaluations / s (compile excluded)."""
    from jaxevo.runner import evolve
    from jaxevo.tasks import get

    task = get("kheperax-maze")
    config = {
        "seeds": seeds,
        "pop_size": batch,
        "strategy": "map-elites",
        "chunk": iterations + 1,
        "progress": False,
        "overrides": {
            "strategy.iso_sigma": ISO_SIGMA,
            "strategy.line_sigma": LINE_SIGMA,
        },
    }
    evolve(task, generations=1, **config)  # compiles the same chunk program
    t0 = time.perf_counter()
    result = evolve(task, generations=iterations + 1, **config)
    wall = time.perf_counter() - t0
    archive = result.states.archive
    fitness = np.asarray(archive.fitness)[0]
    filled = np.asarray(archive.filled)[0]
    per_seed = [archive_stats(fitness[r], filled[r]) for r in range(seeds)]
    evals = seeds * batch * (iterations + 1)
    return {"per_seed": per_seed, "evals_per_s": evals / wall, "wall_s": wall}


def peer_worker(seeds: int, batch: int, iterations: int) -> dict:
    """QDax + Kheperax's run (executed in the peer's Python)."""
    import functools

    import jax
    import jax.numpy as jnp

    jax.tree_leaves = jax.tree.leaves  # kheperax 0.2.0 calls the removed aliases
    jax.tree_map = jax.tree.map
    from importlib.metadata import version

    from kheperax.tasks.config import KheperaxConfig
    from kheperax.tasks.main import KheperaxTask
    from qdax.core.containers.mapelites_repertoire import compute_euclidean_centroids
    from qdax.core.emitters.mutation_operators import isoline_variation
    from qdax.core.emitters.standard_emitters import MixingEmitter
    from qdax.core.map_elites import MAPElites
    from qdax.utils.metrics import default_qd_metrics

    cfg = KheperaxConfig.get_default()
    cfg.episode_length = EPISODE
    cfg.mlp_policy_hidden_layer_sizes = (8,)
    cfg.robot = cfg.robot.replace(lasers_return_minus_one_if_out_of_range=True)
    env, policy, scoring = KheperaxTask.create_default_task(
        cfg, random_key=jax.random.key(0)
    )
    emitter = MixingEmitter(
        mutation_fn=lambda x, y: (x, y),
        variation_fn=functools.partial(
            isoline_variation, iso_sigma=ISO_SIGMA, line_sigma=LINE_SIGMA
        ),
        variation_percentage=1.0,
        batch_size=batch,
    )
    me = MAPElites(  # qdax 0.5 scores as (fitness, descriptor, extra); kheperax adds a key
        scoring_function=lambda genomes, key: scoring(genomes, key)[:3],
        emitter=emitter,
        metrics_function=functools.partial(default_qd_metrics, qd_offset=QD_OFFSET),
    )
    low, high = env.behavior_descriptor_limits
    centroids = compute_euclidean_centroids(grid_shape=GRID, minval=low, maxval=high)
    init = jax.jit(me.init)
    update = jax.jit(me.update)

    def start(seed):
        k_pop, k_init, k_run = jax.random.split(jax.random.key(seed), 3)
        keys = jax.random.split(k_pop, batch)
        variables = jax.vmap(policy.init)(
            keys, jnp.zeros((batch, env.observation_size))
        )
        rep, est, _ = init(variables, centroids, k_init)
        return rep, est, k_run

    # Warm-up with the same shapes: init and one update compiled.
    rep, est, key = start(10_000)
    jax.block_until_ready(update(rep, est, key)[0].fitnesses)
    per_seed, wall = [], 0.0
    for seed in range(seeds):
        t0 = time.perf_counter()
        rep, est, key = start(seed)
        for k in jax.random.split(key, iterations):
            rep, est, _ = update(rep, est, k)
        jax.block_until_ready(rep.fitnesses)
        wall += time.perf_counter() - t0
        fit = np.asarray(rep.fitnesses).reshape(-1)
        per_seed.append(archive_stats(fit, np.isfinite(fit)))
    evals = seeds * batch * (iterations + 1)
    return {
        "per_seed": per_seed,
        "evals_per_s": evals / wall,
        "wall_s": wall,
        "versions": f"qdax {version('qdax')} + kheperax {version('kheperax')}",
    }


def run_peer(python: str, seeds: int, batch: int, iterations: int) -> dict:
    """Run ``peer_worker`` in ``python`` (a subprocess); its JSON result."""
    cmd = [python, str(Path(__file__).resolve()), "--peer-worker"]
    cmd += [
        "--seeds",
        str(seeds),
        "--batch",
        str(batch),
        "--iterations",
        str(iterations),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        tail = (out.stderr or out.stdout).strip().splitlines()[-1:]
        raise RuntimeError(f"peer failed ({python}): {' '.join(tail)}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _mean_std(rows: list[dict], key: str) -> tuple[float, float]:
    values = np.asarray([r[key] for r in rows], np.float64)
    return float(values.mean()), float(values.std())


def main(argv=None):
    """Run the benchmark; returns the report (rows also printed)."""
    from bench.common import Report, Row, arg_parser, cpu_load_note, finish

    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--batch", type=int)
    parser.add_argument("--iterations", type=int)
    parser.add_argument(
        "--peer-python",
        default=os.environ.get(PEER_ENV),
        help=f"Python with qdax + kheperax (default ${PEER_ENV}; none: no peer)",
    )
    parser.add_argument("--peer-worker", action="store_true", help=argparse_hidden())
    args = parser.parse_args(argv)
    batch = args.batch or (128 if args.quick else 2048)
    iterations = args.iterations or (20 if args.quick else 100)
    if args.peer_worker:
        print(json.dumps(peer_worker(args.seeds, batch, iterations)))
        return None
    load_before = cpu_load_note()
    ours = run_jaxevo(args.seeds, batch, iterations)
    peer, peer_name, peer_note = None, "", "no --peer-python given: peer not run"
    if args.peer_python:
        peer = run_peer(args.peer_python, args.seeds, batch, iterations)
        peer_name, peer_note = peer["versions"], ""
    budget = (
        f"{args.seeds} seeds x {iterations + 1} batches of {batch} "
        f"({(iterations + 1) * batch} evaluations per seed)"
    )
    report = Report("qd")
    note = f"{budget}; {load_before} before, {cpu_load_note()} after"
    report.add(
        Row(
            figure="MAP-Elites kheperax standard maze, evaluations/s",
            jaxevo=ours["evals_per_s"],
            peer=None if peer is None else peer["evals_per_s"],
            peer_name=peer_name,
            unit="evals/s",
            target=">= 3x QDax+Kheperax",
            met=None
            if peer is None
            else ours["evals_per_s"] >= 3 * peer["evals_per_s"],
            note=f"{note}; {peer_note}".rstrip("; "),
        )
    )
    for key, unit in (("qd_score", ""), ("coverage", "%"), ("max_fitness", "")):
        m, s = _mean_std(ours["per_seed"], key)
        pm, ps = (None, None) if peer is None else _mean_std(peer["per_seed"], key)
        report.add(
            Row(
                figure=f"MAP-Elites kheperax {key} at equal evaluations (mean)",
                jaxevo=m,
                peer=pm,
                peer_name=peer_name,
                unit=unit,
                target="not lower" if key == "qd_score" else "",
                met=None if pm is None or key != "qd_score" else m >= pm,
                note=f"std jaxevo {s:.3g}"
                + ("" if ps is None else f", peer {ps:.3g}")
                + f"; {budget}",
            )
        )
    finish(report, args.json)
    return report


def argparse_hidden():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    main()
