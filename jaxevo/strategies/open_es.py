"""OpenAI-ES: Salimans, Ho, Chen, Sidor & Sutskever 2017, "Evolution Strategies as a
Scalable Alternative to Reinforcement Learning" (arXiv:1703.03864), Algorithm 1 with
mirrored (antithetic) sampling and centred-rank fitness shaping.

Genomes ``x_i = m + sigma * eps_i`` (``eps_{i+P/2} = -eps_i`` when antithetic); the
gradient estimate ``g = 1/(P sigma) * sum_i u_i eps_i - weight_decay * m`` with centred
ranks ``u_i`` in [-0.5, 0.5] is followed by an optimiser (Adam by default, see
:mod:`jaxevo.strategies.optim`); then ``sigma <- max(sigma_min, sigma * sigma_decay)``
and ``lr <- max(lr_min, lr * lr_decay)``.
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
class OpenESParams:
    sigma_init: jax.Array
    sigma_decay: jax.Array
    sigma_min: jax.Array
    learning_rate: jax.Array
    lr_decay: jax.Array
    lr_min: jax.Array
    weight_decay: jax.Array
    momentum: jax.Array
    max_speed: jax.Array


@struct.dataclass
class OpenESState(StrategyState):
    mean: jax.Array  # (D,)
    sigma: jax.Array  # scalar
    learning_rate: jax.Array  # scalar, decayed
    opt_state: object


@dataclasses.dataclass(frozen=True)
class OpenES(Strategy):
    """OpenAI-ES. Options: ``antithetic`` (mirrored pairs), ``optimizer``."""

    accepts_init_population = False

    antithetic: bool = True
    optimizer: str = "adam"

    def _validate(self) -> None:
        check_optimizer(self.optimizer)
        if self.antithetic and self.pop_size % 2:
            raise ValueError(
                f"antithetic sampling needs an even pop_size, got {self.pop_size}"
            )

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        n = super().default_pop_size(genome_size)
        return n + n % 2

    def default_params(self) -> OpenESParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return OpenESParams(
            sigma_init=f(0.1),
            sigma_decay=f(1.0),
            sigma_min=f(0.0),
            learning_rate=f(0.05),
            lr_decay=f(1.0),
            lr_min=f(0.0),
            weight_decay=f(0.0),
            momentum=f(0.9),
            max_speed=f(0.1),
        )

    def _param_ranges(self):
        inf = float("inf")
        return {
            "sigma_init": (1e-30, inf),
            "sigma_decay": (0.0, 1.0),
            "sigma_min": (0.0, inf),
            "learning_rate": (0.0, inf),
            "lr_decay": (0.0, 1.0),
            "lr_min": (0.0, inf),
            "weight_decay": (0.0, inf),
            "momentum": (0.0, 1.0),
            "max_speed": (0.0, inf),
        }

    def _init(self, key, params, init_genome, init_population):
        mean = self.default_mean() if init_genome is None else init_genome
        return OpenESState(
            **self._base_state(params, mean),
            mean=mean,
            sigma=jnp.asarray(params.sigma_init, jnp.float32),
            learning_rate=jnp.asarray(params.learning_rate, jnp.float32),
            opt_state=optimizer_init(self.optimizer, self.genome_size),
        )

    def _ask(self, key, state):
        if self.antithetic:
            half = jax.random.normal(key, (self.pop_size // 2, self.genome_size))
            eps = jnp.concatenate([half, -half])
        else:
            eps = jax.random.normal(key, (self.pop_size, self.genome_size))
        return self.clip(state.mean + state.sigma * eps), state

    def _tell(self, state, genomes, fitness, valid):
        p = state.params
        u = centred_ranks(fitness, valid)
        if self.antithetic and not self.bounded:
            # eps_{i+P/2} = -eps_i: read only the first half of the population.
            h = self.pop_size // 2
            weighted = matmul(u[:h] - u[h:], genomes[:h] - state.mean)
        else:
            weighted = matmul(u, genomes - state.mean)
        grad = weighted / (self.pop_size * state.sigma**2) - p.weight_decay * state.mean
        step, opt_state = optimizer_step(
            self.optimizer,
            grad,
            state.opt_state,
            state.learning_rate,
            p.momentum,
            p.max_speed,
        )
        return state.replace(
            mean=state.mean + step,
            sigma=jnp.maximum(p.sigma_min, state.sigma * p.sigma_decay),
            learning_rate=jnp.maximum(p.lr_min, state.learning_rate * p.lr_decay),
            opt_state=opt_state,
        )
