"""ENS3 structure evolution on the simulated Khepera (paper 000, experiments A1-A3).

Paper: paper 000 (ENS3, recurrent networks for a Khepera), experiments A1-A3. Networks are
discrete-time additive tanh nets on a padded masked graph genome (``to_additive``):
inputs are linear buffers that receive no links, any recurrence and self-loops are
allowed, bias terms are zero (``bias=True`` adds a bias slot, not in the paper). They
are evolved by the ``"ens3"`` strategy (per-neuron / per-connection structural
variation, fitness-dependent number of copies, size costs from a generation on).

The robot is the Khepera of ``jaxevo.envs.world2d`` in ENS3's growing arenas
(``ens3_arena(level)``: 0 plain box ... 3 dead ends; each trial draws a level
uniformly in ``0 .. params.level``; ``task.level_from`` schedules harder arenas
during a run, e.g. ``[60, 80, 100]``: levels up to 1 from generation 60, 2 from 80,
3 from 100). Output neurons 1 and 2 drive the left and right
wheels (``out`` in [-1, 1] = fraction of the maximum speed). The recurrent state and
the robot persist over the whole trial (reset once per trial, never per step). An
evaluation stops when the robot bumps into an obstacle (``stop_on_collision``): that
step and the later ones add nothing. Sensor noise is uniform and additive (5 %): open
space reads a small positive IR value, so a net without bias can start moving through
a self-exciting loop (the simulator's sensors are noisy too; the paper gives no level).

- ``ens3-obstacle-avoidance`` (A1): inputs the 6 front and 2 rear IR sensors (8).
  ``m_i = max(out_i, 0)``; ``F = sum_t [alpha (m1 + m2) - beta |m1 - m2|]``
  *(reconstructed from the damaged equation)*, averaged over trials; the maximum is
  ``2 alpha T``.
- ``ens3-phototaxis`` (A2): inputs 8 IR + the 8 ambient light sensors (16; the
  paper's count is damaged: "8 + ?" light inputs, the scan's digit reads as a 6 or an 8,
  and a Khepera has 8 ambient light sensors, the IR sensors in passive mode);
  ``F = sum_t [alpha L(t) - beta |L_l(t) - L_r(t)|]`` over four of the six front light
  sensors, ``L_l = l1 + l2``, ``L_r = l3 + l4`` (sensors 1-4 face forward; the paper's
  indices are damaged) *(reconstructed)*. Module expansion: the population is seeded
  with an obstacle-avoidance network (``seed_from``: an A1 run directory, a genome
  ``.npy`` / ``.npz`` file, ``"builtin"`` for a hand-made Braitenberg avoider, or
  ``""`` for a minimal start); the new light inputs start unconnected.
- ``ens3-fusion`` (A3): module fusion of an obstacle-avoidance module (``module_a``,
  IR -> motors) and a light-seeking module (``module_b``: ``"builtin"`` Braitenberg
  light follower on the 6 front light inputs, or an A2 run directory / genome whose 16
  inputs map onto the fused inputs); the light module's outputs become hidden neurons.
  Both modules are frozen (structure and weights); evolution adds only coupling links
  between them (no new neuron), with the A2 fitness.

Strategy settings the paper does not give *(reconstructed)*, all settable: the start
genome (the ``ens3`` strategy's ``start="minimal"``, no extra structural mutation) has
no hidden neuron and every input linked to both outputs with weights U(-2, 2); the
per-element structural rates are ``rates.p_add_neuron`` = ``p_del_neuron`` =
``p_add_link`` = ``p_del_link`` = 0.02; weights mutate with probability 0.2 and sigma
0.5 within [-8, 8]; the population size is fixed (the paper's varies around an
average of about 50).

Pointing at an A1 result: the registered tasks use the built-in seeds; for an evolved
one write a task file ``a2.py`` with
``from jaxevo_tasks.ens3 import Ens3Phototaxis; TASK = Ens3Phototaxis(seed_from="runs/a1")``
and run ``jaxevo run a2.py`` (the CLI's ``--set`` takes numbers only).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    World,
    WorldConfig,
    WorldParams,
    ens3_arena,
    khepera,
    sensor_params,
    stack_arenas,
)
from jaxevo.genome import (
    GraphSpec,
    embed_graph,
    graph_to_vector,
    graph_vector_size,
    n_connections,
    n_hidden,
    output_indices,
    to_additive,
    vector_to_graph,
)
from jaxevo.genome.mutation import place_module
from jaxevo.nets import rectify
from jaxevo.strategies import structure as _structure  # noqa: F401  (registers "ens3")
from jaxevo.tasks import EvalResult, Task, check_int_fields, register

N_IR = 8
N_LIGHT = 8
LEVELS = 4


@struct.dataclass
class Ens3Params:
    """Sweepable numbers of the ENS3 tasks."""

    env: WorldParams  # arena stacked over the 4 levels (leading axis 4)
    level: jax.Array  # int32: each trial draws a level uniformly in 0..level
    level_from: jax.Array  # (3,) int32: generation from which level 1, 2, 3 is in
    # the draw (the runner's ``at_generation`` raises ``level``; < 0: never)
    alpha: jax.Array  # weight of the speed (A1) / light (A2) term
    beta: jax.Array  # weight of the asymmetry term
    stop_on_collision: jax.Array  # bool: a bump ends the evaluation
    lights_on: jax.Array  # (3,) bool: which of the 3 lamps shine (A2, A3)
    lights_switch: (
        jax.Array
    )  # int32 step from which ``lights_after`` shine (< 0: never)
    lights_after: jax.Array  # (3,) bool: the lamps after the switch (a moved lamp)


def _world_params(n_lights: int, noise_level: float) -> WorldParams:
    arenas = stack_arenas([ens3_arena(lv, n_lights=n_lights) for lv in range(LEVELS)])
    return WorldParams(
        arena=arenas, robot=khepera(), sensors=sensor_params(noise_level=noise_level)
    )


def spec_from_size(size: int, n_inputs: int, n_outputs: int = 2) -> GraphSpec:
    """The GraphSpec whose ``graph_vector_size`` is ``size`` (2 M^2 + 13 M)."""
    m = int(round((-13 + np.sqrt(169 + 8 * size)) / 4))
    if 2 * m * m + 13 * m != size or m < n_inputs + n_outputs:
        raise ValueError(
            f"a genome of {size} numbers is not a graph genome (2 M^2 + 13 M) with "
            f"{n_inputs} inputs and {n_outputs} outputs"
        )
    return GraphSpec(max_nodes=m, n_inputs=n_inputs, n_outputs=n_outputs)


@functools.lru_cache(maxsize=16)
def load_genome(path: str) -> np.ndarray:
    """The best genome of a run directory (its best replication of sweep point 0), or
    the vector in a ``.npy`` file / the ``genomes`` (best one) of a ``.npz`` file."""
    p = Path(path)
    if p.is_dir():
        p = p / "best_genomes.npz"
    if not p.is_file():
        raise ValueError(
            f"genome source {path!r}: no run directory or genome file there"
        )
    if p.suffix == ".npy":
        vector = np.load(p)
    elif p.suffix == ".npz":
        with np.load(p) as data:
            if "genomes" not in data:
                raise ValueError(
                    f"{p} has no 'genomes' array (a run's best_genomes.npz)"
                )
            genomes = np.asarray(data["genomes"], np.float32)
            fitness = (
                np.asarray(data["fitness"], np.float64) if "fitness" in data else None
            )
        flat = genomes.reshape(-1, genomes.shape[-1])
        best = 0
        if fitness is not None:
            f = np.where(np.isfinite(fitness.reshape(-1)), fitness.reshape(-1), -np.inf)
            best = int(np.argmax(f))
        vector = flat[best]
    else:
        raise ValueError(
            f"genome file {str(p)!r} must be .npy, .npz or a run directory"
        )
    vector = np.asarray(vector, np.float32).reshape(-1)
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"genome from {path!r} holds non-finite numbers")
    return vector


def builtin_avoider(spec: GraphSpec) -> np.ndarray:
    """A hand-made obstacle avoider (no hidden neuron) in an A1 layout: motor neurons
    with a self-loop, driven forward by the sensor noise, reversed by the IR of the
    opposite side (a Braitenberg vehicle)."""
    g = spec.empty()
    left, right = spec.first_output, spec.first_output + 1
    w = np.zeros((spec.max_nodes, spec.max_nodes), np.float32)
    w[left, left] = w[right, right] = 0.8
    w[left, [0, 1, 2, 6, 7]] = 8.0  # the sensor noise alone drives both wheels
    w[right, [3, 4, 5, 6, 7]] = 8.0
    w[left, [3, 4, 5]] = -6.0  # obstacle on the right: the left wheel backs, turn left
    w[right, [0, 1, 2]] = -6.0
    conn = w != 0
    g = g.replace(conn_mask=jnp.asarray(conn), weight=jnp.asarray(w))
    return np.asarray(graph_to_vector(spec, g))


def builtin_light_seeker() -> tuple[GraphSpec, np.ndarray]:
    """A Braitenberg light follower on the 6 front of the 8 light sensors (2 outputs)."""
    spec = GraphSpec(max_nodes=N_LIGHT + 2, n_inputs=N_LIGHT, n_outputs=2)
    left, right = spec.first_output, spec.first_output + 1
    w = np.zeros((N_LIGHT + 2, N_LIGHT + 2), np.float32)
    w[left, [3, 4, 5]] = 3.0  # light on the right speeds up the left wheel: turn right
    w[right, [0, 1, 2]] = 3.0
    w[left, left] = w[right, right] = 0.5
    g = spec.empty().replace(conn_mask=jnp.asarray(w != 0), weight=jnp.asarray(w))
    return spec, np.asarray(graph_to_vector(spec, g))


@functools.partial(jax.jit, static_argnums=(0, 1))
def _embed(src: GraphSpec, dst: GraphSpec, vector: jax.Array) -> jax.Array:
    return graph_to_vector(dst, embed_graph(src, dst, vector_to_graph(src, vector)))


@functools.lru_cache(maxsize=16)
def _cached_seed(task) -> np.ndarray | None:
    return task._seed_genome()


@functools.lru_cache(maxsize=16)
def _cached_modules(task) -> np.ndarray:
    return task._module_of()


@dataclasses.dataclass(frozen=True)
class Ens3ObstacleAvoidance(Task):
    """A1: move fast and straight without bumping (8 IR -> 2 motors)."""

    max_nodes: int = 24
    n_steps: int = 1000
    n_trials: int = 2
    bias: bool = False

    name = "ens3-obstacle-avoidance"
    description = (
        "paper 000 A1: ENS3 evolves recurrent tanh nets for Khepera obstacle avoidance"
    )
    genome_kind = "real"
    low = None
    high = None
    strategy = "ens3"
    generations = 100
    pop_size = 50
    seeds = 1
    quick = {"generations": 30, "pop_size": 32, "n_steps": 200, "n_trials": 1}

    n_inputs_used = N_IR
    light = False

    def __post_init__(self):
        check_int_fields(self, ("max_nodes", "n_steps", "n_trials"))
        _ = self.spec

    @property
    def spec(self) -> GraphSpec:
        return GraphSpec(
            max_nodes=self.max_nodes,
            n_inputs=self.n_inputs_used,
            n_outputs=2,
            has_bias=self.bias,
        )

    @property
    def genome_size(self) -> int:
        return graph_vector_size(self.spec)

    @property
    def world(self) -> World:
        return World(
            WorldConfig(
                ir=True,
                light=self.light,
                ground=False,
                noise="uniform",
                noise_mode="additive",
            )
        )

    @property
    def strategy_options(self):
        return {
            "max_nodes": self.max_nodes,
            "n_inputs": self.n_inputs_used,
            "n_outputs": 2,
            "has_bias": self.bias,
            "weight_low": -8.0,
            "weight_high": 8.0,
            "init_weight": 2.0,
        }

    strategy_params = {
        "rates.p_add_neuron": 0.02,
        "rates.p_del_neuron": 0.02,
        "rates.p_add_link": 0.02,
        "rates.p_del_link": 0.02,
        "rates.p_weight": 0.2,
        "rates.sigma_weight": 0.5,
        "neuron_cost": 0.0,
        "connection_cost": 0.0,
    }

    @property
    def max_fitness(self) -> float:
        return 2.0 * self.n_steps

    def default_params(self) -> Ens3Params:
        return Ens3Params(
            env=_world_params(3 if self.light else 0, 0.05),
            level=jnp.asarray(0, jnp.int32),
            level_from=jnp.full((LEVELS - 1,), -1, jnp.int32),
            alpha=jnp.float32(1.0),
            beta=jnp.float32(1.0),
            stop_on_collision=jnp.asarray(True),
            lights_on=jnp.ones((3,), bool),
            lights_switch=jnp.asarray(-1, jnp.int32),
            lights_after=jnp.ones((3,), bool),
        )

    def validate_params(self, params: Ens3Params) -> None:
        level = np.asarray(params.level)
        if np.any(level < 0) or np.any(level >= LEVELS):
            raise ValueError(
                f"task.level must be in 0..{LEVELS - 1}, got {level.tolist()}"
            )
        start = np.asarray(params.level_from)
        if start.shape[-1:] != (LEVELS - 1,):
            raise ValueError(
                f"task.level_from must hold {LEVELS - 1} generations (levels 1.."
                f"{LEVELS - 1}), got shape {start.shape}"
            )

    def at_generation(self, params: Ens3Params, generation) -> Ens3Params:
        """The arenas grow harder during the run: from generation
        ``level_from[k - 1]`` on (if >= 0) the trials draw levels up to k."""
        due = (params.level_from >= 0) & (generation >= params.level_from)
        scheduled = jnp.sum(due.astype(jnp.int32))
        return params.replace(level=jnp.maximum(params.level, scheduled))

    def _sensors(self, obs) -> jax.Array:
        if self.light:
            return jnp.concatenate([obs.ir, obs.light[:N_LIGHT]])
        return obs.ir

    def _reward(self, out, obs, params) -> tuple[jax.Array, dict]:
        m = rectify(out)
        speed = m[0] + m[1]
        turn = jnp.abs(m[0] - m[1])
        return params.alpha * speed - params.beta * turn, {"speed": speed, "turn": turn}

    def _trial(self, key, genome, params):
        spec = self.spec
        world = self.world
        g = vector_to_graph(spec, genome)
        net, p = to_additive(spec, g)
        out_idx = jnp.asarray(output_indices(spec, "additive"), jnp.int32)
        k_level, k_reset, k_obs, k_steps = jax.random.split(key, 4)
        level = jax.random.randint(k_level, (), 0, params.level + 1)
        arena = jax.tree.map(
            lambda x: jax.lax.dynamic_index_in_dim(x, level, keepdims=False),
            params.env.arena,
        )
        present = arena.light_on
        wp = params.env.replace(
            arena=arena.replace(light_on=present & params.lights_on)
        )
        state = world.reset(k_reset, wp)
        obs = world.observe(k_obs, state, wp)
        net_state = net.init(p, k_reset)
        switch = params.lights_switch

        def body(carry, xs):
            state, obs, net_state, alive = carry
            k, t = xs
            moved = (switch >= 0) & (t >= switch)
            on = present & jnp.where(moved, params.lights_after, params.lights_on)
            wp_t = wp.replace(arena=wp.arena.replace(light_on=on))
            net_state, o = net.step(p, net_state, self._sensors(obs))
            out = o[out_idx]
            state, obs_next, info = world.step(k, state, out, wp_t)
            reward, parts = self._reward(out, obs_next, params)
            alive = alive & ~(info.collided & params.stop_on_collision)
            gain = jnp.where(alive, reward, 0.0)
            record = {
                "pose": info.pose,
                "lights_on": on,
                "sensors": self._sensors(obs),
                "activations": o,
                "motor": out,
                "reward": gain,
                "alive": alive,
                **{f"term_{k}": v for k, v in parts.items()},
            }
            return (state, obs_next, net_state, alive), record

        keys = jax.random.split(k_steps, self.n_steps)
        steps = jnp.arange(self.n_steps, dtype=jnp.int32)
        carry = (state, obs, net_state, jnp.asarray(True))
        _, records = jax.lax.scan(body, carry, (keys, steps))
        return records, g

    def evaluate(self, key, genome, params) -> EvalResult:
        keys = jax.random.split(key, self.n_trials)
        trial = jax.vmap(self._trial, in_axes=(0, None, None))
        records, _ = trial(keys, genome, params)
        g = vector_to_graph(self.spec, genome)
        fitness = jnp.mean(jnp.sum(records["reward"], axis=1))
        alive = records["alive"].astype(jnp.float32)
        terms = {
            k[5:]: jnp.mean(jnp.sum(v * alive, axis=1))
            for k, v in records.items()
            if k.startswith("term_")
        }
        terms["steps_alive"] = jnp.mean(jnp.sum(alive, axis=1))
        size = (n_hidden(g) + n_connections(g)).astype(jnp.float32)
        return EvalResult(fitness=fitness, terms=terms, network_size=size)

    def rollout(self, key, genome, params):
        """The first trial of ``evaluate(key, ...)``, step by step."""
        records, _ = self._trial(
            jax.random.split(key, self.n_trials)[0], genome, params
        )
        return records


@dataclasses.dataclass(frozen=True)
class Ens3Phototaxis(Ens3ObstacleAvoidance):
    """A2: find the light and stay there (8 IR + 8 light -> 2 motors), seeded from A1.

    ``max_nodes`` 32 keeps every hidden slot of an A1 network (24 nodes, 8 inputs)."""

    max_nodes: int = 32
    seed_from: str = "builtin"
    freeze: str = "none"

    name = "ens3-phototaxis"
    description = "paper 000 A2: light seeking by module expansion of an A1 network"
    quick = {"generations": 20, "pop_size": 32, "n_steps": 200, "n_trials": 1}
    n_inputs_used = N_IR + N_LIGHT
    light = True

    @property
    def max_fitness(self) -> float:
        return 4.0 * self.n_steps

    def _reward(self, out, obs, params):
        light = obs.light
        total = light[1] + light[2] + light[3] + light[4]
        asym = jnp.abs(light[1] + light[2] - light[3] - light[4])
        return params.alpha * total - params.beta * asym, {
            "light": total,
            "asymmetry": asym,
        }

    def seed_genome(self) -> np.ndarray | None:
        """The A1 genome embedded in this layout (new inputs unconnected), or None."""
        return _cached_seed(self)

    def _seed_genome(self) -> np.ndarray | None:
        if self.seed_from == "":
            return None
        if self.seed_from == "builtin":
            src = GraphSpec(
                max_nodes=self.max_nodes - N_LIGHT, n_inputs=N_IR, n_outputs=2
            )
            vector = builtin_avoider(src)
        else:
            vector = load_genome(self.seed_from)
            src = spec_from_size(vector.size, N_IR)
        dst = self.spec
        if src.has_bias != dst.has_bias or src.max_hidden > dst.max_hidden:
            raise ValueError(
                f"seed genome ({src.max_hidden} hidden slots) does not fit {self.name} "
                f"with max_nodes={self.max_nodes}: use max_nodes >= "
                f"{src.max_hidden + dst.n_fixed}"
            )
        return np.asarray(_embed(src, dst, jnp.asarray(vector)))

    @property
    def strategy_options(self):
        opts = dict(super().strategy_options)
        if self.seed_from != "":
            opts.update(start="seed", freeze=self.freeze)
        return opts

    @property
    def strategy_params(self):
        out = dict(Ens3ObstacleAvoidance.strategy_params)
        seed = self.seed_genome()
        if seed is not None:
            out["seed_genome"] = seed
            out["n_initial"] = 2
        return out


@dataclasses.dataclass(frozen=True)
class Ens3Fusion(Ens3Phototaxis):
    """A3: two frozen modules (avoidance, light seeking); only their coupling evolves."""

    max_nodes: int = 40
    module_a: str = "builtin"
    module_b: str = "builtin"
    freeze: str = "all"

    name = "ens3-fusion"
    description = (
        "paper 000 A3: module fusion, evolve only the coupling of two frozen modules"
    )

    def _modules(self):
        dst = self.spec
        if self.module_a == "builtin":
            spec_a = GraphSpec(max_nodes=14, n_inputs=N_IR, n_outputs=2)
            vec_a = builtin_avoider(spec_a)
        else:
            vec_a = load_genome(self.module_a)
            spec_a = spec_from_size(vec_a.size, N_IR)
        if self.module_b == "builtin":
            spec_b, vec_b = builtin_light_seeker()
            b_inputs = list(range(N_IR, N_IR + N_LIGHT))
        else:
            vec_b = load_genome(self.module_b)
            spec_b = spec_from_size(vec_b.size, N_IR + N_LIGHT)
            b_inputs = list(range(N_IR + N_LIGHT))
        need = dst.n_fixed + spec_a.max_hidden + spec_b.n_outputs + spec_b.max_hidden
        if need > dst.max_nodes:
            raise ValueError(
                f"{self.name}: modules need max_nodes >= {need}, got {self.max_nodes}"
            )
        slots_a = list(range(N_IR)) + [dst.first_output, dst.first_output + 1]
        slots_a += [dst.first_hidden + h for h in range(spec_a.max_hidden)]
        start_b = dst.first_hidden + spec_a.max_hidden
        slots_b = b_inputs + list(
            range(start_b, start_b + spec_b.max_nodes - len(b_inputs))
        )
        return (spec_a, vec_a, slots_a), (spec_b, vec_b, slots_b)

    def _seed_genome(self) -> np.ndarray:
        """The two modules placed side by side, unconnected."""
        dst = self.spec
        (spec_a, vec_a, slots_a), (spec_b, vec_b, slots_b) = self._modules()
        g = place_module(
            dst, spec_a, vector_to_graph(spec_a, jnp.asarray(vec_a)), slots_a
        )
        g = place_module(
            dst, spec_b, vector_to_graph(spec_b, jnp.asarray(vec_b)), slots_b, into=g
        )
        return np.asarray(graph_to_vector(dst, g))

    def module_of(self) -> np.ndarray:
        """(M,) int: 1 for module A's slots, 2 for module B's, 0 elsewhere."""
        return _cached_modules(self)

    def _module_of(self) -> np.ndarray:
        (_, _, slots_a), (_, _, slots_b) = self._modules()
        out = np.zeros(self.max_nodes, np.int32)
        out[np.asarray(slots_b)] = 2
        out[np.asarray(slots_a)] = 1
        return out

    @property
    def strategy_params(self):
        out = dict(Ens3ObstacleAvoidance.strategy_params)
        module = self.module_of()
        cross = (
            (module[:, None] != module[None, :])
            & (module[:, None] > 0)
            & (module[None, :] > 0)
        )
        out.update(
            seed_genome=self.seed_genome(),
            n_initial=2,
            link_allowed=cross,
            hidden_allowed=np.zeros(self.max_nodes, bool),
            **{"rates.p_add_neuron": 0.0, "rates.p_del_neuron": 0.0},
        )
        return out

    @property
    def strategy_options(self):
        opts = dict(Ens3ObstacleAvoidance.strategy_options.fget(self))
        opts.update(start="seed", freeze=self.freeze)
        return opts


REACH = 0.1  # m: a robot whose centre comes this close to a lamp has reached it


@functools.partial(jax.jit, static_argnums=0)
def _lamp_poses(task, genome, keys, first, second, switch):
    """(trials, T, 2) positions with lamp ``first`` lit, ``second`` from ``switch``."""
    base = task.default_params().replace(
        level=jnp.asarray(0, jnp.int32), stop_on_collision=jnp.asarray(False)
    )

    def one(k, a, b):
        params = base.replace(
            lights_on=jnp.arange(3) == a,
            lights_after=jnp.arange(3) == b,
            lights_switch=jnp.asarray(switch, jnp.int32),
        )
        records, _ = task._trial(k, genome, params)
        return records["pose"][:, :2]

    return jax.vmap(one)(keys, first, second)


def lamp_tests(
    task: Ens3Phototaxis, genome: jax.Array, key: jax.Array, n_trials: int = 12
) -> dict[str, np.ndarray]:
    """The paper's A2 claims as tests of one genome in the plain arena (level 0) with
    one lamp lit at a time (trial i: lamp i mod 3, then lamp i + 1 mod 3), robots
    carrying on after a bump:

    - *finds the lamp*: ``found``, the robot comes within ``REACH`` of the lit lamp;
    - *goes straight to it*: ``detour``, the path length until then over the
      straight-line distance left to cover (start distance - ``REACH``; 1 = straight);
    - *follows it when moved*: ``followed``, in a second run of the trial the lamp
      moves at half time (the lit lamp goes off, the next one comes on) and the robot
      reaches the new lamp in the second half.

    Returns:
      per trial (n_trials,): ``found``, ``detour`` (NaN where not found), ``followed``.
    """
    lamps = np.asarray(task.default_params().env.arena.lights[0])  # (3, 2), level 0
    first = np.arange(n_trials) % 3
    second = (first + 1) % 3
    half = task.n_steps // 2
    keys = jax.random.split(key, 2 * n_trials)
    genome = jnp.asarray(genome, jnp.float32)
    still = np.asarray(_lamp_poses(task, genome, keys[:n_trials], first, first, -1))
    moved = np.asarray(_lamp_poses(task, genome, keys[n_trials:], first, second, half))
    dist = np.linalg.norm(still - lamps[first][:, None], axis=-1)
    found = (dist < REACH).any(-1)
    reach_step = np.argmax(dist < REACH, axis=-1)
    steps = np.linalg.norm(np.diff(still, axis=1), axis=-1)
    detour = np.full(n_trials, np.nan)
    for i in np.flatnonzero(found):
        path = steps[i, : reach_step[i]].sum()
        detour[i] = path / max(dist[i, 0] - REACH, 1e-6) if reach_step[i] else 1.0
    after = np.linalg.norm(moved - lamps[second][:, None], axis=-1)
    followed = (after[:, half:] < REACH).any(-1)
    return {"found": found, "detour": detour, "followed": followed}


ENS3_OBSTACLE_AVOIDANCE = register(Ens3ObstacleAvoidance())
ENS3_PHOTOTAXIS = register(Ens3Phototaxis())
ENS3_FUSION = register(Ens3Fusion())
