"""Parameter, state and observation pytrees of the 2D differential-drive world.

The world rebuilds, as pure JAX, the simulators that papers 000-002 ran in C (Michel's
Khepera Simulator for ENS3, EvoRobot* for the foraging task, Miglino et al. 1995-style
sampled sensors for paper 002). Units: metres, seconds, radians; angles are
counter-clockwise from the robot's forward axis (+x of the robot frame, +y to its left).

Three kinds of data:

* ``WorldParams`` (a ``flax.struct.dataclass`` of arrays): ``arena: Arena``,
  ``robot: Robot`` and ``sensors: SensorParams``. Everything is an array, so one
  ``jax.vmap`` runs a different arena, wall shade or robot per individual.
* ``WorldConfig`` (frozen dataclass, hashable, a static jit argument): which sensors are
  computed, ray and pixel counts, the noise kind, one-line motion on/off. The compiled
  step only computes what the config asks for.
* ``WorldState`` / ``Obs`` / ``StepInfo``: what ``reset`` and ``step`` return.

Arenas are padded arrays with masks and static maximum counts (``pad_arena`` /
``stack_arenas`` batch arenas of different content into one pytree).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

IR_MODELS = ("ray", "table")
NOISE_KINDS = ("none", "uniform", "gaussian")
NOISE_MODES = ("relative", "additive")

# Element shades (IR reflectance and camera grey level): white, grey, black.
WHITE = 1.0
GREY = 0.5
BLACK = 0.1


@struct.dataclass
class Arena:
    """Walls, cylinders, lights and floor zones as padded arrays with masks (float32).

    Attributes:
        walls: (W, 4) segments x0, y0, x1, y1.
        wall_shade: (W,) reflectance / grey level in [0, 1] (1 white, 0.5 grey, 0.1 black).
        wall_mask: (W,) bool, False for padding.
        cylinders: (C, 3) x, y, radius.
        cylinder_shade: (C,) in [0, 1].
        cylinder_mask: (C,) bool.
        lights: (L, 2) positions.
        light_intensity: (L,) relative intensity (1 = nominal).
        light_on: (L,) bool, the initial on/off (the running value is ``state.light_on``).
        light_mask: (L,) bool.
        circle_zones: (Zc, 3) floor circles x, y, radius.
        circle_level: (Zc,) floor grey level in [0, 1].
        circle_mask: (Zc,) bool.
        rect_zones: (Zr, 4) axis-aligned floor rectangles x0, y0, x1, y1 (x0 < x1, y0 < y1).
        rect_level: (Zr,) floor grey level in [0, 1].
        rect_mask: (Zr,) bool.
        floor_level: () grey level of the floor outside every zone.
        bounds: (4,) x0, y0, x1, y1 of the drawing area (rendering, random placement).
        start_region: (4,) rectangle x0, y0, x1, y1 the robot centre starts in.
        start_heading: (2,) heading range [min, max] at reset (equal values: fixed).
    """

    walls: jax.Array
    wall_shade: jax.Array
    wall_mask: jax.Array
    cylinders: jax.Array
    cylinder_shade: jax.Array
    cylinder_mask: jax.Array
    lights: jax.Array
    light_intensity: jax.Array
    light_on: jax.Array
    light_mask: jax.Array
    circle_zones: jax.Array
    circle_level: jax.Array
    circle_mask: jax.Array
    rect_zones: jax.Array
    rect_level: jax.Array
    rect_mask: jax.Array
    floor_level: jax.Array
    bounds: jax.Array
    start_region: jax.Array
    start_heading: jax.Array

    @property
    def counts(self) -> dict[str, int]:
        """Static maximum counts (array sizes) of each element kind."""
        return {
            "walls": self.walls.shape[-2],
            "cylinders": self.cylinders.shape[-2],
            "lights": self.lights.shape[-2],
            "circle_zones": self.circle_zones.shape[-2],
            "rect_zones": self.rect_zones.shape[-2],
        }


@struct.dataclass
class Robot:
    """A circular differential-drive robot and where its sensors sit (float32).

    Sensor *position* angles say where on the body perimeter a sensor sits, *direction*
    angles where it points (both from the forward axis, counter-clockwise).

    Attributes:
        radius: () body radius (m).
        wheel_base: () distance between the two wheels (m).
        max_speed: () wheel speed at command 1 (m/s).
        dt: () control period (s); 0.1 s in the papers.
        ir_positions: (8,) IR sensor position angles.
        ir_directions: (8,) IR sensor direction angles.
        light_positions: (S,) ambient light sensor position angles.
        light_directions: (S,) ambient light sensor direction angles.
        ground_offsets: (G, 2) floor sensor offsets in the robot frame (forward, left).
        camera_fov: () linear camera field of view (rad), centred on the forward axis.
        range_angles: (R,) rangefinder (distance laser) direction angles; the rays
            start at the robot centre (Kheperax's lasers, Lehman & Stanley's
            rangefinders).
    """

    radius: jax.Array
    wheel_base: jax.Array
    max_speed: jax.Array
    dt: jax.Array
    ir_positions: jax.Array
    ir_directions: jax.Array
    light_positions: jax.Array
    light_directions: jax.Array
    ground_offsets: jax.Array
    camera_fov: jax.Array
    range_angles: jax.Array


@struct.dataclass
class SensorParams:
    """Sensor response numbers (float32 scalars unless noted).

    Attributes:
        ir_range: IR range (m); the reading is 0 beyond it.
        ir_d0: IR response softness (m), see ``sensors.ir_response``.
        ir_aperture: half-angle (rad) over which ``WorldConfig.ir_rays`` rays spread.
        ir_table: (n_dist, n_angle) sampled IR response over distance in [0, ir_range]
            and relative angle in [0, pi] (``WorldConfig.ir_model == "table"``).
        light_range: ambient light range (m); a light contributes 0 beyond it.
        light_d0: ambient light falloff softness (m).
        camera_range: camera ray length (m); pixels that hit nothing read the background.
        camera_background: pixel value when a ray hits nothing.
        noise_level: noise amplitude (uniform half-width or Gaussian sigma), e.g. 0.05.
        range_max: rangefinder range (m); a ray that hits nothing closer reads it.
        bumper_range: gap (m) between the body and a wall or cylinder within which a
            bumper reads contact (the motion stops a body 1e-5 m short of contact).
    """

    ir_range: jax.Array
    ir_d0: jax.Array
    ir_aperture: jax.Array
    ir_table: jax.Array
    light_range: jax.Array
    light_d0: jax.Array
    camera_range: jax.Array
    camera_background: jax.Array
    noise_level: jax.Array
    range_max: jax.Array
    bumper_range: jax.Array


@struct.dataclass
class WorldParams:
    """Everything numeric about one world: arena, robot and sensor numbers."""

    arena: Arena
    robot: Robot
    sensors: SensorParams


@dataclass(frozen=True)
class WorldConfig:
    """Static choices of the world (hashable; a static jit argument).

    The maximum element counts are the (static) array shapes of the ``Arena``
    (``make_arena(max_walls=...)``, ``pad_arena``); the robot's sensor counts are those
    of its ``Robot`` arrays.

    Attributes:
        ir: compute the 8 IR proximity readings.
        ir_model: ``"ray"`` (analytic curve on ray casts) or ``"table"`` (sampled lookup
            table indexed by distance and relative angle, Miglino et al. 1995).
        ir_rays: rays per IR sensor (spread over +-``ir_aperture``; the nearest wins).
        light: compute the ambient light readings.
        light_occlusion: walls between the robot centre and a light block it.
        ground: compute the floor sensor readings.
        camera: compute the linear camera.
        camera_pixels: number of camera pixels.
        camera_sectors: number of sectors the pixels are averaged into.
        rangefinder: compute the rangefinder distances (``Robot.range_angles``).
        bumpers: compute the left / right bumper contacts.
        noise: ``"none"``, ``"uniform"`` or ``"gaussian"`` sensor noise.
        noise_mode: ``"relative"`` (x * (1 + level * xi)) or ``"additive"``
            (x + level * xi); the result is clipped to [0, 1].
        line_motion: move only along the heading, never turn (paper 002's RL task).
        reset_tries: candidate start poses drawn at reset (the first free one is used).
        unroll_max: arenas with up to this many walls + cylinders run their ray casts
            and collisions unrolled over the elements (fastest when the population
            shares one arena); 0 keeps the (rays, elements) layout, faster when every
            robot has its own arena (``geometry.cast_rays``).
    """

    ir: bool = True
    ir_model: str = "ray"
    ir_rays: int = 1
    light: bool = True
    light_occlusion: bool = False
    ground: bool = True
    camera: bool = False
    camera_pixels: int = 64
    camera_sectors: int = 3
    rangefinder: bool = False
    bumpers: bool = False
    noise: str = "none"
    noise_mode: str = "relative"
    line_motion: bool = False
    reset_tries: int = 16
    unroll_max: int = 64

    def __post_init__(self):
        if self.ir_model not in IR_MODELS:
            raise ValueError(f"ir_model={self.ir_model!r}: choose one of {IR_MODELS}")
        if self.noise not in NOISE_KINDS:
            raise ValueError(f"noise={self.noise!r}: choose one of {NOISE_KINDS}")
        if self.noise_mode not in NOISE_MODES:
            raise ValueError(
                f"noise_mode={self.noise_mode!r}: choose one of {NOISE_MODES}"
            )
        for name in ("ir_rays", "camera_pixels", "camera_sectors", "reset_tries"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}={value!r}: must be an integer >= 1")
        if not isinstance(self.unroll_max, int) or self.unroll_max < 0:
            raise ValueError(f"unroll_max={self.unroll_max!r}: must be an integer >= 0")
        if self.camera_sectors > self.camera_pixels:
            raise ValueError(
                f"camera_sectors={self.camera_sectors} > camera_pixels="
                f"{self.camera_pixels}: use at most one sector per pixel"
            )


@struct.dataclass
class WorldState:
    """Robot pose and world events (scalars unless noted).

    Attributes:
        x, y: robot centre (m).
        heading: robot heading (rad) in (-pi, pi].
        light_on: (L,) bool, which lights shine now (tasks switch them with
            ``state.replace(light_on=...)``).
        t: int32 step count since reset.
        collided: bool, the last step touched a wall or cylinder.
        n_collisions: int32 number of steps with a collision since reset.
    """

    x: jax.Array
    y: jax.Array
    heading: jax.Array
    light_on: jax.Array
    t: jax.Array
    collided: jax.Array
    n_collisions: jax.Array

    @property
    def pose(self) -> jax.Array:
        """(3,) x, y, heading."""
        return jnp.stack([self.x, self.y, self.heading], axis=-1)


@struct.dataclass
class Obs:
    """Sensor readings, in [0, 1] but ``range`` (a disabled sensor gives shape (0,),
    disabled rangefinders or bumpers None).

    Attributes:
        ir: (8,) IR proximity, 0 = nothing within range, 1 = touching a white surface
            (``ir_to_raw`` converts to Khepera counts 0..1023).
        light: (S,) ambient light, 0 = dark, 1 = saturated (brighter = larger; the
            real Khepera counts run the other way: ``light_to_raw``).
        ground: (G,) floor grey level under each floor sensor (1 white, 0 black).
        camera: (n_pixels,) grey level seen by each pixel, pixel 0 leftmost.
        camera_sectors: (n_sectors,) mean of the pixels of each sector, left to right.
        range: (R,) rangefinder distances in metres (not in [0, 1]), ``range_max``
            where nothing is closer; never noisy.
        bumper: (2,) left, right bumper: 1 touching, 0 free; never noisy.

    ``range`` and ``bumper`` are None unless ``WorldConfig.rangefinder`` /
    ``bumpers`` (and by default, for an ``Obs`` built by hand from the first five).
    """

    ir: jax.Array
    light: jax.Array
    ground: jax.Array
    camera: jax.Array
    camera_sectors: jax.Array
    range: jax.Array | None = None
    bumper: jax.Array | None = None


@struct.dataclass
class StepInfo:
    """What fitness terms need from one step.

    Attributes:
        collided: bool, this step touched a wall or cylinder.
        pose: (3,) x, y, heading after the step.
        wheel_speed: (2,) left / right wheel speeds applied (m/s).
        displacement: () distance the centre moved this step (m).
        floor: () floor grey level under the robot centre.
        in_circle_zone: (Zc,) bool, the centre is inside each floor circle.
        in_rect_zone: (Zr,) bool, the centre is inside each floor rectangle.
    """

    collided: jax.Array
    pose: jax.Array
    wheel_speed: jax.Array
    displacement: jax.Array
    floor: jax.Array
    in_circle_zone: jax.Array
    in_rect_zone: jax.Array


def _f32(x, shape: tuple[int, ...] | None = None) -> jax.Array:
    arr = np.asarray(x, dtype=np.float32)
    if shape is not None:
        arr = np.broadcast_to(arr, shape)
    return jnp.asarray(arr, dtype=jnp.float32)


def _rows(values, width: int, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float32)
    if arr.size == 0:
        return np.zeros((0, width), np.float32)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(
            f"{name}: expected rows of {width} numbers, got shape {arr.shape}"
        )
    return arr


def _pad_rows(arr: np.ndarray, n: int, name: str) -> np.ndarray:
    if arr.shape[0] > n:
        raise ValueError(f"{name}: {arr.shape[0]} elements exceed max_{name}={n}")
    return np.concatenate(
        [arr, np.zeros((n - arr.shape[0],) + arr.shape[1:], arr.dtype)]
    )


def _per_element(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float32)
    if arr.ndim == 0:
        return np.full((n,), arr, np.float32)
    if arr.shape != (n,):
        raise ValueError(
            f"{name}: expected a scalar or {n} values, got shape {arr.shape}"
        )
    return arr


def make_arena(
    walls: Sequence[Sequence[float]] = (),
    *,
    wall_shade=WHITE,
    cylinders: Sequence[Sequence[float]] = (),
    cylinder_shade=WHITE,
    lights: Sequence[Sequence[float]] = (),
    light_intensity=1.0,
    light_on=True,
    circle_zones: Sequence[Sequence[float]] = (),
    circle_level=0.0,
    rect_zones: Sequence[Sequence[float]] = (),
    rect_level=0.5,
    floor_level: float = 1.0,
    bounds: Sequence[float] | None = None,
    start_region: Sequence[float] | None = None,
    start_heading: Sequence[float] = (-np.pi, np.pi),
    max_walls: int | None = None,
    max_cylinders: int | None = None,
    max_lights: int | None = None,
    max_circle_zones: int | None = None,
    max_rect_zones: int | None = None,
) -> Arena:
    """Build an ``Arena`` from element lists, padded to the given maximum counts.

    Shades / levels / intensities may be scalars (for every element) or one per element.
    Every count is padded to at least 1 so reductions never see an empty axis.
    ``bounds`` defaults to the walls' bounding box, ``start_region`` to ``bounds``.
    """
    w = _rows(walls, 4, "walls")
    c = _rows(cylinders, 3, "cylinders")
    lt = _rows(lights, 2, "lights")
    zc = _rows(circle_zones, 3, "circle_zones")
    zr = _rows(rect_zones, 4, "rect_zones")
    if zr.shape[0]:
        zr = np.concatenate(
            [np.minimum(zr[:, :2], zr[:, 2:]), np.maximum(zr[:, :2], zr[:, 2:])], axis=1
        )
    if bounds is None:
        if w.shape[0] == 0:
            raise ValueError("make_arena: give bounds=(x0, y0, x1, y1) or some walls")
        xs, ys = w[:, [0, 2]], w[:, [1, 3]]
        bounds = (xs.min(), ys.min(), xs.max(), ys.max())
    bounds = np.asarray(bounds, np.float32)
    if bounds.shape != (4,):
        raise ValueError(f"bounds: expected (x0, y0, x1, y1), got shape {bounds.shape}")
    start = bounds if start_region is None else np.asarray(start_region, np.float32)
    if start.shape != (4,):
        raise ValueError(f"start_region: expected (x0, y0, x1, y1), got {start.shape}")
    heading = np.asarray(start_heading, np.float32)
    if heading.shape != (2,):
        raise ValueError(f"start_heading: expected (min, max), got {heading.shape}")

    def size(arr, given):
        return max(1, arr.shape[0]) if given is None else max(1, given)

    nw, nc, nl = size(w, max_walls), size(c, max_cylinders), size(lt, max_lights)
    nzc, nzr = size(zc, max_circle_zones), size(zr, max_rect_zones)

    def mask(arr, n):
        return jnp.asarray(np.arange(n) < arr.shape[0])

    def values(value, arr, n, name):
        return _f32(_pad_rows(_per_element(value, arr.shape[0], name), n, name))

    return Arena(
        walls=_f32(_pad_rows(w, nw, "walls")),
        wall_shade=values(wall_shade, w, nw, "wall_shade"),
        wall_mask=mask(w, nw),
        cylinders=_f32(_pad_rows(c, nc, "cylinders")),
        cylinder_shade=values(cylinder_shade, c, nc, "cylinder_shade"),
        cylinder_mask=mask(c, nc),
        lights=_f32(_pad_rows(lt, nl, "lights")),
        light_intensity=values(light_intensity, lt, nl, "light_intensity"),
        light_on=jnp.asarray(
            _pad_rows(
                np.broadcast_to(np.asarray(light_on, bool), (lt.shape[0],)).copy(),
                nl,
                "lights",
            )
        ),
        light_mask=mask(lt, nl),
        circle_zones=_f32(_pad_rows(zc, nzc, "circle_zones")),
        circle_level=values(circle_level, zc, nzc, "circle_level"),
        circle_mask=mask(zc, nzc),
        rect_zones=_f32(_pad_rows(zr, nzr, "rect_zones")),
        rect_level=values(rect_level, zr, nzr, "rect_level"),
        rect_mask=mask(zr, nzr),
        floor_level=_f32(floor_level),
        bounds=_f32(bounds),
        start_region=_f32(start),
        start_heading=_f32(heading),
    )


_ELEMENT_FIELDS = {
    "walls": ("walls", "wall_shade", "wall_mask"),
    "cylinders": ("cylinders", "cylinder_shade", "cylinder_mask"),
    "lights": ("lights", "light_intensity", "light_on", "light_mask"),
    "circle_zones": ("circle_zones", "circle_level", "circle_mask"),
    "rect_zones": ("rect_zones", "rect_level", "rect_mask"),
}


def pad_arena(
    arena: Arena,
    *,
    walls: int | None = None,
    cylinders: int | None = None,
    lights: int | None = None,
    circle_zones: int | None = None,
    rect_zones: int | None = None,
) -> Arena:
    """Pad an (unbatched) arena's element arrays to larger static counts (masked off)."""
    targets = {
        "walls": walls,
        "cylinders": cylinders,
        "lights": lights,
        "circle_zones": circle_zones,
        "rect_zones": rect_zones,
    }
    if arena.walls.ndim != 2:
        raise ValueError("pad_arena: give one unbatched arena (walls of shape (W, 4))")
    changes = {}
    for kind, n in targets.items():
        if n is None:
            continue
        have = getattr(arena, kind).shape[-2]
        if n < have:
            raise ValueError(f"pad_arena: {kind}={n} is below the arena's {have}")
        for name in _ELEMENT_FIELDS[kind]:
            arr = getattr(arena, name)
            pad = [(0, n - have)] + [(0, 0)] * (arr.ndim - 1)
            changes[name] = jnp.pad(arr, pad)
    return arena.replace(**changes)


def stack_arenas(arenas: Sequence[Arena]) -> Arena:
    """Pad arenas of different content to common counts and stack them on a new axis 0."""
    if not arenas:
        raise ValueError("stack_arenas: give at least one arena")
    counts = {k: max(a.counts[k] for a in arenas) for k in _ELEMENT_FIELDS}
    padded = [pad_arena(a, **counts) for a in arenas]
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *padded)
