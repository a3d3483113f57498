"""Sensors of the 2D world: IR proximity, ambient light, floor, linear camera, noise.

All readings are floats in [0, 1] (see ``Obs``); conversions to the Khepera's raw counts
are below. What a ray hits reports its shade quantised to 1/255 (256 grey levels, as a
camera pixel; see ``geometry.nearest_hit``). The models are documented choices; no real
sensor samples were available:

IR proximity (papers 000-002; ~5 cm range). ``"ray"`` model: each sensor casts
``ir_rays`` rays from its position on the body along its direction (spread over
+-``ir_aperture``); the nearest hit at distance d of shade s reads ``s * f(d)`` (the
largest over the sensor's rays), with the inverse-square reflection curve

    g(d) = (d0 / (d + d0))^2,     f(d) = clip((g(d) - g(R)) / (1 - g(R)), 0, 1)

(f(0) = 1, f(R) = 0; R = ``ir_range``, d0 = ``ir_d0``). Darker surfaces reflect less,
so black walls (shade 0.1) read a tenth of white ones (paper 002's wall tests).

``"table"`` model, after the sampling approach of Miglino, Lund & Nolfi (1995) used by
EvoRobot*: a table ``T[distance, relative angle]`` gives a sensor's reading for an object
whose nearest point is at that distance from the sensor and at that angle off its axis;
each element contributes ``shade * T`` (bilinear lookup) and the largest contribution is
the reading. The table would be sampled on a real robot; here ``make_ir_table``
generates it from the analytic curve times an angular lobe ``max(cos a, 0)^p``, so it
is a stand-in to be replaced by measured samples when available.

Ambient light (Khepera IR sensors in passive mode): light l of intensity I_l at
distance d from a sensor, at angle a off its axis, contributes
``I_l * max(cos a, 0) * f_light(d)`` with the same curve shape (``light_d0``,
``light_range``); contributions add and the sum is clipped to 1. Optional occlusion:
a wall crossing the segment from the robot centre to the light switches it off for all
sensors (centre, not per sensor, to keep the cost at L x W).

Floor sensors read the grey level of the zone under them: zones are painted in order,
rectangles first, then circles, a later zone covering an earlier one; elsewhere the
arena's ``floor_level``.

Linear camera: ``n`` pixels equally spaced over the field of view (pixel 0 leftmost),
each a ray from the robot centre returning the shade of what it hits (a black stripe on
a wall is a wall segment of shade ~0); sectors average consecutive pixels
(64 pixels / 3 sectors: 22, 21, 21).

Rangefinders (Kheperax's lasers, Lehman & Stanley's 2011 rangefinders): one ray per
``Robot.range_angles`` entry from the robot centre; the reading is the distance to the
nearest wall or cylinder, ``range_max`` if nothing is closer (in metres, relative
error < 3.1e-5 from ``geometry.nearest_hit``'s packing).

Bumpers (Kheperax): the nearest point of each wall or cylinder, seen from the centre at
angle a off the heading and at gap g from the body; the left bumper reads 1 when some
element has 0 <= a < 90 deg and g < ``bumper_range``, the right one when
-90 < a <= 0 deg (an element dead ahead touches both), else 0. Kheperax tests the
centre distance against the radius; the world stops a body 1e-5 m short of contact, so
a small ``bumper_range`` (1 mm) counts that as touching.

Noise (paper 002: "5% uniform noise to every value"): every output value gets its own
draw xi, uniform in [-1, 1] or standard normal, as ``x * (1 + level * xi)``
("relative") or ``x + level * xi`` ("additive"), then clipped to [0, 1].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.envs.world2d.geometry import UNROLL_MAX, cast_rays, segments_blocked
from jaxevo.numerics import matmul

IR_RAW_MAX = 1023.0
LIGHT_RAW_DARK = 500.0
LIGHT_RAW_BRIGHT = 50.0


def ir_to_raw(x):
    """Normalised IR reading [0, 1] -> Khepera counts 0..1023."""
    return x * IR_RAW_MAX


def ir_from_raw(raw):
    """Khepera IR counts 0..1023 -> normalised reading [0, 1]."""
    return raw / IR_RAW_MAX


def light_to_raw(x):
    """Normalised light [0, 1] (1 bright) -> approximate Khepera ambient counts
    (about 500 in the dark, 50 next to a lamp: lower is brighter)."""
    return LIGHT_RAW_DARK - (LIGHT_RAW_DARK - LIGHT_RAW_BRIGHT) * x


def light_from_raw(raw):
    """Approximate Khepera ambient counts -> normalised light [0, 1]."""
    return (LIGHT_RAW_DARK - raw) / (LIGHT_RAW_DARK - LIGHT_RAW_BRIGHT)


def falloff(d, d0, d_max):
    """Inverse-square response ``f(d)`` normalised to 1 at d = 0 and 0 at ``d_max``."""
    g = (d0 / (d + d0)) ** 2
    g_max = (d0 / (d_max + d0)) ** 2
    return jnp.clip((g - g_max) / (1.0 - g_max), 0.0, 1.0)


def ir_response(d, ir_range, ir_d0):
    """Analytic IR reading of a white surface at distance ``d`` (m) from the sensor."""
    return falloff(d, ir_d0, ir_range)


# Below this distance (m) a sensor touches an element (the table model's angle is then 0).
TOUCH = 1e-6


def make_ir_table(
    ir_range: float = 0.05,
    ir_d0: float = 0.01,
    *,
    n_dist: int = 26,
    n_angle: int = 37,
    lobe_power: float = 4.0,
) -> jax.Array:
    """IR lookup table (n_dist, n_angle): distance 0..ir_range x angle 0..pi.

    Generated from the analytic curve times ``max(cos a, 0)^lobe_power`` (not from real
    samples); entry [i, j] is the reading at distance ``i * ir_range / (n_dist - 1)``
    and relative angle ``j * pi / (n_angle - 1)``.
    """
    if n_dist < 2 or n_angle < 2:
        raise ValueError(
            f"make_ir_table: n_dist={n_dist}, n_angle={n_angle}: need >= 2"
        )
    d = np.linspace(0.0, ir_range, n_dist)
    a = np.linspace(0.0, np.pi, n_angle)
    g = (ir_d0 / (d + ir_d0)) ** 2
    g_max = (ir_d0 / (ir_range + ir_d0)) ** 2
    curve = np.clip((g - g_max) / (1.0 - g_max), 0.0, 1.0)
    lobe = np.maximum(np.cos(a), 0.0) ** lobe_power
    return jnp.asarray((curve[:, None] * lobe[None, :]).astype(np.float32))


def table_lookup(table, d, a, d_max):
    """Bilinear lookup of ``table`` at distances ``d`` in [0, d_max], angles a in [0, pi];
    0 beyond ``d_max``."""
    n_d, n_a = table.shape
    fd = jnp.clip(d / d_max, 0.0, 1.0) * (n_d - 1)
    fa = jnp.clip(a / jnp.pi, 0.0, 1.0) * (n_a - 1)
    i0 = jnp.clip(jnp.floor(fd), 0, n_d - 2).astype(jnp.int32)
    j0 = jnp.clip(jnp.floor(fa), 0, n_a - 2).astype(jnp.int32)
    wd, wa = fd - i0, fa - j0
    flat = table.reshape(-1)
    base = i0 * n_a + j0
    v00, v01 = flat[base], flat[base + 1]
    v10, v11 = flat[base + n_a], flat[base + n_a + 1]
    value = (1 - wd) * ((1 - wa) * v00 + wa * v01) + wd * ((1 - wa) * v10 + wa * v11)
    return jnp.where(d < d_max, value, 0.0)


def _sensor_frames(x, y, cos_h, sin_h, radius, positions, directions):
    """World positions and unit directions of sensors on the body perimeter."""
    cp, sp = jnp.cos(positions), jnp.sin(positions)
    cd, sd = jnp.cos(directions), jnp.sin(directions)
    px = x + radius * (cos_h * cp - sin_h * sp)
    py = y + radius * (sin_h * cp + cos_h * sp)
    ux = cos_h * cd - sin_h * sd
    uy = sin_h * cd + cos_h * sd
    return px, py, ux, uy


def ir_ray_geometry(x, y, heading, robot, sensors, n_rays: int):
    """Origins and directions of the IR rays, (8 * n_rays,) each, sensor-major."""
    cos_h, sin_h = jnp.cos(heading), jnp.sin(heading)
    offsets = jnp.linspace(-1.0, 1.0, n_rays) if n_rays > 1 else jnp.zeros((1,))
    directions = (
        robot.ir_directions[:, None] + sensors.ir_aperture * offsets[None, :]
    ).reshape(-1)
    positions = jnp.repeat(robot.ir_positions, n_rays)
    return _sensor_frames(x, y, cos_h, sin_h, robot.radius, positions, directions)


def ir_ray(
    x,
    y,
    heading,
    arena,
    robot,
    sensors,
    n_rays: int = 1,
    unroll_max: int = UNROLL_MAX,
    bodies=None,
):
    """IR readings (8,) of the ray model, and the per-ray hit distances (8 * n_rays,).

    ``bodies``: other robots as ``(circles (M, 3), shade (M,), mask (M,))`` (see
    ``geometry.cast_rays``), or None.
    """
    px, py, ux, uy = ir_ray_geometry(x, y, heading, robot, sensors, n_rays)
    t, shade = cast_rays(px, py, ux, uy, arena, unroll_max, bodies)
    value = shade * ir_response(t, sensors.ir_range, sensors.ir_d0)
    n = robot.ir_directions.shape[0]
    return jnp.max(value.reshape(n, n_rays), axis=-1), t


def ir_table(x, y, heading, arena, robot, sensors, bodies=None):
    """IR readings (8,) of the sampled-table model (Miglino et al. 1995); ``bodies``
    (other robots, as for ``ir_ray``) contribute as cylinders do."""
    cos_h, sin_h = jnp.cos(heading), jnp.sin(heading)
    px, py, ux, uy = _sensor_frames(
        x, y, cos_h, sin_h, robot.radius, robot.ir_positions, robot.ir_directions
    )
    px, py, ux, uy = px[:, None], py[:, None], ux[:, None], uy[:, None]
    table, d_max = sensors.ir_table, sensors.ir_range

    def lookup(vx, vy, dist, shade, mask):
        # (vx, vy): from the sensor to the element's nearest point; angle off the axis.
        # A sensor touching an element (closer than TOUCH) reads it head-on: there the
        # direction of (vx, vy) is rounding noise, which differs between backends.
        angle = jnp.arctan2(jnp.abs(ux * vy - uy * vx), ux * vx + uy * vy)
        angle = jnp.where(dist < TOUCH, 0.0, angle)
        value = shade * table_lookup(table, dist, angle, d_max)
        return jnp.max(jnp.where(mask, value, 0.0), axis=-1)

    walls = arena.walls
    ax, ay = walls[:, 0], walls[:, 1]
    ex, ey = walls[:, 2] - ax, walls[:, 3] - ay
    rx, ry = ax - px, ay - py
    s = jnp.clip(-(rx * ex + ry * ey) / jnp.maximum(ex * ex + ey * ey, 1e-20), 0, 1)
    vx, vy = rx + s * ex, ry + s * ey
    r_wall = lookup(
        vx, vy, jnp.sqrt(vx * vx + vy * vy), arena.wall_shade, arena.wall_mask
    )
    cyl = arena.cylinders
    vx, vy = cyl[:, 0] - px, cyl[:, 1] - py
    dist = jnp.maximum(jnp.sqrt(vx * vx + vy * vy) - cyl[:, 2], 0.0)
    r_cyl = lookup(vx, vy, dist, arena.cylinder_shade, arena.cylinder_mask)
    reading = jnp.maximum(r_wall, r_cyl)
    if bodies is not None:
        circles, body_shade, body_mask = bodies
        vx, vy = circles[:, 0] - px, circles[:, 1] - py
        dist = jnp.maximum(jnp.sqrt(vx * vx + vy * vy) - circles[:, 2], 0.0)
        reading = jnp.maximum(reading, lookup(vx, vy, dist, body_shade, body_mask))
    return reading


def ambient_light(
    x, y, heading, light_on, arena, robot, sensors, occlusion: bool, leds=None
):
    """Ambient light readings (S,) from every light that is on.

    ``leds``: other robots' LEDs as ``(positions (M, 2), intensity (M,))`` (0 = off;
    a masked robot has intensity 0), lights like the arena's (occluded by walls when
    ``occlusion``), or None.
    """
    cos_h, sin_h = jnp.cos(heading), jnp.sin(heading)
    px, py, ux, uy = _sensor_frames(
        x, y, cos_h, sin_h, robot.radius, robot.light_positions, robot.light_directions
    )
    lx, ly = arena.lights[:, 0], arena.lights[:, 1]
    on = light_on & arena.light_mask
    if occlusion:
        n = lx.shape[0]
        blocked = segments_blocked(
            jnp.full((n,), x), jnp.full((n,), y), lx, ly, arena.walls, arena.wall_mask
        )
        on = on & ~blocked
    gain = jnp.where(on, arena.light_intensity, 0.0)
    total = jnp.zeros(px.shape, jnp.float32)
    for k in range(lx.shape[0]):
        vx, vy = lx[k] - px, ly[k] - py
        d = jnp.sqrt(vx * vx + vy * vy)
        cos_a = (vx * ux + vy * uy) / jnp.maximum(d, 1e-9)
        total = total + gain[k] * jnp.maximum(cos_a, 0.0) * falloff(
            d, sensors.light_d0, sensors.light_range
        )
    if leds is not None:
        positions, intensity = leds
        mx, my = positions[:, 0], positions[:, 1]
        if occlusion:
            m = mx.shape[0]
            blocked = segments_blocked(
                jnp.full((m,), x),
                jnp.full((m,), y),
                mx,
                my,
                arena.walls,
                arena.wall_mask,
            )
            intensity = jnp.where(blocked, 0.0, intensity)
        vx, vy = mx[None, :] - px[:, None], my[None, :] - py[:, None]
        d = jnp.sqrt(vx * vx + vy * vy)
        cos_a = (vx * ux[:, None] + vy * uy[:, None]) / jnp.maximum(d, 1e-9)
        contrib = intensity[None, :] * jnp.maximum(cos_a, 0.0)
        contrib = contrib * falloff(d, sensors.light_d0, sensors.light_range)
        total = total + jnp.sum(contrib, axis=-1)
    return jnp.clip(total, 0.0, 1.0)


def floor_at(px, py, arena):
    """Floor grey level at points and which zones contain them.

    Zones paint in order, rectangles first, then circles; a later zone covers an
    earlier one.

    Returns:
        (level, in_rect (..., Zr) bool, in_circle (..., Zc) bool).
    """
    level = jnp.full(jnp.shape(px), arena.floor_level, jnp.float32)
    in_rect, in_circle = [], []
    for k in range(arena.rect_zones.shape[-2]):
        r = arena.rect_zones[k]
        inside = (
            (px >= r[0])
            & (px <= r[2])
            & (py >= r[1])
            & (py <= r[3])
            & arena.rect_mask[k]
        )
        level = jnp.where(inside, arena.rect_level[k], level)
        in_rect.append(inside)
    for k in range(arena.circle_zones.shape[-2]):
        c = arena.circle_zones[k]
        dx, dy = px - c[0], py - c[1]
        inside = (dx * dx + dy * dy <= c[2] * c[2]) & arena.circle_mask[k]
        level = jnp.where(inside, arena.circle_level[k], level)
        in_circle.append(inside)
    return level, jnp.stack(in_rect, axis=-1), jnp.stack(in_circle, axis=-1)


def ground(x, y, heading, arena, robot):
    """Floor sensor readings (G,): grey level under each sensor."""
    cos_h, sin_h = jnp.cos(heading), jnp.sin(heading)
    fx, fy = robot.ground_offsets[:, 0], robot.ground_offsets[:, 1]
    px = x + cos_h * fx - sin_h * fy
    py = y + sin_h * fx + cos_h * fy
    return floor_at(px, py, arena)[0]


def camera_angles(fov, n_pixels: int):
    """Pixel ray angles relative to the heading, pixel 0 leftmost: (n_pixels,)."""
    i = jnp.arange(n_pixels, dtype=jnp.float32)
    return fov * (0.5 - (i + 0.5) / n_pixels)


def sector_matrix(n_pixels: int, n_sectors: int) -> tuple[np.ndarray, np.ndarray]:
    """(n_pixels, n_sectors) membership (pixel i is in sector ``i * n_sectors //
    n_pixels``) and the (n_sectors,) pixel count of each sector."""
    sector = (np.arange(n_pixels) * n_sectors) // n_pixels
    onehot = (sector[:, None] == np.arange(n_sectors)[None, :]).astype(np.float32)
    return onehot, onehot.sum(axis=0)


def camera(
    x,
    y,
    heading,
    arena,
    robot,
    sensors,
    n_pixels: int,
    n_sectors: int,
    unroll_max: int = UNROLL_MAX,
    bodies=None,
):
    """Linear camera: pixels (n_pixels,) and sector means (n_sectors,); ``bodies``
    (other robots, as for ``ir_ray``, shaded as the camera sees them) or None."""
    angles = heading + camera_angles(robot.camera_fov, n_pixels)
    ox, oy = jnp.full((n_pixels,), x), jnp.full((n_pixels,), y)
    t, shade = cast_rays(
        ox, oy, jnp.cos(angles), jnp.sin(angles), arena, unroll_max, bodies
    )
    pixels = jnp.where(t <= sensors.camera_range, shade, sensors.camera_background)
    onehot, count = sector_matrix(n_pixels, n_sectors)
    return pixels, matmul(pixels, jnp.asarray(onehot)) / jnp.asarray(count)


def rangefinder(x, y, heading, arena, robot, sensors, unroll_max: int = UNROLL_MAX):
    """Rangefinder distances (R,) from the centre along ``robot.range_angles``."""
    angles = heading + robot.range_angles
    n = angles.shape[0]
    ox, oy = jnp.full((n,), x), jnp.full((n,), y)
    t, _ = cast_rays(ox, oy, jnp.cos(angles), jnp.sin(angles), arena, unroll_max)
    return jnp.minimum(t, sensors.range_max)


def bumpers(x, y, heading, arena, robot, sensors):
    """Left and right bumper contacts (2,) in {0, 1}."""
    cos_h, sin_h = jnp.cos(heading), jnp.sin(heading)
    ax, ay = arena.walls[:, 0], arena.walls[:, 1]
    ex, ey = arena.walls[:, 2] - ax, arena.walls[:, 3] - ay
    rx, ry = x - ax, y - ay
    u = jnp.clip((rx * ex + ry * ey) / jnp.maximum(ex * ex + ey * ey, 1e-20), 0.0, 1.0)
    wx, wy = ax + u * ex - x, ay + u * ey - y
    w_gap = jnp.sqrt(wx * wx + wy * wy) - robot.radius
    cx, cy = arena.cylinders[:, 0] - x, arena.cylinders[:, 1] - y
    c_dist = jnp.sqrt(cx * cx + cy * cy)
    c_gap = c_dist - arena.cylinders[:, 2] - robot.radius
    vx = jnp.concatenate([wx, cx])
    vy = jnp.concatenate([wy, cy])
    gap = jnp.concatenate([w_gap, c_gap])
    on = jnp.concatenate([arena.wall_mask, arena.cylinder_mask])
    forward = vx * cos_h + vy * sin_h
    left = -vx * sin_h + vy * cos_h
    touch = on & (gap < sensors.bumper_range) & (forward > 0.0)
    hit_left = jnp.any(touch & (left >= 0.0))
    hit_right = jnp.any(touch & (left <= 0.0))
    return jnp.stack([hit_left, hit_right]).astype(jnp.float32)


def add_noise(key, values, level, kind: str, mode: str):
    """Sensor noise on an array in [0, 1]; the result is clipped to [0, 1]."""
    if kind == "none" or values.size == 0:
        return values
    if kind == "uniform":
        xi = jax.random.uniform(key, values.shape, minval=-1.0, maxval=1.0)
    elif kind == "gaussian":
        xi = jax.random.normal(key, values.shape)
    else:
        raise ValueError(
            f"noise={kind!r}: choose one of ('none', 'uniform', 'gaussian')"
        )
    noisy = values * (1.0 + level * xi) if mode == "relative" else values + level * xi
    return jnp.clip(noisy, 0.0, 1.0)
