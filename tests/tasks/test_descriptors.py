"""Behaviour descriptors of the paper tasks and foraging-mo's objectives, recomputed in
NumPy from the rollouts; the fitness is the one the task always had."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from jaxevo.tasks import get
from jaxevo_tasks.foraging import LIGHT_THRESHOLD


def _run(task, n=3):
    params = task.default_params()
    genomes = jax.random.uniform(
        jax.random.key(5), (n, task.genome_size), minval=-1, maxval=1
    )
    keys = jax.random.split(jax.random.key(6), n)
    trials = jax.jit(jax.vmap(lambda k, g: task.evaluate(k, g, params)))(keys, genomes)
    return trials, params, genomes, keys


def test_obstacle_descriptor_is_the_mean_wheel_command_in_unit_square():
    task = dataclasses.replace(get("obstacle-avoidance"), n_steps=12, n_trials=2)
    result, params, genomes, keys = _run(task)

    def commands(k, g):
        ks = jax.random.split(k, task.n_trials)
        return jax.vmap(lambda kk: task.episode(kk, task.policy(g), params))(ks)

    rec = jax.jit(jax.vmap(commands))(keys, genomes)
    want = 0.5 * (np.asarray(rec["command"], np.float64).mean(axis=(1, 2)) + 1.0)
    np.testing.assert_allclose(np.asarray(result.descriptor), want, atol=1e-6)
    assert result.objectives is None


def test_foraging_mo_objectives_are_the_three_terms_and_sum_to_the_fitness():
    task = dataclasses.replace(get("foraging-mo"), n_steps=12, n_trials=1)
    result, params, genomes, keys = _run(task)
    obj = np.asarray(result.objectives, np.float64)
    assert obj.shape == (3, 3)
    for i, name in enumerate(("motion", "light", "food")):
        np.testing.assert_array_equal(obj[:, i], np.asarray(result.terms[name]))
    np.testing.assert_allclose(obj.sum(1), np.asarray(result.fitness), rtol=1e-5)
    rec = jax.jit(jax.vmap(lambda k, g: task.trials(k, task.policy(g), params, 1)))(
        keys, genomes
    )
    on_food = np.asarray(rec["on_food"]).mean(axis=(1, 2))
    near = (np.asarray(rec["max_light"]) > LIGHT_THRESHOLD).mean(axis=(1, 2))
    np.testing.assert_allclose(
        np.asarray(result.descriptor), np.stack([on_food, near], 1), atol=1e-6
    )
    from jaxevo.runner.config import make_config, make_strategy

    strategy = make_strategy(make_config(task, pop_size=8), task)
    assert strategy.accepts_objectives
