"""``obstacle-avoidance``: ENS3's Khepera obstacle-avoidance experiment (the main task).

Paper 000 (the ENS3 paper, section 3.1, experiment A1): a
simulated Khepera reads its 6 front and 2 rear IR proximity sensors (8 linear input
buffers) and drives its two wheels from two tanh output neurons. "For a given time T go
straight ahead as long and as fast as possible": with ``m_i = 0 if out_i < 0 else
out_i`` (``jaxevo.nets.rectify``),

    F = sum_t [ alpha * (m1(t) + m2(t)) - beta * |m1(t) - m2(t)| ]

*(reconstructed: the printed equation is damaged)*, and the evaluation of an individual
"was terminated when bumping into an obstacle": the step in which the body first touches
a wall or cylinder, and every later one, scores 0. A robot driving straight at full speed
through free space for n steps therefore scores exactly ``2 * alpha * n``.

Setup here (choices the paper leaves open or lost to the damaged scan, all settable):

* arena: ``ens3_arena(arena_level)``, level 1 by default (a 1 m box with two 45-degree
  wedges and a central diamond); the start pose is random in the box for every trial;
* network: ``"additive"`` (default) = the paper's standard additive tanh neurons in
  discrete time (``jaxevo.nets.Additive``) with ``n_hidden`` hidden units, every input
  linked to every hidden and output unit, hidden units to outputs, and biases evolved
  (``bias=False`` gives the paper's zero biases; with noise-free sensors reading
  exactly 0 in free space such a net cannot start moving). ``recurrence`` adds links
  among hidden units (``"hidden"``) or among hidden and output units with
  self-connections (``"full"``, ENS3's freedom). The default is ``"none"``: with
  discrete-time tanh recurrence the rectified fitness is exploited by motor
  oscillations of period 2-3 (full speed forward one step, backward the next: every
  forward step scores, every backward step is free, the robot never moves), which
  our GA finds in generation 0 and rarely leaves (measured: 4 seeds of ``--quick``
  end at 300-450 with ``"full"`` and at 550-567 of the maximum 600 with ``"none"``);
  ENS3 grew its networks from no hidden units and no links, which avoids such
  attractors early on. ``"ctrnn"``: a fixed-topology CTRNN (``jaxevo.nets.CTRNN``,
  paper-002 ranges, dt = 1 step) of ``n_hidden + 2`` fully connected neurons whose
  last two sigmoid activations A drive the wheels as ``2 A - 1``;
* the motor signal ``out`` in [-1, 1] is the wheel command (fraction of the Khepera's
  0.08 m/s), the fitness sees its rectified value m;
* 5 % relative uniform noise on the IR readings (the Khepera Simulator's sensors are
  noisy); 100 ms control period; F averaged over ``n_trials`` random starts;
* genome: one real gene in [-1, 1] per evolvable parameter, scaled linearly to the
  parameter's range (``GenomeMap`` over ``jaxevo.genome.RealEncoding``), so the
  strategy's step sizes do not depend on the network's units;
* strategy: the generational GA (best 20 % reproduce, one elite, Gaussian mutation),
  population 60 for 100 generations of 1000-step evaluations, as in the paper
  ("average population size ~50", "around 100 generations"); ``--quick``: population 48,
  30 generations, 300-step evaluations (about a minute on 2 CPU cores).

``network_size`` counts the evolvable connections with ``|w| > active_threshold``.
``EvalResult.descriptor`` (for quality-diversity strategies, e.g. ``--strategy
map-elites``; the fitness does not use it): the mean left and right wheel commands over
every step of every trial, mapped from [-1, 1] to [0, 1].
The shared pieces (``Policy``, ``GenomeMap``, net builders, the replay drawing) are
reused by the foraging tasks (``jaxevo_tasks.foraging``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    ENS3_LEVELS,
    World,
    WorldConfig,
    WorldParams,
    ens3_arena,
    khepera,
    make_params,
)
from jaxevo.genome import (
    RECURRENCES,
    GenomeMap,
    Policy,
    active_connections,
    additive_encoding,
    additive_weight_mask,
    ctrnn_encoding,
)
from jaxevo.tasks import (
    EvalResult,
    Task,
    check_choice_fields,
    check_int_fields,
    register,
)

NETWORKS = ("additive", "ctrnn")
NOISE_KINDS = ("none", "uniform", "gaussian")


# --------------------------------------------------------------------------- shared


def draw_replay(
    arena: Any,
    rollout: Mapping[str, Any],
    path: str | Path,
    *,
    radius: float,
    title: str,
    stop: int | None = None,
) -> None:
    """Arena + trajectory (PNG) or an animation of it (GIF), up to step ``stop``."""
    from jaxevo.plot.world import animate_rollout, plot_world

    path = Path(path)
    poses = np.asarray(rollout["pose"])
    end = poses.shape[0] if stop is None else max(1, min(stop, poses.shape[0]))
    poses = poses[:end]
    suffix = path.suffix.lower()
    if suffix == ".gif":
        animate_rollout(
            arena, poses, path, radius=radius, stride=max(1, end // 40), fps=8
        )
        return
    if suffix != ".png":
        raise ValueError(f"replay output {path} must end in .png or .gif")
    fig = plot_world(arena, poses, radius=radius, title=title)
    if stop is not None and end < np.asarray(rollout["pose"]).shape[0]:
        fig.axes[0].plot(poses[-1, 0], poses[-1, 1], "x", color="red", ms=12, mew=3)
    fig.savefig(path, dpi=100)


# ----------------------------------------------------------------------- the task


@struct.dataclass
class ObstacleParams:
    """Sweepable numbers of ``obstacle-avoidance``.

    Attributes:
        env: the world (arena, Khepera, sensor numbers incl. ``sensors.noise_level``).
        alpha: weight of the forward term ``m1 + m2``.
        beta: weight of the turning penalty ``|m1 - m2|``.
        active_threshold: ``|w|`` above which a connection counts in network_size.
    """

    env: WorldParams
    alpha: jax.Array
    beta: jax.Array
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class ObstacleAvoidance(Task):
    """ENS3 obstacle avoidance: Khepera, 8 IR in, 2 motors out, stop at a collision.

    Attributes:
        n_steps: control steps per trial (T; 100 ms each).
        n_trials: trials (random starts) averaged per evaluation.
        n_hidden: hidden neurons.
        network: ``"additive"`` (tanh, ENS3) or ``"ctrnn"``.
        recurrence: links among non-input units of the additive net: ``"none"``,
            ``"hidden"`` (hidden -> hidden) or ``"full"`` (any, ENS3's freedom).
        bias: evolve biases (additive net).
        w_max, b_max: weight / bias range ``[-max, max]`` (additive net).
        arena_level: ``ens3_arena`` level 0..3.
        noise: IR noise kind, ``"none"``, ``"uniform"`` or ``"gaussian"`` (relative).
        ir_rays: rays per IR sensor.
    """

    n_steps: int = 1000
    n_trials: int = 3
    n_hidden: int = 2
    network: str = "additive"
    recurrence: str = "none"
    bias: bool = True
    w_max: float = 5.0
    b_max: float = 2.0
    arena_level: int = 1
    noise: str = "uniform"
    ir_rays: int = 1

    name = "obstacle-avoidance"
    description = (
        "paper 000 A1, the main task: Khepera obstacle avoidance, 8 IR -> fixed "
        "tanh net -> 2 motors, stop at a collision (GA)"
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
    generations = 100
    pop_size = 60
    seeds = 1
    quick = {"generations": 30, "pop_size": 48, "n_steps": 300, "n_trials": 2}
    descriptor_low = (0.0, 0.0)
    descriptor_high = (1.0, 1.0)

    def __post_init__(self):
        check_int_fields(self, ("n_steps", "n_trials", "ir_rays"))
        check_int_fields(self, ("n_hidden",), low=0)
        check_choice_fields(
            self,
            {
                "network": NETWORKS,
                "arena_level": ENS3_LEVELS,
                "recurrence": RECURRENCES,
                "noise": NOISE_KINDS,
            },
        )
        if not (self.w_max > 0 and self.b_max >= 0):
            raise ValueError(f"{self.name}: need w_max > 0 and b_max >= 0")
        # Built eagerly (never inside a trace); not dataclass fields.
        object.__setattr__(self, "_net", self._build_net())

    # ------------------------------------------------------------ static pieces
    @property
    def world(self) -> World:
        """The world with only the IR sensors computed."""
        return World(
            WorldConfig(
                ir=True,
                light=False,
                ground=False,
                camera=False,
                noise=self.noise,
                noise_mode="relative",
                ir_rays=self.ir_rays,
            )
        )

    def _build_net(self) -> tuple[Any, GenomeMap]:
        if self.network == "ctrnn":
            return ctrnn_encoding(8, self.n_hidden + 2)
        return additive_encoding(
            8,
            self.n_hidden,
            2,
            recurrence=self.recurrence,
            bias=self.bias,
            w_max=self.w_max,
            b_max=self.b_max,
        )

    @property
    def net(self) -> Any:
        """The network spec (``Additive`` or ``CTRNN``)."""
        return self._net[0]

    @property
    def genome_map(self) -> GenomeMap:
        """Normalised genome <-> net params."""
        return self._net[1]

    @property
    def genome_size(self) -> int:
        return self.genome_map.size

    def default_params(self) -> ObstacleParams:
        return ObstacleParams(
            env=make_params(ens3_arena(self.arena_level), khepera(), noise_level=0.05),
            alpha=jnp.float32(1.0),
            beta=jnp.float32(1.0),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: ObstacleParams) -> None:
        if not float(np.asarray(params.alpha)) > 0:
            raise ValueError(f"task.alpha must be > 0, got {params.alpha}")
        if float(np.asarray(params.beta)) < 0:
            raise ValueError(f"task.beta must be >= 0, got {params.beta}")
        if not float(np.asarray(params.env.robot.max_speed)) > 0:
            raise ValueError("env.robot.max_speed must be > 0")
        if float(np.asarray(params.env.sensors.noise_level)) < 0:
            raise ValueError("env.sensors.noise_level must be >= 0")

    # ---------------------------------------------------------------- controller
    def policy(self, genome: jax.Array) -> Policy:
        """The controller a genome encodes: IR (8,) -> wheel commands (2,)."""
        net = self.net
        net_params = self.genome_map.decode(genome)

        def init(key):
            return net.init(net_params, key)

        if self.network == "ctrnn":

            def step(state, inputs):
                state, act = net.step(net_params, state, inputs)
                return state, 2.0 * act[-2:] - 1.0, act

        else:

            def step(state, inputs):
                state, o = net.step(net_params, state, inputs)
                return state, o[-2:], o[8:]

        return Policy(init, step)

    def network_size(self, genome: jax.Array, params: ObstacleParams) -> jax.Array:
        """Evolvable connections with ``|w| > active_threshold``."""
        p = self.genome_map.decode(genome)
        if self.network == "ctrnn":
            every_w = np.ones(p.w.shape, bool)
            every_in = np.ones(p.w_in.shape, bool)
            return active_connections(
                p.w, every_w, params.active_threshold
            ) + active_connections(p.w_in, every_in, params.active_threshold)
        evolvable = additive_weight_mask(8, self.n_hidden, 2, self.recurrence)
        return active_connections(p.w, evolvable, params.active_threshold)

    # ---------------------------------------------------------------- episodes
    def episode(
        self, key: jax.Array, policy: Policy, params: ObstacleParams
    ) -> dict[str, jax.Array]:
        """One trial of ``n_steps`` with any policy; per-step records (leading axis T).

        Records: ``pose`` (T, 3) after each step, ``ir`` (T, 8) the inputs the policy
        saw, ``command`` (T, 2), ``activations`` (T, A), ``collided`` (T,) this step,
        ``alive`` (T,) no collision up to and including this step, ``reward`` (T,)
        the fitness increment (0 once not alive), ``forward`` / ``turning`` (T,) its
        two terms.
        """
        world, env = self.world, params.env
        k_reset, k_obs, k_net, k_steps = jax.random.split(key, 4)
        wstate = world.reset(k_reset, env)
        carry = (wstate, policy.init(k_net), jnp.ones((), bool))

        # Step t reads the IR with sense_keys[t] at the top of the body, then moves:
        # the same reads as reading after each move (key k_obs first, then each move's
        # key), but the sensor code is traced and compiled once, and the read after the
        # last move, which no step uses, is never made.
        def body(carry, sense_key):
            wstate, pstate, alive = carry
            ir = world.observe(sense_key, wstate, env).ir
            pstate, command, activations = policy.step(pstate, ir)
            command = jnp.clip(jnp.nan_to_num(command), -1.0, 1.0)
            wstate, info = world.advance(wstate, command, env)
            alive = alive & ~info.collided
            m = jnp.maximum(command, 0.0)
            forward = jnp.where(alive, params.alpha * (m[0] + m[1]), 0.0)
            turning = jnp.where(alive, -params.beta * jnp.abs(m[0] - m[1]), 0.0)
            record = {
                "pose": info.pose,
                "ir": ir,
                "command": command,
                "activations": activations,
                "collided": info.collided,
                "alive": alive,
                "forward": forward,
                "turning": turning,
                "reward": forward + turning,
            }
            return (wstate, pstate, alive), record

        step_keys = jax.random.split(k_steps, self.n_steps)
        sense_keys = jnp.concatenate([k_obs[None], step_keys[:-1]])
        _, records = jax.lax.scan(body, carry, sense_keys)
        return records

    def score(
        self, key: jax.Array, policy: Policy, params: ObstacleParams
    ) -> dict[str, jax.Array]:
        """Fitness and terms of a policy, averaged over ``n_trials`` random starts."""
        keys = jax.random.split(key, self.n_trials)
        rec = jax.vmap(lambda k: self.episode(k, policy, params))(keys)
        out = {
            "forward": jnp.sum(rec["forward"], axis=-1),
            "turning": jnp.sum(rec["turning"], axis=-1),
            "alive_steps": jnp.sum(rec["alive"], axis=-1).astype(jnp.float32),
        }
        out = {k: jnp.mean(v) for k, v in out.items()}
        out["fitness"] = out["forward"] + out["turning"]
        out["mean_command"] = jnp.mean(rec["command"], axis=(0, 1))
        return out

    def evaluate(self, key, genome, params) -> EvalResult:
        scores = self.score(key, self.policy(genome), params)
        fitness = scores.pop("fitness")
        mean_command = scores.pop("mean_command")
        return EvalResult(
            fitness=jnp.where(jnp.isfinite(fitness), fitness, -jnp.inf),
            terms=scores,
            network_size=self.network_size(genome, params),
            descriptor=0.5 * (mean_command + 1.0),
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        """The first trial of an evaluation with this key (same start pose)."""
        k_trial = jax.random.split(key, self.n_trials)[0]
        return self.episode(k_trial, self.policy(genome), params)

    def render_replay(self, rollout, path, params) -> None:
        alive = np.asarray(rollout["alive"])
        steps = int(alive.sum())
        fitness = float(np.asarray(rollout["reward"]).sum())
        crashed = steps < alive.shape[0]
        title = f"{self.name}: F = {fitness:.1f}, " + (
            f"collision at step {steps + 1}"
            if crashed
            else f"{steps} steps, no collision"
        )
        draw_replay(
            jax.tree_util.tree_map(np.asarray, params.env.arena),
            rollout,
            path,
            radius=float(np.asarray(params.env.robot.radius)),
            title=title,
            stop=steps + 1 if crashed else None,
        )


OBSTACLE_AVOIDANCE = register(ObstacleAvoidance())
