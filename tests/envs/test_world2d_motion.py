"""Kinematics and collisions of the 2D world against float64 closed forms.

Straight runs and spins are compared with v * t and omega * t at 1e-5 m / 1e-5 rad;
arcs with the circle the closed form gives; "no penetration" means the distance from
the centre to every wall / cylinder surface, measured by an independent float64
routine, never drops below radius - 1e-6 m.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs import world2d as w2

KHEPERA = w2.khepera()
R = 0.0275
V_MAX = 0.08
DT = 0.1
L = 0.053


def np_clearance(x, y, arena):
    """float64 distance from points to the nearest wall / cylinder surface.

    Unbatched arena: points of any shape. Batched arena (B, ...): points (B, T).
    """
    a = jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), arena)
    x = np.asarray(x, np.float64)[..., None]
    y = np.asarray(y, np.float64)[..., None]
    batched = a.walls.ndim == 3

    def col(v):  # element axis last, broadcast against the points' axes
        return v[:, None, :] if batched else v

    ax, ay, bx, by = (col(a.walls[..., i]) for i in range(4))
    ex, ey = bx - ax, by - ay
    u = np.clip(
        ((x - ax) * ex + (y - ay) * ey) / np.maximum(ex**2 + ey**2, 1e-30), 0, 1
    )
    dw = np.where(col(a.wall_mask), np.hypot(x - ax - u * ex, y - ay - u * ey), np.inf)
    cx, cy, cr = (col(a.cylinders[..., i]) for i in range(3))
    dc = np.where(col(a.cylinder_mask), np.hypot(x - cx, y - cy) - cr, np.inf)
    return np.minimum(dw.min(-1), dc.min(-1))


def state_at(x, y, heading):
    return w2.WorldState(
        x=jnp.float32(x),
        y=jnp.float32(y),
        heading=jnp.float32(heading),
        light_on=jnp.ones((1,), bool),
        t=jnp.int32(0),
        collided=jnp.bool_(False),
        n_collisions=jnp.int32(0),
    )


MOTION_ONLY = w2.WorldConfig(ir=False, light=False, ground=False)
LINE = w2.WorldConfig(ir=False, light=False, ground=False, line_motion=True)


@functools.partial(jax.jit, static_argnames=("config", "n_steps"))
def drive(state, command, params, config=MOTION_ONLY, n_steps=50):
    """Hold one command (2,) for n_steps; returns poses (n_steps, 3), collided flags."""

    def body(s, k):
        s, _, info = w2.step(k, s, command, params, config)
        return s, (info.pose, info.collided)

    keys = jax.random.split(jax.random.key(0), n_steps)
    _, (poses, hits) = jax.lax.scan(body, state, keys)
    return poses, hits


# Hand-built arenas share one padded shape, so ``drive`` compiles once per config.
arena_of = functools.partial(w2.make_arena, max_walls=5, max_cylinders=1)
EMPTY = w2.make_params(arena_of(w2.box_walls(-10.0, -10.0, 10.0, 10.0)), KHEPERA)


@pytest.mark.parametrize("fraction", [1.0, 0.5, -0.75])
@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
def test_equal_wheel_speeds_drive_a_straight_line_of_v_t(fraction, heading):
    poses, hits = drive(state_at(0.1, -0.2, heading), jnp.full(2, fraction), EMPTY)
    poses = np.asarray(poses, np.float64)
    n = np.arange(1, 51)
    dist = fraction * V_MAX * DT * n
    np.testing.assert_allclose(poses[:, 0], 0.1 + dist * np.cos(heading), atol=1e-5)
    np.testing.assert_allclose(poses[:, 1], -0.2 + dist * np.sin(heading), atol=1e-5)
    np.testing.assert_allclose(poses[:, 2], heading, atol=1e-6)
    assert not np.any(hits)


def test_opposite_wheel_speeds_spin_in_place():
    poses, _ = drive(state_at(0.3, 0.4, 0.0), jnp.array([-1.0, 1.0]), EMPTY)
    poses = np.asarray(poses, np.float64)
    np.testing.assert_allclose(poses[:, :2], [[0.3, 0.4]] * 50, atol=1e-6)
    omega = 2 * V_MAX / L
    expected = np.angle(np.exp(1j * omega * DT * np.arange(1, 51)))
    np.testing.assert_allclose(
        np.angle(np.exp(1j * poses[:, 2] - 1j * expected)), 0, atol=2e-5
    )


@pytest.mark.parametrize("command", [(1.0, 0.5), (0.2, -0.6), (-1.0, -0.9)])
def test_unequal_speeds_follow_the_exact_circle(command):
    vl, vr = command[0] * V_MAX, command[1] * V_MAX
    v, omega = 0.5 * (vl + vr), (vr - vl) / L
    x0, y0, h0 = 0.2, 0.1, 0.4
    poses, _ = drive(state_at(x0, y0, h0), jnp.array(command), EMPTY)
    t = DT * np.arange(1, 51)
    h = h0 + omega * t
    radius = v / omega
    x = x0 + radius * (np.sin(h) - np.sin(h0))
    y = y0 - radius * (np.cos(h) - np.cos(h0))
    poses = np.asarray(poses, np.float64)
    np.testing.assert_allclose(poses[:, 0], x, atol=2e-5)
    np.testing.assert_allclose(poses[:, 1], y, atol=2e-5)
    np.testing.assert_allclose(np.cos(poses[:, 2]), np.cos(h), atol=2e-5)
    assert np.all(np.abs(poses[:, 2]) <= np.pi)


def test_non_finite_commands_count_as_zero_and_are_clipped():
    poses, _ = drive(state_at(0.0, 0.0, 0.0), jnp.array([jnp.nan, jnp.nan]), EMPTY)
    np.testing.assert_array_equal(poses[-1], [0.0, 0.0, 0.0])
    poses, _ = drive(state_at(0.0, 0.0, 0.0), jnp.array([jnp.inf, 7.0]), EMPTY)
    np.testing.assert_allclose(poses[-1], [50 * V_MAX * DT, 0.0, 0.0], atol=1e-5)


def test_line_motion_keeps_heading_and_uses_the_mean_command():
    poses, _ = drive(state_at(0.0, 0.0, 0.3), jnp.array([1.0, 0.2]), EMPTY, LINE)
    poses = np.asarray(poses, np.float64)
    dist = 0.6 * V_MAX * DT * np.arange(1, 51)
    np.testing.assert_allclose(poses[:, 2], 0.3, atol=0)
    np.testing.assert_allclose(poses[:, 0], dist * np.cos(0.3), atol=1e-5)
    np.testing.assert_allclose(poses[:, 1], dist * np.sin(0.3), atol=1e-5)
    poses, _ = drive(state_at(0.0, 0.0, 0.3), jnp.array([0.7, -0.7]), EMPTY, LINE)
    np.testing.assert_allclose(poses[-1], [0.0, 0.0, 0.3], atol=1e-7)


# ---------------------------------------------------------------- collisions


BOX = arena_of(
    w2.box_walls(0.0, 0.0, 1.0, 1.0) + [[0.5, 0.2, 0.8, 0.5]],  # one 45-degree wall
    cylinders=[[0.3, 0.7, 0.04]],
    bounds=(0.0, 0.0, 1.0, 1.0),
)


@functools.partial(jax.jit, static_argnames="n_steps")
def drive_many(states, commands, params, n_steps=60):
    """vmapped ``drive`` with per-robot constant commands."""
    return jax.vmap(lambda s, c: drive(s, c, params, n_steps=n_steps))(states, commands)


def _fan_of_robots(targets, n_angles=24, dist=0.15):
    """Robots placed around each target point, facing it."""
    xs, ys, hs = [], [], []
    for tx, ty in targets:
        for a in np.linspace(-np.pi, np.pi, n_angles, endpoint=False):
            xs.append(tx + dist * np.cos(a))
            ys.append(ty + dist * np.sin(a))
            hs.append(a + np.pi)
    return jax.vmap(state_at)(jnp.array(xs), jnp.array(ys), jnp.array(hs))


@pytest.mark.parametrize("max_speed", [0.08, 0.5, 5.0])
def test_full_speed_into_walls_and_cylinders_never_penetrates(max_speed):
    # At 5 m/s a step moves 0.5 m, 18 body radii: sub-stepping would tunnel.
    targets = [(0.3, 0.7), (0.65, 0.35), (0.5, 0.05), (0.95, 0.6), (0.03, 0.03)]
    states = _fan_of_robots(targets)
    xs, ys = np.asarray(states.x), np.asarray(states.y)
    inside = (xs > 0) & (xs < 1) & (ys > 0) & (ys < 1)
    free = (np_clearance(xs, ys, BOX) >= R) & inside
    params = w2.make_params(BOX, KHEPERA.replace(max_speed=jnp.float32(max_speed)))
    commands = jnp.ones((states.x.shape[0], 2))
    poses, hits = drive_many(states, commands, params)
    poses = np.asarray(poses)[free]
    gap = np_clearance(poses[..., 0], poses[..., 1], BOX)
    assert gap.min() >= R - 1e-6
    assert np.asarray(hits)[free].any(axis=1).mean() > 0.9  # nearly every robot hits
    # Nobody crossed to the other side of a wall: all stay inside the box.
    assert np.all((poses[..., :2] > 0) & (poses[..., :2] < 1))


def test_random_commands_in_random_arenas_never_penetrate():
    keys = jax.random.split(jax.random.key(11), 64)
    arenas = jax.vmap(w2.random_arena)(keys)
    params = jax.vmap(lambda a: w2.make_params(a, KHEPERA.replace(max_speed=0.3)))(
        arenas
    )

    @jax.jit
    def run(keys, params):
        def one(k, p):
            k_reset, k_cmd = jax.random.split(k)
            s0 = w2.reset(k_reset, p, MOTION_ONLY)
            commands = jax.random.uniform(k_cmd, (100, 2), minval=-1.0, maxval=1.0)
            commands = jnp.repeat(commands[::10], 10, axis=0)  # hold each 1 s

            def body(s, c):
                s, _, info = w2.step(k, s, c, p, MOTION_ONLY)
                return s, info

            _, info = jax.lax.scan(body, s0, commands)
            return s0, info

        return jax.vmap(one)(keys, params)

    s0, info = run(jax.random.split(jax.random.key(12), 64), params)
    start_gap = np_clearance(s0.x[:, None], s0.y[:, None], arenas)
    assert start_gap.min() >= R
    gap = np_clearance(info.pose[..., 0], info.pose[..., 1], arenas)
    assert gap.min() >= R - 1e-6
    assert np.asarray(info.collided).any()
    assert np.isfinite(np.asarray(info.pose)).all()


def test_collided_flag_and_stop_at_contact():
    arena = arena_of([[0.6, 0.0, 0.6, 1.0]], bounds=(0, 0, 1, 1))
    params = w2.make_params(arena, KHEPERA)
    poses, hits = drive(state_at(0.5, 0.5, 0.0), jnp.ones(2), params)
    poses, hits = np.asarray(poses), np.asarray(hits)
    # Free until the body reaches x = 0.6 - R, then blocked at contact.
    first_hit = int(np.argmax(hits))
    assert first_hit == int(np.ceil((0.6 - R - 0.5) / (V_MAX * DT))) - 1
    assert not hits[:first_hit].any() and hits[first_hit:].all()
    np.testing.assert_allclose(poses[first_hit:, 0], 0.6 - R, atol=2e-5)
    # Backing away is free again.
    back, hits = drive(state_at(float(poses[-1, 0]), 0.5, 0.0), -jnp.ones(2), params)
    assert not np.asarray(hits).any()
    assert float(back[-1, 0]) < float(poses[-1, 0])


def test_sliding_along_a_wall_is_free_when_tangent():
    arena = arena_of([[0.0, 0.5, 1.0, 0.5]], bounds=(0, 0, 1, 1))
    params = w2.make_params(arena, KHEPERA)
    start = state_at(0.2, 0.5 - R - 1e-5, 0.0)  # touching the wall from below
    poses, hits = drive(start, jnp.ones(2), params)
    assert not np.asarray(hits).any()
    np.testing.assert_allclose(poses[-1, 0], 0.2 + 50 * V_MAX * DT, atol=1e-5)
