"""MJX snake: servo mapping, crawling, messages, vmap / determinism, NaN safety.

Two compiled programs serve every test (CPU compiles of MJX are slow): one open-loop
rollout of ``T`` frames and its vmap over a batch of ``B``. References: C MuJoCo stepping
the same MJCF in float64 (crawled distance), the morphology's neighbour table in NumPy
(messages), and the commands themselves (hinge angles).
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxevo.envs.organism import distance, make, straight_on
from jaxevo.types import clean_fitness

T = 40  # frames of 0.1 s: 4 s
PHASE_LAG = 1.0  # radians between neighbouring modules
ALTERNATING = np.array([0.5, -0.5, 0.5, -0.5, 0.5], np.float32)
RANDOM = np.array([0.3, -0.6, 0.55, 0.1, -0.4], np.float32)


def wave(direction: float = 1.0, amplitude: float = 0.6, hz: float = 1.0) -> np.ndarray:
    """Travelling wave command sequence (T, 5), tail to head for direction 1."""
    t = np.arange(T)[:, None] * 0.1
    lag = direction * PHASE_LAG * np.arange(5)[None, :]
    return (amplitude * np.sin(2 * np.pi * hz * t - lag)).astype(np.float32)


def record(state, obs, info):
    contact = state.data._impl.contact
    return {
        "com": info["com_xy"],
        "hinge": obs.hinge,
        "neighbours": obs.neighbours,
        "finite": info["finite"],
        "dist": contact.dist,
        "geom": contact.geom,
    }


@pytest.fixture(scope="module")
def snake():
    env, params = make("snake")
    single = jax.jit(lambda k, s, c, p: env.rollout(k, s, c, p, record))
    batched = jax.jit(jax.vmap(lambda k, s, c, p: env.rollout(k, s, c, p, record)))
    return env, params, single, batched


@pytest.fixture(scope="module")
def batch(snake):
    """B = 4 runs in one call: two constant poses, a reverse wave, a weak-servo wave."""
    env, params, _, batched = snake
    commands = np.stack(
        [
            np.tile(ALTERNATING, (T, 1)),
            np.tile(RANDOM, (T, 1)),
            wave(direction=-1.0),
            wave(),
        ]
    )
    kp = np.array([params.servo_kp] * 3 + [0.05], np.float32)
    bparams = jax.tree.map(lambda x: jnp.broadcast_to(x, (4,)), params)
    bparams = bparams.replace(servo_kp=jnp.asarray(kp))
    keys = jax.random.split(jax.random.key(1), 4)
    state = env.reset(keys[0], params)  # no reset noise: every run starts here
    states = jax.tree.map(lambda x: jnp.broadcast_to(x, (4, *x.shape)), state)
    out = batched(keys, states, jnp.asarray(commands), bparams)
    return keys, states, jnp.asarray(commands), bparams, out


@pytest.fixture(scope="module")
def forward_wave(snake):
    env, params, single, _ = snake
    key = jax.random.key(0)
    state = env.reset(key, params)
    return single(key, state, jnp.asarray(wave()), params)


def test_command_maps_to_hinge_angle(batch):
    """After 2 s of a constant command every hinge is within 0.05 (4.5 deg) of it."""
    _, _, commands, _, (_, rec) = batch
    for b in range(2):
        settled = np.asarray(rec["hinge"][b, 20:])
        np.testing.assert_allclose(
            settled, np.broadcast_to(commands[b, 0], settled.shape), atol=0.05
        )
        assert np.ptp(settled, axis=0).max() < 0.01  # settled: no drift


def test_travelling_wave_crawls_forward(snake, forward_wave):
    env, params, _, _ = snake
    start = env.observe(env.reset(jax.random.key(0), params)).com_xy
    _, rec = forward_wave
    com = jnp.concatenate([start[None], rec["com"]])
    dx, dy = np.asarray(com[-1] - com[0])
    assert dx > 0.1, dx  # a probe on this machine: 0.3-0.8 m in 5 s
    assert abs(dy) < 0.25 * dx
    assert straight_on(com) == pytest.approx(10 * dx, rel=1e-5)
    assert distance(com) >= dx
    assert bool(rec["finite"].all())


def test_wave_direction_and_servo_gain_matter(forward_wave, batch):
    _, rec = forward_wave
    dx_forward = float(rec["com"][-1, 0] - rec["com"][0, 0])
    _, _, _, _, (_, brec) = batch
    dx_reverse = float(brec["com"][2, -1, 0] - brec["com"][2, 0, 0])
    dx_weak = float(brec["com"][3, -1, 0] - brec["com"][3, 0, 0])
    assert dx_reverse < -0.05  # the wave travelling the other way crawls backwards
    assert abs(dx_weak) < 0.2 * dx_forward  # servo_kp 0.05 cannot lift a module
    assert np.ptp(np.asarray(brec["hinge"][3]), axis=0).max() < 0.3


def test_crawl_matches_c_mujoco(snake, forward_wave):
    """C MuJoCo (float64) stepping the same MJCF crawls the same distance within 15%."""
    env, _, _, _ = snake
    _, rec = forward_wave
    model = env.mj_model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = env.body_weight @ data.xipos[:, :2]
    for command in wave():
        data.ctrl[:] = command * np.pi / 2
        for _ in range(env.config.n_substeps):
            mujoco.mj_step(model, data)
    dx_c = (env.body_weight @ data.xipos[:, :2] - start)[0]
    dx_mjx = float(rec["com"][-1, 0]) - float(start[0])
    assert dx_c > 0.1
    assert dx_mjx == pytest.approx(dx_c, rel=0.15)


def test_messages_come_from_docked_neighbours_one_frame_late(snake, forward_wave):
    env, _, _, _ = snake
    _, rec = forward_wave
    commands = wave()
    table = env.morphology.neighbours
    expected = np.where(table[None] >= 0, commands[:, np.maximum(table, 0)], 0.0)
    # obs after frame t holds the commands sent in frame t, used to decide frame t+1
    np.testing.assert_allclose(np.asarray(rec["neighbours"]), expected, atol=0)
    assert table[0].tolist() == [1, -1, -1, -1] and table[2].tolist() == [3, 1, -1, -1]


def test_vmap_equals_single_runs(snake, batch):
    env, _, single, _ = snake
    keys, states, commands, bparams, (_, brec) = batch
    for b in range(4):
        pick = lambda x, b=b: x[b]  # noqa: E731
        _, rec = single(
            keys[b],
            jax.tree.map(pick, states),
            commands[b],
            jax.tree.map(pick, bparams),
        )
        np.testing.assert_allclose(rec["com"], brec["com"][b], atol=1e-3)
        np.testing.assert_allclose(rec["hinge"], brec["hinge"][b], atol=2e-3)


def test_same_key_same_trajectory(snake, batch):
    env, params, _, batched = snake
    keys, states, commands, bparams, (_, brec) = batch
    _, again = batched(keys, states, commands, bparams)
    for name in ("com", "hinge", "neighbours"):
        np.testing.assert_array_equal(again[name], brec[name])
    noisy = params.replace(hinge_noise=jnp.float32(0.2), yaw_noise=jnp.float32(0.3))
    a = env.reset(jax.random.key(5), noisy)
    b = env.reset(jax.random.key(5), noisy)
    c = env.reset(jax.random.key(6), noisy)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    assert not np.array_equal(a.data.qpos, c.data.qpos)
    # the yaw turns the organism about the origin: centre of mass stays near 0
    np.testing.assert_allclose(env.observe(c).com_xy, 0.0, atol=0.02)


def test_docked_modules_never_touch_but_others_do(snake):
    """Curling every hinge to -90 deg presses non-docked modules together."""
    env, params, single, _ = snake
    key = jax.random.key(0)
    _, rec = single(
        key,
        env.reset(key, params),
        jnp.asarray(np.full((T, 5), -1.0, np.float32)),
        params,
    )
    geom = np.asarray(rec["geom"][0])
    modules = env.geom_module[geom]
    active = np.asarray(rec["dist"]) < 0  # (T, ncon) penetrating contacts
    docked = {frozenset((i, p)) for i, p in enumerate(env.morphology.parent) if p != -1}
    pairs = [frozenset(m) for m in modules.tolist()]
    module_module = np.array([len(p) == 2 and -1 not in p for p in pairs])
    is_docked = np.array([p in docked for p in pairs])
    assert not is_docked.any()  # docked neighbours are not even collision candidates
    assert (active[:, module_module]).any()  # but non-docked modules do collide


def test_diverged_state_does_not_crash(snake):
    env, params, single, _ = snake
    key = jax.random.key(0)
    state = env.reset(key, params)
    bad = state.replace(
        data=state.data.replace(qvel=state.data.qvel.at[0].set(jnp.nan))
    )
    _, rec = single(key, bad, jnp.asarray(wave()), params)
    assert not bool(rec["finite"].any())
    com = jnp.concatenate([env.observe(state).com_xy[None], rec["com"]])
    assert clean_fitness(straight_on(com)[None])[0] == -jnp.inf


def test_commands_are_sanitised(snake):
    """Out-of-range commands clip to +-1, non-finite ones count as 0 (also to neighbours)."""
    env, params, single, _ = snake
    key = jax.random.key(0)
    raw = np.tile(np.array([3.0, np.nan, -0.2, np.inf, 0.2], np.float32), (T, 1))
    _, rec = single(key, env.reset(key, params), jnp.asarray(raw), params)
    clean = np.array([1.0, 0.0, -0.2, 0.0, 0.2], np.float32)
    np.testing.assert_allclose(rec["hinge"][-1], clean, atol=0.08)
    np.testing.assert_array_equal(rec["neighbours"][-1, 1, :2], [clean[2], clean[0]])
