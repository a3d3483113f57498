"""Learning-test statistics of the team and co-evolution toy tasks over 20 seeds.

Not a speed benchmark: it measures, offline, the statistics whose thresholds
tests/run/test_teams.py and tests/run/test_coevolution.py assert, with the tests'
settings, and prints min / median / max over the seeds. Run:

    python bench/coevo_thresholds.py [--seeds 20]
"""

from __future__ import annotations

import argparse

import numpy as np

from jaxevo.analysis.coevolution import master_tournament, run_tournament
from jaxevo.runner import evolve, resolve
from jaxevo.runner.config import make_config
from jaxevo.tasks import get

TEAM = dict(generations=15, pop_size=16, strategy="snes", chunk=15)
PURSUIT = dict(generations=15, pop_size=16, strategy="snes", chunk=15)
N_TRIALS = 4  # matches per pair of the master tournament


def _stats(name: str, values: np.ndarray) -> None:
    values = np.asarray(values, np.float64)
    print(
        f"{name}: min {values.min():.4f} median {np.median(values):.4f} "
        f"max {values.max():.4f}, > 0 in {np.sum(values > 0)}/{values.size}; "
        f"means of seeds 4i..4i+3: {np.round(values.reshape(-1, 4).mean(1), 3)}",
        flush=True,
    )


def team(n_seeds: int) -> None:
    for name in ("toy-team", "toy-team-homogeneous"):
        result = evolve(name, seeds=n_seeds, **TEAM)
        mean = result.metrics["mean"][:, 0]
        _stats(f"{name} mean[-3:] - mean[0]", mean[-3:].mean(0) - mean[0])
        _stats(f"{name} mean[-3:]", mean[-3:].mean(0))


def pursuit(n_seeds: int) -> None:
    result = evolve("toy-pursuit", seeds=n_seeds, **PURSUIT)
    task = get("toy-pursuit")
    plan = resolve(make_config(task, seeds=n_seeds, **PURSUIT))
    data = run_tournament(
        task, plan.task_params, result.generation_best, n_trials=N_TRIALS
    )
    score_a, score_b = master_tournament(data["fitness_pursuer"], data["fitness_evader"])
    a, b = score_a[0], score_b[0]
    _stats("pursuer master score[-1] - score[0]", a[:, -1] - a[:, 0])
    _stats("pursuer master score[-3:] - score[0]", a[:, -3:].mean(1) - a[:, 0])
    _stats("evader master score[-1] - score[0]", b[:, -1] - b[:, 0])
    _stats("evader master score[-3:] - score[0]", b[:, -3:].mean(1) - b[:, 0])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    team(args.seeds)
    pursuit(args.seeds)
