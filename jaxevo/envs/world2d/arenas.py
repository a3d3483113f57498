"""Arena builders for every paper arena, and random layouts for robustness tests.

Units are metres. The papers give no coordinates; every layout below is
*(reconstructed)* from their text and figures' captions, with sizes as arguments.

* ``ens3_arena(level)`` (paper 000, ENS3, Khepera): a 1 m x 1 m box (the Khepera
  Simulator's world size) growing harder with the level, as the paper grows its arenas:
  0 plain box; 1 + two walls meeting the box at 45 degrees (acute wedges) and a central
  diamond; 2 + a narrow open alley (1.6 robot diameters wide) and three small
  cylinders; 3 + two dead ends (blind alleys). ``n_lights`` adds up to 3 lamps for the
  phototaxis experiment.
* ``foraging_arena()`` (paper 001, EvoRobot*, e-puck): a square of 4 walls, 3 healthy
  food zones (black floor circles found by the ground sensors), 4 groups of 3 lights
  (poison).
* ``rl_arena()`` / ``lightswitch_arena()`` (paper 002, Khepera): a white rectangle with a
  light bulb at the left end and a black vertical stripe (a wall segment of shade 0) in
  the middle of the right wall. RL task: grey reward areas at both ends (the task picks
  the active one by setting the other's level to the floor's), robot on the centre line
  facing the stripe, starting in the centre third. Light-switch task: grey area under
  the light, black switch area under the stripe, light off at start; with a ``key`` the
  switch (with its stripe) and the light (with its grey area) are placed at random
  along the walls without overlap (paper 002's spatial test).
* Mazes (``jaxevo_tasks.maze``): ``kheperax_arena("standard")`` is Kheperax's unit
  maze (its wall segments as published in its ``maze_maps.py``, plus the 4 borders),
  start (0.15, 0.15) facing +y; ``hard_maze_arena()`` / ``medium_maze_arena()`` are
  Lehman & Stanley's (2011) hard and medium maps (their maze files' segments, in map
  units / 100, i.e. metres for 1 unit = 1 cm, y flipped so the map's top is up); the
  goals are returned by ``maze_goal(name)``; ``trap_maze_arena()`` is a small deceptive
  maze of our own (a cup-shaped trap between the start and the goal).
* ``random_arena(key)``: a box with random interior walls, cylinders, shades, lights and
  floor zones, every count random up to static maxima (vmappable over keys).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.envs.world2d.params import BLACK, GREY, WHITE, Arena, make_arena

ENS3_LEVELS = (0, 1, 2, 3)
STRIPE_SHADE = 0.0


def box_walls(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    """The 4 walls of an axis-aligned box, counter-clockwise from the bottom."""
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


def _polygon(points) -> list[list[float]]:
    return [[*points[i], *points[(i + 1) % len(points)]] for i in range(len(points))]


def ens3_arena(level: int, *, n_lights: int = 0, wall_shade: float = WHITE) -> Arena:
    """ENS3's growing Khepera arenas, level 0 (plain box) to 3 (dead ends)."""
    if level not in ENS3_LEVELS:
        raise ValueError(f"ens3_arena: level={level!r}, choose one of {ENS3_LEVELS}")
    if not 0 <= n_lights <= 3:
        raise ValueError(f"ens3_arena: n_lights={n_lights}, choose 0 to 3")
    walls = box_walls(0.0, 0.0, 1.0, 1.0)
    cylinders: list[list[float]] = []
    if level >= 1:
        walls += [[0.0, 0.65, 0.25, 0.9], [1.0, 0.35, 0.75, 0.1]]  # 45-degree wedges
        walls += _polygon([(0.5, 0.4), (0.6, 0.5), (0.5, 0.6), (0.4, 0.5)])
    if level >= 2:
        walls += [[0.75, 0.6, 0.75, 0.9], [0.84, 0.6, 0.84, 0.9]]  # open narrow alley
        cylinders += [[0.2, 0.3, 0.025], [0.3, 0.12, 0.025], [0.65, 0.25, 0.025]]
    if level >= 3:
        walls += [[0.0, 0.45, 0.2, 0.45], [0.0, 0.35, 0.2, 0.35]]  # dead end, left
        walls += [[0.45, 0.0, 0.45, 0.2], [0.55, 0.0, 0.55, 0.2]]  # dead end, bottom
    lights = [[0.15, 0.15], [0.85, 0.85], [0.85, 0.15]][:n_lights]
    return make_arena(
        walls,
        wall_shade=wall_shade,
        cylinders=cylinders,
        lights=lights,
        bounds=(0.0, 0.0, 1.0, 1.0),
        start_region=(0.05, 0.05, 0.95, 0.95),
        max_lights=3,
    )


def foraging_arena(*, size: float = 1.0, wall_shade: float = WHITE) -> Arena:
    """Paper 001's e-puck arena: 4 walls, 3 food zones, 4 groups of 3 lights."""
    s = size
    food = [[0.5 * s, 0.8 * s, 0.1 * s], [0.2 * s, 0.3 * s, 0.1 * s]]
    food += [[0.8 * s, 0.3 * s, 0.1 * s]]
    groups = [(0.2 * s, 0.8 * s), (0.8 * s, 0.8 * s), (0.5 * s, 0.45 * s)]
    groups += [(0.5 * s, 0.12 * s)]
    angles = np.deg2rad([90.0, 210.0, 330.0])
    lights = [
        [gx + 0.03 * s * np.cos(a), gy + 0.03 * s * np.sin(a)]
        for gx, gy in groups
        for a in angles
    ]
    return make_arena(
        box_walls(0.0, 0.0, s, s),
        wall_shade=wall_shade,
        lights=lights,
        circle_zones=food,
        circle_level=0.0,
        bounds=(0.0, 0.0, s, s),
        start_region=(0.05 * s, 0.05 * s, 0.95 * s, 0.95 * s),
    )


def _split_rect_walls(length, width, stripe_wall, stripe_centre, stripe_width, shade):
    """12 segments: each wall of a length x width box in 3 parts around a span; the
    span on ``stripe_wall`` (0 bottom, 1 right, 2 top, 3 left) is the black stripe."""
    corners = jnp.array(
        [[0.0, 0.0], [length, 0.0], [length, width], [0.0, width], [0.0, 0.0]],
        jnp.float32,
    )
    walls, shades = [], []
    for k in range(4):
        a, b = corners[k], corners[k + 1]
        wall_len = jnp.linalg.norm(b - a)
        lo = jnp.clip(stripe_centre - 0.5 * stripe_width, 0.0, wall_len) / wall_len
        hi = jnp.clip(stripe_centre + 0.5 * stripe_width, 0.0, wall_len) / wall_len
        p_lo, p_hi = a + lo * (b - a), a + hi * (b - a)
        walls += [jnp.concatenate([a, p_lo]), jnp.concatenate([p_lo, p_hi])]
        walls += [jnp.concatenate([p_hi, b])]
        middle = jnp.where(stripe_wall == k, STRIPE_SHADE, shade)
        shades += [jnp.asarray(shade, jnp.float32), middle, jnp.asarray(shade)]
    return jnp.stack(walls), jnp.stack(shades).astype(jnp.float32)


def _wall_point(length, width, wall, s, inset):
    """Point at arc length s along wall k of the box (walls run counter-clockwise from
    the bottom-left corner), ``inset`` into the arena."""
    xs = jnp.array([s, length - inset, length - s, inset])
    ys = jnp.array([inset, s, width - inset, width - s])
    onehot = jnp.arange(4) == wall
    return jnp.sum(jnp.where(onehot, xs, 0.0)), jnp.sum(jnp.where(onehot, ys, 0.0))


def _wall_zone(length, width, wall, s, span, depth):
    """Axis-aligned floor rectangle against wall k, centred at arc length s."""
    a, b = s - 0.5 * span, s + 0.5 * span
    rects = jnp.array(
        [
            [a, 0.0, b, depth],
            [length - depth, a, length, b],
            [length - b, width - depth, length - a, width],
            [0.0, width - b, depth, width - a],
        ]
    )
    return jnp.sum(jnp.where((jnp.arange(4) == wall)[:, None], rects, 0.0), axis=0)


def _paper002_arena(
    rects,
    rect_level,
    light_xy,
    light_on,
    stripe_wall,
    stripe_centre,
    length,
    width,
    stripe_width,
    wall_shade,
    start_region,
    start_heading,
) -> Arena:
    walls, shades = _split_rect_walls(
        length, width, stripe_wall, stripe_centre, stripe_width, wall_shade
    )
    arena = make_arena(
        np.zeros((12, 4)),
        cylinders=(),
        lights=[[0.0, 0.0]],
        rect_zones=np.zeros((len(rect_level), 4)),
        rect_level=rect_level,
        bounds=(0.0, 0.0, length, width),
        start_region=start_region,
        start_heading=start_heading,
    )
    return arena.replace(
        walls=walls,
        wall_shade=shades,
        lights=jnp.stack(light_xy)[None, :].astype(jnp.float32),
        light_on=jnp.asarray([light_on]),
        rect_zones=jnp.asarray(rects, jnp.float32),
    )


def rl_arena(
    *,
    reward_side: str = "both",
    length: float = 0.6,
    width: float = 0.3,
    area_length: float = 0.1,
    stripe_width: float = 0.06,
    wall_shade: float = WHITE,
) -> Arena:
    """Paper 002's reinforcement-learning arena (use with ``line_motion=True``).

    Rect zone 0 is the reward area at the left end (under the light), zone 1 at the
    right end (under the stripe); ``reward_side`` ``"left"`` / ``"right"`` paints the
    other one as plain floor, ``"both"`` shows both grey. The robot starts on the centre
    line, in the centre third, facing the stripe (+x).
    """
    sides = {"both": (GREY, GREY), "left": (GREY, 1.0), "right": (1.0, GREY)}
    if reward_side not in sides:
        raise ValueError(
            f"rl_arena: reward_side={reward_side!r}, choose one of {sorted(sides)}"
        )
    rects = [[0.0, 0.0, area_length, width], [length - area_length, 0.0, length, width]]
    return _paper002_arena(
        rects,
        sides[reward_side],
        (jnp.float32(0.01), jnp.float32(0.5 * width)),
        True,
        1,
        0.5 * width,
        length,
        width,
        stripe_width,
        wall_shade,
        (length / 3.0, 0.5 * width, 2.0 * length / 3.0, 0.5 * width),
        (0.0, 0.0),
    )


@functools.partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _random_lightswitch_layout(key, length, width, area_span, area_depth):
    """Random wall / position of the light area and the switch area, not overlapping."""
    n = 16
    flat = jax.random.uniform(key, (n, 4))
    walls = jnp.minimum(jnp.floor(flat[:, :2] * 4), 3).astype(jnp.int32)
    wall_len = jnp.where(walls % 2 == 0, length, width)
    half = 0.5 * area_span + area_depth
    s = half + flat[:, 2:] * jnp.maximum(wall_len - 2.0 * half, 0.0)
    zone = jax.vmap(lambda w, p: _wall_zone(length, width, w, p, area_span, area_depth))
    light_rect, switch_rect = zone(walls[:, 0], s[:, 0]), zone(walls[:, 1], s[:, 1])
    overlap = (
        (light_rect[:, 0] < switch_rect[:, 2])
        & (switch_rect[:, 0] < light_rect[:, 2])
        & (light_rect[:, 1] < switch_rect[:, 3])
        & (switch_rect[:, 1] < light_rect[:, 3])
    )
    ok = ~overlap
    onehot = jnp.arange(n) == jnp.where(jnp.any(ok), jnp.argmax(ok), n - 1)

    def pick(v):
        mask = onehot.reshape((n,) + (1,) * (v.ndim - 1))
        return jnp.sum(jnp.where(mask, v, 0), axis=0)

    rects = jnp.stack([pick(light_rect), pick(switch_rect)])
    light = _wall_point(length, width, pick(walls[:, 0]), pick(s[:, 0]), 0.01)
    return rects, light, pick(walls[:, 1]), pick(s[:, 1])


def lightswitch_arena(
    key: jax.Array | None = None,
    *,
    length: float = 0.6,
    width: float = 0.3,
    area_depth: float = 0.1,
    area_span: float = 0.12,
    stripe_width: float = 0.06,
    wall_shade: float = WHITE,
) -> Arena:
    """Paper 002's light-switch arena; light 0 starts off.

    Rect zone 0 is the grey area under the light (fitness), zone 1 the black switch area
    under the stripe. Without ``key``: light at the left end, stripe and switch at the
    right end, both areas across the whole width. With ``key``: each placed at random
    along the walls (``area_span`` wide), re-drawn until they do not overlap
    (jit/vmap-able; 16 draws, the last kept if all overlap).
    """
    if key is None:
        rects = [
            [0.0, 0.0, area_depth, width],
            [length - area_depth, 0.0, length, width],
        ]
        light = (jnp.float32(0.01), jnp.float32(0.5 * width))
        stripe_wall, stripe_centre = 1, 0.5 * width
    else:
        rects, light, stripe_wall, stripe_centre = _random_lightswitch_layout(
            key, float(length), float(width), float(area_span), float(area_depth)
        )
    return _paper002_arena(
        rects,
        (GREY, 0.0),
        light,
        False,
        stripe_wall,
        stripe_centre,
        length,
        width,
        stripe_width,
        wall_shade,
        (0.05, 0.05, length - 0.05, width - 0.05),
        (-np.pi, np.pi),
    )


@functools.partial(
    jax.jit,
    static_argnames=(
        "size",
        "max_walls",
        "max_cylinders",
        "max_lights",
        "max_circle_zones",
        "max_rect_zones",
        "wall_length",
        "cylinder_radius",
    ),
)
def _random_arena(
    key,
    size,
    max_walls,
    max_cylinders,
    max_lights,
    max_circle_zones,
    max_rect_zones,
    wall_length,
    cylinder_radius,
) -> Arena:
    n_in = max_walls - 4
    sizes = {
        "centre": 2 * n_in,
        "angle": n_in,
        "length": n_in,
        "n": 6,
        "wall_shade": max_walls,
        "cyl_xy": 2 * max_cylinders,
        "cyl_r": max_cylinders,
        "cyl_shade": max_cylinders,
        "lights": 2 * max_lights,
        "zc_xy": 2 * max_circle_zones,
        "zc_r": max_circle_zones,
        "zr": 4 * max_rect_zones,
        "levels": max_circle_zones + max_rect_zones,
    }
    flat = jax.random.uniform(key, (sum(sizes.values()),))
    u, offset = {}, 0
    for name, n in sizes.items():
        u[name] = flat[offset : offset + n]
        offset += n

    def scale(x, lo, hi):
        return lo + x * (hi - lo)

    def count(x, n_max):  # uniform integer in 0..n_max
        return jnp.minimum(jnp.floor(x * (n_max + 1)), n_max).astype(jnp.int32)

    palette = jnp.array([WHITE, GREY, BLACK], jnp.float32)

    def shade(x):
        pick = count(x, 2)[:, None] == jnp.arange(3)
        return jnp.sum(jnp.where(pick, palette, 0.0), axis=-1)

    lo, hi = 0.05 * size, 0.95 * size
    centre = scale(u["centre"].reshape(n_in, 2), 0.1 * size, 0.9 * size)
    angle = u["angle"] * jnp.pi
    half = 0.5 * scale(u["length"], *wall_length)
    offset_xy = half[:, None] * jnp.stack([jnp.cos(angle), jnp.sin(angle)], axis=-1)
    inner = jnp.clip(
        jnp.concatenate([centre - offset_xy, centre + offset_xy], axis=-1), lo, hi
    )
    walls = jnp.concatenate([jnp.asarray(box_walls(0.0, 0.0, size, size)), inner])
    n = u["n"]
    cyl_xy = scale(u["cyl_xy"].reshape(max_cylinders, 2), 0.15 * size, 0.85 * size)
    cyl_r = scale(u["cyl_r"], *cylinder_radius)[:, None]
    zr_xy = u["zr"].reshape(max_rect_zones, 4)
    zr_a = 0.7 * zr_xy[:, :2]
    zr = jnp.concatenate([zr_a, zr_a + scale(zr_xy[:, 2:], 0.1, 0.3)], axis=-1) * size
    return Arena(
        walls=walls.astype(jnp.float32),
        wall_shade=shade(u["wall_shade"]),
        wall_mask=jnp.arange(max_walls) < 4 + count(n[0], n_in),
        cylinders=jnp.concatenate([cyl_xy, cyl_r], axis=-1),
        cylinder_shade=shade(u["cyl_shade"]),
        cylinder_mask=jnp.arange(max_cylinders) < count(n[1], max_cylinders),
        lights=scale(u["lights"].reshape(max_lights, 2), lo, hi),
        light_intensity=jnp.ones((max_lights,), jnp.float32),
        light_on=jnp.ones((max_lights,), bool),
        light_mask=jnp.arange(max_lights) < count(n[2], max_lights),
        circle_zones=jnp.concatenate(
            [
                scale(u["zc_xy"].reshape(max_circle_zones, 2), lo, hi),
                scale(u["zc_r"], 0.05 * size, 0.15 * size)[:, None],
            ],
            axis=-1,
        ),
        circle_level=u["levels"][:max_circle_zones],
        circle_mask=jnp.arange(max_circle_zones) < count(n[3], max_circle_zones),
        rect_zones=zr,
        rect_level=u["levels"][max_circle_zones:],
        rect_mask=jnp.arange(max_rect_zones) < count(n[4], max_rect_zones),
        floor_level=jnp.float32(1.0),
        bounds=jnp.array([0.0, 0.0, size, size], jnp.float32),
        start_region=jnp.array([lo, lo, hi, hi], jnp.float32),
        start_heading=jnp.array([-np.pi, np.pi], jnp.float32),
    )


def random_arena(
    key: jax.Array,
    *,
    size: float = 1.0,
    max_walls: int = 16,
    max_cylinders: int = 8,
    max_lights: int = 2,
    max_circle_zones: int = 2,
    max_rect_zones: int = 2,
    wall_length: tuple[float, float] = (0.1, 0.3),
    cylinder_radius: tuple[float, float] = (0.02, 0.06),
) -> Arena:
    """A size x size box with random interior walls, cylinders, lights and floor zones.

    The 4 box walls are always present; the number of interior walls (up to
    ``max_walls - 4``), cylinders, lights and zones is uniform from 0 to its maximum,
    the rest masked off. Shades are drawn from white / grey / black, floor levels
    uniform in [0, 1]. Jitted; ``jax.vmap`` over keys gives a batch of different arenas
    with the same static counts.
    """
    if max_walls < 4:
        raise ValueError(f"random_arena: max_walls={max_walls} must be >= 4 (the box)")
    for name, value in (
        ("max_cylinders", max_cylinders),
        ("max_lights", max_lights),
        ("max_circle_zones", max_circle_zones),
        ("max_rect_zones", max_rect_zones),
    ):
        if value < 1:
            raise ValueError(f"random_arena: {name}={value} must be >= 1")
    return _random_arena(
        key,
        float(size),
        max_walls,
        max_cylinders,
        max_lights,
        max_circle_zones,
        max_rect_zones,
        tuple(map(float, wall_length)),
        tuple(map(float, cylinder_radius)),
    )


# Kheperax's "standard" maze (kheperax/envs/maze_maps.py): interior segments; the
# unit-square borders are added by the arena builder.
KHEPERAX_STANDARD = (
    (0.25, 0.25, 0.25, 0.75),
    (0.14, 0.45, 0.0, 0.65),
    (0.25, 0.75, 0.0, 0.8),
    (0.25, 0.75, 0.66, 0.875),
    (0.355, 0.0, 0.525, 0.185),
    (0.25, 0.5, 0.75, 0.215),
    (1.0, 0.25, 0.435, 0.55),
    (0.0, 0.8, 0.0, 1.0),
    (0.355, 0.0, 1.0, 0.0),
)
KHEPERAX_START = (0.15, 0.15, np.pi / 2)
KHEPERAX_TARGET = (0.15, 0.9, 0.05)  # x, y, radius of the target tasks' goal

# Lehman & Stanley (2011) maze files, in map units (y down): borders, then walls;
# start (x, y, heading deg) and goal (x, y).
_LS_MAZES = {
    "hard": {
        "walls": (
            (5, 5, 5, 200),
            (5, 200, 200, 200),
            (200, 200, 200, 5),
            (200, 5, 5, 5),
            (5, 49, 57, 53),
            (56, 54, 56, 157),
            (57, 106, 158, 162),
            (77, 200, 108, 164),
            (5, 80, 33, 121),
            (200, 146, 87, 91),
            (56, 55, 133, 30),
        ),
        "start": (36, 184, 0.0),
        "goal": (31, 20),
        "height": 205,
    },
    "medium": {
        "walls": (
            (5, 5, 295, 5),
            (295, 5, 295, 135),
            (295, 135, 5, 135),
            (5, 135, 5, 5),
            (241, 135, 58, 65),
            (114, 5, 73, 42),
            (130, 91, 107, 46),
            (196, 5, 139, 51),
            (219, 125, 182, 63),
            (267, 5, 214, 63),
            (271, 135, 237, 88),
        ),
        "start": (30, 22, 0.0),
        "goal": (270, 100),
        "height": 140,
    },
}
LS_UNIT = 0.01  # m per map unit

# The small deceptive maze: a cup opening towards the start lies between the start
# and the goal, so the straight line to the goal (what -distance rewards) ends in it.
TRAP_WALLS = (
    (0.2, 0.55, 0.8, 0.55),
    (0.2, 0.55, 0.2, 0.35),
    (0.8, 0.55, 0.8, 0.35),
)
TRAP_START = (0.5, 0.15, np.pi / 2)
TRAP_GOAL = (0.5, 0.85)


def _fixed_start(x: float, y: float, heading: float):
    return {"start_region": (x, y, x, y), "start_heading": (heading, heading)}


def kheperax_arena(name: str = "standard") -> Arena:
    """Kheperax's standard maze in the unit square, start (0.15, 0.15) facing +y."""
    if name != "standard":
        raise ValueError(f"kheperax_arena: name={name!r}; only 'standard' is built in")
    walls = [list(w) for w in KHEPERAX_STANDARD] + box_walls(0.0, 0.0, 1.0, 1.0)
    return make_arena(
        walls, bounds=(0.0, 0.0, 1.0, 1.0), **_fixed_start(*KHEPERAX_START)
    )


def _ls_point(maze, x, y):
    return LS_UNIT * x, LS_UNIT * (maze["height"] - y)


def _ls_arena(name: str) -> Arena:
    maze = _LS_MAZES[name]
    walls = [
        [*_ls_point(maze, w[0], w[1]), *_ls_point(maze, w[2], w[3])]
        for w in maze["walls"]
    ]
    sx, sy = _ls_point(maze, *maze["start"][:2])
    # Map heading (deg, y down) -> world heading (rad, y up).
    heading = -np.deg2rad(maze["start"][2])
    x0, y0 = _ls_point(maze, 5, maze["height"] - 5)
    x1, y1 = _ls_point(maze, max(w[2] for w in maze["walls"][:4]), 5)
    return make_arena(walls, bounds=(x0, y0, x1, y1), **_fixed_start(sx, sy, heading))


def hard_maze_arena() -> Arena:
    """Lehman & Stanley's hard maze (1.95 m square; start bottom left facing +x)."""
    return _ls_arena("hard")


def medium_maze_arena() -> Arena:
    """Lehman & Stanley's medium maze (2.9 m x 1.3 m)."""
    return _ls_arena("medium")


def trap_maze_arena() -> Arena:
    """The small deceptive maze: a unit box with a cup-shaped trap facing the start."""
    walls = [list(w) for w in TRAP_WALLS] + box_walls(0.0, 0.0, 1.0, 1.0)
    return make_arena(walls, bounds=(0.0, 0.0, 1.0, 1.0), **_fixed_start(*TRAP_START))


def maze_goal(name: str) -> tuple[float, float]:
    """Goal (x, y) in metres of a maze: ``"hard"``, ``"medium"``, ``"kheperax"``,
    ``"trap"``."""
    if name in _LS_MAZES:
        return _ls_point(_LS_MAZES[name], *_LS_MAZES[name]["goal"])
    if name == "kheperax":
        return KHEPERAX_TARGET[:2]
    if name == "trap":
        return TRAP_GOAL
    raise ValueError(
        f"maze_goal: unknown maze {name!r}; choose hard, medium, kheperax or trap"
    )


ARENAS = {
    "ens3": ens3_arena,
    "foraging": foraging_arena,
    "rl": rl_arena,
    "lightswitch": lightswitch_arena,
    "kheperax": kheperax_arena,
    "hard-maze": hard_maze_arena,
    "medium-maze": medium_maze_arena,
    "trap-maze": trap_maze_arena,
}


def make_world_arena(name: str, **kwargs) -> Arena:
    """A paper arena by name: ``"ens3"`` (give ``level``), ``"foraging"``, ``"rl"``,
    ``"lightswitch"``, and the mazes ``"kheperax"``, ``"hard-maze"``,
    ``"medium-maze"``, ``"trap-maze"``."""
    if name not in ARENAS:
        raise ValueError(f"unknown arena {name!r}: choose one of {sorted(ARENAS)}")
    return ARENAS[name](**kwargs)
