"""PGPE: Sehnke, Osendorfer, Rueckstiess, Graves, Peters & Schmidhuber 2010,
"Parameter-exploring policy gradients" (Neural Networks 23), symmetric sampling, with the
ClipUp optimiser of Toklu et al. 2020 (arXiv:2008.02387) as default, or Adam.

Symmetric pairs ``x_i^(+-) = mu +- eps_i``, ``eps_i ~ N(0, diag(sigma^2))``; with
centred-rank utilities ``u`` and baseline ``b = mean(u)``, over the ``P/2`` pairs:
``grad_mu = mean_i (u_i^+ - u_i^-) / 2 * eps_i`` and
``grad_sigma = mean_i ((u_i^+ + u_i^-) / 2 - b) * (eps_i^2 - sigma^2) / sigma``.
``mu`` follows the optimiser; ``sigma <- sigma + sigma_lr * grad_sigma``, clipped to
change by at most ``sigma_max_change`` (relative) per generation (as in evotorch).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.strategies.base import Strategy, StrategyState, centred_ranks
from jaxevo.strategies.optim import check_optimizer, optimizer_init, optimizer_step


@struct.dataclass
class PGPEParams:
    sigma_init: jax.Array
    sigma_lr: jax.Array
    sigma_max_change: jax.Array
    learning_rate: jax.Array
    momentum: jax.Array
    max_speed: jax.Array


@struct.dataclass
class PGPEState(StrategyState):
    mean: jax.Array  # (D,)
    sigma: jax.Array  # (D,)
    opt_state: object


@dataclasses.dataclass(frozen=True)
class PGPE(Strategy):
    """PGPE with symmetric sampling. Option ``optimizer``: "clipup" (default), "adam"..."""

    accepts_init_population = False

    optimizer: str = "clipup"

    def _validate(self) -> None:
        check_optimizer(self.optimizer)
        if self.pop_size % 2:
            raise ValueError(
                f"PGPE samples symmetric pairs: pop_size must be even, got {self.pop_size}"
            )

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        n = super().default_pop_size(genome_size)
        return n + n % 2

    def default_params(self) -> PGPEParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return PGPEParams(
            sigma_init=f(0.1),
            sigma_lr=f(0.1),
            sigma_max_change=f(0.2),
            learning_rate=f(0.05),
            momentum=f(0.9),
            max_speed=f(0.1),
        )

    def _param_ranges(self):
        inf = float("inf")
        return {
            "sigma_init": (1e-30, inf),
            "sigma_lr": (0.0, inf),
            "sigma_max_change": (0.0, 1.0),
            "learning_rate": (0.0, inf),
            "momentum": (0.0, 1.0),
            "max_speed": (0.0, inf),
        }

    def _init(self, key, params, init_genome, init_population):
        mean = self.default_mean() if init_genome is None else init_genome
        sigma = jnp.broadcast_to(params.sigma_init, (self.genome_size,))
        return PGPEState(
            **self._base_state(params, mean),
            mean=mean,
            sigma=sigma.astype(jnp.float32),
            opt_state=optimizer_init(self.optimizer, self.genome_size),
        )

    def _ask(self, key, state):
        eps = state.sigma * jax.random.normal(
            key, (self.pop_size // 2, self.genome_size)
        )
        genomes = jnp.concatenate([state.mean + eps, state.mean - eps])
        return self.clip(genomes), state

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        n = self.pop_size
        h = n // 2
        u = centred_ranks(fitness, valid)
        baseline = jnp.mean(u)
        if self.bounded:
            # Clipped pairs are no longer symmetric: use every evaluated offset.
            y = genomes - state.mean
            grad_mean = matmul(u, y) / n
            grad_sigma = matmul(u - baseline, y * y - state.sigma**2) / (
                n * state.sigma
            )
        else:
            y = genomes[:h] - state.mean
            grad_mean = matmul(u[:h] - u[h:], y) / n
            pair = u[:h] + u[h:] - 2.0 * baseline
            grad_sigma = matmul(pair, y * y - state.sigma**2) / (n * state.sigma)
        step, opt_state = optimizer_step(
            self.optimizer,
            grad_mean,
            state.opt_state,
            p.learning_rate,
            p.momentum,
            p.max_speed,
        )
        change = p.sigma_max_change * state.sigma
        sigma = jnp.clip(
            state.sigma + p.sigma_lr * grad_sigma,
            state.sigma - change,
            state.sigma + change,
        )
        return state.replace(mean=state.mean + step, sigma=sigma, opt_state=opt_state)
