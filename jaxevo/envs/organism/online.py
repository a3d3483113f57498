"""Faithful online evolution of an organism: evaluations follow each other, no reset.

Paper 003 (the SNN-CPG organisms thesis, section 4.3.3, tables 4.4-4.13,
experiment D3): every module runs individual ``j`` of its own population for one evaluation (800
ticks for the snake, 1000 for the others), then the evolutionary engine "changes the
individual on each robot of the organism" and the next evaluation starts *where the
organism is*, with the body's pose, velocities and neighbour messages carried over
(figure 4.17: "at step 224800 the evolutionary engine changes the individual"). After
the ``pop_size`` slots of a generation the fitness of every slot is told to the
strategy. A new individual's network starts from its initial state.

One ``lax.scan`` over generations, and inside it one over the slots, carries the MJX
state, so a whole run is one compiled program (``vmap`` it over replications). The
strategy is any object with the jaxevo ask/tell contract, passed in (this layer does
not import ``jaxevo.strategies``): a ``per-module`` strategy gets the per-module
fitness (pop_size, n_modules), any other strategy (centralised mode: one genome for
the whole organism) the organism's.

Fitness of a slot: ``jaxevo.envs.organism.fitness.locomotion_fitness`` of the centre's
path *during that slot* (STRAIGHTON: ``10 * max(0, x_end - x_start)`` of the slot).
Disruption: from generation ``undock_generation`` on (never if negative) the breakable
docks are open and each module is credited its own part's fitness (with
``own_credit``, every module is credited the fitness of its own position during the
slot, docked or not). Diverging physics:
the slot's fitness is NaN (the worst) and the organism is put back at the reset pose
(docks as the schedule says), so one bad controller never poisons the rest of the run.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.envs.organism.control import ModuleController, run_frames, set_docked
from jaxevo.envs.organism.env import OrganismEnv, OrganismParams
from jaxevo.envs.organism.fitness import FITNESS, locomotion_fitness
from jaxevo.types import PRNGKey, PyTree

RECORD_KEYS = ("com_xy", "part_com_xy", "module_xy", "commands", "hinge", "qpos")
DEFAULT_CONTROLLER = ModuleController()


def _where(cond: jax.Array, a: PyTree, b: PyTree) -> PyTree:
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


@functools.partial(
    jax.jit,
    static_argnames=(
        "strategy",
        "decode",
        "env",
        "n_generations",
        "steps",
        "controller",
        "record_frames",
        "own_credit",
    ),
)
def online_evolution(
    key: PRNGKey,
    strategy: Any,
    strategy_state: PyTree,
    decode: Callable[[jax.Array], PyTree],
    env: OrganismEnv,
    env_params: OrganismParams,
    weights: Mapping[str, jax.Array],
    n_generations: int,
    steps: int,
    controller: ModuleController = DEFAULT_CONTROLLER,
    undock_generation: Any = -1,
    record_frames: bool = True,
    own_credit: bool = False,
) -> tuple[PyTree, Any, dict[str, jax.Array]]:
    """Run ``n_generations`` of online evolution from a fresh organism.

    Args:
      key: split into the reset key and one key per generation (``fold_in``).
      strategy: static ask/tell strategy over organism genomes (``pop_size`` slots).
      strategy_state: its initial state.
      decode: static ``genome (D,) -> per-module net params`` (leading n_modules axis).
      env, env_params: the organism.
      weights: fitness name -> weight (see ``locomotion_fitness``).
      n_generations: generations to run.
      steps: network ticks per evaluation (a multiple of ``controller.window``).
      controller: the module controller.
      undock_generation: (traced) int, first undocked generation (< 0: never).
      record_frames: also return the per-frame trajectories (``RECORD_KEYS``) of every
        slot; False keeps only the per-slot numbers (less memory for big batches).
      own_credit: credit each module with the fitness of its own position during the
        slot instead of its part's (``locomotion_fitness``'s ``module_xy``).

    Returns:
      (strategy_state, env_state, records) with records stacked over generations:
      ``fitness`` (G, P), ``module_fitness`` (G, P, n_modules), ``part_fitness``
      (G, P, n_parts) (each part's centre, docked or not), ``terms`` name -> (G, P),
      ``best_so_far`` (G,), ``undocked`` (G,), ``start_xy`` / ``end_xy`` (G, P, 2) and,
      with ``record_frames``, ``com_xy`` (G, P, F, 2), ``part_com_xy`` (G, P, F,
      n_parts, 2), ``commands`` / ``hinge`` (G, P, F, n_modules), ``qpos`` (G, P, F, nq)
      where F = steps // window.
    """
    if steps % controller.window or steps < controller.window:
        raise ValueError(
            f"steps ({steps}) must be a positive multiple of the window "
            f"({controller.window} ticks per frame)."
        )
    if n_generations < 1:
        raise ValueError(f"n_generations must be >= 1, got {n_generations}.")
    n_frames = steps // controller.window
    n_modules = env.n_modules
    part_of = env.morphology.part_of
    per_module = hasattr(strategy, "module_credit")
    undock_generation = jnp.asarray(undock_generation, jnp.int32)
    k_reset, k_run = jax.random.split(key)
    state0 = env.reset(k_reset, env_params)

    def slot(carry, xs):
        env_state, undocked = carry
        k, params = xs
        k_net, k_frames, k_reset = jax.random.split(k, 3)
        net_state = jax.vmap(controller.net.init)(
            params, jax.random.split(k_net, n_modules)
        )
        start = env.com_xy(env_state)
        start_parts = env.part_com_xy(env_state)
        start_modules = env.module_xy(env_state)
        env_state, _, traj = run_frames(
            k_frames,
            params,
            env,
            env_params,
            env_state,
            net_state,
            n_frames,
            controller,
        )
        finite = jnp.all(traj["finite"])
        com = jnp.concatenate([start[None], traj["com_xy"]])
        parts = jnp.concatenate([start_parts[None], traj["part_com_xy"]])
        own = jnp.concatenate([start_modules[None], traj["module_xy"]])
        fitness, modules, terms = locomotion_fitness(
            com, parts, part_of, weights, undocked, finite, own if own_credit else None
        )
        fresh = set_docked(env, env.reset(k_reset, env_params), ~undocked)
        env_state = _where(finite, env_state, fresh)
        per_part = jnp.moveaxis(parts, 1, 0)  # (n_parts, F + 1, 2)
        part_fitness = sum(
            w * jax.vmap(FITNESS[n])(per_part) for n, w in weights.items()
        )
        record = {
            "fitness": fitness,
            "module_fitness": modules,
            "part_fitness": jnp.where(finite, part_fitness, jnp.nan),
            "terms": terms,
            "start_xy": start,
            "end_xy": com[-1],
        }
        if record_frames:
            record.update({name: traj[name] for name in RECORD_KEYS})
        return (env_state, undocked), record

    def generation(carry, g):
        s_state, env_state = carry
        k_ask, k_slots = jax.random.split(jax.random.fold_in(k_run, g))
        genomes, s_state = strategy.ask(k_ask, s_state)
        params = jax.vmap(decode)(genomes)
        undocked = (undock_generation >= 0) & (g >= undock_generation)
        env_state = set_docked(env, env_state, ~undocked)
        keys = jax.random.split(k_slots, genomes.shape[0])
        (env_state, _), rec = jax.lax.scan(slot, (env_state, undocked), (keys, params))
        told = rec["module_fitness"] if per_module else rec["fitness"]
        s_state, metrics = strategy.tell(s_state, genomes, told)
        rec["best_so_far"] = metrics["best_so_far"]
        rec["undocked"] = undocked
        return (s_state, env_state), rec

    (strategy_state, env_state), records = jax.lax.scan(
        generation,
        (strategy_state, state0),
        jnp.arange(n_generations, dtype=jnp.int32),
    )
    return strategy_state, env_state, records
