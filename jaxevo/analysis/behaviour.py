"""Behaviour classification of robot trajectories, after paper 001's tables 1 and 2.

Paper 001 (the EvoRobot foraging paper, section 5, tables 1-2) decomposes each
generation's behaviour into elementary actions: the type of movement (backward,
circular, elliptical, spiral, forward), avoiding collisions, finding food areas and
avoiding lights (Yes / Sometimes / No). The paper judged them by eye; here they are
measured from a trial's poses and sensor traces so a table can be printed for every
generation of every replication.

Per trial, ``behaviour_stats`` (pure JAX: jit / vmap over trials, individuals,
generations) reduces the trace to a few numbers. With per-step forward speed
``v_t = (d_t . u_t) / max_step`` (displacement d_t projected on the heading u_t, as a
fraction of the largest step) and turn ``w_t = wrap(theta_t - theta_{t-1}) / max_turn``:

* ``mean_speed`` = mean v, ``mean_abs_speed`` = mean |v|, ``mean_turn`` = mean w,
  ``mean_abs_turn`` = mean |w|;
* ``coverage``: fraction of the cells of a ``grid x grid`` partition of the arena's
  bounds that the centre visits;
* ``collision_fraction``: fraction of steps touching an obstacle;
* ``food_fraction``: fraction of steps on a food zone (when given);
* ``light_fraction``: fraction of steps whose highest light reading is at least
  ``light_threshold`` (when given), ``light_mean`` the mean of that highest reading.

``movement`` maps the numbers to one of ``MOVEMENTS`` (first rule that holds, with the
thresholds of ``Thresholds``):

1. ``still``: ``mean_abs_speed < still_speed`` and ``mean_abs_turn < still_turn``;
2. ``spinning``: ``mean_abs_speed < spin_speed`` (turning in place);
3. ``backward``: ``mean_speed < -backward_speed``;
4. ``circular``: ``|mean_turn| >= circle_turn`` and the turning keeps one sign,
   ``|mean_turn| >= circle_bias * mean_abs_turn`` (the paper's circular / elliptical /
   spiral paths: which of the three is not told apart);
5. ``exploring``: forward with ``coverage >= explore_coverage``;
6. ``straight``: forward otherwise (the paper's "Forward").

A trial passes "avoiding collisions" when ``collision_fraction <= max_collisions``,
"finding food" when ``food_fraction >= min_food`` and "avoiding lights" when
``light_fraction <= max_light``. Over several trials ``summarize`` reports the most
common movement and, per criterion, ``Yes`` (every trial passes), ``No`` (none) or
``Sometimes``, the paper's vocabulary.
"""

from __future__ import annotations

import dataclasses
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

MOVEMENTS = ("still", "spinning", "backward", "circular", "exploring", "straight")
PAPER_WORDS = {
    "still": "Still",
    "spinning": "Spinning",
    "backward": "Backward",
    "circular": "Circular",
    "exploring": "Forward",
    "straight": "Forward",
}
TABLE_COLUMNS = (
    "Generation",
    "Movement",
    "Avoiding collisions",
    "Finding food areas",
    "Avoiding lights",
)


@struct.dataclass
class BehaviourStats:
    """Per-trial behaviour numbers (float32 scalars, or arrays for batched trials)."""

    mean_speed: jax.Array
    mean_abs_speed: jax.Array
    mean_turn: jax.Array
    mean_abs_turn: jax.Array
    coverage: jax.Array
    collision_fraction: jax.Array
    food_fraction: jax.Array
    light_fraction: jax.Array
    light_mean: jax.Array


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """Classification thresholds (fractions of the largest speed / turn per step)."""

    still_speed: float = 0.05
    still_turn: float = 0.05
    spin_speed: float = 0.15
    backward_speed: float = 0.15
    circle_turn: float = 0.15
    circle_bias: float = 0.8
    explore_coverage: float = 0.25
    max_collisions: float = 0.01
    min_food: float = 0.01
    max_light: float = 0.05


DEFAULT_THRESHOLDS = Thresholds()


def robot_limits(robot: Any) -> tuple[float, float]:
    """(largest step in m, largest turn in rad) of one control period of a world2d
    ``Robot``: ``max_speed * dt`` and ``2 * max_speed * dt / wheel_base``."""
    step = float(np.asarray(robot.max_speed) * np.asarray(robot.dt))
    return step, 2.0 * step / float(np.asarray(robot.wheel_base))


def _wrap(a: jax.Array) -> jax.Array:
    return jnp.pi - jnp.mod(jnp.pi - a, 2.0 * jnp.pi)


def behaviour_stats(
    poses: jax.Array,
    collided: jax.Array,
    bounds: jax.Array,
    *,
    max_step: float,
    max_turn: float,
    start_pose: jax.Array | None = None,
    on_food: jax.Array | None = None,
    light: jax.Array | None = None,
    light_threshold: float = 0.3,
    grid: int = 10,
) -> BehaviourStats:
    """Behaviour numbers of one trial.

    Args:
        poses: (T, 3) x, y, heading after each step.
        collided: (T,) bool, the step touched an obstacle.
        bounds: (4,) x0, y0, x1, y1 of the arena (for ``coverage``).
        max_step, max_turn: largest distance (m) and turn (rad) of one step, e.g.
            ``robot_limits(robot)``.
        start_pose: (3,) pose before the first step (default: the first pose, so the
            first step counts as no motion).
        on_food: (T,) bool or 0/1, on a food zone (default: never).
        light: (T, S) light readings, or (T,) their maximum (default: dark).
        light_threshold: a step with highest reading >= this counts as near a light.
        grid: cells per side for ``coverage``.
    """
    poses = jnp.asarray(poses, jnp.float32)
    n = poses.shape[0]
    first = poses[0] if start_pose is None else jnp.asarray(start_pose, jnp.float32)
    previous = jnp.concatenate([first[None], poses[:-1]], axis=0)
    dx, dy = poses[:, 0] - previous[:, 0], poses[:, 1] - previous[:, 1]
    speed = (dx * jnp.cos(previous[:, 2]) + dy * jnp.sin(previous[:, 2])) / max_step
    turn = _wrap(poses[:, 2] - previous[:, 2]) / max_turn
    bounds = jnp.asarray(bounds, jnp.float32)
    span = jnp.maximum(bounds[2:] - bounds[:2], 1e-9)
    cell = jnp.clip(
        jnp.floor((poses[:, :2] - bounds[:2]) / span * grid), 0, grid - 1
    ).astype(jnp.int32)
    index = cell[:, 0] * grid + cell[:, 1]
    visited = jnp.zeros((grid * grid,), bool).at[index].set(True)
    if on_food is None:
        food = jnp.zeros((n,), jnp.float32)
    else:
        food = jnp.asarray(on_food).astype(jnp.float32)
    if light is None:
        highest = jnp.zeros((n,), jnp.float32)
    else:
        light = jnp.asarray(light, jnp.float32)
        highest = jnp.max(light, axis=-1) if light.ndim == 2 else light
    return BehaviourStats(
        mean_speed=jnp.mean(speed),
        mean_abs_speed=jnp.mean(jnp.abs(speed)),
        mean_turn=jnp.mean(turn),
        mean_abs_turn=jnp.mean(jnp.abs(turn)),
        coverage=jnp.mean(visited.astype(jnp.float32)),
        collision_fraction=jnp.mean(jnp.asarray(collided).astype(jnp.float32)),
        food_fraction=jnp.mean(food),
        light_fraction=jnp.mean((highest >= light_threshold).astype(jnp.float32)),
        light_mean=jnp.mean(highest),
    )


def _scalars(stats: BehaviourStats) -> dict[str, float]:
    values = {
        f.name: np.asarray(getattr(stats, f.name)) for f in dataclasses.fields(stats)
    }
    for name, value in values.items():
        if value.ndim != 0:
            raise ValueError(
                f"classify takes one trial's BehaviourStats; {name} has shape "
                f"{value.shape}: use summarize for a batch of trials"
            )
    return {k: float(v) for k, v in values.items()}


def movement(stats: BehaviourStats, thresholds: Thresholds = DEFAULT_THRESHOLDS) -> str:
    """The movement type of one trial, one of ``MOVEMENTS`` (rules in the docstring)."""
    s, t = _scalars(stats), thresholds
    if s["mean_abs_speed"] < t.still_speed and s["mean_abs_turn"] < t.still_turn:
        return "still"
    if s["mean_abs_speed"] < t.spin_speed:
        return "spinning"
    if s["mean_speed"] < -t.backward_speed:
        return "backward"
    if abs(s["mean_turn"]) >= t.circle_turn and abs(s["mean_turn"]) >= (
        t.circle_bias * s["mean_abs_turn"]
    ):
        return "circular"
    if s["coverage"] >= t.explore_coverage:
        return "exploring"
    return "straight"


def classify(
    stats: BehaviourStats, thresholds: Thresholds = DEFAULT_THRESHOLDS
) -> dict:
    """Labels of one trial: ``movement`` and the three pass / fail criteria (bools)."""
    s, t = _scalars(stats), thresholds
    return {
        "movement": movement(stats, thresholds),
        "avoiding_collisions": s["collision_fraction"] <= t.max_collisions,
        "finding_food": s["food_fraction"] >= t.min_food,
        "avoiding_lights": s["light_fraction"] <= t.max_light,
    }


def _index(stats: BehaviourStats, i: int) -> BehaviourStats:
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[i], stats)


def _word(passes: Sequence[bool]) -> str:
    if all(passes):
        return "Yes"
    if not any(passes):
        return "No"
    return "Sometimes"


def summarize(
    stats: BehaviourStats, thresholds: Thresholds = DEFAULT_THRESHOLDS
) -> dict[str, Any]:
    """One row of the paper's table from a batch of trials (leading axis = trials).

    Returns:
        ``movement`` (most common over trials; ties: the first in ``MOVEMENTS``),
        ``avoiding_collisions``, ``finding_food``, ``avoiding_lights`` as
        ``"Yes"`` / ``"Sometimes"`` / ``"No"``, and ``trials``.
    """
    n = np.shape(np.asarray(stats.mean_speed))
    if len(n) != 1 or n[0] < 1:
        raise ValueError(
            f"summarize takes stats with one leading trials axis, got shape {n}"
        )
    labels = [classify(_index(stats, i), thresholds) for i in range(n[0])]
    counts = Counter(row["movement"] for row in labels)
    top = max(counts.values())
    return {
        "movement": next(m for m in MOVEMENTS if counts.get(m) == top),
        "avoiding_collisions": _word([r["avoiding_collisions"] for r in labels]),
        "finding_food": _word([r["finding_food"] for r in labels]),
        "avoiding_lights": _word([r["avoiding_lights"] for r in labels]),
        "trials": n[0],
    }


def behaviour_table(
    rows: Sequence[Mapping[str, Any]],
    *,
    paper_words: bool = True,
    extra: Sequence[str] = (),
) -> str:
    """The paper's table 1/2 as text: one line per ``summarize`` row.

    Args:
        rows: dicts with ``generation`` and the keys ``summarize`` returns, plus any
            ``extra`` columns (printed with 4 significant digits when numbers).
        paper_words: print movements in the paper's words (exploring / straight ->
            Forward); else our finer labels.
        extra: additional keys of the rows to print after the paper's columns.
    """
    header = [*TABLE_COLUMNS, *extra]
    lines = []
    for row in rows:
        move = row["movement"]
        cells = [
            str(row["generation"]),
            PAPER_WORDS.get(move, move) if paper_words else move,
            row["avoiding_collisions"],
            row["finding_food"],
            row["avoiding_lights"],
        ]
        for key in extra:
            value = row[key]
            cells.append(
                f"{value:.4g}" if isinstance(value, float | np.floating) else str(value)
            )
        lines.append(cells)
    widths = [max(len(r[i]) for r in [header, *lines]) for i in range(len(header))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [header, *lines]
    )


def print_behaviour_table(
    rows: Sequence[Mapping[str, Any]],
    *,
    paper_words: bool = True,
    extra: Sequence[str] = (),
    file: TextIO | None = None,
) -> None:
    """Write ``behaviour_table(rows)`` to ``file`` (default stdout), one line per
    generation."""
    out = sys.stdout if file is None else file
    out.write(behaviour_table(rows, paper_words=paper_words, extra=extra) + "\n")
