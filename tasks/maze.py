"""Deceptive maze navigation: Lehman & Stanley's hard maze and Kheperax's standard maze.

``hard-maze``: Lehman & Stanley (2011), "Abandoning objectives: evolution through the
search for novelty alone" (Evolutionary Computation 19(2)). A disk robot starts in the
bottom left of the hard map (``jaxevo.envs.world2d.hard_maze_arena``: their maze
file's 11 segments, 1 map unit = 1 cm, y flipped) and must reach the goal at the top
left; the straight line to the goal runs into a dead end, so ``fitness = -(distance to
the goal at the end)`` (metres) is deceptive. Robot (``maze_robot``): radius 8 cm,
6 rangefinders at -90, -45, 0, 45, 90, 180 deg of range 1 m (100 units), 4 pie-slice
goal radars (front, left, back, right quadrants: 1 if the goal lies in the slice); the
inputs are the 6 distances divided by the range and the 4 radars (10); 400 steps; the
robot stops once within ``success_radius`` (5 cm, 5 units) of the goal, which counts
as solved. *(reconstructed)*: their controller (NEAT) set forward and angular
accelerations; here the network's two outputs are the wheel commands of a
differential drive (at most 3 cm per step).

``kheperax-maze``: Kheperax (Grillotti & Templier 2023; a JAX rebuild of fastsim,
Mouret & Doncieux 2012), its ``KheperaxTask`` on the ``"standard"`` map as in its
MAP-Elites example: a disk of radius 0.015 in the unit square starts at (0.15, 0.15)
facing +y; observations are 3 laser distances from the centre at -45, 0, +45 deg
(range 0.2, -1 when nothing is within range, ``lasers_return_minus_one_if_out_of_range``)
and 2 bumpers (+1 contact, -1 none; Kheperax's "left" bumper is the one on the
robot's clockwise side, kept in that order); actions in [-1, 1] scaled by 0.025 are
the two wheel displacements per step (wheel distance 0.03); 250 steps; fitness
``sum_t -||v_t||^2`` (energy, ``v`` the scaled wheel speeds); descriptor the final
(x, y). Differences from Kheperax: collisions use the world's swept-disk contact (the
body stops at the wall, may turn away and drive on), where Kheperax keeps a robot
that touches a wall at its previous pose for the rest of the episode; the descriptor
is the pose after the last step (Kheperax takes the one before it).

Controllers (static field ``controller``; the registered ``kheperax-maze-<name>`` tasks
set it): ``"mlp"`` Kheperax's policy (QDax ``MLP``: ``n_hidden`` = 8 ReLU units, tanh
outputs, 66 raw weights and biases for 5 inputs; genes unbounded); ``"additive"`` the
discrete-time tanh net of ``jaxevo.nets.Additive`` (input -> hidden -> output);
``"ctrnn"`` a fully connected CTRNN of ``n_hidden + 2`` neurons (paper-002 ranges),
wheels ``2 A - 1``; ``"pnn"`` a plastic net (paper 002: sensory + bias + hidden + 2
motor neurons, Hebb rules evolved, weights learnt during the episode), wheels
``2 a - 1``; ``"spiking"`` an Izhikevich net of ``n_hidden + 4`` neurons (inputs plus a constant
1, its tonic drive) run for
``spike_window`` 1-ms steps per control step, each wheel ``(n_fwd - n_back) /
spike_window * spike_gain`` from a forward and a backward motor neuron's spike counts;
``"graph"`` an evolving padded graph (``jaxevo.genome.GraphSpec`` decoded to an
additive net; structure and weights evolve, strategy ``"ens3"`` or MAP-Elites'
``"graph"`` emitter). Every controller except ``"mlp"`` reads inputs scaled to [0, 1]
(laser proximity ``1 - d / range``, 0 out of range; bumpers 0 / 1) and every
controller except ``"mlp"`` and ``"graph"`` has genes in [-1, 1] mapped to its
parameter ranges.

``trap-maze`` (``python -m jaxevo_tasks.maze``, ``tests/tasks/test_maze.py``): a small
deceptive maze of our own for fast learning tests: a cup opening towards the start
lies between start and goal (``trap_maze_arena``), with the Kheperax robot scaled up
(radius 0.03, 3 cm per step, lasers of range 0.3) and 100 steps; fitness and descriptor
as ``hard-maze``.

Every maze task returns ``EvalResult.descriptor``, the final (x, y) normalised to
[0, 1]^2 by the arena's bounds, for quality-diversity strategies, and the terms
``distance`` (final distance to the goal) and ``solved``. ``python -m
jaxevo_tasks.maze`` runs the classic experiment (fitness vs novelty search, success
rate over replications; see ``experiment``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.world2d import (
    World,
    WorldConfig,
    WorldParams,
    hard_maze_arena,
    kheperax_arena,
    kheperax_robot,
    make_params,
    maze_goal,
    maze_robot,
    trap_maze_arena,
)
from jaxevo.genome import (
    GenomeMap,
    GraphSpec,
    Policy,
    RealEncoding,
    additive_encoding,
    additive_weight_mask,
    ctrnn_encoding,
    graph_vector_size,
    n_connections,
    output_indices,
    to_additive,
    vector_to_graph,
)
from jaxevo.genome import n_hidden as graph_hidden
from jaxevo.nets import MLP, PNN, Izhikevich
from jaxevo.tasks import (
    EvalResult,
    Task,
    check_choice_fields,
    check_int_fields,
    register,
)

CONTROLLERS = ("mlp", "additive", "ctrnn", "pnn", "spiking", "graph")
KHEPERAX_ACTION_SCALE = 0.025
N_RADAR = 4


# ---------------------------------------------------------------- controllers


@dataclasses.dataclass(frozen=True, eq=False)
class Controller:
    """A maze controller family built for ``n_inputs`` inputs and 2 wheel commands.

    Attributes:
        kind: one of ``CONTROLLERS``.
        n_inputs: sensor inputs per step.
        n_hidden: hidden units (neurons; graph: maximum hidden nodes).
        spike_window: 1-ms Izhikevich steps per control step (``"spiking"``).
        spike_gain: wheel command per spike-rate difference (``"spiking"``).
    """

    kind: str
    n_inputs: int
    n_hidden: int
    spike_window: int = 10
    spike_gain: float = 5.0

    def __post_init__(self):
        object.__setattr__(self, "_built", self._build())

    def _build(self) -> dict[str, Any]:
        n_in, h = self.n_inputs, self.n_hidden
        if self.kind == "mlp":  # QDax's MLP: ReLU hidden layer, tanh outputs
            net = MLP(n_inputs=n_in, hidden=(h,) if h else (), n_outputs=2)
            return {"net": net, "size": net.n_params}
        if self.kind == "additive":
            net, gmap = additive_encoding(
                n_in, h, 2, recurrence="none", bias=True, w_max=5.0, b_max=2.0
            )
            return {"net": net, "map": gmap, "size": gmap.size}
        if self.kind == "ctrnn":
            net, gmap = ctrnn_encoding(n_in, h + 2)
            return {"net": net, "map": gmap, "size": gmap.size}
        if self.kind == "pnn":
            net = PNN(n_in + 1 + h + 2, n_in, has_bias=True)
            gmap = GenomeMap(RealEncoding.from_net(net))
            return {"net": net, "map": gmap, "size": gmap.size}
        if self.kind == "spiking":
            net = Izhikevich(n_neurons=h + 4, n_inputs=n_in + 1)  # + a tonic input
            gmap = GenomeMap(RealEncoding.from_net(net))
            return {"net": net, "map": gmap, "size": gmap.size}
        spec = GraphSpec(
            max_nodes=n_in + 2 + h, n_inputs=n_in, n_outputs=2, has_bias=True
        )
        return {"spec": spec, "size": graph_vector_size(spec)}

    @property
    def genome_size(self) -> int:
        """Length of the genome."""
        return self._built["size"]

    @property
    def bounded(self) -> bool:
        """Genes in [-1, 1] (scaled to the net's ranges), else unbounded."""
        return self.kind not in ("mlp", "graph")

    @property
    def spec(self) -> GraphSpec:
        """The graph genome's layout (``"graph"`` only)."""
        return self._built["spec"]

    def policy(self, genome: jax.Array) -> Policy:
        """The controller a genome encodes: inputs (n_inputs,) -> commands (2,)."""
        b = self._built
        if self.kind == "mlp":
            net = b["net"]
            params = net.from_flat(genome)

            def step(state, x):
                out = net.apply(params, x)
                return state, out, out

            return Policy(lambda key: jnp.zeros(()), step)
        if self.kind == "graph":
            spec = self.spec
            net, p = to_additive(spec, vector_to_graph(spec, genome))
            out_idx = jnp.asarray(output_indices(spec, "additive"), jnp.int32)

            def step(state, x):
                state, o = net.step(p, state, x)
                return state, o[out_idx], o

            return Policy(lambda key: net.init(p, key), step)
        net, params = b["net"], b["map"].decode(genome)
        if self.kind == "additive":

            def step(state, x):
                state, o = net.step(params, state, x)
                return state, o[-2:], o[self.n_inputs :]

        elif self.kind in ("ctrnn", "pnn"):

            def step(state, x):
                state, act = net.step(params, state, x)
                return state, 2.0 * act[-2:] - 1.0, act

        else:
            window, gain = self.spike_window, self.spike_gain

            def step(state, x):
                x = jnp.concatenate([x, jnp.ones((1,), x.dtype)])

                def sub(s, _):
                    s, spikes = net.step(params, s, x)
                    return s, spikes

                state, spikes = jax.lax.scan(sub, state, None, length=window)
                counts = jnp.sum(spikes[:, -4:], axis=0)
                rate = (counts[0::2] - counts[1::2]) / window
                return state, jnp.clip(gain * rate, -1.0, 1.0), counts

        return Policy(lambda key: net.init(params, key), step)

    def network_size(self, genome: jax.Array) -> jax.Array:
        """Connections of the decoded net (graph: hidden nodes + active links)."""
        if self.kind == "graph":
            g = vector_to_graph(self.spec, genome)
            return (graph_hidden(g) + n_connections(g)).astype(jnp.float32)
        if self.kind == "additive":
            mask = additive_weight_mask(self.n_inputs, self.n_hidden, 2, "none")
            return jnp.float32(mask.sum())
        return jnp.float32(self.genome_size)

    def strategy_options(self) -> dict[str, Any]:
        """Options of the ``"ens3"`` structure strategy for the graph controller."""
        spec = self.spec
        return {
            "max_nodes": spec.max_nodes,
            "n_inputs": spec.n_inputs,
            "n_outputs": 2,
            "has_bias": True,
            "weight_low": -5.0,
            "weight_high": 5.0,
            "init_weight": 1.0,
        }


# ---------------------------------------------------------------------- tasks


@struct.dataclass
class MazeParams:
    """Sweepable numbers of the maze tasks.

    Attributes:
        env: the world (maze arena, robot, sensor numbers incl. ``range_max``).
        goal: (2,) goal position (m).
        success_radius: within this distance of the goal counts as solved.
    """

    env: WorldParams
    goal: jax.Array
    success_radius: jax.Array


def goal_radar(x, y, heading, goal) -> jax.Array:
    """Pie-slice goal radar (4,): front, left, back, right 90-degree slices, one-hot."""
    a = jnp.arctan2(goal[1] - y, goal[0] - x) - heading
    a = jnp.mod(a + 0.25 * jnp.pi, 2.0 * jnp.pi)  # 0 at the front slice's right edge
    slice_index = jnp.clip(jnp.floor(a / (0.5 * jnp.pi)), 0, N_RADAR - 1)
    return (jnp.arange(N_RADAR) == slice_index).astype(jnp.float32)


@dataclasses.dataclass(frozen=True)
class MazeTask(Task):
    """Base of the maze tasks: episode, descriptor, replay (subclasses set the maze).

    Attributes:
        n_steps: control steps per episode.
        controller: one of ``CONTROLLERS``.
        n_hidden: hidden units of the controller.
        spike_window: 1-ms steps per control step of the spiking controller.
    """

    n_steps: int = 400
    controller: str = "additive"
    n_hidden: int = 5
    spike_window: int = 10

    name = "maze"
    description = "maze navigation (base class)"
    strategy = "map-elites"
    descriptor_low = (0.0, 0.0)
    descriptor_high = (1.0, 1.0)
    #: grid of the MAP-Elites archive over the final (x, y)
    cells = (20, 20)
    #: a lower bound of the fitness (the QD-score offset)
    min_fitness = -3.0
    generations = 200
    pop_size = 100
    seeds = 1
    stop_at_goal = True
    radar = True
    #: novelty search's archive in the classic experiment (``arm_settings``): static
    #: options, and the starting add threshold (descriptor units)
    novelty_archive = {"archive_add": "threshold", "archive_size": 256}
    novelty_threshold = 0.1

    def __post_init__(self):
        check_int_fields(self, ("n_steps", "spike_window"))
        check_int_fields(self, ("n_hidden",), low=0)
        check_choice_fields(self, {"controller": CONTROLLERS})
        ctrl = Controller(
            self.controller, self.n_inputs, self.n_hidden, self.spike_window
        )
        object.__setattr__(self, "_controller", ctrl)

    # ------------------------------------------------------------ static pieces
    @property
    def n_inputs(self) -> int:
        """Sensor inputs per step."""
        return self.n_rays + (N_RADAR if self.radar else 0) + self.n_bumpers

    n_rays = 6
    n_bumpers = 0

    @property
    def world(self) -> World:
        """Rangefinders (and bumpers), nothing else."""
        return World(
            WorldConfig(
                ir=False,
                light=False,
                ground=False,
                camera=False,
                rangefinder=True,
                bumpers=self.n_bumpers > 0,
            )
        )

    @property
    def control(self) -> Controller:
        """The controller family."""
        return self._controller

    @property
    def genome_size(self) -> int:
        return self.control.genome_size

    @property
    def strategy_options(self):
        """MAP-Elites on a grid over the final (x, y), iso-line variation (Kheperax's
        example; the graph controller: the ENS3 structure mutation as the emitter)."""
        options = {"cells": self.cells, "min_fitness": self.min_fitness}
        if self.controller == "graph":
            options.update(
                emitter="graph", emitter_options=self.control.strategy_options()
            )
        else:
            options["emitter"] = "isoline"
        return options

    @property
    def strategy_params(self):
        if self.controller == "graph":
            return {}
        return {
            "iso_sigma": 0.2 if self.controller == "mlp" else 0.1,
            "line_sigma": 0.0,
        }

    @property
    def low(self):
        return -1.0 if self.control.bounded else None

    @property
    def high(self):
        return 1.0 if self.control.bounded else None

    def default_params(self) -> MazeParams:
        raise NotImplementedError

    def validate_params(self, params: MazeParams) -> None:
        if not float(np.asarray(params.success_radius)) >= 0:
            raise ValueError("task.success_radius must be >= 0")
        if not float(np.asarray(params.env.robot.max_speed)) > 0:
            raise ValueError("env.robot.max_speed must be > 0")
        if not float(np.min(np.asarray(params.env.sensors.range_max))) > 0:
            raise ValueError("env.sensors.range_max must be > 0")

    def inputs(self, obs, wstate, params: MazeParams) -> jax.Array:
        """Controller inputs: rangefinder distances / range, goal radar, bumpers."""
        parts = [obs.range / params.env.sensors.range_max]
        if self.radar:
            parts.append(goal_radar(wstate.x, wstate.y, wstate.heading, params.goal))
        if self.n_bumpers:
            parts.append(obs.bumper)
        return jnp.concatenate(parts)

    def command_cost(self, command, params: MazeParams) -> jax.Array:
        """Per-step fitness increment (0: only the final distance counts)."""
        del command, params
        return jnp.zeros((), jnp.float32)

    # ---------------------------------------------------------------- episodes
    def episode(self, key: jax.Array, policy: Policy, params: MazeParams) -> dict:
        """One episode of ``n_steps``; per-step records (leading axis T).

        Records: ``pose`` (T, 3) after each step, ``inputs`` (T, n_inputs),
        ``command`` (T, 2), ``activations``, ``collided`` (T,), ``distance`` (T,) to
        the goal after the step, ``solved`` (T,) the goal was reached by then,
        ``cost`` (T,) the per-step fitness increment.
        """
        world, env = self.world, params.env
        k_reset, k_net, k_steps = jax.random.split(key, 3)
        wstate = world.reset(k_reset, env)

        def body(carry, k):
            wstate, pstate, solved = carry
            obs = world.observe(k, wstate, env)
            x = self.inputs(obs, wstate, params)
            pstate, command, activations = policy.step(pstate, x)
            command = jnp.clip(jnp.nan_to_num(command), -1.0, 1.0)
            if self.stop_at_goal:
                command = jnp.where(solved, 0.0, command)
            wstate, info = world.advance(wstate, command, env)
            d = jnp.sqrt(
                (wstate.x - params.goal[0]) ** 2 + (wstate.y - params.goal[1]) ** 2
            )
            solved = solved | (d < params.success_radius)
            record = {
                "pose": info.pose,
                "inputs": x,
                "command": command,
                "activations": activations,
                "collided": info.collided,
                "distance": d,
                "solved": solved,
                "cost": self.command_cost(command, params),
            }
            return (wstate, pstate, solved), record

        carry = (wstate, policy.init(k_net), jnp.zeros((), bool))
        _, rec = jax.lax.scan(body, carry, jax.random.split(k_steps, self.n_steps))
        return rec

    def descriptor(self, rec: dict, params: MazeParams) -> jax.Array:
        """Final (x, y) normalised to [0, 1]^2 by the arena's bounds."""
        b = params.env.arena.bounds
        xy = rec["pose"][-1, :2]
        return (xy - b[:2]) / (b[2:] - b[:2])

    def fitness(self, rec: dict) -> jax.Array:
        """-(final distance to the goal)."""
        return -rec["distance"][-1]

    def evaluate(self, key, genome, params) -> EvalResult:
        rec = self.episode(key, self.control.policy(genome), params)
        fitness = self.fitness(rec)
        descriptor = self.descriptor(rec, params)
        bad = ~(jnp.isfinite(fitness) & jnp.all(jnp.isfinite(descriptor)))
        return EvalResult(
            fitness=jnp.where(bad, -jnp.inf, fitness),
            terms={
                "distance": rec["distance"][-1],
                "solved": rec["solved"][-1].astype(jnp.float32),
            },
            network_size=self.control.network_size(genome),
            descriptor=descriptor,
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        """The episode ``evaluate`` runs with this key."""
        return self.episode(key, self.control.policy(genome), params)

    def render_replay(self, rollout, path, params) -> None:
        draw_maze(self, rollout, path, params)


def draw_maze(task: MazeTask, rollout, path, params: MazeParams) -> None:
    """Maze, trajectory, goal (PNG), or an animation of the robot (GIF)."""
    from pathlib import Path

    from jaxevo.plot.world import animate_rollout, plot_world

    arena = jax.tree_util.tree_map(np.asarray, params.env.arena)
    radius = float(np.asarray(params.env.robot.radius))
    goal = np.asarray(params.goal)
    success = float(np.asarray(params.success_radius))
    poses = np.asarray(rollout["pose"])
    d = float(np.asarray(rollout["distance"])[-1])
    solved = bool(np.asarray(rollout["solved"])[-1])
    title = f"{task.name}: final distance {d:.3f}" + (", solved" if solved else "")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        animate_rollout(
            arena,
            poses,
            path,
            radius=radius,
            stride=max(1, poses.shape[0] // 40),
            fps=8,
        )
        return
    if suffix != ".png":
        raise ValueError(f"replay output {path} must end in .png or .gif")
    fig = plot_world(arena, poses, radius=radius, title=title)
    ax = fig.axes[0]
    ax.add_patch(_circle(goal, max(success, 0.01), "tab:green"))
    ax.plot(goal[0], goal[1], "*", color="tab:green", ms=14)
    fig.savefig(path, dpi=100)


def _circle(xy, r, color):
    from matplotlib.patches import Circle

    return Circle(tuple(xy), r, color=color, alpha=0.3)


@dataclasses.dataclass(frozen=True)
class HardMaze(MazeTask):
    """Lehman & Stanley's hard maze: -final distance to the goal, final (x, y)."""

    n_steps: int = 400

    name = "hard-maze"
    description = (
        "Lehman & Stanley 2011 hard maze: rangefinders + goal radar, "
        "fitness -distance to goal, descriptor final (x, y)"
    )
    quick = {"generations": 30, "pop_size": 64}
    # Lehman & Stanley's archive: unbounded, a dynamic threshold starting at 6 map
    # units (6 cm of the 1.95 m the descriptor spans)
    novelty_archive = {"archive_add": "dynamic", "archive_size": 2048}
    novelty_threshold = 0.03

    def default_params(self) -> MazeParams:
        return MazeParams(
            env=make_params(hard_maze_arena(), maze_robot(), range_max=1.0),
            goal=jnp.asarray(maze_goal("hard"), jnp.float32),
            success_radius=jnp.float32(0.05),
        )


@dataclasses.dataclass(frozen=True)
class TrapMaze(MazeTask):
    """The small deceptive maze (tests, the learning test, the notebook)."""

    n_steps: int = 100

    name = "trap-maze"
    description = (
        "small deceptive maze: a cup-shaped trap between start and goal "
        "(fast tests of novelty vs fitness)"
    )
    n_rays = 3
    quick = {"generations": 20, "pop_size": 32}
    cells = (10, 10)
    min_fitness = -1.5

    def default_params(self) -> MazeParams:
        robot = kheperax_robot(max_speed=0.03).replace(
            radius=jnp.float32(0.03), wheel_base=jnp.float32(0.06)
        )
        return MazeParams(
            env=make_params(trap_maze_arena(), robot, range_max=0.3),
            goal=jnp.asarray(maze_goal("trap"), jnp.float32),
            success_radius=jnp.float32(0.05),
        )


@dataclasses.dataclass(frozen=True)
class KheperaxMaze(MazeTask):
    """Kheperax's standard maze: 3 lasers + 2 bumpers, energy fitness, final (x, y)."""

    n_steps: int = 250
    controller: str = "mlp"
    n_hidden: int = 8

    name = "kheperax-maze"
    description = (
        "Kheperax standard maze: 3 lasers + 2 bumpers, MLP 5-8-2, 250 steps, "
        "energy fitness, descriptor final (x, y)"
    )
    n_rays = 3
    n_bumpers = 2
    radar = False
    stop_at_goal = False
    generations = 100
    pop_size = 256
    quick = {"generations": 20, "pop_size": 64}
    cells = (50, 50)  # Kheperax's example grid
    min_fitness = -0.5  # the QD-score offset of Kheperax's example

    def default_params(self) -> MazeParams:
        return MazeParams(
            env=make_params(kheperax_arena(), kheperax_robot(), range_max=0.2),
            goal=jnp.asarray(maze_goal("kheperax"), jnp.float32),
            success_radius=jnp.float32(0.05),
        )

    def inputs(self, obs, wstate, params: MazeParams) -> jax.Array:
        """``"mlp"``: Kheperax's [lasers (-1 out of range), bumpers +-1]; others:
        laser proximity ``1 - d / range`` and bumpers 0 / 1."""
        r = params.env.sensors.range_max
        bump = obs.bumper[::-1]  # Kheperax's order: clockwise side first
        if self.controller == "mlp":
            lasers = jnp.where(obs.range >= r, -1.0, obs.range)
            return jnp.concatenate([lasers, 2.0 * bump - 1.0])
        return jnp.concatenate([1.0 - obs.range / r, bump])

    def command_cost(self, command, params: MazeParams) -> jax.Array:
        v = KHEPERAX_ACTION_SCALE * command
        return -jnp.sum(v * v)

    def fitness(self, rec: dict) -> jax.Array:
        """Kheperax's energy fitness ``sum_t -||v_t||^2``."""
        return jnp.sum(rec["cost"])


def _variant(kind: str, hidden: int, what: str) -> type:
    """A registered ``kheperax-maze-<kind>`` subclass with that controller."""
    cls = type(
        f"KheperaxMaze{kind.capitalize()}",
        (KheperaxMaze,),
        {
            "__annotations__": {"controller": str, "n_hidden": int},
            "controller": kind,
            "n_hidden": hidden,
            "name": f"kheperax-maze-{kind}",
            "description": f"Kheperax standard maze with {what} (QD for it)",
            "__doc__": f"``kheperax-maze`` with the ``{kind!r}`` controller.",
            "__module__": __name__,
        },
    )
    return dataclasses.dataclass(frozen=True)(cls)


KheperaxMazeCtrnn = _variant("ctrnn", 4, "a 6-neuron CTRNN")
KheperaxMazePnn = _variant("pnn", 4, "a plastic net (Hebb rules, paper 002)")
KheperaxMazeSpiking = _variant("spiking", 4, "an 8-neuron Izhikevich spiking net")
KheperaxMazeGraph = _variant("graph", 8, "an evolving graph (structure + weights)")

HARD_MAZE = HardMaze()
TRAP_MAZE = TrapMaze()
KHEPERAX_MAZE = KheperaxMaze()
KHEPERAX_VARIANTS = {
    cls.controller: cls()
    for cls in (
        KheperaxMazeCtrnn,
        KheperaxMazePnn,
        KheperaxMazeSpiking,
        KheperaxMazeGraph,
    )
}
if (
    __name__ != "__main__"
):  # ``python -m jaxevo_tasks.maze`` registers the package's copy
    for _task in (HARD_MAZE, TRAP_MAZE, KHEPERAX_MAZE, *KHEPERAX_VARIANTS.values()):
        register(_task)


# ------------------------------------------------------------ the classic experiment

#: The arms of the classic experiment, and MAP-Elites (the maze tasks' own strategy:
#: their grid over the final (x, y) and iso-line emitter) as a third. GA settings shared
#: by the fitness arm and novelty search's base GA: truncation selection of the best
#: 20 %, one elite, every gene mutated with sigma 0.1.
ARMS = ("ga", "novelty", "map-elites")


def arm_settings(task: MazeTask, arm: str) -> tuple[dict, dict]:
    """Static strategy options and ``--set`` overrides of one arm on ``task``:
    novelty search's archive rule, size and starting threshold come from the task
    (``novelty_archive``, ``novelty_threshold``)."""
    if arm == "ga":
        return {}, {"strategy.mutation_rate": 1.0, "strategy.mutation_sigma": 0.1}
    if arm == "novelty":
        return dict(task.novelty_archive), {
            "strategy.add_threshold": task.novelty_threshold
        }
    if arm == "map-elites":
        return {}, {}
    raise ValueError(f"unknown arm {arm!r}; choose one of {', '.join(ARMS)}")


def experiment(
    task: str | MazeTask = "hard-maze",
    *,
    seeds: int = 10,
    generations: int | None = None,
    pop_size: int | None = None,
    seed: int = 0,
    out: str | Path | None = None,
    quick: bool = False,
    arms: Sequence[str] = ("ga", "novelty"),
) -> dict[str, Any]:
    """Lehman & Stanley's comparison: objective fitness (GA) vs novelty search.

    Each arm evolves ``seeds`` replications in one call (a vmapped axis), with a run
    directory ``out/<arm>`` when ``out`` is given. Returns per arm the success rate
    (replications with an individual that reached the goal in any generation), the
    first generation that did per replication (-1: never), the final best distance
    per replication and the wall time.
    """
    from jaxevo.runner import evolve
    from jaxevo.tasks import get

    task_obj = get(task) if isinstance(task, str) else task
    summary: dict[str, Any] = {}
    for arm in arms:
        options, overrides = arm_settings(task_obj, arm)
        result = evolve(
            task,
            out=None if out is None else Path(out) / arm,
            strategy=arm,
            seeds=seeds,
            seed=seed,
            generations=generations,
            pop_size=pop_size,
            quick=quick,
            strategy_options=options,
            overrides=overrides,
        )
        solved = np.asarray(result.metrics["term_solved"])[:, 0, :] > 0.5  # (G, R)
        first = np.where(solved.any(0), np.argmax(solved, axis=0), -1)
        distance = np.asarray(result.metrics["term_distance"])[:, 0, :]
        summary[arm] = {
            "success_rate": float(solved.any(0).mean()),
            "first_solved_generation": first.tolist(),
            "best_distance": distance.min(0).tolist(),
            "wall_s": result.wall_s,
        }
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "experiment.json").write_text(json.dumps(summary, indent=1))
    return summary


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m jaxevo_tasks.maze [--task hard-maze] [--seeds R] [--out DIR]``:
    fitness vs novelty search, success rate over replications."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--task", default="hard-maze")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--generations", type=int)
    parser.add_argument("--pop", type=int)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", help="write run directories <out>/ga, <out>/novelty")
    parser.add_argument("--arms", nargs="+", default=["ga", "novelty"], choices=ARMS)
    args = parser.parse_args(argv)
    summary = experiment(
        args.task,
        seeds=args.seeds,
        seed=args.seed,
        generations=args.generations,
        pop_size=args.pop,
        quick=args.quick,
        out=args.out,
        arms=args.arms,
    )
    for arm, row in summary.items():
        print(
            f"{args.task} {arm}: success {row['success_rate']:.2f} over {args.seeds} "
            f"replications, first solved {row['first_solved_generation']}, "
            f"wall {row['wall_s']:.1f} s"
        )


if __name__ == "__main__":
    import jaxevo_tasks.maze

    jaxevo_tasks.maze.main()
