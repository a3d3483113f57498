"""Locomotion of MJX robot organisms with per-module populations (paper 003, D3).

Paper: the SNN-CPG organisms thesis, section 4.3 (tables 4.3-4.13), experiment
D3. Tasks ``organism-snake`` (5 modules, 800 ticks per evaluation), ``organism-
quadruped`` (7, 1000), ``organism-random`` (the thesis' 7-module random organism of
table 4.9, 1000; ``organism="random-tree"`` draws a random tree from ``seed``) and
``organism-disrupted`` (5 modules, 1000 ticks; undocks into parts of 3 and 2 at
``task.undock_generation``, 10 by default, of 20 generations). Every module runs its
own spiking network (``jaxevo.envs.organism.ModuleController``: 5 inputs = the four
neighbours' last commands and the tonic drive 50, 3 output neurons decoded every 10
ticks through table f) and keeps its own population of 10 (strategy ``per-module``).

Genome of one organism = the concatenation of its module genomes (module 0 first):

- ``encoding="fixed"`` (default): the 3-neuron Izhikevich net of every module, all of
  a, b, c, d, w (3 x 3) and w_in (3 x 5) as genes in [-1, 1], mapped linearly onto the
  net's ranges (36 genes per module); per-module base strategy: the GA with the paper's
  ELITISM (best 20 % copied over the worst, then everyone mutated; mutation probability
  0.3 per gene, sigma 0.1), no crossover. *(reconstructed: the paper evolves each
  module's topology with EANT, alternating exploitation steps of parametric mutation
  with structural mutations; this default evolves the weights and neuron parameters of
  a fixed 3-neuron net only, with no exploitation schedule, and sigma 0.1 is our
  choice; ``encoding="graph"`` is the paper's scheme.)* Any vector strategy evolves the same genome
  as one organism (centralised mode: ``--strategy cmaes``, ``ga``, ...).
- ``encoding="graph"``: padded masked graphs (``max_nodes`` slots) evolved by EANT
  per module (the paper's engine: 10 exploitation steps, ELITISM 20 %, 5 initial
  structural mutations, mutation probability 0.3, new-neuron-to-link ratio 0.5).

Fitness: STRAIGHTON (``10 * max(0, x_end - x_start)`` of the organism's centre, the
paper's) by default, or DISTANCE (path length), chosen by ``fitness=`` and stored as
the sweepable weights ``task.weights.STRAIGHTON`` / ``task.weights.DISTANCE``; both
terms are logged (``term_STRAIGHTON``, ``term_DISTANCE``), and per part for the
disrupted organism (``term_part0``, ``term_part1``). Credit (``credit``): ``"own"``
(default, the thesis': "the implemented fitness function acts only on the individual
element; each element benefits from the progress of the whole organism") gives each
module's population the fitness of that module's own position (its hinge);
``"part"`` gives every module the organism's fitness, its part's once undocked. The
logged fitness is the mean over the modules.

Modes:

- batched (what ``jaxevo run`` does): every organism of a generation is evaluated from
  reset in parallel. The runner passes the generation through ``Task.at_generation``,
  so the disrupted organism undocks at ``task.undock_generation``; the per-module
  strategy reads each module's credit (``module_fitness`` of the ``EvalResult``);
  ``task.undocked=true`` evaluates the parts apart from the start.
- online (``run_online``, the paper's): the evaluations of a generation follow each
  other on one organism that is never reset (``jaxevo.envs.organism.online``);
  ``run_batched`` is the same driver with every evaluation from reset. Both honour
  ``task.undock_generation`` and ``credit``.

Plots (``plot_run`` and the replay hook): tracking (x-y of the centre over the whole
run), commanded vs actual joint angles per module of the best gait, fitness per
generation per module, and a video of the best gait through MuJoCo's renderer
(``MUJOCO_GL=egl`` or ``osmesa`` on a headless machine; without OpenGL the plots are
still written and one line says why the video is missing).
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo import strategies
from jaxevo.envs.organism import (
    FITNESS,
    ORGANISMS,
    ModuleController,
    OrganismParams,
    evaluate_organism,
    locomotion_fitness,
    make,
    online_evolution,
    preset_morphology,
)
from jaxevo.genome import (
    GraphSpec,
    RealEncoding,
    graph_vector_size,
    n_connections,
    output_indices,
    to_izhikevich,
    vector_to_graph,
)
from jaxevo.nets import Izhikevich
from jaxevo.tasks import EvalResult, Task, check_int_fields, register
from jaxevo.types import PRNGKey

ENCODINGS = ("fixed", "graph")
MODES = ("batched", "online")
CREDITS = ("own", "part")
N_INPUTS = 5


@struct.dataclass
class OrganismTaskParams:
    """Sweepable numbers: physics, fitness weights, the disruption schedule.

    Attributes:
      env: ``OrganismParams`` (friction, servo gains, noise).
      weights: fitness name (``STRAIGHTON``, ``DISTANCE``) -> weight.
      undocked: batched evaluation with the breakable docks open from the start.
      undock_generation: first undocked generation of ``run_online`` /
        ``run_batched`` (< 0: never).
    """

    env: OrganismParams
    weights: dict[str, jax.Array]
    undocked: jax.Array
    undock_generation: jax.Array


@functools.cache
def _environment(organism: str, seed: int, n_substeps: int):
    """One compiled organism per (preset, seed, substeps): shared by equal tasks."""
    with jax.ensure_compile_time_eval():  # built eagerly even if first used in a trace
        env, _ = make(organism, seed=seed, n_substeps=n_substeps)
    return env


def _set_path(tree: Any, path: str, value: Any) -> Any:
    """``tree`` with the dataclass field at dotted ``path`` replaced by ``value``."""
    head, _, rest = path.partition(".")
    if not hasattr(tree, head):
        raise ValueError(f"strategy params have no field {path!r}")
    if rest:
        return tree.replace(**{head: _set_path(getattr(tree, head), rest, value)})
    old = getattr(tree, head)
    return tree.replace(**{head: jnp.asarray(value, jnp.asarray(old).dtype)})


@dataclasses.dataclass(frozen=True)
class OrganismTask(Task):
    """One organism preset; every field is static (shapes, lengths, choices)."""

    organism: str = "snake"
    steps: int = 800
    fitness: str = "STRAIGHTON"
    encoding: str = "fixed"
    n_neurons: int = 3
    max_nodes: int = 10
    clip_peak: bool = False
    n_substeps: int = 10
    seed: int = 0
    undock_generation: int = -1
    mode: str = "batched"
    credit: str = "own"

    name = "organism"
    description = "paper 003 D3: organism locomotion"
    strategy = "per-module"
    generations = 30
    pop_size = 10
    seeds = 1
    quick = {"generations": 3, "pop_size": 4, "steps": 200}

    def __post_init__(self) -> None:
        if self.organism not in ORGANISMS:
            raise ValueError(
                f"unknown organism {self.organism!r}; choose from {list(ORGANISMS)}"
            )
        if self.fitness not in FITNESS:
            raise ValueError(
                f"unknown fitness {self.fitness!r}; choose from {sorted(FITNESS)}"
            )
        if self.encoding not in ENCODINGS:
            raise ValueError(
                f"unknown encoding {self.encoding!r}; choose from {list(ENCODINGS)}"
            )
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; choose from {list(MODES)}")
        if self.credit not in CREDITS:
            raise ValueError(
                f"unknown credit {self.credit!r}; choose from {list(CREDITS)}"
            )
        check_int_fields(self, ("steps", "n_neurons", "n_substeps"))
        if self.steps % 10:
            raise ValueError(
                f"{self.name}: steps ({self.steps}) must be a multiple of 10 (ticks "
                "per control frame)"
            )
        if self.n_neurons < 3:
            raise ValueError(f"{self.name}: n_neurons must be >= 3 (3 output bits)")
        if self.max_nodes < N_INPUTS + 3:
            raise ValueError(f"{self.name}: max_nodes must be >= {N_INPUTS + 3}")

    # ------------------------------------------------------------ static parts
    @property
    def low(self) -> float | None:
        return -1.0 if self.encoding == "fixed" else None

    @property
    def high(self) -> float | None:
        return 1.0 if self.encoding == "fixed" else None

    @property
    def env(self):
        """The compiled organism (built on first use, shared by equal tasks)."""
        return _environment(self.organism, self.seed, self.n_substeps)

    @property
    def n_modules(self) -> int:
        """Modules of the organism (no MuJoCo needed)."""
        return preset_morphology(self.organism, self.seed).n_modules

    @property
    def graph_spec(self) -> GraphSpec:
        return GraphSpec(max_nodes=self.max_nodes, n_inputs=N_INPUTS, n_outputs=3)

    @property
    def controller(self) -> ModuleController:
        """The per-module controller (network spec, decoding)."""
        if self.encoding == "fixed":
            net = Izhikevich(
                n_neurons=self.n_neurons, n_inputs=N_INPUTS, clip_peak=self.clip_peak
            )
            return ModuleController(net=net)
        spec = self.graph_spec
        net, _ = to_izhikevich(spec, spec.empty())
        net = dataclasses.replace(net, clip_peak=self.clip_peak)
        idx = tuple(int(i) for i in output_indices(spec, "izhikevich"))
        return ModuleController(net=net, output_idx=idx)

    @functools.cached_property
    def encoding_map(self) -> RealEncoding:
        """Real encoding of one module's fixed net (genes of its ranges)."""
        return RealEncoding.from_net(self.controller.net)

    @property
    def module_genome_size(self) -> int:
        """Genes of one module."""
        if self.encoding == "fixed":
            return self.encoding_map.size
        return graph_vector_size(self.graph_spec)

    @property
    def genome_size(self) -> int:
        return self.n_modules * self.module_genome_size

    @property
    def strategy_options(self) -> dict[str, Any]:
        if self.encoding == "fixed":
            base, options = "ga", {"selection": "elitism", "crossover": "none"}
        else:
            base = "eant"
            options = {
                "max_nodes": self.max_nodes,
                "n_inputs": N_INPUTS,
                "n_outputs": 3,
                "selection": "elitism",
                "weight_low": -20.0,
                "weight_high": 20.0,
                "init_weight": 10.0,
                "izh_presets": True,
                "log_sizes": False,
            }
        return {"n_modules": self.n_modules, "base": base, "base_options": options}

    @property
    def strategy_params(self) -> dict[str, Any]:
        if self.encoding == "fixed":
            return {
                "base.elite_fraction": 0.2,
                "base.truncation_fraction": 1.0,  # unused by ELITISM; valid at any pop
                "base.mutation_rate": 0.3,
                "base.mutation_sigma": 0.1,
            }
        return {
            "base.elite_fraction": 0.2,
            "base.exploitation_steps": 10,
            "base.n_initial": 5,
            "base.rates.p_weight": 0.3,
            "base.rates.sigma_weight": 2.0,
            "base.rates.neuron_link_ratio": 0.5,
        }

    # ----------------------------------------------------------------- contract
    def default_params(self) -> OrganismTaskParams:
        env = self.env
        weights = {n: jnp.float32(1.0 if n == self.fitness else 0.0) for n in FITNESS}
        return OrganismTaskParams(
            env=env.default_params(),
            weights=weights,
            undocked=jnp.asarray(False),
            undock_generation=jnp.asarray(self.undock_generation, jnp.int32),
        )

    def validate_params(self, params: OrganismTaskParams) -> None:
        for name, w in params.weights.items():
            if not np.all(np.isfinite(np.asarray(w))):
                raise ValueError(f"task.weights.{name} must be a finite number")
        if float(np.min(params.env.friction)) <= 0:
            raise ValueError("env.friction must be > 0")

    def decode(self, genome: jax.Array) -> Any:
        """Organism genome (genome_size,) -> per-module net params (n_modules, ...)."""
        modules = jnp.reshape(genome, (self.n_modules, self.module_genome_size))
        if self.encoding == "fixed":
            enc = self.encoding_map
            genes = enc.low + 0.5 * (modules + 1.0) * (enc.high - enc.low)
            return jax.vmap(enc.decode)(genes)
        spec = self.graph_spec

        def one(vector):
            return to_izhikevich(spec, vector_to_graph(spec, vector))[1]

        return jax.vmap(one)(modules)

    def network_size(self, genome: jax.Array) -> jax.Array:
        """Connections of all module networks (graph: acting links)."""
        if self.encoding == "fixed":
            n = self.n_neurons
            return jnp.float32(self.n_modules * n * (n + N_INPUTS))
        modules = jnp.reshape(genome, (self.n_modules, self.module_genome_size))
        spec = self.graph_spec
        links = jax.vmap(lambda v: n_connections(vector_to_graph(spec, v)))(modules)
        return jnp.sum(links).astype(jnp.float32)

    def episode(self, key: PRNGKey, genome: jax.Array, params, undocked) -> tuple:
        """(fitness, module_fitness, terms, trajectory) of one evaluation from reset."""
        env = self.env
        _, traj = evaluate_organism(
            key,
            self.decode(genome),
            env,
            params.env,
            self.steps,
            self.controller,
            undocked,
        )
        finite = jnp.all(traj["finite"])
        fitness, modules, terms = locomotion_fitness(
            traj["com_xy"],
            traj["part_com_xy"],
            env.morphology.part_of,
            params.weights,
            undocked,
            finite,
            traj["module_xy"] if self.credit == "own" else None,
        )
        for p in range(env.n_parts if env.n_parts > 1 else 0):
            part = traj["part_com_xy"][:, p]
            value = sum(w * FITNESS[n](part) for n, w in params.weights.items())
            terms[f"part{p}"] = jnp.where(finite, value, jnp.nan).astype(jnp.float32)
        return fitness, modules, terms, traj

    def at_generation(self, params, generation):
        """Undocked from ``undock_generation`` on (the runner calls this every
        generation, so ``jaxevo run organism-disrupted`` undocks mid-run)."""
        due = (params.undock_generation >= 0) & (generation >= params.undock_generation)
        return params.replace(undocked=params.undocked | due)

    def evaluate(self, key, genome, params) -> EvalResult:
        """Fitness of one organism; an organism that can undock also gives each
        module's credit (its part's fitness once undocked), which the per-module
        strategy reads, so ``jaxevo run organism-disrupted`` credits parts as the
        paper does."""
        fitness, modules, terms, _ = self.episode(key, genome, params, params.undocked)
        return EvalResult(
            fitness=fitness,
            terms=terms,
            network_size=self.network_size(genome),
            module_fitness=modules
            if self.credit == "own" or self.env.n_parts > 1
            else None,
        )

    def rollout(self, key, genome, params) -> dict[str, jax.Array]:
        _, _, _, traj = self.episode(key, genome, params, params.undocked)
        return traj

    def render_replay(self, rollout, path, params) -> None:
        """PNG: tracking; GIF / MP4: video of the gait (MuJoCo), captioned with the
        step and the fitness so far. Either writes ``<stem>_joints.png`` beside it:
        the commanded (solid) and actual (dashed) hinge angle of every module."""
        from jaxevo.plot import organism as plot

        path = Path(path)
        env = self.env
        com = np.asarray(rollout["com_xy"])
        paths = [com]
        labels = ["organism"]
        if env.n_parts > 1:
            parts = np.asarray(rollout["part_com_xy"])
            paths += [parts[:, p] for p in range(env.n_parts)]
            labels += [f"part {p}" for p in range(env.n_parts)]
        joints = path.with_name(f"{path.stem}_joints.png")
        plot.joint_angles(
            rollout["commands"], rollout["hinge"], dt=env.control_dt, path=joints
        )
        if path.suffix.lower() in (".gif", ".mp4"):
            frames = len(rollout["qpos"])  # com_xy: the start, then one per frame
            com_so_far = [com[: min(k + 2, len(com))] for k in range(frames)]
            fitness = [
                sum(float(w) * float(FITNESS[n](c)) for n, w in params.weights.items())
                for c in com_so_far
            ]
            message = plot.try_render_video(
                env,
                rollout["qpos"],
                path,
                title=self.name,
                fitness=fitness,
                interpolate=3,
            )
            if message:
                warnings.warn(message, stacklevel=2)
                plot.tracking(paths, labels=labels, title=self.name).savefig(
                    path, format="png"
                )
            return
        plot.tracking(paths, labels=labels, title=self.name, path=path)

    # -------------------------------------------------------------- evolution
    def make_strategy(self, name: str | None = None, pop_size: int | None = None):
        """The task's strategy (``name`` other than the task's: centralised mode)."""
        name = name or self.strategy
        options = dict(self.strategy_options) if name == self.strategy else {}
        if self.low is not None:
            options.update(low=self.low, high=self.high)
        return strategies.make(
            name,
            pop_size=pop_size or self.pop_size,
            genome_size=self.genome_size,
            **options,
        )

    def strategy_defaults(self, strategy) -> Any:
        """The strategy's default params with the task's ``strategy_params``."""
        params = strategy.default_params()
        if isinstance(strategy, strategies.modules.PerModule):
            for path, value in self.strategy_params.items():
                params = _set_path(params, path, value)
        return params


def _evolve(
    key: PRNGKey,
    task: OrganismTask,
    generations: int | None,
    mode: str,
    *,
    strategy: Any = None,
    pop_size: int | None = None,
    params: OrganismTaskParams | None = None,
    strategy_params: Any = None,
    record_frames: bool = True,
) -> dict[str, Any]:
    generations = task.generations if generations is None else generations
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose from {list(MODES)}")
    if isinstance(strategy, str) or strategy is None:
        strategy = task.make_strategy(strategy, pop_size)
    if strategy.genome_size != task.genome_size:
        raise ValueError(
            f"strategy genome_size {strategy.genome_size} != task's {task.genome_size}"
        )
    params = task.default_params() if params is None else params
    task.validate_params(params)
    if strategy_params is None:
        strategy_params = task.strategy_defaults(strategy)
    k_init, k_run = jax.random.split(key)
    state = strategy.init(k_init, strategy_params)
    run = _online if mode == "online" else _batched
    state, records = run(
        k_run, task, strategy, state, params, generations, record_frames
    )
    return {"strategy": strategy, "state": state, "records": records, "mode": mode}


def _online(key, task, strategy, state, params, generations, record_frames):
    state, _, records = online_evolution(
        key,
        strategy,
        state,
        task.decode,
        task.env,
        params.env,
        params.weights,
        generations,
        task.steps,
        task.controller,
        params.undock_generation,
        record_frames,
        task.credit == "own",
    )
    return state, records


@functools.partial(jax.jit, static_argnums=(1, 2, 5, 6))
def _batched(key, task, strategy, state, params, generations, record_frames):
    per_module = hasattr(strategy, "module_credit")

    def generation(s_state, g):
        k_ask, k_eval = jax.random.split(jax.random.fold_in(key, g))
        genomes, s_state = strategy.ask(k_ask, s_state)
        undocked = (params.undock_generation >= 0) & (g >= params.undock_generation)
        keys = jax.random.split(k_eval, genomes.shape[0])
        fitness, modules, terms, traj = jax.vmap(
            lambda k, x: task.episode(k, x, params, undocked)
        )(keys, genomes)
        s_state, metrics = strategy.tell(
            s_state, genomes, modules if per_module else fitness
        )
        rec = {
            "fitness": fitness,
            "module_fitness": modules,
            "terms": terms,
            "start_xy": traj["com_xy"][:, 0],
            "end_xy": traj["com_xy"][:, -1],
            "best_so_far": metrics["best_so_far"],
            "undocked": undocked,
        }
        if record_frames:
            rec.update(
                {
                    "com_xy": traj["com_xy"][:, 1:],
                    "part_com_xy": traj["part_com_xy"][:, 1:],
                    "commands": traj["commands"],
                    "hinge": traj["hinge"],
                    "qpos": traj["qpos"],
                }
            )
        return s_state, rec

    return jax.lax.scan(generation, state, jnp.arange(generations, dtype=jnp.int32))


def run_online(
    key: PRNGKey,
    task: OrganismTask,
    generations: int | None = None,
    *,
    strategy: Any = None,
    pop_size: int | None = None,
    params: OrganismTaskParams | None = None,
    strategy_params: Any = None,
    record_frames: bool = True,
) -> dict[str, Any]:
    """The paper's online evolution: one organism, never reset, ``generations`` x pop.

    Args:
      key: PRNG key of the whole run.
      task: an organism task (e.g. ``jaxevo.tasks.get("organism-snake")``).
      generations: default the task's.
      strategy: a strategy name or object (default the task's per-module one; any
        other name is the centralised mode).
      pop_size: organisms per generation (= individuals per module).
      params: task params (default ``task.default_params()``).
      strategy_params: default the task's settings.
      record_frames: keep every frame's trajectories (see ``online_evolution``).

    Returns:
      dict with ``strategy``, final ``state``, ``records`` (see ``online_evolution``)
      and ``mode``.
    """
    return _evolve(
        key,
        task,
        generations,
        "online",
        strategy=strategy,
        pop_size=pop_size,
        params=params,
        strategy_params=strategy_params,
        record_frames=record_frames,
    )


def run_batched(
    key: PRNGKey, task: OrganismTask, generations: int | None = None, **options
) -> dict[str, Any]:
    """``run_online``'s driver (same keyword options, same records) with every
    evaluation from reset."""
    return _evolve(key, task, generations, "batched", **options)


def run_mode(key: PRNGKey, task: OrganismTask, generations: int | None = None, **kw):
    """``run_online`` or ``run_batched`` as ``task.mode`` says."""
    runner = run_online if task.mode == "online" else run_batched
    return runner(key, task, generations, **kw)


ONLINE_RECORDS = "online_records.npz"
# What a run directory of online replications keeps per slot (qpos is left out: at
# 7 modules it is ~30 MB per run and the analysis needs the hinges only).
ONLINE_KEEP = (
    "fitness",
    "module_fitness",
    "part_fitness",
    "terms",
    "best_so_far",
    "undocked",
    "com_xy",
    "part_com_xy",
    "commands",
    "hinge",
)


def run_online_replications(
    seeds: Any,
    task: OrganismTask,
    generations: int | None = None,
    *,
    pop_size: int | None = None,
    strategy_params: Any = None,
    params: OrganismTaskParams | None = None,
) -> dict[str, np.ndarray]:
    """``run_online`` of every seed (``jax.random.key(seed)``) in one compiled
    program, ``vmap``-ed over the replications; replication ``r`` equals
    ``run_online(jax.random.key(seeds[r]), task, ...)``.

    Returns:
      the ``ONLINE_KEEP`` records with a leading replication axis (R, G, ...), the
      ``terms`` flattened as ``term_<name>``.
    """
    generations = task.generations if generations is None else generations
    strategy = task.make_strategy(None, pop_size)
    params = task.default_params() if params is None else params
    task.validate_params(params)
    if strategy_params is None:
        strategy_params = task.strategy_defaults(strategy)

    def one(key):
        k_init, k_run = jax.random.split(key)
        state = strategy.init(k_init, strategy_params)
        _, records = _online(k_run, task, strategy, state, params, generations, True)
        return {name: records[name] for name in ONLINE_KEEP}

    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds, jnp.uint32))
    records = jax.device_get(jax.jit(jax.vmap(one))(keys))
    terms = records.pop("terms")
    return {**records, **{f"term_{name}": value for name, value in terms.items()}}


def write_online_run(
    path: str | Path,
    task: OrganismTask,
    seeds: Any,
    generations: int,
    *,
    pop_size: int | None = None,
    strategy_params: Mapping[str, Any] | None = None,
) -> dict[str, np.ndarray]:
    """Run online replications and write them as a run directory.

    ``config.json`` / ``summary.json`` / ``metrics.csv`` as the runner writes them
    (metrics per generation and replication: ``best``, ``mean``, ``best_so_far``,
    ``module<m>_best``, the best credit of module m: its own position's fitness, or
    with ``credit="part"`` its part's once undocked, and ``part<p>_best``, the best
    fitness of part p's centre) and ``online_records.npz`` (``ONLINE_KEEP``, leading axis R).

    Args:
      strategy_params: dotted paths into the task's strategy params (e.g.
        ``{"base.exploitation_steps": 5}``) on top of the task's defaults.
    """
    from jaxevo.runner import rundir

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in seeds]
    pop_size = pop_size or task.pop_size
    strategy = task.make_strategy(None, pop_size)
    s_params = task.strategy_defaults(strategy)
    for dotted, value in (strategy_params or {}).items():
        s_params = _set_path(s_params, dotted, value)
    records = run_online_replications(
        seeds, task, generations, pop_size=pop_size, strategy_params=s_params
    )
    fitness = np.asarray(records["fitness"], np.float64)  # (R, G, P)
    finite = np.where(np.isfinite(fitness), fitness, -np.inf)
    modules = np.asarray(records["module_fitness"], np.float64)  # (R, G, P, M)
    modules = np.where(np.isfinite(modules), modules, -np.inf)
    metrics = {
        "best": finite.max(-1),
        "mean": np.nanmean(np.where(np.isfinite(fitness), fitness, np.nan), -1),
        "best_so_far": np.asarray(records["best_so_far"], np.float64),
    }
    for m in range(modules.shape[-1]):
        metrics[f"module{m}_best"] = modules[..., m].max(-1)
    weights = task.default_params().weights
    whole = sum(
        float(w) * np.asarray(records[f"term_{n}"], np.float64)
        for n, w in weights.items()
    )
    metrics["organism_best"] = np.where(np.isfinite(whole), whole, -np.inf).max(-1)
    parts = np.asarray(records["part_fitness"], np.float64)  # (R, G, P, n_parts)
    parts = np.where(np.isfinite(parts), parts, -np.inf)
    for p in range(parts.shape[-1]):
        metrics[f"part{p}_best"] = parts[..., p].max(-1)
    names = list(metrics)
    # (R, G) -> (G, S=1, R), the runner's layout
    table = {k: np.moveaxis(v, 0, -1)[:, None, :] for k, v in metrics.items()}
    rundir.rewrite_metrics(path / rundir.METRICS, names, table)
    rundir.write_json(
        path / rundir.CONFIG,
        {
            "task": task.name,
            "task_fields": {"encoding": task.encoding, "organism": task.organism},
            "mode": "online",
            "generations": generations,
            "pop_size": pop_size,
            "seeds": seeds,
            "strategy": task.strategy,
            "strategy_params": {k: v for k, v in (strategy_params or {}).items()},
        },
    )
    rundir.write_json(path / rundir.SUMMARY, {"generations_done": generations})
    np.savez_compressed(path / ONLINE_RECORDS, **records)
    return records


def plot_run(
    task: OrganismTask, result: Mapping[str, Any], out_dir: str | Path
) -> dict:
    """Write tracking.png, joints.png, fitness_modules.png and best_gait.gif.

    Returns:
      name -> path written, plus ``video_error`` (one line) when MuJoCo could not
      render (the plots are written anyway).
    """
    from jaxevo.plot import organism as plot

    records = jax.device_get(result["records"])
    if "com_xy" not in records:
        raise ValueError("plot_run needs a run with record_frames=True")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = task.env
    fitness = np.asarray(records["fitness"], np.float64)
    g, p = np.unravel_index(
        np.argmax(np.where(np.isfinite(fitness), fitness, -np.inf)), fitness.shape
    )
    written: dict[str, Any] = {}
    if result["mode"] == "online":
        com = np.asarray(records["com_xy"]).reshape(-1, 2)
        paths = [com]
        labels = ["organism"]
        if env.n_parts > 1:
            parts = np.asarray(records["part_com_xy"])
            parts = parts.reshape(-1, *parts.shape[-2:])
            paths += [parts[:, k] for k in range(env.n_parts)]
            labels += [f"part {k}" for k in range(env.n_parts)]
        title = f"{task.name}: the whole online run"
    else:
        paths = [
            np.asarray(
                records["com_xy"][
                    gen,
                    np.argmax(
                        np.where(np.isfinite(fitness[gen]), fitness[gen], -np.inf)
                    ),
                ]
            )
            for gen in range(fitness.shape[0])
        ]
        labels = [f"gen {gen}" for gen in range(fitness.shape[0])]
        title = f"{task.name}: best organism of each generation"
    written["tracking"] = out / "tracking.png"
    plot.tracking(
        paths,
        labels=labels if len(paths) <= 12 else None,
        title=title,
        path=written["tracking"],
    )
    written["joints"] = out / "joints.png"
    plot.joint_angles(
        records["commands"][g, p],
        records["hinge"][g, p],
        dt=env.control_dt,
        path=written["joints"],
    )
    module_best = np.max(
        np.where(
            np.isfinite(records["module_fitness"]), records["module_fitness"], np.nan
        ),
        axis=1,
    )
    written["fitness_modules"] = out / "fitness_modules.png"
    plot.fitness_per_generation(
        module_best,
        labels=[f"module {m + 1}" for m in range(env.n_modules)],
        ylabel="best fitness credited",
        path=written["fitness_modules"],
    )
    video = out / "best_gait.gif"
    message = plot.try_render_video(env, records["qpos"][g, p], video)
    if message:
        written["video_error"] = message
    else:
        written["video"] = video
    return written


def _task(organism: str, steps: int, description: str, **fields: Any) -> OrganismTask:
    generations = 20 if organism == "disrupted" else 30
    attrs = {
        "name": f"organism-{organism}",
        "description": description,
        "generations": generations,
        "__module__": __name__,
        "__qualname__": f"Organism{organism.capitalize()}",
    }
    cls = type(f"Organism{organism.capitalize()}", (OrganismTask,), attrs)
    return dataclasses.dataclass(frozen=True)(cls)(
        organism=organism, steps=steps, **fields
    )


ORGANISM_SNAKE = register(
    _task("snake", 800, "paper 003 D3: 5-module snake, per-module SNN populations")
)
ORGANISM_QUADRUPED = register(
    _task("quadruped", 1000, "paper 003 D3: 7-module quadruped, per-module SNNs")
)
ORGANISM_RANDOM = register(
    _task(
        "random",
        1000,
        "paper 003 D3: the thesis' 7-module random organism, per-module SNNs",
    )
)
ORGANISM_DISRUPTED = register(
    _task(
        "disrupted",
        1000,
        "paper 003 D3: 5 modules undocking into 3 + 2 at undock_generation",
        undock_generation=10,
    )
)
