"""Gradient-ascent steps for the ES mean: Adam (via optax), SGD, momentum and ClipUp.

The learning rate, momentum and ClipUp's maximum speed are traced numbers taken from the
strategy's params (so sweeps can vmap over them); only the optimiser's kind is static.
ClipUp follows Toklu et al. 2020, "ClipUp: a simple and powerful optimizer for
distribution-based policy evolution": ``v <- momentum * v + lr * g / ||g||``, then
``v`` is clipped to norm ``max_speed`` and added to the mean.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax

OPTIMIZERS = ("adam", "sgd", "momentum", "clipup")


def check_optimizer(name: str) -> None:
    """Raise ValueError for an unknown optimiser name."""
    if name not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {name!r}; valid: {', '.join(OPTIMIZERS)}")


def optimizer_init(name: str, size: int) -> Any:
    """Optimiser state for a mean of ``size`` genes."""
    zeros = jnp.zeros((size,), jnp.float32)
    if name == "adam":
        return optax.scale_by_adam().init(zeros)
    if name in ("momentum", "clipup"):
        return zeros
    return ()


def optimizer_step(
    name: str,
    grad: jax.Array,
    opt_state: Any,
    learning_rate: jax.Array,
    momentum: jax.Array,
    max_speed: jax.Array,
) -> tuple[jax.Array, Any]:
    """Ascent step to ADD to the mean for gradient ``grad``; returns (step, state)."""
    if name == "adam":
        direction, opt_state = optax.scale_by_adam().update(grad, opt_state)
        return learning_rate * direction, opt_state
    if name == "sgd":
        return learning_rate * grad, opt_state
    if name == "momentum":
        velocity = momentum * opt_state + grad
        return learning_rate * velocity, velocity
    norm = jnp.linalg.norm(grad)
    unit = jnp.where(norm > 0, grad / jnp.where(norm > 0, norm, 1.0), 0.0)
    velocity = momentum * opt_state + learning_rate * unit
    speed = jnp.linalg.norm(velocity)
    scale = jnp.where(speed > max_speed, max_speed / jnp.maximum(speed, 1e-30), 1.0)
    velocity = velocity * scale
    return velocity, velocity
