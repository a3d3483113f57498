"""snn-sine / snn-variable-sine (paper 003 D1-D2): Algorithm 3.4 parity, persistent
state, tiny runs through the runner, a learning test."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.genome import output_indices, to_izhikevich, vector_to_graph
from jaxevo.runner import evolve
from jaxevo_tasks.snn_sine import (
    SNN_SINE,
    SNN_VARIABLE_SINE,
    sine_schedule,
    table_bound,
)

SIG = (0.0, -1.0, 1.0, 0.0)
VAL = (0.7, 1.0)


def algorithm_34(spikes, variable, n_steps, drive=14.0):
    """Float64 port of the thesis' Algorithm 3.4 loop (fitness every step): returns
    (fitness, input of every step, output of every step)."""
    spike = [0, 0, 0]
    inp = 0.0 if variable else drive
    phase, out, fitness = 0.0, 0.0, 0.0
    inputs, outputs = [], []
    for i in range(n_steps):
        inputs.append(inp)
        for k in range(3):
            if spikes[i, k] > 0.0:
                spike[k] += 1
        if i % 5 == 0:
            if variable:
                m = i % 240
                if m > 139:
                    if m > 200:
                        inp, phase = 14.0, phase + 45.0
                    else:
                        inp, phase = 0.0, 0.0
                elif m > 59:
                    inp, phase = 7.0, phase + 45.0 / 2.0
                else:
                    inp, phase = 0.0, 0.0
            else:
                phase += 45.0
            s = [min(c, 1) for c in spike]
            out = SIG[s[0] + 2 * s[1]] * VAL[s[2]]
            spike = [0, 0, 0]
            if phase == 360.0:
                phase = 0.0
        fitness += -5.0 * abs(np.sin(phase * np.pi / 180.0) - out) + 10.0
        outputs.append(out)
    return fitness, np.asarray(inputs), np.asarray(outputs)


@pytest.fixture(scope="module")
def random_genomes():
    from jaxevo import strategies

    task = SNN_SINE
    s = strategies.make(
        "eant", pop_size=16, genome_size=task.genome_size, **task.strategy_options
    )
    return s.init(jax.random.key(0)).population


@pytest.mark.parametrize("task", [SNN_SINE, SNN_VARIABLE_SINE], ids=lambda t: t.name)
def test_fitness_matches_algorithm_34(task, random_genomes):
    params = task.default_params()
    rollout = jax.jit(task.rollout)
    evaluate = jax.jit(task.evaluate)
    for i in range(4):
        genome = random_genomes[i]
        rec = rollout(jax.random.key(i), genome, params)
        spikes = np.asarray(rec["spikes"])[:, output_indices(task.spec, "izhikevich")]
        ref_fit, ref_in, ref_out = algorithm_34(spikes, task.variable, task.n_steps)
        assert np.allclose(np.asarray(rec["output"]), ref_out, atol=1e-6)
        assert np.allclose(np.asarray(rec["input"]), ref_in, atol=1e-6)
        fit = float(evaluate(jax.random.key(i), genome, params).fitness)
        assert abs(fit - ref_fit) < 1e-3 * task.n_steps


def test_schedule_and_bounds():
    level, units, boundary = sine_schedule(240, 5, True)
    assert boundary.sum() == 48 and boundary[0] and boundary[5]
    assert set(np.unique(level)) == {0.0, 0.5, 1.0}
    assert abs(table_bound(100, 5, False) - 998.2233) < 1e-3
    assert table_bound(240, 5, True) < 2400
    assert SNN_SINE.max_fitness == 1000 and SNN_VARIABLE_SINE.max_fitness == 2400


def test_state_persists_across_windows(random_genomes):
    """The rollout's membrane potentials are one uninterrupted run of the net."""
    task = SNN_SINE
    params = task.default_params()
    genome = random_genomes[1]
    rec = jax.jit(task.rollout)(jax.random.key(0), genome, params)
    g = vector_to_graph(task.spec, genome)
    net, p = to_izhikevich(task.spec, g)
    inputs = jnp.full((task.n_steps, 1), 14.0)
    _, spikes = jax.jit(lambda: nets.rollout(net, p, jax.random.key(0), inputs))()
    # the Euler map is chaotic in float32 (see jaxevo.nets.izhikevich): compare the
    # first 40 steps, 8 windows, which a reset at a window boundary would break
    assert np.array_equal(np.asarray(rec["spikes"])[:40], np.asarray(spikes)[:40])
    assert np.asarray(spikes)[:40].sum() > 0


@pytest.mark.parametrize("task", [SNN_SINE, SNN_VARIABLE_SINE], ids=lambda t: t.name)
def test_two_generations_tiny(task):
    res = evolve(task, generations=2, pop_size=16, seeds=2, chunk=2)
    assert res.metrics["best"].shape == (2, 1, 2)
    assert np.all(np.isfinite(res.best_fitness))
    assert 0 < float(res.best_fitness.max()) <= task.max_fitness
    assert "strategy_mean_hidden" in res.metrics


LEARN = {"generations": 24, "pop_size": 16, "chunk": 2}


@functools.lru_cache(maxsize=1)
def random_best() -> float:
    """The best fitness of as many random genomes (24 x 16) as the learning run
    evaluates."""
    from jaxevo import strategies

    task = SNN_SINE
    s = strategies.make(
        "eant", pop_size=16, genome_size=task.genome_size, **task.strategy_options
    )
    randoms = jnp.concatenate(
        [s.init(jax.random.key(100 + i)).population for i in range(24)]
    )
    ev = jax.jit(jax.vmap(task.evaluate, in_axes=(0, 0, None)))
    keys = jax.random.split(jax.random.key(1), randoms.shape[0])
    return float(jnp.max(ev(keys, randoms, task.default_params()).fitness))


def evolved_minus_random(seeds):
    """Per seed: the best fitness evolution (pop 16, 24 generations, one ``evolve``
    call for all seeds) finds, minus ``random_best()``."""
    res = evolve(SNN_SINE, seeds=list(seeds), **LEARN)
    return res.best_fitness[0] - random_best()


@pytest.mark.learning
def test_learning_beats_random_genomes():
    """Evolution (pop 16, 24 generations) beats the best of as many random genomes
    (384; best 751 of at most 1000) in at least 1 of 4 replications.

    Threshold from ``bench/learning_margins.py --only snn-sine-margin``, 20 seeds
    (1000-1019), evolved best minus random best: AVX2 min -17.9, median 17.3, max 53.2,
    17/20 above 0; SSE4_2 min -17.5, median 19.1, max 87.1, 17/20 above 0. A seed beats
    random search with p = 34/40 = 0.85, so 4 seeds all fail with 0.15^4 = 0.05 %.
    """
    margin = evolved_minus_random([0, 1, 2, 3])
    assert np.sum(margin > 0) >= 1, (margin, random_best())
