"""Matrix products at a stated precision, the same on every backend.

On NVIDIA GPUs (Ampere and later) JAX computes a float32 matrix product at its default
precision as TF32: the inputs are rounded to a 10-bit mantissa, a relative error of about
1e-3 per product against 1e-7 on a CPU. Network dynamics integrated over thousands of
steps, spike thresholds and evolutionary selection amplify that into other trajectories,
so every product that feeds a result compared with a paper or a reference asks for full
float32 where it is computed, with ``matmul`` below (``precision=HIGHEST`` at the call,
not a global ``jax.config`` switch that would change the user's other code).

Code jaxevo calls but does not own (evosax's algorithms, MuJoCo MJX's physics, brax) is
traced inside ``full_precision()``: JAX's scoped ``default_matmul_precision`` context,
which sets the precision of the products traced within it and of nothing else.

A GPU run is also made repeatable by ``jaxevo.determinism`` (deterministic GPU kernels).

A faster precision is an explicit option of the few places where it can be worth its speed
(a large MLP policy, ``jaxevo.nets.MLP(precision="default")``): ``"default"`` is the
backend's default, TF32 on NVIDIA GPUs, bfloat16 passes on TPUs, float32 on CPUs.
``tests/test_precision.py`` traces every network step, sensor model and strategy update
and checks that each matrix product in it is at full precision.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

HIGHEST = jax.lax.Precision.HIGHEST

PRECISIONS: dict[str, jax.lax.Precision] = {
    "highest": jax.lax.Precision.HIGHEST,
    "default": jax.lax.Precision.DEFAULT,
}


def check_precision(name: str, owner: str) -> jax.lax.Precision:
    """The ``jax.lax.Precision`` of a precision name; one clear error naming the fix."""
    if name not in PRECISIONS:
        raise ValueError(
            f"{owner}: precision={name!r} is not one of {sorted(PRECISIONS)} "
            "('highest' = full float32 on every backend, 'default' = TF32 on NVIDIA GPUs)"
        )
    return PRECISIONS[name]


def full_precision():
    """Context in which every product traced gets full float32 precision (for
    third-party code whose calls jaxevo cannot annotate); scoped, not global."""
    return jax.default_matmul_precision("highest")


def matmul(a, b, precision: jax.lax.Precision = HIGHEST) -> jax.Array:
    """``a @ b`` (``jnp.matmul`` semantics) at ``precision``, full float32 by default."""
    return jnp.matmul(a, b, precision=precision)
