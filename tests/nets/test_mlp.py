"""The MLP policy: equal to a float64 NumPy forward pass, QDax's flat layout, options."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets


def numpy_forward(kernels, biases, x, hidden="relu", out="tanh"):
    act = {"relu": lambda v: np.maximum(v, 0.0), "tanh": np.tanh}
    h = np.asarray(x, np.float64)
    for i, (w, b) in enumerate(zip(kernels, biases, strict=True)):
        h = h @ np.asarray(w, np.float64) + np.asarray(b, np.float64)
        h = act[out if i == len(kernels) - 1 else hidden](h)
    return h


@pytest.mark.parametrize("hidden", [(), (8,), (16, 5)])
def test_forward_pass_equals_float64_numpy(hidden):
    net = nets.MLP(n_inputs=4, hidden=hidden, n_outputs=3, w_range=(-2.0, 2.0))
    params = net.random_params(jax.random.key(0))
    x = np.random.default_rng(1).uniform(-1, 1, (50, 4)).astype(np.float32)
    got = jax.vmap(lambda v: net.step(params, net.init(params, None), v)[1])(x)
    want = numpy_forward(params.kernels, params.biases, x)
    np.testing.assert_allclose(np.asarray(got), want, rtol=0, atol=2e-6)
    low, high = net.param_ranges()
    for leaf, lo, hi in zip(
        jax.tree_util.tree_leaves(params),
        jax.tree_util.tree_leaves(low),
        jax.tree_util.tree_leaves(high),
        strict=True,
    ):
        assert np.all((np.asarray(leaf) >= lo) & (np.asarray(leaf) <= hi))


def test_flat_genome_layout_is_qdax_kernel_then_bias_per_layer():
    net = nets.MLP(n_inputs=3, hidden=(4,), n_outputs=2)
    assert net.n_params == 3 * 4 + 4 + 4 * 2 + 2
    genome = jnp.arange(net.n_params, dtype=jnp.float32)
    params = net.from_flat(genome)
    np.testing.assert_array_equal(params.kernels[0], np.arange(12).reshape(3, 4))
    np.testing.assert_array_equal(params.biases[0], np.arange(12, 16))
    np.testing.assert_array_equal(params.kernels[1], np.arange(16, 24).reshape(4, 2))
    np.testing.assert_array_equal(params.biases[1], np.arange(24, 26))


def test_bad_options_name_the_fix():
    with pytest.raises(ValueError, match="choose one of"):
        nets.MLP(n_inputs=2, hidden_activation="gelu")
    with pytest.raises(ValueError, match="'highest'"):
        nets.MLP(n_inputs=2, precision="tf32")
    with pytest.raises(ValueError, match="hidden width"):
        nets.MLP(n_inputs=2, hidden=(0,))
    with pytest.raises(ValueError, match="genome must have shape"):
        nets.MLP(n_inputs=2).from_flat(jnp.zeros(3))


def test_default_precision_is_an_explicit_option_with_the_same_cpu_result():
    fast = nets.MLP(n_inputs=3, hidden=(8,), precision="default")
    full = nets.MLP(n_inputs=3, hidden=(8,))
    params = full.random_params(jax.random.key(2))
    x = jnp.linspace(-1.0, 1.0, 3)
    a = fast.apply(params, x)
    b = full.apply(params, x)
    # Equal on a CPU; on an NVIDIA GPU "default" is TF32 (about 1e-3 relative).
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-3, atol=2e-3)
    dots = [
        e.params["precision"]
        for e in jax.make_jaxpr(fast.apply)(params, x).jaxpr.eqns
        if e.primitive.name == "dot_general"
    ]
    assert dots and all(p is None or p[0] == jax.lax.Precision.DEFAULT for p in dots)
