"""Separable Natural Evolution Strategies: Schaul, Glasmachers & Schmidhuber 2011,
"High Dimensions and Heavy Tails for Natural Evolution Strategies" (GECCO), Algorithm 2.

``x_k = mu + sigma * z_k``, ``z_k ~ N(0, I)``; with rank utilities
``u_k = max(0, ln(P/2 + 1) - ln k) / sum_j max(0, ln(P/2 + 1) - ln j) - 1/P``
(k = 1 for the best), the natural-gradient updates are
``mu <- mu + eta_mu * sigma * sum_k u_k z_k`` and
``sigma <- sigma * exp(eta_sigma / 2 * sum_k u_k (z_k^2 - 1))``, with defaults
``eta_mu = 1`` and ``eta_sigma = (3 + ln D) / (5 sqrt(D))``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.strategies.base import (
    Strategy,
    StrategyState,
    descending_order,
    ranks_from_order,
)


def snes_utilities(pop_size: int) -> np.ndarray:
    """Rank utilities of Wierstra et al. 2014 (eq. 10), best first, summing to zero."""
    k = np.arange(1, pop_size + 1)
    raw = np.maximum(0.0, math.log(pop_size / 2 + 1) - np.log(k))
    return (raw / raw.sum() - 1.0 / pop_size).astype(np.float32)


@struct.dataclass
class SNESParams:
    sigma_init: jax.Array
    lr_mean: jax.Array
    lr_sigma: jax.Array


@struct.dataclass
class SNESState(StrategyState):
    mean: jax.Array  # (D,)
    sigma: jax.Array  # (D,)


@dataclasses.dataclass(frozen=True)
class SNES(Strategy):
    """Separable NES with diagonal step sizes."""

    accepts_init_population = False

    def default_params(self) -> SNESParams:
        d = self.genome_size
        return SNESParams(
            sigma_init=jnp.asarray(1.0, jnp.float32),
            lr_mean=jnp.asarray(1.0, jnp.float32),
            lr_sigma=jnp.asarray((3 + math.log(d)) / (5 * math.sqrt(d)), jnp.float32),
        )

    def _param_ranges(self):
        return {
            "sigma_init": (1e-30, float("inf")),
            "lr_mean": (0.0, float("inf")),
            "lr_sigma": (0.0, float("inf")),
        }

    def _init(self, key, params, init_genome, init_population):
        mean = self.default_mean() if init_genome is None else init_genome
        sigma = jnp.broadcast_to(params.sigma_init, (self.genome_size,))
        return SNESState(
            **self._base_state(params, mean),
            mean=mean,
            sigma=sigma.astype(jnp.float32),
        )

    def _ask(self, key, state):
        z = jax.random.normal(key, (self.pop_size, self.genome_size))
        return self.clip(state.mean + state.sigma * z), state

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        ranks = ranks_from_order(descending_order(fitness))
        u = jnp.asarray(snes_utilities(self.pop_size))[ranks]
        z = (genomes - state.mean) / state.sigma
        grad_mean = matmul(u, z)
        grad_sigma = matmul(u, z * z - 1.0)
        return state.replace(
            mean=state.mean + p.lr_mean * state.sigma * grad_mean,
            sigma=state.sigma * jnp.exp(0.5 * p.lr_sigma * grad_sigma),
        )
