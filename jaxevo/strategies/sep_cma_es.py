"""Separable (diagonal) CMA-ES: Ros & Hansen 2008, "A Simple Modification in CMA-ES
Achieving Linear Time and Space Complexity" (PPSN X), on the update of Hansen 2016
(arXiv:1604.00772) restricted to a diagonal covariance.

``C = diag(c)``: ``y = sqrt(c) * z``; ``C^{-1/2} <y>_w = <y>_w / sqrt(c)``;
``c <- (1 + c_1 delta(h_s) - c_1 - c_mu) c + c_1 p_c^2 + c_mu sum_{i<=mu} w_i y_i^2``
with the covariance learning rates multiplied by ``(n + 2) / 3`` (Ros & Hansen 2008,
Sect. 2) and positive weights only. Step-size adaptation and the evolution paths are
those of :mod:`jaxevo.strategies.cma_es`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.strategies.base import Strategy, StrategyState
from jaxevo.strategies.cma_es import (
    CMAESParams,
    _params_from_constants,
    cma_default_constants,
    cma_param_ranges,
    expected_norm,
    rank_weights,
)

# The same constants as full CMA-ES (only c_1 and c_mu get other default values).
SepCMAESParams = CMAESParams


@struct.dataclass
class SepCMAESState(StrategyState):
    mean: jax.Array  # (D,)
    sigma: jax.Array  # scalar
    p_sigma: jax.Array  # (D,)
    p_c: jax.Array  # (D,)
    C: jax.Array  # (D,) diagonal of the covariance


@dataclasses.dataclass(frozen=True)
class SepCMAES(Strategy):
    """Separable CMA-ES: linear time and memory in the genome size."""

    accepts_init_population = False

    def default_params(self) -> SepCMAESParams:
        n = self.genome_size
        consts = cma_default_constants(self.pop_size, n, active=False)
        scale = (n + 2.0) / 3.0
        consts["c_1"] = min(1.0, consts["c_1"] * scale)
        consts["c_mu"] = min(1.0 - consts["c_1"], consts["c_mu"] * scale)
        return _params_from_constants(consts, 1.0, SepCMAESParams)

    def _param_ranges(self):
        return cma_param_ranges(self.pop_size)

    def _init(self, key, params, init_genome, init_population):
        d = self.genome_size
        mean = self.default_mean() if init_genome is None else init_genome
        return SepCMAESState(
            **self._base_state(params, mean),
            mean=mean,
            sigma=jnp.asarray(params.sigma_init, jnp.float32),
            p_sigma=jnp.zeros((d,), jnp.float32),
            p_c=jnp.zeros((d,), jnp.float32),
            C=jnp.ones((d,), jnp.float32),
        )

    def _ask(self, key, state):
        z = jax.random.normal(key, (self.pop_size, self.genome_size))
        return self.clip(state.mean + state.sigma * jnp.sqrt(state.C) * z), state

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        n = self.genome_size
        chi_n = expected_norm(n)
        w = jnp.maximum(rank_weights(p.weights, fitness, valid), 0.0)
        y = (genomes - state.mean) / state.sigma
        y_w = matmul(w, y)
        mean = state.mean + p.c_mean * state.sigma * y_w
        p_sigma = (1 - p.c_sigma) * state.p_sigma + jnp.sqrt(
            p.c_sigma * (2 - p.c_sigma) * p.mu_eff
        ) * (y_w / jnp.sqrt(state.C))
        norm_ps = jnp.linalg.norm(p_sigma)
        sigma = state.sigma * jnp.exp(p.c_sigma / p.d_sigma * (norm_ps / chi_n - 1))
        t = (state.generation + 1).astype(jnp.float32)
        h_sigma = (
            norm_ps / jnp.sqrt(1 - (1 - p.c_sigma) ** (2 * t))
            < (1.4 + 2 / (n + 1)) * chi_n
        )
        h_sigma = h_sigma.astype(jnp.float32)
        p_c = (1 - p.c_c) * state.p_c + h_sigma * jnp.sqrt(
            p.c_c * (2 - p.c_c) * p.mu_eff
        ) * y_w
        delta_h = (1 - h_sigma) * p.c_c * (2 - p.c_c)
        C = (
            (1 + p.c_1 * delta_h - p.c_1 - p.c_mu * jnp.sum(w)) * state.C
            + p.c_1 * p_c * p_c
            + p.c_mu * matmul(w, y * y)
        )
        C = jnp.where(C > 0, C, jnp.nan)
        return state.replace(mean=mean, sigma=sigma, p_sigma=p_sigma, p_c=p_c, C=C)
