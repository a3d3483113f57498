"""Paper 002: CTRNNs versus plastic networks on a Khepera (Blynel & Floreano 2002).

"Levels of dynamics and adaptive behavior in evolutionary neural controllers",
paper 002 (experiments C1-C3). Four tasks:

- ``rl-ctrnn`` / ``rl-pnn`` (section 3, the "reinforcement learning" task): the robot
  moves only back and forth along the centre line of a 0.6 m x 0.3 m white box, always
  facing the black stripe on the right wall, light bulb at the left end. A grey reward
  area lies at one end, chosen at random per epoch and switched to the other end after
  3 trials. Inputs (6): the 2 rear ambient-light sensors, 3 sectors of the 64-pixel
  linear camera (36 deg), 1 floor sensor (on inside the reward area); 5% uniform noise
  on every value. One motor neuron drives both wheels (> 0.5 forward, < 0.5
  backward, faster towards 1 or 0). 3 epochs x 6 trials x 150 steps; the network is
  re-initialised per epoch (CTRNN ``y = 0``, PNN weights ``U[0, 0.1]`` from the key),
  the robot restarts in the centre third at every trial. Fitness (section 3.2)::

      F = sum_{i=1}^{epochs} (f1(i) + f2(i) - |f1(i) - f2(i)|) / (epochs * trials * steps)

  with f1 / f2 the steps on the reward area in left- / right-reward trials of epoch i.
  Logged terms: ``f1 = sum f1 / (E T S)``, ``f2`` likewise and
  ``imbalance = -sum |f1 - f2| / (E T S)``, so ``F = f1 + f2 + imbalance``.
- ``lightswitch-ctrnn`` / ``lightswitch-pnn`` (section 4): free motion (two motor
  neurons, one per wheel) in the same box; a grey area under the light bulb (left end)
  and a black switch area under the stripe (right end); the light is off at the start
  and goes on (for the rest of the trial) once the robot centre is over the black area.
  Inputs (10): 4 IR proximity (5 cm range), 3 ambient light, 3 camera sectors, 5%
  noise. Fitness: steps on the grey area while the light is on / 500, averaged over 3
  trials of 500 steps. Terms ``lit_area`` (= the fitness) and ``switched`` (share of
  trials in which the light went on).

Networks (section 2, 3.1): CTRNN of 4 hidden + the motor neurons, every neuron fed by
all neurons and all inputs, forward Euler with dt = 1, 5 bits per tau [1, 70],
theta [-1, 1] and weight [-5, 5] (325 bits for the RL task, 540 for the light switch);
PNN of the sensory neurons + a bias neuron + 4 hidden + the motors, fully recurrent,
per neuron 1 sign bit, 2 rule bits, 2 rate bits (60 and 85 bits). GA: ``ga-paper002``
(population 100, best 20 x 5 copies, 1 elite, single-point crossover 0.04, bit-flip
0.02), 100 generations, 10 replications.

Where the paper is silent or its figures are lost, these choices are made (each one a
task field or an ``env`` param, so ``--set`` / ``dataclasses.replace`` change them):

- arena 0.6 m x 0.3 m, areas 0.1 m deep, stripe 6 cm (``jaxevo.envs.world2d``
  ``rl_arena`` / ``lightswitch_arena``); Khepera at 8 cm/s, 100 ms steps.
- motor mapping ``motor="centered"``: wheel speed ``2 a - 1`` ("the closer to 1 or 0, the
  faster"); ``"binary"`` drives at full speed forward / backward.
- noise ``noise_mode="additive"``: every input ``x + 0.05 u``, u ~ U[-1, 1], clipped to
  [0, 1] (``"relative"``: ``x (1 + 0.05 u)``); ``env.noise_level`` sets the 0.05.
- the floor input is 1 when the floor under the robot centre is darker than
  ``FLOOR_ON_BELOW`` (the grey reward area), else 0, before noise.
- sensor curves (``env.sensors``): ambient light falloff softness ``light_d0 = 0.3 m``
  (the lamp reading spans the whole box); IR range 5 cm with softness ``ir_d0 = 5 cm``
  (white wall: ~0.6 at 1 cm, ~0.26 at 2.5 cm, roughly the Khepera's curve) in the
  sampled-table model (``ir_model="table"``, Miglino et al. 1995 style).
- light-switch inputs: IR = max over the Khepera sensor groups ``ir_groups`` (left
  0-1, front 2-3, right 4-5, back 6-7), light = max over ``light_groups`` (left 7-0-1,
  front 2-3, right 4-5-6); camera sectors left to right.
- light switch: the network is re-initialised at every trial (``reset_each_trial``);
  the robot starts anywhere in ``env.start_region`` (the box between the two areas)
  with a random heading.
- wall tests (section 4.2): ``env.wall_shade`` is the walls' IR reflectance (1 white,
  0.5 grey, 0.1 black: "the responses of infrared proximity sensors are lower for
  darker walls"); the camera sees ``env.camera_wall_shade`` (default white, so the
  stripe stays visible); the stripe has ``env.stripe_shade``. ``env.random_layout``
  places the switch (with its stripe) and the light (with its grey area) at random
  along the walls at every trial.
- RL task: ``env.first_side`` fixes the first reward side (0 left, 1 right; -1 random);
  the bulb (``env.light_xy``) stands 1 cm behind the left wall, so the rear light
  sensors face it from every point of the line, the wall included.

``--quick`` (about a minute on 2 CPU cores): RL pop 32, 30 generations, 2 seeds,
1 epoch of 6 trials x 100 steps; light switch pop 32, 20 generations, 2 seeds.

Post-evolution tests (section 4.2, figures 14-15): ``c3_tests(run_dirs)`` or
``python -m jaxevo_tasks._paper002_c3 RUN_DIR [RUN_DIR ...]``; fitness curves of a run:
``python -m jaxevo_tasks._paper002_plot RUN_DIR OUT.png``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    GREY,
    WHITE,
    Arena,
    Robot,
    SensorParams,
    WorldConfig,
    WorldParams,
    khepera,
    lightswitch_arena,
    observe,
    reset,
    rl_arena,
    sensor_params,
    step,
)
from jaxevo.genome import paper002_ctrnn_bits, paper002_pnn_bits
from jaxevo.nets import CTRNN, PNN, binary_direction, centered_speed
from jaxevo.tasks import EvalResult, Task, register

NETWORKS = ("ctrnn", "pnn")
MOTOR_MAPPINGS = ("centered", "binary")
NOISE_MODES = ("additive", "relative")
FLOOR_ON_BELOW = 0.75  # floor input on below this grey level (grey area 0.5, floor 1)
LIGHT_D0 = 0.3  # m, ambient-light falloff softness (the lamp is read across the box)
IR_D0 = 0.05  # m, IR falloff softness: ~0.6 at 1 cm, ~0.26 at 2.5 cm, 0 at 5 cm
STRIPE_BELOW = 0.5  # base-arena walls darker than this are the black stripe
LEFT, RIGHT = 0, 1
RL_LIGHT_BEHIND = 0.01  # m, the RL task's bulb behind the left wall


@struct.dataclass
class EnvParams:
    """Sweepable numbers of the paper-002 world (``--set env.<field>=...``).

    Attributes:
        wall_shade: () IR reflectance of the walls (1 white, 0.5 grey, 0.1 black).
        camera_wall_shade: () grey level the camera sees on the walls.
        stripe_shade: () shade of the black stripe (IR and camera).
        noise_level: () amplitude of the uniform noise on every input.
        light_intensity: () intensity of the light bulb (1 nominal).
        start_region: (4,) x0, y0, x1, y1 the robot centre starts in at each trial.
        start_heading: (2,) start heading range (rad); equal values fix it.
        robot: the Khepera (``env.robot.max_speed`` ...).
        sensors: sensor numbers (``env.sensors.ir_range`` ...).
    """

    wall_shade: jax.Array
    camera_wall_shade: jax.Array
    stripe_shade: jax.Array
    noise_level: jax.Array
    light_intensity: jax.Array
    start_region: jax.Array
    start_heading: jax.Array
    robot: Robot
    sensors: SensorParams


@struct.dataclass
class RLEnvParams(EnvParams):
    """``EnvParams`` plus

    Attributes:
        first_side: int32 () first reward side, 0 left, 1 right, -1 drawn at random per
            epoch (the paper).
        light_xy: (2,) position of the light bulb (default 1 cm behind the middle of
            the left wall, so the rear sensors face it from everywhere on the line).
    """

    first_side: jax.Array
    light_xy: jax.Array


@struct.dataclass
class LightSwitchEnvParams(EnvParams):
    """``EnvParams`` plus ``random_layout``: bool (), place the switch and light areas
    at random along the walls at every trial (the paper's spatial test)."""

    random_layout: jax.Array


@struct.dataclass
class Paper002Params:
    """Task params: only the environment (``env``) is sweepable."""

    env: Any


class Draws(NamedTuple):
    """Random numbers of a set of trials (see ``Paper002Task._draws``).

    Attributes:
        trial: (n_trials, k) keys used once per trial (reset, network init, layout).
        world: (n_trials, n_steps + 1, m) keys of the world calls, row 0 for the first
            sensor read, row t for step t.
        xi: (n_trials, n_steps + 1, n_inputs) uniform noise in [-1, 1] of the inputs.
    """

    trial: jax.Array
    world: jax.Array
    xi: jax.Array


def _f32(x) -> jax.Array:
    return jnp.asarray(np.asarray(x, np.float32))


def _shaded(arena: Arena, shade: jax.Array, stripe_shade: jax.Array) -> Arena:
    """The arena with every wall at ``shade`` and the stripe at ``stripe_shade``."""
    stripe = arena.wall_shade < STRIPE_BELOW
    return arena.replace(
        wall_shade=jnp.where(stripe, stripe_shade, shade).astype(jnp.float32)
    )


def _group_max(values: jax.Array, groups: tuple[tuple[int, ...], ...]) -> jax.Array:
    return jnp.stack([jnp.max(values[jnp.asarray(g)]) for g in groups])


def _check_choice(name: str, value: Any, choices: Sequence[Any]) -> None:
    if value not in choices:
        raise ValueError(f"{name}={value!r} is invalid; choose one of {tuple(choices)}")


def _check_int(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class Paper002Task(Task):
    """What both paper-002 tasks share: the networks, bit genomes, GA, Khepera, noise.

    Static fields (shapes, loop lengths, sensor wiring); numbers live in ``env``.
    """

    network: str = "ctrnn"
    n_hidden: int = 4
    n_trials: int = 3
    n_steps: int = 500
    motor: str = "centered"
    noise_mode: str = "additive"
    camera_pixels: int = 64
    arena_length: float = 0.6
    arena_width: float = 0.3
    area_depth: float = 0.1
    stripe_width: float = 0.06

    genome_kind = "bits"
    low = None
    high = None
    strategy = "ga-paper002"
    generations = 100
    pop_size = 100
    seeds = 10
    family = ""
    n_motors = 1
    line_motion = False  # paper 002 C1 overrides: motion along a line

    def __post_init__(self):
        _check_choice("network", self.network, NETWORKS)
        _check_choice("motor", self.motor, MOTOR_MAPPINGS)
        _check_choice("noise_mode", self.noise_mode, NOISE_MODES)
        for name, low in (("n_hidden", 0), ("n_trials", 1), ("n_steps", 1)):
            _check_int(name, getattr(self, name), low)
        _check_int("camera_pixels", self.camera_pixels, 3)
        if not 0 < 2 * self.area_depth < self.arena_length:
            raise ValueError(
                f"area_depth={self.area_depth} must be > 0 and leave room between the "
                f"two areas of an arena {self.arena_length} m long"
            )

    # ------------------------------------------------------------------ metadata
    @property
    def name(self) -> str:
        return f"{self.family}-{self.network}"

    @property
    def n_inputs(self) -> int:
        """Number of sensory inputs of the network."""
        raise NotImplementedError

    @functools.cached_property
    def net(self) -> CTRNN | PNN:
        """The network spec: motor neurons last."""
        if self.network == "ctrnn":
            return CTRNN(self.n_hidden + self.n_motors, self.n_inputs)
        n = self.n_inputs + 1 + self.n_hidden + self.n_motors
        return PNN(n, self.n_inputs, has_bias=True)

    @functools.cached_property
    def encoding(self):
        """The paper's bit-string layout of ``net`` (``jaxevo.genome.BitEncoding``)."""
        with jax.ensure_compile_time_eval():  # concrete even if first used in a trace
            if self.network == "ctrnn":
                return paper002_ctrnn_bits(self.net)
            return paper002_pnn_bits(self.net)

    @property
    def genome_size(self) -> int:
        return self.encoding.n_bits

    def decode(self, genome: jax.Array):
        """Bit string -> network params."""
        return self.encoding.decode(genome)

    def network_size(self, net_params) -> jax.Array:
        """CTRNN: its synapses (a 5-bit weight is never 0); PNN: its plastic synapses
        (incoming synapses of neurons with a learning rate > 0)."""
        if self.network == "ctrnn":
            n, i = self.net.n_neurons, self.net.n_inputs
            return jnp.float32(n * (n + i))
        plastic = jnp.sum(net_params.eta > 0).astype(jnp.float32)
        return plastic * jnp.float32(self.net.n_neurons)

    # ------------------------------------------------------------------ shared
    def _env_defaults(self) -> dict[str, jax.Array]:
        return dict(
            wall_shade=_f32(WHITE),
            camera_wall_shade=_f32(WHITE),
            stripe_shade=_f32(0.0),
            noise_level=_f32(0.05),
            light_intensity=_f32(1.0),
            robot=khepera(),
            sensors=sensor_params(ir_d0=IR_D0, light_d0=LIGHT_D0),
        )

    def validate_params(self, params: Paper002Params) -> None:
        env = params.env
        for name in ("wall_shade", "camera_wall_shade", "stripe_shade", "noise_level"):
            value = float(np.asarray(getattr(env, name)))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"env.{name} must be in [0, 1], got {value}")
        if not float(np.asarray(env.light_intensity)) >= 0.0:
            raise ValueError("env.light_intensity must be >= 0")
        if not float(np.asarray(env.robot.max_speed)) > 0:
            raise ValueError("env.robot.max_speed must be > 0")
        r = float(np.asarray(env.robot.radius))
        x0, y0, x1, y1 = (float(v) for v in np.asarray(env.start_region))
        length, width = self.arena_length, self.arena_width
        if not (r < x0 <= x1 < length - r and r < y0 <= y1 < width - r):
            raise ValueError(
                f"env.start_region {[x0, y0, x1, y1]} must have x0 <= x1, y0 <= y1 and "
                f"keep the robot (radius {r}) clear of the {length} x {width} m walls"
            )

    def _wheels(self, motor_out: jax.Array) -> jax.Array:
        """(n_motors,) motor activations -> (2,) wheel commands in [-1, 1]."""
        if self.motor == "centered":
            speed = centered_speed(motor_out)
        else:
            speed = binary_direction(motor_out)
        if self.n_motors == 1:
            return jnp.concatenate([speed, speed])
        return speed[:2]

    def _noisy(self, values: jax.Array, xi: jax.Array, env: EnvParams) -> jax.Array:
        """Inputs with the uniform noise ``xi`` in [-1, 1] (drawn before the loop)."""
        if self.noise_mode == "additive":
            noisy = values + env.noise_level * xi
        else:
            noisy = values * (1.0 + env.noise_level * xi)
        return jnp.clip(noisy, 0.0, 1.0)

    def evaluate(self, key, genome, params) -> EvalResult:
        """Fitness of a genome: its network through ``evaluate_controller``."""
        net, net_params = self._controller(genome)
        result = self.evaluate_controller(key, net, net_params, params)
        return result._replace(network_size=self.network_size(net_params))

    def _controller(self, genome: jax.Array):
        return self.net, self.decode(genome)

    def _draws(self, key, n_extra: int, per_step: int) -> Draws:
        """Every random number of ``n_trials`` trials, drawn at once before any loop.

        The loop bodies then hold no PRNG hash (compilation stays short). The world
        runs with ``noise="none"`` and never draws from its keys; the task adds the
        paper's sensor noise itself from ``xi``.
        """
        n_trials, n_reads = self.n_trials, self.n_steps + 1
        k_keys, k_noise = jax.random.split(key)
        n_first = n_trials * n_extra
        keys = jax.random.split(k_keys, n_first + n_trials * n_reads * per_step)
        shape = (n_trials, n_reads, self.n_inputs)
        xi = jax.random.uniform(k_noise, (math.prod(shape),), jnp.float32, -1.0, 1.0)
        xi = xi.reshape(shape)
        return Draws(
            trial=keys[:n_first].reshape(n_trials, n_extra),
            world=keys[n_first:].reshape(n_trials, n_reads, per_step),
            xi=xi,
        )

    @property
    def motion_config(self) -> WorldConfig:
        """World config of the motion step (sensors are read separately)."""
        return WorldConfig(
            ir=False,
            light=False,
            ground=False,
            camera=False,
            line_motion=self.line_motion,
            reset_tries=1,
        )

    def render_replay(self, rollout: Mapping[str, Any], path, params) -> None:
        from jaxevo_tasks import _paper002_plot

        _paper002_plot.render(self, rollout, Path(path), params)


# ---------------------------------------------------------------------------- RL task
@dataclasses.dataclass(frozen=True)
class RLTask(Paper002Task):
    """Paper 002's "reinforcement learning" task (section 3): find the reward end."""

    n_epochs: int = 3
    n_trials: int = 6
    n_steps: int = 150
    switch_after: int = 3
    light_sensors: tuple[int, ...] = (6, 7)

    family = "rl"
    n_motors = 1
    line_motion = True  # the robot moves on a line (both wheels get the mean command)
    quick = MappingProxyType(
        {"generations": 30, "pop_size": 32, "seeds": 2, "n_epochs": 1, "n_steps": 100}
    )

    def __post_init__(self):
        super().__post_init__()
        _check_int("n_epochs", self.n_epochs, 1)
        if not 0 < self.switch_after < self.n_trials:
            raise ValueError(
                f"switch_after={self.switch_after} must be in [1, n_trials - 1 = "
                f"{self.n_trials - 1}] so that both ends are rewarded in an epoch"
            )
        if len(self.light_sensors) < 1 or not all(
            0 <= i < 8 for i in self.light_sensors
        ):
            raise ValueError(
                f"light_sensors={self.light_sensors!r}: give Khepera sensor indices 0..7"
            )

    @property
    def description(self) -> str:
        kind = "CTRNN" if self.network == "ctrnn" else "plastic net (PNN)"
        return (
            f"paper 002 C1: {kind} learns which end holds the reward (one-line Khepera)"
        )

    @property
    def n_inputs(self) -> int:
        return len(self.light_sensors) + 3 + 1

    @property
    def vision_config(self) -> WorldConfig:
        """World config of the sensor read: light, floor and camera."""
        return WorldConfig(
            ir=False,
            light=True,
            ground=True,
            camera=True,
            camera_pixels=self.camera_pixels,
            camera_sectors=3,
        )

    @functools.cached_property
    def base_arena(self) -> Arena:
        """The arena with both reward areas (their levels are set per trial)."""
        with jax.ensure_compile_time_eval():
            return rl_arena(
                reward_side="both",
                length=self.arena_length,
                width=self.arena_width,
                area_length=self.area_depth,
                stripe_width=self.stripe_width,
            )

    def default_params(self) -> Paper002Params:
        length, width = self.arena_length, self.arena_width
        env = RLEnvParams(
            **self._env_defaults(),
            start_region=_f32([length / 3, width / 2, 2 * length / 3, width / 2]),
            start_heading=_f32([0.0, 0.0]),
            first_side=jnp.asarray(-1, jnp.int32),
            light_xy=_f32([-RL_LIGHT_BEHIND, width / 2]),
        )
        return Paper002Params(env=env)

    def validate_params(self, params: Paper002Params) -> None:
        super().validate_params(params)
        side = int(np.asarray(params.env.first_side))
        if side not in (-1, LEFT, RIGHT):
            raise ValueError(
                f"env.first_side must be -1 (random), 0 (left) or 1 (right), got {side}"
            )

    def trial_arena(self, side: jax.Array, env: RLEnvParams) -> Arena:
        """Arena of one trial: only the reward area of ``side`` (0 left, 1 right) grey."""
        base = self.base_arena
        floor = base.floor_level
        level = jnp.where(jnp.arange(2) == side, jnp.float32(GREY), floor).astype(
            jnp.float32
        )
        arena = base.replace(
            rect_level=level,
            start_region=env.start_region,
            start_heading=env.start_heading,
            light_intensity=base.light_intensity * env.light_intensity,
            lights=jnp.reshape(env.light_xy, (1, 2)).astype(jnp.float32),
        )
        return _shaded(arena, env.camera_wall_shade, env.stripe_shade)

    def sense(self, keys, xi, state, world: WorldParams, env: RLEnvParams) -> jax.Array:
        """The 6 inputs: rear light sensors, 3 camera sectors, floor on/off, plus the
        noise ``xi`` (see ``_draws``); ``keys[0]`` goes to the world's ``observe``."""
        obs = observe(keys[0], state, world, self.vision_config)
        light = obs.light[jnp.asarray(self.light_sensors)]
        floor = (obs.ground[:1] < FLOOR_ON_BELOW).astype(jnp.float32)
        values = jnp.concatenate([light, obs.camera_sectors, floor])
        return self._noisy(values, xi, env)

    def _trial(self, net, net_params, env, record, net_state, xs):
        trial_keys, keys, xi, side = xs
        world = WorldParams(
            arena=self.trial_arena(side, env), robot=env.robot, sensors=env.sensors
        )
        state = reset(trial_keys[0], world, self.motion_config)

        # Step t reads the sensors with row t of the draws and moves with row t + 1:
        # the sensor read is traced once (compile time), the last row's read, which
        # no step would use, is never made.
        def body(carry, draws):
            sense_keys, xi, move_key = draws
            state, net_state = carry
            inputs = self.sense(sense_keys, xi, state, world, env)
            net_state, out = net.step(net_params, net_state, inputs)
            motor = out[-self.n_motors :]
            state, _, info = step(
                move_key, state, self._wheels(motor), world, self.motion_config
            )
            on_reward = info.in_rect_zone[side]
            rec = {"on_reward": on_reward}
            if record:
                rec.update(
                    pose=info.pose,
                    sensors=inputs,
                    activations=out,
                    motor=motor,
                )
            return (state, net_state), rec

        rows = (keys[:-1], xi[:-1], keys[1:, 1])
        (_, net_state), recs = jax.lax.scan(body, (state, net_state), rows)
        return net_state, recs

    def epoch(self, key, net, net_params, params: Paper002Params, record=False):
        """One epoch: network reset, then ``n_trials`` trials in sequence.

        Returns:
            records with leading axes (n_trials, n_steps); ``on_reward`` always, with
            ``record`` also pose, sensors, activations, motor and reward_side.
        """
        env = params.env
        k_net, k_side, k_trials = jax.random.split(key, 3)
        net_state = net.init(net_params, k_net)
        drawn = jax.random.bernoulli(k_side).astype(jnp.int32)
        first = jnp.where(env.first_side < 0, drawn, env.first_side)
        trial = jnp.arange(self.n_trials)
        sides = jnp.where(trial < self.switch_after, first, 1 - first)
        draws = self._draws(k_trials, 1, 2)
        body = functools.partial(self._trial, net, net_params, env, record)
        xs = (draws.trial, draws.world, draws.xi, sides)
        _, recs = jax.lax.scan(body, net_state, xs)
        recs["trial_side"] = sides
        return recs

    def epochs(self, key, net, net_params, params, record=False):
        """All ``n_epochs`` epochs (independent, vmapped): ``epoch`` records with a
        leading n_epochs axis."""
        keys = jax.random.split(key, self.n_epochs)
        return jax.vmap(lambda k: self.epoch(k, net, net_params, params, record))(keys)

    def score(self, recs: Mapping[str, jax.Array]) -> EvalResult:
        """The paper's fitness of ``epochs`` records (``on_reward`` (E, trials, steps),
        ``trial_side`` (E, trials)); network_size 0."""
        steps = jnp.sum(recs["on_reward"], axis=-1).astype(jnp.float32)  # (E, trials)
        left = recs["trial_side"] == LEFT
        f1 = jnp.sum(jnp.where(left, steps, 0.0), axis=-1)
        f2 = jnp.sum(jnp.where(left, 0.0, steps), axis=-1)
        norm = jnp.float32(math.prod(recs["on_reward"].shape[-3:]))
        terms = {
            "f1": jnp.sum(f1) / norm,
            "f2": jnp.sum(f2) / norm,
            "imbalance": -jnp.sum(jnp.abs(f1 - f2)) / norm,
        }
        fitness = jnp.sum(f1 + f2 - jnp.abs(f1 - f2)) / norm
        return EvalResult(fitness=fitness, terms=terms, network_size=jnp.float32(0))

    def evaluate_controller(self, key, net, net_params, params) -> EvalResult:
        """Fitness of any network (``init`` / ``step`` contract, motor neurons last)."""
        return self.score(self.epochs(key, net, net_params, params))

    def flatten(self, recs: Mapping[str, jax.Array]) -> dict[str, jax.Array]:
        """One epoch's records -> (n_trials * n_steps,) per-step arrays, with ``trial``
        and ``reward_side`` per step."""
        recs = dict(recs)
        sides = recs.pop("trial_side")
        flat = {k: v.reshape((-1,) + v.shape[2:]) for k, v in recs.items()}
        flat["trial"] = jnp.repeat(jnp.arange(self.n_trials), self.n_steps)
        flat["reward_side"] = jnp.repeat(sides, self.n_steps)
        return flat

    def rollout_controller(self, key, net, net_params, params) -> dict[str, jax.Array]:
        """One epoch of any network, flattened to (n_trials * n_steps,) per-step arrays."""
        return self.flatten(self.epoch(key, net, net_params, params, record=True))

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        net, net_params = self._controller(genome)
        return self.rollout_controller(key, net, net_params, params)


# ------------------------------------------------------------------ light-switch task
@dataclasses.dataclass(frozen=True)
class LightSwitchTask(Paper002Task):
    """Paper 002's light-switch task (section 4): switch the light on, then go under it."""

    n_trials: int = 3
    n_steps: int = 500
    area_span: float = 0.12
    ir_model: str = "table"
    ir_groups: tuple[tuple[int, ...], ...] = ((0, 1), (2, 3), (4, 5), (6, 7))
    light_groups: tuple[tuple[int, ...], ...] = ((7, 0, 1), (2, 3), (4, 5, 6))
    reset_each_trial: bool = True

    family = "lightswitch"
    n_motors = 2
    quick = MappingProxyType({"generations": 20, "pop_size": 32, "seeds": 2})

    def __post_init__(self):
        super().__post_init__()
        _check_choice("ir_model", self.ir_model, ("ray", "table"))
        for name in ("ir_groups", "light_groups"):
            groups = getattr(self, name)
            ok = len(groups) >= 1 and all(
                len(g) >= 1 and all(isinstance(i, int) and 0 <= i < 8 for i in g)
                for g in groups
            )
            if not ok:
                raise ValueError(
                    f"{name}={groups!r}: give non-empty groups of Khepera sensor "
                    "indices 0..7, e.g. ((0, 1), (2, 3))"
                )
        if not isinstance(self.reset_each_trial, bool):
            raise ValueError(
                f"reset_each_trial must be True or False, got {self.reset_each_trial!r}"
            )

    @property
    def description(self) -> str:
        kind = "CTRNN" if self.network == "ctrnn" else "plastic net (PNN)"
        return f"paper 002 C2: {kind} switches the light on, then stays under it"

    @property
    def n_inputs(self) -> int:
        return len(self.ir_groups) + len(self.light_groups) + 3

    @property
    def ir_config(self) -> WorldConfig:
        """World config of the IR read (walls at their IR reflectance)."""
        return WorldConfig(
            ir=True, ir_model=self.ir_model, light=False, ground=False, camera=False
        )

    @property
    def vision_config(self) -> WorldConfig:
        """World config of the light and camera read."""
        return WorldConfig(
            ir=False,
            light=True,
            ground=False,
            camera=True,
            camera_pixels=self.camera_pixels,
            camera_sectors=3,
        )

    def _arena_kwargs(self) -> dict[str, float]:
        return dict(
            length=self.arena_length,
            width=self.arena_width,
            area_depth=self.area_depth,
            area_span=self.area_span,
            stripe_width=self.stripe_width,
        )

    @functools.cached_property
    def base_arena(self) -> Arena:
        """The paper's layout: grey area under the light (left), switch at the right."""
        with jax.ensure_compile_time_eval():
            return lightswitch_arena(**self._arena_kwargs())

    def default_params(self) -> Paper002Params:
        d, length, width = self.area_depth, self.arena_length, self.arena_width
        margin = 0.03
        env = LightSwitchEnvParams(
            **self._env_defaults(),
            start_region=_f32([d + margin, d, length - d - margin, width - d]),
            start_heading=_f32([-np.pi, np.pi]),
            random_layout=jnp.asarray(False),
        )
        return Paper002Params(env=env)

    def trial_arena(self, key, env: LightSwitchEnvParams) -> Arena:
        """Arena of one trial (the paper's layout, or a random one), light off."""
        fixed = self.base_arena
        drawn = lightswitch_arena(key, **self._arena_kwargs())
        arena = jax.tree.map(
            lambda a, b: jnp.where(env.random_layout, a, b), drawn, fixed
        )
        return arena.replace(
            start_region=env.start_region,
            start_heading=env.start_heading,
            light_intensity=arena.light_intensity * env.light_intensity,
        )

    def sense(self, keys, xi, state, world_ir, world_vis, env) -> jax.Array:
        """The 10 inputs: IR groups, light groups, 3 camera sectors, plus the noise
        ``xi``; ``keys[0]`` / ``keys[1]`` go to the world's two ``observe`` calls."""
        ir = observe(keys[0], state, world_ir, self.ir_config).ir
        obs = observe(keys[1], state, world_vis, self.vision_config)
        values = jnp.concatenate(
            [
                _group_max(ir, self.ir_groups),
                _group_max(obs.light, self.light_groups),
                obs.camera_sectors,
            ]
        )
        return self._noisy(values, xi, env)

    def trial(self, draws: Draws, net, net_params, net_state, params, record=False):
        """One trial of ``n_steps`` from ``net_state`` (``draws`` of this trial:
        ``trial`` keys (arena, reset), ``world`` keys, ``xi``).

        Returns:
            (net_state, records with a leading n_steps axis): ``lit_area`` and
            ``light_on`` always, with ``record`` also pose, sensors, activations,
            motor and the trial's arena (walls, wall_shade, rect_zones, light_xy).
        """
        env = params.env
        arena = self.trial_arena(draws.trial[0], env)
        world_ir = WorldParams(
            arena=_shaded(arena, env.wall_shade, env.stripe_shade),
            robot=env.robot,
            sensors=env.sensors,
        )
        world_vis = world_ir.replace(
            arena=_shaded(arena, env.camera_wall_shade, env.stripe_shade)
        )
        state = reset(draws.trial[1], world_vis, self.motion_config)
        keys, xi = draws.world, draws.xi

        # Step t reads the sensors with row t of the draws and moves with row t + 1
        # (the sensor read is traced once; see RLTask._trial).
        def body(carry, draws):
            sense_keys, xi, move_key = draws
            state, net_state = carry
            inputs = self.sense(sense_keys, xi, state, world_ir, world_vis, env)
            net_state, out = net.step(net_params, net_state, inputs)
            motor = out[-self.n_motors :]
            state, _, info = step(
                move_key, state, self._wheels(motor), world_vis, self.motion_config
            )
            light_on = state.light_on | info.in_rect_zone[1]
            state = state.replace(light_on=light_on)
            lit_area = info.in_rect_zone[0] & light_on[0]
            rec = {"lit_area": lit_area, "light_on": light_on[0]}
            if record:
                rec.update(pose=info.pose, sensors=inputs, activations=out, motor=motor)
            return (state, net_state), rec

        rows = (keys[:-1], xi[:-1], keys[1:, 2])
        (_, net_state), recs = jax.lax.scan(body, (state, net_state), rows)
        if record:
            a = world_ir.arena
            for name, value in (
                ("walls", a.walls),
                ("wall_shade", a.wall_shade),
                ("rect_zones", a.rect_zones),
                ("light_xy", a.lights[0]),
            ):
                recs[name] = jnp.broadcast_to(value, (self.n_steps, *value.shape))
        return net_state, recs

    def trials(self, key, net, net_params, params, record=False):
        """All trials: records with leading axes (n_trials, n_steps)."""
        draws = self._draws(key, 3, 3)  # per trial: arena, reset, network init keys
        if self.reset_each_trial:

            def one(d: Draws):
                state = net.init(net_params, d.trial[2])
                return self.trial(d, net, net_params, state, params, record)[1]

            return jax.vmap(one)(draws)

        def body(state, d: Draws):
            return self.trial(d, net, net_params, state, params, record)

        state = net.init(net_params, draws.trial[0, 2])
        return jax.lax.scan(body, state, draws)[1]

    def trial_fitness_controller(self, key, net, net_params, params) -> jax.Array:
        """(n_trials,) fitness of each trial: lit steps on the grey area / n_steps."""
        recs = self.trials(key, net, net_params, params)
        return jnp.mean(recs["lit_area"].astype(jnp.float32), axis=-1)

    def trial_fitness(self, key, genome, params) -> jax.Array:
        """(n_trials,) fitness of each trial of a genome."""
        net, net_params = self._controller(genome)
        return self.trial_fitness_controller(key, net, net_params, params)

    def score(self, recs: Mapping[str, jax.Array]) -> EvalResult:
        """Fitness of ``trials`` records (``lit_area``, ``light_on`` (trials, steps));
        network_size 0."""
        per_trial = jnp.mean(recs["lit_area"].astype(jnp.float32), axis=-1)
        fitness = jnp.mean(per_trial)
        switched = jnp.mean(jnp.any(recs["light_on"], axis=-1).astype(jnp.float32))
        terms = {"lit_area": fitness, "switched": switched}
        return EvalResult(fitness=fitness, terms=terms, network_size=jnp.float32(0))

    def evaluate_controller(self, key, net, net_params, params) -> EvalResult:
        """Fitness of any network (``init`` / ``step`` contract, motor neurons last)."""
        return self.score(self.trials(key, net, net_params, params))

    def flatten(self, recs: Mapping[str, jax.Array]) -> dict[str, jax.Array]:
        """``trials`` records -> (n_trials * n_steps,) per-step arrays with ``trial``."""
        flat = {k: v.reshape((-1,) + v.shape[2:]) for k, v in recs.items()}
        flat["trial"] = jnp.repeat(jnp.arange(self.n_trials), self.n_steps)
        return flat

    def rollout_controller(self, key, net, net_params, params) -> dict[str, jax.Array]:
        """Every trial of any network, flattened to (n_trials * n_steps,) arrays."""
        return self.flatten(self.trials(key, net, net_params, params, record=True))

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        net, net_params = self._controller(genome)
        return self.rollout_controller(key, net, net_params, params)


def c3_tests(run_dirs, **kwargs):
    """Paper 002's post-evolution tests on light-switch runs (see ``_paper002_c3``)."""
    from jaxevo_tasks._paper002_c3 import c3_tests as run_tests

    return run_tests(run_dirs, **kwargs)


RL_CTRNN = register(RLTask(network="ctrnn"))
RL_PNN = register(RLTask(network="pnn"))
LIGHTSWITCH_CTRNN = register(LightSwitchTask(network="ctrnn"))
LIGHTSWITCH_PNN = register(LightSwitchTask(network="pnn"))
