"""Per-module spiking controllers on the snake (Algorithm 3.5 of paper 003).

Reference: a float64 NumPy re-implementation, written here from the equations, of five
Izhikevich networks (two v half-steps then one u step, reset at 30 mV) that exchange
their decoded commands with their docked neighbours every 10 ticks. The commands do not
depend on the physics (the networks sense only messages and the tonic drive), so the
reference needs no MuJoCo. ``clip_peak=True`` keeps float32 and float64 spike trains
together (see jaxevo.nets.izhikevich).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs.organism import ModuleController, evaluate_organism, make
from jaxevo.nets import LOCOMOTION_TABLE, Izhikevich

STEPS = 300  # 30 frames
CONTROLLER = ModuleController(net=Izhikevich(n_neurons=4, n_inputs=5, clip_peak=True))


def reference_commands(params, table, n_frames):
    """(n_frames, n_modules) commands of the message-passing Izhikevich modules."""
    p = jax.tree.map(lambda x: np.asarray(x, np.float64), params)
    n_mod, n_neu = p.a.shape
    v = np.clip(p.c.copy(), -100.0, 30.0)
    u = p.b * v
    spikes = np.zeros((n_mod, n_neu))
    messages = np.zeros((n_mod, 4))
    docked = np.zeros((n_mod, 4))
    out = []
    for _ in range(n_frames):
        inputs = np.concatenate(
            [(25 * messages + 25) * docked, np.full((n_mod, 1), 50.0)], 1
        )
        counts = np.zeros((n_mod, 3))
        for _ in range(10):
            current = np.einsum("mij,mj->mi", p.w, spikes) + np.einsum(
                "mij,mj->mi", p.w_in, inputs
            )
            for _ in range(2):
                v = np.clip(
                    v + 0.5 * (0.04 * v * v + 5 * v + 140 - u + current), -100, 30
                )
            u = u + p.a * (p.b * v - u)
            fired = v >= 30.0
            v = np.where(fired, p.c, v)
            u = np.where(fired, u + p.d, u)
            spikes = fired.astype(np.float64)
            counts += spikes[:, :3]
        bits = (counts > 0).astype(int)
        commands = np.asarray(table)[bits[:, 0] + 2 * bits[:, 1] + 4 * bits[:, 2]]
        out.append(commands)
        # snake: module i has i + 1 at its front (face 0) and i - 1 at its back (face 1)
        messages = np.zeros((n_mod, 4))
        docked = np.zeros((n_mod, 4))
        messages[:-1, 0], docked[:-1, 0] = commands[1:], 1.0
        messages[1:, 1], docked[1:, 1] = commands[:-1], 1.0
    return np.array(out)


@pytest.fixture(scope="module")
def population():
    """Two organisms (5 modules each) with random controllers, evaluated in one call."""
    env, params = make("snake")
    net = CONTROLLER.net
    keys = jax.random.split(jax.random.key(0), 10)
    genomes = jax.vmap(net.random_params)(keys)
    genomes = jax.tree.map(lambda x: x.reshape(2, 5, *x.shape[1:]), genomes)
    evaluate = jax.jit(
        jax.vmap(lambda k, g: evaluate_organism(k, g, env, params, STEPS, CONTROLLER))
    )
    eval_keys = jax.random.split(jax.random.key(1), 2)
    return env, params, genomes, evaluate, eval_keys, evaluate(eval_keys, genomes)


def test_commands_match_numpy_reference(population):
    _, _, genomes, _, _, (_, trajectory) = population
    for b in range(2):
        genome = jax.tree.map(lambda x, b=b: x[b], genomes)
        ref = reference_commands(genome, LOCOMOTION_TABLE, STEPS // 10)
        got = np.asarray(trajectory["commands"][b])
        np.testing.assert_allclose(got, ref, atol=1e-6)
        assert len(np.unique(got)) > 1  # the random controllers do something
        assert set(np.unique(got)) <= set(np.float32(LOCOMOTION_TABLE))


def test_fitness_terms_from_the_trajectory(population):
    _, _, _, _, _, (fitness, trajectory) = population
    com = np.asarray(trajectory["com_xy"])
    assert com.shape == (2, STEPS // 10 + 1, 2)
    np.testing.assert_allclose(com[:, 0], 0.0, atol=1e-3)  # starts at the origin
    assert bool(trajectory["finite"].all())
    dx = com[:, -1, 0] - com[:, 0, 0]
    np.testing.assert_allclose(fitness["STRAIGHTON"], 10 * np.maximum(dx, 0), rtol=1e-5)
    path = np.linalg.norm(np.diff(com, axis=1), axis=-1).sum(axis=1)
    np.testing.assert_allclose(fitness["DISTANCE"], path, rtol=1e-4)
    assert (np.asarray(fitness["DISTANCE"]) > 0).all()


def test_same_key_same_evaluation(population):
    _, _, genomes, evaluate, keys, (fitness, trajectory) = population
    again_fitness, again = evaluate(keys, genomes)
    np.testing.assert_array_equal(again["commands"], trajectory["commands"])
    np.testing.assert_array_equal(again["com_xy"], trajectory["com_xy"])
    np.testing.assert_array_equal(again_fitness["STRAIGHTON"], fitness["STRAIGHTON"])


def test_bad_controller_inputs_raise(population):
    env, params, genomes, _, _, _ = population
    one = jax.tree.map(lambda x: x[0], genomes)
    with pytest.raises(ValueError, match="multiple of the window"):
        evaluate_organism(jax.random.key(0), one, env, params, 95, CONTROLLER)
    with pytest.raises(ValueError, match="leading axis"):
        evaluate_organism(jax.random.key(0), genomes, env, params, STEPS, CONTROLLER)
    with pytest.raises(ValueError, match="5 inputs"):
        ModuleController(net=Izhikevich(n_neurons=3, n_inputs=4))
    with pytest.raises(ValueError, match="table"):
        ModuleController(table=(0.0, 1.0))
    assert jnp.asarray(CONTROLLER.table).shape == (8,)
