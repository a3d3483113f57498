"""Sensor geometry of the 2D world against hand-computed cases and a float64 reference.

Tolerances: float32 geometry over metre-sized arenas is good to ~1e-6 m; readings are
compared at 1e-5 absolute unless said otherwise.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs import world2d as w2
from jaxevo.envs.world2d import sensors as S

KEY = jax.random.key(0)
SP = w2.sensor_params()
R_IR, D0_IR = 0.05, 0.01


def f_ref(d, d0=D0_IR, d_max=R_IR):
    """The documented IR / light curve, float64."""
    d = np.asarray(d, np.float64)
    g = (d0 / (d + d0)) ** 2
    g_max = (d0 / (d_max + d0)) ** 2
    return np.clip((g - g_max) / (1 - g_max), 0.0, 1.0)


def q(shade):
    """Shades resolve to 1/255 (the 256 grey levels of ``geometry.nearest_hit``)."""
    return np.round(np.asarray(shade, np.float64) * 255) / 255


def state_at(x, y, heading, n_lights=3, light_on=True):
    return w2.WorldState(
        x=jnp.float32(x),
        y=jnp.float32(y),
        heading=jnp.float32(heading),
        light_on=jnp.full((n_lights,), light_on),
        t=jnp.int32(0),
        collided=jnp.bool_(False),
        n_collisions=jnp.int32(0),
    )


@functools.partial(jax.jit, static_argnames="config")
def observe(state, params, config):
    return w2.observe(KEY, state, params, config)


CFG = w2.WorldConfig(camera=True)
CFG_TABLE = w2.WorldConfig(ir_model="table")
CFG_OCCLUDE = w2.WorldConfig(light_occlusion=True)


# Hand-built arenas share one padded shape, so each config compiles once.
arena_of = functools.partial(
    w2.make_arena,
    bounds=(0.0, 0.0, 1.0, 1.0),
    max_walls=4,
    max_cylinders=2,
    max_lights=3,
    max_circle_zones=2,
    max_rect_zones=2,
)


def wall_arena(x_wall, shade=1.0):
    return arena_of([[x_wall, 0.3, x_wall, 0.7]], wall_shade=shade)


# ---------------------------------------------------------------- IR, ray model


@pytest.mark.parametrize("t_expected", [0.001, 0.004, 0.02, 0.049, 0.07])
def test_khepera_front_ir_facing_wall_reads_the_curve(t_expected):
    robot = w2.khepera()
    r = 0.0275
    # Sensor 2 sits at +13 deg on the body and points at +10 deg.
    px = 0.5 + r * np.cos(np.deg2rad(13.0))
    x_wall = px + t_expected * np.cos(np.deg2rad(10.0))
    params = w2.make_params(wall_arena(x_wall), robot)
    obs = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    expected = f_ref(t_expected)
    np.testing.assert_allclose(obs.ir[2], expected, atol=2e-5)
    np.testing.assert_allclose(obs.ir[3], expected, atol=2e-5)  # mirror sensor
    # Side (0, 5) and rear (6, 7) sensors see nothing of a wall ahead.
    np.testing.assert_array_equal(np.asarray(obs.ir)[[0, 5, 6, 7]], 0.0)


@pytest.mark.parametrize("shade", [1.0, 0.5, 0.1])
def test_ir_scales_with_wall_shade(shade):
    robot = w2.khepera()
    px = 0.5 + 0.0275 * np.cos(np.deg2rad(13.0))
    x_wall = px + 0.01 * np.cos(np.deg2rad(10.0))
    params = w2.make_params(wall_arena(x_wall, shade=shade), robot)
    obs = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    np.testing.assert_allclose(obs.ir[2], q(shade) * f_ref(0.01), atol=2e-5)


def test_ir_raw_conversion_roundtrip():
    x = jnp.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(w2.ir_to_raw(x)[-1], 1023.0)
    np.testing.assert_allclose(w2.ir_from_raw(w2.ir_to_raw(x)), x, atol=1e-6)
    np.testing.assert_allclose(w2.light_from_raw(w2.light_to_raw(x)), x, atol=1e-6)
    assert float(w2.light_to_raw(1.0)) < float(w2.light_to_raw(0.0))


def test_ir_sees_the_nearest_of_wall_and_cylinder():
    # A black cylinder in front of a white wall: the cylinder's shade and distance win.
    robot = w2.khepera().replace(ir_positions=jnp.zeros(8), ir_directions=jnp.zeros(8))
    arena = arena_of(
        [[0.56, 0.0, 0.56, 1.0]],
        cylinders=[[0.5275 + 0.015 + 0.01, 0.5, 0.01]],
        cylinder_shade=0.1,
    )
    obs = observe(state_at(0.5, 0.5, 0.0), w2.make_params(arena, robot), CFG)
    np.testing.assert_allclose(obs.ir, q(0.1) * f_ref(0.015), atol=2e-5)


def _np_ray_reference(ox, oy, ux, uy, arena):
    """Independent float64 ray cast: loop over elements, solve each intersection."""
    a = jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), arena)
    best, shade = np.inf, 0.0
    for (x0, y0, x1, y1), s, m in zip(a.walls, a.wall_shade, a.wall_mask, strict=True):
        if not m:
            continue
        mat = np.array([[ux, -(x1 - x0)], [uy, -(y1 - y0)]])
        if abs(np.linalg.det(mat)) < 1e-12:
            continue
        t, u = np.linalg.solve(mat, [x0 - ox, y0 - oy])
        if t >= 0 and 0 <= u <= 1 and t < best:
            best, shade = t, s
    for (cx, cy, cr), s, m in zip(
        a.cylinders, a.cylinder_shade, a.cylinder_mask, strict=True
    ):
        if not m:
            continue
        # |o + t u - c|^2 = r^2
        b = (ox - cx) * ux + (oy - cy) * uy
        c = (ox - cx) ** 2 + (oy - cy) ** 2 - cr**2
        disc = b * b - c
        if disc >= 0:
            t = -b - np.sqrt(disc)
            if t >= 0 and t < best:
                best, shade = t, s
    return best, shade


def test_ir_and_camera_match_float64_reference_in_random_arenas():
    keys = jax.random.split(jax.random.key(7), 6)
    robot = w2.khepera()
    for i, k in enumerate(keys):
        arena = w2.random_arena(k)
        params = w2.make_params(arena, robot)
        state = w2.reset(jax.random.key(100 + i), params)
        obs = observe(state, params, CFG)
        x, y, h = (float(v) for v in state.pose)
        r = float(robot.radius)
        for s in range(8):
            pa = h + float(robot.ir_positions[s])
            da = h + float(robot.ir_directions[s])
            t, shade = _np_ray_reference(
                x + r * np.cos(pa), y + r * np.sin(pa), np.cos(da), np.sin(da), arena
            )
            np.testing.assert_allclose(obs.ir[s], q(shade) * f_ref(t), atol=1e-4)
        fov = np.deg2rad(36.0)
        for p in range(0, 64, 7):
            ang = h + fov * (0.5 - (p + 0.5) / 64)
            t, shade = _np_ray_reference(x, y, np.cos(ang), np.sin(ang), arena)
            assert float(obs.camera[p]) == pytest.approx(q(shade) if t <= 10 else 0.0)


def test_ir_more_rays_see_an_off_axis_cylinder():
    robot = w2.khepera().replace(ir_positions=jnp.zeros(8), ir_directions=jnp.zeros(8))
    # Cylinder 12 deg off the sensor axis: one ray misses, rays at +-15 deg catch it.
    d, ang = 0.025, np.deg2rad(12.0)
    cx, cy = 0.5275 + d * np.cos(ang), 0.5 + d * np.sin(ang)
    arena = arena_of([], cylinders=[[cx, cy, 0.004]])
    params = w2.make_params(arena, robot)
    one = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    three = observe(state_at(0.5, 0.5, 0.0), params, w2.WorldConfig(ir_rays=3))
    assert float(one.ir[0]) == 0.0
    assert float(three.ir[0]) > 0.05


# ---------------------------------------------------------------- IR, table model


def test_ir_table_matches_analytic_curve_head_on_at_nodes_and_between():
    robot = w2.khepera().replace(ir_positions=jnp.zeros(8), ir_directions=jnp.zeros(8))
    for d in (0.0, 0.01, 0.02, 0.011, 0.047):
        arena = wall_arena(0.5275 + d)
        obs = observe(state_at(0.5, 0.5, 0.0), w2.make_params(arena, robot), CFG_TABLE)
        grid = np.linspace(0, R_IR, 26)
        expected = np.interp(d, grid, f_ref(grid))  # bilinear = linear at angle 0
        np.testing.assert_allclose(obs.ir, expected, atol=2e-5)


def test_ir_table_angle_lobe():
    table = np.asarray(w2.make_ir_table(lobe_power=4.0))
    angles = np.linspace(0, np.pi, 37)
    dist = np.linspace(0, R_IR, 26)
    np.testing.assert_allclose(
        table,
        f_ref(dist)[:, None] * np.maximum(np.cos(angles), 0)[None] ** 4,
        atol=1e-6,
    )
    # A sensor pointing 60 deg away from the wall normal reads the lobe-weighted value.
    robot = w2.khepera().replace(
        ir_positions=jnp.zeros(8), ir_directions=jnp.full(8, np.deg2rad(60.0))
    )
    arena = wall_arena(0.5275 + 0.02)
    obs = observe(state_at(0.5, 0.5, 0.0), w2.make_params(arena, robot), CFG_TABLE)
    np.testing.assert_allclose(obs.ir, f_ref(0.02) * 0.5**4, atol=2e-5)


# ---------------------------------------------------------------- ambient light


def one_light_robot():
    """8 identical light sensors at the front of the body, pointing forward."""
    return w2.khepera().replace(
        light_positions=jnp.zeros(8), light_directions=jnp.zeros(8)
    )


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 60.0, 89.0, 120.0, 180.0])
@pytest.mark.parametrize("dist", [0.05, 0.2])
def test_light_reading_at_known_angle_and_distance(angle_deg, dist):
    a = np.deg2rad(angle_deg)
    sx = 0.5 + 0.0275
    light = (sx + dist * np.cos(a), 0.5 + dist * np.sin(a))
    arena = arena_of([], lights=[light], light_intensity=0.8)
    params = w2.make_params(arena, one_light_robot())
    obs = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    expected = 0.8 * max(np.cos(a), 0.0) * f_ref(dist, d0=0.1, d_max=1.0)
    np.testing.assert_allclose(obs.light, expected, atol=2e-6)


def test_light_sums_lights_clips_at_one_and_respects_on_off():
    sx = 0.5275
    lights = [(sx + 0.001, 0.5), (sx + 0.001, 0.5), (sx + 0.3, 0.5)]
    arena = arena_of([], lights=lights)
    params = w2.make_params(arena, one_light_robot())
    both = observe(state_at(0.5, 0.5, 0.0, 3), params, CFG)
    assert float(both.light[0]) == 1.0
    far_only = observe(
        state_at(0.5, 0.5, 0.0, 3).replace(light_on=jnp.array([False, False, True])),
        params,
        CFG,
    )
    np.testing.assert_allclose(far_only.light, f_ref(0.3, 0.1, 1.0), atol=2e-6)
    dark = observe(state_at(0.5, 0.5, 0.0, 3, light_on=False), params, CFG)
    np.testing.assert_array_equal(dark.light, 0.0)


def test_light_occlusion_by_a_wall():
    # Light 0.3 m ahead of the robot behind a wall; light 1 to the side, unoccluded.
    arena = arena_of([[0.65, 0.4, 0.65, 0.6]], lights=[(0.8, 0.5), (0.5, 0.8)])
    robot = w2.khepera()
    params = w2.make_params(arena, robot)
    open_ = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    shut = observe(state_at(0.5, 0.5, 0.0), params, CFG_OCCLUDE)
    front = [2, 3]
    assert np.all(np.asarray(open_.light)[front] > 0.01)
    # With occlusion only the side light remains: same as switching light 0 off.
    side_only = observe(
        state_at(0.5, 0.5, 0.0).replace(light_on=jnp.array([False, True, True])),
        params,
        CFG,
    )
    np.testing.assert_allclose(shut.light, side_only.light, atol=1e-7)
    assert float(side_only.light[0]) > 0.0  # left sensor sees the side light


def test_khepera_light_matches_float64_reference():
    arena = w2.foraging_arena()
    robot = w2.khepera()
    params = w2.make_params(arena, robot, light_range=0.4, light_d0=0.05)
    state = state_at(0.33, 0.61, 2.1, n_lights=12)
    obs = observe(state, params, CFG)
    x, y, h, r = 0.33, 0.61, 2.1, 0.0275
    ref = np.zeros(8)
    for s in range(8):
        pa = h + float(robot.light_positions[s])
        da = h + float(robot.light_directions[s])
        px, py = x + r * np.cos(pa), y + r * np.sin(pa)
        for lx, ly in np.asarray(arena.lights, np.float64):
            v = np.array([lx - px, ly - py])
            d = np.linalg.norm(v)
            cos_a = (v @ [np.cos(da), np.sin(da)]) / d
            ref[s] += max(cos_a, 0.0) * f_ref(d, 0.05, 0.4)
    np.testing.assert_allclose(obs.light, np.clip(ref, 0, 1), atol=1e-5)


# ---------------------------------------------------------------- camera


def test_camera_sees_the_black_stripe_in_the_right_pixels():
    arena = w2.rl_arena()  # 0.6 x 0.3, stripe y in [0.12, 0.18] on the wall x = 0.6
    params = w2.make_params(arena, w2.khepera())
    obs = observe(state_at(0.3, 0.15, 0.0, n_lights=1), params, CFG)
    fov = np.deg2rad(36.0)
    phi = fov * (0.5 - (np.arange(64) + 0.5) / 64)
    y_hit = 0.15 + 0.3 * np.tan(phi)
    expected = np.where(np.abs(y_hit - 0.15) <= 0.03, 0.0, 1.0)
    np.testing.assert_array_equal(obs.camera, expected)
    np.testing.assert_array_equal(np.flatnonzero(expected == 0), np.arange(22, 42))
    np.testing.assert_allclose(obs.camera_sectors, [1.0, 1.0 / 21.0, 1.0], atol=1e-6)
    # Turned towards the top wall: no stripe in view.
    up = observe(state_at(0.3, 0.15, np.pi / 2, n_lights=1), params, CFG)
    np.testing.assert_array_equal(up.camera, 1.0)


def test_camera_background_and_range():
    arena = arena_of([[0.9, 0.0, 0.9, 1.0]], wall_shade=0.5)
    near = w2.make_params(arena, w2.khepera(), camera_background=0.25)
    far = w2.make_params(arena, w2.khepera(), camera_range=0.2, camera_background=0.25)
    np.testing.assert_allclose(
        observe(state_at(0.5, 0.5, 0.0), near, CFG).camera, q(0.5)
    )
    np.testing.assert_array_equal(
        observe(state_at(0.5, 0.5, 0.0), far, CFG).camera, 0.25
    )
    np.testing.assert_array_equal(
        observe(state_at(0.5, 0.5, np.pi), near, CFG).camera, 0.25
    )


def test_camera_sector_matrix_splits_64_into_22_21_21():
    onehot, count = S.sector_matrix(64, 3)
    np.testing.assert_array_equal(count, [22, 21, 21])
    np.testing.assert_array_equal(onehot.sum(axis=1), 1)


# ---------------------------------------------------------------- floor sensors


def test_ground_sensors_read_zone_levels_later_zones_paint_over():
    arena = arena_of(
        [],
        rect_zones=[[0.0, 0.0, 0.5, 1.0]],
        rect_level=0.5,
        circle_zones=[[0.25, 0.5, 0.1]],
        circle_level=0.0,
        floor_level=0.9,
    )
    robot = w2.epuck()  # ground sensors 30 mm ahead: left, centre, right (10 mm apart)
    params = w2.make_params(arena, robot)
    # Centre sensor exactly on the circle's centre, facing +x.
    obs = observe(state_at(0.22, 0.5, 0.0), params, CFG)
    np.testing.assert_allclose(obs.ground, [0.0, 0.0, 0.0])
    obs = observe(state_at(0.4, 0.3, 0.0), params, CFG)  # grey rect only
    np.testing.assert_allclose(obs.ground, [0.5, 0.5, 0.5])
    obs = observe(state_at(0.7, 0.3, 0.0), params, CFG)  # plain floor
    np.testing.assert_allclose(obs.ground, [0.9, 0.9, 0.9])
    # Facing +y astride the rect edge x = 0.5: right sensor (x = 0.51) is outside.
    obs = observe(state_at(0.5, 0.3, np.pi / 2), params, CFG)
    np.testing.assert_allclose(obs.ground, [0.5, 0.5, 0.9])


def test_step_info_reports_zone_membership_and_floor():
    arena = w2.rl_arena(reward_side="left")
    params = w2.make_params(arena, w2.khepera())
    state = state_at(0.05, 0.15, 0.0, n_lights=1)
    _, obs, info = jax.jit(w2.step, static_argnames="config")(
        KEY, state, jnp.zeros(2), params, CFG
    )
    np.testing.assert_array_equal(info.in_rect_zone, [True, False])
    assert float(info.floor) == 0.5 == float(obs.ground[0])


# ---------------------------------------------------------------- noise


NOISY = {
    kind: w2.WorldConfig(noise=kind, noise_mode=mode, camera=True)
    for kind, mode in (("uniform", "relative"), ("gaussian", "additive"))
}


@jax.jit
def _noisy_batch(keys, params):
    state = state_at(0.5, 0.5, 0.0)
    return jax.vmap(lambda k: w2.observe(k, state, params, NOISY["uniform"]))(keys)


def test_uniform_relative_noise_statistics():
    px = 0.5 + 0.0275 * np.cos(np.deg2rad(13.0))
    params = w2.make_params(
        wall_arena(px + 0.005 * np.cos(np.deg2rad(10.0))),
        w2.khepera(),
        noise_level=0.05,
    )
    clean = observe(state_at(0.5, 0.5, 0.0), params, CFG)
    n = 4000
    obs = _noisy_batch(jax.random.split(jax.random.key(3), n), params)
    ratio = np.asarray(obs.ir[:, 2], np.float64) / float(clean.ir[2]) - 1.0
    assert np.all(np.abs(ratio) <= 0.05 + 1e-5)
    # U[-0.05, 0.05]: mean 0 (sd of the mean 0.05 / sqrt(3 n)), sd 0.05 / sqrt(3).
    assert abs(ratio.mean()) < 4 * 0.05 / np.sqrt(3 * n)
    assert ratio.std() == pytest.approx(0.05 / np.sqrt(3), rel=0.06)
    # Relative noise keeps zeros at zero; camera pixels (white = 1) stay in [0, 1].
    np.testing.assert_array_equal(obs.ir[:, 6], 0.0)
    assert float(obs.camera.max()) <= 1.0 and float(obs.camera.min()) >= 0.95
    # Draws are independent across values of one observation.
    assert np.corrcoef(obs.camera[:, 0], obs.camera[:, 1])[0, 1] < 0.1


def test_gaussian_additive_noise_statistics_and_key_determinism():
    params = w2.make_params(wall_arena(0.9), w2.khepera(), noise_level=0.02)
    cfg = NOISY["gaussian"]
    state = state_at(0.5, 0.5, 0.0)
    f = jax.jit(jax.vmap(lambda k: w2.observe(k, state, params, cfg)))
    obs = f(jax.random.split(jax.random.key(4), 4000))
    grey = np.asarray(obs.camera[:, 30], np.float64)  # clean value 1.0, clipped above
    # Half the draws are clipped to 1; the others follow 1 - 0.02 |z|.
    below = 1.0 - grey[grey < 1.0]
    assert 0.45 < below.size / grey.size < 0.55
    assert below.mean() == pytest.approx(0.02 * np.sqrt(2 / np.pi), rel=0.08)
    again = f(jax.random.split(jax.random.key(4), 4000))
    np.testing.assert_array_equal(obs.camera, again.camera)
    other = f(jax.random.split(jax.random.key(5), 4000))
    assert not np.array_equal(obs.camera, other.camera)
