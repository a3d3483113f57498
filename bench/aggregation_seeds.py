"""Seed statistics behind the ``aggregation`` learning test's thresholds.

Runs the test's tiny configuration (``tests/tasks/test_aggregation.py``: 4 e-pucks,
0.5 m box, 100-step single trials, population 16, 8 generations) for 20 seeds in one
vmapped call and prints, per seed, the mean fitness of generation 0 (random genomes)
and the best and mean fitness of the last generation, with min / median / max::

    python bench/aggregation_seeds.py [--seeds 20] [--generations 8]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jaxevo.runner import evolve  # noqa: E402
from tests.tasks.test_aggregation import TINY, TINY_POP  # noqa: E402


def main(argv=None) -> dict[str, np.ndarray]:
    """Run the seeds; returns the per-seed statistics."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--generations", type=int, default=8)
    args = parser.parse_args(argv)
    seeds = tuple(range(args.first_seed, args.first_seed + args.seeds))
    result = evolve(TINY, generations=args.generations, pop_size=TINY_POP, seeds=seeds)
    m = result.metrics
    stats = {
        "gen0_mean": np.asarray(m["mean"][0, 0]),
        "last_mean": np.asarray(m["mean"][-1, 0]),
        "last_best": np.asarray(m["best"][-1, 0]),
    }
    for name, v in stats.items():
        print(
            f"{name:10s} min {v.min():.4f} median {np.median(v):.4f} max {v.max():.4f}"
            f"  per seed {np.round(v, 4).tolist()}"
        )
    return stats


if __name__ == "__main__":
    main()
