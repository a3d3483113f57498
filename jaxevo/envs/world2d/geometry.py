"""Vectorised 2D geometry of the world: ray casts, clearances and swept-circle contacts.

Layout for speed: every function works on (rays or points) x (elements) arrays, the
elements being the arena's padded walls / cylinders with masks, then reduces over the
element axis; float32, no gathers, no data-dependent shapes. Under ``vmap`` a sensor
model is then a handful of fused elementwise + row-reduction kernels (an unrolled loop
over elements would split into hundreds of kernels per step).

Ray against segment ``a + s e`` (s in [0, 1]) from ``o`` along unit ``u``: with
``w = a - o`` and the 2D cross product ``p x q = px qy - py qx``,
``t = (w x e) / (u x e)`` and ``s = (w x u) / (u x e)``; a hit needs t >= 0, 0 <= s <= 1.

Ray against circle ``(c, r)``: with ``w = c - o``, ``b = w . u``, the nearest hit is
``t = b - sqrt(b^2 - (w . w - r^2))`` when the discriminant is >= 0 and t >= 0.

Swept circle (radius r, centre moving ``p0 + t d``, t in [0, 1]) against a segment =
the point against the segment's capsule of radius r: the two side lines offset by r,
the two end caps (circles of radius r), plus an "already touching and moving inward"
test so floating-point contact never lets the body sink in.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

INF = jnp.inf
SHADE_LEVELS = 255  # shades resolve to 1/255, the 256 grey levels of a camera pixel
_SHADE_BITS = 0xFF
# Bit pattern of +inf: what a ray that hits nothing packs to (see ``nearest_hit``).
_PACKED_NONE = 0x7F800000
# Default of ``WorldConfig.unroll_max``: arenas with up to this many walls + cylinders
# are unrolled over their elements (see ``cast_rays``).
UNROLL_MAX = 64


def _wall_parts(walls: jax.Array):
    ax, ay, bx, by = walls[..., 0], walls[..., 1], walls[..., 2], walls[..., 3]
    return ax, ay, bx - ax, by - ay


def ray_walls(ox, oy, ux, uy, walls, mask) -> jax.Array:
    """Distance along each ray to each wall, inf where missed: (R,) rays -> (R, W)."""
    o = [v[:, None] for v in (ox, oy, ux, uy)]
    return _ray_wall(*o, walls[None], mask[None, :])


def ray_circles(ox, oy, ux, uy, circles, mask) -> jax.Array:
    """Distance along each ray to each circle, inf where missed: (R,) -> (R, C)."""
    o = [v[:, None] for v in (ox, oy, ux, uy)]
    return _ray_circle(*o, circles[None], mask[None, :])


def _pack(t, shade):
    """Shade (quantised to 1/255) in the 8 low mantissa bits of a distance >= 0."""
    q = jnp.round(jnp.clip(shade, 0.0, 1.0) * SHADE_LEVELS).astype(jnp.int32)
    return (jax.lax.bitcast_convert_type(t, jnp.int32) & ~_SHADE_BITS) | q


def nearest_hit(t_walls, t_circles, wall_shade, circle_shade):
    """Nearest distance per ray and the shade of what it hits (0 where nothing).

    One min-reduction finds both: the shade, quantised to ``round(255 * shade) / 255``,
    rides in the 8 low mantissa bits of each non-negative float32 distance, whose int32
    bit patterns order like the floats. The distance keeps 15 mantissa bits (relative
    error < 3.1e-5); exact ties go to the darker shade.
    """
    packed = jnp.minimum(
        jnp.min(_pack(t_walls, wall_shade), axis=-1),
        jnp.min(_pack(t_circles, circle_shade), axis=-1),
    )
    return _unpack(packed)


def _unpack(packed):
    """Inverse of the packing: (distance, shade) with shade 0 where nothing is hit."""
    t_min = jax.lax.bitcast_convert_type(packed & ~_SHADE_BITS, jnp.float32)
    shade = (packed & _SHADE_BITS).astype(jnp.float32) / SHADE_LEVELS
    return t_min, jnp.where(jnp.isfinite(t_min), shade, 0.0)


def _ray_wall(ox, oy, ux, uy, wall, on):
    """Distance along rays (R,) to one wall (4,), inf where missed or masked."""
    ax, ay = wall[..., 0], wall[..., 1]
    ex, ey = wall[..., 2] - ax, wall[..., 3] - ay
    wx, wy = ax - ox, ay - oy
    inv = 1.0 / (ux * ey - uy * ex)
    t = (wx * ey - wy * ex) * inv
    s = (wx * uy - wy * ux) * inv
    return jnp.where((t >= 0.0) & (s >= 0.0) & (s <= 1.0) & on, t, INF)


def _ray_circle(ox, oy, ux, uy, circle, on):
    """Distance along rays (R,) to one circle (3,), inf where missed or masked."""
    wx, wy = circle[..., 0] - ox, circle[..., 1] - oy
    b = wx * ux + wy * uy
    disc = b * b - (wx * wx + wy * wy - circle[..., 2] * circle[..., 2])
    t = b - jnp.sqrt(jnp.maximum(disc, 0.0))
    return jnp.where((disc >= 0.0) & (t >= 0.0) & on, t, INF)


def cast_rays(ox, oy, ux, uy, arena, unroll_max: int = UNROLL_MAX, bodies=None):
    """Ray cast against every wall and cylinder: (t (R,), shade (R,)), t inf if none.

    Up to ``unroll_max`` elements the cast is unrolled over them: every operation is
    then elementwise on (R,) under a population ``vmap``, which fuses into a few
    kernels vectorised over robots (2-3x faster on CPU than the (R, elements) layout
    with its short reductions, when the arena is shared by the population). Larger
    arenas, or ``unroll_max=0``, use the (R, elements) layout, which is faster when
    every robot has its own arena (a vmap over arenas: 2.5x on CPU).

    ``bodies``: optional moving circles ``(circles (M, 3), shade (M,), mask (M,))``,
    the other robots of a swarm, cast in the (R, M) layout and merged into the same
    packed minimum. ``None`` (the single-robot world) traces the same operations as
    before bodies existed.
    """
    packed = _cast_packed(ox, oy, ux, uy, arena, unroll_max)
    if bodies is not None:
        circles, body_shade, body_mask = bodies
        tb = ray_circles(ox, oy, ux, uy, circles, body_mask)
        packed = jnp.minimum(packed, jnp.min(_pack(tb, body_shade[None, :]), axis=-1))
    return _unpack(packed)


def _cast_packed(ox, oy, ux, uy, arena, unroll_max: int):
    """The packed (distance, shade) minimum over the arena's walls and cylinders."""
    n_walls, n_cyl = arena.walls.shape[-2], arena.cylinders.shape[-2]
    if n_walls + n_cyl > unroll_max:
        tw = ray_walls(ox, oy, ux, uy, arena.walls, arena.wall_mask)
        tc = ray_circles(ox, oy, ux, uy, arena.cylinders, arena.cylinder_mask)
        return jnp.minimum(
            jnp.min(_pack(tw, arena.wall_shade), axis=-1),
            jnp.min(_pack(tc, arena.cylinder_shade), axis=-1),
        )
    packed = jnp.full(jnp.shape(ox), _PACKED_NONE, jnp.int32)
    for k in range(n_walls):
        t = _ray_wall(ox, oy, ux, uy, arena.walls[k], arena.wall_mask[k])
        packed = jnp.minimum(packed, _pack(t, arena.wall_shade[k]))
    for k in range(n_cyl):
        t = _ray_circle(ox, oy, ux, uy, arena.cylinders[k], arena.cylinder_mask[k])
        packed = jnp.minimum(packed, _pack(t, arena.cylinder_shade[k]))
    return packed


def segments_blocked(px, py, qx, qy, walls, mask) -> jax.Array:
    """True where the segment p -> q (shapes (K,)) crosses a wall (strictly inside)."""
    ax, ay, ex, ey = _wall_parts(walls)
    dx, dy = (qx - px)[:, None], (qy - py)[:, None]
    wx = ax[None, :] - px[:, None]
    wy = ay[None, :] - py[:, None]
    inv = 1.0 / (dx * ey - dy * ex)
    t = (wx * ey - wy * ex) * inv
    s = (wx * dy - wy * dx) * inv
    cross = (t > 0.0) & (t < 1.0) & (s >= 0.0) & (s <= 1.0) & mask[None, :]
    return jnp.any(cross, axis=-1)


def clearance(px, py, arena) -> jax.Array:
    """Distance from points (K,) to the nearest wall or cylinder surface: (K,)."""
    ax, ay, ex, ey = _wall_parts(arena.walls)
    rx, ry = px[:, None] - ax, py[:, None] - ay
    u = jnp.clip((rx * ex + ry * ey) / jnp.maximum(ex * ex + ey * ey, 1e-20), 0.0, 1.0)
    d2 = (rx - u * ex) ** 2 + (ry - u * ey) ** 2
    dw = jnp.sqrt(jnp.min(jnp.where(arena.wall_mask, d2, INF), axis=-1))
    cx, cy, cr = arena.cylinders[:, 0], arena.cylinders[:, 1], arena.cylinders[:, 2]
    dc = jnp.sqrt((px[:, None] - cx) ** 2 + (py[:, None] - cy) ** 2) - cr
    dc = jnp.min(jnp.where(arena.cylinder_mask, dc, INF), axis=-1)
    return jnp.minimum(dw, dc)


def _circle_entry(wx, wy, dx, dy, rad):
    """First t in [0, 1] at which p0 + t d enters a circle; w = p0 - centre."""
    a = dx * dx + dy * dy
    b = wx * dx + wy * dy
    c = wx * wx + wy * wy - rad * rad
    disc = b * b - a * c
    t = (-b - jnp.sqrt(jnp.maximum(disc, 0.0))) / jnp.maximum(a, 1e-30)
    # From outside (c >= 0), approaching (b < 0); touching and moving inward is t = 0.
    enter = (c >= 0.0) & (b < 0.0) & (disc >= 0.0) & (t <= 1.0)
    inside_inward = (c < 0.0) & (b < 0.0)
    return jnp.where(inside_inward, 0.0, jnp.where(enter, jnp.maximum(t, 0.0), INF))


def _swept_wall(p0x, p0y, dx, dy, radius, wall, on):
    """First contact fraction of the swept circle with one wall (4,) (inf: none)."""
    ax, ay = wall[..., 0], wall[..., 1]
    ex, ey = wall[..., 2] - ax, wall[..., 3] - ay
    len2 = ex * ex + ey * ey
    inv_len = jax.lax.rsqrt(jnp.maximum(len2, 1e-24))
    nx, ny = -ey * inv_len, ex * inv_len
    rx, ry = p0x - ax, p0y - ay
    s0 = rx * nx + ry * ny
    sd = dx * nx + dy * ny
    sign = jnp.where(s0 >= 0.0, 1.0, -1.0)
    h0, hd = sign * s0, sign * sd
    t_side = (h0 - radius) / jnp.where(hd < 0.0, -hd, 1.0)
    proj = rx * ex + ry * ey
    along = proj + t_side * (dx * ex + dy * ey)
    side_ok = (
        (hd < 0.0) & (h0 >= radius) & (t_side <= 1.0) & (along >= 0.0) & (along <= len2)
    )
    # Overlapping the band next to the segment interior and moving inward: t = 0.
    band = (hd < 0.0) & (h0 < radius) & (proj >= 0.0) & (proj <= len2)
    t_side = jnp.where(side_ok, t_side, jnp.where(band, 0.0, INF))
    t_a = _circle_entry(rx, ry, dx, dy, radius)
    t_b = _circle_entry(rx - ex, ry - ey, dx, dy, radius)
    return jnp.where(on, jnp.minimum(t_side, jnp.minimum(t_a, t_b)), INF)


def _swept_cylinder(p0x, p0y, dx, dy, radius, cylinder, on):
    """First contact fraction of the swept circle with one cylinder (3,) (inf: none)."""
    t = _circle_entry(
        p0x - cylinder[..., 0],
        p0y - cylinder[..., 1],
        dx,
        dy,
        cylinder[..., 2] + radius,
    )
    return jnp.where(on, t, INF)


def swept_contact(
    p0x, p0y, dx, dy, radius, arena, unroll_max: int = UNROLL_MAX
) -> jax.Array:
    """First fraction t in [0, 1] of the move p0 -> p0 + d at which a circle of
    ``radius`` touches a wall or cylinder; inf if the move is free. Scalars in.

    Unrolled over the elements up to ``unroll_max`` of them (see ``cast_rays``).
    """
    walls, cylinders = arena.walls, arena.cylinders
    move = (p0x, p0y, dx, dy, radius)
    if walls.shape[-2] + cylinders.shape[-2] > unroll_max:
        t_wall = jnp.min(_swept_wall(*move, walls, arena.wall_mask))
        t_cyl = jnp.min(_swept_cylinder(*move, cylinders, arena.cylinder_mask))
        return jnp.minimum(t_wall, t_cyl)
    t = jnp.full(jnp.shape(p0x), INF, jnp.float32)
    for k in range(walls.shape[-2]):
        t = jnp.minimum(t, _swept_wall(*move, walls[k], arena.wall_mask[k]))
    for k in range(cylinders.shape[-2]):
        t = jnp.minimum(t, _swept_cylinder(*move, cylinders[k], arena.cylinder_mask[k]))
    return t


def pair_stops(px, py, dx, dy, frac, radius, skin) -> jax.Array:
    """Latest safe stop (K, K) of each robot pair, inf where the pair never touches.

    Robot i moves ``p_i + min(t, frac_i) d_i`` over the step's time t in [0, 1] (it
    stops at ``frac_i``). For a pair with ``lo = min(frac_i, frac_j)`` and ``hi``
    the larger: on [0, lo] both move (relative motion ``d_i - d_j``), on [lo, hi] only
    the one with the larger fraction does. Entry [i, j] is the first time the two
    bodies (equal ``radius``) touch, minus ``skin`` metres of the relative motion
    along that piece, clipped at 0; the diagonal is inf. Symmetric.
    """
    wx = px[:, None] - px[None, :]
    wy = py[:, None] - py[None, :]
    vx = dx[:, None] - dx[None, :]
    vy = dy[:, None] - dy[None, :]
    fi, fj = frac[:, None], frac[None, :]
    lo, hi = jnp.minimum(fi, fj), jnp.maximum(fi, fj)
    reach = 2.0 * radius
    s1 = _circle_entry(wx, wy, lo * vx, lo * vy, reach)
    c1 = jnp.where(jnp.isfinite(s1), lo * s1, INF)
    i_moves = fi > fj
    mx = jnp.where(i_moves, dx[:, None], -dx[None, :])
    my = jnp.where(i_moves, dy[:, None], -dy[None, :])
    span = hi - lo
    s2 = _circle_entry(wx + lo * vx, wy + lo * vy, span * mx, span * my, reach)
    c2 = jnp.where(jnp.isfinite(s2), lo + span * s2, INF)
    first = jnp.isfinite(c1)
    contact = jnp.where(first, c1, c2)
    speed = jnp.sqrt(jnp.where(first, vx * vx + vy * vy, mx * mx + my * my))
    stop = jnp.maximum(contact - skin / jnp.maximum(speed, 1e-12), 0.0)
    k = px.shape[0]
    off_diagonal = ~jnp.eye(k, dtype=bool)
    return jnp.where(jnp.isfinite(contact) & off_diagonal, stop, INF)


def resolve_pairs(px, py, dx, dy, frac, radius, skin, rounds: int) -> jax.Array:
    """Stop fractions (K,) at which no two robots touch during their moves.

    Starts from ``frac`` (each robot's wall stop) and lowers each robot's fraction to
    its earliest ``pair_stops`` until nothing changes: a fixed point has no contact
    left (a contact needs one robot moving at that time, and it would be lowered).
    After ``rounds`` rounds, a robot still in a contact is sent back to its start
    (fraction 0; the starts never overlap); each such round stops at least one more
    robot, so at most ``rounds + K + 1`` rounds run (``lax.while_loop``).
    """
    k = px.shape[0]

    def body(carry):
        f, n, _ = carry
        limit = jnp.min(pair_stops(px, py, dx, dy, f, radius, skin), axis=1)
        hit = jnp.isfinite(limit)
        lowered = jnp.where(n >= rounds, 0.0, jnp.minimum(f, limit))
        new = jnp.where(hit, lowered, f)
        return new, n + 1, jnp.any(new < f)

    def cond(carry):
        _, n, changed = carry
        return changed & (n < rounds + k + 1)

    init = (frac, jnp.zeros((), jnp.int32), jnp.ones((), bool))
    f, _, _ = jax.lax.while_loop(cond, body, init)
    return f
