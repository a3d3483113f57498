"""Tiny toy tasks for tests, the runner and the CLI (no paper behind them).

``toy-reach``: a point in the plane driven by an inline 4-4-2 tanh network for
``n_steps`` steps from a random start; fitness = -mean distance to a target minus an
effort cost, both logged as named terms. ``toy-bits``: a weighted OneMax on a bit genome
(fitness = sum_i w_i b_i), to exercise bit strings and GAs. ``toy-qd``: a
quality-diversity toy whose behaviour descriptor is the first two genes mapped to
[0, 1]^2 and whose fitness is the negated sphere of the other genes, with the two ZDT1
objectives (Zitzler, Deb & Thiele 2000) of the genome mapped to [0, 1]^D as
``objectives`` (negated: maximised), for MAP-Elites, novelty search and NSGA-II. All run
in milliseconds.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.tasks import EvalResult, Task, register

N_IN, N_HIDDEN, N_OUT = 4, 4, 2
_SHAPES = ((N_IN, N_HIDDEN), (N_HIDDEN,), (N_HIDDEN, N_OUT), (N_OUT,))


@struct.dataclass
class ReachEnv:
    """The toy world: where the target is, how fast the point moves, where it starts."""

    target: jax.Array  # (2,) target position
    speed: jax.Array  # distance per step at full output
    start_range: jax.Array  # start drawn uniformly in [-start_range, start_range]^2


@struct.dataclass
class ReachParams:
    """Sweepable numbers of toy-reach (``env.*`` and ``task.*`` keys)."""

    env: ReachEnv
    effort_weight: jax.Array  # cost per unit of mean squared output
    active_threshold: jax.Array  # |w| above this counts as an active connection


def _unpack(genome: jax.Array) -> list[jax.Array]:
    parts, offset = [], 0
    for shape in _SHAPES:
        n = math.prod(shape)
        parts.append(genome[offset : offset + n].reshape(shape))
        offset += n
    return parts


@dataclasses.dataclass(frozen=True)
class ToyReach(Task):
    """Drive a point to a target with a tiny tanh network."""

    n_steps: int = 20

    name = "toy-reach"
    description = "toy: a 4-4-2 tanh net drives a point to a target (tests, demos)"
    genome_kind = "real"
    low = -3.0
    high = 3.0
    strategy = "snes"
    generations = 60
    pop_size = 32
    seeds = 2
    quick = {"generations": 20, "pop_size": 16}

    @property
    def genome_size(self) -> int:
        return sum(math.prod(s) for s in _SHAPES)

    def default_params(self) -> ReachParams:
        return ReachParams(
            env=ReachEnv(
                target=jnp.array([0.6, -0.4], jnp.float32),
                speed=jnp.float32(0.15),
                start_range=jnp.float32(1.0),
            ),
            effort_weight=jnp.float32(0.05),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: ReachParams) -> None:
        env = params.env
        if not float(env.speed) > 0:
            raise ValueError(f"env.speed must be > 0, got {float(env.speed)}")
        if float(env.start_range) < 0:
            raise ValueError(
                f"env.start_range must be >= 0, got {float(env.start_range)}"
            )

    def _episode(self, key, genome, params):
        w1, b1, w2, b2 = _unpack(genome.astype(jnp.float32))
        start = jax.random.uniform(key, (2,), jnp.float32, -1.0, 1.0)
        env = params.env
        start = start * env.start_range

        def step(pos, _):
            obs = jnp.concatenate([pos, env.target - pos])
            hidden = jnp.tanh(matmul(obs, w1) + b1)
            out = jnp.tanh(matmul(hidden, w2) + b2)
            new_pos = pos + env.speed * out
            dist = jnp.linalg.norm(env.target - new_pos)
            heading = jnp.arctan2(out[1], out[0])
            record = {
                "pose": jnp.concatenate([new_pos, heading[None]]),
                "sensors": obs,
                "activations": jnp.concatenate([hidden, out]),
                "distance": dist,
            }
            return new_pos, record

        _, records = jax.lax.scan(step, start, None, length=self.n_steps)
        return records, (w1, w2)

    def evaluate(self, key, genome, params) -> EvalResult:
        records, (w1, w2) = self._episode(key, genome, params)
        out = records["activations"][:, N_HIDDEN:]
        terms = {
            "distance": -jnp.mean(records["distance"]),
            "effort": -params.effort_weight * jnp.mean(jnp.sum(out**2, axis=-1)),
        }
        active = jnp.sum(jnp.abs(w1) > params.active_threshold) + jnp.sum(
            jnp.abs(w2) > params.active_threshold
        )
        return EvalResult(
            fitness=terms["distance"] + terms["effort"],
            terms=terms,
            network_size=active.astype(jnp.float32),
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        records, _ = self._episode(key, genome, params)
        return records


@struct.dataclass
class BitsParams:
    """Sweepable numbers of toy-bits."""

    weight: jax.Array  # (n_bits,) value of each bit set


@dataclasses.dataclass(frozen=True)
class ToyBits(Task):
    """Weighted OneMax on a bit string."""

    n_bits: int = 32

    name = "toy-bits"
    description = "toy: weighted OneMax on a bit genome (tests the bit/GA path)"
    genome_kind = "bits"
    low = None
    high = None
    strategy = "ga"
    generations = 40
    pop_size = 32
    quick = {"generations": 15}

    @property
    def genome_size(self) -> int:
        return self.n_bits

    def default_params(self) -> BitsParams:
        return BitsParams(weight=jnp.ones((self.n_bits,), jnp.float32))

    def evaluate(self, key, genome, params) -> EvalResult:
        bits = genome.astype(jnp.float32)
        ones = jnp.sum(bits * params.weight)
        return EvalResult(
            fitness=ones, terms={"ones": ones}, network_size=jnp.sum(bits)
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        bits = genome.astype(jnp.float32)
        return {"bits": bits, "cumulative": jnp.cumsum(bits * params.weight)}


@struct.dataclass
class QDParams:
    """Sweepable numbers of toy-qd."""

    centre: jax.Array  # (genome_size - 2,) optimum of the fitness genes


@dataclasses.dataclass(frozen=True)
class ToyQD(Task):
    """Descriptor = first two genes in [0, 1]^2; fitness = -||rest - centre||^2."""

    n_genes: int = 6

    name = "toy-qd"
    description = (
        "toy: descriptor = first 2 genes, fitness = -sphere(rest), ZDT1 (QD/MO)"
    )
    genome_kind = "real"
    low = -1.0
    high = 1.0
    strategy = "map-elites"
    strategy_options = {"cells": (8, 8), "min_fitness": -4.0}  # fitness >= -4
    descriptor_low = (0.0, 0.0)
    descriptor_high = (1.0, 1.0)
    objective_reference = (-1.1, -11.0)  # hypervolume reference (f1 <= 1, f2 <= 10)
    generations = 50
    pop_size = 32
    quick = {"generations": 20}

    @property
    def genome_size(self) -> int:
        return self.n_genes

    def validate_params(self, params: QDParams) -> None:
        if self.n_genes < 3:
            raise ValueError(f"toy-qd needs n_genes >= 3, got {self.n_genes}")

    def default_params(self) -> QDParams:
        return QDParams(centre=jnp.zeros((self.n_genes - 2,), jnp.float32))

    def evaluate(self, key, genome, params) -> EvalResult:
        x = genome.astype(jnp.float32)
        fitness = -jnp.sum((x[2:] - params.centre) ** 2)
        unit = (jnp.clip(x, -1.0, 1.0) + 1.0) / 2.0
        f1 = unit[0]
        g = 1.0 + 9.0 * jnp.mean(unit[1:])
        f2 = g * (1.0 - jnp.sqrt(f1 / g))
        return EvalResult(
            fitness=fitness,
            terms={"sphere": fitness},
            network_size=jnp.float32(self.n_genes),
            descriptor=unit[:2],
            objectives=-jnp.stack([f1, f2]),
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        x = genome.astype(jnp.float32)
        return {"genes": x, "descriptor": (jnp.clip(x[:2], -1.0, 1.0) + 1.0) / 2.0}


TOY_REACH = register(ToyReach())
TOY_BITS = register(ToyBits())
TOY_QD = register(ToyQD())
