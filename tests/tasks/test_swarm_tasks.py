"""Multi-robot tasks on the swarm world: predator-prey (co-evolved), collective
foraging (teams, shared food) and mEDEA (online embodied evolution).

Each task's bookkeeping is checked against its definition (zero-sum match fitness, the
shared food never eaten twice, mEDEA's silence without neighbours), same key -> same
result, and each learns: thresholds from bench/coevo_thresholds.py over 20 seeds.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.analysis.coevolution import master_tournament, run_tournament
from jaxevo.runner import evolve, make_config, resolve
from jaxevo.tasks import clone, get
from jaxevo_tasks.medea import online_evolution, run_online
from tests.run.test_coevolution import TRIALS

PREDATOR = dict(generations=15, pop_size=16, seeds=4, chunk=15, quick=True)
FORAGING = dict(generations=8, pop_size=24, seeds=4, chunk=8, quick=True)
MEDEA_LIFETIMES = 30


def medea_task():
    """The mEDEA swarm of the learning test."""
    return get("medea")


def test_predator_prey_is_zero_sum_and_catches_are_timed():
    task = get("predator-prey").quick_task()
    params = task.default_params()
    rng = np.random.default_rng(0)
    keys = jax.random.split(jax.random.key(1), 16)
    ga = jnp.asarray(rng.uniform(-1, 1, task.genome_sizes[0]), jnp.float32)
    gb = jnp.zeros(task.genome_sizes[1], jnp.float32)  # a prey that stands still
    play = jax.jit(jax.vmap(task.evaluate_match, (0, None, None, None)))
    a, b = play(keys, ga, gb, params)
    np.testing.assert_allclose(a.fitness + b.fitness, 1.0, atol=1e-6)
    caught = np.asarray(a.terms["caught"]) > 0
    assert np.all((np.asarray(a.fitness) > 1e-6) == caught)
    again = play(keys, ga, gb, params)[0]
    np.testing.assert_array_equal(again.fitness, a.fitness)
    # Neither robot moves: no catch (random starts are clear of each other).
    still = play(keys, jnp.zeros_like(ga), gb, params)[0]
    np.testing.assert_allclose(still.fitness, 0.0, atol=1e-6)
    rollout = task.rollout(keys[0], jnp.concatenate([ga, gb]), params)
    gap = np.asarray(rollout["gap"])
    first = np.argmax(np.asarray(rollout["caught"])) if caught[0] else None
    if first is not None:  # at the catch the bodies touch (or nearly)
        assert gap[first] < float(params.catch_distance) + 0.002


def test_collective_foraging_shares_food():
    task = dataclasses.replace(get("collective-foraging").quick_task(), n_steps=120)
    params = task.default_params()
    rng = np.random.default_rng(3)
    genomes = jnp.asarray(rng.uniform(-1, 1, (3, task.genome_size)), jnp.float32)
    key = jax.random.key(2)
    out = jax.jit(task.rollout_team)(key, genomes, params)
    left = np.asarray(out["food_left"])
    units = float(params.food_units)
    eaten = np.asarray(out["ate"]).sum()
    n_zones = int(np.asarray(params.env.world.arena.circle_mask).sum())
    # Every unit eaten left a zone: food eaten == food gone, never below zero.
    assert eaten == pytest.approx(n_zones * units - left[-1].sum())
    assert np.all(left >= 0) and np.all(np.diff(left, axis=0) <= 0)
    none = params.replace(food_units=jnp.float32(0.0))
    starved = jax.jit(task.evaluate_team)(key, genomes, none)
    np.testing.assert_array_equal(starved.terms["food"], 0.0)
    result = jax.jit(task.evaluate_team)(key, genomes, params)
    np.testing.assert_allclose(
        result.terms["food"], 0.25 * np.asarray(result.terms["ate"]), rtol=1e-6
    )
    clones = get("collective-foraging-homogeneous").quick_task()
    clones = dataclasses.replace(clones, n_steps=120)
    one = clones.evaluate(key, genomes[0], params)
    team = clones.evaluate_team(key, clone(genomes[0], 3), params)
    np.testing.assert_allclose(one.fitness, np.mean(team.fitness), rtol=1e-6)


def test_medea_without_neighbours_falls_silent():
    task = dataclasses.replace(get("medea"), lifetime=20)
    params = task.default_params()
    alone = params.replace(env=params.env.replace(comm_range=jnp.float32(0.0)))
    records = online_evolution(jax.random.key(0), task, alone, 3)
    np.testing.assert_array_equal(records["spread"], 0.0)
    np.testing.assert_array_equal(records["n_active"], [8, 0, 0])
    # Everyone hears everyone (range 10 m): all stay active, each reaches 7 others.
    near = params.replace(env=params.env.replace(comm_range=jnp.float32(10.0)))
    records = online_evolution(jax.random.key(0), task, near, 3)
    np.testing.assert_array_equal(records["spread"], 7.0)
    with pytest.raises(ValueError, match="lifetimes must be an int >= 1, got 0"):
        run_online(jax.random.key(0), task, 0)


def test_medea_spread_improves():
    # bench/coevo_thresholds.py, swarms 0-19: THRESHOLD_NOTE
    task = medea_task()
    params = task.default_params()
    keys = jax.vmap(jax.random.key)(np.arange(4))
    run = jax.vmap(lambda k: online_evolution(k, task, params, MEDEA_LIFETIMES))
    spread = np.asarray(jax.jit(run)(keys)["spread"])
    gain = spread[:, -5:].mean(axis=1) - spread[:, :5].mean(axis=1)
    assert np.all(gain > 0.0), gain


def test_predator_prey_arms_race():
    # bench/coevo_thresholds.py, seeds 0-19: THRESHOLD_NOTE
    task = get("predator-prey")
    result = evolve(task, **PREDATOR)
    plan = resolve(make_config(task, **PREDATOR))
    data = run_tournament(
        plan.task, plan.task_params, result.generation_best, n_trials=TRIALS
    )
    score, _ = master_tournament(data["fitness_predator"], data["fitness_prey"])
    gain = score[0, :, -3:].mean(axis=1) - score[0, :, 0]
    assert np.all(gain > 0.0), gain


def test_collective_foraging_learns():
    # bench/coevo_thresholds.py, seeds 0-19: THRESHOLD_NOTE
    result = evolve("collective-foraging", **FORAGING)
    team = result.metrics["team_mean"][:, 0]
    gain = team[-3:].mean(axis=0) - team[0]
    assert np.all(gain > 0.0), gain
