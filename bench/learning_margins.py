"""Learning-test margins: each learning test's statistic over many more seeds than it runs.

A learning test asserts that evolution reaches a threshold on a few seeds. On another CPU
(another vector ISA: AVX-512, AVX2, SSE4.2) XLA emits other code for the same program, the
last bits of the floats change and the evolutionary trajectory with them: the seeds a test
runs become, in effect, fresh seeds. Each learning threshold is therefore set from this
script: the test's per-seed statistic over seeds the test does not run (20 by default), and
an assertion that every one of them passes with a margin, or a success rate over the test's
seeds that the measured per-seed rate makes near-certain.

Each probe is a function of a test module, ``fn(seeds) -> per-seed values``, that the test
itself calls with its own seeds, so the measured and the asserted statistic are one code.

    python bench/learning_margins.py [--seeds 20] [--first 1000] [--only NAME ...]
                                     [--json out.json]

prints one row per probe: the statistic's min / median / max over the seeds, how many seeds
pass the test's per-seed criterion, and that criterion. Run it once more under
``XLA_FLAGS=--xla_cpu_max_isa=SSE4_2`` to see the same statistic on other last bits.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@dataclasses.dataclass(frozen=True)
class Probe:
    """One learning test's statistic.

    Attributes:
        module: the test module holding ``function`` (e.g. ``tests.strategies.test_ga``).
        function: ``fn(seeds: list[int]) -> array`` of one value per seed (a test
            that checks two statistics has two probes).
        criterion: the per-seed pass test, in words (shown in the table).
        passes: the per-seed pass test applied to the values.
        kwargs: extra keyword arguments of ``function`` (a parametrized test's case).
    """

    module: str
    function: str
    criterion: str
    passes: Callable[[np.ndarray], np.ndarray]
    kwargs: tuple[tuple[str, Any], ...] = ()

    def measure(self, seeds: list[int]) -> np.ndarray:
        fn = getattr(importlib.import_module(self.module), self.function)
        values = fn(seeds, **dict(self.kwargs))
        return np.asarray(values, dtype=np.float64).reshape(len(seeds))


PROBES: dict[str, Probe] = {}


def probe(
    name: str, module: str, function: str, criterion: str, passes, **kwargs
) -> None:
    """Register a probe under ``name`` (names are unique)."""
    if name in PROBES:
        raise ValueError(f"probe {name!r} is registered twice")
    PROBES[name] = Probe(module, function, criterion, passes, tuple(kwargs.items()))


# ----------------------------------------------------------------- strategies
probe(
    "ga-onemax",
    "tests.strategies.test_ga",
    "onemax_final_best",
    "best == 100 after 200 generations",
    lambda v: v == 100,
)
probe(
    "ga-trap",
    "tests.strategies.test_ga",
    "trap_final_best",
    "best >= 35 of 40 after 100 generations",
    lambda v: v >= 35,
)
probe(
    "openes-sphere",
    "tests.strategies.test_es",
    "openes_sphere_final",
    "f(mean) and best f < 5e-3",
    lambda v: v < 5e-3,
)
probe(
    "cmaes-rosenbrock",
    "tests.strategies.test_es",
    "cmaes_rosenbrock_final",
    "best f < 1e-6 after 1000 generations",
    lambda v: v < 1e-6,
)
probe(
    "cmaes-rastrigin",
    "tests.strategies.test_es",
    "cmaes_rastrigin_final",
    "best f < 6 after 300 generations",
    lambda v: v < 6.0,
)
for _case, _threshold in (
    ("snes-sphere", 1e-6),
    ("sep-cmaes-sphere", 1e-8),
    ("pgpe-sphere", 5e-2),
    ("pgpe-adam-sphere", 1e-3),
):
    probe(
        _case,
        "tests.strategies.test_es",
        "more_es_sphere_final",
        f"f(mean) and best f < {_threshold:g}",
        lambda v, t=_threshold: v < t,
        case=_case,
    )
probe(
    "cmaes-sphere-generations",
    "tests.strategies.test_es",
    "cmaes_sphere_generations",
    "best f < 1e-8 within 300 generations",
    lambda v: v <= 300,
)
for _pairing in ("index", "shuffle"):
    probe(
        f"modules-focused-{_pairing}",
        "tests.strategies.test_modules",
        "focused_module_distance",
        "module 1 distance < 0.0125",
        lambda v: v < 0.0125,
        pairing=_pairing,
    )
    probe(
        f"modules-unfocused-{_pairing}",
        "tests.strategies.test_modules",
        "unfocused_module_distance",
        "nearer of modules 0 and 2 > 0.1 (test: mean of 6 seeds)",
        lambda v: v > 0.1,
        pairing=_pairing,
    )
probe(
    "modules-own-credit",
    "tests.strategies.test_modules",
    "own_column_distance",
    "every module's distance < 0.05",
    lambda v: v < 0.05,
)
probe(
    "runner-credited",
    "tests.strategies.test_modules",
    "credited_module_0_distance",
    "module 0 distance < 0.05 (test: mean of 4 seeds)",
    lambda v: v < 0.05,
)
probe(
    "runner-uncredited",
    "tests.strategies.test_modules",
    "uncredited_module_0_distance",
    "module 0 distance > 0.1 (test: mean of 4 seeds)",
    lambda v: v > 0.1,
)
probe(
    "toy-reach",
    "tests.run.test_evolve",
    "toy_reach_evolved",
    "evolved mean fitness > -0.35 (test: best of 4 seeds)",
    lambda v: v > -0.35,
)
probe(
    "toy-reach-gain",
    "tests.run.test_evolve",
    "toy_reach_mean_gain",
    "population mean gain > 0.5",
    lambda v: v > 0.5,
)
probe(
    "evosax-snes-sphere",
    "tests.strategies.test_es",
    "evosax_snes_sphere_final",
    "f(mean) and best f < 1e-5",
    lambda v: v < 1e-5,
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds per probe")
    parser.add_argument(
        "--first", type=int, default=1000, help="first seed (tests use small seeds)"
    )
    parser.add_argument("--only", nargs="+", help="probe names (default: all)")
    parser.add_argument("--json", default=None, help="write every value here")
    args = parser.parse_args(argv)
    names = args.only or list(PROBES)
    unknown = sorted(set(names) - set(PROBES))
    if unknown:
        parser.error(f"unknown probes {unknown}; valid: {', '.join(PROBES)}")
    seeds = list(range(args.first, args.first + args.seeds))
    isa = os.environ.get("XLA_FLAGS", "") or "default ISA"
    print(f"# learning margins, seeds {seeds[0]}..{seeds[-1]}, XLA_FLAGS: {isa}")
    print("| probe | min | median | max | seeds passing | criterion | s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    out = {"seeds": seeds, "xla_flags": isa, "probes": {}}
    for name in names:
        p = PROBES[name]
        t0 = time.perf_counter()
        values = p.measure(seeds)
        passing = np.asarray(p.passes(values), bool)
        print(
            f"| {name} | {np.min(values):.4g} | {np.median(values):.4g} | "
            f"{np.max(values):.4g} | {int(passing.sum())}/{len(seeds)} | "
            f"{p.criterion} | {time.perf_counter() - t0:.0f} |",
            flush=True,
        )
        out["probes"][name] = {"values": values.tolist(), "passing": passing.tolist()}
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


# ----------------------------------------------------------------- tasks
probe(
    "rl-ctrnn-mean",
    "tests.tasks.test_paper002",
    "rl_population_mean",
    "population mean > 0.03 after 16 generations",
    lambda v: v > 0.03,
)
probe(
    "rl-ctrnn-best",
    "tests.tasks.test_paper002",
    "rl_best_so_far",
    "best so far > 0.3 after 16 generations",
    lambda v: v > 0.3,
)
probe(
    "lightswitch-ctrnn-mean",
    "tests.tasks.test_paper002",
    "lightswitch_population_mean",
    "population mean > 0.0115 (q99 of random populations; not asserted)",
    lambda v: v > 0.0115,
)
probe(
    "lightswitch-ctrnn-best",
    "tests.tasks.test_paper002",
    "lightswitch_best_so_far",
    "best so far > 0.04 after 16 generations",
    lambda v: v > 0.04,
)
probe(
    "snn-sine-margin",
    "tests.tasks.test_snn_sine",
    "evolved_minus_random",
    "evolved best - best of 384 random genomes > 0",
    lambda v: v > 0,
)
probe(
    "obstacle-mean",
    "tests.tasks.test_obstacle",
    "population_mean",
    "population mean > 110 after 10 generations",
    lambda v: v > 110,
)
probe(
    "obstacle-best",
    "tests.tasks.test_obstacle",
    "best_fitness",
    "best > 240 after 10 generations",
    lambda v: v > 240,
)
probe(
    "foraging-ff-mean",
    "tests.tasks.test_foraging",
    "feedforward_population_mean",
    "population mean > 85 after 30 generations",
    lambda v: v > 85,
)


if __name__ == "__main__":
    sys.exit(main())
