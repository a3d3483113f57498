"""Strategy ask+tell time per generation, jaxevo vs evosax's same strategy, same run.

Each measurement jits ``GENS`` generations of ask -> sphere fitness -> tell in one
``lax.scan`` (fitness inside the same program) and reports the time per generation, the
compile run excluded, block_until_ready. Pairs: OpenES / Open_ES (Adam), SNES / SNES,
CMA-ES / CMA_ES (full covariance, D = 100 only), sep-CMA-ES / Sep_CMA_ES (D = 10,000),
PGPE / PGPE (ClipUp) and our GA / SimpleGA configured alike (best half reproduce, uniform
crossover, Gaussian mutation of every gene, no elite).

    python bench/strategies.py --quick       # CPU smoke: pop 256 and 4096, D = 100
    python bench/strategies.py               # full: pop 256 / 4096 / 65536, D 100 / 10k
"""

from __future__ import annotations

import os
import sys

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jaxevo.strategies as S  # noqa: E402
from bench.common import Report, Row, arg_parser, finish, time_call  # noqa: E402


def _ours(name: str, pop: int, dim: int):
    if name == "ga":
        strategy = S.make(
            "ga",
            pop_size=pop,
            genome_size=dim,
            selection="truncation",
            crossover="uniform",
        )
        params = strategy.default_params().replace(
            truncation_fraction=jnp.float32(0.5),
            n_elites=jnp.int32(0),
            crossover_rate=jnp.float32(1.0),
            swap_prob=jnp.float32(0.5),
            mutation_rate=jnp.float32(1.0),
            mutation_sigma=jnp.float32(1.0),
        )
    else:
        strategy = S.make(name, pop_size=pop, genome_size=dim)
        params = strategy.default_params()
    state = strategy.init(jax.random.key(0), params)

    def step(state, key):
        genomes, state = strategy.ask(key, state)
        state, metrics = strategy.tell(state, genomes, -jnp.sum(genomes**2, axis=1))
        return state, metrics["best"]

    return state, step


def _evosax(name: str, pop: int, dim: int):
    import optax
    from evosax.algorithms import CMA_ES, PGPE, SNES, Open_ES, Sep_CMA_ES, SimpleGA

    solution = jnp.zeros((dim,), jnp.float32)
    if name == "openes":
        algo = Open_ES(
            pop,
            solution,
            optimizer=optax.adam(0.05),
            std_schedule=optax.constant_schedule(0.1),
        )
    else:
        cls = {
            "snes": SNES,
            "cmaes": CMA_ES,
            "sep-cmaes": Sep_CMA_ES,
            "pgpe": PGPE,
            "ga": SimpleGA,
        }[name]
        algo = cls(pop, solution)
    params = algo.default_params
    key = jax.random.key(0)
    if name == "ga":
        params = params.replace(crossover_rate=0.5)
        population = jax.random.normal(key, (pop, dim))
        state = algo.init(key, population, jnp.sum(population**2, axis=1), params)
    else:
        state = algo.init(key, solution, params)

    def step(state, key):
        k_ask, k_tell = jax.random.split(key)
        genomes, state = algo.ask(k_ask, state, params)
        fitness = jnp.sum(genomes**2, axis=1)
        state, metrics = algo.tell(k_tell, genomes, fitness, state, params)
        return state, metrics["best_fitness_in_generation"]

    return state, step


def _program(build, name, pop, dim, gens):
    """A no-argument callable running ``gens`` generations (jitted, one lax.scan)."""
    state, step = build(name, pop, dim)
    keys = jax.random.split(jax.random.key(1), gens)
    run = jax.jit(lambda s, ks: jax.lax.scan(step, s, ks))
    return lambda: run(state, keys)


def _time_pair(name, pop, dim, gens, rounds, min_time) -> tuple[float, float]:
    """Seconds per generation (ours, evosax): timings interleaved, best of ``rounds``."""
    programs = [_program(b, name, pop, dim, gens) for b in (_ours, _evosax)]
    best = [float("inf"), float("inf")]
    for _ in range(rounds):
        for i, program in enumerate(programs):
            _, seconds = time_call(program, repeats=1, min_time=min_time)
            best[i] = min(best[i], seconds / gens)
    return best[0], best[1]


PEER_NAMES = {
    "openes": "Open_ES",
    "snes": "SNES",
    "cmaes": "CMA_ES",
    "sep-cmaes": "Sep_CMA_ES",
    "pgpe": "PGPE",
    "ga": "SimpleGA",
}


def main(argv=None) -> Report:
    """Run the benchmark; returns the report (rows also printed)."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument("--pops", type=int, nargs="+", help="override populations")
    parser.add_argument("--dims", type=int, nargs="+", help="override genome sizes")
    parser.add_argument("--only", nargs="+", help="strategies to run (default: all)")
    args = parser.parse_args(argv)
    from importlib.metadata import version

    evosax_version = version("evosax")
    pops = args.pops or ((256, 4096) if args.quick else (256, 4096, 65536))
    dims = args.dims or ((100,) if args.quick else (100, 10_000))
    rounds, min_time = (2, 0.05) if args.quick else (3, 0.05)
    report = Report("strategies")
    for dim in dims:
        names = ["openes", "snes", "cmaes" if dim <= 100 else "sep-cmaes", "pgpe", "ga"]
        names = [n for n in names if not args.only or n in args.only]
        for pop in pops:
            gens = 20 if pop * dim <= 4096 * 100 else 5
            for name in names:
                ours, peer = _time_pair(name, pop, dim, gens, rounds, min_time)
                report.add(
                    Row(
                        figure=f"{name} ask+tell pop={pop} D={dim}",
                        jaxevo=ours * 1e3,
                        peer=peer * 1e3,
                        peer_name=f"evosax {evosax_version} {PEER_NAMES[name]}",
                        unit="ms/gen",
                        target="<= evosax",
                        met=ours <= peer * 1.05,
                        note="met allows 5% timing noise",
                    )
                )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
