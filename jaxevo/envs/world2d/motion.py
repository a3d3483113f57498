"""Differential-drive kinematics with exact straight / arc cases and swept collisions.

Wheel speeds ``v_l, v_r`` (m/s) held for one control period ``dt`` move the centre along
an arc of the forward speed ``v = (v_l + v_r) / 2`` and turn rate
``omega = (v_r - v_l) / wheel_base``. Integrated exactly, the pose after ``dt`` is

    phi      = omega * dt
    x'       = x + v * dt * sinc(phi / 2) * cos(theta + phi / 2)
    y'       = y + v * dt * sinc(phi / 2) * sin(theta + phi / 2)
    theta'   = theta + phi

with ``sinc(z) = sin(z) / z`` (-> 1 as z -> 0: the straight case v * dt, and for
v = 0 a spin in place). This chord form equals the textbook
``x + v / omega * (sin(theta + phi) - sin(theta))`` without its 0/0 at omega = 0.

Collisions: the centre moves along the chord; ``geometry.swept_contact`` gives the first
fraction of it at which the body touches a wall or cylinder, and the body stops there
(``CONTACT_SKIN`` short of it), so no speed tunnels and nothing penetrates. The heading
still turns by the full ``phi`` (a round body pivots against the obstacle), as in the
Khepera Simulator, where a blocked robot keeps its position.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxevo.envs.world2d.geometry import UNROLL_MAX, swept_contact

CONTACT_SKIN = 1e-5  # m left between body and obstacle after a contact


def wheel_speeds(command: jax.Array, max_speed, line_motion: bool) -> jax.Array:
    """Wheel speeds (m/s) from a command (2,) in [-1, 1] (left, right).

    Non-finite commands count as 0; values are clipped to [-1, 1]. With one-line motion
    both wheels get the mean of the two commands.
    """
    command = jnp.clip(jnp.nan_to_num(command, nan=0.0, posinf=1.0, neginf=-1.0), -1, 1)
    if line_motion:
        command = jnp.broadcast_to(jnp.mean(command), (2,))
    return command * max_speed


def sinc(z: jax.Array) -> jax.Array:
    """sin(z) / z with the removable singularity at 0."""
    small = jnp.abs(z) < 1e-3
    safe = jnp.where(small, 1.0, z)
    return jnp.where(small, 1.0 - z * z / 6.0, jnp.sin(safe) / safe)


def wrap_angle(a: jax.Array) -> jax.Array:
    """Angle wrapped to (-pi, pi]."""
    return jnp.pi - jnp.mod(jnp.pi - a, 2.0 * jnp.pi)


def kinematics(x, y, heading, v_left, v_right, wheel_base, dt):
    """Exact pose after ``dt`` of constant wheel speeds, no obstacles: (x, y, heading)."""
    v = 0.5 * (v_left + v_right)
    phi = (v_right - v_left) / wheel_base * dt
    chord = v * dt * sinc(0.5 * phi)
    mid = heading + 0.5 * phi
    return x + chord * jnp.cos(mid), y + chord * jnp.sin(mid), wrap_angle(heading + phi)


def move(
    x, y, heading, speeds, robot, arena, line_motion: bool, unroll_max: int = UNROLL_MAX
):
    """One control period of motion with collisions.

    Returns:
        (x, y, heading, collided, displacement) after the step.
    """
    dx, dy, new_heading = free_move(x, y, heading, speeds, robot, line_motion)
    frac, collided, length = wall_stop(x, y, dx, dy, robot, arena, unroll_max)
    return x + frac * dx, y + frac * dy, new_heading, collided, frac * length


def free_move(x, y, heading, speeds, robot, line_motion: bool):
    """The move of one control period without obstacles: (dx, dy, new heading)."""
    v_left, v_right = speeds[0], speeds[1]
    if line_motion:
        dist = 0.5 * (v_left + v_right) * robot.dt
        nx, ny = x + dist * jnp.cos(heading), y + dist * jnp.sin(heading)
        new_heading = heading
    else:
        nx, ny, new_heading = kinematics(
            x, y, heading, v_left, v_right, robot.wheel_base, robot.dt
        )
    return nx - x, ny - y, new_heading


def wall_stop(x, y, dx, dy, robot, arena, unroll_max: int = UNROLL_MAX):
    """Fraction of the move (dx, dy) the body may travel before a wall or cylinder
    (``CONTACT_SKIN`` short of the contact), whether it touched one, the move's length.
    """
    t_hit = swept_contact(x, y, dx, dy, robot.radius, arena, unroll_max)
    collided = t_hit <= 1.0
    length = jnp.sqrt(dx * dx + dy * dy)
    t_stop = jnp.maximum(t_hit - CONTACT_SKIN / jnp.maximum(length, 1e-12), 0.0)
    return jnp.where(collided, t_stop, 1.0), collided, length
