"""Learning tests of the QD strategies on cheap toys, thresholds measured over 20 seeds
(``python -m tests.strategies.test_qd_learning``, numbers in each test's docstring).

- MAP-Elites from one start genome (all copies of 0, so the first batch sits in the
  centre cells) must spread over the 8 x 8 grid of the first two genes;
- novelty search must find the narrow goal of a deceptive 2-D toy (fitness leads to a
  trap on the other side) that the same GA driven by fitness never finds;
- NSGA-II must approach the ZDT1 front (hypervolume).
"""

from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.strategies as S

pytestmark = pytest.mark.learning

TRAP, GOAL, RADIUS = jnp.array([-3.0, 0.0]), jnp.array([3.0, 0.0]), 0.5
GENS = 60


def _scan(strategy, params, fitness_fn, descriptor_fn, gens, key, x0):
    k_init, k_run = jax.random.split(key)
    state = strategy.init(k_init, params, init_genome=x0)

    def body(state, k):
        genomes, state = strategy.ask(k, state)
        extra = {}
        if descriptor_fn is not None:
            extra["descriptors"] = descriptor_fn(genomes)
        return strategy.tell(state, genomes, fitness_fn(genomes), **extra)

    return jax.lax.scan(body, state, jax.random.split(k_run, gens))


def coverage_runs(seeds: np.ndarray) -> np.ndarray:
    """Final coverage of MAP-Elites (pop 32, 25 generations, sigma 0.1) per seed."""
    me = S.make(
        "map-elites", pop_size=32, genome_size=6, low=-1.0, high=1.0, cells=(8, 8)
    )
    params = me.default_params()

    def desc(g):
        return (g[:, :2] + 1.0) / 2.0

    def fit(g):
        return -jnp.sum(g[:, 2:] ** 2, axis=1)

    def one(seed):
        _, m = _scan(me, params, fit, desc, 25, jax.random.key(seed), jnp.zeros(6))
        return m["coverage"][-1]

    return np.asarray(jax.jit(jax.vmap(one))(jnp.asarray(seeds)))


def deceptive(g):
    """-distance to the trap, 10 within RADIUS of the goal (on the trap's far side)."""
    x = g.astype(jnp.float32)
    at_goal = jnp.linalg.norm(x - GOAL, axis=1) < RADIUS
    return jnp.where(at_goal, 10.0, -jnp.linalg.norm(x - TRAP, axis=1))


def deceptive_runs(seeds: np.ndarray, novelty: bool) -> np.ndarray:
    """Whether each seed's run found the goal (best-so-far 10) in GENS generations of
    pop 32 from the origin: the GA (binary tournaments, Gaussian sigma 0.4 on every
    gene), told the fitness or, under novelty search, the novelty (k = 10, archive of
    256 descriptors, added above novelty 0.5)."""
    common = dict(pop_size=32, genome_size=2, low=-5.0, high=5.0)
    ga = {"selection": "tournament"}
    if novelty:
        strategy = S.make("novelty", k=10, archive_size=256, base_options=ga, **common)
        params = strategy.default_params()
        params = params.replace(
            add_threshold=jnp.float32(0.5),
            base=params.base.replace(mutation_sigma=jnp.float32(0.4)),
        )
        desc = lambda g: g  # noqa: E731
    else:
        strategy = S.make("ga", **ga, **common)
        params = strategy.default_params().replace(
            mutation_rate=jnp.float32(1.0), mutation_sigma=jnp.float32(0.4)
        )
        desc = None

    def one(seed):
        state, _ = _scan(
            strategy, params, deceptive, desc, GENS, jax.random.key(seed), jnp.zeros(2)
        )
        return state.best_fitness >= 10.0

    return np.asarray(jax.jit(jax.vmap(one))(jnp.asarray(seeds)))


def zdt1(g):
    """ZDT1 (Zitzler, Deb & Thiele 2000) on genes in [0, 1], negated (maximised)."""
    f1 = g[:, 0]
    h = 1.0 + 9.0 * jnp.mean(g[:, 1:], axis=1)
    return -jnp.stack([f1, h * (1.0 - jnp.sqrt(f1 / h))], axis=1)


def nsga2_runs(seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, last) hypervolume of NSGA-II (SBX + polynomial mutation, pop 32, 30
    generations) on 6-gene ZDT1, reference (-1.1, -11); the true front's is 11.767."""
    mo = S.make(
        "nsga2", pop_size=32, genome_size=6, low=0.0, high=1.0,
        hv_reference=(-1.1, -11.0),
    )  # fmt: skip
    params = mo.default_params()

    def one(seed):
        k_init, k_run = jax.random.split(jax.random.key(seed))
        state = mo.init(k_init, params)

        def body(state, k):
            genomes, state = mo.ask(k, state)
            obj = zdt1(genomes)
            return mo.tell(state, genomes, obj[:, 1], objectives=obj)

        _, m = jax.lax.scan(body, state, jax.random.split(k_run, 30))
        return m["hypervolume"][0], m["hypervolume"][-1]

    first, last = jax.jit(jax.vmap(one))(jnp.asarray(seeds))
    return np.asarray(first), np.asarray(last)


def test_map_elites_spreads_from_one_start_genome():
    """Seeds 0-19 (AVX2 and SSE4.2 alike): final coverage min 0.547, median 0.727,
    max 0.891 of the 64 cells (the first batch fills ~1-4 centre cells); the test's 4
    seeds must each exceed 0.45."""
    coverage = coverage_runs(np.arange(4))
    assert np.all(coverage > 0.45), coverage


def test_nsga2_approaches_the_zdt1_front():
    """Seeds 0-19 (AVX2 and SSE4.2 alike): hypervolume after generation 1 min 8.17,
    median 8.91, max 9.74; after 30 min 11.48, median 11.67 (true front 11.767); gain
    min 1.95. The test's 4 seeds must each end above 11.3 and gain more than 1.5."""
    first, last = nsga2_runs(np.arange(4))
    assert np.all(last > 11.3) and np.all(last - first > 1.5), (first, last)


def test_novelty_search_escapes_the_deceptive_trap_fitness_does_not():
    """Seeds 0-19 (AVX2 and SSE4.2 alike): novelty search found the goal in 20/20
    runs, the fitness-driven GA in 0/20; of the test's 4 seeds novelty must find it in
    at least 3 and the GA in at most 1."""
    assert deceptive_runs(np.arange(4), novelty=True).sum() >= 3
    assert deceptive_runs(np.arange(4), novelty=False).sum() <= 1


if __name__ == "__main__":
    seeds = np.arange(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
    c = coverage_runs(seeds)
    print(f"coverage over {len(seeds)} seeds: min {c.min():.4f} median "
          f"{np.median(c):.4f} max {c.max():.4f}")  # fmt: skip
    first, last = nsga2_runs(seeds)
    gain = last - first
    print(f"nsga2 hypervolume: first min {first.min():.4f} median {np.median(first):.4f}"
          f" max {first.max():.4f}; last min {last.min():.4f} median "
          f"{np.median(last):.4f}; gain min {gain.min():.4f}")  # fmt: skip
    for novelty in (True, False):
        found = deceptive_runs(seeds, novelty)
        print(
            f"deceptive, novelty={novelty}: {found.sum()}/{len(seeds)} found the goal"
        )
