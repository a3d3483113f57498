"""Discrete-time additive network (ENS3) vs a float64 NumPy reference.

Tolerance: |error| < 1e-5 * max(|o|, 1) (tanh / sigmoid outputs have scale 1 and cross
zero). Free-running comparisons use contracting networks (w in [-0.5, 0.5]): with the
default w in [-5, 5] a recurrent tanh network is chaotic, float32 rounding (1e-7) grows
to O(1) within 200 steps (as it would between two float64 implementations with a
different summation order), so there the map is compared step by step instead,
from the reference's own states ("teacher-forced").
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from tests.nets import reference as ref
from tests.nets.helpers import jitted, random_params, trajectory


def rel_err(ours, expected):
    ours = np.asarray(ours, np.float64)
    return (np.abs(ours - expected) / np.maximum(np.abs(expected), 1.0)).max()


def reference_rollout(net, params, inputs, o0=None):
    p = ref.to64(params)
    act = p["activation"].astype(int)
    o = np.zeros(net.n_nodes) if o0 is None else o0
    out = []
    for x in inputs.astype(np.float64):
        o = ref.additive_step(o, p["w"], p["b"], act, x, net.n_inputs)
        out.append(o)
    return np.array(out)


def test_matches_reference_free_running():
    net = nets.Additive(8, 3, w_range=(-0.5, 0.5), activation_range=(0, 2))
    for seed in range(4):
        params = random_params(net, seed)
        inputs = np.random.default_rng(seed).uniform(-1, 1, (200, 3)).astype(np.float32)
        _, out = trajectory(net, params, None, inputs)
        assert rel_err(out, reference_rollout(net, params, inputs)) < 1e-5


def test_step_matches_reference_teacher_forced_full_range():
    """w in [-5, 5], tanh and sigmoid (linear units would grow without bound, so
    they are covered by the contracting test): our step from each reference state."""
    net = nets.Additive(8, 3)
    batched = jax.jit(
        jax.vmap(
            lambda p, o, x: net.step(p, nets.AdditiveState(o=o), x)[1], (None, 0, 0)
        )
    )
    for seed in range(4):
        params = random_params(net, seed)
        inputs = np.random.default_rng(seed).uniform(-1, 1, (200, 3)).astype(np.float32)
        expected = reference_rollout(net, params, inputs)
        starts = np.vstack([np.zeros((1, 8)), expected[:-1]]).astype(np.float32)
        ours = batched(params, jnp.asarray(starts), jnp.asarray(inputs))
        # the reference's step from the same float32-rounded states
        p = ref.to64(params)
        act = p["activation"].astype(int)
        one_step = np.array(
            [
                ref.additive_step(o, p["w"], p["b"], act, x, 3)
                for o, x in zip(starts.astype(np.float64), inputs, strict=True)
            ]
        )
        assert rel_err(ours, one_step) < 1e-5


def test_inputs_are_buffers_without_incoming_links():
    net = nets.Additive(5, 2)
    params = random_params(net, 0)
    inputs = np.random.default_rng(0).uniform(-1, 1, (20, 2)).astype(np.float32)
    _, out = trajectory(net, params, None, inputs)
    np.testing.assert_array_equal(np.asarray(out)[:, :2], inputs)
    # rows of the input buffers (their incoming side) have no effect at all
    noisy = params.replace(
        w=params.w.at[:2].set(99.0), b=params.b.at[:2].set(9.0),
        activation=params.activation.at[:2].set(2),
    )  # fmt: skip
    _, out_noisy = trajectory(net, noisy, None, inputs)
    np.testing.assert_array_equal(np.asarray(out_noisy), np.asarray(out))


def test_feed_forward_depth_k_takes_k_steps():
    """Chain input 0 -> node 1 -> node 2 -> node 3 (linear): depth 3 reaches node 3
    exactly 3 steps after the input enters (step index 2 counting from 0)."""
    net = nets.Additive(4, 1, activation_range=(2, 2))
    w = jnp.zeros((4, 4)).at[1, 0].set(1.0).at[2, 1].set(1.0).at[3, 2].set(1.0)
    params = nets.AdditiveParams(
        w=w, b=jnp.zeros(4), activation=jnp.full(4, 2, jnp.int32)
    )
    pulse = np.zeros((6, 1), np.float32)
    pulse[0] = 1.0
    _, out = trajectory(net, params, None, pulse)
    out = np.asarray(out)
    np.testing.assert_array_equal(np.flatnonzero(out[:, 1]), [0])
    np.testing.assert_array_equal(np.flatnonzero(out[:, 2]), [1])
    np.testing.assert_array_equal(np.flatnonzero(out[:, 3]), [2])


def test_self_loop_hysteresis():
    """ENS3's evolved obstacle avoider: a self-inhibitory / self-excitatory output."""
    net = nets.Additive(2, 1, activation_range=(0, 0))
    params = nets.AdditiveParams(
        w=jnp.array([[0.0, 0.0], [1.0, 3.0]]), b=jnp.zeros(2),
        activation=jnp.zeros(2, jnp.int32),
    )  # fmt: skip
    inputs = np.array([[2.0]] * 5 + [[0.0]] * 5 + [[-2.0]] * 5, np.float32)
    _, out = trajectory(net, params, None, inputs)
    out = np.asarray(out)[:, 1]
    assert out[4] > 0.9 and out[9] > 0.9  # stays on when the input goes away
    assert out[14] < -0.9  # switched by the opposite input


def test_activation_codes():
    net = nets.Additive(4, 1)
    params = nets.AdditiveParams(
        w=jnp.zeros((4, 4)).at[1:, 0].set(1.0), b=jnp.zeros(4),
        activation=jnp.array([0, 0, 1, 2], jnp.int32),
    )  # fmt: skip
    _, out = jitted(net, "step")(params, net.init(params, None), jnp.array([0.7]))
    np.testing.assert_allclose(
        np.asarray(out), [0.7, np.tanh(0.7), 1 / (1 + np.exp(-0.7)), 0.7], rtol=1e-6
    )


def test_paper_defaults_via_ranges():
    net = nets.Additive(6, 2, b_range=(0.0, 0.0), activation_range=(0, 0))
    params = random_params(net, 0)
    np.testing.assert_array_equal(np.asarray(params.b), 0.0)
    np.testing.assert_array_equal(np.asarray(params.activation), 0)
    assert net.n_neurons == 6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_nodes": 2}, "must exceed n_inputs"),
        ({"activation_range": (0, 3)}, "activation_range"),
        ({"activation_range": (0.5, 1)}, "activation_range"),
        ({"w_range": (1.0, -1.0)}, "low <= high"),
    ],
)
def test_bad_config_raises(kwargs, message):
    args = {"n_nodes": 5, "n_inputs": 2} | kwargs
    with pytest.raises(ValueError, match=message):
        nets.Additive(**args)
