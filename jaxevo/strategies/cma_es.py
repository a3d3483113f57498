"""CMA-ES with full covariance: Hansen 2016, "The CMA Evolution Strategy: A Tutorial"
(arXiv:1604.00772), the algorithm of its Fig. 6 / Appendix A with the default
parameters of its Table 1, including negative ("active") recombination weights.

Sampling (eqs. 38-40): ``z ~ N(0, I)``, ``y = B D z``, ``x = m + sigma y``.
Update with weights ``w_i`` by rank (eqs. 41-47, 49-53):
``<y>_w = sum_{i<=mu} w_i y_i``, ``m <- m + c_m sigma <y>_w``;
``p_s <- (1 - c_s) p_s + sqrt(c_s (2 - c_s) mu_eff) C^{-1/2} <y>_w``;
``sigma <- sigma exp(c_s / d_s (|p_s| / E|N(0,I)| - 1))``;
``p_c <- (1 - c_c) p_c + h_s sqrt(c_c (2 - c_c) mu_eff) <y>_w``;
``C <- (1 + c_1 delta(h_s) - c_1 - c_mu sum w_j) C + c_1 p_c p_c^T
+ c_mu sum_i w°_i y_i y_i^T`` with ``w°_i = w_i (n / |C^{-1/2} y_i|^2 if w_i < 0)``.
The eigendecomposition ``C = B D^2 B^T`` is redone after every update, or lazily every
``max(1, floor(1 / (10 n (c_1 + c_mu))))`` generations (tutorial, Sect. B.2) with
``lazy_eigen=True``. Invalid individuals get weight 0 (the positive weights of the valid
ones are renormalised to sum 1).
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


def expected_norm(n: int) -> float:
    """E||N(0, I_n)|| approximation of Hansen 2016 (p. 28)."""
    return math.sqrt(n) * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n))


def cma_default_constants(
    pop_size: int, n: int, active: bool = True
) -> dict[str, np.ndarray | float]:
    """Recombination weights and learning rates of Hansen 2016, Table 1 (float64)."""
    lam = pop_size
    mu = lam // 2
    w_prime = math.log((lam + 1) / 2) - np.log(np.arange(1, lam + 1))
    pos, neg = w_prime[:mu], w_prime[mu:]
    mu_eff = pos.sum() ** 2 / (pos**2).sum()
    mu_eff_neg = neg.sum() ** 2 / (neg**2).sum() if neg.size and neg.any() else 0.0
    alpha_cov = 2.0
    c_1 = alpha_cov / ((n + 1.3) ** 2 + mu_eff)
    c_mu = min(
        1.0 - c_1,
        alpha_cov
        * (mu_eff - 2.0 + 1.0 / mu_eff)
        / ((n + 2.0) ** 2 + alpha_cov * mu_eff / 2.0),
    )
    c_s = (mu_eff + 2.0) / (n + mu_eff + 5.0)
    d_s = 1.0 + 2.0 * max(0.0, math.sqrt((mu_eff - 1.0) / (n + 1.0)) - 1.0) + c_s
    c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n)
    weights = np.where(w_prime >= 0, w_prime / w_prime[w_prime >= 0].sum(), 0.0)
    if active and c_mu > 0 and (w_prime < 0).any():
        alpha_mu = 1.0 + c_1 / c_mu
        alpha_mu_eff = 1.0 + 2.0 * mu_eff_neg / (mu_eff + 2.0)
        alpha_posdef = (1.0 - c_1 - c_mu) / (n * c_mu)
        scale = min(alpha_mu, alpha_mu_eff, alpha_posdef)
        neg_sum = -w_prime[w_prime < 0].sum()
        weights = np.where(w_prime >= 0, weights, scale * w_prime / neg_sum)
    return {
        "weights": weights,
        "mu_eff": mu_eff,
        "c_mean": 1.0,
        "c_sigma": c_s,
        "d_sigma": d_s,
        "c_c": c_c,
        "c_1": c_1,
        "c_mu": c_mu,
    }


def rank_weights(weights: jax.Array, fitness: jax.Array, valid: jax.Array) -> jax.Array:
    """Per-individual weight by rank; 0 where invalid, positive part renormalised."""
    w = weights[ranks_from_order(descending_order(fitness))]
    w = jnp.where(valid, w, 0.0)
    positive = jnp.maximum(w, 0.0)
    total = jnp.sum(positive)
    return jnp.where(w > 0, positive / jnp.where(total > 0, total, 1.0), w)


@struct.dataclass
class CMAESParams:
    sigma_init: jax.Array
    weights: jax.Array  # (pop_size,), by rank, best first
    mu_eff: jax.Array
    c_mean: jax.Array
    c_sigma: jax.Array
    d_sigma: jax.Array
    c_c: jax.Array
    c_1: jax.Array
    c_mu: jax.Array


@struct.dataclass
class CMAESState(StrategyState):
    mean: jax.Array  # (D,)
    sigma: jax.Array  # scalar
    p_sigma: jax.Array  # (D,)
    p_c: jax.Array  # (D,)
    C: jax.Array  # (D, D)
    B: jax.Array  # (D, D) eigenvectors (columns)
    D: jax.Array  # (D,) square roots of the eigenvalues


def _params_from_constants(consts, sigma_init, cls):
    f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return cls(sigma_init=f(sigma_init), **{k: f(v) for k, v in consts.items()})


def cma_param_ranges(pop_size: int) -> dict[str, tuple[float, float]]:
    """Valid ranges of the CMA-ES params (shared by full and separable CMA-ES)."""
    return {
        "sigma_init": (1e-30, float("inf")),
        "mu_eff": (1.0, float(pop_size)),
        "c_mean": (0.0, 1.0),
        "c_sigma": (0.0, 1.0),
        "d_sigma": (1e-30, float("inf")),
        "c_c": (0.0, 1.0),
        "c_1": (0.0, 1.0),
        "c_mu": (0.0, 1.0),
    }


@dataclasses.dataclass(frozen=True)
class CMAES(Strategy):
    """Full-covariance CMA-ES. Options: ``active`` weights, ``lazy_eigen``."""

    accepts_init_population = False

    active: bool = True
    lazy_eigen: bool = False

    def default_params(self) -> CMAESParams:
        consts = cma_default_constants(self.pop_size, self.genome_size, self.active)
        return _params_from_constants(consts, 1.0, CMAESParams)

    def _param_ranges(self):
        return cma_param_ranges(self.pop_size)

    def _init(self, key, params, init_genome, init_population):
        d = self.genome_size
        mean = self.default_mean() if init_genome is None else init_genome
        eye = jnp.eye(d, dtype=jnp.float32)
        return CMAESState(
            **self._base_state(params, mean),
            mean=mean,
            sigma=jnp.asarray(params.sigma_init, jnp.float32),
            p_sigma=jnp.zeros((d,), jnp.float32),
            p_c=jnp.zeros((d,), jnp.float32),
            C=eye,
            B=eye,
            D=jnp.ones((d,), jnp.float32),
        )

    def _ask(self, key, state):
        z = jax.random.normal(key, (self.pop_size, self.genome_size))
        y = matmul(z * state.D, state.B.T)
        return self.clip(state.mean + state.sigma * y), state

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        n = self.genome_size
        chi_n = expected_norm(n)
        w = rank_weights(p.weights, fitness, valid)
        y = (genomes - state.mean) / state.sigma
        y_w = matmul(jnp.maximum(w, 0.0), y)
        mean = state.mean + p.c_mean * state.sigma * y_w

        # C^{-1/2} y = B diag(1/D) B^T y; its norm is |diag(1/D) B^T y|.
        invsqrt_y_w = matmul(state.B, matmul(state.B.T, y_w) / state.D)
        p_sigma = (1 - p.c_sigma) * state.p_sigma + jnp.sqrt(
            p.c_sigma * (2 - p.c_sigma) * p.mu_eff
        ) * invsqrt_y_w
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

        if self.active:
            z_sq = jnp.sum(jnp.square(matmul(y, state.B) / state.D), axis=1)
            w_o = jnp.where(w < 0, w * n / jnp.maximum(z_sq, 1e-20), w)
        else:
            w_o = w
        rank_mu = matmul((w_o[:, None] * y).T, y)
        C = (
            (1 + p.c_1 * delta_h - p.c_1 - p.c_mu * jnp.sum(w)) * state.C
            + p.c_1 * jnp.outer(p_c, p_c)
            + p.c_mu * rank_mu
        )
        C = 0.5 * (C + C.T)
        if self.lazy_eigen:
            interval = jnp.maximum(
                1, jnp.floor(1.0 / (10 * n * (p.c_1 + p.c_mu)))
            ).astype(jnp.int32)
            B, D = jax.lax.cond(
                (state.generation + 1) % interval == 0,
                _eigen,
                lambda c: (state.B, state.D),
                C,
            )
        else:
            B, D = _eigen(C)
        return state.replace(
            mean=mean, sigma=sigma, p_sigma=p_sigma, p_c=p_c, C=C, B=B, D=D
        )


def _eigen(C: jax.Array) -> tuple[jax.Array, jax.Array]:
    """C = B diag(D^2) B^T; a non-positive eigenvalue gives NaN (the update is then
    rejected by the non-finite guard)."""
    eigvals, B = jnp.linalg.eigh(C)
    D = jnp.where(eigvals > 0, jnp.sqrt(jnp.abs(eigvals)), jnp.nan)
    return B, D
