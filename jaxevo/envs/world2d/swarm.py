"""Several robots per arena: K bodies stepped together, sensing and bumping each other.

The multi-robot form of the world (``world``): ``n_robots`` = K identical robots
(one ``Robot``) share one arena; every state, observation and info field gains a
leading robot axis K (static per program), and a population is a ``vmap`` over arenas
as for one robot. The API mirrors ``World``::

    config = SwarmConfig(world=WorldConfig(camera=True), n_robots=8, leds=True,
                         comm="nearest")
    swarm = Swarm(config)
    params = swarm_params(make_params(arena, epuck()), 8, shade=0.1, comm_range=0.3)
    state = swarm.reset(key, params)                     # SwarmState, x/y/heading (K,)
    obs = swarm.observe(key, state, params)              # SwarmObs, ir (K, 8), ...
    state, info = swarm.advance(state, commands, params, led=led, message=msg)
    state, obs, info = swarm.step(key, state, commands, params, led=led, message=msg)

``commands`` is (K, 2) wheel commands as in ``world.step``; ``led`` (K,) in [0, 1] and
``message`` (K, comm_channels) in [0, 1] are optional (None keeps the previous values;
both start at 0). A homogeneous team is one genome's controller ``vmap``-ed over the K
robots; a heterogeneous one stacks K parameter sets.

What the robots see of each other (each robot sees every other one, never itself):

* IR (ray and table models): other bodies are circles of radius ``robot.radius``
  with reflectance ``params.shade[j]``, like cylinders.
* Linear camera: a pixel ray hitting robot j reads its grey level, the body shade
  lit by its LED: ``(1 - led_j) * shade_j + led_j * led_colour_j`` (with
  ``leds=False``: ``shade_j``).
* Light sensors (``leds=True``): robot j's LED is a light at its centre of intensity
  ``led_j * params.led_intensity``, seen like the arena's lights (the same falloff
  and cosine lobe, blocked by walls when ``light_occlusion``; bodies block no light).
* Communication (``comm="nearest"`` or ``"mean"``): ``obs.comm`` (K, C) is, per
  robot, the message of the nearest other robot whose centre is within
  ``params.comm_range`` (``"nearest"``), or the mean message over all of them
  (``"mean"``); 0 when none is in range, and ``obs.comm_heard`` (K,) says whether one
  was (1.0) or not (0.0). Walls do not block it. Messages are read one step late:
  ``observe`` reads the messages stored by the previous ``advance``.

Collisions between robots are swept like walls (``geometry.resolve_pairs``): each
robot moves along its chord and stops at its wall contact; then every pair's first
contact of these piecewise-linear motions is found analytically, and the robots
involved stop ``CONTACT_SKIN`` short of it, repeated until no contact is left (after
``collision_rounds`` rounds, a robot still in contact stays at its start pose). No
speed tunnels through another robot; bodies never interpenetrate; headings still turn
in full. ``info.collided`` is the wall / cylinder contact (as for one robot),
``info.robot_collided`` a contact with another robot.

Cost per arena and step: the robot-robot terms are O(K^2) (each of K robots casts its
rays against K - 1 circles; collisions test K^2 pairs per round); see
``bench/world2d.py``. With ``n_robots=1`` every function runs the single-robot code
(``world.reset`` / ``observe`` / ``advance``, under ``vmap`` over the one robot), so
its results are bit for bit those of ``World`` (the key is used as ``World`` uses it)
and its closed-loop rollout in ``bench/world2d.py`` runs at ``World``'s speed.

Reset: without explicit ``poses``, robot k (in order) takes the first of
``reset_tries`` random candidates in ``arena.start_region`` that is clear of walls
and of the robots already placed; if any robot finds none, all robots are instead
placed on random free points of a hexagonal lattice of spacing ``2 r`` + margin over
the start region (if even that has too few free points, the random candidates are
kept and overlapping bodies can only move apart). ``swarm_params`` rejects a start
region whose lattice holds fewer than K robots; explicit ``poses`` are checked
(``check_poses``) when concrete.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import sensors as S
from jaxevo.envs.world2d import world as W
from jaxevo.envs.world2d.geometry import clearance, resolve_pairs
from jaxevo.envs.world2d.motion import (
    CONTACT_SKIN,
    free_move,
    wall_stop,
    wheel_speeds,
)
from jaxevo.envs.world2d.params import (
    GREY,
    WHITE,
    WorldConfig,
    WorldParams,
    WorldState,
    _f32,
)

COMM_MODES = ("none", "nearest", "mean")
START_MARGIN = W.START_MARGIN


@dataclass(frozen=True)
class SwarmConfig:
    """Static choices of a swarm world (hashable; a static jit argument).

    Attributes:
        world: the per-robot ``WorldConfig`` (sensors, noise, motion).
        n_robots: K robots per arena (>= 1).
        leds: robots carry LEDs the light sensors and camera see.
        comm: ``"none"``, ``"nearest"`` or ``"mean"`` (module docstring).
        comm_channels: numbers per message.
        collision_rounds: robot-robot contact rounds before the fallback (>= 1).
    """

    world: WorldConfig = field(default_factory=WorldConfig)
    n_robots: int = 1
    leds: bool = False
    comm: str = "none"
    comm_channels: int = 1
    collision_rounds: int = 4

    def __post_init__(self):
        for name in ("n_robots", "comm_channels", "collision_rounds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}: must be an integer >= 1")
        if self.comm not in COMM_MODES:
            raise ValueError(f"comm={self.comm!r}: choose one of {COMM_MODES}")
        if not isinstance(self.world, WorldConfig):
            raise ValueError("world: give a WorldConfig")


@struct.dataclass
class SwarmParams:
    """Numbers of a swarm world: the shared world and per-robot appearance.

    Attributes:
        world: arena, robot (every body) and sensor numbers.
        shade: (K,) body reflectance / grey level of each robot in [0, 1].
        led_colour: (K,) grey level of each robot's lit LED, as the camera sees it.
        led_intensity: () light of a fully lit LED (an arena light is 1).
        comm_range: () communication range (m) between robot centres.
    """

    world: WorldParams
    shade: jax.Array
    led_colour: jax.Array
    led_intensity: jax.Array
    comm_range: jax.Array


@struct.dataclass
class SwarmState:
    """Poses and events of K robots (leading axis K unless noted).

    Attributes:
        x, y, heading: (K,) robot centres (m) and headings (rad).
        light_on: (L,) the arena's lights (shared).
        t: () int32 step count.
        collided: (K,) the last step touched a wall or cylinder.
        robot_collided: (K,) the last step touched another robot.
        n_collisions: (K,) int32 steps with a wall / cylinder contact.
        n_robot_collisions: (K,) int32 steps with a robot contact.
        led: (K,) LED intensity in [0, 1].
        message: (K, C) the message each robot emits, in [0, 1].
    """

    x: jax.Array
    y: jax.Array
    heading: jax.Array
    light_on: jax.Array
    t: jax.Array
    collided: jax.Array
    robot_collided: jax.Array
    n_collisions: jax.Array
    n_robot_collisions: jax.Array
    led: jax.Array
    message: jax.Array

    @property
    def pose(self) -> jax.Array:
        """(K, 3) x, y, heading."""
        return jnp.stack([self.x, self.y, self.heading], axis=-1)

    def robot(self, i: int) -> WorldState:
        """Robot ``i`` as a single-robot ``WorldState`` (for ``sensor_rays``, plots)."""
        return WorldState(
            x=self.x[..., i],
            y=self.y[..., i],
            heading=self.heading[..., i],
            light_on=self.light_on,
            t=self.t,
            collided=self.collided[..., i],
            n_collisions=self.n_collisions[..., i],
        )


@struct.dataclass
class SwarmObs:
    """Readings of K robots: the ``Obs`` fields with a leading axis K, plus comm.

    Attributes:
        ir, light, ground, camera, camera_sectors: as ``Obs``, (K, ...).
        comm: (K, C) the message heard (module docstring); (K, 0) without comm.
        comm_heard: (K,) 1.0 if another robot was within range, else 0.0.
    """

    ir: jax.Array
    light: jax.Array
    ground: jax.Array
    camera: jax.Array
    camera_sectors: jax.Array
    comm: jax.Array
    comm_heard: jax.Array


@struct.dataclass
class SwarmInfo:
    """``StepInfo`` fields with a leading axis K, plus the robot contacts.

    Attributes:
        collided: (K,) touched a wall or cylinder this step.
        robot_collided: (K,) touched another robot this step.
        pose, wheel_speed, displacement, floor, in_circle_zone, in_rect_zone: as
            ``StepInfo``, (K, ...).
    """

    collided: jax.Array
    robot_collided: jax.Array
    pose: jax.Array
    wheel_speed: jax.Array
    displacement: jax.Array
    floor: jax.Array
    in_circle_zone: jax.Array
    in_rect_zone: jax.Array


def lattice_capacity(start_region, spacing: float) -> int:
    """Points of the hexagonal lattice (``spacing`` apart, rows from the region's
    lower-left corner, odd rows shifted by half a spacing) inside ``start_region``."""
    x0, y0, x1, y1 = (float(v) for v in np.asarray(start_region, np.float64))
    w, h = x1 - x0, y1 - y0
    if w < 0 or h < 0:
        return 0
    row_step = spacing * math.sqrt(3.0) / 2.0
    rows = int(math.floor(h / row_step + 1e-9)) + 1
    even = int(math.floor(w / spacing + 1e-9)) + 1
    odd = (
        int(math.floor((w - 0.5 * spacing) / spacing + 1e-9)) + 1
        if w >= 0.5 * spacing
        else 0
    )
    return (rows + 1) // 2 * even + rows // 2 * odd


def _concrete(x) -> bool:
    return not any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves(x))


def swarm_params(
    world: WorldParams,
    n_robots: int,
    *,
    shade=GREY,
    led_colour=WHITE,
    led_intensity: float = 1.0,
    comm_range: float = 0.2,
) -> SwarmParams:
    """``SwarmParams`` for K robots; ``shade`` / ``led_colour`` a scalar or (K,).

    Raises ValueError (one line) for K < 1, a negative ``comm_range`` or
    ``led_intensity``, shades outside [0, 1], or a start region whose hexagonal lattice
    of spacing 2 r + margin holds fewer than K robots.
    """
    if isinstance(n_robots, bool) or not isinstance(n_robots, int) or n_robots < 1:
        raise ValueError(f"n_robots={n_robots!r}: must be an integer >= 1")
    if not float(comm_range) >= 0:
        raise ValueError(f"comm_range={comm_range!r}: must be >= 0 (metres)")
    if not float(led_intensity) >= 0:
        raise ValueError(f"led_intensity={led_intensity!r}: must be >= 0")
    arrays = {}
    for name, value in (("shade", shade), ("led_colour", led_colour)):
        arr = np.asarray(value, np.float32)
        if arr.ndim == 0:
            arr = np.full((n_robots,), arr, np.float32)
        if arr.shape != (n_robots,):
            raise ValueError(
                f"{name}: expected a scalar or {n_robots} values, got shape {arr.shape}"
            )
        if not (np.all(arr >= 0) and np.all(arr <= 1)):
            raise ValueError(f"{name}: grey levels must lie in [0, 1], got {arr}")
        arrays[name] = jnp.asarray(arr)
    if n_robots > 1 and _concrete(world) and np.ndim(world.arena.start_region) == 1:
        radius = float(np.asarray(world.robot.radius))
        cap = lattice_capacity(world.arena.start_region, 2 * radius + 2 * START_MARGIN)
        if cap < n_robots:
            raise ValueError(
                f"start_region {np.asarray(world.arena.start_region).tolist()} holds "
                f"at most {cap} robots of radius {radius:g} m apart; enlarge it or "
                f"use fewer than {n_robots}"
            )
    return SwarmParams(
        world=world,
        shade=arrays["shade"],
        led_colour=arrays["led_colour"],
        led_intensity=_f32(led_intensity),
        comm_range=_f32(comm_range),
    )


def check_poses(poses, params: SwarmParams) -> None:
    """Raise ValueError (one line) unless concrete start ``poses`` (K, 3) keep every
    body clear of the walls, cylinders and the other bodies."""
    arr = np.asarray(poses, np.float64)
    k = params.shade.shape[-1]
    if arr.shape != (k, 3):
        raise ValueError(f"poses: expected ({k}, 3) x, y, heading, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("poses: every x, y, heading must be finite")
    radius = float(np.asarray(params.world.robot.radius))
    d = np.hypot(arr[:, None, 0] - arr[None, :, 0], arr[:, None, 1] - arr[None, :, 1])
    d[np.arange(k), np.arange(k)] = np.inf
    if d.min() < 2 * radius:
        i, j = np.unravel_index(np.argmin(d), d.shape)
        raise ValueError(
            f"poses: robots {i} and {j} overlap (centres {d[i, j]:.4f} m apart, "
            f"bodies need {2 * radius:.4f} m); move them apart"
        )
    gap = np.asarray(
        clearance(jnp.asarray(arr[:, 0]), jnp.asarray(arr[:, 1]), params.world.arena)
    )
    if gap.min() < radius:
        raise ValueError(
            f"poses: robot {int(np.argmin(gap))} overlaps a wall or cylinder (clearance"
            f" {gap.min():.4f} m < radius {radius:.4f} m); move it into free space"
        )


def _state(x, y, heading, light_on, config: SwarmConfig) -> SwarmState:
    k = config.n_robots
    zeros_i = jnp.zeros((k,), jnp.int32)
    zeros_b = jnp.zeros((k,), bool)
    return SwarmState(
        x=x,
        y=y,
        heading=heading,
        light_on=light_on,
        t=jnp.zeros((), jnp.int32),
        collided=zeros_b,
        robot_collided=zeros_b,
        n_collisions=zeros_i,
        n_robot_collisions=zeros_i,
        led=jnp.zeros((k,), jnp.float32),
        message=jnp.zeros((k, config.comm_channels), jnp.float32),
    )


def _check_k(params: SwarmParams, config: SwarmConfig) -> None:
    if params.shade.shape[-1] != config.n_robots:
        raise ValueError(
            f"params are for {params.shade.shape[-1]} robots, config.n_robots="
            f"{config.n_robots}; build them with swarm_params(..., {config.n_robots})"
        )


def _random_starts(key, arena, radius, k: int, n: int):
    """Greedy: robot k takes the first of n candidates clear of walls and of robots
    0..k-1. Returns (x (K,), y (K,), every robot found one)."""
    k_x, k_y = jax.random.split(key)
    x0, y0, x1, y1 = (arena.start_region[i] for i in range(4))
    xs = x0 + jax.random.uniform(k_x, (k, n)) * (x1 - x0)
    ys = y0 + jax.random.uniform(k_y, (k, n)) * (y1 - y0)
    wall_free = (
        clearance(xs.reshape(-1), ys.reshape(-1), arena).reshape(k, n)
        >= radius + START_MARGIN
    )
    reach2 = (2.0 * radius + START_MARGIN) ** 2
    index = jnp.arange(k)

    def place(carry, inputs):
        px, py = carry
        i, cx, cy, free = inputs
        d2 = (cx[:, None] - px[None, :]) ** 2 + (cy[:, None] - py[None, :]) ** 2
        clear = jnp.all((d2 >= reach2) | (index[None, :] >= i), axis=1)
        ok = free & clear
        pick = jnp.arange(n) == jnp.argmax(ok)
        x = jnp.sum(jnp.where(pick, cx, 0.0))
        y = jnp.sum(jnp.where(pick, cy, 0.0))
        mine = index == i
        return (jnp.where(mine, x, px), jnp.where(mine, y, py)), jnp.any(ok)

    far = jnp.full((k,), jnp.inf, jnp.float32)
    (px, py), found = jax.lax.scan(place, (far, far), (index, xs, ys, wall_free))
    return px, py, jnp.all(found)


def _lattice_starts(key, arena, radius, k: int):
    """K random free points of the hexagonal start lattice: (x, y, enough found)."""
    m = 4 * k + 16
    spacing = 2.0 * radius + 2.0 * START_MARGIN
    x0, y0, x1, y1 = (arena.start_region[i] for i in range(4))
    cols = jnp.floor((x1 - x0) / spacing + 1e-6).astype(jnp.int32) + 1
    idx = jnp.arange(m, dtype=jnp.int32)
    row, col = idx // cols, idx % cols
    xs = x0 + spacing * (col.astype(jnp.float32) + 0.5 * (row % 2))
    ys = y0 + spacing * (math.sqrt(3.0) / 2.0) * row.astype(jnp.float32)
    inside = (xs <= x1 + 1e-6) & (ys <= y1 + 1e-6)
    free = inside & (clearance(xs, ys, arena) >= radius + START_MARGIN)
    score = jnp.where(free, jax.random.uniform(key, (m,)), -1.0)
    top, pick = jax.lax.top_k(score, k)
    return xs[pick], ys[pick], jnp.all(top >= 0.0)


@functools.partial(jax.jit, static_argnames="config")
def reset(
    key: jax.Array,
    params: SwarmParams,
    config: SwarmConfig = SwarmConfig(),
    poses: jax.Array | None = None,
) -> SwarmState:
    """Initial state of K robots (module docstring); ``poses`` (K, 3) fixes them."""
    _check_k(params, config)
    arena, robot = params.world.arena, params.world.robot
    light_on = arena.light_on & arena.light_mask
    k = config.n_robots
    if poses is not None:
        poses = jnp.asarray(poses, jnp.float32)
        return _state(poses[:, 0], poses[:, 1], poses[:, 2], light_on, config)
    if k == 1:
        one = W.reset(key, params.world, config.world)
        return _state(one.x[None], one.y[None], one.heading[None], light_on, config)
    k_rand, k_lat, k_h = jax.random.split(key, 3)
    rx, ry, ok = _random_starts(
        k_rand, arena, robot.radius, k, config.world.reset_tries
    )
    lx, ly, lattice_ok = _lattice_starts(k_lat, arena, robot.radius, k)
    use_lattice = ~ok & lattice_ok
    x = jnp.where(use_lattice, lx, rx)
    y = jnp.where(use_lattice, ly, ry)
    # Neither placement: keep the random candidates (first per robot).
    h0, h1 = arena.start_heading[0], arena.start_heading[1]
    heading = h0 + jax.random.uniform(k_h, (k,)) * (h1 - h0)
    return _state(x, y, heading, light_on, config)


def _robots(state: SwarmState) -> WorldState:
    """The K robots as a ``WorldState`` with a leading axis K (shared fields
    broadcast), for running the single-robot functions under ``vmap``.

    The one-robot case goes through ``vmap`` over an axis of size 1 rather than
    ``state.x[0]`` / ``x[None]``: with the (K,) = (1,) fields carried through a
    caller's ``scan``, XLA CPU otherwise fuses a copy of the whole swept-collision
    computation into the sensor fusion (about 14x slower on CPU)."""
    k = state.x.shape[-1]
    return WorldState(
        x=state.x,
        y=state.y,
        heading=state.heading,
        light_on=jnp.broadcast_to(state.light_on, (k, *state.light_on.shape)),
        t=jnp.broadcast_to(state.t, (k,)),
        collided=state.collided,
        n_collisions=state.n_collisions,
    )


def _comm(state: SwarmState, params: SwarmParams, config: SwarmConfig):
    k = config.n_robots
    if config.comm == "none":
        return jnp.zeros((k, 0), jnp.float32), jnp.zeros((k,), jnp.float32)
    dx = state.x[:, None] - state.x[None, :]
    dy = state.y[:, None] - state.y[None, :]
    d = jnp.sqrt(dx * dx + dy * dy)
    heard = (d <= params.comm_range) & ~jnp.eye(k, dtype=bool)
    any_heard = jnp.any(heard, axis=1)
    if config.comm == "nearest":
        nearest = jnp.argmin(jnp.where(heard, d, jnp.inf), axis=1)
        onehot = jnp.arange(k)[None, :] == nearest[:, None]
        value = jnp.sum(jnp.where(onehot[:, :, None], state.message[None], 0.0), 1)
    else:
        count = jnp.maximum(jnp.sum(heard, axis=1), 1).astype(jnp.float32)
        total = jnp.sum(jnp.where(heard[:, :, None], state.message[None], 0.0), 1)
        value = total / count[:, None]
    value = jnp.where(any_heard[:, None], value, 0.0)
    return value, any_heard.astype(jnp.float32)


@functools.partial(jax.jit, static_argnames="config")
def observe(
    key: jax.Array,
    state: SwarmState,
    params: SwarmParams,
    config: SwarmConfig = SwarmConfig(),
) -> SwarmObs:
    """Readings of every robot at its pose, the others seen as moving bodies."""
    _check_k(params, config)
    k, wc = config.n_robots, config.world
    comm, heard = _comm(state, params, config)
    if k == 1:
        obs = jax.vmap(lambda kk, one: W.observe(kk, one, params.world, wc))(
            key[None], _robots(state)
        )
        return SwarmObs(
            ir=obs.ir,
            light=obs.light,
            ground=obs.ground,
            camera=obs.camera,
            camera_sectors=obs.camera_sectors,
            comm=comm,
            comm_heard=heard,
        )
    radius = params.world.robot.radius
    circles = jnp.stack([state.x, state.y, jnp.broadcast_to(radius, (k,))], axis=-1)
    if config.leds:
        seen = (1.0 - state.led) * params.shade + state.led * params.led_colour
        glow = state.led * params.led_intensity
    else:
        seen = params.shade
        glow = None
    xy = circles[:, :2]

    def one(i, k_i):
        others = jnp.arange(k) != i
        leds = None if glow is None else (xy, jnp.where(others, glow, 0.0))
        return W.observe_pose(
            k_i,
            state.x[i],
            state.y[i],
            state.heading[i],
            state.light_on,
            params.world,
            wc,
            bodies=(circles, params.shade, others),
            camera_bodies=(circles, seen, others),
            leds=leds,
        )

    obs = jax.vmap(one)(jnp.arange(k), jax.random.split(key, k))
    return SwarmObs(
        ir=obs.ir,
        light=obs.light,
        ground=obs.ground,
        camera=obs.camera,
        camera_sectors=obs.camera_sectors,
        comm=comm,
        comm_heard=heard,
    )


def _clean(value, shape, name):
    value = jnp.asarray(value, jnp.float32)
    if value.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {value.shape}")
    return jnp.clip(jnp.nan_to_num(value, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


@functools.partial(jax.jit, static_argnames="config")
def advance(
    state: SwarmState,
    wheel_commands: jax.Array,
    params: SwarmParams,
    config: SwarmConfig = SwarmConfig(),
    led: jax.Array | None = None,
    message: jax.Array | None = None,
):
    """Move all K robots one control period (swept robot-robot contacts): ``(state,
    info)``. ``led`` (K,) / ``message`` (K, C) in [0, 1] replace the stored ones."""
    _check_k(params, config)
    k, wc = config.n_robots, config.world
    if jnp.shape(wheel_commands) != (k, 2):
        raise ValueError(
            f"wheel_commands: expected shape ({k}, 2) (left, right per robot), got "
            f"{jnp.shape(wheel_commands)}"
        )
    new_led = state.led if led is None else _clean(led, (k,), "led")
    new_message = (
        state.message
        if message is None
        else _clean(message, (k, config.comm_channels), "message")
    )
    arena, robot = params.world.arena, params.world.robot
    if k == 1:
        one, info = jax.vmap(lambda r, c: W.advance(r, c, params.world, wc))(
            _robots(state), wheel_commands
        )
        x, y, heading, collided = one.x, one.y, one.heading, one.collided
        robot_collided = jnp.zeros((1,), bool)
        out = SwarmInfo(
            collided=collided,
            robot_collided=robot_collided,
            pose=info.pose,
            wheel_speed=info.wheel_speed,
            displacement=info.displacement,
            floor=info.floor,
            in_circle_zone=info.in_circle_zone,
            in_rect_zone=info.in_rect_zone,
        )
    else:
        speeds = jax.vmap(lambda c: wheel_speeds(c, robot.max_speed, wc.line_motion))(
            wheel_commands
        )
        dx, dy, heading = jax.vmap(
            lambda x, y, h, s: free_move(x, y, h, s, robot, wc.line_motion)
        )(state.x, state.y, state.heading, speeds)
        f_wall, collided, length = jax.vmap(
            lambda x, y, dx, dy: wall_stop(x, y, dx, dy, robot, arena, wc.unroll_max)
        )(state.x, state.y, dx, dy)
        frac = resolve_pairs(
            state.x,
            state.y,
            dx,
            dy,
            f_wall,
            robot.radius,
            CONTACT_SKIN,
            config.collision_rounds,
        )
        robot_collided = frac < f_wall
        x, y = state.x + frac * dx, state.y + frac * dy
        floor, in_rect, in_circle = jax.vmap(lambda a, b: S.floor_at(a, b, arena))(x, y)
        out = SwarmInfo(
            collided=collided,
            robot_collided=robot_collided,
            pose=jnp.stack([x, y, heading], axis=-1),
            wheel_speed=speeds,
            displacement=frac * length,
            floor=floor,
            in_circle_zone=in_circle,
            in_rect_zone=in_rect,
        )
    new_state = state.replace(
        x=x,
        y=y,
        heading=heading,
        t=state.t + 1,
        collided=collided,
        robot_collided=robot_collided,
        n_collisions=state.n_collisions + collided.astype(jnp.int32),
        n_robot_collisions=state.n_robot_collisions + robot_collided.astype(jnp.int32),
        led=new_led,
        message=new_message,
    )
    return new_state, out


@functools.partial(jax.jit, static_argnames="config")
def step(
    key: jax.Array,
    state: SwarmState,
    wheel_commands: jax.Array,
    params: SwarmParams,
    config: SwarmConfig = SwarmConfig(),
    led: jax.Array | None = None,
    message: jax.Array | None = None,
):
    """``advance`` then ``observe`` at the new poses: ``(state, obs, info)``."""
    new_state, info = advance(state, wheel_commands, params, config, led, message)
    return new_state, observe(key, new_state, params, config), info


@dataclass(frozen=True)
class Swarm:
    """The swarm world with its static config bound: key-first ``reset`` / ``step``."""

    config: SwarmConfig = field(default_factory=SwarmConfig)

    @property
    def n_robots(self) -> int:
        """K, the robots per arena."""
        return self.config.n_robots

    def reset(self, key, params: SwarmParams, poses=None) -> SwarmState:
        """Initial state (``swarm.reset``); concrete ``poses`` are checked first."""
        if poses is not None and _concrete((poses, params)):
            check_poses(poses, params)
        return reset(key, params, self.config, poses)

    def observe(self, key, state: SwarmState, params: SwarmParams) -> SwarmObs:
        """Readings of every robot (``swarm.observe``)."""
        return observe(key, state, params, self.config)

    def advance(self, state, wheel_commands, params, led=None, message=None):
        """Move one control period: ``(state, info)`` (``swarm.advance``)."""
        return advance(state, wheel_commands, params, self.config, led, message)

    def step(self, key, state, wheel_commands, params, led=None, message=None):
        """One control period: ``(state, obs, info)`` (``swarm.step``)."""
        return step(key, state, wheel_commands, params, self.config, led, message)

    def rollout(self, key, params: SwarmParams, wheel_commands: jax.Array):
        """Open-loop rollout of commands (T, K, 2) with ``lax.scan``: (final_state,
        (obs, info)) with leading axes (T, K)."""
        k_reset, k_steps = jax.random.split(key)
        state = self.reset(k_reset, params)
        keys = jax.random.split(k_steps, wheel_commands.shape[0])

        def body(s, inputs):
            k, command = inputs
            s, obs, info = self.step(k, s, command, params)
            return s, (obs, info)

        return jax.lax.scan(body, state, (keys, wheel_commands))
