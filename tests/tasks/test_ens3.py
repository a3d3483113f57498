"""ENS3 tasks (paper 000 A1-A3): fitness terms against a NumPy reference, module
expansion from an A1 run directory, frozen fusion modules, tiny runs."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxevo.genome import graph_to_vector, link_mask, vector_to_graph
from jaxevo.runner import evolve
from jaxevo_tasks.ens3 import (
    ENS3_FUSION,
    ENS3_OBSTACLE_AVOIDANCE,
    ENS3_PHOTOTAXIS,
    N_IR,
    N_LIGHT,
    Ens3Fusion,
    Ens3Phototaxis,
    builtin_avoider,
    lamp_tests,
    load_genome,
)

TINY = dict(n_steps=30, n_trials=1)


def test_a1_fitness_matches_reference_and_stops_at_bump():
    task = dataclasses.replace(ENS3_OBSTACLE_AVOIDANCE, n_steps=120, n_trials=1)
    params = task.default_params().replace(level=np.int32(1))
    genome = builtin_avoider(task.spec)
    rec = jax.jit(task.rollout)(jax.random.key(0), genome, params)
    out = np.asarray(rec["motor"], np.float64)
    alive = np.asarray(rec["alive"])
    m = np.maximum(out, 0.0)
    ref = np.sum(alive * ((m[:, 0] + m[:, 1]) - np.abs(m[:, 0] - m[:, 1])))
    assert abs(float(np.sum(rec["reward"])) - ref) < 1e-3
    # alive never comes back after a bump
    assert np.all(np.diff(alive.astype(int)) <= 0)
    # the hand-made avoider moves: more speed than a motionless net
    assert ref > 10.0
    fit = jax.jit(task.evaluate)(jax.random.key(0), genome, params)
    assert abs(float(fit.fitness) - ref) < 1e-3


def test_arena_levels_rise_on_schedule_through_the_runner_hook():
    task = ENS3_OBSTACLE_AVOIDANCE
    params = task.default_params().replace(level_from=np.asarray([2, 4, -1], np.int32))
    task.validate_params(params)
    levels = [int(task.at_generation(params, np.int32(g)).level) for g in range(7)]
    assert levels == [0, 0, 1, 1, 2, 2, 2]  # level 3 never: its generation is < 0
    # a fixed level above the schedule stays
    high = params.replace(level=np.int32(3))
    assert int(task.at_generation(high, np.int32(0)).level) == 3
    assert int(task.at_generation(task.default_params(), np.int32(99)).level) == 0
    with pytest.raises(ValueError, match="task.level_from must hold 3 generations"):
        task.validate_params(params.replace(level_from=np.zeros(2, np.int32)))


def _light_seeker(task):
    """The built-in avoider with crossed light -> wheel links (Braitenberg 2b)."""
    spec = task.spec
    g = vector_to_graph(spec, jax.numpy.asarray(task.seed_genome()))
    w, c = np.asarray(g.weight).copy(), np.asarray(g.conn_mask).copy()
    left, right = spec.first_output, spec.first_output + 1
    for wheel, sensors in ((left, (3, 4, 5)), (right, (0, 1, 2))):
        for j in sensors:
            w[wheel, N_IR + j], c[wheel, N_IR + j] = 8.0, True
    return graph_to_vector(spec, g.replace(weight=w, conn_mask=c))


def test_lamp_tests_tell_a_light_seeker_from_an_avoider():
    task = dataclasses.replace(ENS3_PHOTOTAXIS, n_steps=600)
    avoider = lamp_tests(task, task.seed_genome(), jax.random.key(0), 6)
    seeker = lamp_tests(task, _light_seeker(task), jax.random.key(0), 6)
    assert avoider["found"].sum() <= 1 <= 4 <= seeker["found"].sum()
    assert np.all(np.isnan(avoider["detour"][~avoider["found"]]))
    assert np.all(
        seeker["detour"][seeker["found"]] >= 1.0
    )  # never shorter than straight
    # the lamp moves at the switch step: the recorded lights change there
    params = task.default_params().replace(
        lights_on=np.array([True, False, False]),
        lights_after=np.array([False, True, False]),
        lights_switch=np.int32(5),
    )
    on = np.asarray(
        task.rollout(jax.random.key(1), task.seed_genome(), params)["lights_on"]
    )
    assert on[4].tolist() == [True, False, False] and on[5].tolist() == [
        False,
        True,
        False,
    ]


def test_phototaxis_has_the_8_ir_and_8_light_inputs():
    assert ENS3_PHOTOTAXIS.spec.n_inputs == N_IR + N_LIGHT == 16


@pytest.mark.slow
def test_phototaxis_seeded_from_a1_run_dir(tmp_path):
    a1 = dataclasses.replace(ENS3_OBSTACLE_AVOIDANCE, **TINY)
    res = evolve(a1, generations=2, pop_size=8, seeds=1, chunk=2, out=tmp_path / "a1")
    assert np.all(np.isfinite(res.best_fitness))
    a2 = Ens3Phototaxis(seed_from=str(tmp_path / "a1"), **TINY)
    seed = a2.seed_genome()
    best = load_genome(str(tmp_path / "a1"))
    g1 = vector_to_graph(a1.spec, best)
    g2 = vector_to_graph(a2.spec, seed)
    # the A1 net is copied; the new light inputs start unconnected
    l1, l2 = np.asarray(link_mask(g1)), np.asarray(link_mask(g2))
    assert l2.sum() == l1.sum()
    assert not l2[:, N_IR : N_IR + N_LIGHT].any()
    res = evolve(a2, generations=2, pop_size=8, seeds=1, chunk=2)
    assert np.all(np.isfinite(res.best_fitness))
    assert a2.strategy_options["start"] == "seed"


def test_fusion_keeps_frozen_modules_and_couples_only():
    task = dataclasses.replace(ENS3_FUSION, **TINY)
    seed = task.seed_genome()
    g0 = vector_to_graph(task.spec, seed)
    res = evolve(task, generations=2, pop_size=8, seeds=1, chunk=2)
    best = vector_to_graph(task.spec, res.best_genomes[0, 0])
    l0, lb = np.asarray(link_mask(g0)), np.asarray(link_mask(best))
    assert np.all(lb[l0])  # frozen module links survive
    assert np.array_equal(np.asarray(best.weight)[l0], np.asarray(g0.weight)[l0])
    module = task.module_of()
    new = lb & ~l0
    assert np.all(module[np.nonzero(new)[0]] != module[np.nonzero(new)[1]])
    assert int(np.asarray(best.node_mask).sum()) == int(np.asarray(g0.node_mask).sum())


def test_registered_defaults():
    assert ENS3_PHOTOTAXIS.strategy_options["start"] == "seed"
    assert isinstance(ENS3_FUSION, Ens3Fusion)
    assert ENS3_OBSTACLE_AVOIDANCE.max_fitness == 2.0 * ENS3_OBSTACLE_AVOIDANCE.n_steps
    a2 = Ens3Phototaxis(seed_from="", **TINY)
    assert "start" not in a2.strategy_options


def test_network_drawing_and_size_plot(tmp_path):
    import pytest

    from jaxevo.plot.network import draw_network, plot_network_size

    task = ENS3_OBSTACLE_AVOIDANCE
    path = tmp_path / "net.png"
    draw_network(task.spec, builtin_avoider(task.spec), path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = {
        "best": np.ones((5, 1, 2)),
        "strategy_best_hidden": np.zeros((5, 1, 2)),
        "strategy_best_links": np.full((5, 1, 2), 3.0),
    }
    plot_network_size(metrics, tmp_path / "size.png", cost_start=2)
    assert (tmp_path / "size.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="strategy_best_hidden"):
        plot_network_size({"best": metrics["best"]}, tmp_path / "x.png")
