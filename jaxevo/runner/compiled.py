"""The compiled part of a run: chunks of generations in one ``lax.while_loop``,
replications and sweep points as vmapped axes, the population axis sharded over a
device ``Mesh`` (``NamedSharding``; one device works the same).

State layout: every strategy-state leaf has leading axes (S, R) = (sweep points,
replications). Generation ``g`` of replication ``r`` uses keys derived only from
``(seed_r, g)`` by ``fold_in``. Only the evaluation (the expensive, per-individual part)
is sharded along the population, fenced by an optimization barrier; ask / tell run
replicated. Measured consequence (tests/run/test_evolve.py): on one machine the metrics
and genomes are bit-identical whatever the chunking, after a resume, in a sweep or
alone, and on 1 or 4 devices, provided the strategy itself computes the same batched
and unbatched (SNES, OpenES, the GA do; CMA-ES's batched linear algebra does not).

An individual whose genome holds a NaN or infinite gene is invalid whatever its task
returns (fitness -inf, counted in ``n_invalid``), as ``jaxevo.types`` states. A device
out-of-memory error becomes a ``DeviceMemoryError`` whose one line names a population
that fits (``memory_advice``, from the compiled program's ``memory_analysis``).
"""

from __future__ import annotations

import collections
from collections.abc import Callable
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxevo.tasks.coevolution import is_coevolution
from jaxevo.tasks.teams import is_heterogeneous_team, team_fitness
from jaxevo.types import WORST_FITNESS, clean_fitness, valid_mean_std

POP_AXIS = "pop"
STANDARD_METRICS = ("best", "mean", "std", "best_so_far", "n_invalid")
# Outputs of a generation that are per-(S, R) arrays, not metrics: a co-evolution
# run's best genome of each population and generation (kept in generation_best.npz).
RECORD_PREFIX = "record:"
_INIT_STREAM, _GENERATION_STREAM = 0, 1
_CACHE: collections.OrderedDict = collections.OrderedDict()
_CACHE_SIZE = 8


def generation_key(seed_key: jax.Array, generation: jax.Array) -> jax.Array:
    """Key of one generation of one replication, a pure function of (seed, g)."""
    return jax.random.fold_in(
        jax.random.fold_in(seed_key, _GENERATION_STREAM), generation
    )


def init_key(seed_key: jax.Array) -> jax.Array:
    """Key of a replication's strategy init."""
    return jax.random.fold_in(seed_key, _INIT_STREAM)


def _cache_key(obj: Any) -> Any:
    try:
        hash(obj)
    except TypeError:
        return ("id", id(obj))
    return obj


def _cached(kind: str, task: Any, strategy: Any, extra: tuple, build: Callable) -> Any:
    key = (kind, _cache_key(task), _cache_key(strategy), extra)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key][-1]
    fn = build()
    _CACHE[key] = (task, strategy, fn)  # holds task/strategy so their ids stay unique
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return fn


def build_init(task: Any, strategy: Any, mesh: Mesh) -> Callable:
    """jitted ``init(strategy_params (S, ...), seeds (R,)) -> states (S, R, ...)``."""

    def build():
        replicated = NamedSharding(mesh, PartitionSpec())

        def init(strategy_params, seeds):
            seed_keys = jax.vmap(jax.random.key)(seeds)

            def one(params, seed_key):
                return strategy.init(init_key(seed_key), params)

            states = jax.vmap(jax.vmap(one, (None, 0)), (0, None))(
                strategy_params, seed_keys
            )
            return jax.lax.with_sharding_constraint(states, replicated)

        return jax.jit(init)

    return _cached("init", task, strategy, (mesh.devices.size,), build)


def _generation(task, strategy, mesh, shard_axis, states, task_params, seed_keys, g):
    """One generation for all (S, R): ask, sharded evaluation, tell, metrics.

    The evaluation batch (S, R, P) (teams: (S, R, P / K); co-evolution: (S, R, 2 P n)
    matches) is split over the mesh along ``shard_axis``.
    """
    if is_coevolution(task):
        return _coevolution_generation(
            task, strategy, mesh, shard_axis, states, task_params, seed_keys, g
        )
    replicated = NamedSharding(mesh, PartitionSpec())
    gen_keys = jax.vmap(lambda k: generation_key(k, g))(seed_keys)
    ask_keys, eval_keys = jax.vmap(lambda k: tuple(jax.random.split(k)))(gen_keys)
    genomes, states = jax.vmap(jax.vmap(strategy.ask), (None, 0))(ask_keys, states)
    genomes = jax.lax.with_sharding_constraint(genomes, replicated)
    pop = genomes.shape[2]
    sharded = NamedSharding(mesh, PartitionSpec(*[None] * shard_axis, POP_AXIS))
    if hasattr(task, "at_generation"):  # e.g. an organism undocking mid-run
        task_params = jax.vmap(task.at_generation, (0, None))(task_params, g)
    team = None
    if is_heterogeneous_team(task):
        results, team = _team_results(
            task, strategy, sharded, replicated, eval_keys, genomes, task_params
        )
    else:
        ind_keys = jax.vmap(lambda k: jax.random.split(k, pop))(eval_keys)

        def evaluate(key, genome, params):
            return _drop_unread(strategy, task.evaluate(key, genome, params))

        results = jax.vmap(
            jax.vmap(jax.vmap(evaluate, (0, 0, None)), (0, 0, None)), (None, 0, 0)
        )(ind_keys, jax.lax.with_sharding_constraint(genomes, sharded), task_params)
        results = _gather(results, replicated)
    fitness = results.fitness.astype(jnp.float32)
    credit = fitness
    if results.module_fitness is not None:  # (S, R, P, M): one value per module
        credit = results.module_fitness.astype(jnp.float32)
    if jnp.issubdtype(genomes.dtype, jnp.inexact):
        finite_genome = jnp.all(jnp.isfinite(genomes), axis=-1)
        fitness = jnp.where(finite_genome, fitness, WORST_FITNESS)
        credit = jnp.where(
            finite_genome.reshape(finite_genome.shape + (1,) * (credit.ndim - 3)),
            credit,
            WORST_FITNESS,
        )
    extra = {}  # quality-diversity / multi-objective inputs, (S, R, P, n) each
    if strategy.accepts_descriptors:
        extra["descriptors"] = results.descriptor.astype(jnp.float32)
    if strategy.accepts_objectives:
        extra["objectives"] = results.objectives.astype(jnp.float32)
    if team is not None:
        fitness, credit, team_columns = _team_credit(task, team, fitness)
    states, strategy_metrics = jax.vmap(jax.vmap(strategy.tell))(
        states, genomes, credit, **extra
    )
    states = jax.lax.with_sharding_constraint(states, replicated)
    metrics = _metrics(fitness, states, strategy_metrics, results)
    if team is not None:
        metrics.update(team_columns)
    return states, metrics


def _drop_unread(strategy, result):
    """The result without the optional fields no strategy reads (never gathered)."""
    unread = {
        name: None
        for name, read in (
            ("module_fitness", strategy.accepts_module_fitness),
            ("descriptor", strategy.accepts_descriptors),
            ("objectives", strategy.accepts_objectives),
        )
        if not read
    }
    return result._replace(team_fitness=None, **unread)


def _team_results(task, strategy, sharded, replicated, eval_keys, genomes, params):
    """Evaluate the population (S, R, P, D) as teams of K: per-individual results
    (S, R, P) and what the credit needs (members, team fitness).

    Teams are individuals ``[jK, (j + 1)K)``, or with ``task.regroup`` a random
    permutation drawn from each replication's evaluation key.
    """
    pop, k = genomes.shape[2], task.team_size
    n_teams = pop // k

    def group(key):
        k_group, k_eval = jax.random.split(key)
        order = jnp.arange(pop, dtype=jnp.int32)
        if task.regroup:
            order = jax.random.permutation(k_group, pop).astype(jnp.int32)
        return order.reshape(n_teams, k), jax.random.split(k_eval, n_teams)

    members, team_keys = jax.vmap(group)(eval_keys)  # (R, T, K), (R, T)
    team_genomes = jax.vmap(jax.vmap(lambda gs, m: gs[m]), (0, None))(
        genomes, members
    )  # (S, R, T, K, D)

    def evaluate(key, team_genome, p):
        result = task.evaluate_team(key, team_genome, p)
        return result._replace(team_fitness=team_fitness(result))

    results = jax.vmap(
        jax.vmap(jax.vmap(evaluate, (0, 0, None)), (0, 0, None)), (None, 0, 0)
    )(team_keys, jax.lax.with_sharding_constraint(team_genomes, sharded), params)
    results = _gather(results, replicated)
    whole = results.team_fitness.astype(jnp.float32)  # (S, R, T)
    results = _drop_unread(strategy, results)._replace(module_fitness=None)

    def scatter(x):  # (S, R, T, K, ...) in team order -> (S, R, P, ...)
        def one(values, m):
            flat = values.reshape(pop, *values.shape[2:])
            return jnp.zeros_like(flat).at[m.reshape(-1)].set(flat)

        return jax.vmap(jax.vmap(one), (0, None))(x, members)

    results = jax.tree_util.tree_map(scatter, results)
    return results, (members, whole)


def _team_credit(task, team, fitness):
    """(fitness, credit, team metrics) of every individual from its team.

    ``fitness`` (S, R, P) is each member's own fitness (-inf for a genome with a
    non-finite gene). A team with an invalid member has an invalid team fitness.
    """
    members, whole = team
    own = jax.vmap(jax.vmap(lambda f, m: f[m]), (0, None))(fitness, members)
    whole = jnp.where(jnp.all(jnp.isfinite(own), axis=-1), whole, WORST_FITNESS)
    clean = clean_fitness(whole)
    valid = jnp.isfinite(whole)
    mean, _ = valid_mean_std(clean, valid)
    columns = {
        "team_best": jnp.max(clean, axis=-1).astype(jnp.float32),
        "team_mean": jnp.where(jnp.any(valid, axis=-1), mean, jnp.nan).astype(
            jnp.float32
        ),
    }
    if task.credit == "individual":
        return fitness, fitness, columns
    pop = fitness.shape[-1]

    def spread(values, m):  # (T,) team values -> (P,) per member
        per_member = jnp.broadcast_to(values[:, None], m.shape)
        return jnp.zeros((pop,), values.dtype).at[m].set(per_member)

    credited = jax.vmap(jax.vmap(spread), (0, None))(whole, members)
    return credited, credited, columns


def _coevolution_generation(
    task, pair, mesh, shard_axis, states, task_params, seed_keys, g
):
    """One generation of two co-evolving populations for all (S, R).

    Each of the P individuals of both populations meets ``task.n_opponents``
    opponents of the other (``_opponents``); the 2 P n matches form one evaluation
    batch sharded along ``shard_axis``; both strategies are told in one step.
    """
    replicated = NamedSharding(mesh, PartitionSpec())
    gen_keys = jax.vmap(lambda k: generation_key(k, g))(seed_keys)
    ask_keys, eval_keys = jax.vmap(lambda k: tuple(jax.random.split(k)))(gen_keys)
    (genomes_a, genomes_b), states = jax.vmap(jax.vmap(pair.ask), (None, 0))(
        ask_keys, states
    )
    genomes_a, genomes_b = jax.lax.with_sharding_constraint(
        (genomes_a, genomes_b), replicated
    )
    pop, n = genomes_a.shape[2], task.n_opponents
    half = pop * n
    sharded = NamedSharding(mesh, PartitionSpec(*[None] * shard_axis, POP_AXIS))
    if hasattr(task, "at_generation"):
        task_params = jax.vmap(task.at_generation, (0, None))(task_params, g)
    draw_keys, match_keys = jax.vmap(lambda k: tuple(jax.random.split(k)))(eval_keys)
    match_keys = jax.vmap(lambda k: jax.random.split(k, 2 * half))(match_keys)

    def draw(key, state, ga, gb):
        k_a, k_b = jax.random.split(key)
        for_a = _opponents(k_a, gb, state.hall_b, state.count_b, n, task.opponents)
        for_b = _opponents(k_b, ga, state.hall_a, state.count_a, n, task.opponents)
        left = jnp.concatenate([jnp.repeat(ga, n, axis=0), for_b.reshape(half, -1)])
        right = jnp.concatenate([for_a.reshape(half, -1), jnp.repeat(gb, n, axis=0)])
        return left, right

    left, right = jax.vmap(jax.vmap(draw), (None, 0, 0, 0))(
        draw_keys, states, genomes_a, genomes_b
    )  # (S, R, 2 P n, D_a), (S, R, 2 P n, D_b)

    def evaluate(key, ga, gb, params):
        a, b = task.evaluate_match(key, ga, gb, params)
        return _drop_unread(pair.a, a), _drop_unread(pair.b, b)

    results = jax.vmap(
        jax.vmap(jax.vmap(evaluate, (0, 0, 0, None)), (0, 0, 0, None)),
        (None, 0, 0, 0),
    )(
        match_keys,
        jax.lax.with_sharding_constraint(left, sharded),
        jax.lax.with_sharding_constraint(right, sharded),
        task_params,
    )
    result_a, result_b = _gather(results, replicated)

    def per_individual(x, part):  # (S, R, 2 P n) -> mean over n matches (S, R, P)
        x = x[..., :half] if part == 0 else x[..., half:]
        return jnp.mean(x.reshape(*x.shape[:2], pop, n).astype(jnp.float32), axis=-1)

    mean_a = jax.tree_util.tree_map(lambda x: per_individual(x, 0), result_a)
    mean_b = jax.tree_util.tree_map(lambda x: per_individual(x, 1), result_b)
    fitness_a = _screen_genomes(mean_a.fitness, genomes_a)
    fitness_b = _screen_genomes(mean_b.fitness, genomes_b)
    states, (metrics_a, metrics_b) = jax.vmap(jax.vmap(pair.tell))(
        states, genomes_a, fitness_a, genomes_b, fitness_b
    )
    states = jax.lax.with_sharding_constraint(states, replicated)
    metrics = _metrics(fitness_a, states.a, metrics_a, mean_a)
    second = _metrics(fitness_b, states.b, metrics_b, mean_b)
    metrics.update({f"{task.populations[1]}_{k}": v for k, v in second.items()})
    for name, fitness, genomes in zip(
        task.populations, (fitness_a, fitness_b), (genomes_a, genomes_b), strict=True
    ):
        best = jnp.argmax(clean_fitness(fitness), axis=-1)
        metrics[RECORD_PREFIX + name] = jnp.take_along_axis(
            genomes, best[..., None, None], axis=2
        )[:, :, 0]
    return states, metrics


def _screen_genomes(fitness, genomes):
    """float32 fitness, -inf where the genome holds a non-finite gene."""
    fitness = fitness.astype(jnp.float32)
    if jnp.issubdtype(genomes.dtype, jnp.inexact):
        fitness = jnp.where(jnp.all(jnp.isfinite(genomes), axis=-1), fitness, -jnp.inf)
    return fitness


def _opponents(key, current, hall, count, n, mode):
    """(P, n, D) opponents for each of P individuals from the other population.

    Args:
        current: (P, D) the other population's current generation.
        hall, count: its hall of fame (H, D) and the entries ever written.
        mode: ``"current"``, ``"hall_of_fame"`` or ``"both"``
            (``jaxevo.tasks.coevolution``); the hall is used once it holds a row.
    """
    pop = current.shape[0]
    k_current, k_hall = jax.random.split(key)
    pick = jax.random.randint(k_current, (pop, n), 0, pop)
    filled = jnp.minimum(count, hall.shape[0])
    from_hall = jax.random.randint(k_hall, (pop, n), 0, jnp.maximum(filled, 1))
    if mode == "current":
        return current[pick]
    use_hall = jnp.broadcast_to(filled > 0, (pop, n))
    if mode == "both":
        use_hall = use_hall & (jnp.arange(n) >= n // 2)[None, :]
    return jnp.where(use_hall[..., None], hall[from_hall], current[pick])


def _gather(results, replicated):
    """Bring the sharded per-individual results back to every device in ONE collective.

    Packing every leaf into one array makes a single all-gather per generation. The
    optimization barrier stops XLA fusing the evaluation with what consumes it, so each
    individual's numbers come out bit-identical whatever the number of devices and the
    (S, R) layout (without it, fusion decisions that depend on the per-device shapes
    changed float32 results in the last bit).
    """
    leaves, treedef = jax.tree_util.tree_flatten(jax.lax.optimization_barrier(results))
    batch = leaves[0].shape[:3]  # (S, R, P); a leaf may add one axis (module_fitness)
    columns = [jnp.reshape(jnp.asarray(x, jnp.float32), (*batch, -1)) for x in leaves]
    packed = jnp.concatenate(columns, axis=-1)
    packed = jax.lax.with_sharding_constraint(packed, replicated)
    out, start = [], 0
    for leaf, column in zip(leaves, columns, strict=True):
        width = column.shape[-1]
        out.append(jnp.reshape(packed[..., start : start + width], leaf.shape))
        start += width
    return jax.tree_util.tree_unflatten(treedef, out)


def _metrics(fitness, states, strategy_metrics, results) -> dict[str, jax.Array]:
    """Per-(S, R) scalars: the standard columns, the best individual's size and terms.

    best / mean / std / n_invalid are computed here from the fitness (valid individuals
    only, population std), best_so_far is the strategy state's; the strategy's other
    scalar metrics are logged as ``strategy_<name>``.
    """
    clean = clean_fitness(fitness)
    valid = jnp.isfinite(fitness)
    n_valid = jnp.sum(valid, axis=-1)
    mean, std = valid_mean_std(clean, valid)
    own = {
        "best": jnp.max(clean, axis=-1),
        "mean": jnp.where(n_valid > 0, mean, jnp.nan),
        "std": jnp.where(n_valid > 0, std, jnp.nan),
        "best_so_far": states.best_fitness,
        "n_invalid": jnp.sum(~valid, axis=-1),
    }
    metrics = {name: own[name].astype(jnp.float32) for name in STANDARD_METRICS}
    metrics["n_invalid"] = own["n_invalid"].astype(jnp.int32)
    best_index = jnp.argmax(clean, axis=-1)

    def at_best(x):
        return jnp.take_along_axis(x, best_index[..., None], axis=-1)[..., 0]

    metrics["network_size"] = at_best(results.network_size).astype(jnp.float32)
    for name, value in results.terms.items():
        metrics[f"term_{name}"] = at_best(value).astype(jnp.float32)
    for name, value in strategy_metrics.items():
        if name not in STANDARD_METRICS and jnp.ndim(value) == 2:
            metrics[f"strategy_{name}"] = jnp.asarray(value).astype(jnp.float32)
    return metrics


def build_chunk(
    task: Any, strategy: Any, mesh: Mesh, chunk: int, shard_axis: int = 2
) -> Callable:
    """jitted ``run(states, task_params, seeds, g0, n) -> (states, metrics)``.

    Runs generations ``g0 .. g0 + n - 1`` (``n <= chunk``) in one ``lax.while_loop``
    whose trip count is a traced value, so XLA compiles the same loop whatever ``chunk``
    is (a static trip count of 1 would be inlined and fused differently, changing the
    last bit of some results) and the last, shorter chunk reuses the program. Metrics
    come back as arrays (chunk, S, R); rows ``>= n`` are zeros for the caller to drop.
    """

    def build():
        # A jitted generation is traced once: eval_shape (for the metric buffers) and
        # the loop body below reuse the same trace instead of tracing it twice.
        generation = jax.jit(partial(_generation, task, strategy, mesh, shard_axis))

        def run(states, task_params, seeds, g0, n):
            seed_keys = jax.vmap(jax.random.key)(seeds)
            shapes = jax.eval_shape(generation, states, task_params, seed_keys, g0)[1]
            buffers = jax.tree_util.tree_map(
                lambda s: jnp.zeros((chunk, *s.shape), s.dtype), shapes
            )

            def body(carry):
                states, buffers, i = carry
                states, metrics = generation(states, task_params, seed_keys, g0 + i)
                buffers = jax.tree_util.tree_map(
                    lambda b, m: jax.lax.dynamic_update_index_in_dim(b, m, i, 0),
                    buffers,
                    metrics,
                )
                return states, buffers, i + 1

            states, buffers, _ = jax.lax.while_loop(
                lambda carry: carry[2] < n, body, (states, buffers, jnp.int32(0))
            )
            return states, buffers

        return jax.jit(run)

    sizes = (mesh.devices.size, chunk, shard_axis)
    return _cached("chunk", task, strategy, sizes, build)


def check_evaluate(task: Any, genome_size: int, dtype: Any, params: Any) -> None:
    """Raise ValueError (one line) unless the task's evaluation returns scalar results
    (a heterogeneous team task: (team_size,) per member; a co-evolution task: two
    scalar results per match)."""
    one = jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), params
    )
    key = jax.random.key(0)
    if is_coevolution(task):
        size_a, size_b = task.genome_sizes
        outs = jax.eval_shape(
            task.evaluate_match,
            key,
            jax.ShapeDtypeStruct((size_a,), dtype),
            jax.ShapeDtypeStruct((size_b,), dtype),
            one,
        )
        if not (isinstance(outs, tuple) and len(outs) == 2):
            raise ValueError(
                f"task {task.name!r}: evaluate_match must return two EvalResults "
                "(first population's, second's)"
            )
        for out, name in zip(outs, task.populations, strict=True):
            _check_result(task, out, (), f"evaluate_match ({name})")
        return
    if is_heterogeneous_team(task):
        genomes = jax.ShapeDtypeStruct((task.team_size, genome_size), dtype)
        out = jax.eval_shape(task.evaluate_team, key, genomes, one)
        _check_result(task, out, (task.team_size,), "evaluate_team")
        if out.team_fitness is not None and out.team_fitness.shape != ():
            raise ValueError(
                f"task {task.name!r}: evaluate_team must return a scalar team_fitness,"
                f" got shape {out.team_fitness.shape}"
            )
        return
    genome = jax.ShapeDtypeStruct((genome_size,), dtype)
    out = jax.eval_shape(task.evaluate, key, genome, one)
    _check_result(task, out, (), "evaluate")


def _check_result(task: Any, out: Any, shape: tuple, where: str) -> None:
    for name in out.terms:
        if not (isinstance(name, str) and name.isidentifier()):
            raise ValueError(
                f"task {task.name!r}: fitness term name {name!r} must be an identifier "
                "(letters, digits, _): it becomes a metrics.csv column"
            )
    shapes = {"fitness": out.fitness, "network_size": out.network_size}
    shapes.update({f"terms[{k!r}]": v for k, v in out.terms.items()})
    what = "a scalar" if shape == () else f"shape {shape}"
    for name, value in shapes.items():
        if value.shape != shape:
            raise ValueError(
                f"task {task.name!r}: {where} must return {what} {name}, "
                f"got shape {value.shape}"
            )
    for name in ("module_fitness", "descriptor", "objectives"):
        value = getattr(out, name)
        if value is not None and len(value.shape) != 1 + len(shape):
            raise ValueError(
                f"task {task.name!r}: {name} must be a 1-d array (one value per "
                f"{'module' if name == 'module_fitness' else name.rstrip('s')}), got "
                f"shape {value.shape}"
            )


def check_strategy_inputs(task: Any, strategy: Any, genome_size: int, dtype, params):
    """Raise ValueError (one line) if ``strategy`` reads descriptors / objectives that
    ``task.evaluate`` does not return, or of another length than it expects."""
    if not (strategy.accepts_descriptors or strategy.accepts_objectives):
        return
    genome = jax.ShapeDtypeStruct((genome_size,), dtype)
    one = jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), params
    )
    out = jax.eval_shape(task.evaluate, jax.random.key(0), genome, one)
    name = getattr(strategy, "name", type(strategy).__name__)
    if strategy.accepts_descriptors:
        if out.descriptor is None:
            raise ValueError(
                f"strategy {name} needs behaviour descriptors: task {task.name!r} "
                "returns no EvalResult.descriptor (use a QD task or another strategy)"
            )
        want = getattr(strategy, "n_descriptors", 0)
        if want and out.descriptor.shape != (want,):
            raise ValueError(
                f"task {task.name!r} returns descriptors of shape "
                f"{out.descriptor.shape}; the strategy's descriptor bounds have {want} "
                f"dimension(s): give descriptor_low/high {out.descriptor.shape[0]} values"
            )
    if strategy.accepts_objectives and out.objectives is None:
        raise ValueError(
            f"strategy {name} needs objectives: task {task.name!r} returns no "
            "EvalResult.objectives (use a multi-objective task or another strategy)"
        )


class DeviceMemoryError(RuntimeError):
    """The device ran out of memory; the message names a population that fits."""


def is_out_of_memory(err: BaseException) -> bool:
    """True for XLA's RESOURCE_EXHAUSTED / out-of-memory runtime errors."""
    text = str(err)
    return isinstance(err, RuntimeError) and (
        "RESOURCE_EXHAUSTED" in text or "out of memory" in text.lower()
    )


def device_memory_limit(device: Any = None) -> int | None:
    """Bytes the device may allocate (``memory_stats()["bytes_limit"]``), if known."""
    device = device or jax.local_devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:  # CPU and some backends have no allocator statistics
        return None
    limit = stats.get("bytes_limit")
    return int(limit) if limit else None


def program_bytes(fn: Callable, *args: Any) -> int | None:
    """Device bytes of ``fn``'s compiled program on ``args`` (arguments, outputs,
    temporaries), from XLA's ``memory_analysis()``; None where unavailable."""
    try:
        stats = fn.lower(*args).compile().memory_analysis()
        total = (
            stats.argument_size_in_bytes
            + stats.output_size_in_bytes
            + stats.temp_size_in_bytes
            - stats.alias_size_in_bytes
        )
    except Exception:
        return None
    return int(total) if total > 0 else None


def _fitting_pop(
    target: int, n_devices: int, accepts: Callable[[int], bool] | None
) -> int | None:
    """The largest population in [2, target] that is a multiple of the device count
    and that ``accepts`` (the strategy's own constraints) allows; None if none is."""
    pop = target // n_devices * n_devices
    while pop >= max(2, n_devices):
        if accepts is None or accepts(pop):
            return pop
        pop -= n_devices
    return None


def memory_advice(
    *,
    pop_size: int,
    n_points: int,
    n_seeds: int,
    n_devices: int,
    used_bytes: int | None,
    limit_bytes: int | None,
    accepts: Callable[[int], bool] | None = None,
) -> str:
    """One line: what ran out of memory and a population (or seeds count) that fits.

    With the program's size and the device's limit, memory is taken to grow linearly
    with pop x seeds x sweep points and the advice leaves 20 % headroom; it is never
    more than half the population (what failed may be more than the estimate), and
    half without them.

    Args:
        pop_size, n_points, n_seeds, n_devices: the run's sizes.
        used_bytes: bytes of the compiled program (``program_bytes``), or None.
        limit_bytes: bytes the device may allocate (``device_memory_limit``), or None.
        accepts: whether the strategy allows a population size (e.g. even only).
    """
    batch = pop_size * n_points * n_seeds
    what = (
        f"the device ran out of memory evaluating pop {pop_size} x {n_seeds} seed(s) "
        f"x {n_points} sweep point(s) = {batch} individuals per generation"
    )
    fewer = "fewer --seeds / --sweep values"
    if used_bytes and limit_bytes:
        fits = int(0.8 * limit_bytes / (used_bytes / batch))  # individuals that fit
        target = min(pop_size // 2, fits // (n_points * n_seeds))
        seeds = fits // (pop_size * n_points)
        gib = 2.0**30
        what += (
            f" (needs about {used_bytes / gib:.3g} GiB, the device has "
            f"{limit_bytes / gib:.3g} GiB)"
        )
    else:
        target, seeds = pop_size // 2, 0
    pop = _fitting_pop(target, n_devices, accepts)
    if pop is None:
        return f"{what}; even the smallest population does not fit: use {fewer}"
    advice = f"use --pop {pop}"
    if 1 <= seeds < n_seeds:
        advice += f", or keep the population with --seeds {seeds}"
    if not (used_bytes and limit_bytes):
        advice = f"try --pop {pop} (half)"
    return f"{what}; {advice} or {fewer} (memory grows with pop x seeds x sweep points)"
