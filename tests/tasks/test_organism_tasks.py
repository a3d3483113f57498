"""The four organism tasks of paper 003 (D3) through ``jaxevo.runner``, 2 tiny
generations each (MJX compiles dominate: ~20-40 s per morphology on a cold 2-core CPU,
seconds from the persistent cache), and their static checks."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.tasks as T
from jaxevo.runner import evolve

NAMES = (
    "organism-snake",
    "organism-quadruped",
    "organism-random",
    "organism-disrupted",
)
TINY = dict(generations=2, pop_size=2)


def tiny(name):
    return dataclasses.replace(T.get(name), steps=20)


# One organism through the runner in the default suite; the other three (75-90 s
# each on 2 CPU cores) run with JAXEVO_SLOW_TESTS=1.
@pytest.mark.parametrize(
    "name",
    [
        n if n == "organism-snake" else pytest.param(n, marks=pytest.mark.slow)
        for n in NAMES
    ],
)
def test_task_runs_two_generations_through_the_runner(name):
    # part credit: the logged fitness is then the organism's (or its parts')
    # STRAIGHTON, checked below; the default own-position credit is checked against
    # the module positions in tests/envs/test_organism_online.py
    task = dataclasses.replace(tiny(name), credit="part")
    result = evolve(task, **TINY)
    m = result.metrics
    assert m["best"].shape == (2, 1, 1)
    for key in ("best", "mean", "best_so_far", "term_STRAIGHTON", "term_DISTANCE"):
        assert np.isfinite(m[key]).all(), key
    assert (m["best"] >= 0).all()  # STRAIGHTON is never negative
    np.testing.assert_allclose(m["best"], m["term_STRAIGHTON"], rtol=1e-6)
    assert np.all(np.diff(m["best_so_far"][:, 0, 0]) >= 0)
    assert result.best_genomes.shape == (1, 1, task.genome_size)
    if name == "organism-disrupted":
        assert {"term_part0", "term_part1"} <= set(m)
        apart = evolve(task, overrides={"task.undocked": True}, **TINY).metrics
        # undocked: modules of part 0 (3 modules) and part 1 (2) get their part's fitness
        np.testing.assert_allclose(
            apart["best"],
            (3 * apart["term_part0"] + 2 * apart["term_part1"]) / 5,
            rtol=1e-5,
        )
        # ... and each module's credit, which the per-module strategy reads
        genome = jax.ShapeDtypeStruct((task.genome_size,), jnp.float32)
        out = jax.eval_shape(
            task.evaluate, jax.random.key(0), genome, task.default_params()
        )
        assert out.module_fitness.shape == (task.n_modules,)


def test_distance_fitness_is_selected_by_name_and_weights():
    snake = tiny("organism-snake")
    distance = dataclasses.replace(snake, fitness="DISTANCE")
    w = distance.default_params().weights
    assert float(w["DISTANCE"]) == 1.0 and float(w["STRAIGHTON"]) == 0.0
    w = snake.default_params().weights
    assert float(w["STRAIGHTON"]) == 1.0 and float(w["DISTANCE"]) == 0.0


def test_paper_defaults_and_sizes():
    snake, quad, rand, disr = (T.get(n) for n in NAMES)
    assert (snake.steps, quad.steps, rand.steps, disr.steps) == (800, 1000, 1000, 1000)
    assert snake.pop_size == 10 and snake.strategy == "per-module"
    assert (snake.generations, disr.generations, disr.undock_generation) == (30, 20, 10)
    assert snake.genome_size == 5 * 36 and quad.genome_size == 7 * 36
    assert snake.strategy_options["n_modules"] == 5
    graph = dataclasses.replace(snake, encoding="graph")
    assert graph.strategy_options["base"] == "eant"
    assert graph.genome_size % 5 == 0


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("organism", "hexapod", "choose from"),
        ("fitness", "SPEED", "DISTANCE"),
        ("encoding", "cppn", "fixed"),
        ("mode", "offline", "online"),
        ("steps", 95, "multiple of 10"),
    ],
)
def test_bad_static_choice_raises(field, value, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(T.get("organism-snake"), **{field: value})


def test_graph_encoding_decodes_per_module_eant_genomes():
    import jax

    task = dataclasses.replace(T.get("organism-snake"), encoding="graph")
    strategy = task.make_strategy(pop_size=4)
    state = strategy.init(jax.random.key(0), task.strategy_defaults(strategy))
    genomes, _ = strategy.ask(jax.random.key(1), state)
    params = jax.vmap(task.decode)(genomes)
    n_neurons = task.max_nodes - 5
    assert params.w.shape == (4, 5, n_neurons, n_neurons)
    assert params.w_in.shape == (4, 5, n_neurons, 5)
    assert task.controller.output_idx == (0, 1, 2)
    assert strategy.base_strategy.pop_size == 4  # 4 individuals in every module


def test_disrupted_task_undocks_at_its_generation_through_the_runner_hook():
    """The runner passes the generation through ``Task.at_generation``: the disrupted
    organism is docked before ``undock_generation`` and undocked from it on."""
    from jaxevo.tasks import get

    task = get("organism-disrupted")
    params = task.default_params().replace(undock_generation=jnp.asarray(3, jnp.int32))
    flags = [
        bool(task.at_generation(params, jnp.asarray(g, jnp.int32)).undocked)
        for g in range(6)
    ]
    assert flags == [False, False, False, True, True, True]
    never = params.replace(undock_generation=jnp.asarray(-1, jnp.int32))
    assert not bool(task.at_generation(never, jnp.asarray(100, jnp.int32)).undocked)


@pytest.mark.slow
def test_online_replications_equal_single_runs_and_write_a_run_directory(tmp_path):
    """The reproduction's driver: replications vmapped in one program are the
    single ``run_online`` runs (up to the batched physics' float rounding, 1 generation
    so that selection cannot amplify it), and the run directory reads back."""
    from jaxevo.runner import rundir
    from jaxevo_tasks.organism import ONLINE_RECORDS, run_online, write_online_run

    task = dataclasses.replace(tiny("organism-snake"), encoding="graph")
    overrides = {"base.exploitation_steps": 5, "base.rates.p_weight": 0.5}
    records = write_online_run(
        tmp_path, task, [3, 4], 1, pop_size=3, strategy_params=overrides
    )
    strategy = task.make_strategy(None, 3)
    params = task.strategy_defaults(strategy)
    assert int(params.base.exploitation_steps) == 10  # the task's, before overrides
    for r, seed in enumerate([3, 4]):
        single = run_online(
            jax.random.key(seed),
            task,
            1,
            pop_size=3,
            strategy_params=params.replace(
                base=params.base.replace(
                    exploitation_steps=jnp.int32(5),
                    rates=params.base.rates.replace(p_weight=jnp.float32(0.5)),
                )
            ),
        )["records"]
        for key in ("fitness", "hinge"):
            np.testing.assert_allclose(records[key][r], single[key], atol=1e-3)
    names, metrics = rundir.read_metrics(tmp_path / rundir.METRICS)
    assert names[:3] == ["best", "mean", "best_so_far"]
    assert len(names) == 4 + task.n_modules + 1  # organism_best, part0_best
    best = np.asarray(records["fitness"]).max(-1)  # (R, G)
    np.testing.assert_allclose(metrics["best"][:, 0, :], best.T, rtol=1e-6)
    config = rundir.read_json(tmp_path / rundir.CONFIG)
    assert config["mode"] == "online" and config["seeds"] == [3, 4]
    assert config["strategy_params"] == overrides
    with np.load(tmp_path / ONLINE_RECORDS) as saved:
        assert saved["hinge"].shape == records["hinge"].shape
