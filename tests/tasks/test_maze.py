"""Maze tasks: Kheperax's fitness / descriptor against NumPy on the rollout, the MLP and
goal radar against float64 references, every controller under jit / vmap, bad input,
and novelty search solving the small deceptive maze that objective fitness does not."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.tasks import get
from jaxevo_tasks.maze import (
    CONTROLLERS,
    Controller,
    KheperaxMaze,
    goal_radar,
)


def test_mlp_controller_is_qdax_mlp_and_matches_a_float64_reference():
    controller = Controller("mlp", n_inputs=5, n_hidden=8)
    assert controller.genome_size == 66  # QDax MLP 5-8-2 (Kheperax's policy)
    rng = np.random.default_rng(0)
    genome, x = rng.normal(size=66), rng.normal(size=5)
    w0, b0 = genome[:40].reshape(5, 8), genome[40:48]
    w1, b1 = genome[48:64].reshape(8, 2), genome[64:]
    want = np.tanh(np.maximum(x @ w0 + b0, 0.0) @ w1 + b1)
    policy = controller.policy(jnp.asarray(genome, jnp.float32))
    _, got, _ = policy.step(policy.init(None), jnp.asarray(x, jnp.float32))
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-6)


def test_goal_radar_is_one_hot_in_the_right_quadrant():
    rng = np.random.default_rng(1)
    for _ in range(50):
        x, y, h = rng.uniform(-1, 1, 3) * (1, 1, np.pi)
        goal = rng.uniform(-1, 1, 2)
        a = np.mod(np.arctan2(goal[1] - y, goal[0] - x) - h + np.pi / 4, 2 * np.pi)
        want = np.eye(4)[int(a // (np.pi / 2))]  # front, left, back, right
        got = goal_radar(
            jnp.float32(x), jnp.float32(y), jnp.float32(h), jnp.asarray(goal)
        )
        np.testing.assert_array_equal(np.asarray(got), want)


def test_kheperax_fitness_and_descriptor_from_the_rollout():
    task = dataclasses.replace(get("kheperax-maze"), n_steps=40)
    params = task.default_params()
    genomes = jnp.concatenate(
        [
            jnp.zeros((1, task.genome_size)),
            jax.random.normal(jax.random.key(0), (3, task.genome_size)),
        ]
    )
    keys = jax.random.split(jax.random.key(1), 4)
    both = jax.jit(
        jax.vmap(lambda k, g: (task.evaluate(k, g, params), task.rollout(k, g, params)))
    )
    result, rec = both(keys, genomes)
    command = np.asarray(rec["command"], np.float64)
    want = -np.sum((0.025 * command) ** 2, axis=(1, 2))
    np.testing.assert_allclose(np.asarray(result.fitness), want, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(
        np.asarray(result.descriptor), np.asarray(rec["pose"])[:, -1, :2], atol=1e-6
    )
    # The zero genome outputs tanh(0) = 0: no motion, no cost, the start as descriptor.
    assert float(result.fitness[0]) == 0.0
    np.testing.assert_allclose(
        np.asarray(result.descriptor[0]), [0.15, 0.15], atol=1e-6
    )
    # Kheperax's observation: lasers in [0, 0.2] or -1, bumpers +-1.
    obs = np.asarray(rec["inputs"])
    lasers, bumpers = obs[..., :3], obs[..., 3:]
    assert np.all((lasers == -1) | ((lasers >= 0) & (lasers <= 0.2)))
    assert set(np.unique(bumpers)) <= {-1.0, 1.0}
    assert np.all(
        np.abs(np.diff(np.asarray(rec["pose"])[1:, :, :2], axis=1)) <= 0.025 + 1e-6
    )


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_controller_runs_under_jit_and_vmap_same_key_same_result(controller):
    task = KheperaxMaze(controller=controller, n_hidden=3, n_steps=8, spike_window=3)
    params = task.default_params()
    ev = jax.jit(jax.vmap(task.evaluate, (0, 0, None)))
    genomes = jax.random.uniform(
        jax.random.key(2), (3, task.genome_size), minval=-1, maxval=1
    )
    keys = jax.random.split(jax.random.key(3), 3)
    a, b = ev(keys, genomes, params), ev(keys, genomes, params)
    np.testing.assert_array_equal(np.asarray(a.fitness), np.asarray(b.fitness))
    d = np.asarray(a.descriptor)
    assert d.shape == (3, 2) and np.all((d >= 0) & (d <= 1))
    assert np.all(np.isfinite(np.asarray(a.fitness)))


def test_bad_options_give_one_line_errors():
    with pytest.raises(ValueError, match=r"controller='nope'; choose one of") as err:
        KheperaxMaze(controller="nope")
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="n_steps must be an int >= 1"):
        KheperaxMaze(n_steps=0)


def test_maze_tasks_run_map_elites_from_their_defaults():
    from jaxevo.runner.config import make_config, make_strategy

    for name in ("hard-maze", "kheperax-maze", "kheperax-maze-graph"):
        task = get(name)
        strategy = make_strategy(make_config(task, pop_size=8), task)
        assert strategy.accepts_descriptors and strategy.n_descriptors == 2


@pytest.mark.learning
def test_novelty_search_solves_the_trap_maze_more_often_than_fitness():
    """Learning test: Lehman & Stanley's result on the small trap maze.

    Threshold from ``python -m jaxevo_tasks.maze --task trap-maze --seeds 20
    --generations 30 --pop 32`` (seeds 0-19, 2-core x86-64 CPU): novelty search
    solved 18 of 20 replications (first solved at generation 0-24), the GA on the
    objective fitness 11 of 20. This test runs seeds 0-7 (novelty 7 of 8, GA 3 of 8
    there); it asserts novelty >= 5 of 8 (at 0.9 per seed, 4 or fewer has
    probability 0.5 %) and at least as many as the GA.
    """
    from jaxevo_tasks.maze import experiment

    summary = experiment("trap-maze", seeds=8, generations=30, pop_size=32)
    novelty = round(8 * summary["novelty"]["success_rate"])
    ga = round(8 * summary["ga"]["success_rate"])
    assert novelty >= 5, summary
    assert novelty >= ga, summary
