"""Locomotion fitness terms of the organism experiments (maximised).

Paper: the SNN-CPG organisms thesis, section 3.1.4, Algorithms 3.2 (FitnessDistance: the
path length of the organism's position in the plane, summed step by step) and 3.3
(FitnessStraightOn: ``10 * (x_end - x_start)`` if positive, else 0).

``locomotion_fitness`` combines them with weights (sweepable task params) and credits
each module either with the fitness of its own position (``module_xy`` given: the
thesis' "the implemented fitness function acts only on the individual element;
each element benefits from the progress of the whole organism", section 5) or with
the organism's fitness while docked and its part's once undocked (section 4.3.6: the
parts of a disrupted organism go on evolving on their own).

Both take a trajectory of centre-of-mass positions ``com_xy`` of shape (T + 1, 2) (the
position at reset followed by one per control frame) and work under ``vmap``. A
non-finite trajectory gives a non-finite fitness, which jaxevo ranks as the worst
(``jaxevo.types``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import jax
import jax.numpy as jnp


def _check(com_xy: jax.Array) -> None:
    if com_xy.ndim != 2 or com_xy.shape[-1] != 2 or com_xy.shape[0] < 2:
        raise ValueError(
            f"com_xy must have shape (T + 1, 2) with T >= 1, got {com_xy.shape}."
        )


def straight_on(com_xy: jax.Array) -> jax.Array:
    """STRAIGHTON: ``10 * max(0, x_end - x_start)`` (NaN if the trajectory is NaN)."""
    _check(com_xy)
    dx = com_xy[-1, 0] - com_xy[0, 0]
    return jnp.where(jnp.isnan(dx), jnp.nan, 10.0 * jnp.maximum(dx, 0.0))


def distance(com_xy: jax.Array) -> jax.Array:
    """DISTANCE: path length of the centre of mass in the plane, sum of step lengths."""
    _check(com_xy)
    steps = jnp.diff(com_xy, axis=0)
    return jnp.sum(jnp.sqrt(jnp.sum(steps * steps, axis=-1)))


FITNESS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "STRAIGHTON": straight_on,
    "DISTANCE": distance,
}


def get_fitness(name: str) -> Callable[[jax.Array], jax.Array]:
    """The fitness function called ``name`` (one of ``FITNESS``)."""
    if name not in FITNESS:
        raise ValueError(f"unknown fitness {name!r}; choose from {sorted(FITNESS)}.")
    return FITNESS[name]


def locomotion_fitness(
    com_xy: jax.Array,
    part_com_xy: jax.Array,
    part_of: Sequence[int],
    weights: Mapping[str, jax.Array],
    undocked: jax.Array,
    finite: jax.Array,
    module_xy: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array, dict[str, jax.Array]]:
    """Weighted STRAIGHTON / DISTANCE of an organism and of each of its modules.

    Args:
      com_xy: (T + 1, 2) centre of the whole organism.
      part_com_xy: (T + 1, n_parts, 2) centre of each part.
      part_of: static, per module, the index of its part.
      weights: fitness name (a key of ``FITNESS``) -> weight.
      undocked: bool, the parts move apart: modules are credited their part's fitness.
      finite: bool, the physics stayed finite (else every fitness is NaN).
      module_xy: (T + 1, n_modules, 2) position of each module, or None: each
        module is credited the fitness of its own position (docked or not).

    Returns:
      (fitness, module_fitness (n_modules,), terms): ``fitness`` is the mean of the
      module fitness (= the organism's while docked, without ``module_xy``);
      ``terms`` holds each named term of the whole organism's centre.
    """
    unknown = sorted(set(weights) - set(FITNESS))
    if unknown:
        raise ValueError(f"unknown fitness {unknown}; choose from {sorted(FITNESS)}.")
    terms = {name: FITNESS[name](com_xy) for name in FITNESS}
    organism = sum(weights[n] * terms[n] for n in weights)
    parts = jnp.moveaxis(part_com_xy, 1, 0)  # (n_parts, T + 1, 2)
    part_fitness = sum(weights[n] * jax.vmap(FITNESS[n])(parts) for n in weights)
    index = jnp.asarray(part_of, jnp.int32)
    modules = jnp.where(undocked, part_fitness[index], organism)
    if module_xy is not None:
        own = jnp.moveaxis(module_xy, 1, 0)  # (n_modules, T + 1, 2)
        modules = sum(weights[n] * jax.vmap(FITNESS[n])(own) for n in weights)
    modules = jnp.where(finite, modules, jnp.nan).astype(jnp.float32)
    terms = {
        n: jnp.where(finite, v, jnp.nan).astype(jnp.float32) for n, v in terms.items()
    }
    return jnp.mean(modules), modules, terms
