"""The world as a whole: batching, determinism, reset, builders, padding, validation."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs import world2d as w2
from tests.envs.test_world2d_motion import np_clearance

R = 0.0275
NOISY = w2.World(w2.WorldConfig(camera=True, camera_pixels=16, noise="uniform"))
STEPS = 20  # closed-loop rollout length shared by the tests (one compilation)
# Every arena of the closed-loop tests is padded to these counts: one compilation.
COUNTS = {"walls": 16, "cylinders": 8, "lights": 12, "circle_zones": 3, "rect_zones": 2}
RANDOM_COUNTS = {f"max_{k}": v for k, v in COUNTS.items()}


def _closed_loop(key, params, world, n_steps):
    """A Braitenberg-style reactive rollout: obs drive the next command."""

    def body(carry, k):
        s, obs = carry
        k_step, k_cmd = jax.random.split(k)
        left = 1.0 - 2.0 * jnp.max(obs.ir[3:5])
        right = 1.0 - 2.0 * jnp.max(obs.ir[1:3])
        command = jnp.stack([left, right]) + 0.1 * jax.random.normal(k_cmd, (2,))
        s, obs, info = world.step(k_step, s, command, params)
        return (s, obs), (obs, info)

    k_reset, k_obs, k_run = jax.random.split(key, 3)
    s0 = world.reset(k_reset, params)
    obs0 = world.observe(k_obs, s0, params)
    _, out = jax.lax.scan(body, (s0, obs0), jax.random.split(k_run, n_steps))
    return s0, out


closed_loop = jax.jit(_closed_loop, static_argnames=("world", "n_steps"))


def test_vmap_1024_robots_in_1024_different_random_arenas():
    n = 1024
    make = functools.partial(w2.random_arena, **RANDOM_COUNTS)
    arenas = jax.jit(jax.vmap(make))(jax.random.split(jax.random.key(1), n))
    params = w2.make_params(arenas, w2.khepera())  # arena batched, robot shared
    run = jax.jit(
        jax.vmap(lambda k, a: _closed_loop(k, params.replace(arena=a), NOISY, STEPS))
    )
    s0, (obs, info) = run(jax.random.split(jax.random.key(2), n), arenas)
    assert obs.ir.shape == (n, STEPS, 8)
    assert obs.light.shape == (n, STEPS, 8)
    assert obs.ground.shape == (n, STEPS, 1)
    assert obs.camera.shape == (n, STEPS, 16)
    assert obs.camera_sectors.shape == (n, STEPS, 3)
    assert info.pose.shape == (n, STEPS, 3)
    for leaf in jax.tree_util.tree_leaves(obs):
        assert np.all(np.isfinite(leaf)) and leaf.min() >= 0 and leaf.max() <= 1
    # The arenas differ: wall counts and start poses vary across the batch.
    assert np.unique(np.asarray(arenas.wall_mask).sum(1)).size > 5
    gap = np_clearance(info.pose[..., 0], info.pose[..., 1], arenas)
    assert gap.min() >= R - 1e-6
    assert np_clearance(s0.x[:, None], s0.y[:, None], arenas).min() >= R
    # Batched == one by one (vmap changes nothing) for one robot.
    i = 517
    one = jax.tree_util.tree_map(lambda x: x[i], params.arena)
    key_i = jax.random.split(jax.random.key(2), n)[i]
    _, (obs_i, info_i) = closed_loop(key_i, params.replace(arena=one), NOISY, STEPS)
    np.testing.assert_allclose(info_i.pose, info.pose[i], atol=1e-5)
    np.testing.assert_allclose(obs_i.ir, obs.ir[i], atol=1e-5)


FORAGING = w2.make_params(w2.pad_arena(w2.foraging_arena(), **COUNTS), w2.khepera())


def test_same_key_same_trajectory_different_key_different():
    key = jax.random.key(42)
    _, (obs_a, info_a) = closed_loop(key, FORAGING, NOISY, STEPS)
    _, (obs_b, info_b) = closed_loop(key, FORAGING, NOISY, STEPS)
    for a, b in zip(
        jax.tree_util.tree_leaves((obs_a, info_a)),
        jax.tree_util.tree_leaves((obs_b, info_b)),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    _, (_, info_c) = closed_loop(jax.random.key(43), FORAGING, NOISY, STEPS)
    assert not np.array_equal(info_a.pose, info_c.pose)


def test_world_methods_equal_module_functions_and_rollout_scans():
    key = jax.random.key(3)
    k_reset, _ = jax.random.split(key)  # as World.rollout splits it
    state = NOISY.reset(k_reset, FORAGING)
    expected = w2.reset(k_reset, FORAGING, NOISY.config)
    for a, b in zip(
        jax.tree_util.tree_leaves(state),
        jax.tree_util.tree_leaves(expected),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    commands = jnp.tile(jnp.array([[0.8, 0.6]]), (30, 1))
    final, (obs, info) = jax.jit(NOISY.rollout)(key, FORAGING, commands)
    assert obs.ir.shape == (30, 8) and obs.camera.shape == (30, 16)
    assert int(final.t) == 30
    np.testing.assert_array_equal(final.pose, info.pose[-1])
    assert int(final.n_collisions) == int(np.asarray(info.collided).sum())


def test_step_is_advance_then_observe_at_the_new_pose():
    key = jax.random.key(4)
    state = NOISY.reset(key, FORAGING)
    command = jnp.array([0.9, -0.3])
    stepped, obs, info = jax.jit(NOISY.step)(key, state, command, FORAGING)
    moved, moved_info = jax.jit(NOISY.advance)(state, command, FORAGING)
    read = jax.jit(NOISY.observe)(key, moved, FORAGING)
    for a, b in zip(
        jax.tree_util.tree_leaves((stepped, obs, info)),
        jax.tree_util.tree_leaves((moved, read, moved_info)),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    assert int(moved.t) == int(state.t) + 1


def test_disabled_sensors_give_empty_arrays():
    world = w2.World(
        w2.WorldConfig(ir=False, ground=False, camera=True, camera_pixels=5)
    )
    state = jax.eval_shape(world.reset, jax.random.key(0), FORAGING)
    _, obs, info = jax.eval_shape(
        world.step, jax.random.key(0), state, jnp.zeros(2), FORAGING
    )
    assert obs.ir.shape == (0,) and obs.ground.shape == (0,)
    assert obs.light.shape == (8,) and obs.camera.shape == (5,)
    assert obs.camera_sectors.shape == (3,)
    assert info.in_circle_zone.shape == (3,) and info.in_rect_zone.shape == (2,)


RESETS = jax.jit(jax.vmap(w2.reset, in_axes=(0, None)))


def test_reset_draws_inside_start_region_and_heading_range():
    params = w2.make_params(w2.rl_arena(), w2.khepera())
    states = RESETS(jax.random.split(jax.random.key(9), 256), params)
    x = np.asarray(states.x)
    assert x.min() >= 0.2 - 1e-6 and x.max() <= 0.4 + 1e-6
    assert x.max() - x.min() > 0.15  # spread over the centre third
    np.testing.assert_allclose(states.y, 0.15, atol=1e-7)
    np.testing.assert_array_equal(states.heading, 0.0)
    np.testing.assert_array_equal(states.light_on, True)
    light = w2.make_params(w2.lightswitch_arena(), w2.khepera())
    states = RESETS(jax.random.split(jax.random.key(9), 256), light)
    np.testing.assert_array_equal(states.light_on, False)
    h = np.asarray(states.heading)
    assert h.min() < -2.5 and h.max() > 2.5
    assert np_clearance(states.x, states.y, light.arena).min() >= R


def test_rl_task_line_motion_back_and_forth_sees_reward_area():
    arena = w2.rl_arena(reward_side="right")
    world = w2.World(w2.WorldConfig(line_motion=True, camera=True, noise="uniform"))
    params = w2.make_params(arena, w2.khepera())
    commands = jnp.concatenate([jnp.ones((60, 2)), -jnp.ones((120, 2))])
    _, (obs, info) = jax.jit(world.rollout)(jax.random.key(0), params, commands)
    pose = np.asarray(info.pose)
    np.testing.assert_allclose(pose[:, 1], 0.15, atol=1e-6)
    np.testing.assert_array_equal(pose[:, 2], 0.0)
    assert pose[:, 0].max() == pytest.approx(0.6 - R, abs=1e-4)  # stopped by the wall
    assert pose[:, 0].min() == pytest.approx(R, abs=1e-4)
    ground = np.asarray(obs.ground[:, 0])
    at_right = pose[:, 0] >= 0.5
    assert np.all(ground[at_right] <= 0.5 * 1.05) and np.all(ground[~at_right] >= 0.95)
    # The stripe fills more of the middle sector as the robot nears it.
    mid = np.asarray(obs.camera_sectors[:, 1])
    assert mid[55] < mid[5]


def test_stack_and_pad_arenas_keep_observations():
    world = w2.World(w2.WorldConfig())
    small = w2.ens3_arena(0, n_lights=1)  # lights padded to 3
    big = w2.ens3_arena(3, n_lights=3)
    stacked = w2.stack_arenas([small, big, w2.foraging_arena()])
    assert stacked.walls.shape == (3, 16, 4)
    assert stacked.lights.shape == (3, 12, 2)
    assert stacked.circle_zones.shape == (3, 3, 3)
    padded = jax.tree_util.tree_map(lambda x: x[0], stacked)
    state = w2.reset(jax.random.key(0), w2.make_params(small))
    obs_small = world.observe(jax.random.key(0), state, w2.make_params(small))
    state_p = state.replace(light_on=padded.light_on)
    obs_pad = world.observe(jax.random.key(0), state_p, w2.make_params(padded))
    for a, b in zip(
        jax.tree_util.tree_leaves(obs_small),
        jax.tree_util.tree_leaves(obs_pad),
        strict=True,
    ):
        np.testing.assert_allclose(a, b, atol=1e-7)
    with pytest.raises(ValueError, match="below"):
        w2.pad_arena(big, walls=4)


def test_paper_arenas_have_the_described_content():
    assert [int(w2.ens3_arena(lv).wall_mask.sum()) for lv in range(4)] == [
        4,
        10,
        12,
        16,
    ]
    forage = w2.foraging_arena()
    assert int(forage.wall_mask.sum()) == 4
    assert int(forage.circle_mask.sum()) == 3
    assert int(forage.light_mask.sum()) == 12
    rl = w2.rl_arena()
    assert float(rl.wall_shade.min()) == 0.0  # the black stripe
    np.testing.assert_allclose(rl.rect_level, [0.5, 0.5])
    np.testing.assert_allclose(w2.rl_arena(reward_side="left").rect_level, [0.5, 1.0])
    switch = w2.lightswitch_arena()
    np.testing.assert_allclose(switch.rect_level, [0.5, 0.0])
    assert not bool(switch.light_on[0])
    # Random placement: the light sits in its grey area, the stripe above the switch.
    for seed in range(4):
        rnd = w2.lightswitch_arena(jax.random.key(seed))
        lx, ly = (float(v) for v in rnd.lights[0])
        x0, y0, x1, y1 = (float(v) for v in rnd.rect_zones[0])
        assert x0 - 1e-6 <= lx <= x1 + 1e-6 and y0 - 1e-6 <= ly <= y1 + 1e-6
        stripe = np.asarray(rnd.walls)[np.asarray(rnd.wall_shade) == 0.0][0]
        sx, sy = 0.5 * (stripe[0] + stripe[2]), 0.5 * (stripe[1] + stripe[3])
        x0, y0, x1, y1 = (float(v) for v in rnd.rect_zones[1])
        assert x0 - 1e-6 <= sx <= x1 + 1e-6 and y0 - 1e-6 <= sy <= y1 + 1e-6
        a, b = np.asarray(rnd.rect_zones)
        assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3])


def test_bad_input_raises_one_clear_value_error():
    with pytest.raises(ValueError, match="choose one of"):
        w2.WorldConfig(ir_model="cone")
    with pytest.raises(ValueError, match="choose one of"):
        w2.WorldConfig(noise="pink")
    with pytest.raises(ValueError, match="choose one of"):
        w2.WorldConfig(noise_mode="multiplicative")
    with pytest.raises(ValueError, match=">= 1"):
        w2.WorldConfig(camera_pixels=0)
    with pytest.raises(ValueError, match="sector"):
        w2.WorldConfig(camera_pixels=2, camera_sectors=3)
    with pytest.raises(ValueError, match="level"):
        w2.ens3_arena(7)
    with pytest.raises(ValueError, match="choose one of"):
        w2.make_robot("thymio")
    with pytest.raises(ValueError, match="choose one of"):
        w2.make_world_arena("maze")
    with pytest.raises(ValueError, match="reward_side"):
        w2.rl_arena(reward_side="middle")
    with pytest.raises(ValueError, match="rows of 4"):
        w2.make_arena([[0.0, 0.0, 1.0]], bounds=(0, 0, 1, 1))
    with pytest.raises(ValueError, match="max_walls"):
        w2.make_arena(w2.box_walls(0, 0, 1, 1), max_walls=2)
    with pytest.raises(ValueError, match="max_walls"):
        w2.random_arena(jax.random.key(0), max_walls=3)
    with pytest.raises(ValueError, match="> 0"):
        w2.sensor_params(ir_range=0.0)
    state = jax.eval_shape(w2.reset, jax.random.key(0), FORAGING)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        jax.eval_shape(w2.step, jax.random.key(0), state, jnp.zeros(3), FORAGING)


def test_config_is_hashable_and_static_under_jit():
    a = w2.World(w2.WorldConfig(camera=True))
    b = w2.World(w2.WorldConfig(camera=True))
    assert hash(a) == hash(b) and a == b
    assert a != w2.World(w2.WorldConfig(camera=True, camera_pixels=32))
    state = jax.eval_shape(a.reset, jax.random.key(0), FORAGING)
    _, obs, _ = jax.eval_shape(
        functools.partial(w2.step, config=a.config),
        jax.random.key(0),
        state,
        jnp.zeros(2),
        FORAGING,
    )
    assert obs.camera.shape == (64,)


def test_unrolled_and_vectorised_element_layouts_agree():
    """``unroll_max`` only changes the layout of the arithmetic, never the result:
    closed-loop rollouts in random arenas (camera, noise, IR, collisions) agree to
    float32 rounding in both layouts, and give the same collision sequence."""
    arenas = jax.vmap(lambda k: w2.random_arena(k, **RANDOM_COUNTS))(
        jax.random.split(jax.random.key(11), 6)
    )
    vectorised = w2.World(dataclasses.replace(NOISY.config, unroll_max=0))
    keys = jax.random.split(jax.random.key(12), 6)

    def run(world):
        def one(key, arena):
            return _closed_loop(key, w2.make_params(arena), world, STEPS)[1]

        return jax.jit(jax.vmap(one))(keys, arenas)

    (obs_u, info_u), (obs_v, info_v) = run(NOISY), run(vectorised)
    np.testing.assert_array_equal(info_u.collided, info_v.collided)
    leaves_u, leaves_v = (
        jax.tree.leaves((obs_u, info_u)),
        jax.tree.leaves((obs_v, info_v)),
    )
    for a, b in zip(leaves_u, leaves_v, strict=True):
        np.testing.assert_allclose(
            np.asarray(a, float), np.asarray(b, float), atol=1e-5
        )
    assert int(info_u.collided.sum()) > 0  # the rollouts do exercise the contacts
