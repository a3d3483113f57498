"""``collective-foraging``: a team of e-pucks does paper 001's foraging with shared food.

Paper 001's foraging (``jaxevo_tasks.foraging``: e-puck, 8 IR + 4 light + 2 ground
sensors, the feed-forward 14-4-2 net, eq. 1's terms) with K = ``team_size`` robots in
the same arena (``jaxevo.envs.world2d.Swarm``: the robots bump into and see each other
with their IR sensors). The food is shared: each food zone holds ``task.food_units``
units; every step, each robot whose centre is in a zone that still holds food eats one
unit (the zone loses one unit per robot on it), so robots compete for the same food
and a team does best by spreading over the zones. A robot's fitness is eq. 1 summed
over the steps, its food term counting the units it ate::

    f_k = sum_t V (1 - sqrt(D)) (1 - maxIR) - 0.5 maxLight + 0.25 ate_k(t)

and the team's fitness is the members' mean. ``collective-foraging`` evolves
heterogeneous teams (K genomes, team credit; ``jaxevo.tasks.teams``),
``collective-foraging-homogeneous`` clones one genome into every robot.

Reconstructed (paper 001 has one robot): K = 3, ``food_units`` = 40 per zone (of the 3
zones), zone membership by the robot's centre (the single-robot task reads the ground
sensors), ``n_trials`` = 1 episode of ``n_steps`` = 400 steps per evaluation.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    Swarm,
    SwarmConfig,
    SwarmParams,
    WorldConfig,
    foraging_arena,
    make_params,
    swarm_params,
)
from jaxevo.tasks import EvalResult, TeamTask, check_int_fields, register
from jaxevo_tasks.foraging import N_HIDDEN, Foraging, forager_robot


@struct.dataclass
class CollectiveForagingParams:
    """Sweepable numbers of collective foraging (eq. 1's, plus the shared food).

    Attributes:
        env: the swarm world (foraging arena, K e-pucks).
        food_units: units of food each zone holds at the start.
        speed_norm, light_weight, food_weight, active_threshold: as in foraging.
    """

    env: SwarmParams
    food_units: jax.Array
    speed_norm: jax.Array
    light_weight: jax.Array
    food_weight: jax.Array
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class CollectiveForaging(TeamTask):
    """K e-pucks forage shared food (paper 001's eq. 1 per robot).

    Attributes:
        n_steps: steps (100 ms) per episode.
        w_max: weights and biases in [-w_max, w_max].
    """

    team_size: int = 3
    n_steps: int = 400
    w_max: float = 5.0

    name = "collective-foraging"
    description = "paper 001 foraging by a heterogeneous e-puck team with shared food"
    low = -1.0
    high = 1.0
    strategy = "ga"
    strategy_options = {"selection": "truncation", "crossover": "none"}
    strategy_params = {
        "truncation_fraction": 0.2,
        "n_elites": 1,
        "mutation_rate": 0.1,
        "mutation_sigma": 0.2,
    }
    generations = 30
    pop_size = 60
    quick = {"generations": 10, "pop_size": 24, "n_steps": 200}

    def __post_init__(self):
        super().__post_init__()
        check_int_fields(self, ("n_steps",))
        single = Foraging(n_steps=self.n_steps, w_max=self.w_max)
        object.__setattr__(self, "_single", single)

    @property
    def single(self) -> Foraging:
        """The one-robot foraging task whose controller and eq. 1 terms are used."""
        return self._single

    @property
    def swarm(self) -> Swarm:
        """K e-pucks with IR, light and ground sensors."""
        world = WorldConfig(ir=True, light=True, ground=True, camera=False)
        return Swarm(SwarmConfig(world=world, n_robots=self.team_size))

    @property
    def genome_size(self) -> int:
        return self.single.genome_size

    def default_params(self) -> CollectiveForagingParams:
        world = make_params(
            foraging_arena(),
            forager_robot(),
            light_range=0.3,
            light_d0=0.05,
            noise_level=0.05,
        )
        return CollectiveForagingParams(
            env=swarm_params(world, self.team_size),
            food_units=jnp.float32(40.0),
            speed_norm=jnp.float32(0.5),
            light_weight=jnp.float32(0.5),
            food_weight=jnp.float32(0.25),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: CollectiveForagingParams) -> None:
        if float(np.asarray(params.food_units)) < 0:
            raise ValueError(f"task.food_units must be >= 0, got {params.food_units}")
        if not float(np.asarray(params.speed_norm)) > 0:
            raise ValueError(f"task.speed_norm must be > 0, got {params.speed_norm}")

    def episode(self, key, genomes, params) -> dict[str, jax.Array]:
        """One episode of K robots; per-step records (T, K) and the food left (T, Z)."""
        swarm, env, single = self.swarm, params.env, self.single
        k_reset, k_obs, k_steps = jax.random.split(key, 3)
        state = swarm.reset(k_reset, env)
        obs = swarm.observe(k_obs, state, env)
        hidden = jnp.zeros((self.team_size, N_HIDDEN), jnp.float32)
        n_zones = env.world.arena.circle_zones.shape[0]
        food = jnp.full((n_zones,), params.food_units, jnp.float32)
        food = jnp.where(env.world.arena.circle_mask, food, 0.0)

        def inputs_of(obs):
            return jnp.concatenate([obs.ir, obs.light, obs.ground], axis=-1)

        def act(genome, h, x):
            return single.policy(genome).step(h, x)[:2]

        def body(carry, k):
            state, hidden, inputs, food = carry
            hidden, commands = jax.vmap(act)(genomes, hidden, inputs)
            commands = jnp.clip(jnp.nan_to_num(commands), -1.0, 1.0)
            state, obs, info = swarm.step(k, state, commands, env)
            in_zone = info.in_circle_zone & (food > 0)[None, :]  # (K, Z)
            ate = jnp.any(in_zone, axis=1).astype(jnp.float32)
            food = jnp.maximum(food - jnp.sum(in_zone, axis=0), 0.0)
            achieved = jnp.where(info.collided[:, None], 0.0, commands)
            ml = params.speed_norm * achieved[:, 0]
            mr = params.speed_norm * achieved[:, 1]
            speed = jnp.abs(ml + mr)
            motion = speed * (1.0 - jnp.sqrt(jnp.abs(ml - mr)))
            motion = motion * (1.0 - jnp.max(obs.ir, axis=-1))
            record = {
                "pose": info.pose,
                "motion": motion,
                "light": -params.light_weight * jnp.max(obs.light, axis=-1),
                "food": params.food_weight * ate,
                "ate": ate,
                "food_left": food,
            }
            return (state, hidden, inputs_of(obs), food), record

        carry = (state, hidden, inputs_of(obs), food)
        keys = jax.random.split(k_steps, self.n_steps)
        _, records = jax.lax.scan(body, carry, keys)
        return records

    def evaluate_team(self, key, genomes, params) -> EvalResult:
        records = self.episode(key, genomes, params)
        terms = {k: jnp.sum(records[k], axis=0) for k in ("motion", "light", "food")}
        fitness = terms["motion"] + terms["light"] + terms["food"]
        size = jax.vmap(lambda g: self._network_size(g, params.active_threshold))(
            genomes
        )
        return EvalResult(
            fitness=jnp.where(jnp.isfinite(fitness), fitness, -jnp.inf),
            terms={**terms, "ate": jnp.sum(records["ate"], axis=0)},
            network_size=size,
        )

    def _network_size(self, genome, threshold) -> jax.Array:
        """Weights (biases excluded) with ``|w| > threshold``, as in foraging."""
        p = self.single.genome_map.decode(genome)
        n = jnp.sum(jnp.abs(p.w_ih) > threshold) + jnp.sum(jnp.abs(p.w_ho) > threshold)
        return n.astype(jnp.float32)

    def rollout_team(self, key, genomes, params) -> dict[str, jax.Array]:
        records = self.episode(key, genomes, params)
        return {
            "pose": records["pose"][:, 0],
            "poses": records["pose"],
            "ate": records["ate"],
            "food_left": records["food_left"],
        }


@dataclasses.dataclass(frozen=True)
class CollectiveForagingHomogeneous(CollectiveForaging):
    """collective-foraging with one genome cloned into every robot."""

    homogeneous: bool = True

    name = "collective-foraging-homogeneous"
    description = (
        "paper 001 foraging by a homogeneous (cloned) e-puck team, shared food"
    )


COLLECTIVE_FORAGING = register(CollectiveForaging())
COLLECTIVE_FORAGING_HOMOGENEOUS = register(CollectiveForagingHomogeneous())
