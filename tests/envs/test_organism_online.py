"""Online evolution (paper 003, section 4.3.3): the evaluations of a generation follow
each other on one organism that is never reset; plots of a run; the weighted fitness
with per-part credit, against a float64 NumPy reference."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.tasks as T
from jaxevo.envs.organism import FITNESS, locomotion_fitness
from jaxevo_tasks.organism import plot_run, run_online

GENERATIONS, POP, STEPS = 2, 2, 20


@pytest.fixture(scope="module")
def snake():
    return dataclasses.replace(T.get("organism-snake"), steps=STEPS)


@pytest.fixture(scope="module")
def online(snake):
    return run_online(jax.random.key(0), snake, GENERATIONS, pop_size=POP)


def test_each_evaluation_starts_where_the_previous_one_ended(online, snake):
    rec = jax.device_get(online["records"])
    start = np.asarray(rec["start_xy"]).reshape(-1, 2)
    end = np.asarray(rec["end_xy"]).reshape(-1, 2)
    assert start.shape == (GENERATIONS * POP, 2)
    np.testing.assert_array_equal(start[1:], end[:-1])  # across slots and generations
    reset = np.asarray(
        snake.env.com_xy(snake.env.reset(jax.random.key(0), snake.env.default_params()))
    )
    assert np.linalg.norm(start[1:] - reset, axis=1).min() > 1e-4  # not from reset
    com = np.asarray(rec["com_xy"])  # (G, P, frames, 2)
    np.testing.assert_array_equal(com[:, :, -1].reshape(-1, 2), end)
    # each slot's organism term is STRAIGHTON of its own stretch of the path
    dx = end[:, 0] - start[:, 0]
    np.testing.assert_allclose(
        np.asarray(rec["terms"]["STRAIGHTON"]).ravel(),
        10 * np.maximum(dx, 0),
        rtol=1e-5,
        atol=1e-7,
    )
    # each module is credited its own position's STRAIGHTON over the slot (the
    # task's default credit), and the slot's fitness is their mean
    module = np.asarray(rec["module_fitness"]).reshape(-1, 5)
    own_end = np.asarray(rec["module_xy"])[:, :, -1].reshape(-1, 5, 2)
    own_dx = own_end[1:, :, 0] - own_end[:-1, :, 0]
    np.testing.assert_allclose(
        module[1:], 10 * np.maximum(own_dx, 0), rtol=1e-4, atol=1e-6
    )
    np.testing.assert_allclose(
        np.asarray(rec["fitness"]).ravel(), module.mean(-1), rtol=1e-5, atol=1e-7
    )
    assert np.all(np.diff(rec["best_so_far"]) >= 0)
    assert int(online["state"].generation) == GENERATIONS


def test_same_key_same_online_run(online, snake):
    again = run_online(jax.random.key(0), snake, GENERATIONS, pop_size=POP)
    for name in ("fitness", "com_xy", "commands"):
        np.testing.assert_array_equal(again["records"][name], online["records"][name])


def test_plot_run_writes_every_figure(online, snake, tmp_path):
    written = plot_run(snake, online, tmp_path)
    for name in ("tracking", "joints", "fitness_modules"):
        assert written[name].stat().st_size > 1000
    if "video_error" in written:
        assert (
            "\n" not in written["video_error"] and "no video" in written["video_error"]
        )
    else:
        assert written["video"].stat().st_size > 1000
    rec = jax.device_get(online["records"])
    rollout = {
        k: rec[k][0, 0] for k in ("com_xy", "part_com_xy", "commands", "hinge", "qpos")
    }
    snake.render_replay(rollout, tmp_path / "replay.png", snake.default_params())
    assert (tmp_path / "replay.png").stat().st_size > 1000
    assert (tmp_path / "replay_joints.png").stat().st_size > 1000


def reference_terms(path):
    """float64 STRAIGHTON and DISTANCE of a path (T + 1, 2)."""
    path = np.asarray(path, np.float64)
    return {
        "STRAIGHTON": 10 * max(0.0, path[-1, 0] - path[0, 0]),
        "DISTANCE": np.linalg.norm(np.diff(path, axis=0), axis=1).sum(),
    }


def reference_fitness(com, parts, part_of, weights, undocked):
    """float64: sum_n w_n term_n of the organism, or of each module's part."""
    organism = sum(weights[n] * v for n, v in reference_terms(com).items())
    per_part = [
        sum(weights[n] * v for n, v in reference_terms(parts[:, p]).items())
        for p in range(parts.shape[1])
    ]
    modules = np.array([per_part[p] if undocked else organism for p in part_of])
    return modules.mean(), modules


@pytest.mark.parametrize("undocked", [False, True])
def test_locomotion_fitness_matches_reference(undocked):
    rng = np.random.default_rng(0)
    parts = rng.normal(size=(11, 2, 2)).astype(np.float32)
    com = (0.6 * parts[:, 0] + 0.4 * parts[:, 1]).astype(np.float32)
    part_of = (0, 0, 1, 1, 0)
    weights = {"STRAIGHTON": 1.0, "DISTANCE": 0.25}
    fitness, modules, terms = jax.jit(
        lambda c, p, w, u: locomotion_fitness(c, p, part_of, w, u, jnp.bool_(True))
    )(com, parts, weights, undocked)
    ref_fitness, ref_modules = reference_fitness(com, parts, part_of, weights, undocked)
    np.testing.assert_allclose(modules, ref_modules, rtol=1e-5)
    np.testing.assert_allclose(fitness, ref_fitness, rtol=1e-5)
    assert set(terms) == set(FITNESS)
    _, bad, bad_terms = locomotion_fitness(
        com, parts, part_of, weights, undocked, jnp.bool_(False)
    )
    assert np.isnan(bad).all() and all(np.isnan(v) for v in bad_terms.values())
    with pytest.raises(ValueError, match="choose from"):
        locomotion_fitness(com, parts, part_of, {"SPEED": 1.0}, undocked, True)
    # own credit: every module its own position's fitness, docked or not
    own = rng.normal(size=(11, 5, 2)).astype(np.float32)
    fitness, modules, _ = locomotion_fitness(
        com, parts, part_of, weights, undocked, jnp.bool_(True), own
    )
    expect = [
        sum(w * reference_terms(own[:, m])[n] for n, w in weights.items())
        for m in range(5)
    ]
    np.testing.assert_allclose(modules, expect, rtol=1e-5)
    np.testing.assert_allclose(fitness, np.mean(expect), rtol=1e-5)
