"""``predator-prey``: co-evolved Khepera predator and prey (Floreano & Nolfi 1997).

After Floreano & Nolfi (1997), "God save the red queen! Competition in co-evolutionary
robotics", and Nolfi & Floreano (1998), "Coevolving predator and prey robots: do arms
races arise in artificial evolution?": two Khepera robots in a square arena, the
predator with its 8 IR sensors and a linear camera (36 deg, here averaged into
``camera_sectors`` = 5 photoreceptors), the prey with the 8 IR sensors only and twice
the predator's top speed. A match lasts ``n_steps`` 100 ms steps and ends when the
bodies touch (``Swarm``'s robot-robot contact, or centres closer than
``catch_distance``). Fitness, as in the paper: the predator scores 1 - t/T when it
catches the prey at step t (1 for an immediate catch, 0 if it never does), the prey
t / T, the fraction of the match it survived: a zero-sum game. Both populations are
co-evolved by the runner (``jaxevo.tasks.coevolution``): each individual meets
``n_opponents`` opponents of the current generation (or of the hall of fame).

Reconstructed / simplified (the paper's values where it gives them): arena
``arena_size`` = 0.47 m square with white walls; the prey's body is black
(``env.shade``) and the predator's grey, so the prey is dark in the predator's camera
(the camera input is ``1 - grey level``); both robots have the same ``Robot`` with the
prey's top speed (2 x Khepera's 0.08 m/s) and the predator's wheel commands are
halved; controllers are feed-forward tanh perceptrons (the paper's had recurrent
output units), weights in [-``w_max``, ``w_max``]; random start poses.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    BLACK,
    GREY,
    Swarm,
    SwarmConfig,
    SwarmParams,
    WorldConfig,
    box_walls,
    khepera,
    make_arena,
    make_params,
    swarm_params,
)
from jaxevo.tasks import CoevolutionTask, EvalResult, check_int_fields, register
from jaxevo_tasks._swarm_common import active_weights, net_forward, net_size

N_IR, N_OUT = 8, 2


@struct.dataclass
class PredatorPreyParams:
    """Sweepable numbers of predator-prey.

    Attributes:
        env: the two-robot world (robot 0 the predator, robot 1 the prey).
        predator_speed: factor on the predator's wheel commands (0.5: half the prey's
            top speed).
        catch_distance: centres closer than this count as a catch (m).
        active_threshold: ``|w|`` above which a weight counts in network_size.
    """

    env: SwarmParams
    predator_speed: jax.Array
    catch_distance: jax.Array
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class PredatorPrey(CoevolutionTask):
    """Khepera predator (IR + camera) vs faster prey (IR), co-evolved.

    Attributes:
        n_steps: steps (100 ms) per match.
        camera_sectors: photoreceptors of the predator's camera.
        arena_size: side of the square arena (m).
        w_max: weights and biases in [-w_max, w_max].
    """

    n_steps: int = 200
    camera_sectors: int = 5
    arena_size: float = 0.47
    w_max: float = 5.0

    name = "predator-prey"
    description = "Floreano & Nolfi 1997: co-evolved Khepera predator (camera) and prey"
    populations = ("predator", "prey")
    low = -1.0
    high = 1.0
    strategy = "snes"
    generations = 60
    pop_size = 32
    quick = {"generations": 15, "pop_size": 16, "n_steps": 100}

    def __post_init__(self):
        super().__post_init__()
        check_int_fields(self, ("n_steps", "camera_sectors"))
        if not self.arena_size > 0.2:
            raise ValueError(
                f"{self.name}: arena_size must be > 0.2 m (two Kheperas), got "
                f"{self.arena_size!r}"
            )

    @property
    def swarm(self) -> Swarm:
        """Two Kheperas, IR and camera, no light or floor sensors."""
        world = WorldConfig(
            ir=True,
            light=False,
            ground=False,
            camera=True,
            camera_pixels=3 * self.camera_sectors,
            camera_sectors=self.camera_sectors,
        )
        return Swarm(SwarmConfig(world=world, n_robots=2))

    @property
    def genome_sizes(self) -> tuple[int, int]:
        return (
            net_size(N_IR + self.camera_sectors, 0, N_OUT),
            net_size(N_IR, 0, N_OUT),
        )

    def default_params(self) -> PredatorPreyParams:
        s = self.arena_size
        arena = make_arena(
            box_walls(0.0, 0.0, s, s),
            bounds=(0.0, 0.0, s, s),
            start_region=(0.05, 0.05, s - 0.05, s - 0.05),
        )
        world = make_params(arena, khepera(max_speed=0.16))
        return PredatorPreyParams(
            env=swarm_params(world, 2, shade=np.array([GREY, BLACK], np.float32)),
            predator_speed=jnp.float32(0.5),
            catch_distance=jnp.float32(2 * 0.0275 + 0.005),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: PredatorPreyParams) -> None:
        speed = float(np.asarray(params.predator_speed))
        if not 0 < speed <= 1:
            raise ValueError(f"task.predator_speed must be in (0, 1], got {speed}")

    def _match(self, key, genome_a, genome_b, params):
        swarm, env = self.swarm, params.env
        k_reset, k_obs, k_steps = jax.random.split(key, 3)
        state = swarm.reset(k_reset, env)
        obs = swarm.observe(k_obs, state, env)

        def body(carry, k):
            state, obs, caught = carry
            seen = 1.0 - obs.camera_sectors[0]
            cmd_a = net_forward(
                genome_a, jnp.concatenate([obs.ir[0], seen]), 0, N_OUT, self.w_max
            )
            cmd_b = net_forward(genome_b, obs.ir[1], 0, N_OUT, self.w_max)
            commands = jnp.stack([params.predator_speed * cmd_a, cmd_b])
            commands = jnp.where(caught, 0.0, jnp.nan_to_num(commands))
            state, obs, info = swarm.step(k, state, commands, env)
            gap = jnp.hypot(state.x[0] - state.x[1], state.y[0] - state.y[1])
            touch = info.robot_collided[0] | (gap < params.catch_distance)
            record = {"pose": info.pose, "caught": caught | touch, "gap": gap}
            return (state, obs, caught | touch), record

        keys = jax.random.split(k_steps, self.n_steps)
        _, records = jax.lax.scan(body, (state, obs, jnp.asarray(False)), keys)
        return records

    def evaluate_match(self, key, genome_a, genome_b, params):
        records = self._match(key, genome_a, genome_b, params)
        survived = jnp.sum(~records["caught"]).astype(jnp.float32) / self.n_steps
        caught = records["caught"][-1].astype(jnp.float32)
        threshold = params.active_threshold
        terms = {"caught": caught, "survived": survived}
        predator = EvalResult(
            fitness=1.0 - survived,
            terms=terms,
            network_size=active_weights(genome_a, threshold, self.w_max),
        )
        prey = EvalResult(
            fitness=survived,
            terms=terms,
            network_size=active_weights(genome_b, threshold, self.w_max),
        )
        return predator, prey

    def rollout_match(self, key, genome_a, genome_b, params):
        records = self._match(key, genome_a, genome_b, params)
        return {
            "pose": records["pose"][:, 0],
            "prey_pose": records["pose"][:, 1],
            "gap": records["gap"],
            "caught": records["caught"],
        }


PREDATOR_PREY = register(PredatorPrey())
