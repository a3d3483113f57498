"""Paper-002 tasks (tasks/paper002.py): registry, runner, scripted controllers, learning,
rollouts, replay drawings and the C3 post-evolution tests.

Scripted controllers ignore their inputs, so their fitness is known exactly: the
references below recompute it in float64 from the paper's formula and straight-line
kinematics (the robot moves ``max_speed * dt`` per step at full command and stops at the
walls), giving integer step counts the task must reproduce exactly. Float32 positions
are compared with the reference at 1e-5 m.

Compile budget (the expensive part on 2 CPU cores): every jitted function is built once
at module level; the CTRNN runner tests use the same task, population, seeds and chunk as
the learning tests, so the runner's compiled generation chunk is reused.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from jaxevo import tasks as registry
from jaxevo.runner import evolve
from jaxevo.runner.params import apply
from jaxevo_tasks import paper002 as P
from jaxevo_tasks._paper002_c3 import CONDITIONS, c3_tests, table

STEP = 0.08 * 0.1  # Khepera: 8 cm/s for 100 ms at full command
RADIUS = 0.0275


@struct.dataclass
class ScriptParams:
    """Motor activations ``before`` until step ``switch`` (counted from init), then
    ``after``."""

    switch: jax.Array
    before: jax.Array
    after: jax.Array


@dataclasses.dataclass(frozen=True)
class Scripted:
    """A network-contract controller that ignores its inputs (state = step counter)."""

    n_neurons: int
    n_inputs: int

    def init(self, params, key):
        del params, key
        return jnp.zeros((), jnp.int32)

    def step(self, params, t, inputs):
        del inputs
        out = jnp.where(t < params.switch, params.before, params.after)
        return t + 1, out.astype(jnp.float32)


def script(switch, before, after) -> ScriptParams:
    return ScriptParams(
        switch=jnp.int32(switch),
        before=jnp.atleast_1d(jnp.float32(before)),
        after=jnp.atleast_1d(jnp.float32(after)),
    )


# ------------------------------------------------------------------ shared objects
RL = P.RLTask(network="ctrnn", n_epochs=2)
RL_NET = Scripted(1, RL.n_inputs)
LS = P.LightSwitchTask(network="ctrnn")
LS_NET = Scripted(2, LS.n_inputs)
# One compiled program per family serves the fitness checks and the rollouts: the
# recorded episodes, scored by the same ``score`` that ``evaluate`` uses.
RL_EPOCHS = jax.jit(functools.partial(RL.epochs, record=True), static_argnums=1)
LS_TRIALS = jax.jit(functools.partial(LS.trials, record=True), static_argnums=1)


def rl_run(key, sched, params):
    """(EvalResult, per-step rollout of epoch 1) of the scripted RL controller."""
    recs = RL_EPOCHS(key, RL_NET, sched, params)
    first = jax.tree.map(lambda x: x[0], recs)
    return RL.score(recs), {k: np.asarray(v) for k, v in RL.flatten(first).items()}


def ls_run(key, sched, params):
    """(EvalResult, per-step rollout) of the scripted light-switch controller."""
    recs = LS_TRIALS(key, LS_NET, sched, params)
    return LS.score(recs), {k: np.asarray(v) for k, v in LS.flatten(recs).items()}


# Learning-test sizes; the CTRNN runner tests reuse them.
RL_LEARN = dataclasses.replace(P.RL_CTRNN, n_epochs=1, n_steps=100)
LS_LEARN = dataclasses.replace(P.LIGHTSWITCH_CTRNN, n_steps=250)
# A run's compiled chunk depends on the number of seeds only, so the 2-generation runs
# and the learning runs of one family share it.
RUN = {"pop_size": 24, "chunk": 2}
SEEDS = {"rl": [0, 1], "lightswitch": [0, 1]}
LEARN_SEEDS = {"rl": [0, 1, 2, 3, 4], "lightswitch": [0, 1]}
LEARN_GENERATIONS = 16
TINY = {
    "rl-ctrnn": RL_LEARN,
    "rl-pnn": dataclasses.replace(
        P.RL_PNN, n_epochs=1, n_trials=2, switch_after=1, n_steps=20
    ),
    "lightswitch-ctrnn": LS_LEARN,
    "lightswitch-pnn": dataclasses.replace(P.LIGHTSWITCH_PNN, n_trials=2, n_steps=30),
}


def env_with(task, **changes):
    params = task.default_params()
    values = {k: np.asarray(v) for k, v in changes.items()}
    env = params.env.replace(**values)
    task.validate_params(params.replace(env=env))
    return params.replace(env=env)


def fixed_start(task, x, y=0.15, heading=0.0, **changes):
    return env_with(
        task,
        start_region=np.float32([x, y, x, y]),
        start_heading=np.float32([heading, heading]),
        noise_level=np.float32(0.0),
        **changes,
    )


# ------------------------------------------------------------------ references
def rl_reference(task, x0, first_side, sched):
    """(fitness, f1 term, f2 term, x trajectory of epoch 1) of a scripted controller."""
    length, depth = task.arena_length, task.area_depth
    f1s, f2s, xs = [], [], []
    for epoch in range(task.n_epochs):
        f1 = f2 = 0
        t = 0
        for trial in range(task.n_trials):
            side = first_side if trial < task.switch_after else 1 - first_side
            x = x0
            for _ in range(task.n_steps):
                motor = sched[1] if t < sched[0] else sched[2]
                t += 1
                x = min(max(x + (2.0 * motor - 1.0) * STEP, RADIUS), length - RADIUS)
                if epoch == 0:
                    xs.append(x)
                on = x <= depth if side == 0 else x >= length - depth
                if on and side == 0:
                    f1 += 1
                elif on:
                    f2 += 1
        f1s.append(f1)
        f2s.append(f2)
    f1s, f2s = np.array(f1s, np.float64), np.array(f2s, np.float64)
    norm = task.n_epochs * task.n_trials * task.n_steps
    fitness = np.sum(f1s + f2s - np.abs(f1s - f2s)) / norm
    return fitness, f1s.sum() / norm, f2s.sum() / norm, np.array(xs)


def ls_reference(task, x0, direction, speed=1.0):
    """(lit steps, switched) of one trial driving straight along x at ``speed``."""
    length, depth = task.arena_length, task.area_depth
    x, light, lit = x0, False, 0
    for _ in range(task.n_steps):
        x = min(max(x + direction * speed * STEP, RADIUS), length - RADIUS)
        light = light or x >= length - depth
        lit += int(light and x <= depth)
    return lit, light


# ------------------------------------------------------------------ registry / config
def test_registered_tasks_have_the_papers_sizes():
    sizes = {
        "rl-ctrnn": 325,
        "rl-pnn": 60,
        "lightswitch-ctrnn": 540,
        "lightswitch-pnn": 85,
    }
    for name, bits in sizes.items():
        task = registry.get(name)
        registry.check_task(task)
        assert task.genome_size == bits
        assert task.genome_kind == "bits" and task.strategy == "ga-paper002"
        assert (task.generations, task.pop_size, task.seeds) == (100, 100, 10)
        assert "\n" not in task.description
    assert registry.get("rl-ctrnn").net.n_neurons == 5
    assert registry.get("rl-pnn").net.n_neurons == 12  # 6 inputs + bias + 4 + 1
    assert registry.get("lightswitch-pnn").net.n_neurons == 17
    assert (P.RL_CTRNN.n_inputs, P.LIGHTSWITCH_CTRNN.n_inputs) == (6, 10)
    assert (P.RL_CTRNN.n_epochs, P.RL_CTRNN.n_trials, P.RL_CTRNN.n_steps) == (3, 6, 150)
    assert (P.LIGHTSWITCH_PNN.n_trials, P.LIGHTSWITCH_PNN.n_steps) == (3, 500)


@pytest.mark.parametrize(
    "build",
    [
        lambda: P.RLTask(network="lstm"),
        lambda: P.RLTask(motor="fast"),
        lambda: P.RLTask(noise_mode="gaussian"),
        lambda: P.RLTask(switch_after=6),
        lambda: P.RLTask(light_sensors=(8,)),
        lambda: P.LightSwitchTask(ir_groups=((0, 9),)),
        lambda: P.LightSwitchTask(ir_model="sonar"),
        lambda: P.LightSwitchTask(area_depth=0.4),
    ],
)
def test_bad_static_config_raises_one_line(build):
    with pytest.raises(ValueError) as err:
        build()
    assert "\n" not in str(err.value)


def test_env_params_are_set_from_keys_and_validated():
    params = P.LIGHTSWITCH_PNN.default_params()
    strategy = {"dummy": np.float32(0)}
    dark, _ = apply(params, strategy, {"env.wall_shade": "0.1"})
    assert float(dark.env.wall_shade) == pytest.approx(0.1)
    moved, _ = apply(params, strategy, {"env.random_layout": "true"})
    assert bool(moved.env.random_layout)
    for key, value in (
        ("env.wall_shade", "1.5"),
        ("env.noise_level", "-0.1"),
        ("env.start_region", "0.01"),
    ):
        bad, _ = apply(params, strategy, {key: value})
        with pytest.raises(ValueError, match=key.split(".", 1)[1].split(".")[0]):
            P.LIGHTSWITCH_PNN.validate_params(bad)
    bad, _ = apply(P.RL_PNN.default_params(), strategy, {"env.first_side": "2"})
    with pytest.raises(ValueError, match="first_side"):
        P.RL_PNN.validate_params(bad)


def test_motor_mappings_and_noise_modes():
    out = jnp.float32([0.6])
    np.testing.assert_allclose(P.RLTask()._wheels(out), [0.2, 0.2], rtol=1e-6)
    np.testing.assert_array_equal(P.RLTask(motor="binary")._wheels(out), [1.0, 1.0])
    both = jnp.float32([0.25, 1.0])
    np.testing.assert_allclose(P.LightSwitchTask()._wheels(both), [-0.5, 1.0])
    env = P.RL_CTRNN.default_params().env
    x, xi = jnp.float32([0.0, 0.5, 1.0]), jnp.float32([1.0, -1.0, 1.0])
    np.testing.assert_allclose(P.RLTask()._noisy(x, xi, env), [0.05, 0.45, 1.0])
    relative = P.RLTask(noise_mode="relative")._noisy(x, xi, env)
    np.testing.assert_allclose(relative, [0.0, 0.475, 1.0], rtol=1e-6)


# ------------------------------------------------------------------ RL task
@pytest.mark.parametrize(
    "first_side, sched",
    [
        (0, (3 * 150, 0.0, 1.0)),  # left for 3 trials, then right: both areas found
        (0, (2 * 150, 0.0, 1.0)),  # switches one trial too early
        (0, (0, 0.0, 1.0)),  # always forward: only the right area, fitness 0
        (1, (3 * 150, 0.0, 1.0)),  # always at the wrong end
        (1, (3 * 150, 1.0, 0.0)),  # right then left
    ],
)
def test_rl_scripted_controller_scores_the_formula(first_side, sched):
    params = fixed_start(RL, 0.301, first_side=np.int32(first_side))
    result, _ = rl_run(jax.random.key(0), script(*sched), params)
    fitness, f1, f2, _ = rl_reference(RL, 0.301, first_side, sched)
    assert float(result.fitness) == pytest.approx(fitness, abs=1e-6)
    assert float(result.terms["f1"]) == pytest.approx(f1, abs=1e-6)
    assert float(result.terms["f2"]) == pytest.approx(f2, abs=1e-6)
    total = sum(float(v) for v in result.terms.values())
    assert total == pytest.approx(float(result.fitness), abs=1e-6)
    if sched == (450, 0.0, 1.0) and first_side == 0:
        # by hand: 125 steps on the left area per left trial, 126 on the right
        assert fitness == pytest.approx(2 * (3 * 125 + 3 * 126 - 3) / (2 * 6 * 150))


def test_rl_random_reward_side_and_start_depend_on_the_key_only():
    params = env_with(RL, noise_level=np.float32(0.0))
    sched = script(3 * 150, 0.0, 1.0)
    fits = [
        float(rl_run(jax.random.key(k), sched, params)[0].fitness)
        for k in (0, 0, 1, 2, 3, 4)
    ]
    assert fits[0] == fits[1]  # same key -> bit-identical
    assert len(set(fits[1:])) > 1  # sides and starts are drawn from the key
    # left-first epochs score ~0.83, right-first ones 0: the mean is in between
    assert 0.0 <= min(fits) and max(fits) <= 1.0


def test_rl_rollout_matches_kinematics_and_wires_the_floor_sensor(tmp_path):
    sched = (3 * 150, 0.0, 1.0)
    params = fixed_start(RL, 0.301, first_side=np.int32(0))
    _, out = rl_run(jax.random.key(0), script(*sched), params)
    n = RL.n_trials * RL.n_steps
    assert out["pose"].shape == (n, 3) and out["sensors"].shape == (n, 6)
    assert out["activations"].shape == (n, 1) and out["on_reward"].shape == (n,)
    np.testing.assert_array_equal(
        out["reward_side"], np.repeat([0, 0, 0, 1, 1, 1], 150)
    )
    *_, xs = rl_reference(RL, 0.301, 0, sched)
    np.testing.assert_allclose(out["pose"][:, 0], xs, atol=2e-5)  # contact skin 1e-5
    np.testing.assert_array_equal(out["pose"][:, 2], 0.0)  # never turns
    # the floor input read after step t is on exactly when step t ended on the reward
    within = np.arange(n - 1) % RL.n_steps != RL.n_steps - 1
    np.testing.assert_array_equal(
        out["sensors"][1:, -1][within], out["on_reward"][:-1][within].astype(np.float32)
    )
    assert np.all((out["sensors"] >= 0) & (out["sensors"] <= 1))
    path = tmp_path / "rl.png"
    RL.render_replay(out, path, params)
    assert path.stat().st_size > 10_000


def test_rl_inputs_are_noisy_within_the_noise_level():
    params = fixed_start(RL, 0.301, first_side=np.int32(0))
    noisy = params.replace(env=params.env.replace(noise_level=np.float32(0.05)))
    sched = script(3 * 150, 0.0, 1.0)
    clean = rl_run(jax.random.key(0), sched, params)[1]["sensors"]
    dirty = rl_run(jax.random.key(0), sched, noisy)[1]["sensors"]
    diff = dirty - clean
    assert np.abs(diff).max() <= 0.05 + 1e-6
    inner = (clean > 0.05) & (clean < 0.95)  # no clipping: noise ~ U[-0.05, 0.05]
    assert abs(diff[inner].mean()) < 0.005
    assert 0.025 < diff[inner].std() < 0.033  # std of U[-a, a] is a / sqrt(3) = 0.0289


# ------------------------------------------------------------------ light switch
@pytest.mark.parametrize(
    "x0, heading, motors, expect_switched",
    [
        (0.55, np.pi, 1.0, True),  # from the switch straight to the light: scores
        (0.30, 0.0, 1.0, True),  # switches the light on, never reaches the grey area
        (0.20, np.pi, 1.0, False),  # reaches the grey area with the light still off
        (0.30, 0.0, 0.5, False),  # never moves
    ],
)
def test_lightswitch_scripted_controller(x0, heading, motors, expect_switched):
    params = fixed_start(LS, x0, heading=heading)
    result, _ = ls_run(jax.random.key(0), script(0, 0.5, [motors] * 2), params)
    lit, switched = ls_reference(LS, x0, -1.0 if heading else 1.0, 2 * motors - 1)
    assert switched == expect_switched
    assert float(result.fitness) == pytest.approx(lit / LS.n_steps, abs=1e-6)
    assert float(result.terms["lit_area"]) == float(result.fitness)
    assert float(result.terms["switched"]) == float(switched)
    if x0 == 0.55:
        assert lit == LS.n_steps - 56  # by hand: x <= 0.1 from step 57 on


@pytest.mark.parametrize("random_layout", [False, True])
def test_lightswitch_robot_that_never_moves_scores_zero(random_layout):
    params = env_with(LS, random_layout=np.bool_(random_layout))
    still = script(0, 0.5, [0.5, 0.5])
    for k in range(3):
        result, _ = ls_run(jax.random.key(k), still, params)
        assert float(result.fitness) == 0.0 and float(result.terms["switched"]) == 0.0


def test_lightswitch_wall_shade_scales_only_the_ir_inputs(tmp_path):
    curve = script(0, 0.5, [1.0, 0.9])  # a wide circle that meets the walls
    white = env_with(LS, noise_level=np.float32(0.0))
    black = env_with(LS, noise_level=np.float32(0.0), wall_shade=np.float32(0.1))
    key = jax.random.key(1)
    a = ls_run(key, curve, white)[1]
    b = ls_run(key, curve, black)[1]
    np.testing.assert_array_equal(a["pose"], b["pose"])  # open loop: same path
    assert a["sensors"][:, :4].max() > 0.2  # the path passes close to the walls
    np.testing.assert_allclose(
        b["sensors"][:, :4], 0.1 * a["sensors"][:, :4], rtol=1e-5, atol=1e-7
    )
    np.testing.assert_array_equal(b["sensors"][:, 4:], a["sensors"][:, 4:])
    grey_camera = env_with(
        LS, noise_level=np.float32(0.0), camera_wall_shade=np.float32(0.5)
    )
    c = ls_run(key, curve, grey_camera)[1]["sensors"]
    np.testing.assert_array_equal(c[:, :7], a["sensors"][:, :7])
    assert np.abs(c[:, 7:] - a["sensors"][:, 7:]).max() > 0.3
    n = LS.n_trials * LS.n_steps
    assert a["pose"].shape == (n, 3) and a["sensors"].shape == (n, 10)
    assert a["activations"].shape == (n, 2)
    path = tmp_path / "ls.png"
    LS.render_replay(a, path, white)
    assert path.stat().st_size > 10_000


def test_lightswitch_random_layout_moves_the_areas_every_trial():
    fixed = env_with(LS, noise_level=np.float32(0.0))
    moved = env_with(LS, noise_level=np.float32(0.0), random_layout=np.bool_(True))
    still = script(0, 0.5, [0.5, 0.5])
    key = jax.random.key(2)
    a = ls_run(key, still, fixed)[1]["rect_zones"]
    b = ls_run(key, still, moved)[1]["rect_zones"]
    per_trial = b[:: LS.n_steps]
    np.testing.assert_array_equal(a[:: LS.n_steps], np.broadcast_to(a[0], (3, 2, 4)))
    assert not np.allclose(per_trial[0], per_trial[1])
    assert not np.allclose(per_trial[0], a[0])
    for light, switch in per_trial:  # the two areas never overlap
        overlap = (
            (light[0] < switch[2])
            & (switch[0] < light[2])
            & (light[1] < switch[3])
            & (switch[1] < light[3])
        )
        assert not overlap


# ------------------------------------------------------------------ runner, learning
# Each test runs its task through the runner's library API; the CTRNN tests then reuse
# the compiled generation (same task, population, number of seeds, chunk) for the
# learning run and the C3 tests, inside one test so that pytest-xdist cannot split them.
def check_two_generations(result, task):
    """Shapes, ranges and term bookkeeping of a 2-generation run."""
    best = result.metrics["best"]
    n_seeds = len(result.config.seeds)
    assert best.shape == (2, 1, n_seeds)
    assert np.all(np.isfinite(best)) and np.all((best >= 0) & (best <= 1))
    assert np.all(np.diff(result.metrics["best_so_far"], axis=0) >= 0)
    assert result.best_genomes.shape == (1, n_seeds, task.genome_size)
    assert set(np.unique(result.best_genomes)) <= {0, 1}
    if task.family == "rl":
        terms = sum(result.metrics[f"term_{t}"] for t in ("f1", "f2", "imbalance"))
        np.testing.assert_allclose(terms, best, atol=1e-6)
    else:
        np.testing.assert_array_equal(result.metrics["term_lit_area"], best)
    size = result.metrics["network_size"]
    n = task.net.n_neurons
    if task.network == "ctrnn":
        np.testing.assert_array_equal(size, n * (n + task.n_inputs))
    else:
        assert np.all(size % n == 0) and np.all(size <= n * n)


@functools.lru_cache(maxsize=2)
def learning_run(family: str, seeds: tuple[int, ...]):
    """The learning run of ``family``: LEARN_GENERATIONS generations, one replication
    per seed, batched in one ``evolve`` call (cached: two statistics read one run)."""
    task = RL_LEARN if family == "rl" else LS_LEARN
    return evolve(task, generations=LEARN_GENERATIONS, seeds=list(seeds), **RUN)


def rl_population_mean(seeds):
    """Per seed: the RL CTRNN population's mean fitness in the last generation."""
    return learning_run("rl", tuple(seeds)).metrics["mean"][-1, 0]


def rl_best_so_far(seeds):
    """Per seed: the best RL CTRNN fitness found in the learning run."""
    return learning_run("rl", tuple(seeds)).metrics["best_so_far"][-1, 0]


def lightswitch_population_mean(seeds):
    """Per seed: the light-switch CTRNN population's mean fitness in the last
    generation."""
    return learning_run("lightswitch", tuple(seeds)).metrics["mean"][-1, 0]


def lightswitch_best_so_far(seeds):
    """Per seed: the best light-switch CTRNN fitness found in the learning run."""
    return learning_run("lightswitch", tuple(seeds)).metrics["best_so_far"][-1, 0]


@pytest.mark.parametrize(
    "name",
    # lightswitch-pnn (60 s) runs with JAXEVO_SLOW_TESTS=1: the same PNN through the
    # runner as rl-pnn, and the light-switch learning test covers that task.
    ["rl-pnn", pytest.param("lightswitch-pnn", marks=pytest.mark.slow)],
)
def test_pnn_tasks_run_two_generations_through_the_runner(name):
    task = TINY[name]
    result = evolve(task, generations=2, seeds=SEEDS[task.family], **RUN)
    check_two_generations(result, task)


@pytest.mark.learning
def test_rl_ctrnn_runs_and_learns_beyond_random_controllers(tmp_path):
    """Learning: 3072 random learning-size CTRNN genomes have mean fitness 0.002 (sd
    0.024, 1.2 % above 0); the mean of a random population of 24 has q99 0.022 (largest
    of 128 populations: 0.031) and the best of 384 random genomes (as many as 16
    generations of 24 evaluate) has median 0.29.

    Thresholds from ``bench/learning_margins.py --only rl-ctrnn-mean rl-ctrnn-best``,
    20 seeds (1000-1019), last-generation population mean: AVX2 min 0, median 0.066,
    max 0.164, 14/20 above 0.03; SSE4_2 min 0, median 0.066, max 0.129, 14/20 (some
    seeds never find a scoring genome). Best so far: min 0, median 0.41, max 0.75,
    16/20 above 0.3 on both ISAs. Asserted: at least 1 of 5 seeds above each, which all
    5 miss with 0.3^5 = 0.24 % (mean) and 0.2^5 = 0.03 % (best)."""
    seeds = LEARN_SEEDS["rl"]
    first = evolve(RL_LEARN, generations=2, seeds=seeds, out=tmp_path / "run", **RUN)
    check_two_generations(first, RL_LEARN)
    assert (tmp_path / "run" / "best_genomes.npz").is_file()
    with pytest.raises(ValueError, match="lightswitch"):
        c3_tests(tmp_path / "run", trials=2, out=tmp_path / "x.png")
    result = learning_run("rl", tuple(seeds))
    np.testing.assert_array_equal(result.metrics["best"][:2], first.metrics["best"])
    population_mean = rl_population_mean(seeds)
    assert np.sum(population_mean > 0.03) >= 1, population_mean
    best = rl_best_so_far(seeds)
    assert np.sum(best > 0.3) >= 1, best


@pytest.mark.learning
def test_lightswitch_ctrnn_runs_learns_and_passes_the_c3_tests(tmp_path):
    """Learning: 3072 random learning-size CTRNN genomes have mean fitness 0.0012 (sd
    0.013, 1.3 % above 0): a random population of 24 holds a scoring genome with
    probability 1 - 0.987^24 = 27 %, its mean has q99 0.0115, and the best of 384 random
    genomes (as many as 16 generations of 24 evaluate) has median 0.14 (8 groups:
    0.04-0.27).

    Threshold from ``bench/learning_margins.py --only lightswitch-ctrnn-mean
    lightswitch-ctrnn-best``, 20 seeds (1000-1019), AVX2 (SSE4_2 not measured: 500 s):
    best so far min 0.059, median 0.17, max 0.33; last-generation population mean min 0,
    median 0.0063, max 0.023 (2/20 above the former 0.015). Asserted: every seed finds a
    scoring genome (best so far > 0.04; all 20 measured seeds do, a random population of
    24 does with 27 %). At this CI budget evolution does not beat random search (the
    best so far and the population mean stay within the random ranges above, also at
    20-32 generations on 10 seeds), so no stronger claim is asserted.
    C3: every replication is scored in every condition and drawn."""
    seeds = LEARN_SEEDS["lightswitch"]
    run_dir = tmp_path / "run"
    first = evolve(LS_LEARN, generations=2, seeds=seeds, out=run_dir, **RUN)
    check_two_generations(first, LS_LEARN)
    out = tmp_path / "c3.png"
    (c3,) = c3_tests(run_dir, trials=2, out=out)
    assert list(c3.scores) == list(CONDITIONS)
    for scores in c3.scores.values():
        assert scores.shape == (len(seeds), 2)
        assert np.all((scores >= 0) & (scores <= 1))
    assert out.stat().st_size > 5_000
    text = table([c3])
    assert all(name in text for name in CONDITIONS)
    result = learning_run("lightswitch", tuple(seeds))
    np.testing.assert_array_equal(result.metrics["best"][:2], first.metrics["best"])
    best = lightswitch_best_so_far(seeds)
    assert np.all(best > 0.04), best


def test_c3_command_line_reports_bad_input_in_one_line(tmp_path, capsys):
    from jaxevo_tasks._paper002_c3 import main

    assert main([str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("c3: error:") and err.count("\n") == 1
    with pytest.raises(ValueError, match="trials"):
        c3_tests(tmp_path, trials=0)
