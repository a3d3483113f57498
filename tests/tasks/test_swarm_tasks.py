"""Multi-robot tasks on the swarm world: predator-prey (co-evolved), collective
foraging (teams, shared food) and mEDEA (online embodied evolution).

Each task's bookkeeping is checked against its definition (zero-sum match fitness, the
shared food never eaten twice, mEDEA's silence without neighbours), same key -> same
result; predator-prey and collective foraging learn (thresholds from
bench/coevo_thresholds.py over 20 seeds). mEDEA's spread gain over time is too weak
and noisy at this swarm size for a threshold that holds, but against its control
condition (genomes copied from any active robot) it is clear: over 64 swarms the
late spread of mEDEA minus the control's, same keys, had the group means 0.35..0.79
for the 8 groups of 8 swarms (40 of 64 swarms > 0); the test asserts > 0.1 for one
group.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.analysis.coevolution import master_tournament, run_tournament
from jaxevo.runner import evolve, make_config, resolve
from jaxevo.tasks import get
from jaxevo_tasks.medea import late_spread, online_evolution, run_online
from tests.run.test_coevolution import TRIALS

PREDATOR = dict(generations=15, pop_size=16, seeds=4, chunk=15, quick=True)
FORAGING = dict(generations=8, pop_size=24, seeds=4, chunk=8, quick=True)


def test_predator_prey_is_zero_sum_and_catches_are_timed():
    task = get("predator-prey").quick_task()
    params = task.default_params()
    rng = np.random.default_rng(0)
    keys = jax.random.split(jax.random.key(1), 16)
    ga = jnp.asarray(rng.uniform(-1, 1, task.genome_sizes[0]), jnp.float32)
    gb = jnp.zeros(task.genome_sizes[1], jnp.float32)  # a prey that stands still

    @jax.jit
    def play(ga):
        a, b = jax.vmap(task.evaluate_match, (0, None, None, None))(
            keys, ga, gb, params
        )
        return a, b, task.rollout_match(keys[0], ga, gb, params)

    a, b, rollout = play(ga)
    np.testing.assert_allclose(a.fitness + b.fitness, 1.0, atol=1e-6)
    caught = np.asarray(a.terms["caught"]) > 0
    assert caught.any() and not caught.all()
    assert np.all((np.asarray(a.fitness) > 1e-6) == caught)
    again = play(ga)[0]
    np.testing.assert_array_equal(again.fitness, a.fitness)
    # Neither robot moves: no catch (random starts are clear of each other).
    np.testing.assert_allclose(play(jnp.zeros_like(ga))[0].fitness, 0.0, atol=1e-6)
    # The rollout is the first match: caught at step t <=> fitness 1 - t / T.
    steps = np.asarray(rollout["caught"])
    t = int(np.argmax(steps)) if steps.any() else task.n_steps
    assert float(a.fitness[0]) == pytest.approx(1.0 - t / task.n_steps, abs=1e-6)
    if steps.any():  # at the catch the bodies touch (or nearly)
        gap = float(np.asarray(rollout["gap"])[t])
        assert gap < float(params.catch_distance) + 0.002


def test_collective_foraging_shares_food():
    task = dataclasses.replace(get("collective-foraging").quick_task(), n_steps=120)
    params = task.default_params()
    none = params.replace(food_units=jnp.float32(0.0))
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), params, none)
    rng = np.random.default_rng(3)
    genomes = jnp.asarray(rng.uniform(-1, 1, (3, task.genome_size)), jnp.float32)
    key = jax.random.key(2)

    @jax.vmap
    def run(p):
        return task.rollout_team(key, genomes, p), task.evaluate_team(key, genomes, p)

    rollouts, results = jax.jit(run)(both)
    left = np.asarray(rollouts["food_left"][0])
    ate = np.asarray(rollouts["ate"][0])
    n_zones = int(np.asarray(params.env.world.arena.circle_mask).sum())
    # Every unit eaten left a zone: food eaten == food gone, never below zero.
    assert ate.sum() > 0
    assert ate.sum() == pytest.approx(
        n_zones * float(params.food_units) - left[-1].sum()
    )
    assert np.all(left >= 0) and np.all(np.diff(left, axis=0) <= 0)
    np.testing.assert_array_equal(results.terms["ate"][0], ate.sum(axis=0))
    np.testing.assert_allclose(results.terms["food"][0], 0.25 * ate.sum(axis=0))
    np.testing.assert_array_equal(results.terms["food"][1], 0.0)  # no food, no food
    np.testing.assert_allclose(
        results.fitness[0],
        sum(np.asarray(results.terms[k][0]) for k in ("motion", "light", "food")),
        rtol=1e-5,
    )


def test_medea_without_neighbours_falls_silent():
    task = dataclasses.replace(get("medea"), lifetime=20)
    params = task.default_params()
    ranges = jnp.array([0.0, 10.0], jnp.float32)

    @jax.jit
    @jax.vmap
    def run(comm_range):
        env = params.env.replace(comm_range=comm_range)
        return online_evolution(jax.random.key(0), task, params.replace(env=env), 3)

    records = run(ranges)
    # Nobody in range: silence, and everyone is inactive after the first lifetime.
    np.testing.assert_array_equal(records["spread"][0], 0.0)
    np.testing.assert_array_equal(records["n_active"][0], [10, 0, 0])
    # Everyone in range (10 m): all stay active, each reaches the 9 others.
    np.testing.assert_array_equal(records["spread"][1], 9.0)
    np.testing.assert_array_equal(records["n_active"][1], [10, 10, 10])
    with pytest.raises(ValueError, match="lifetimes must be an int >= 1, got 0"):
        run_online(jax.random.key(0), task, 0)


def test_medea_takes_a_heard_genome_and_the_control_any_active_one():
    base = dataclasses.replace(get("medea"), lifetime=30)
    params = base.default_params().replace(sigma=jnp.float32(0.0))
    for transfer in ("heard", "random"):
        task = dataclasses.replace(base, transfer=transfer)
        rec = jax.device_get(online_evolution(jax.random.key(3), task, params, 6))
        heard, donor, active = rec["heard"], rec["donor"], rec["active"]
        took = donor >= 0
        # silent next lifetime exactly when nobody was heard (both conditions)
        np.testing.assert_array_equal(took, heard.any(-1))
        np.testing.assert_array_equal(rec["active"][1:], took[:-1])
        lt, i = np.nonzero(took)
        j = donor[lt, i]
        assert np.all(j != i) and np.all(active[lt, j])  # another active robot
        # sigma 0: the next genome is the donor's, unchanged
        np.testing.assert_array_equal(
            rec["genomes"][lt[lt < 5] + 1, i[lt < 5]], rec["genomes"][lt, j][lt < 5]
        )
        from_heard = heard[lt, i, j]
        if transfer == "heard":
            assert from_heard.all()
        else:  # the control also copies robots that were never met
            assert not from_heard.all()


@pytest.mark.learning
def test_medea_spreads_more_than_its_control():
    lifetimes, swarms = 40, 8  # bench/coevo_thresholds.py's MEDEA_LIFETIMES, group
    late = {
        transfer: late_spread(
            np.arange(swarms),
            dataclasses.replace(get("medea"), transfer=transfer),
            lifetimes,
        )
        for transfer in ("heard", "random")
    }
    assert float(np.mean(late["heard"] - late["random"])) > 0.1


@pytest.mark.learning
@pytest.mark.slow
def test_predator_prey_arms_race():
    # bench/coevo_thresholds.py, these settings, seeds 0-19: the predators'
    # master-score gain (mean of the last 3 generations minus generation 0) was
    # min -0.134, median 0.120 (15/20 > 0); its mean over seeds 4i..4i+3 was 0.090 to
    # 0.240 over the 5 groups. Asserted: the mean over seeds 0-3 > 0.03.
    task = get("predator-prey")
    result = evolve(task, **PREDATOR)
    plan = resolve(make_config(task, **PREDATOR))
    data = run_tournament(
        plan.task, plan.task_params, result.generation_best, n_trials=TRIALS
    )
    score, _ = master_tournament(data["fitness_predator"], data["fitness_prey"])
    gain = score[0, :, -3:].mean(axis=1) - score[0, :, 0]
    assert gain.mean() > 0.03, gain


@pytest.mark.learning
@pytest.mark.slow
def test_collective_foraging_learns():
    # bench/coevo_thresholds.py, these settings, seeds 0-19: the gain of the
    # generation-mean team fitness, mean(team_mean[-3:]) - team_mean[0], was min 13.8,
    # median 44.8, max 69.1 (20/20 > 0). Asserted: > 5 for each of seeds 0-3.
    result = evolve("collective-foraging", **FORAGING)
    team = result.metrics["team_mean"][:, 0]
    gain = team[-3:].mean(axis=0) - team[0]
    assert np.all(gain > 5.0), gain
