"""Measuring progress in competitive co-evolution: master tournament and CIAO data.

Relative fitness (against the current opponents) cannot tell an arms race from cycling
(the Red Queen effect). Two measures play the saved best individual of every
generation against those of the other population (``generation_best.npz``):

- master tournament (Floreano & Nolfi 1997; Nolfi & Floreano 1998): the best
  individual of generation i plays the best opponent of every generation; its score is
  the mean over those opponents, for either population;
- CIAO, current individual vs ancestral opponents (Cliff & Miller 1995): the matrix of
  generation i's best against generation j's best opponent, j <= i, drawn as a heat
  map (``jaxevo.plot.coevolution``).

Both come from one match matrix: ``F_a[i, j]`` / ``F_b[i, j]``, the first / second
population's fitness when the first's best of generation i meets the second's best of
generation j (mean over ``n_trials`` matches with fixed keys, so the matrix is
deterministic).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.types import PRNGKey, PyTree

MAX_GENERATIONS = 40  # generations kept in a run's tournament (evenly spaced)
TOURNAMENT_FILE = "coevolution.npz"
PLOT_FILES = ("master_tournament.png", "ciao.png")


def match_matrix(
    task: Any,
    params: PyTree,
    genomes_a: jax.Array,
    genomes_b: jax.Array,
    key: PRNGKey,
    n_trials: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Every individual of ``genomes_a`` (Ga, Da) against every one of ``genomes_b``.

    Args:
        task: a ``CoevolutionTask``.
        params: its params (one sweep point, no leading axis).
        genomes_a, genomes_b: the two populations' individuals (one row each).
        key: key of the matches; match (i, j), trial t uses ``fold_in(key, t)``, the
            same for every pair, so rows and columns compare like with like.
        n_trials: matches averaged per pair.
    Returns:
        (F_a, F_b), float64 arrays (Ga, Gb) of the first / second population's fitness.
    """
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValueError(f"n_trials must be an int >= 1, got {n_trials!r}")
    fa, fb = _matrix(
        task, params, jnp.asarray(genomes_a), jnp.asarray(genomes_b), key, n_trials
    )
    return np.asarray(fa, np.float64), np.asarray(fb, np.float64)


@functools.partial(jax.jit, static_argnums=(0, 5))
def _matrix(task, params, genomes_a, genomes_b, key, n_trials):
    keys = jax.vmap(lambda t: jax.random.fold_in(key, t))(jnp.arange(n_trials))

    def one(ga, gb):
        def trial(k):
            a, b = task.evaluate_match(k, ga, gb, params)
            return a.fitness, b.fitness

        fa, fb = jax.vmap(trial)(keys)
        return jnp.mean(fa), jnp.mean(fb)

    return jax.vmap(jax.vmap(one, (None, 0)), (0, None))(genomes_a, genomes_b)


def master_tournament(
    fitness_a: np.ndarray, fitness_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per generation, the mean score of the first population's best against every
    generation's best opponent (row means of F_a) and of the second's (column means
    of F_b); NaN where a match was invalid."""
    return np.mean(fitness_a, axis=-1), np.mean(fitness_b, axis=-2)


def ciao(fitness: np.ndarray) -> np.ndarray:
    """The matrix of current individuals (rows) vs ancestral opponents (columns):
    entries with j > i (opponents from the future) set to NaN."""
    fitness = np.asarray(fitness, np.float64)
    n = fitness.shape[-1]
    future = np.triu(np.ones((n, n), bool), k=1)
    return np.where(future, np.nan, fitness)


def tournament_generations(n_generations: int, limit: int = MAX_GENERATIONS):
    """At most ``limit`` generations, evenly spaced, the first and the last included."""
    if n_generations <= limit:
        return np.arange(n_generations)
    return np.unique(np.linspace(0, n_generations - 1, limit).round().astype(int))


def run_tournament(
    task: Any,
    task_params: PyTree,
    generation_best: dict[str, np.ndarray],
    *,
    key: PRNGKey | None = None,
    n_trials: int = 1,
    limit: int = MAX_GENERATIONS,
) -> dict[str, np.ndarray]:
    """The match matrices of every sweep point and replication of a co-evolution run.

    Args:
        task: the run's ``CoevolutionTask``.
        task_params: its params stacked over the S sweep points.
        generation_best: population name -> (G, S, R, D) (``RunResult.generation_best``
            or ``generation_best.npz``).
        key: key of the matches (default ``jax.random.key(0)``).
        n_trials, limit: matches per pair; generations kept (``tournament_generations``).
    Returns:
        ``generations`` (Gs,) and ``fitness_<name>`` (S, R, Gs, Gs) for each population
        (row: the first population's generation, column: the second's).
    """
    name_a, name_b = task.populations
    best_a, best_b = np.asarray(generation_best[name_a]), generation_best[name_b]
    generations = tournament_generations(best_a.shape[0], limit)
    key = jax.random.key(0) if key is None else key
    n_points, n_seeds = best_a.shape[1:3]
    out_a = np.zeros((n_points, n_seeds, len(generations), len(generations)))
    out_b = np.zeros_like(out_a)
    for s in range(n_points):
        params = jax.tree_util.tree_map(lambda x, s=s: np.asarray(x)[s], task_params)
        for r in range(n_seeds):
            out_a[s, r], out_b[s, r] = match_matrix(
                task,
                params,
                best_a[generations, s, r],
                np.asarray(best_b)[generations, s, r],
                key,
                n_trials,
            )
    return {
        "generations": generations,
        f"fitness_{name_a}": out_a,
        f"fitness_{name_b}": out_b,
    }


def tournament_files(run_dir: Path, plan: Any, generation_best: dict) -> None:
    """Write coevolution.npz and plots/master_tournament.png, plots/ciao.png."""
    import io

    from jaxevo.checkpoint import write_atomic
    from jaxevo.plot.coevolution import plot_ciao, plot_master_tournament

    data = run_tournament(plan.task, plan.task_params, generation_best)
    buffer = io.BytesIO()
    np.savez(buffer, **data)
    write_atomic(Path(run_dir) / TOURNAMENT_FILE, buffer.getvalue())
    plots = Path(run_dir) / "plots"
    plots.mkdir(exist_ok=True)
    labels = [
        ", ".join(f"{k}={v}" for k, v in point.items()) or "run"
        for point in plan.points
    ]
    plot_master_tournament(
        data, plan.task.populations, plots / PLOT_FILES[0], labels, plan.config.task
    )
    plot_ciao(data, plan.task.populations, plots / PLOT_FILES[1], plan.config.task)
