"""Helpers shared by the network dynamics: config validation and numeric safety.

Every network keeps its state finite for any finite weights and inputs: states that can
grow without bound (CTRNN potentials, linear additive units) saturate at
``STATE_BOUND`` and NaN produced by overflowing sums is replaced by 0 (see
``saturate``). In the regimes the papers use, the bound is never reached, so the
dynamics are exactly the papers' equations.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

STATE_BOUND = 1e15


def saturate(x: jax.Array, bound: float = STATE_BOUND) -> jax.Array:
    """Clip ``x`` to ``[-bound, bound]``; NaN -> 0, +-Inf -> +-bound.

    One compare and one select on top of the clip (``jnp.nan_to_num`` then a clip
    costs three of each): the clip already maps +-Inf to +-bound.
    """
    return jnp.where(jnp.isnan(x), jnp.float32(0.0), jnp.clip(x, -bound, bound))


def clip_finite(x: jax.Array, low: float, high: float) -> jax.Array:
    """Clip ``x`` to ``[low, high]``; NaN -> ``low`` (+-Inf land on the bounds)."""
    return jnp.where(jnp.isnan(x), jnp.float32(low), jnp.clip(x, low, high))


def check_size(owner: str, name: str, value: object, minimum: int) -> None:
    """Raise ValueError unless ``value`` is an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{owner}: {name} must be an int >= {minimum}, got {value!r}")


def check_positive(owner: str, name: str, value: object) -> float:
    """Validate a finite number > 0 and return it as a float."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        ok = math.isfinite(float(value)) and float(value) > 0
    if not ok:
        raise ValueError(f"{owner}: {name} must be a finite number > 0, got {value!r}")
    return float(value)


def check_range(owner: str, name: str, value: object) -> tuple[float, float]:
    """Validate a ``(low, high)`` pair of finite numbers with low <= high."""
    pair = None
    if isinstance(value, tuple | list) and len(value) == 2:
        if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value):
            pair = (float(value[0]), float(value[1]))
    if pair is None or not (
        math.isfinite(pair[0]) and math.isfinite(pair[1]) and pair[0] <= pair[1]
    ):
        raise ValueError(
            f"{owner}: {name} must be a (low, high) pair of finite numbers with "
            f"low <= high, got {value!r}"
        )
    return pair


def check_shape(owner: str, name: str, x: jax.Array, shape: tuple[int, ...]) -> None:
    """Raise ValueError when ``x`` does not have the static ``shape``."""
    if tuple(jnp.shape(x)) != tuple(shape):
        raise ValueError(
            f"{owner}: {name} must have shape {tuple(shape)}, got {tuple(jnp.shape(x))}"
        )


def full(shape: tuple[int, ...], value: float, dtype=np.float32) -> np.ndarray:
    """A constant NumPy array (``param_ranges`` leaves: static, no device dispatch)."""
    return np.full(shape, value, dtype=np.dtype(dtype))


def uniform_fields(
    key: jax.Array, specs: Sequence[tuple[tuple[int, ...], tuple[float, float]]]
) -> list[jax.Array]:
    """float32 uniform draws in ``[low, high)``, one per ``(shape, (low, high))``.

    All fields come from ONE ``jax.random.uniform`` call, split afterwards: a single
    threefry hash compiles several times faster than one call per field.
    """
    sizes = [math.prod(shape) for shape, _ in specs]
    flat = jax.random.uniform(key, (sum(sizes),), jnp.float32)
    out, start = [], 0
    for (shape, (low, high)), size in zip(specs, sizes, strict=True):
        u = flat[start : start + size].reshape(shape)
        out.append(jnp.float32(low) + jnp.float32(high - low) * u)
        start += size
    return out
