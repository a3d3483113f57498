"""obstacle-avoidance (ENS3, paper 000): registration, exact fitness of hand-written
controllers, float64 parity of the genome -> network -> motor path, a tiny run through
the runner (run directory, replay drawing) and a learning check."""

from __future__ import annotations

import dataclasses
import functools
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo_tasks.obstacle as ob
from jaxevo import tasks as registry
from jaxevo.genome import Policy, additive_weight_mask
from jaxevo.runner import evolve, resume
from jaxevo.runner.inspect import replay

TASK = ob.OBSTACLE_AVOIDANCE
# Hand-written controllers: 60 steps, one trial, noise-free sensors.
SHORT = dataclasses.replace(TASK, n_steps=60, n_trials=1, noise="none")
# CI-sized evolution: 200-step trials, population 24.
TINY = dataclasses.replace(TASK, n_steps=200, n_trials=1)
TINY_SEEDS = (0, 1, 2)
STEP = 0.08 * 0.1  # Khepera: 0.08 m/s for 0.1 s
RADIUS = 0.0275


def _constant_policy(command):
    return Policy(
        init=lambda key: jnp.zeros(()),
        step=lambda state, inputs: (state, command, jnp.zeros((1,))),
    )


@jax.jit
def _constant_episode(key, command, params):
    return SHORT.episode(key, _constant_policy(command), params)


def _placed(x, y, heading, alpha=1.0, beta=1.0):
    params = SHORT.default_params()
    arena = params.env.arena.replace(
        start_region=jnp.array([x, y, x, y], jnp.float32),
        start_heading=jnp.array([heading, heading], jnp.float32),
    )
    return params.replace(
        env=params.env.replace(arena=arena),
        alpha=jnp.float32(alpha),
        beta=jnp.float32(beta),
    )


def test_registered_with_paper_settings():
    task = registry.get("obstacle-avoidance")
    assert task is TASK
    assert (task.pop_size, task.generations, task.n_steps) == (60, 100, 1000)
    assert task.quick["generations"] * task.quick["pop_size"] <= 48 * 30
    # 8 inputs -> 2 hidden -> 2 outputs, inputs also to outputs, biases on 4 units.
    assert task.genome_size == 8 * 2 + (8 + 2) * 2 + 4
    full = dataclasses.replace(TASK, recurrence="full")
    assert full.genome_size == task.genome_size + 4 * 4 - 2 * 2  # h->o existed
    ctrnn = dataclasses.replace(TASK, network="ctrnn")
    assert ctrnn.genome_size == 4 * (2 + 4 + 8)  # tau, theta, w row, w_in row


@pytest.mark.parametrize(
    "field, value",
    [("network", "lstm"), ("recurrence", "some"), ("n_steps", 0), ("arena_level", 7)],
)
def test_bad_static_config_is_one_line_value_error(field, value):
    with pytest.raises(ValueError, match=field) as err:
        dataclasses.replace(TASK, **{field: value})
    assert "\n" not in str(err.value)


def test_straight_at_full_speed_scores_two_alpha_per_step_until_the_collision():
    # Facing the bottom wall (y = 0) from y = 0.2: the body touches it during step k,
    # the first with 0.2 - k * STEP < RADIUS.
    alpha = 0.7
    params = _placed(0.3, 0.2, -np.pi / 2, alpha=alpha, beta=0.3)
    rec = _constant_episode(jax.random.key(0), jnp.ones(2), params)
    first_contact = int(np.floor((0.2 - RADIUS) / STEP)) + 1
    free_steps = first_contact - 1
    collided = np.asarray(rec["collided"])
    assert not collided[:free_steps].any() and collided[free_steps]
    assert int(np.sum(rec["alive"])) == free_steps
    np.testing.assert_allclose(
        float(np.sum(rec["reward"])), 2 * alpha * free_steps, rtol=1e-6
    )
    assert np.all(np.asarray(rec["reward"])[free_steps:] == 0.0)


def test_turning_in_free_space_scores_the_formula_every_step():
    # Left wheel 1, right 0.4: a circle of radius 0.053/2 * 1.4/0.6 = 6.2 cm, clear of
    # every wall of ens3_arena(1) from (0.25, 0.5).
    alpha, beta = 1.0, 0.5
    params = _placed(0.25, 0.5, 0.0, alpha=alpha, beta=beta)
    rec = _constant_episode(jax.random.key(1), jnp.array([1.0, 0.4]), params)
    assert bool(np.all(rec["alive"]))
    expected = SHORT.n_steps * (alpha * 1.4 - beta * 0.6)
    np.testing.assert_allclose(float(np.sum(rec["reward"])), expected, rtol=1e-5)
    # Backward wheels are rectified to 0: driving backward scores nothing.
    back = _constant_episode(jax.random.key(1), -jnp.ones(2), params)
    assert float(np.sum(back["reward"])) == 0.0


def test_nan_commands_count_as_standing_still():
    params = _placed(0.25, 0.5, 0.0)
    rec = _constant_episode(jax.random.key(2), jnp.full((2,), jnp.nan), params)
    assert float(np.sum(rec["reward"])) == 0.0
    assert np.all(np.isfinite(np.asarray(rec["pose"])))


def _reference_commands(genome, inputs, n_hidden):
    """float64 ENS3 additive net from the genome layout: w genes row-major over the
    evolvable mask (gene g -> 5 * g), then hidden / output biases (g -> 2 * g)."""
    n_in, n = 8, 8 + n_hidden + 2
    mask = np.zeros((n, n), bool)
    mask[n_in : n_in + n_hidden, :n_in] = True
    mask[n_in + n_hidden :, : n_in + n_hidden] = True
    genome = np.asarray(genome, np.float64)
    n_w = int(mask.sum())
    w = np.zeros((n, n))
    w[mask] = 5.0 * genome[:n_w]
    b = np.zeros(n)
    b[n_in:] = 2.0 * genome[n_w:]
    o = np.zeros(n)
    out = []
    for x in np.asarray(inputs, np.float64):
        o = np.concatenate(
            [x, np.tanh(w[n_in:] @ np.concatenate([x, o[n_in:]]) + b[n_in:])]
        )
        out.append(o[-2:])
    return np.array(out)


def test_genome_to_motor_commands_matches_float64_reference():
    key_g, key_x = jax.random.split(jax.random.key(3))
    genome = jax.random.uniform(key_g, (TASK.genome_size,), minval=-1.0, maxval=1.0)
    inputs = jax.random.uniform(key_x, (12, 8))

    @jax.jit
    def commands(genome, inputs):
        policy = TASK.policy(genome)

        def body(state, x):
            state, command, _ = policy.step(state, x)
            return state, command

        return jax.lax.scan(body, policy.init(jax.random.key(0)), inputs)[1]

    got = np.asarray(commands(genome, inputs))
    np.testing.assert_allclose(got, _reference_commands(genome, inputs, 2), atol=2e-6)


def test_genome_map_round_trip_and_bounds():
    gmap = TASK.genome_map
    lowest = gmap.decode(-jnp.ones(gmap.size))
    highest = gmap.decode(jnp.ones(gmap.size))
    mask = additive_weight_mask(8, 2, 2, "none")
    np.testing.assert_array_equal(np.asarray(lowest.w)[mask], -5.0)
    np.testing.assert_array_equal(np.asarray(highest.w)[mask], 5.0)
    assert np.all(np.asarray(highest.w)[~mask] == 0.0)  # never a gene
    genome = jnp.linspace(-1.0, 1.0, gmap.size)
    np.testing.assert_allclose(gmap.encode(gmap.decode(genome)), genome, atol=1e-6)


LEARN_GENERATIONS = 10
_RUN_DIRS: list[tempfile.TemporaryDirectory] = []


@functools.lru_cache(maxsize=1)
def learning_run(seeds: tuple[int, ...]):
    """2 generations of TINY (pop 24, one replication per seed, one ``evolve`` call)
    into a temporary run directory, then resumed to LEARN_GENERATIONS (same compiled
    chunk): (2-generation result, resumed result, run directory)."""
    folder = tempfile.TemporaryDirectory(prefix="jaxevo-obstacle-")
    _RUN_DIRS.append(folder)  # removed at exit
    run_dir = Path(folder.name) / "run"
    two = evolve(
        TINY, out=run_dir, generations=2, pop_size=24, seeds=list(seeds), chunk=1
    )
    return two, resume(run_dir, generations=LEARN_GENERATIONS, task=TINY), run_dir


def population_mean(seeds):
    """Per seed: the population's mean fitness in the last learning generation."""
    return learning_run(tuple(seeds))[1].metrics["mean"][-1, 0]


def best_fitness(seeds):
    """Per seed: the best fitness found in the learning run."""
    return learning_run(tuple(seeds))[1].best_fitness[0]


@pytest.mark.learning
def test_runner_run_directory_replay_and_learning(tmp_path):
    """2 generations into a run directory (files, metrics, determinism), the replay
    drawing, then resumed to 10 generations (same compiled chunk): it learns."""
    two, ten, run_dir = learning_run(TINY_SEEDS)
    assert two.metrics["best"].shape == (2, 1, len(TINY_SEEDS))
    assert np.all(np.isfinite(two.metrics["best"]))
    for name in ("config.json", "metrics.csv", "best_genomes.npz", "summary.json"):
        assert (run_dir / name).is_file()
    assert (run_dir / "plots" / "fitness.png").read_bytes()[:4] == b"\x89PNG"
    header = (run_dir / "metrics.csv").read_text().splitlines()[0]
    for column in ("term_forward", "term_turning", "term_alive_steps", "network_size"):
        assert column in header
    # fitness = forward + turning for the logged best individual.
    m = two.metrics
    np.testing.assert_allclose(
        m["best"], m["term_forward"] + m["term_turning"], rtol=1e-5, atol=1e-3
    )
    assert np.all(m["term_alive_steps"] <= TINY.n_steps)
    # Same seeds, same results (bit-identical), also in memory.
    again = evolve(TINY, generations=2, pop_size=24, seeds=TINY_SEEDS, chunk=1)
    np.testing.assert_array_equal(again.metrics["best"], m["best"])
    np.testing.assert_array_equal(again.best_genomes, two.best_genomes)

    # `jaxevo replay`: arena + trajectory as PNG; the GIF through the same hook.
    png, gif = tmp_path / "replay.png", tmp_path / "replay.gif"
    rollout = replay(run_dir, png, task=TINY)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert rollout["pose"].shape == (TINY.n_steps, 3)
    assert rollout["ir"].shape == (TINY.n_steps, 8)
    TINY.render_replay(rollout, gif, TINY.default_params())
    assert gif.read_bytes()[:4] == b"GIF8"

    # Learning. Random genomes (4096, 200 steps): fitness mean 26, std 62; the mean
    # of a population of 24 random genomes stays below 26 + 6 * 62 / sqrt(24) = 102
    # (the largest of 170 such populations: 76). Thresholds from
    # `bench/learning_margins.py --only obstacle-mean obstacle-best`, 20 seeds
    # (1000-1019), after 10 generations: population mean AVX2 min 86, median 206, max
    # 315, 17/20 above 110; SSE4_2 min 86, median 212, max 315, 18/20; best AVX2 and
    # SSE4_2 min 329, median 370, max 381, 40/40 above 240. Asserted: every seed's best
    # above 240 (60 % of the maximum) and at least 1 of 3 population means above 110,
    # which all 3 miss with (5/40)^3 = 0.2 %.
    assert ten.metrics["mean"].shape == (10, 1, len(TINY_SEEDS))
    np.testing.assert_array_equal(ten.metrics["best"][:2], m["best"])
    assert np.all(ten.metrics["mean"][0] < 102.0)
    mean = population_mean(TINY_SEEDS)
    assert np.sum(mean > 110.0) >= 1, mean
    best = best_fitness(TINY_SEEDS)
    assert np.all(best > 2 * 200 * 0.6), best  # 60 % of the maximum
