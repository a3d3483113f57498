"""``aggregation``: a homogeneous swarm of e-pucks evolves to gather in one cluster.

The classic swarm task (Trianni, Gross, Labella, Sahin & Dorigo 2003, "Evolving
aggregation behaviors in a group of robots"; Gauci, Chen, Li, Dodd & Gross 2014,
"Self-organized aggregation without computation", both measuring how close the robots
end up): K e-pucks start at random non-overlapping poses in a square box and share one
controller (one genome cloned into K bodies, each with its own network state). The
fitness is the negative mean pairwise distance between the robots' centres over the
last ``final_window`` steps of a trial,

    F = - mean_{t in last window} 2 / (K (K - 1)) sum_{i < j} |p_i(t) - p_j(t)|   (m),

averaged over ``n_trials`` random starts (maximised: 0 would be every centre on one
point; bodies touching in a tight cluster of 5 e-pucks score about -0.1). Reported
terms: ``pair_distance`` (-F), ``dispersion`` (Gauci et al.'s second moment about the
centroid, ``sum_i |p_i - c|^2 / (4 r^2)``, at the last step), ``largest_cluster``
(fraction of robots in the largest group whose bodies are within ``cluster_gap`` of a
neighbour, at the last step) and ``robot_contacts`` (mean robot-robot contacts per
robot-step).

Setup (choices the papers leave to the robot; all settable):

* world: ``jaxevo.envs.world2d.Swarm`` with ``n_robots`` e-pucks (radius 35 mm,
  0.129 m/s) in an ``arena_size`` box of white walls; robots are dark (shade 0.2), so
  a robot reads other robots as dark patches on white walls;
* sensors: the 8 IR proximity sensors (they see walls and the other bodies, 5 cm
  range) and a linear camera of ``camera_pixels`` pixels over ``camera_fov_deg`` in 3
  sectors, fed as ``1 - sector`` (1 = a robot fills the sector, 0 = white wall); 5 %
  relative uniform noise;
* network: the additive tanh net of ``obstacle-avoidance`` (``n_hidden`` hidden
  units, biases, no recurrence), 11 inputs -> 2 wheel commands in [-1, 1];
* strategy: the generational GA of ``obstacle-avoidance`` (best 20 % reproduce, one
  elite, Gaussian mutation); population 48 for 40 generations of 400-step trials
  (``--quick``: 32 x 15 generations, 200 steps, about a minute on 2 CPU cores).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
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
from jaxevo.genome import GenomeMap, Policy, additive_encoding
from jaxevo.tasks import EvalResult, Task, check_int_fields, register

N_IR, N_SECTORS = 8, 3
ROBOT_SHADE = 0.2


@struct.dataclass
class AggregationParams:
    """Sweepable numbers of ``aggregation``.

    Attributes:
        env: the swarm world (arena, e-puck, sensor numbers, robot shades).
        cluster_gap: body-to-body distance (m) that joins two robots in a cluster.
    """

    env: SwarmParams
    cluster_gap: jax.Array


def pair_distance(xy: jax.Array) -> jax.Array:
    """Mean distance over the K (K - 1) / 2 robot pairs of positions (..., K, 2)."""
    k = xy.shape[-2]
    d = jnp.linalg.norm(xy[..., :, None, :] - xy[..., None, :, :] + 0.0, axis=-1)
    upper = jnp.triu(jnp.ones((k, k), bool), 1)
    return jnp.sum(jnp.where(upper, d, 0.0), axis=(-2, -1)) / (k * (k - 1) / 2)


def largest_cluster(xy: jax.Array, link: jax.Array) -> jax.Array:
    """Fraction of the K robots in the largest group of centres chained within
    ``link`` of each other (connected components by K rounds of min-label spread)."""
    k = xy.shape[0]
    d = jnp.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    adjacent = d <= link
    label = jnp.arange(k)
    for _ in range(k):
        label = jnp.min(jnp.where(adjacent, label[None, :], k), axis=1)
    sizes = jnp.sum(label[None, :] == jnp.arange(k)[:, None], axis=1)
    return jnp.max(sizes).astype(jnp.float32) / k


@dataclasses.dataclass(frozen=True)
class Aggregation(Task):
    """Swarm aggregation: K e-pucks, one shared controller, gather in one cluster.

    Attributes:
        n_robots: K robots per trial (>= 2).
        n_steps: control steps per trial (100 ms each).
        n_trials: random starts averaged per evaluation.
        final_window: last steps whose mean pair distance is the fitness.
        n_hidden: hidden tanh units.
        arena_size: side of the square box (m).
        camera_pixels: camera pixels (3 sectors).
        camera_fov_deg: camera field of view (degrees).
    """

    n_robots: int = 5
    n_steps: int = 400
    n_trials: int = 2
    final_window: int = 20
    n_hidden: int = 2
    arena_size: float = 0.8
    camera_pixels: int = 12
    camera_fov_deg: float = 120.0

    name = "aggregation"
    description = (
        "swarm: K e-pucks share one evolved net (8 IR + camera) and gather in one "
        "cluster; F = -mean pairwise distance at the end (GA)"
    )
    genome_kind = "real"
    low = -1.0
    high = 1.0
    strategy = "ga"
    strategy_options = {"selection": "truncation", "crossover": "none"}
    strategy_params = {
        "truncation_fraction": 0.2,
        "n_elites": 1,
        "mutation_rate": 0.15,
        "mutation_sigma": 0.2,
    }
    generations = 40
    pop_size = 48
    seeds = 1
    quick = {"generations": 15, "pop_size": 32, "n_steps": 200}

    def __post_init__(self):
        check_int_fields(self, ("n_steps", "n_trials", "final_window", "camera_pixels"))
        check_int_fields(self, ("n_robots",), low=2)
        check_int_fields(self, ("n_hidden",), low=0)
        if self.final_window > self.n_steps:
            raise ValueError(
                f"{self.name}: final_window={self.final_window} exceeds n_steps="
                f"{self.n_steps}"
            )
        if self.camera_pixels < N_SECTORS:
            raise ValueError(f"{self.name}: camera_pixels must be >= {N_SECTORS}")
        if not (self.arena_size > 0 and 0 < self.camera_fov_deg <= 360):
            raise ValueError(
                f"{self.name}: need arena_size > 0 and 0 < camera_fov_deg <= 360"
            )
        object.__setattr__(
            self,
            "_net",
            additive_encoding(
                N_IR + N_SECTORS,
                self.n_hidden,
                2,
                recurrence="none",
                bias=True,
                w_max=5.0,
                b_max=2.0,
            ),
        )

    @property
    def swarm(self) -> Swarm:
        """The swarm world: IR and camera, 5 % relative uniform noise."""
        return Swarm(
            SwarmConfig(
                world=WorldConfig(
                    ir=True,
                    light=False,
                    ground=False,
                    camera=True,
                    camera_pixels=self.camera_pixels,
                    camera_sectors=N_SECTORS,
                    noise="uniform",
                ),
                n_robots=self.n_robots,
            )
        )

    @property
    def net(self) -> Any:
        """The additive network spec."""
        return self._net[0]

    @property
    def genome_map(self) -> GenomeMap:
        """Normalised genome <-> net params."""
        return self._net[1]

    @property
    def genome_size(self) -> int:
        return self.genome_map.size

    def default_params(self) -> AggregationParams:
        s = self.arena_size
        arena = make_arena(
            box_walls(0.0, 0.0, s, s),
            bounds=(0.0, 0.0, s, s),
            start_region=(0.05, 0.05, s - 0.05, s - 0.05),
        )
        robot = epuck().replace(camera_fov=jnp.float32(np.deg2rad(self.camera_fov_deg)))
        world = make_params(arena, robot, noise_level=0.05)
        return AggregationParams(
            env=swarm_params(world, self.n_robots, shade=ROBOT_SHADE),
            cluster_gap=jnp.float32(0.02),
        )

    def validate_params(self, params: AggregationParams) -> None:
        if float(np.asarray(params.cluster_gap)) < 0:
            raise ValueError(f"task.cluster_gap must be >= 0, got {params.cluster_gap}")
        if float(np.asarray(params.env.world.sensors.noise_level)) < 0:
            raise ValueError("env.world.sensors.noise_level must be >= 0")

    def policy(self, genome: jax.Array) -> Policy:
        """One robot's controller: inputs (11,) -> wheel commands (2,)."""
        net = self.net
        net_params = self.genome_map.decode(genome)

        def init(key):
            return net.init(net_params, key)

        def step(state, inputs):
            state, o = net.step(net_params, state, inputs)
            return state, o[-2:], o[N_IR + N_SECTORS :]

        return Policy(init, step)

    def episode(self, key, policy: Policy, params: AggregationParams) -> dict:
        """One trial; per-step records with leading axes (T, K): ``pose`` (T, K, 3),
        ``inputs`` (T, K, 11), ``command`` (T, K, 2), ``robot_collided`` (T, K)."""
        swarm, env, k = self.swarm, params.env, self.n_robots
        k_reset, k_obs, k_net, k_steps = jax.random.split(key, 4)
        state = swarm.reset(k_reset, env)
        pstate = jax.vmap(policy.init)(jax.random.split(k_net, k))
        robot_step = jax.vmap(policy.step)

        def body(carry, sense_key):
            state, pstate = carry
            obs = swarm.observe(sense_key, state, env)
            inputs = jnp.concatenate([obs.ir, 1.0 - obs.camera_sectors], axis=-1)
            pstate, command, _ = robot_step(pstate, inputs)
            command = jnp.clip(jnp.nan_to_num(command), -1.0, 1.0)
            state, info = swarm.advance(state, command, env)
            record = {
                "pose": info.pose,
                "inputs": inputs,
                "command": command,
                "robot_collided": info.robot_collided,
            }
            return (state, pstate), record

        step_keys = jax.random.split(k_steps, self.n_steps)
        sense_keys = jnp.concatenate([k_obs[None], step_keys[:-1]])
        _, records = jax.lax.scan(body, (state, pstate), sense_keys)
        return records

    def terms(self, records, params: AggregationParams) -> dict[str, jax.Array]:
        """Fitness and terms of one trial's records (module docstring)."""
        xy = records["pose"][..., :2]
        window = pair_distance(xy[-self.final_window :])
        end = xy[-1]
        radius = params.env.world.robot.radius
        centre = jnp.mean(end, axis=0)
        link = 2.0 * radius + params.cluster_gap
        return {
            "fitness": -jnp.mean(window),
            "pair_distance": jnp.mean(window),
            "dispersion": jnp.sum((end - centre) ** 2) / (4.0 * radius**2),
            "largest_cluster": largest_cluster(end, link),
            "robot_contacts": jnp.mean(records["robot_collided"].astype(jnp.float32)),
        }

    def score(self, key, policy: Policy, params: AggregationParams):
        """Fitness and terms averaged over ``n_trials`` random starts."""
        keys = jax.random.split(key, self.n_trials)
        out = jax.vmap(lambda kk: self.terms(self.episode(kk, policy, params), params))(
            keys
        )
        return {name: jnp.mean(v) for name, v in out.items()}

    def evaluate(self, key, genome, params) -> EvalResult:
        scores = self.score(key, self.policy(genome), params)
        fitness = scores.pop("fitness")
        return EvalResult(
            fitness=jnp.where(jnp.isfinite(fitness), fitness, -jnp.inf),
            terms=scores,
            network_size=jnp.float32(self.genome_size),
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        """The first trial of an evaluation with this key (same start poses)."""
        k_trial = jax.random.split(key, self.n_trials)[0]
        return self.episode(k_trial, self.policy(genome), params)

    def render_replay(self, rollout, path, params) -> None:
        from jaxevo.plot.world import animate_swarm, plot_swarm

        path = Path(path)
        poses = np.asarray(rollout["pose"])
        env = jax.tree_util.tree_map(np.asarray, params.env)
        radius = float(env.world.robot.radius)
        final = float(np.mean(np.asarray(pair_distance(jnp.asarray(poses[-1, :, :2])))))
        title = (
            f"{self.name}: {poses.shape[1]} e-pucks, mean pair distance "
            f"{final:.3f} m at the end"
        )
        suffix = path.suffix.lower()
        if suffix == ".gif":
            animate_swarm(
                env.world.arena,
                poses,
                path,
                radius=radius,
                shade=env.shade,
                stride=max(1, poses.shape[0] // 40),
                fps=8,
            )
            return
        if suffix != ".png":
            raise ValueError(f"replay output {path} must end in .png or .gif")
        plot_swarm(
            env.world.arena,
            poses,
            radius=radius,
            shade=env.shade,
            title=title,
            path=path,
        )


AGGREGATION = register(Aggregation())
