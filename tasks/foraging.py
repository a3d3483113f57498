"""``foraging-feedforward`` / ``foraging-recurrent``: paper 001's e-puck foraging task.

Paper 001 (the EvoRobot foraging paper, sections 4-5, eq. 1, fig. 1-2,
experiment B): an e-puck in a square arena of 4 walls with 3 healthy food zones (found by the
ground sensors) and poisonous food as 4 groups of 3 lights. Inputs: 8 IR, 4 light and 2
ground sensors (14); 4 hidden neurons; 2 motor neurons. Controller (a) is the
feed-forward 14-4-2 net; (b) adds recurrent connections in the hidden layer and direct
input-to-output connections. GA for 30 generations; each generation also tests the best
individual and random individuals 5 times each. Fitness, summed over 1000 steps:

    f = sum_i V_i * (1 - sqrt(D_i)) * (1 - maxIR_i) - 0.5 * maxLight_i + 0.25 * onFood_i

``sqrt_term`` names the damaged middle factor: ``"abs_diff"`` (default) is the classic
Floreano & Mondada (1994) term ``D = |ml - mr|`` (turning costs); ``"paper"`` is
``D = |ml + mr|`` as printed (``sqrt(ml + mr)``; the absolute value keeps backward
motion finite; it rewards moving at about 4/9 of full speed). ``V = |ml + mr|``.
``ml, mr`` are the wheel speeds achieved, as fractions of the maximum (in [-1, 1]),
times ``speed_norm`` (default 0.5, so that V and D lie in [0, 1] as in Floreano &
Mondada and a full-speed straight step scores 1; ``task.speed_norm=1`` gives the
unscaled printing; ``speed_term="forward"`` reads V as forward speed only,
``max(0, ml + mr)``). In a step that ends in a collision the body is blocked and both
speeds count as 0 (Floreano & Mondada measured the wheels; without this a robot
reversing into a wall through the e-puck's rear blind spot, IR reading ~0.36, scores
~0.64 per step standing still, which evolution finds). ``maxIR`` / ``maxLight`` are
the highest IR / light readings (in [0, 1]) after the step and ``onFood`` is 1 when a
ground sensor reads below ``food_threshold`` (food zones are black on a white floor).
So a robot that never moves scores exactly ``-0.5 * sum maxLight + 0.25 * sum
onFood``.

Choices the paper does not give *(reconstructed)*, all settable:

* arena: ``jaxevo.envs.world2d.foraging_arena()`` (1 m square; food zones of 10 cm
  radius at (0.5, 0.8), (0.2, 0.3), (0.8, 0.3); light groups at (0.2, 0.8),
  (0.8, 0.8), (0.5, 0.45), (0.5, 0.12)); random start pose per trial; the lights are
  sensed within ``light_range`` = 0.3 m (d0 = 5 cm), so they are local poison
  zones and the food zones lie just outside them;
* e-puck: the 8 IR sensors; the 4 light sensors are ps0, ps2, ps5, ps7 (front-right,
  right, left, front-left, the e-puck's ambient mode of the same sensors); the 2
  ground sensors are the left and right of the e-puck's 3 front ones;
* network (EvoRobot*-style, updated in one pass per 100 ms step): logistic hidden
  ``h(t) = sigma(W_ih x(t) + W_hh h(t-1) + b_h)`` and motors
  ``o(t) = sigma(W_ho h(t) + W_io x(t) + b_o)``, wheel command ``2 o - 1``;
  feed-forward: ``W_hh = W_io = 0`` (not genes). All weights and biases in [-5, 5]
  (genes in [-1, 1], scaled); hidden state 0 at the start of each trial;
* sensor noise: configured but switched off by default (``noise="none"``; with
  ``noise="gaussian"`` or ``"uniform"`` every sensor reading x becomes
  ``x * (1 + level * xi)``, ``level = env.sensors.noise_level`` = 5 %): the paper does not say whether its simulated sensors were noisy;
* evaluation: ``n_trials`` = 2 trials of 1000 steps averaged; GA with population
  100, best 20 % x 5 copies, one elite, Gaussian mutation (EvoRobot*'s selection);
  ``--quick``: population 40, 15 generations, 2 trials of 400 steps.

``EvalResult.descriptor`` (quality-diversity strategies; the fitness does not use it):
the fraction of steps on food and the fraction of steps near a light (highest light
reading above ``LIGHT_THRESHOLD``), over all trials. ``foraging-mo`` is the
feed-forward task with the three terms of eq. 1 (motion, light, food; each summed over
the steps, averaged over the trials, maximised) as separate ``objectives`` for
NSGA-II; its fitness stays their sum.

The per-generation test (``generation_test``) runs the best individual and
``n_random`` random members of the population ``n_trials`` = 5 times each and
classifies the best one's behaviour (``jaxevo.analysis.behaviour``); the runner only
keeps the final best genome, so it runs as a host callback (``GenerationTest``, with
``chunk=1``) that reads the GA state after every generation: the generation's elite
(its best individual) and random members of the population. ``python -m jaxevo_tasks.foraging``
runs both tasks with replications and prints the paper's tables 1-2 per generation
(see docs/REPRODUCTION.md, "Paper 001").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.analysis.behaviour import (
    DEFAULT_THRESHOLDS,
    PAPER_WORDS,
    BehaviourStats,
    Thresholds,
    behaviour_stats,
    behaviour_table,
    summarize,
)
from jaxevo.envs.world2d import (
    World,
    WorldConfig,
    WorldParams,
    epuck,
    foraging_arena,
    make_params,
)
from jaxevo.genome import GenomeMap, Policy, RealEncoding
from jaxevo.numerics import matmul
from jaxevo.tasks import (
    EvalResult,
    Task,
    check_choice_fields,
    check_int_fields,
    register,
)
from jaxevo_tasks.obstacle import NOISE_KINDS, draw_replay

SQRT_TERMS = ("abs_diff", "paper")
SPEED_TERMS = ("abs", "forward")
N_IR, N_LIGHT, N_GROUND, N_HIDDEN, N_MOTORS = 8, 4, 2, 4, 2
N_INPUTS = N_IR + N_LIGHT + N_GROUND
LIGHT_SENSORS = (0, 2, 5, 7)  # e-puck ps0, ps2, ps5, ps7
GROUND_SENSORS = (0, 2)  # left and right of the three front ground sensors


@struct.dataclass
class LayeredParams:
    """Weights of the 14-4-2 net; ``w[i, j]`` is from unit j to unit i."""

    w_ih: jax.Array  # (H, I) input -> hidden
    w_hh: jax.Array  # (H, H) hidden(t-1) -> hidden (recurrent variant)
    b_h: jax.Array  # (H,)
    w_ho: jax.Array  # (O, H) hidden -> motor
    w_io: jax.Array  # (O, I) input -> motor (recurrent variant)
    b_o: jax.Array  # (O,)


def layered_encoding(
    n_inputs: int, n_hidden: int, n_outputs: int, *, recurrent: bool, w_max: float
) -> GenomeMap:
    """Genome map of the layered net; the feed-forward one has no W_hh / W_io genes."""
    shapes = LayeredParams(
        w_ih=(n_hidden, n_inputs),
        w_hh=(n_hidden, n_hidden),
        b_h=(n_hidden,),
        w_ho=(n_outputs, n_hidden),
        w_io=(n_outputs, n_inputs),
        b_o=(n_outputs,),
    )
    is_shape = lambda x: isinstance(x, tuple)  # noqa: E731

    def fill(value):
        return jax.tree_util.tree_map(
            lambda s: np.full(s, value, np.float32), shapes, is_leaf=is_shape
        )

    evolvable = jax.tree_util.tree_map(
        lambda s: np.ones(s, bool), shapes, is_leaf=is_shape
    )
    if not recurrent:
        evolvable = evolvable.replace(
            w_hh=np.zeros(shapes.w_hh, bool), w_io=np.zeros(shapes.w_io, bool)
        )
    return GenomeMap(RealEncoding(fill(0.0), fill(-w_max), fill(w_max), evolvable))


def forager_robot() -> Any:
    """The e-puck with paper 001's 4 light and 2 ground sensors."""
    robot = epuck()
    lights = np.asarray(LIGHT_SENSORS)
    return robot.replace(
        light_positions=robot.light_positions[lights],
        light_directions=robot.light_directions[lights],
        ground_offsets=robot.ground_offsets[np.asarray(GROUND_SENSORS)],
    )


@struct.dataclass
class ForagingParams:
    """Sweepable numbers of the foraging tasks.

    Attributes:
        env: the world (arena, e-puck, sensor numbers).
        speed_norm: factor on ``ml, mr`` inside V and D (0.5: both in [0, 1]).
        light_weight: weight of ``-maxLight`` (paper: 0.5).
        food_weight: weight of ``onFood`` (paper: 0.25).
        food_threshold: a ground reading below this is food.
        active_threshold: ``|w|`` above which a connection counts in network_size.
    """

    env: WorldParams
    speed_norm: jax.Array
    light_weight: jax.Array
    food_weight: jax.Array
    food_threshold: jax.Array
    active_threshold: jax.Array


@dataclasses.dataclass(frozen=True)
class Foraging(Task):
    """Paper 001 foraging with poisonous lights (base of the two registered tasks).

    Attributes:
        n_steps: steps per trial (100 ms each).
        n_trials: trials (random starts) averaged per evaluation.
        recurrent: hidden recurrence and direct input -> motor links (controller b).
        sqrt_term: ``"abs_diff"`` (sqrt|ml - mr|, default) or ``"paper"`` (sqrt|ml + mr|).
        speed_term: ``"abs"`` (V = |ml + mr|, default) or ``"forward"`` (V = max(0,
            ml + mr): backward motion earns nothing).
        w_max: weights and biases in ``[-w_max, w_max]``.
        noise: sensor noise kind (``none``, ``uniform``, ``gaussian``; relative, level
            ``env.sensors.noise_level``).
    """

    n_steps: int = 1000
    n_trials: int = 2
    recurrent: bool = False
    sqrt_term: str = "abs_diff"
    speed_term: str = "abs"
    w_max: float = 5.0
    noise: str = "none"

    name = "foraging"
    description = "paper 001 foraging (base class)"
    genome_kind = "real"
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
    pop_size = 100
    seeds = 1
    quick = {"generations": 15, "pop_size": 40, "n_steps": 400, "n_trials": 2}
    descriptor_low = (0.0, 0.0)
    descriptor_high = (1.0, 1.0)

    def __post_init__(self):
        check_int_fields(self, ("n_steps", "n_trials"))
        check_choice_fields(
            self,
            {"sqrt_term": SQRT_TERMS, "speed_term": SPEED_TERMS, "noise": NOISE_KINDS},
        )
        if not self.w_max > 0:
            raise ValueError(f"{self.name}: w_max must be > 0, got {self.w_max!r}")
        # Built eagerly (never inside a trace); not a dataclass field.
        genome_map = layered_encoding(
            N_INPUTS, N_HIDDEN, N_MOTORS, recurrent=self.recurrent, w_max=self.w_max
        )
        object.__setattr__(self, "_genome_map", genome_map)

    # ------------------------------------------------------------ static pieces
    @property
    def world(self) -> World:
        """IR, light and ground sensors, no camera."""
        return World(
            WorldConfig(
                ir=True,
                light=True,
                ground=True,
                camera=False,
                noise=self.noise,
                noise_mode="relative",
            )
        )

    @property
    def genome_map(self) -> GenomeMap:
        """Normalised genome <-> ``LayeredParams``."""
        return self._genome_map

    @property
    def genome_size(self) -> int:
        return self.genome_map.size

    def default_params(self) -> ForagingParams:
        return ForagingParams(
            env=make_params(
                foraging_arena(),
                forager_robot(),
                light_range=0.3,
                light_d0=0.05,
                noise_level=0.05,
            ),
            speed_norm=jnp.float32(0.5),
            light_weight=jnp.float32(0.5),
            food_weight=jnp.float32(0.25),
            food_threshold=jnp.float32(0.5),
            active_threshold=jnp.float32(0.1),
        )

    def validate_params(self, params: ForagingParams) -> None:
        if not float(np.asarray(params.speed_norm)) > 0:
            raise ValueError(f"task.speed_norm must be > 0, got {params.speed_norm}")
        for name in ("light_weight", "food_weight"):
            if float(np.asarray(getattr(params, name))) < 0:
                raise ValueError(f"task.{name} must be >= 0")
        if not float(np.asarray(params.env.robot.max_speed)) > 0:
            raise ValueError("env.robot.max_speed must be > 0")
        if float(np.asarray(params.env.sensors.noise_level)) < 0:
            raise ValueError("env.sensors.noise_level must be >= 0")

    # ---------------------------------------------------------------- controller
    def policy(self, genome: jax.Array) -> Policy:
        """The controller a genome encodes: 14 inputs -> wheel commands (2,)."""
        p = self.genome_map.decode(genome)

        def init(key):
            del key
            return jnp.zeros((N_HIDDEN,), jnp.float32)

        def step(hidden, inputs):
            hidden = jax.nn.sigmoid(
                matmul(p.w_ih, inputs) + matmul(p.w_hh, hidden) + p.b_h
            )
            motors = jax.nn.sigmoid(
                matmul(p.w_ho, hidden) + matmul(p.w_io, inputs) + p.b_o
            )
            return hidden, 2.0 * motors - 1.0, jnp.concatenate([hidden, motors])

        return Policy(init, step)

    def network_size(self, genome: jax.Array, params: ForagingParams) -> jax.Array:
        """Evolvable weights (biases excluded) with ``|w| > active_threshold``."""
        p = self.genome_map.decode(genome)
        names = ("w_ih", "w_ho") + (("w_hh", "w_io") if self.recurrent else ())
        return sum(
            jnp.sum(jnp.abs(getattr(p, n)) > params.active_threshold) for n in names
        ).astype(jnp.float32)

    # ---------------------------------------------------------------- episodes
    def step_reward(self, command, obs, params: ForagingParams) -> dict:
        """The three terms of eq. 1 for one step (after the move, at ``obs``)."""
        ml = params.speed_norm * command[0]
        mr = params.speed_norm * command[1]
        signed = ml + mr
        speed = (
            jnp.abs(signed) if self.speed_term == "abs" else jnp.maximum(signed, 0.0)
        )
        inner = jnp.abs(ml - mr) if self.sqrt_term == "abs_diff" else jnp.abs(signed)
        max_ir = jnp.max(obs.ir)
        max_light = jnp.max(obs.light)
        on_food = jnp.any(obs.ground < params.food_threshold).astype(jnp.float32)
        return {
            "motion": speed * (1.0 - jnp.sqrt(inner)) * (1.0 - max_ir),
            "light": -params.light_weight * max_light,
            "food": params.food_weight * on_food,
            "max_ir": max_ir,
            "max_light": max_light,
            "on_food": on_food,
        }

    def episode(
        self, key: jax.Array, policy: Policy, params: ForagingParams
    ) -> dict[str, jax.Array]:
        """One trial of ``n_steps`` with any policy; per-step records (leading axis T).

        Records: ``pose`` (T, 3), ``inputs`` (T, 14) the policy saw (8 IR, 4 light,
        2 ground), ``command`` (T, 2), ``activations`` (T, 6), ``collided``,
        ``max_ir``, ``max_light``, ``on_food``, the terms ``motion`` / ``light`` /
        ``food`` and their sum ``reward`` (T,).
        """
        world, env = self.world, params.env
        k_reset, k_obs, k_net, k_steps = jax.random.split(key, 4)
        wstate = world.reset(k_reset, env)
        obs = world.observe(k_obs, wstate, env)

        def inputs_of(obs):
            return jnp.concatenate([obs.ir, obs.light, obs.ground])

        def body(carry, k):
            wstate, pstate, inputs = carry
            pstate, command, activations = policy.step(pstate, inputs)
            command = jnp.clip(jnp.nan_to_num(command), -1.0, 1.0)
            wstate, obs, info = world.step(k, wstate, command, env)
            # A blocked body does not turn its wheels: no speed in a collision step.
            achieved = jnp.where(info.collided, 0.0, command)
            terms = self.step_reward(achieved, obs, params)
            record = {
                "pose": info.pose,
                "inputs": inputs,
                "command": command,
                "activations": activations,
                "collided": info.collided,
                **terms,
                "reward": terms["motion"] + terms["light"] + terms["food"],
            }
            return (wstate, pstate, inputs_of(obs)), record

        carry = (wstate, policy.init(k_net), inputs_of(obs))
        _, records = jax.lax.scan(body, carry, jax.random.split(k_steps, self.n_steps))
        return records

    def trials(
        self, key: jax.Array, policy: Policy, params: ForagingParams, n_trials: int
    ) -> dict[str, jax.Array]:
        """``n_trials`` episodes from ``split(key, n_trials)`` (leading axis trials)."""
        keys = jax.random.split(key, n_trials)
        return jax.vmap(lambda k: self.episode(k, policy, params))(keys)

    def evaluate(self, key, genome, params) -> EvalResult:
        rec = self.trials(key, self.policy(genome), params, self.n_trials)
        terms = {
            k: jnp.mean(jnp.sum(rec[k], axis=-1)) for k in ("motion", "light", "food")
        }
        fitness = terms["motion"] + terms["light"] + terms["food"]
        near_light = (rec["max_light"] > LIGHT_THRESHOLD).astype(jnp.float32)
        return EvalResult(
            fitness=jnp.where(jnp.isfinite(fitness), fitness, -jnp.inf),
            terms=terms,
            network_size=self.network_size(genome, params),
            descriptor=jnp.stack([jnp.mean(rec["on_food"]), jnp.mean(near_light)]),
            objectives=self.objectives(terms),
        )

    def objectives(self, terms) -> jax.Array | None:
        """Separate objectives (None: single-objective; ``foraging-mo`` sets them)."""
        del terms
        return None

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        """The first trial of an evaluation with this key (same start pose)."""
        k_trial = jax.random.split(key, self.n_trials)[0]
        return self.episode(k_trial, self.policy(genome), params)

    def render_replay(self, rollout, path, params) -> None:
        reward = float(np.sum(np.asarray(rollout["reward"])))
        food = int(np.sum(np.asarray(rollout["on_food"])))
        hits = int(np.sum(np.asarray(rollout["collided"])))
        title = (
            f"{self.name}: f = {reward:.1f}, {food} steps on food, {hits} collisions"
        )
        draw_replay(
            jax.tree_util.tree_map(np.asarray, params.env.arena),
            rollout,
            path,
            radius=float(np.asarray(params.env.robot.radius)),
            title=title,
        )

    # ------------------------------------------------------- per-generation test
    def behaviour(
        self, records: Mapping[str, jax.Array], params: ForagingParams
    ) -> BehaviourStats:
        """Behaviour numbers of one trial's records (jit / vmap over trials)."""
        max_step = params.env.robot.max_speed * params.env.robot.dt
        max_turn = 2.0 * max_step / params.env.robot.wheel_base
        return behaviour_stats(
            records["pose"],
            records["collided"],
            params.env.arena.bounds,
            max_step=max_step,
            max_turn=max_turn,
            on_food=records["on_food"],
            light=records["max_light"],
            light_threshold=LIGHT_THRESHOLD,
        )


LIGHT_THRESHOLD = 0.3  # highest light reading counted as "near a light"


@dataclasses.dataclass(frozen=True)
class ForagingFeedforward(Foraging):
    """Controller (a): feed-forward 14-4-2."""

    recurrent: bool = False

    name = "foraging-feedforward"
    description = (
        "paper 001 foraging, e-puck: food zones, poisonous lights; feed-forward 14-4-2"
    )


@dataclasses.dataclass(frozen=True)
class ForagingRecurrent(Foraging):
    """Controller (b): hidden recurrence and direct input -> motor links."""

    recurrent: bool = True

    name = "foraging-recurrent"
    description = (
        "paper 001 foraging, e-puck: food zones, poisonous lights; 14-4-2 with "
        "recurrent hidden layer and input-motor links"
    )


def generation_test(
    task: Foraging,
    key: jax.Array,
    best: jax.Array,
    population: jax.Array,
    params: ForagingParams,
    *,
    n_trials: int = 5,
    n_random: int = 5,
) -> dict[str, Any]:
    """Paper 001's per-generation test: the best genome (D,) and ``n_random`` random
    members of ``population`` (P, D), ``n_trials`` trials each (jit-able).

    Returns:
        ``best_fitness`` (n_trials,), ``best_stats`` (BehaviourStats, n_trials),
        ``random_fitness`` (n_random, n_trials), ``random_stats`` (n_random, n_trials).
    """
    if not 1 <= n_random <= population.shape[0]:
        raise ValueError(
            f"n_random={n_random} must be in 1..{population.shape[0]} (the population)"
        )
    k_pick, k_run = jax.random.split(key)
    pick = jax.random.choice(k_pick, population.shape[0], (n_random,), replace=False)
    genomes = jnp.concatenate([best[None], population[pick]])

    def run(k, genome):
        rec = task.trials(k, task.policy(genome), params, n_trials)
        stats = jax.vmap(lambda r: task.behaviour(r, params))(rec)
        return jnp.sum(rec["reward"], axis=-1), stats

    keys = jax.random.split(k_run, genomes.shape[0])
    fitness, stats = jax.vmap(run)(keys, genomes)
    return {
        "best_fitness": fitness[0],
        "best_stats": jax.tree_util.tree_map(lambda x: x[0], stats),
        "random_fitness": fitness[1:],
        "random_stats": jax.tree_util.tree_map(lambda x: x[1:], stats),
    }


class GenerationTest:
    """Runner callback: ``generation_test`` after every chunk (use ``chunk=1``).

    Reads the GA state after each generation's ``tell``: its ``population`` is the
    next generation, whose first member is the elite, i.e. the best individual of the
    generation just evaluated (the GA's ``n_elites >= 1``, as the foraging tasks set);
    the random individuals are drawn from the other members. Tested for every sweep
    point and replication; rows accumulate in ``self.rows`` and, with a run directory,
    in ``generation_test.jsonl`` there.

    ``params``: the task params the test runs with, one for every sweep point, or
    ``point_params``: params stacked over the run's sweep points (leading axis S, as
    the runner's ``Plan.task_params``), so that a run evolved with ``--set`` or
    ``--sweep`` values (a light range, sensor noise) is tested under the same values.
    """

    def __init__(
        self,
        task: Foraging,
        params: ForagingParams | None = None,
        *,
        point_params: ForagingParams | None = None,
        seed: int = 0,
        n_trials: int = 5,
        n_random: int = 5,
        thresholds: Thresholds = DEFAULT_THRESHOLDS,
    ):
        if params is not None and point_params is not None:
            raise ValueError("GenerationTest: give params or point_params, not both")
        self.task = task
        self.params = task.default_params() if params is None else params
        self.point_params = point_params
        self.seed = seed
        self.thresholds = thresholds
        self.rows: list[dict[str, Any]] = []

        def one(key, best, population, run_params):
            return generation_test(
                task,
                key,
                best,
                population,
                run_params,
                n_trials=n_trials,
                n_random=n_random,
            )

        per_point = 0 if point_params is not None else None
        self._run = jax.jit(
            jax.vmap(jax.vmap(one, (0, 0, 0, None)), (0, 0, 0, per_point))
        )

    def test(self, generation: int, states: Any) -> dict[str, Any]:
        """``generation_test`` of every (sweep point, replication) of GA states
        (S, R, ...): the elite ``population[0]`` and random others; the keys depend
        only on ``seed`` and ``generation``."""
        population = getattr(states, "population", None)
        if population is None:
            raise ValueError(
                "GenerationTest needs strategy states with a population (strategy ga); "
                f"got {type(states).__name__}"
            )
        best, population = population[:, :, 0], population[:, :, 1:]
        n_points, n_seeds = best.shape[:2]
        base = jax.random.fold_in(jax.random.key(self.seed), generation)
        keys = jax.random.split(base, n_points * n_seeds).reshape(n_points, n_seeds)
        if self.point_params is not None:
            stacked = jax.tree_util.tree_leaves(self.point_params)[0].shape[0]
            if stacked != n_points:
                raise ValueError(
                    f"GenerationTest: point_params hold {stacked} sweep points, the "
                    f"states {n_points}"
                )
        run_params = self.params if self.point_params is None else self.point_params
        return jax.device_get(self._run(keys, best, population, run_params))

    def __call__(self, info: Any) -> None:
        generation = info.generation - 1
        result = self.test(generation, info.states)
        n_points, n_seeds = np.shape(result["best_fitness"])[:2]
        new_rows = []
        for s in range(n_points):
            for r in range(n_seeds):
                pick = lambda x, s=s, r=r: np.asarray(x)[s, r]  # noqa: E731
                stats = jax.tree_util.tree_map(pick, result["best_stats"])
                new_rows.append(
                    {
                        "generation": generation,
                        "sweep_point": s,
                        "replication": r,
                        **summarize(stats, self.thresholds),
                        "best_test_mean": float(np.mean(pick(result["best_fitness"]))),
                        "random_test_mean": float(
                            np.mean(pick(result["random_fitness"]))
                        ),
                    }
                )
        self.rows.extend(new_rows)
        if info.run_dir is not None:
            with open(Path(info.run_dir) / "generation_test.jsonl", "a") as fh:
                fh.writelines(json.dumps(row) + "\n" for row in new_rows)

    def table(self, replication: int = 0, sweep_point: int = 0) -> str:
        """Paper table 1/2 of one replication, with the test fitness means."""
        rows = [
            r
            for r in self.rows
            if r["replication"] == replication and r["sweep_point"] == sweep_point
        ]
        return behaviour_table(rows, extra=["best_test_mean", "random_test_mean"])

    def summary_table(self, sweep_point: int = 0) -> str:
        """Paper table 1/2 over all replications: per generation the most common
        movement (paper words), for each criterion how many replications answer
        ``Yes`` (``Sometimes`` in parentheses), and the mean test fitness."""
        rows = []
        for generation in sorted({r["generation"] for r in self.rows}):
            group = [
                r
                for r in self.rows
                if r["generation"] == generation and r["sweep_point"] == sweep_point
            ]
            words = Counter(PAPER_WORDS[r["movement"]] for r in group)
            row = {"generation": generation, "movement": words.most_common(1)[0][0]}
            for key in ("avoiding_collisions", "finding_food", "avoiding_lights"):
                yes = sum(r[key] == "Yes" for r in group)
                sometimes = sum(r[key] == "Sometimes" for r in group)
                row[key] = f"{yes}/{len(group)} ({sometimes})"
            for key in ("best_test_mean", "random_test_mean"):
                row[key] = float(np.mean([r[key] for r in group]))
            rows.append(row)
        return behaviour_table(
            rows, paper_words=False, extra=["best_test_mean", "random_test_mean"]
        )


@dataclasses.dataclass(frozen=True)
class ForagingMO(ForagingFeedforward):
    """Multi-objective foraging: motion, light avoidance and food as 3 objectives."""

    name = "foraging-mo"
    description = (
        "paper 001 foraging, feed-forward 14-4-2, its three terms (speed, light "
        "avoidance, food) as separate objectives (NSGA-II)"
    )
    strategy = "nsga2"
    strategy_options = {}
    strategy_params = {}
    quick = {"generations": 15, "pop_size": 40, "n_steps": 200, "n_trials": 1}

    @property
    def objective_reference(self) -> tuple[float, float, float]:
        """Hypervolume reference below every objective's range: motion >= 0,
        light >= -0.5 per step, food >= 0."""
        return (-1.0, -0.5 * self.n_steps - 1.0, -1.0)

    def objectives(self, terms) -> jax.Array:
        return jnp.stack([terms["motion"], terms["light"], terms["food"]])


FORAGING_FEEDFORWARD = ForagingFeedforward()
FORAGING_RECURRENT = ForagingRecurrent()
FORAGING_MO = ForagingMO()
if (
    __name__ != "__main__"
):  # ``python -m jaxevo_tasks.foraging`` registers the package's copy
    register(FORAGING_FEEDFORWARD)
    register(FORAGING_RECURRENT)
    register(FORAGING_MO)


# ------------------------------------------------------------- reproduction script


def reproduce(
    names: Sequence[str] = ("foraging-recurrent", "foraging-feedforward"),
    *,
    seeds: int = 10,
    quick: bool = False,
    generations: int | None = None,
    pop_size: int | None = None,
    img_dir: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Evolve each task with ``seeds`` replications in one call, with the
    per-generation test; returns per task the metrics, the test rows and the wall time
    (and writes ``paper001_fitness.png`` and a replay of each task's final elite,
    replication 0, ``paper001_<task>.png``, ``_quick`` with ``quick``, into
    ``img_dir`` if given)."""
    from jaxevo.runner import evolve
    from jaxevo.tasks import get

    out = {}
    for name in names:
        task = get(name)
        run_task = task.quick_task() if quick else task
        tester = GenerationTest(run_task)
        result = evolve(
            task,
            seeds=seeds,
            quick=quick,
            generations=generations,
            pop_size=pop_size,
            chunk=1,
            callbacks=[tester],
            progress=progress,
        )
        out[name] = {"result": result, "test": tester}
        if img_dir is not None:
            elite = np.asarray(result.states.population)[0, 0, 0]
            suffix = "_quick" if quick else ""
            rollout = jax.device_get(
                jax.jit(run_task.rollout)(jax.random.key(0), elite, tester.params)
            )
            run_task.render_replay(
                rollout, Path(img_dir) / f"paper001_{name}{suffix}.png", tester.params
            )
    if img_dir is not None:
        suffix = "_quick" if quick else ""
        plot_reproduction(out, Path(img_dir) / f"paper001_fitness{suffix}.png")
    return out


def plot_reproduction(runs: Mapping[str, Any], path: str | Path) -> None:
    """Best-of-generation fitness, mean and min-max over replications, per task."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 3.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, run in runs.items():
        best = np.asarray(run["result"].metrics["best"])[:, 0, :]
        mean = np.asarray(run["result"].metrics["mean"])[:, 0, :]
        g = np.arange(best.shape[0])
        (line,) = ax.plot(g, best.mean(-1), label=f"{name} best")
        ax.fill_between(
            g, best.min(-1), best.max(-1), alpha=0.2, color=line.get_color()
        )
        ax.plot(g, mean.mean(-1), "--", color=line.get_color(), label=f"{name} mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (eq. 1)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m jaxevo_tasks.foraging [--quick] [--seeds R]``: the paper-001 reproduction."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--generations", type=int)
    parser.add_argument("--pop", type=int)
    parser.add_argument(
        "--img-dir", help="write paper001_fitness[_quick].png into this folder"
    )
    args = parser.parse_args(argv)
    runs = reproduce(
        seeds=args.seeds,
        quick=args.quick,
        generations=args.generations,
        pop_size=args.pop,
        img_dir=args.img_dir,
        progress=True,
    )
    for name, run in runs.items():
        best = np.asarray(run["result"].metrics["best"])[:, 0, :]
        print(
            f"## {name}: {best.shape[1]} replications, wall {run['result'].wall_s:.1f} s"
        )
        print("best fitness per generation, mean +- std over replications:")
        print(
            " ".join(
                f"{m:.1f}+-{s:.1f}"
                for m, s in zip(best.mean(-1), best.std(-1), strict=True)
            )
        )
        print("behaviour over replications (Yes count, Sometimes in parentheses):")
        print(run["test"].summary_table())
        print("replication 0:")
        print(run["test"].table(replication=0))


if __name__ == "__main__":
    import jaxevo_tasks.foraging

    jaxevo_tasks.foraging.main()
