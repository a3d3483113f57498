"""``medea``: online embodied evolution in a swarm, mEDEA (Bredeche & Montanier 2012).

mEDEA, "minimal Environment-driven Distributed Evolutionary Adaptation" (Bredeche,
Montanier, Liu & Winfield 2012, "Environment-driven distributed evolutionary
adaptation in a population of autonomous robotic agents"): every robot of a swarm
carries one active genome that drives it for a lifetime of ``lifetime`` steps. While
active, a robot broadcasts its genome to every robot within ``env.comm_range``; each
robot keeps the genomes it heard this lifetime (one per sender). At the end of the
lifetime every robot picks one received genome uniformly at random, mutates it
(Gaussian, ``task.sigma``, clipped to the gene range) and makes it its new active
genome; a robot that heard no one becomes inactive for the next lifetime (it stands
still and is silent, but listens, and is re-activated by the first genome it hears).
There is no fitness and no central selection: genomes that make their robot meet
others spread. The robots keep their poses from one lifetime to the next (the swarm is
never reset).

``transfer="random"`` is the control condition without that environment-driven
selection: a robot that heard someone takes the genome of a robot drawn uniformly
among all the other active robots, heard or not (who stays active is decided as in
mEDEA), so a genome's chance to be copied no longer depends on whom its robot met.

``run_online`` / ``online_evolution`` run the whole process as one jitted
``lax.scan`` over lifetimes (each a scan over steps), like the organisms' online
evolution. Per lifetime they record the swarm's mean "spread", the number of robots
each active robot reached (what mEDEA implicitly selects for), the active count and
the poses. The registered task's ``evaluate`` scores one genome cloned into the whole
swarm for one lifetime by the same spread: a centralised, offline baseline
(``jaxevo run medea``).

Reconstructed (the paper's swarms were larger): 10 e-pucks (8 IR sensors) in a 0.8 m
square arena, controller a tanh perceptron (8 IR + bias -> 2 wheels, weights in
[-``w_max``, ``w_max``]), lifetime 100 steps of 100 ms, ``comm_range`` 0.2 m,
``sigma`` 0.03 on genes in [-1, 1], random initial genomes and poses. With 8 robots
in 1 m and a 0.15 m range most swarms went extinct within 40 lifetimes; at this
density the swarms stay active (8.3 of 10 robots at lifetime 40, mean over 20 swarms).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    Swarm,
    SwarmConfig,
    SwarmParams,
    WorldConfig,
    box_walls,
    epuck,
    make_arena,
    make_params,
    swarm_params,
)
from jaxevo.tasks import (
    EvalResult,
    Task,
    check_choice_fields,
    check_int_fields,
    clone,
    register,
)
from jaxevo.types import PRNGKey
from jaxevo_tasks._swarm_common import active_weights, net_forward, net_size

N_IR, N_OUT = 8, 2
TRANSFERS = ("heard", "random")


@struct.dataclass
class MedeaParams:
    """Sweepable numbers of mEDEA.

    Attributes:
        env: the swarm world; ``env.comm_range`` is the broadcast range (m).
        sigma: standard deviation of the Gaussian mutation of a received genome.
        active_threshold: ``|w|`` above which a weight counts in network_size.
    """

    env: SwarmParams
    sigma: jax.Array
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class Medea(Task):
    """mEDEA in a swarm of e-pucks (see the module docstring).

    Attributes:
        n_robots: robots of the swarm.
        lifetime: steps per lifetime.
        lifetimes: lifetimes of ``run_online`` by default.
        arena_size: side of the square arena (m).
        w_max: weights and biases in [-w_max, w_max].
        transfer: ``"heard"`` (mEDEA) or ``"random"`` (the control condition).
    """

    n_robots: int = 10
    lifetime: int = 100
    lifetimes: int = 40
    arena_size: float = 0.8
    w_max: float = 5.0
    transfer: str = "heard"

    name = "medea"
    description = "mEDEA (Bredeche & Montanier 2012): online embodied swarm evolution"
    low = -1.0
    high = 1.0
    strategy = "snes"
    generations = 30
    pop_size = 16
    quick = {"generations": 8, "pop_size": 8, "lifetime": 60}

    def __post_init__(self):
        check_int_fields(self, ("n_robots", "lifetime", "lifetimes"))
        check_choice_fields(self, {"transfer": TRANSFERS})
        if self.n_robots < 2:
            raise ValueError(
                f"{self.name}: n_robots must be >= 2 (genomes spread between robots), "
                f"got {self.n_robots}"
            )

    @property
    def swarm(self) -> Swarm:
        """K e-pucks with IR sensors only."""
        world = WorldConfig(ir=True, light=False, ground=False, camera=False)
        return Swarm(SwarmConfig(world=world, n_robots=self.n_robots))

    @property
    def genome_size(self) -> int:
        return net_size(N_IR, 0, N_OUT)

    def default_params(self) -> MedeaParams:
        s = self.arena_size
        arena = make_arena(
            box_walls(0.0, 0.0, s, s),
            bounds=(0.0, 0.0, s, s),
            start_region=(0.05, 0.05, s - 0.05, s - 0.05),
        )
        world = make_params(arena, epuck())
        return MedeaParams(
            env=swarm_params(world, self.n_robots, comm_range=0.2),
            sigma=jnp.float32(0.03),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: MedeaParams) -> None:
        if float(np.asarray(params.sigma)) < 0:
            raise ValueError(f"task.sigma must be >= 0, got {params.sigma}")

    def live(self, key, state, genomes, active, params):
        """One lifetime from ``state``: (final state, heard (K, K), poses (T, K, 3)).

        ``heard[i, j]``: robot i received robot j's genome (j active, within range).
        """
        swarm, env = self.swarm, params.env
        k = self.n_robots
        k_obs, k_steps = jax.random.split(key)
        obs = swarm.observe(k_obs, state, env)
        others = ~jnp.eye(k, dtype=bool)

        def body(carry, key):
            state, obs, heard = carry
            commands = jax.vmap(lambda g, x: net_forward(g, x, 0, N_OUT, self.w_max))(
                genomes, obs.ir
            )
            commands = jnp.where(active[:, None], jnp.nan_to_num(commands), 0.0)
            state, obs, info = swarm.step(key, state, commands, env)
            gap = jnp.hypot(
                state.x[:, None] - state.x[None, :], state.y[:, None] - state.y[None, :]
            )
            hears = (gap <= env.comm_range) & others & active[None, :]
            return (state, obs, heard | hears), info.pose

        heard = jnp.zeros((k, k), bool)
        keys = jax.random.split(k_steps, self.lifetime)
        (state, _, heard), poses = jax.lax.scan(body, (state, obs, heard), keys)
        return state, heard, poses

    def evaluate(self, key, genome, params) -> EvalResult:
        """A swarm of clones of ``genome``, one lifetime: fitness = mean spread."""
        k_reset, k_live = jax.random.split(key)
        state = self.swarm.reset(k_reset, params.env)
        genomes = clone(genome, self.n_robots)
        active = jnp.ones((self.n_robots,), bool)
        _, heard, _ = self.live(k_live, state, genomes, active, params)
        spread = jnp.mean(jnp.sum(heard, axis=0).astype(jnp.float32))
        return EvalResult(
            fitness=spread,
            terms={"spread": spread},
            network_size=active_weights(genome, params.active_threshold, self.w_max),
        )

    def rollout(self, key, genome, params) -> dict[str, Any]:
        k_reset, k_live = jax.random.split(key)
        state = self.swarm.reset(k_reset, params.env)
        genomes = clone(genome, self.n_robots)
        active = jnp.ones((self.n_robots,), bool)
        _, _, poses = self.live(k_live, state, genomes, active, params)
        return {"pose": poses[:, 0], "poses": poses}


def online_evolution(
    key: PRNGKey, task: Medea, params: MedeaParams, lifetimes: int
) -> dict[str, jax.Array]:
    """mEDEA for ``lifetimes`` lifetimes (pure; jit / vmap over keys).

    Returns:
        ``spread`` (L,) mean number of robots each active robot reached, ``n_active``
        (L,), ``genomes`` (L, K, D) and ``active`` (L, K) at the start of each
        lifetime, ``heard`` (L, K, K) (robot i received robot j's genome), ``donor``
        (L, K) the robot whose genome each robot takes next (-1: none, it falls
        silent), ``final_pose`` (L, K, 3).
    """
    k = task.n_robots
    k_reset, k_genomes, k_run = jax.random.split(key, 3)
    state = task.swarm.reset(k_reset, params.env)
    genomes = jax.random.uniform(
        k_genomes, (k, task.genome_size), jnp.float32, task.low, task.high
    )
    active = jnp.ones((k,), bool)

    def lifetime(carry, key):
        state, genomes, active = carry
        k_live, k_pick, k_mutate = jax.random.split(key, 3)
        new_state, heard, poses = task.live(k_live, state, genomes, active, params)
        reached = jnp.sum(heard, axis=0).astype(jnp.float32)  # (K,) per sender
        n_active = jnp.sum(active)
        spread = jnp.sum(jnp.where(active, reached, 0.0)) / jnp.maximum(n_active, 1)
        scores = jax.random.uniform(k_pick, (k, k))
        if task.transfer == "heard":
            donors = heard
        else:  # the control: any other active robot, met or not
            donors = active[None, :] & ~jnp.eye(k, dtype=bool)
        pick = jnp.argmax(jnp.where(donors, scores, -1.0), axis=1)
        noise = params.sigma * jax.random.normal(k_mutate, genomes.shape)
        offspring = jnp.clip(genomes[pick] + noise, task.low, task.high)
        got = jnp.any(heard, axis=1)
        record = {
            "spread": spread,
            "n_active": n_active,
            "heard": heard,
            "donor": jnp.where(got, pick, -1),
            "genomes": genomes,
            "active": active,
            "final_pose": poses[-1],
        }
        new_genomes = jnp.where(got[:, None], offspring, genomes)
        return (new_state, new_genomes, got), record

    keys = jax.random.split(k_run, lifetimes)
    _, records = jax.lax.scan(lifetime, (state, genomes, active), keys)
    return records


def late_spread(seeds, task: Medea, lifetimes: int) -> np.ndarray:
    """Per swarm (``jax.random.key(seed)``), the mean spread of the second half of
    ``lifetimes`` lifetimes of ``online_evolution`` with the task's default params;
    one compiled program over all swarms."""
    params = task.default_params()
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds))
    run = jax.jit(jax.vmap(lambda k: online_evolution(k, task, params, lifetimes)))
    return np.asarray(run(keys)["spread"])[:, lifetimes // 2 :].mean(axis=1)


@functools.partial(jax.jit, static_argnums=(1, 2))
def _run(key, task, lifetimes, params):
    return online_evolution(key, task, params, lifetimes)


def run_online(
    key: PRNGKey,
    task: Medea,
    lifetimes: int | None = None,
    *,
    params: MedeaParams | None = None,
) -> dict[str, np.ndarray]:
    """Run mEDEA on one swarm (jitted ``lax.scan``); see ``online_evolution``.

    Args:
        key: PRNG key of the whole run.
        task: a ``Medea`` task (e.g. ``jaxevo.tasks.get("medea")``).
        lifetimes: default ``task.lifetimes``.
        params: default ``task.default_params()``.
    """
    lifetimes = task.lifetimes if lifetimes is None else lifetimes
    if isinstance(lifetimes, bool) or not isinstance(lifetimes, int) or lifetimes < 1:
        raise ValueError(f"lifetimes must be an int >= 1, got {lifetimes!r}")
    params = task.default_params() if params is None else params
    task.validate_params(params)
    records = _run(key, task, lifetimes, params)
    return {k: np.asarray(v) for k, v in jax.device_get(records).items()}


MEDEA = register(Medea())
