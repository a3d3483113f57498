"""Rangefinders, bumpers and maze arenas of the 2D world against float64 NumPy references
of Kheperax's laser and bumper rules."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs import world2d as w2
from jaxevo.envs.world2d.arenas import KHEPERAX_STANDARD

CONFIG = w2.WorldConfig(
    ir=False, light=False, ground=False, rangefinder=True, bumpers=True
)


def _params(radius=0.015, range_max=0.2, bumper_range=1e-3):
    robot = w2.kheperax_robot().replace(radius=jnp.float32(radius))
    return w2.make_params(
        w2.kheperax_arena(), robot, range_max=range_max, bumper_range=bumper_range
    )


def ref_lasers(x, y, heading, walls, angles, range_max):
    """Kheperax's laser: distance from the centre to the nearest segment crossed by
    the ray, ``range_max`` if none within range (float64)."""
    out = []
    for a in angles:
        u = np.array([np.cos(heading + a), np.sin(heading + a)])
        best = np.inf
        for x0, y0, x1, y1 in walls:
            e = np.array([x1 - x0, y1 - y0])
            w = np.array([x0 - x, y0 - y])
            den = u[0] * e[1] - u[1] * e[0]
            if abs(den) < 1e-15:
                continue
            t = (w[0] * e[1] - w[1] * e[0]) / den
            s = (w[0] * u[1] - w[1] * u[0]) / den
            if t >= 0 and 0 <= s <= 1:
                best = min(best, t)
        out.append(min(best, range_max))
    return np.array(out)


def ref_bumpers(x, y, heading, walls, radius, margin):
    """Kheperax's bumpers (left: nearest point at 0..90 deg, right: -90..0 deg)."""
    left = right = 0.0
    for x0, y0, x1, y1 in walls:
        e = np.array([x1 - x0, y1 - y0])
        u = np.clip(((x - x0) * e[0] + (y - y0) * e[1]) / (e @ e), 0, 1)
        px, py = x0 + u * e[0], y0 + u * e[1]
        if np.hypot(px - x, py - y) - radius >= margin:
            continue
        a = np.mod(np.arctan2(py - y, px - x) - heading + np.pi, 2 * np.pi) - np.pi
        if 0 <= a < np.pi / 2:
            left = 1.0
        if -np.pi / 2 < a <= 0:
            right = 1.0
    return np.array([left, right])


def _walls(params):
    arena = params.arena
    return np.asarray(arena.walls, np.float64)[np.asarray(arena.wall_mask)]


def test_lasers_match_kheperax_rule_on_random_poses():
    params = _params()
    walls = _walls(params)
    angles = np.asarray(params.robot.range_angles, np.float64)
    rng = np.random.default_rng(0)
    poses = rng.uniform([0.02, 0.02, -np.pi], [0.98, 0.98, np.pi], (200, 3))
    observe = jax.jit(
        jax.vmap(lambda s: w2.observe(jax.random.key(0), s, params, CONFIG))
    )
    state = w2.reset(jax.random.key(0), params, CONFIG)
    states = jax.vmap(lambda p: state.replace(x=p[0], y=p[1], heading=p[2]))(
        jnp.asarray(poses, jnp.float32)
    )
    got = np.asarray(observe(states).range, np.float64)
    want = np.stack([ref_lasers(*p, walls, angles, 0.2) for p in poses])
    # float32 poses and the 15-bit distance packing of nearest_hit: < 1e-5 m here.
    np.testing.assert_allclose(got, want, atol=2e-5, rtol=1e-4)
    assert (want < 0.2).mean() > 0.3 and (want == 0.2).mean() > 0.1  # both cases seen


@pytest.mark.parametrize("margin", [1e-3, 0.01])
def test_bumpers_match_kheperax_rule_near_walls(margin):
    params = _params(bumper_range=margin)
    walls = _walls(params)
    rng = np.random.default_rng(1)
    # Points near the walls: a wall point plus a small offset, random headings.
    k = rng.integers(0, len(walls), 300)
    s = rng.uniform(0, 1, 300)
    pts = walls[k, :2] + s[:, None] * (walls[k, 2:] - walls[k, :2])
    pts += rng.normal(0, 0.015, (300, 2))
    heading = rng.uniform(-np.pi, np.pi, 300)
    fn = jax.jit(
        jax.vmap(
            lambda x, y, h: w2.sensors.bumpers(
                x, y, h, params.arena, params.robot, params.sensors
            )
        )
    )
    got = np.asarray(fn(*(jnp.asarray(v, jnp.float32) for v in (*pts.T, heading))))
    want = np.stack(
        [
            ref_bumpers(px, py, h, walls, 0.015, margin)
            for (px, py), h in zip(pts, heading, strict=True)
        ]
    )
    agree = np.all(got == want, axis=1)
    # float32 vs float64 can flip a reading only at the margin or at +-90 deg.
    assert agree.mean() > 0.98
    assert want[:, 0].sum() > 20 and want[:, 1].sum() > 20 and (want.sum(1) == 0).any()


def test_robot_driving_into_a_wall_on_its_left_front_presses_the_left_bumper():
    params = _params()
    state = w2.reset(jax.random.key(0), params, CONFIG)
    state = state.replace(
        x=jnp.float32(0.5), y=jnp.float32(0.95), heading=jnp.float32(np.pi / 2 - 0.3)
    )
    step = jax.jit(lambda s: w2.step(jax.random.key(0), s, jnp.ones(2), params, CONFIG))
    for _ in range(5):
        state, obs, info = step(state)
    assert bool(info.collided)
    np.testing.assert_array_equal(np.asarray(obs.bumper), [1.0, 0.0])
    # The centre laser (heading) meets the wall y = 1 at (radius / cos 0.3) ahead.
    np.testing.assert_allclose(float(obs.range[1]), 0.015 / np.cos(0.3), atol=1e-4)


def test_disabled_sensors_leave_the_obs_pytree_unchanged():
    params = _params()
    state = w2.reset(jax.random.key(0), params, w2.WorldConfig())
    obs = w2.observe(jax.random.key(0), state, params, w2.WorldConfig())
    assert obs.range is None and obs.bumper is None
    assert len(jax.tree_util.tree_leaves(obs)) == 5


def test_maze_arenas_start_poses_and_goals():
    arena = w2.kheperax_arena()
    walls = np.asarray(arena.walls)
    assert walls.shape == (13, 4)
    np.testing.assert_allclose(walls[:9], np.asarray(KHEPERAX_STANDARD), atol=1e-7)
    params = w2.make_params(arena, w2.kheperax_robot())
    for seed in range(3):
        s = w2.reset(jax.random.key(seed), params, CONFIG)
        np.testing.assert_allclose(
            [float(s.x), float(s.y), float(s.heading)],
            [0.15, 0.15, np.pi / 2],
            atol=1e-6,
        )
    hard = w2.hard_maze_arena()
    assert hard.walls.shape == (11, 4)
    np.testing.assert_allclose(
        np.asarray(hard.bounds), [0.05, 0.05, 2.0, 2.0], atol=1e-6
    )
    # Start bottom left, goal top left (the map's y axis flipped).
    np.testing.assert_allclose(
        np.asarray(hard.start_region)[:2], [0.36, 0.21], atol=1e-6
    )
    np.testing.assert_allclose(w2.maze_goal("hard"), (0.31, 1.85), atol=1e-9)
    for name in ("medium-maze", "trap-maze"):
        assert w2.make_world_arena(name).walls.shape[0] >= 7
    with pytest.raises(ValueError, match="choose hard, medium"):
        w2.maze_goal("nope")
    with pytest.raises(ValueError, match="range_max > 0"):
        w2.sensor_params(range_max=0.0)
