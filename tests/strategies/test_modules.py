"""Per-module populations (paper 003, section 4.3.3): bookkeeping of who gets which
fitness, per-module credit, learning only where the fitness looks, runner compatibility.

The contract test (tests/strategies/test_contract.py) already runs ``per-module`` through
loop == scan, same key -> same result and NaN handling via its registry example."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.strategies as S
from jaxevo.strategies.modules import PerModule
from jaxevo.tasks import EvalResult, Task

N_MODULES, D, POP = 3, 2, 8
TARGET = 0.5


def make(pairing="index", pop=POP, **kw) -> PerModule:
    return S.make(
        "per-module",
        pop_size=pop,
        genome_size=N_MODULES * D,
        n_modules=N_MODULES,
        base="ga",
        base_options={"selection": "elitism", "crossover": "none"},
        pairing=pairing,
        low=-1.0,
        high=1.0,
        **kw,
    )


def params_of(strategy):
    p = strategy.default_params()
    return p.replace(
        base=p.base.replace(
            truncation_fraction=jnp.float32(1.0),
            elite_fraction=jnp.float32(0.25),
            mutation_rate=jnp.float32(0.5),
            mutation_sigma=jnp.float32(0.05),
        )
    )


def only_module_1(genomes):
    """Fitness that looks at module 1 alone: -|module 1 genome - TARGET|^2."""
    g = genomes.reshape(genomes.shape[0], N_MODULES, D)
    return -jnp.sum((g[:, 1] - TARGET) ** 2, axis=-1)


def module_distances(strategy, state):
    """(n_modules,) mean squared distance to TARGET of each module's population."""
    pops = np.asarray(state.modules.population)  # (M, P, D)
    return ((pops - TARGET) ** 2).sum(-1).mean(-1)


@pytest.fixture(scope="module")
def shuffled():
    return make("shuffle")


def test_shuffle_pairing_assembles_and_credits_each_modules_own_individuals(shuffled):
    strategy = shuffled
    state = strategy.init(jax.random.key(0), params_of(strategy))
    genomes, asked = strategy.ask(jax.random.key(1), state)
    pairing = np.asarray(asked.pairing)
    pops = np.asarray(asked.modules.population)  # what each base GA asked, own order
    assert sorted(pairing[0]) == list(range(POP))  # a permutation per module
    assert not np.array_equal(pairing[0], pairing[1])
    g = np.asarray(genomes).reshape(POP, N_MODULES, D)
    for j in range(POP):
        for m in range(N_MODULES):
            np.testing.assert_array_equal(g[j, m], pops[m, pairing[m, j]])
    fitness = np.arange(POP, dtype=np.float32) * 1.5 - 3.0
    credit = np.asarray(strategy.module_credit(asked.pairing, jnp.asarray(fitness)))
    expected = np.zeros((N_MODULES, POP), np.float32)
    for m in range(N_MODULES):
        for j in range(POP):
            expected[m, pairing[m, j]] = fitness[j]  # organism j's fitness
    np.testing.assert_array_equal(credit, expected)
    own = np.asarray(strategy._module_populations(asked.pairing, genomes))
    np.testing.assert_array_equal(own, pops)  # each base tell gets its own order


def test_each_module_gga_sees_exactly_its_credit(shuffled):
    """The per-module GA's tell equals a direct tell of that module's population."""
    strategy = shuffled
    state = strategy.init(jax.random.key(3), params_of(strategy))
    genomes, asked = strategy.ask(jax.random.key(4), state)
    fitness = only_module_1(genomes)
    told, metrics = strategy.tell(asked, genomes, fitness)
    base = strategy.base_strategy
    credit = strategy.module_credit(asked.pairing, fitness)
    for m in range(N_MODULES):
        module_state = jax.tree.map(lambda x, m=m: x[m], asked.modules)
        direct, _ = base.tell(module_state, module_state.population, credit[m])
        np.testing.assert_array_equal(told.modules.population[m], direct.population)
    assert float(metrics["best"]) == pytest.approx(float(jnp.max(fitness)))
    assert float(told.best_fitness) == pytest.approx(float(jnp.max(fitness)))
    best = int(jnp.argmax(fitness))
    np.testing.assert_array_equal(told.best_genome, genomes[best])


def _keys(seeds):
    return jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))


def only_module_1_outcome(seeds, pairing):
    """40 generations on ``only_module_1``: per seed (M + 1,) values, each module's mean
    squared distance to TARGET at the end, then the last generation's best."""
    strategy = make(pairing)

    def run(key):
        k_init, k_run = jax.random.split(key)
        state = strategy.init(k_init, params_of(strategy))

        def body(state, k):
            genomes, state = strategy.ask(k, state)
            state, metrics = strategy.tell(state, genomes, only_module_1(genomes))
            return state, metrics["best"]

        state, best = jax.lax.scan(body, state, jax.random.split(k_run, 40))
        pops = state.modules.population  # (M, P, D)
        distances = jnp.mean(jnp.sum((pops - TARGET) ** 2, -1), -1)
        return jnp.concatenate([distances, best[-1:]])

    return np.asarray(jax.jit(jax.vmap(run))(_keys(seeds)))


def focused_module_distance(seeds, pairing):
    """Per seed: module 1's (the one the fitness looks at) distance at the end."""
    return only_module_1_outcome(seeds, pairing)[:, 1]


def unfocused_module_distance(seeds, pairing):
    """Per seed: the smaller distance of modules 0 and 2 (selected at random w.r.t.
    their own genes) at the end."""
    return only_module_1_outcome(seeds, pairing)[:, [0, 2]].min(axis=1)


@pytest.mark.learning
@pytest.mark.parametrize("pairing", ["index", "shuffle"])
def test_only_the_module_the_fitness_looks_at_improves(pairing):
    """A uniform population in [-1, 1]^2 has mean squared distance ~1.17 to (0.5, 0.5).
    Module 1 (the one the fitness looks at) ends below 0.0125 on each of 6 seeds (probe
    modules-focused-*, seeds 1000-1019: 0.0017 - 0.0066); modules 0 and 2, selected at
    random w.r.t. their own genes, drift: some seeds collapse near the target by chance
    (probe modules-unfocused-*, the nearer of the two: 0.025 - 1.8 (index), 0.076 - 2.3
    (shuffle), 13 of 20 above 0.3), so their mean over the 6 seeds must exceed 0.1
    (resampling the 20 values: fails with probability < 0.2 %)."""
    start = strategy_start_distances(pairing)
    assert start[1] > 0.3
    out = only_module_1_outcome((0, 1, 2, 3, 4, 5), pairing)
    assert (out[:, 1] < 0.0125).all(), out
    assert out[:, [0, 2]].min(axis=1).mean() > 0.1, out
    assert (out[:, -1] > -0.05).all(), out


def strategy_start_distances(pairing):
    strategy = make(pairing)
    return module_distances(
        strategy, strategy.init(jax.random.key(0), params_of(strategy))
    )


def _per_module(genomes):
    g = genomes.reshape(genomes.shape[0], N_MODULES, D)
    return -jnp.sum((g - TARGET) ** 2, axis=-1)  # (P, M): each module its own


def _own_column_run(key):
    strategy = make("shuffle")
    k_init, k_run = jax.random.split(key)
    state = strategy.init(k_init, params_of(strategy))

    def body(state, k):
        genomes, state = strategy.ask(k, state)
        fit = _per_module(genomes)
        state, metrics = strategy.tell(state, genomes, fit)
        return state, (metrics["mean"], jnp.mean(jnp.mean(fit, axis=1)))

    return jax.lax.scan(body, state, jax.random.split(k_run, 40))


def own_column_distance(seeds):
    """40 generations, each module credited its own column: per seed the largest of
    the modules' mean squared distances to TARGET at the end."""

    def run(key):
        state, _ = _own_column_run(key)
        pops = state.modules.population  # (M, P, D)
        return jnp.max(jnp.mean(jnp.sum((pops - TARGET) ** 2, -1), -1))

    return np.asarray(jax.jit(jax.vmap(run))(_keys(seeds)))


@pytest.mark.learning
def test_per_module_fitness_credits_each_module_its_own_column():
    """Every module converges on its own credit: below 0.05 on each of 3 seeds (probe
    modules-own-credit, seeds 1000-1019: 0.002 - 0.024, median 0.0063); the organism's fitness is the module
    mean; one NaN module makes the organism invalid."""
    assert (own_column_distance((0, 1, 2)) < 0.05).all()
    strategy = make("shuffle")
    state, (mean, reference) = jax.jit(_own_column_run)(jax.random.key(2))
    np.testing.assert_allclose(mean, reference, rtol=1e-5)  # organism = module mean
    nan = jnp.full((POP, N_MODULES), jnp.nan).at[:, 0].set(1.0)
    genomes, asked = strategy.ask(jax.random.key(0), state)
    told, metrics = strategy.tell(asked, genomes, nan)
    assert int(metrics["n_invalid"]) == POP  # one NaN module makes the organism NaN
    assert np.isfinite(np.asarray(told.modules.population)).all()


def test_init_from_a_whole_organism_population_splits_it_per_module():
    strategy = make()
    pop = jax.random.uniform(jax.random.key(0), (POP, N_MODULES * D), minval=-1)
    state = strategy.init(jax.random.key(1), params_of(strategy), init_population=pop)
    genomes, _ = strategy.ask(jax.random.key(2), state)
    np.testing.assert_array_equal(genomes, pop)


def test_runs_unchanged_through_the_runner():
    from jaxevo.runner import evolve

    result = evolve(
        "toy-reach",
        generations=3,
        pop_size=6,
        strategy="per-module",
        strategy_options={"n_modules": 2, "base": "ga"},
    )
    assert (
        result.best_genomes.shape[-1]
        == S.make(
            "per-module",
            pop_size=6,
            genome_size=result.best_genomes.shape[-1],
            n_modules=2,
        ).genome_size
    )
    best = result.metrics["best_so_far"][:, 0, 0]
    assert np.all(np.diff(best) >= 0) and np.isfinite(best).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(genome_size=7, n_modules=3), "multiple of n_modules"),
        (dict(genome_size=6, n_modules=0), "n_modules"),
        (dict(genome_size=6, n_modules=2, pairing="random"), "index, shuffle"),
        (dict(genome_size=6, n_modules=2, base="nope"), "valid:"),
        (dict(genome_size=6, n_modules=2, base="per-module"), "another strategy"),
        (dict(genome_size=6, n_modules=2, base_options={"low": 0.0}), "low"),
        (
            dict(genome_size=4, n_modules=2, low=[0.0, -1.0, -1.0, -1.0]),
            "identically",
        ),
    ],
)
def test_bad_configuration_raises_one_clear_valueerror(kwargs, match):
    with pytest.raises(ValueError, match=match):
        S.make("per-module", pop_size=4, **kwargs)


def test_bad_fitness_shape_raises():
    strategy = make()
    state = strategy.init(jax.random.key(0), params_of(strategy))
    genomes, state = strategy.ask(jax.random.key(1), state)
    with pytest.raises(ValueError, match=r"\(8,\) or \(8, 3\)"):
        strategy.tell(state, genomes, jnp.zeros((POP, 2)))


@dataclasses.dataclass(frozen=True)
class _TwoParts(Task):
    """Two modules of 2 genes; each module's credit is its own distance to 0.5, the
    organism's fitness looks at module 1 only (as a part that undocked would)."""

    with_credit: bool = True

    name = "two-parts"
    description = "per-module credit through the runner"
    strategy = "per-module"
    strategy_options = {"n_modules": 2, "base": "ga"}

    @property
    def genome_size(self):
        return 4

    def default_params(self):
        return {"target": jnp.float32(0.5)}

    def evaluate(self, key, genome, params):
        credit = -jnp.sum((genome.reshape(2, 2) - params["target"]) ** 2, axis=1)
        return EvalResult(
            fitness=credit[1],
            terms={},
            network_size=jnp.float32(4.0),
            module_fitness=credit if self.with_credit else None,
        )


def runner_module_0_distance(seeds, with_credit):
    """Through ``evolve`` (40 generations, pop 16, one replication per seed): per seed
    module 0's squared distance to 0.5 in the best genome."""
    from jaxevo.runner import evolve

    result = evolve(
        _TwoParts(with_credit=with_credit),
        generations=40,
        pop_size=16,
        seeds=list(seeds),
    )
    best = np.asarray(result.best_genomes[0])  # (R, 4)
    return np.sum((best[:, :2] - 0.5) ** 2, axis=1), result


def credited_module_0_distance(seeds):
    """Per seed, with per-module credit (see ``runner_module_0_distance``)."""
    return runner_module_0_distance(seeds, True)[0]


def uncredited_module_0_distance(seeds):
    """Per seed, credited with the organism's fitness only (module 1's)."""
    return runner_module_0_distance(seeds, False)[0]


@pytest.mark.learning
def test_the_runner_credits_each_module_its_task_module_fitness():
    """Module 0 converges only on its own credit; on the organism's fitness it drifts.
    Probes runner-credited / runner-uncredited, seeds 1000-1019: with credit 4e-5 - 0.07
    (18 of 20 below 0.01), without 0.034 - 3.1 (median 1.3). Over 4 seeds the mean
    distance must be below 0.05 with credit and above 0.1 without (resampling the 20
    values: each fails with probability <= 0.1 %)."""
    seeds = (0, 1, 2, 3)
    with_credit, result = runner_module_0_distance(seeds, True)
    without, _ = runner_module_0_distance(seeds, False)
    assert with_credit.mean() < 0.05 < 0.1 < without.mean(), (with_credit, without)
    assert (result.metrics["best_so_far"][-1, 0] > -0.1).all()
