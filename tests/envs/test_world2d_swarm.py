"""Several robots per arena: sensing each other, swept robot-robot collisions, comm.

References are independent float64 NumPy computations of the documented models
(``jaxevo.envs.world2d.swarm``). Tolerances: readings 1e-5 absolute (float32 geometry
over metre-sized arenas, shades quantised to 1/255 as in ``geometry.nearest_hit``),
positions 1e-6 m; contact bookkeeping leaves ``CONTACT_SKIN`` = 1e-5 m.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs import world2d as w2
from jaxevo.envs.world2d import swarm as SW
from jaxevo.envs.world2d.motion import CONTACT_SKIN
from tests.envs.test_world2d_motion import np_clearance

R_EPUCK = 0.035
BIG = w2.make_arena(
    w2.box_walls(0.0, 0.0, 2.0, 2.0),
    bounds=(0.0, 0.0, 2.0, 2.0),
    lights=[[0.0, 0.0]],
    light_on=False,
)
WORLD = w2.make_params(BIG, w2.epuck())
SENSE = w2.SwarmConfig(
    world=w2.WorldConfig(camera=True, camera_pixels=32, ground=False),
    n_robots=3,
    leds=True,
    comm="nearest",
)
MOVE2 = w2.SwarmConfig(world=w2.WorldConfig(ground=False), n_robots=2)


def f_ref(d, d0=0.01, d_max=0.05):
    """The documented IR / light curve, float64."""
    g = (d0 / (d + d0)) ** 2
    g_max = (d0 / (d_max + d0)) ** 2
    return np.clip((g - g_max) / (1 - g_max), 0.0, 1.0)


def q(shade):
    return np.round(np.asarray(shade, np.float64) * 255) / 255


def ray_circle(o, u, c, r):
    """Distance along a unit ray to a circle, inf if missed (float64)."""
    w = np.asarray(c, np.float64) - o
    b = w @ u
    disc = b * b - (w @ w - r * r)
    if disc < 0:
        return np.inf
    t = b - np.sqrt(disc)
    return t if t >= 0 else np.inf


def ray_box(o, u, size=2.0):
    """Distance along a ray from inside the [0, size]^2 box to its walls."""
    ts = []
    for axis in (0, 1):
        if u[axis] > 0:
            ts.append((size - o[axis]) / u[axis])
        elif u[axis] < 0:
            ts.append(-o[axis] / u[axis])
    return min(ts)


def state_of(poses, config, led=None, message=None):
    params = w2.swarm_params(WORLD, config.n_robots)
    s = w2.Swarm(config).reset(jax.random.key(0), params, poses=np.asarray(poses))
    if led is not None:
        s = s.replace(led=jnp.asarray(led, jnp.float32))
    if message is not None:
        s = s.replace(message=jnp.asarray(message, jnp.float32))
    return s


@functools.partial(jax.jit, static_argnames="config")
def observe(state, params, config):
    return SW.observe(jax.random.key(0), state, params, config)


def test_ir_sees_other_robot_circles_like_a_float64_reference_never_itself():
    # Robot 0 faces robot 1 (3 cm gap, front sensors hit it); robot 2 far away.
    poses = [[1.0, 1.0, 0.0], [1.0 + 2 * R_EPUCK + 0.012, 1.004, 0.0], [0.4, 0.4, 1.0]]
    params = w2.swarm_params(WORLD, 3, shade=[0.9, 0.6, 0.3])
    obs = observe(state_of(poses, SENSE), params, SENSE)
    robot = jax.tree_util.tree_map(lambda a: np.asarray(a, np.float64), WORLD.robot)
    expected = np.zeros(8)
    for s in range(8):
        a = poses[0][2] + robot.ir_positions[s]
        o = np.array(poses[0][:2]) + R_EPUCK * np.array([np.cos(a), np.sin(a)])
        d = poses[0][2] + robot.ir_directions[s]
        u = np.array([np.cos(d), np.sin(d)])
        hits = [(ray_box(o, u), 1.0)]
        hits += [
            (ray_circle(o, u, poses[j][:2], R_EPUCK), [0.9, 0.6, 0.3][j])
            for j in (1, 2)
        ]
        t, shade = min(hits)
        expected[s] = q(shade) * f_ref(t)
    assert expected[[0, 7]].min() > 0.02  # the two front sensors see robot 1
    np.testing.assert_allclose(np.asarray(obs.ir[0]), expected, atol=1e-5)
    # Robot 2 is alone (nothing within 5 cm): it never sees its own body.
    np.testing.assert_array_equal(np.asarray(obs.ir[2]), 0.0)


def test_camera_sees_robot_colours_and_lit_leds_like_a_float64_reference():
    poses = [[1.0, 1.0, 0.0], [1.3, 1.02, 2.0], [1.5, 0.9, 0.0]]
    shade, led_colour, led = [0.9, 0.2, 0.7], [1.0, 0.95, 0.05], [1.0, 0.0, 0.5]
    params = w2.swarm_params(WORLD, 3, shade=shade, led_colour=led_colour)
    obs = observe(state_of(poses, SENSE, led=led), params, SENSE)
    fov = float(WORLD.robot.camera_fov)
    expected = []
    for i in range(32):
        a = poses[0][2] + fov * (0.5 - (i + 0.5) / 32)
        u = np.array([np.cos(a), np.sin(a)])
        o = np.array(poses[0][:2])
        hits = [(ray_box(o, u), 1.0)]
        for j in (1, 2):
            seen = (1 - led[j]) * shade[j] + led[j] * led_colour[j]
            hits.append((ray_circle(o, u, poses[j][:2], R_EPUCK), seen))
        expected.append(q(min(hits)[1]))
    expected = np.asarray(expected)
    assert np.sum(np.isclose(expected, q(0.2))) >= 3  # robot 1: body, LED off
    assert np.sum(np.isclose(expected, q(0.375))) >= 3  # robot 2: half-lit
    np.testing.assert_allclose(np.asarray(obs.camera[0]), expected, atol=1e-6)


def test_light_sensors_see_lit_leds_like_a_float64_reference():
    poses = [[1.0, 1.0, 0.3], [1.15, 1.05, 0.0], [0.9, 1.2, 0.0]]
    led = np.array([1.0, 0.8, 0.4])
    params = w2.swarm_params(WORLD, 3, led_intensity=0.7)
    obs = observe(state_of(poses, SENSE, led=led), params, SENSE)
    robot = jax.tree_util.tree_map(lambda a: np.asarray(a, np.float64), WORLD.robot)
    expected = np.zeros(8)
    for s in range(8):
        a = poses[0][2] + robot.light_positions[s]
        p = np.array(poses[0][:2]) + R_EPUCK * np.array([np.cos(a), np.sin(a)])
        d = poses[0][2] + robot.light_directions[s]
        u = np.array([np.cos(d), np.sin(d)])
        for j in (1, 2):  # robot 0's own LED is lit too: never seen
            v = np.array(poses[j][:2]) - p
            dist = np.linalg.norm(v)
            expected[s] += 0.7 * led[j] * max(v @ u / dist, 0.0) * f_ref(dist, 0.1, 1.0)
    expected = np.clip(expected, 0, 1)
    assert expected.max() > 0.05
    np.testing.assert_allclose(np.asarray(obs.light[0]), expected, atol=1e-5)


@pytest.mark.parametrize("mode", ["nearest", "mean"])
def test_comm_reads_nearest_or_mean_in_range_one_step_late(mode):
    config = w2.SwarmConfig(
        world=w2.WorldConfig(ir=False, light=False, ground=False),
        n_robots=4,
        comm=mode,
        comm_channels=2,
    )
    swarm = w2.Swarm(config)
    poses = np.array([[0.5, 0.5, 0], [0.62, 0.5, 0], [0.5, 0.75, 0], [1.5, 1.5, 0]])
    params = w2.swarm_params(WORLD, 4, comm_range=0.3)
    state = swarm.reset(jax.random.key(0), params, poses=poses)
    msg = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]], np.float32)
    still = jnp.zeros((4, 2))
    state, obs, _ = jax.jit(swarm.step)(
        jax.random.key(1), state, still, params, None, msg
    )
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    for i in range(4):
        near = np.flatnonzero(d[i] <= 0.3)
        if near.size == 0:
            want = np.zeros(2)
        elif mode == "nearest":
            want = msg[near[np.argmin(d[i, near])]]
        else:
            want = msg[near].mean(0)
        np.testing.assert_allclose(np.asarray(obs.comm[i]), want, atol=1e-6)
        assert float(obs.comm_heard[i]) == float(near.size > 0)
    # A message stored by advance at step t is what the observe after it (the
    # inputs of step t + 1) reads; the observe before it still read the old one.
    before = jax.jit(swarm.observe)(jax.random.key(2), state, params)
    state2, _ = jax.jit(swarm.advance)(state, still, params, None, 1.0 - msg)
    after = jax.jit(swarm.observe)(jax.random.key(2), state2, params)
    assert not np.allclose(before.comm[0], after.comm[0])
    assert float(obs.comm_heard[3]) == 0.0


def _drive(config, params, poses, commands, n_steps):
    swarm = w2.Swarm(config)
    state = swarm.reset(jax.random.key(0), params, poses=jnp.asarray(poses))

    def body(s, _):
        s, info = swarm.advance(s, commands, params)
        return s, info

    return jax.lax.scan(body, state, None, length=n_steps)


drive = jax.jit(_drive, static_argnames=("config", "n_steps"))


def test_head_on_robots_stop_touching_at_the_analytic_contact():
    params = w2.swarm_params(WORLD, 2)
    poses = [[0.8, 1.0, 0.0], [1.2, 1.0, np.pi]]
    final, info = drive(MOVE2, params, poses, jnp.ones((2, 2)), 40)
    x = np.asarray(final.x, np.float64)
    # Each robot moves v dt = 12.9 mm a step; they meet at x = 1 +- r, each backing
    # off half the skin along the relative motion (2 v dt).
    np.testing.assert_allclose(
        x, [1 - R_EPUCK - CONTACT_SKIN / 2, 1 + R_EPUCK + CONTACT_SKIN / 2], atol=1e-6
    )
    np.testing.assert_allclose(np.asarray(final.y), 1.0, atol=1e-6)
    hit = np.asarray(info.robot_collided)
    first = int(np.argmax(hit[:, 0]))
    # Contact in step n+1 where 0.2 - (n+1) * 0.0129 < r (analytic: n = 12).
    assert first == int(np.floor((0.2 - R_EPUCK) / 0.0129))
    assert hit[first:].all() and not hit[:first].any()
    assert not np.asarray(info.collided).any()


def test_glancing_contact_and_near_miss():
    params = w2.swarm_params(WORLD, 2)
    cmd = jnp.ones((2, 2))
    for offset, touches in ((1.9 * R_EPUCK, True), (2.05 * R_EPUCK, False)):
        poses = [[0.7, 1.0, 0.0], [1.3, 1.0 + offset, np.pi]]
        final, info = drive(MOVE2, params, poses, cmd, 40)
        pose = np.asarray(info.pose, np.float64)
        gap = np.hypot(*(pose[:, 0, :2] - pose[:, 1, :2]).T)
        assert gap.min() >= 2 * R_EPUCK - 1e-6
        assert np.asarray(info.robot_collided).any() == touches
        if not touches:  # passed each other freely: the full 40 x 12.9 mm each
            np.testing.assert_allclose(
                np.asarray(final.x), [0.7 + 40 * 0.0129, 1.3 - 40 * 0.0129], atol=1e-4
            )


def test_fast_robots_never_tunnel_through_each_other():
    fast = w2.make_params(BIG, w2.epuck(max_speed=2.0))  # 0.2 m a step > 4 r
    params = w2.swarm_params(fast, 2)
    poses = [[0.75, 1.0, 0.0], [1.25, 1.0, np.pi]]
    final, info = drive(MOVE2, params, poses, jnp.ones((2, 2)), 5)
    x = np.asarray(final.x)
    assert x[0] < x[1] and x[1] - x[0] >= 2 * R_EPUCK - 1e-6
    assert np.asarray(info.robot_collided).any()


def test_32_robots_packed_in_a_small_arena_never_overlap_and_stay_finite():
    k, n_steps = 32, 150
    small = w2.make_arena(
        w2.box_walls(0.0, 0.0, 0.6, 0.6),
        cylinders=[[0.3, 0.3, 0.04]],
        bounds=(0.0, 0.0, 0.6, 0.6),
        start_region=(0.04, 0.04, 0.56, 0.56),
    )
    params = w2.swarm_params(w2.make_params(small, w2.epuck(max_speed=0.5)), k)
    config = w2.SwarmConfig(world=w2.WorldConfig(ground=False, light=False), n_robots=k)
    swarm = w2.Swarm(config)

    @jax.jit
    def run(key):
        k_reset, k_cmd = jax.random.split(key)
        state = swarm.reset(k_reset, params)

        def body(s, kk):
            cmd = jax.random.uniform(kk, (k, 2), minval=-1.0, maxval=1.0)
            cmd = jnp.where(jax.random.uniform(kk, (k, 1)) < 0.5, 1.0, cmd)
            obs = swarm.observe(kk, s, params)
            s, info = swarm.advance(s, cmd, params)
            return s, (info.pose, obs.ir, info.robot_collided)

        return state, jax.lax.scan(body, state, jax.random.split(k_cmd, n_steps))

    start, (_, (pose, ir, bumped)) = run(jax.random.key(5))
    pose = np.concatenate([np.asarray(start.pose)[None], np.asarray(pose)])
    assert np.all(np.isfinite(pose)) and np.all(np.isfinite(np.asarray(ir)))
    xy = pose[..., :2].astype(np.float64)
    d = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
    d[:, np.arange(k), np.arange(k)] = np.inf
    assert d.min() >= 2 * R_EPUCK - 1e-6
    gap = np_clearance(xy[..., 0], xy[..., 1], small)
    assert gap.min() >= R_EPUCK - 1e-6
    assert np.asarray(bumped).mean() > 0.1  # crowded: they really do bump
    assert np.asarray(ir).max() > 0.5


def test_k1_swarm_is_the_single_robot_world_bit_for_bit():
    config = w2.WorldConfig(noise="uniform", light=False)
    world, swarm = w2.World(config), w2.Swarm(w2.SwarmConfig(world=config))
    params = w2.make_params(w2.foraging_arena(), w2.epuck())
    sparams = w2.swarm_params(params, 1)
    key = jax.random.key(9)
    commands = jax.random.uniform(key, (15, 2), minval=-1, maxval=1)
    final, (obs, info) = jax.jit(world.rollout)(key, params, commands)
    s_final, (s_obs, s_info) = jax.jit(swarm.rollout)(key, sparams, commands[:, None])
    np.testing.assert_array_equal(np.asarray(s_final.pose[0]), np.asarray(final.pose))
    for name in ("ir", "ground"):
        np.testing.assert_array_equal(getattr(s_obs, name)[:, 0], getattr(obs, name))
    np.testing.assert_array_equal(s_info.pose[:, 0], info.pose)
    np.testing.assert_array_equal(s_info.collided[:, 0], info.collided)


def test_vmap_over_arenas_equals_one_by_one_and_same_key_same_result():
    config = w2.SwarmConfig(
        world=w2.WorldConfig(noise="uniform", ground=False, light=False),
        n_robots=4,
        comm="mean",
    )
    swarm = w2.Swarm(config)
    arenas = w2.stack_arenas(
        [
            w2.ens3_arena(0),
            w2.make_arena(w2.box_walls(0, 0, 0.8, 0.5)),
            w2.make_arena(w2.box_walls(0, 0, 0.6, 0.6), cylinders=[[0.3, 0.3, 0.05]]),
        ]
    )
    params = w2.swarm_params(w2.make_params(arenas, w2.khepera()), 4)

    def one(key, arena):
        p = params.replace(world=params.world.replace(arena=arena))
        commands = jnp.tile(jnp.array([[1.0, 0.7]]), (15, 4, 1))
        _, (obs, info) = swarm.rollout(key, p, commands)
        return obs.ir, info.pose

    keys = jax.random.split(jax.random.key(4), 3)
    ir, pose = jax.jit(jax.vmap(one))(keys, arenas)
    assert ir.shape == (3, 15, 4, 8) and pose.shape == (3, 15, 4, 3)
    ir_again, pose_again = jax.jit(jax.vmap(one))(keys, arenas)
    np.testing.assert_array_equal(pose, pose_again)
    np.testing.assert_array_equal(ir, ir_again)
    arena1 = jax.tree_util.tree_map(lambda a: a[1], arenas)
    ir1, pose1 = jax.jit(one)(keys[1], arena1)
    np.testing.assert_allclose(pose1, pose[1], atol=1e-6)
    np.testing.assert_allclose(ir1, ir[1], atol=1e-5)
    _, pose_other = jax.jit(one)(jax.random.key(77), arena1)
    assert not np.allclose(pose_other, pose1)


def test_table_ir_model_sees_robots():
    config = w2.SwarmConfig(world=w2.WorldConfig(ir_model="table"), n_robots=2)
    poses = [[1.0, 1.0, 0.0], [1.0 + 2 * R_EPUCK + 0.01, 1.0, 0.0]]
    params = w2.swarm_params(WORLD, 2)
    obs = observe(state_of(poses, config), params, config)
    assert float(obs.ir[0, 0]) > 0.02 and float(obs.ir[0, 0]) == float(obs.ir[0, 7])
    far = observe(state_of([[1.0, 1.0, 0.0], [1.5, 1.0, 0.0]], config), params, config)
    np.testing.assert_array_equal(np.asarray(far.ir), 0.0)


def test_bad_input_raises_one_line_value_errors():
    def one_line(match, fn, *args, **kwargs):
        with pytest.raises(ValueError, match=match) as err:
            fn(*args, **kwargs)
        assert "\n" not in str(err.value)

    one_line("n_robots=0", w2.SwarmConfig, n_robots=0)
    one_line("n_robots=0", w2.swarm_params, WORLD, 0)
    one_line("comm_range", w2.swarm_params, WORLD, 2, comm_range=-0.1)
    one_line("comm=", w2.SwarmConfig, comm="loud")
    one_line("shade", w2.swarm_params, WORLD, 2, shade=[0.5, 1.5])
    tiny = w2.make_params(
        w2.make_arena(
            w2.box_walls(0, 0, 0.3, 0.3), start_region=(0.05, 0.05, 0.25, 0.25)
        ),
        w2.epuck(),
    )
    one_line("holds at most 12 robots", w2.swarm_params, tiny, 13)
    w2.swarm_params(tiny, 12)
    params = w2.swarm_params(WORLD, 2)
    swarm = w2.Swarm(MOVE2)
    one_line(
        "overlap",
        swarm.reset,
        jax.random.key(0),
        params,
        poses=[[1.0, 1.0, 0.0], [1.05, 1.0, 0.0]],
    )
    one_line(
        "wall",
        swarm.reset,
        jax.random.key(0),
        params,
        poses=[[0.01, 1.0, 0.0], [1.5, 1.0, 0.0]],
    )
    one_line("n_robots=2", swarm.reset, jax.random.key(0), w2.swarm_params(WORLD, 3))
    state = swarm.reset(jax.random.key(0), params)
    one_line(r"\(2, 2\)", swarm.advance, state, jnp.ones((3, 2)), params)
