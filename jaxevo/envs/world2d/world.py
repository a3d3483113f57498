"""The world's pure functions: ``reset``, ``observe``, ``step``, and the ``World`` wrapper.

The environment contract, per robot (vmap for a population):

    state                = reset(key, params, config)
    state, obs, info     = step(key, state, wheel_command, params, config)

``wheel_command`` is (2,) in [-1, 1]: the left and right wheel speeds as fractions of
``robot.max_speed`` (forward positive; clipped, NaN counts as 0). With
``config.line_motion`` (paper 002's reinforcement-learning task) both wheels get the
mean of the two values and the heading never changes. ``World(config)`` binds the static
config so the key-first shapes ``world.reset(key, params)`` /
``world.step(key, state, action, params)`` hold. The functions are jitted (config
static), so eager calls are fast too; inside a caller's jit they simply inline.

A step moves the robot (``advance``, through ``motion.move``), then reads the sensors at
the new pose (``observe``); the only randomness is the sensor noise, drawn from ``key``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.envs.world2d import sensors as S
from jaxevo.envs.world2d.geometry import clearance
from jaxevo.envs.world2d.motion import move, wheel_speeds
from jaxevo.envs.world2d.params import (
    Arena,
    Obs,
    Robot,
    SensorParams,
    StepInfo,
    WorldConfig,
    WorldParams,
    WorldState,
    _f32,
)
from jaxevo.envs.world2d.robots import khepera

START_MARGIN = 1e-3  # m of free space a start pose needs around the body
DEFAULT_CONFIG = WorldConfig()


def sensor_params(
    *,
    ir_range: float = 0.05,
    ir_d0: float = 0.01,
    ir_aperture: float = float(np.deg2rad(15.0)),
    ir_table: jax.Array | None = None,
    light_range: float = 1.0,
    light_d0: float = 0.1,
    camera_range: float = 10.0,
    camera_background: float = 0.0,
    noise_level: float = 0.05,
    range_max: float = 0.2,
    bumper_range: float = 1e-3,
) -> SensorParams:
    """Sensor numbers with the defaults documented in ``sensors`` (5 cm IR range)."""
    if ir_range <= 0 or ir_d0 <= 0 or light_range <= 0 or light_d0 <= 0:
        raise ValueError("sensor_params: ranges and d0 softness values must be > 0")
    if not (range_max > 0 and bumper_range >= 0):
        raise ValueError(
            f"sensor_params: need range_max > 0 and bumper_range >= 0, got "
            f"{range_max}, {bumper_range}"
        )
    table = S.make_ir_table(ir_range, ir_d0) if ir_table is None else ir_table
    table = jnp.asarray(table, jnp.float32)
    if table.ndim != 2 or min(table.shape) < 2:
        raise ValueError(
            f"ir_table: expected (n_dist>=2, n_angle>=2), got {table.shape}"
        )
    return SensorParams(
        ir_range=_f32(ir_range),
        ir_d0=_f32(ir_d0),
        ir_aperture=_f32(ir_aperture),
        ir_table=table,
        light_range=_f32(light_range),
        light_d0=_f32(light_d0),
        camera_range=_f32(camera_range),
        camera_background=_f32(camera_background),
        noise_level=_f32(noise_level),
        range_max=_f32(range_max),
        bumper_range=_f32(bumper_range),
    )


def make_params(
    arena: Arena, robot: Robot | None = None, **sensor_overrides
) -> WorldParams:
    """``WorldParams`` of an arena, a robot (default Khepera) and sensor overrides."""
    return WorldParams(
        arena=arena,
        robot=khepera() if robot is None else robot,
        sensors=sensor_params(**sensor_overrides),
    )


@functools.partial(jax.jit, static_argnames="config")
def reset(key: jax.Array, params: WorldParams, config: WorldConfig = DEFAULT_CONFIG):
    """Initial state: a free pose in ``arena.start_region``, heading uniform in
    ``arena.start_heading``, lights as ``arena.light_on``.

    ``config.reset_tries`` candidate positions are drawn; the first whose body is clear
    of every wall and cylinder is used (the first candidate if none is).
    """
    arena, robot = params.arena, params.robot
    k_x, k_y, k_h = jax.random.split(key, 3)
    n = config.reset_tries
    x0, y0, x1, y1 = (arena.start_region[i] for i in range(4))
    xs = x0 + jax.random.uniform(k_x, (n,)) * (x1 - x0)
    ys = y0 + jax.random.uniform(k_y, (n,)) * (y1 - y0)
    free = clearance(xs, ys, arena) >= robot.radius + START_MARGIN
    pick = jnp.arange(n) == jnp.argmax(free)
    h0, h1 = arena.start_heading[0], arena.start_heading[1]
    heading = h0 + jax.random.uniform(k_h, ()) * (h1 - h0)
    return WorldState(
        x=jnp.sum(jnp.where(pick, xs, 0.0)),
        y=jnp.sum(jnp.where(pick, ys, 0.0)),
        heading=heading,
        light_on=arena.light_on & arena.light_mask,
        t=jnp.zeros((), jnp.int32),
        collided=jnp.zeros((), bool),
        n_collisions=jnp.zeros((), jnp.int32),
    )


@functools.partial(jax.jit, static_argnames="config")
def observe(
    key: jax.Array,
    state: WorldState,
    params: WorldParams,
    config: WorldConfig = DEFAULT_CONFIG,
) -> Obs:
    """Sensor readings at the state's pose (only those the config enables)."""
    return observe_pose(
        key, state.x, state.y, state.heading, state.light_on, params, config
    )


def observe_pose(
    key: jax.Array,
    x: jax.Array,
    y: jax.Array,
    h: jax.Array,
    light_on: jax.Array,
    params: WorldParams,
    config: WorldConfig,
    *,
    bodies=None,
    camera_bodies=None,
    leds=None,
) -> Obs:
    """``observe`` at a pose, with optional other robots (the swarm's sensing).

    Args:
        bodies: other robots for the IR, ``(circles (M, 3), shade (M,), mask (M,))``.
        camera_bodies: the same circles with the shade the camera sees.
        leds: other robots' LEDs for the light sensors, ``(xy (M, 2), intensity (M,))``.
        All None: the single-robot world's readings, traced as before.
    """
    arena, robot, sp = params.arena, params.robot, params.sensors
    empty = jnp.zeros((0,), jnp.float32)
    if not config.ir:
        ir = empty
    elif config.ir_model == "ray":
        ir, _ = S.ir_ray(
            x, y, h, arena, robot, sp, config.ir_rays, config.unroll_max, bodies
        )
    else:
        ir = S.ir_table(x, y, h, arena, robot, sp, bodies)
    light = (
        S.ambient_light(
            x, y, h, light_on, arena, robot, sp, config.light_occlusion, leds
        )
        if config.light
        else empty
    )
    floor = S.ground(x, y, h, arena, robot) if config.ground else empty
    if config.camera:
        pixels, sectors = S.camera(
            x,
            y,
            h,
            arena,
            robot,
            sp,
            config.camera_pixels,
            config.camera_sectors,
            config.unroll_max,
            camera_bodies,
        )
    else:
        pixels, sectors = empty, empty
    parts = [ir, light, floor, pixels, sectors]
    # Disabled rangefinders / bumpers are None (no leaf): the Obs pytree of the
    # other sensors is unchanged.
    ranges = (
        S.rangefinder(x, y, h, arena, robot, sp, config.unroll_max)
        if config.rangefinder
        else None
    )
    bumper = S.bumpers(x, y, h, arena, robot, sp) if config.bumpers else None
    if config.noise != "none":
        # One draw for every value (cheaper to compile and run than one per sensor).
        noisy = S.add_noise(
            key, jnp.concatenate(parts), sp.noise_level, config.noise, config.noise_mode
        )
        splits = np.cumsum([p.shape[0] for p in parts])[:-1].tolist()
        parts = jnp.split(noisy, splits)
    return Obs(*parts, ranges, bumper)


@functools.partial(jax.jit, static_argnames="config")
def advance(
    state: WorldState,
    wheel_command: jax.Array,
    params: WorldParams,
    config: WorldConfig = DEFAULT_CONFIG,
):
    """Move the robot one control period without reading the sensors: ``(state, info)``.

    ``step`` is ``advance`` followed by ``observe`` at the new pose. A rollout that reads
    the sensors at the top of its loop body (``observe`` then ``advance``) traces and
    compiles the sensor code once instead of twice (once before the loop, once in it),
    and never makes the final read no step would use.
    """
    if jnp.shape(wheel_command) != (2,):
        raise ValueError(
            f"wheel_command: expected shape (2,) (left, right in [-1, 1]), got "
            f"{jnp.shape(wheel_command)}; vmap over robots for a population"
        )
    arena, robot = params.arena, params.robot
    speeds = wheel_speeds(wheel_command, robot.max_speed, config.line_motion)
    x, y, heading, collided, displacement = move(
        state.x,
        state.y,
        state.heading,
        speeds,
        robot,
        arena,
        config.line_motion,
        config.unroll_max,
    )
    new_state = state.replace(
        x=x,
        y=y,
        heading=heading,
        t=state.t + 1,
        collided=collided,
        n_collisions=state.n_collisions + collided.astype(jnp.int32),
    )
    floor, in_rect, in_circle = S.floor_at(x, y, arena)
    info = StepInfo(
        collided=collided,
        pose=new_state.pose,
        wheel_speed=speeds,
        displacement=displacement,
        floor=floor,
        in_circle_zone=in_circle,
        in_rect_zone=in_rect,
    )
    return new_state, info


@functools.partial(jax.jit, static_argnames="config")
def step(
    key: jax.Array,
    state: WorldState,
    wheel_command: jax.Array,
    params: WorldParams,
    config: WorldConfig = DEFAULT_CONFIG,
):
    """Advance one control period; returns ``(state, obs, info)`` at the new pose."""
    new_state, info = advance(state, wheel_command, params, config)
    return new_state, observe(key, new_state, params, config), info


@functools.partial(jax.jit, static_argnames="config")
def sensor_rays(
    state: WorldState, params: WorldParams, config: WorldConfig = DEFAULT_CONFIG
):
    """Segments (n, 4) x0, y0, x1, y1 of the IR rays (to the hit or the IR range), of
    the camera pixel rays (to the hit or the camera range) and of the rangefinder rays
    (to the hit or ``range_max``), for drawing."""
    arena, robot, sp = params.arena, params.robot, params.sensors
    px, py, ux, uy = S.ir_ray_geometry(
        state.x, state.y, state.heading, robot, sp, config.ir_rays
    )
    _, t = S.ir_ray(state.x, state.y, state.heading, arena, robot, sp, config.ir_rays)
    t = jnp.minimum(t, sp.ir_range)
    ir = jnp.stack([px, py, px + t * ux, py + t * uy], axis=-1)
    angles = state.heading + S.camera_angles(robot.camera_fov, config.camera_pixels)
    n = config.camera_pixels
    ox, oy = jnp.full((n,), state.x), jnp.full((n,), state.y)
    cx, cy = jnp.cos(angles), jnp.sin(angles)
    tc, _ = S.cast_rays(ox, oy, cx, cy, arena)
    tc = jnp.minimum(tc, sp.camera_range)
    cam = jnp.stack([ox, oy, ox + tc * cx, oy + tc * cy], axis=-1)
    d = S.rangefinder(state.x, state.y, state.heading, arena, robot, sp)
    angles = state.heading + robot.range_angles
    n = robot.range_angles.shape[0]
    ox, oy = jnp.full((n,), state.x), jnp.full((n,), state.y)
    rng = jnp.stack(
        [ox, oy, ox + d * jnp.cos(angles), oy + d * jnp.sin(angles)], axis=-1
    )
    return {"ir": ir, "camera": cam, "range": rng}


@dataclass(frozen=True)
class World:
    """The world with its static config bound: key-first ``reset`` / ``step``."""

    config: WorldConfig = field(default_factory=WorldConfig)

    def reset(self, key: jax.Array, params: WorldParams) -> WorldState:
        """Initial state (see ``world2d.reset``)."""
        return reset(key, params, self.config)

    def step(self, key, state: WorldState, wheel_command, params: WorldParams):
        """One control period: ``(state, obs, info)`` (see ``world2d.step``)."""
        return step(key, state, wheel_command, params, self.config)

    def observe(self, key, state: WorldState, params: WorldParams) -> Obs:
        """Sensor readings at the state's pose."""
        return observe(key, state, params, self.config)

    def advance(self, state: WorldState, wheel_command, params: WorldParams):
        """Move one control period without a sensor read: ``(state, info)``."""
        return advance(state, wheel_command, params, self.config)

    def rollout(self, key, params: WorldParams, wheel_commands: jax.Array):
        """Open-loop rollout of a command sequence (T, 2) with ``lax.scan``.

        Returns:
            (final_state, (obs, info)) with a leading time axis T on obs and info.
        """
        k_reset, k_steps = jax.random.split(key)
        state = self.reset(k_reset, params)
        keys = jax.random.split(k_steps, wheel_commands.shape[0])

        def body(s, inputs):
            k, command = inputs
            s, obs, info = self.step(k, s, command, params)
            return s, (obs, info)

        return jax.lax.scan(body, state, (keys, wheel_commands))
