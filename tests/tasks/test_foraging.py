"""foraging-feedforward / foraging-recurrent (paper 001): registration, eq. 1 against a
float64 reference (both sqrt terms), exact fitness of hand-written controllers, the
per-generation test as a runner callback, and a learning check."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo_tasks.foraging as fo
from jaxevo import tasks as registry
from jaxevo.analysis import MOVEMENTS
from jaxevo.envs.world2d import Obs
from jaxevo.genome import Policy
from jaxevo.runner import evolve

FF, REC = fo.FORAGING_FEEDFORWARD, fo.FORAGING_RECURRENT
SHORT = dataclasses.replace(FF, n_steps=20, n_trials=1)
TINY_FF = dataclasses.replace(FF, n_steps=200, n_trials=1)
TINY_REC = dataclasses.replace(REC, n_steps=50, n_trials=1)
SEEDS = (0, 1)
LEARN_SEEDS = (0, 1, 2)
# e-puck ps0, ps2, ps5, ps7 (position, direction) in degrees; radius 35 mm.
LIGHT_SENSORS_DEG = ((-17.4, -18.0), (-90.0, -90.0), (90.0, 90.0), (17.4, 18.0))
EPUCK_RADIUS = 0.035


def _constant_policy(command):
    return Policy(
        init=lambda key: jnp.zeros(()),
        step=lambda state, inputs: (state, command, jnp.zeros((1,))),
    )


@jax.jit
def _constant_episode(key, command, params):
    return SHORT.episode(key, _constant_policy(command), params)


def _placed(x, y, heading, *, lights_on=True):
    params = SHORT.default_params()
    arena = params.env.arena
    arena = arena.replace(
        start_region=jnp.array([x, y, x, y], jnp.float32),
        start_heading=jnp.array([heading, heading], jnp.float32),
        light_on=arena.light_on & lights_on,
    )
    return params.replace(env=params.env.replace(arena=arena))


def _reference_max_light(x, y, heading, params):
    """float64 ambient light model (world2d.sensors docstring) for the 4 sensors."""
    lights = np.asarray(params.env.arena.lights, np.float64)[
        np.asarray(params.env.arena.light_mask)
    ]
    d0 = float(params.env.sensors.light_d0)
    d_max = float(params.env.sensors.light_range)
    g_max = (d0 / (d_max + d0)) ** 2
    readings = []
    for pos_deg, dir_deg in LIGHT_SENSORS_DEG:
        a_pos, a_dir = heading + np.deg2rad(pos_deg), heading + np.deg2rad(dir_deg)
        p = np.array([x, y]) + EPUCK_RADIUS * np.array([np.cos(a_pos), np.sin(a_pos)])
        u = np.array([np.cos(a_dir), np.sin(a_dir)])
        total = 0.0
        for light in lights:
            v = light - p
            d = np.linalg.norm(v)
            g = (d0 / (d + d0)) ** 2
            f = np.clip((g - g_max) / (1.0 - g_max), 0.0, 1.0)
            total += max(v @ u / d, 0.0) * f
        readings.append(min(total, 1.0))
    return max(readings)


def test_registered_with_the_paper_networks():
    assert registry.get("foraging-feedforward") is FF
    assert registry.get("foraging-recurrent") is REC
    assert (FF.pop_size, FF.generations, FF.n_steps) == (100, 30, 1000)
    assert FF.genome_size == 14 * 4 + 4 + 4 * 2 + 2
    assert REC.genome_size == FF.genome_size + 4 * 4 + 2 * 14
    params = FF.genome_map.decode(jnp.ones(FF.genome_size))
    assert np.all(np.asarray(params.w_hh) == 0) and np.all(np.asarray(params.w_io) == 0)
    assert np.all(np.asarray(params.w_ih) == 5.0)
    with pytest.raises(ValueError, match="sqrt_term"):
        dataclasses.replace(FF, sqrt_term="sum")


def _reference_commands(genome, inputs, recurrent):
    """float64 layered net from the genome layout (fields in order w_ih, w_hh, b_h,
    w_ho, w_io, b_o; feed-forward without w_hh and w_io), gene g -> weight 5 g."""
    shapes = [("w_ih", (4, 14)), ("w_hh", (4, 4)), ("b_h", (4,))]
    shapes += [("w_ho", (2, 4)), ("w_io", (2, 14)), ("b_o", (2,))]
    genes, p, offset = 5.0 * np.asarray(genome, np.float64), {}, 0
    for name, shape in shapes:
        if name in ("w_hh", "w_io") and not recurrent:
            p[name] = np.zeros(shape)
            continue
        size = int(np.prod(shape))
        p[name] = genes[offset : offset + size].reshape(shape)
        offset += size
    assert offset == genes.size
    sigmoid = lambda z: 1.0 / (1.0 + np.exp(-z))  # noqa: E731
    h, out = np.zeros(4), []
    for x in np.asarray(inputs, np.float64):
        h = sigmoid(p["w_ih"] @ x + p["w_hh"] @ h + p["b_h"])
        out.append(2.0 * sigmoid(p["w_ho"] @ h + p["w_io"] @ x + p["b_o"]) - 1.0)
    return np.array(out)


@pytest.mark.parametrize("task", [FF, REC], ids=["feedforward", "recurrent"])
def test_genome_to_motor_commands_matches_float64_reference(task):
    key_g, key_x = jax.random.split(jax.random.key(4))
    genome = jax.random.uniform(key_g, (task.genome_size,), minval=-1.0, maxval=1.0)
    inputs = jax.random.uniform(key_x, (10, 14))

    @jax.jit
    def commands(genome, inputs):
        policy = task.policy(genome)

        def body(state, x):
            state, command, _ = policy.step(state, x)
            return state, command

        return jax.lax.scan(body, policy.init(jax.random.key(0)), inputs)[1]

    got = commands(genome, inputs)
    expected = _reference_commands(genome, inputs, task.recurrent)
    np.testing.assert_allclose(np.asarray(got), expected, atol=2e-6)


@pytest.mark.parametrize("speed_term", fo.SPEED_TERMS)
@pytest.mark.parametrize("sqrt_term", fo.SQRT_TERMS)
def test_step_reward_matches_equation_1(sqrt_term, speed_term):
    task = dataclasses.replace(SHORT, sqrt_term=sqrt_term, speed_term=speed_term)
    params = task.default_params()
    rng = np.random.default_rng(7)
    for _ in range(20):
        command = rng.uniform(-1, 1, 2)
        ir, light = rng.uniform(0, 1, 8), rng.uniform(0, 1, 4)
        ground = rng.choice([0.0, 1.0], 2)
        empty = jnp.zeros((0,))
        obs = Obs(
            jnp.asarray(ir), jnp.asarray(light), jnp.asarray(ground), empty, empty
        )
        got = task.step_reward(jnp.asarray(command, jnp.float32), obs, params)
        ml, mr = 0.5 * command
        inner = abs(ml - mr) if sqrt_term == "abs_diff" else abs(ml + mr)
        speed = abs(ml + mr) if speed_term == "abs" else max(ml + mr, 0.0)
        motion = speed * (1 - np.sqrt(inner)) * (1 - ir.max())
        on_food = float(ground.min() < 0.5)
        np.testing.assert_allclose(float(got["motion"]), motion, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(float(got["light"]), -0.5 * light.max(), rtol=1e-6)
        assert float(got["food"]) == 0.25 * on_food


@pytest.mark.parametrize(
    "x, y, heading, on_food", [(0.5, 0.8, 1.0, 1.0), (0.65, 0.6, 0.0, 0.0)]
)
def test_a_still_robot_scores_light_penalty_plus_food(x, y, heading, on_food):
    params = _placed(x, y, heading)
    rec = _constant_episode(jax.random.key(0), jnp.zeros(2), params)
    max_light = _reference_max_light(x, y, heading, params)
    expected = SHORT.n_steps * (-0.5 * max_light + 0.25 * on_food)
    np.testing.assert_allclose(float(np.sum(rec["reward"])), expected, rtol=1e-5)
    assert np.all(np.asarray(rec["on_food"]) == on_food)
    assert max_light > 0.0  # the reference is not trivially zero here


def test_straight_in_the_dark_scores_speed_per_step():
    # From (0.35, 0.55) towards +x: 20 steps of 12.9 mm stay far from walls and food.
    params = _placed(0.35, 0.55, 0.0, lights_on=False)
    full = _constant_episode(jax.random.key(1), jnp.ones(2), params)
    assert np.all(np.asarray(full["max_ir"]) == 0) and not np.any(full["on_food"])
    np.testing.assert_allclose(float(np.sum(full["reward"])), 20.0, rtol=1e-6)
    half = _constant_episode(jax.random.key(1), jnp.full((2,), 0.5), params)
    np.testing.assert_allclose(float(np.sum(half["reward"])), 10.0, rtol=1e-6)
    np.testing.assert_allclose(
        np.asarray(full["pose"])[-1, 0], 0.35 + 20 * 0.129 * 0.1, rtol=1e-5
    )


def test_a_robot_blocked_by_a_wall_earns_no_motion():
    # Reversing into the left wall from 6 cm: e-puck's rear is blind to it.
    params = _placed(0.095, 0.55, 0.0, lights_on=False)
    rec = _constant_episode(jax.random.key(2), -jnp.ones(2), params)
    collided = np.asarray(rec["collided"])
    first = int(np.argmax(collided))
    assert 0 < first < SHORT.n_steps - 5 and collided[first:].all()
    motion = np.asarray(rec["motion"])
    assert np.all(motion[:first] > 0.5) and np.all(motion[first:] == 0.0)
    assert np.all(np.asarray(rec["max_ir"])[first:] < 0.9)  # the blind spot


def test_recurrent_two_generations_through_the_runner(tmp_path):
    result = evolve(
        TINY_REC, out=tmp_path / "run", generations=2, pop_size=12, seeds=SEEDS
    )
    assert result.metrics["best"].shape == (2, 1, 2)
    assert np.all(np.isfinite(result.metrics["mean"]))
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    for column in ("term_motion", "term_light", "term_food"):
        assert column in header


LEARN_GENERATIONS = 30


@functools.lru_cache(maxsize=1)
def feedforward_learning_run(seeds: tuple[int, ...]):
    """The feed-forward learning run: pop 24, 200-step trials, one replication per
    seed, batched in one ``evolve`` call."""
    return evolve(
        TINY_FF, generations=LEARN_GENERATIONS, pop_size=24, seeds=list(seeds), chunk=1
    )


def feedforward_population_mean(seeds):
    """Per seed: the feed-forward population's mean fitness in the last generation."""
    return feedforward_learning_run(tuple(seeds)).metrics["mean"][-1, 0]


@pytest.mark.learning
def test_feedforward_evolution_beats_what_random_controllers_reach(tmp_path):
    # Random genomes (4096, 200 steps): fitness mean 29, std 41; a population of 24
    # random genomes averages below 29 + 6 * 41 / sqrt(24) = 79 (largest of 170 such
    # populations: 55). Threshold from `bench/learning_margins.py --only
    # foraging-ff-mean`, 20 seeds (1000-1019), population mean after 30 generations:
    # AVX2 min 51, median 112, max 148, 17/20 above 85; SSE4_2 min 51, median 112, max
    # 148, 17/20. Asserted: at least 1 of 3 seeds above 85, which all 3 miss with
    # (6/40)^3 = 0.34 %.
    seeds = LEARN_SEEDS
    tester = fo.GenerationTest(TINY_FF, n_trials=2, n_random=3)
    two = evolve(
        TINY_FF,
        out=tmp_path / "run",
        generations=2,
        pop_size=24,
        seeds=seeds,
        chunk=1,
        callbacks=[tester],
    )
    result = feedforward_learning_run(seeds)
    np.testing.assert_array_equal(result.metrics["best"][:2], two.metrics["best"])
    assert np.all(result.metrics["mean"][0] < 79.0)
    population_mean = feedforward_population_mean(seeds)
    assert np.sum(population_mean > 85.0) >= 1, population_mean

    # The per-generation test ran after both generations, for every replication.
    assert len(tester.rows) == 2 * len(seeds)
    row = tester.rows[-1]
    assert row["movement"] in MOVEMENTS
    for key in ("avoiding_collisions", "finding_food", "avoiding_lights"):
        assert row[key] in ("Yes", "Sometimes", "No")
    assert np.isfinite(row["best_test_mean"]) and np.isfinite(row["random_test_mean"])
    table = tester.table(replication=1).splitlines()
    assert table[0].startswith("Generation") and len(table) == 3
    lines = (tmp_path / "run" / "generation_test.jsonl").read_text().splitlines()
    assert len(lines) == 2 * len(seeds)
    first, again = tester.test(5, result.states), tester.test(5, result.states)
    np.testing.assert_array_equal(first["best_fitness"], again["best_fitness"])
    # S, R, n_random, n_trials
    assert first["random_fitness"].shape == (1, len(seeds), 3, 2)
    with pytest.raises(ValueError, match="population"):
        tester.test(0, result.states.replace(population=None))


def test_generation_test_runs_each_sweep_point_with_its_own_params():
    # The elite and the random members are tested under the run's params: point 0
    # with the default 0.3 m light range equals the default test, point 1 (0.05 m, as
    # an evolution run with --set env.sensors.light_range=0.05) sees less light.
    task = dataclasses.replace(TINY_FF, n_steps=30)
    default = task.default_params()
    short = default.replace(
        env=default.env.replace(
            sensors=default.env.sensors.replace(light_range=jnp.float32(0.05))
        )
    )
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), default, short)
    genomes = jax.random.uniform(
        jax.random.key(3), (2, 1, 4, task.genome_size), minval=-1.0, maxval=1.0
    )
    population = jnp.concatenate([genomes, genomes], axis=0)[:2]
    states = type("States", (), {"population": population})()
    per_point = fo.GenerationTest(task, point_params=stacked, n_trials=2, n_random=2)
    plain = fo.GenerationTest(task, n_trials=2, n_random=2)
    got = per_point.test(0, states)
    want = plain.test(0, states)
    np.testing.assert_array_equal(got["best_fitness"][0], want["best_fitness"][0])
    light = got["best_stats"].light_mean
    assert np.all(np.asarray(light)[1] <= np.asarray(light)[0])
    assert not np.array_equal(np.asarray(light)[1], np.asarray(light)[0])
    with pytest.raises(ValueError, match="not both"):
        fo.GenerationTest(task, default, point_params=stacked)


def test_reproduce_tests_a_foraging_reading_under_its_own_set_values():
    from jaxevo.reproduce import experiments, runs
    from jaxevo.runner import make_config

    exp = next(
        e
        for e in experiments.experiments("quick", ("001",))
        if e.overrides.get("env.sensors.light_range") == 0.15
    )
    config = make_config(
        exp.task,
        seeds=exp.seeds,
        overrides=dict(exp.overrides),
        quick=exp.quick,
        generations=exp.generations,
    )
    tester = runs._callbacks(exp, config)[-1]
    light_range = np.asarray(tester.point_params.env.sensors.light_range)
    np.testing.assert_array_equal(light_range, np.float32([0.15]))
