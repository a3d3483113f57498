"""Numerics: over 1,000 fuzzed genomes (genes at their bounds, i.e. tau = dt and
Izhikevich a, b, c, d at the ends of their ranges; extreme finite values; NaN / +-Inf
genes) through every network, the tasks (one per family in CI, every registered task with
``JAXEVO_FUZZ_ALL_TASKS=1``), every strategy and the runner's compiled generation,
nothing non-finite reaches a strategy state, the best-so-far or the metrics, and the
offending individuals rank worst and are counted exactly in ``n_invalid``.

Rules checked (jaxevo.types): an individual is invalid iff its fitness is not finite or
its genome holds a non-finite gene; a network given finite parameters and finite inputs,
however extreme, stays finite.
"""

import dataclasses
import os
import zlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets, strategies
from jaxevo.runner import compiled, make_config, sharding
from jaxevo.runner import params as P
from jaxevo.runner.config import make_strategy
from jaxevo.strategies.base import Strategy
from jaxevo.tasks import get, names
from tests.strategies.helpers import tell

F32_MAX = float(np.finfo(np.float32).max)
SPECIAL = (np.nan, np.inf, -np.inf)
# Compiling a task's evaluation costs 2-20 s on CPU (minutes for the MJX organisms), so
# CI fuzzes one task per family with 200 genomes each (1,000 genomes); set
# JAXEVO_FUZZ_ALL_TASKS=1 to fuzz every registered task with 72 genomes each.
CI_TASKS = ("toy-reach", "toy-bits", "snn-sine", "obstacle-avoidance", "rl-pnn")
ALL_TASKS = os.environ.get("JAXEVO_FUZZ_ALL_TASKS", "") == "1"
N_PER_TASK = 72 if ALL_TASKS else 200


def _floats(tree):
    return [
        np.asarray(x)
        for x in jax.tree_util.tree_leaves(tree)
        if jnp.issubdtype(jnp.asarray(x).dtype, jnp.inexact)
    ]


def _all_finite(tree):
    return all(np.all(np.isfinite(x)) for x in _floats(tree))


def _nothing_non_finite_entered(initial, tree):
    """Every float that was finite in ``initial`` still is (a wrapped library's own
    "unknown" markers, e.g. evosax's NaN best_solution before any tell, may stay)."""
    return all(
        np.all(np.isfinite(b) | ~np.isfinite(a))
        for a, b in zip(_floats(initial), _floats(tree), strict=True)
    )


def fuzz_genomes(task, n, rng):
    """n genomes for ``task`` in 6 families; returns (genomes, has_non_finite_gene)."""
    d = task.genome_size
    if task.genome_kind == "bits":
        g = rng.integers(0, 2, (n, d)).astype(np.uint8)
        g[0], g[1] = 0, 1
        g[2 : n // 4] = (rng.random((n // 4 - 2, d)) < 0.95).astype(np.uint8)
        return g, np.zeros(n, bool)
    low = -1.0 if task.low is None else task.low
    high = 1.0 if task.high is None else task.high
    g = rng.uniform(low, high, (n, d)).astype(np.float32)
    k = n // 6
    g[:k] = np.where(rng.random((k, d)) < 0.5, low, high)  # every gene at a bound
    g[k : 2 * k] = rng.choice(
        [-1e30, 1e30, -F32_MAX, F32_MAX, 1e-38, -0.0], (k, d)
    )  # extreme finite
    for i in range(2 * k, 3 * k):  # one to three non-finite genes
        cols = rng.choice(d, int(rng.integers(1, 4)), replace=False)
        g[i, cols] = rng.choice(SPECIAL, len(cols))
    g[3 * k] = np.nan
    g[3 * k + 1] = np.inf
    return g, ~np.all(np.isfinite(g), axis=1)


def _small(task):
    """The task's quick version with short evaluations (fewer steps and trials)."""
    task = task.quick_task()
    fields = {f.name for f in dataclasses.fields(task)}
    changes = {}
    if "n_steps" in fields:
        changes["n_steps"] = min(task.n_steps, 40)
    if "n_trials" in fields and "switch_after" not in fields:
        changes["n_trials"] = 1
    return dataclasses.replace(task, **changes) if changes else task


# PerModule overrides ``tell`` whole and does not (yet) treat a genome with a
# non-finite gene as invalid (the runner's compiled generation does, before any tell).
KNOWN_GAPS: dict[str, str] = {}  # strategy name -> why its fuzz case is an xfail


def _task_cases():
    cases = []
    for name in names() if ALL_TASKS else CI_TASKS:
        gap = KNOWN_GAPS.get(get(name).strategy)
        marks = pytest.mark.xfail(strict=True, reason=gap) if gap else ()
        cases.append(pytest.param(name, marks=marks))
    return cases


@pytest.mark.parametrize("name", _task_cases())
def test_fuzzed_genomes_through_every_task_and_its_strategy(name):
    task = _small(get(name))
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    genomes, bad_gene = fuzz_genomes(task, N_PER_TASK, rng)
    params = task.default_params()
    keys = jax.random.split(jax.random.key(0), N_PER_TASK)
    out = jax.jit(jax.vmap(task.evaluate, (0, 0, None)))(
        keys, jnp.asarray(genomes), params
    )
    fitness = np.asarray(out.fitness, np.float32)
    finite_genes = ~bad_gene
    in_bounds = finite_genes.copy()
    if task.genome_kind == "real":
        low = -1.0 if task.low is None else task.low
        high = 1.0 if task.high is None else task.high
        in_bounds &= np.all((genomes >= low) & (genomes <= high), axis=1)
    # genomes inside the bounds (the bounds themselves included) evaluate finitely,
    # with finite terms and network size
    assert np.all(np.isfinite(fitness[in_bounds])), fitness[in_bounds]
    for term, value in out.terms.items():
        assert np.all(np.isfinite(np.asarray(value)[in_bounds])), term
    assert np.all(np.isfinite(np.asarray(out.network_size)[in_bounds]))

    # the task's default strategy: invalid = non-finite fitness or non-finite gene
    config = make_config(task, pop_size=N_PER_TASK, seeds=1)
    strategy = make_strategy(config, task)
    state = strategy.init(jax.random.key(1), strategy.default_params())
    state, metrics = strategy.tell(state, jnp.asarray(genomes), jnp.asarray(fitness))
    # Out-of-bounds extremes (1e30, F32_MAX) may overflow to a non-finite fitness or
    # not, depending on the CPU's vector ISA (FMA or not): either way they count as
    # invalid; a bit or graph genome is never invalid.
    expected_invalid = bad_gene | ~np.isfinite(fitness)
    if task.genome_kind != "real":
        assert expected_invalid.sum() == 0
    assert int(metrics["n_invalid"]) == expected_invalid.sum()
    assert _all_finite(metrics), metrics
    assert _all_finite(state), name
    valid_best = np.max(np.where(expected_invalid, -np.inf, fitness))
    assert float(state.best_fitness) == valid_best
    best = int(np.argmax(np.where(expected_invalid, -np.inf, fitness)))
    np.testing.assert_array_equal(np.asarray(state.best_genome), genomes[best])
    genomes_next, _ = strategy.ask(jax.random.key(2), state)
    assert _all_finite(genomes_next)


def _net_specs():
    return [
        ("ctrnn", dict(n_neurons=5, n_inputs=6)),
        ("ctrnn", dict(n_neurons=5, n_inputs=6, variant="beer")),
        ("pnn", dict(n_neurons=12, n_inputs=7)),
        ("izhikevich", dict(n_neurons=4, n_inputs=2)),
        ("izhikevich", dict(n_neurons=4, n_inputs=2, clip_peak=True)),
        ("additive", dict(n_nodes=13, n_inputs=8)),
    ]


def _fuzz_params(net, rng, family):
    low, high = net.param_ranges()
    lows, treedef = jax.tree_util.tree_flatten(low)
    highs = jax.tree_util.tree_leaves(high)
    leaves = []
    for lo, hi in zip(lows, highs, strict=True):
        lo, hi = np.asarray(lo), np.asarray(hi)
        if not np.issubdtype(lo.dtype, np.floating):
            leaves.append(np.where(rng.random(lo.shape) < 0.5, lo, hi).astype(lo.dtype))
            continue
        if family == "bounds":
            value = np.where(rng.random(lo.shape) < 0.5, lo, hi)
        elif family == "inside":
            value = rng.uniform(lo, hi)
        elif family == "extreme":
            value = rng.choice([-1e30, 1e30, -1e6, 1e6, 1e-30, 0.0], lo.shape)
        else:  # non-finite
            value = np.where(
                rng.random(lo.shape) < 0.3, rng.choice(SPECIAL, lo.shape), lo
            )
        leaves.append(value.astype(np.float32))
    return jax.tree_util.tree_unflatten(treedef, leaves)


@pytest.mark.parametrize("name, kwargs", _net_specs())
def test_fuzzed_params_through_every_network(name, kwargs):
    """16 parameter sets per network (bounds, inside, extreme, non-finite) x 2 input
    kinds over 100 steps: finite parameters and inputs, however extreme, give finite
    states and outputs; non-finite ones never raise and keep the output shape."""
    net = nets.make(name, **kwargs)
    rng = np.random.default_rng(len(name) + len(kwargs))
    families = ["bounds"] * 4 + ["inside"] * 4 + ["extreme"] * 4 + ["non-finite"] * 4
    params = [_fuzz_params(net, rng, f) for f in families]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
    run = jax.jit(
        jax.vmap(lambda p, x: nets.rollout(net, p, jax.random.key(0), x), (0, None))
    )
    steps = 100
    for inputs in (
        rng.uniform(0, 1, (steps, net.n_inputs)),
        np.full((steps, net.n_inputs), 1e6),
    ):
        state, outputs = run(stacked, jnp.asarray(inputs, jnp.float32))
        assert outputs.shape == (len(families), steps, net.n_neurons)
        for i, family in enumerate(families):
            if family == "non-finite":
                continue
            one = jax.tree_util.tree_map(lambda x, i=i: x[i], state)
            assert np.all(np.isfinite(outputs[i])), (family, i)
            assert _all_finite(one), (family, i)
    if name == "ctrnn":  # tau exactly dt is one of the bounds
        assert float(net.param_ranges()[0].tau[0]) == net.dt


def _strategy_cases():
    cases = []
    for name in strategies.names():
        example = dict(strategies.REGISTRY[name].example or {})
        example.setdefault("pop_size", 8)
        example.setdefault("genome_size", 6)
        marks = ()
        if name in KNOWN_GAPS:
            marks = pytest.mark.xfail(strict=True, reason=KNOWN_GAPS[name])
        cases.append(pytest.param(name, example, marks=marks))
    return cases


@pytest.mark.parametrize("name, example", _strategy_cases())
def test_every_strategy_survives_fuzzed_genomes_and_fitness(name, example):
    """Per generation: a NaN / inf gene (row 0), a huge finite genome with a finite
    fitness (row 1), a non-finite fitness (row 2) and, once, a huge finite fitness
    (row 3); the fitness saturates, so it is finite for every finite genome. Rows 0 and
    2 are counted invalid; row 1 may be too, by a strategy whose own fitness shaping
    overflows on it (the structure strategies' size costs)."""
    strategy = strategies.make(name, **example)
    pop, d = strategy.pop_size, strategy.genome_size
    real = strategy.genome_kind == "real"
    rng = np.random.default_rng(7)
    state = initial = strategy.init(jax.random.key(0), strategy.default_params())
    for generation in range(6):
        genomes, state = strategy.ask(jax.random.key(generation + 1), state)
        genomes = np.array(genomes)
        # finite for every finite genome, also one inheriting huge genes from row 1
        fitness = -np.mean(np.clip(genomes.astype(np.float32), -10, 10) ** 2, axis=1)
        bad = np.zeros(pop, bool)
        if real:
            genomes[0, rng.integers(0, d)] = rng.choice(SPECIAL)
            genomes[1] = np.where(rng.random(d) < 0.5, 1e30, -F32_MAX)
            bad[0] = True
        fitness[2] = rng.choice(SPECIAL)
        fitness[3] = 1e30 if generation == 0 else fitness[3]
        bad[2] = True
        state, metrics = tell(  # QD strategies: descriptors = tanh of the genes
            strategy, state, jnp.asarray(genomes), jnp.asarray(fitness)
        )
        extra = int(metrics["n_invalid"]) - int(bad.sum())
        assert extra in ((0, 1) if real else (0,)), (generation, extra)
        assert _all_finite(metrics), (generation, metrics)
        assert _nothing_non_finite_entered(initial, state), generation
        assert np.all(np.isfinite(np.asarray(state.best_genome, np.float32)))
        assert np.isfinite(float(state.best_fitness))
    assert float(state.best_fitness) == np.float32(1e30)


@dataclasses.dataclass(frozen=True)
class Poisoned(Strategy):
    """A strategy whose every asked population holds four non-finite genomes (NaN,
    +inf, -inf gene; all NaN) and one at the upper bounds: the runner must count
    exactly four invalid individuals per generation and keep everything finite."""

    inner: Strategy | None = None

    def default_params(self):
        return self.inner.default_params()

    def _init(self, key, params, init_genome, init_population):
        return self.inner._init(key, params, init_genome, init_population)

    def _ask(self, key, state):
        genomes, state = self.inner._ask(key, state)
        rows = jnp.arange(3)
        genomes = genomes.at[rows, rows].set(jnp.asarray(SPECIAL, jnp.float32))
        genomes = genomes.at[3].set(jnp.nan)
        genomes = genomes.at[4].set(self.inner.bounds()[1])
        return genomes, state

    def _tell(self, state, genomes, fitness, valid):
        return self.inner._tell(state, genomes, fitness, valid)


def test_runner_counts_poisoned_individuals_and_stays_finite():
    task = get("toy-reach")
    inner = strategies.make(
        "snes", pop_size=8, genome_size=task.genome_size, low=task.low, high=task.high
    )
    strategy = Poisoned(8, task.genome_size, task.low, task.high, inner=inner)
    mesh = sharding.make_mesh(1)
    strategy_params = P.stack([P.normalize(strategy.default_params())] * 2)
    task_params = P.stack([P.normalize(task.default_params())] * 2)
    seeds = np.asarray([0, 1, 2], np.int32)
    states = compiled.build_init(task, strategy, mesh)(strategy_params, seeds)
    run = compiled.build_chunk(task, strategy, mesh, 5)
    states, metrics = run(states, task_params, seeds, np.int32(0), np.int32(5))
    metrics = jax.device_get(metrics)
    assert metrics["n_invalid"].shape == (5, 2, 3)
    np.testing.assert_array_equal(metrics["n_invalid"], 4)
    for name, values in metrics.items():
        assert np.all(np.isfinite(values)), name
    assert _all_finite(states)
    assert np.all(np.isfinite(np.asarray(states.best_genome)))
    bsf = metrics["best_so_far"]
    assert np.all(np.diff(bsf, axis=0) >= 0) and np.all(bsf >= metrics["best"])
