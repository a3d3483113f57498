"""Tiny team and co-evolution toy tasks for tests, the runner and the CLI (no paper).

``toy-team``: K points in the plane, each driven by its own inline 4-4-2 tanh network
(inputs: its position and the vector to the centroid of its team-mates), must cover K
targets on a circle of radius ``env.radius``: the team's fitness is minus the mean,
over steps and targets, of the distance from each target to its nearest member
(coverage); a member's own fitness is minus its mean distance to its nearest target.
Heterogeneous teams by default (``team_size=2``); ``toy-team-homogeneous`` clones one
genome.

``toy-pursuit``: a pursuit-evasion game between two points in a box, a pursuer
(first population) and an evader, each with a 4-4-2 tanh net seeing its position and
the vector to the other. The pursuer moves at ``env.pursuer_speed`` and the evader at
``env.evader_speed`` per step; the episode freezes at capture (distance below
``env.capture_radius``). The pursuer's fitness is minus the mean distance over the
steps (0 after capture), the evader's plus the same mean: a zero-sum game.
Both run in milliseconds.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.numerics import matmul
from jaxevo.tasks import CoevolutionTask, EvalResult, TeamTask, register
from jaxevo_tasks.toy import N_HIDDEN, _unpack

_GENOME = 4 * 4 + 4 + 4 * 2 + 2


def _net(genome, obs):
    w1, b1, w2, b2 = _unpack(genome.astype(jnp.float32))
    hidden = jnp.tanh(matmul(obs, w1) + b1)
    return jnp.tanh(matmul(hidden, w2) + b2), hidden


def _active(genome, threshold):
    w1, _, w2, _ = _unpack(genome.astype(jnp.float32))
    n = jnp.sum(jnp.abs(w1) > threshold) + jnp.sum(jnp.abs(w2) > threshold)
    return n.astype(jnp.float32)


@struct.dataclass
class TeamEnv:
    """Where the targets are, how fast members move, where they start."""

    radius: jax.Array  # targets on a circle of this radius
    speed: jax.Array  # distance per step at full output
    start_range: jax.Array  # starts uniform in [-start_range, start_range]^2


@struct.dataclass
class TeamParams:
    """Sweepable numbers of toy-team."""

    env: TeamEnv
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class ToyTeam(TeamTask):
    """K points cover K targets (team fitness = coverage)."""

    n_steps: int = 20

    name = "toy-team"
    description = "toy: K tanh-net points cover K targets as a team (tests, demos)"
    low = -3.0
    high = 3.0
    strategy = "ga"  # a diverse population: team-mates differ (SNES samples one mean)
    generations = 40
    pop_size = 32
    seeds = 2
    quick = {"generations": 15, "pop_size": 16}

    @property
    def genome_size(self) -> int:
        return _GENOME

    def default_params(self) -> TeamParams:
        return TeamParams(
            env=TeamEnv(
                radius=jnp.float32(0.6),
                speed=jnp.float32(0.15),
                start_range=jnp.float32(0.3),
            ),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: TeamParams) -> None:
        if not float(params.env.speed) > 0:
            raise ValueError(f"env.speed must be > 0, got {float(params.env.speed)}")

    def targets(self, params: TeamParams) -> jax.Array:
        """(K, 2) target positions, evenly spaced on the circle."""
        angle = 2 * jnp.pi * jnp.arange(self.team_size) / self.team_size
        return params.env.radius * jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1)

    def _episode(self, key, genomes, params):
        k = self.team_size
        env = params.env
        targets = self.targets(params)
        start = jax.random.uniform(key, (k, 2), jnp.float32, -1.0, 1.0)
        start = start * env.start_range

        def step(pos, _):
            others = (jnp.sum(pos, 0, keepdims=True) - pos) / max(k - 1, 1)
            obs = jnp.concatenate([pos, others - pos], axis=-1)
            out, hidden = jax.vmap(_net)(genomes, obs)
            new = pos + env.speed * out
            dist = jnp.linalg.norm(new[:, None, :] - targets[None, :, :], axis=-1)
            record = {
                "positions": new,
                "coverage": jnp.mean(jnp.min(dist, axis=0)),
                "own": jnp.min(dist, axis=1),
                "activations": jnp.concatenate([hidden, out], -1),
            }
            return new, record

        _, records = jax.lax.scan(step, start, None, length=self.n_steps)
        return records

    def evaluate_team(self, key, genomes, params) -> EvalResult:
        records = self._episode(key, genomes, params)
        own = -jnp.mean(records["own"], axis=0)  # (K,)
        size = jax.vmap(_active, (0, None))(genomes, params.active_threshold)
        return EvalResult(
            fitness=own,
            terms={"own_distance": own},
            network_size=size,
            team_fitness=-jnp.mean(records["coverage"]),
        )

    def rollout_team(self, key, genomes, params) -> dict[str, jax.Array]:
        records = self._episode(key, genomes, params)
        return {
            "pose": records["positions"][:, 0, :],
            "coverage": records["coverage"],
            "activations": records["activations"][:, 0, N_HIDDEN:],
        }


@struct.dataclass
class PursuitEnv:
    """Speeds, capture radius and start distance of toy-pursuit."""

    pursuer_speed: jax.Array
    evader_speed: jax.Array
    capture_radius: jax.Array
    box: jax.Array  # positions are clipped into [-box, box]^2


@struct.dataclass
class PursuitParams:
    """Sweepable numbers of toy-pursuit."""

    env: PursuitEnv
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class ToyPursuit(CoevolutionTask):
    """Pursuer vs evader, two co-evolving populations."""

    n_steps: int = 30

    name = "toy-pursuit"
    description = "toy: co-evolved pursuer and evader points in a box (tests, demos)"
    populations = ("pursuer", "evader")
    low = -3.0
    high = 3.0
    strategy = "snes"
    generations = 30
    pop_size = 16
    quick = {"generations": 10}

    @property
    def genome_sizes(self) -> tuple[int, int]:
        return _GENOME, _GENOME

    def default_params(self) -> PursuitParams:
        return PursuitParams(
            env=PursuitEnv(
                pursuer_speed=jnp.float32(0.1),
                evader_speed=jnp.float32(0.08),
                capture_radius=jnp.float32(0.1),
                box=jnp.float32(1.0),
            ),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: PursuitParams) -> None:
        for name in ("pursuer_speed", "evader_speed", "box"):
            value = float(getattr(params.env, name))
            if not value > 0:
                raise ValueError(f"env.{name} must be > 0, got {value}")

    def _episode(self, key, genome_a, genome_b, params):
        env = params.env
        starts = jax.random.uniform(key, (2, 2), jnp.float32, -1.0, 1.0) * env.box
        speeds = jnp.stack([env.pursuer_speed, env.evader_speed])

        def step(carry, _):
            pos, caught = carry
            rel = pos[::-1] - pos
            obs = jnp.concatenate([pos, rel], axis=-1)
            out_a, _ = _net(genome_a, obs[0])
            out_b, _ = _net(genome_b, obs[1])
            moved = pos + speeds[:, None] * jnp.stack([out_a, out_b])
            moved = jnp.clip(moved, -env.box, env.box)
            pos = jnp.where(caught, pos, moved)
            dist = jnp.linalg.norm(pos[0] - pos[1])
            caught = caught | (dist < env.capture_radius)
            dist = jnp.where(caught, 0.0, dist)
            return (pos, caught), {"positions": pos, "distance": dist, "caught": caught}

        _, records = jax.lax.scan(
            step, (starts, jnp.asarray(False)), None, length=self.n_steps
        )
        return records

    def evaluate_match(self, key, genome_a, genome_b, params):
        records = self._episode(key, genome_a, genome_b, params)
        distance = jnp.mean(records["distance"])
        caught = records["caught"][-1].astype(jnp.float32)
        threshold = params.active_threshold
        a = EvalResult(
            fitness=-distance,
            terms={"caught": caught},
            network_size=_active(genome_a, threshold),
        )
        b = EvalResult(
            fitness=distance,
            terms={"caught": caught},
            network_size=_active(genome_b, threshold),
        )
        return a, b

    def rollout_match(self, key, genome_a, genome_b, params):
        records = self._episode(key, genome_a, genome_b, params)
        return {
            "pose": records["positions"][:, 0, :],
            "evader": records["positions"][:, 1, :],
            "distance": records["distance"],
        }


@dataclasses.dataclass(frozen=True)
class ToyTeamHomogeneous(ToyTeam):
    """toy-team with one genome cloned into the K members."""

    homogeneous: bool = True

    name = "toy-team-homogeneous"
    description = "toy: toy-team with one genome cloned into every member"


TOY_TEAM = register(ToyTeam())
TOY_TEAM_HOMOGENEOUS = register(ToyTeamHomogeneous())
TOY_PURSUIT = register(ToyPursuit())
