"""Plastic network (paper 002 eq. 3-4, four Hebb rules) vs a float64 NumPy reference.

Tolerance: activations relative error < 1e-5; weights absolute error < 1e-5 on their
[0, 1] scale (some weights decay towards 0, e.g. to 1e-68 in float64, which float32
flushes to 0: a pure relative error is meaningless there). The rules are contracting
maps on [0, 1], so errors stay at the rounding level (~6e-7 observed) over 200 steps.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.nets.pnn import hebb_delta
from tests.nets import reference as ref
from tests.nets.helpers import jitted, random_params, trajectory

NET = nets.PNN(12, 6)  # paper 002: 6 sensory + bias, 4 hidden, 1 motor


def reference_rollout(net, params, w0, inputs):
    p = ref.to64(params)
    a = np.zeros(net.n_neurons)
    if net.has_bias:
        a[net.n_inputs] = 1.0
    w = np.asarray(w0, np.float64)
    acts, weights = [], []
    for x in inputs.astype(np.float64):
        a, w = ref.pnn_step(
            a, w, p["sign"], p["rule"], p["eta"], x, net.n_inputs, net.has_bias
        )
        acts.append(a)
        weights.append(w)
    return np.array(acts), np.array(weights)


def check_against_reference(net, params, seed):
    key = jax.random.key(100 + seed)
    inputs = np.random.default_rng(seed).uniform(0, 1, (200, net.n_inputs))
    inputs = inputs.astype(np.float32)
    init, states, acts = trajectory(net, params, key, inputs, with_init=True)
    acts_ref, w_ref = reference_rollout(net, params, init.w, inputs)
    acts = np.asarray(acts, np.float64)
    assert (np.abs(acts - acts_ref) / acts_ref).max() < 1e-5
    np.testing.assert_allclose(np.asarray(states.w), w_ref, rtol=0, atol=1e-5)
    return w_ref


@pytest.mark.parametrize("rule", range(4), ids=nets.PNN_RULES)
def test_each_hebb_rule_matches_reference(rule):
    for seed in range(2):
        params = random_params(NET, seed)
        params = params.replace(
            rule=jnp.full((12,), rule, jnp.int32), eta=jnp.full((12,), 0.6)
        )
        w_ref = check_against_reference(NET, params, seed)
        assert np.abs(w_ref[-1] - w_ref[0]).max() > 0.1  # the rule did change w


@pytest.mark.parametrize("has_bias", [True, False])
def test_mixed_networks_match_reference(has_bias):
    net = NET if has_bias else nets.PNN(12, 6, has_bias=False)
    for seed in range(3):
        check_against_reference(net, random_params(net, seed), seed)


def test_hebb_delta_matches_scalar_formulas():
    grid = np.linspace(0, 1, 6)
    w, x, y = (g.ravel() for g in np.meshgrid(grid, grid, grid, indexing="ij"))
    for rule in range(4):
        ours = np.asarray(
            hebb_delta(jnp.int32(rule), *(jnp.float32(v) for v in (w, x, y)))
        )
        expected = [ref.hebb(rule, *args) for args in zip(w, x, y, strict=True)]
        np.testing.assert_allclose(ours, expected, rtol=1e-5, atol=1e-6)


def test_inputs_are_halved_for_learning_only():
    """3 neurons: sensory 0, bias 1, motor 2; plain rule, eta 1, all signs +."""
    net = nets.PNN(3, 1)
    params = nets.PNNParams(
        sign=jnp.ones(3), rule=jnp.zeros(3, jnp.int32), eta=jnp.ones(3)
    )
    w0 = jnp.full((3, 3), 0.05)
    state = nets.PNNState(a=jnp.array([0.0, 1.0, 0.0]), w=w0)
    new, out = jax.jit(net.step)(params, state, jnp.array([0.8]))
    a = np.asarray(out)
    sig = 1 / (1 + np.exp(-0.05))  # sigma(w @ a(0)), a(0) = (0, 1, 0)
    np.testing.assert_allclose(a, [sig + 0.8, 1.0, sig], rtol=1e-6)
    # synapse sensory(0) -> motor(2): x = a_0 / 2, y = a_2.
    expected = 0.05 + (1 - 0.05) * (a[0] / 2) * a[2]
    assert float(new.w[2, 0]) == pytest.approx(expected, rel=1e-6)
    # synapse motor(2) -> sensory(0): x = a_2, y = a_0 / 2.
    assert float(new.w[0, 2]) == pytest.approx(expected, rel=1e-6)
    # bias(1) -> motor(2): x = 1, not halved.
    assert float(new.w[2, 1]) == pytest.approx(0.05 + 0.95 * a[2], rel=1e-6)


def test_sign_is_per_presynaptic_neuron():
    net = nets.PNN(3, 1)
    state = nets.PNNState(a=jnp.array([1.0, 1.0, 0.0]), w=jnp.full((3, 3), 0.5))
    base = nets.PNNParams(
        sign=jnp.ones(3), rule=jnp.zeros(3, jnp.int32), eta=jnp.zeros(3)
    )
    step = jax.jit(net.step)
    _, out_pos = step(base, state, jnp.zeros(1))
    _, out_neg = step(
        base.replace(sign=jnp.array([-1.0, 1.0, 1.0])), state, jnp.zeros(1)
    )
    # neuron 0 inhibits everyone: motor net input drops from 0.5 + 0.5 to -0.5 + 0.5.
    assert float(out_pos[2]) == pytest.approx(1 / (1 + np.exp(-1.0)), rel=1e-6)
    assert float(out_neg[2]) == pytest.approx(0.5, rel=1e-6)


def test_weights_stay_in_unit_interval_and_activation_ranges():
    net = nets.PNN(12, 6)
    for seed in range(3):
        params = random_params(net, seed)
        rng = np.random.default_rng(seed)
        inputs = rng.uniform(0, 1, (300, 6)).astype(np.float32)
        states, acts = trajectory(net, params, jax.random.key(seed), inputs)
        w = np.asarray(states.w)
        assert w.min() >= 0.0 and w.max() <= 1.0
        acts = np.asarray(acts)
        assert (acts[:, :6] >= 0).all() and (acts[:, :6] <= 2).all()
        np.testing.assert_array_equal(acts[:, 6], 1.0)  # bias neuron
        assert (acts[:, 7:] >= 0).all() and (acts[:, 7:] <= 1).all()


def test_init_weights_uniform_in_paper_range_and_keyed():
    params = random_params(NET, 0)
    w1 = np.asarray(jitted(NET, "init")(params, jax.random.key(1)).w)
    w1_again = np.asarray(jitted(NET, "init")(params, jax.random.key(1)).w)
    w2 = np.asarray(jitted(NET, "init")(params, jax.random.key(2)).w)
    np.testing.assert_array_equal(w1, w1_again)
    assert not np.array_equal(w1, w2)
    for w in (w1, w2):
        assert w.shape == (12, 12) and w.min() >= 0.0 and w.max() <= 0.1
        # 144 draws of U[0, 0.1]: mean 0.05, sd of the mean 0.0024 -> 5-sigma bounds.
        assert abs(w.mean() - 0.05) < 0.012
    state = jitted(NET, "init")(params, jax.random.key(1))
    np.testing.assert_array_equal(np.asarray(state.a)[6], 1.0)


def test_random_params_use_paper_values():
    keys = jax.random.split(jax.random.key(0), 200)
    params = jax.jit(jax.vmap(NET.random_params))(keys)
    assert set(np.unique(np.asarray(params.sign))) == {-1.0, 1.0}
    assert set(np.unique(np.asarray(params.rule))) == {0, 1, 2, 3}
    np.testing.assert_allclose(
        np.unique(np.asarray(params.eta)), nets.PNN_ETA_VALUES, rtol=1e-6
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_neurons": 7}, "must exceed n_inputs"),
        ({"eta_values": (0.0, 2.0)}, "eta_values"),
        ({"init_w_range": (0.0, 2.0)}, "init_w_range"),
        ({"has_bias": 1}, "has_bias"),
    ],
)
def test_bad_config_raises(kwargs, message):
    args = {"n_neurons": 12, "n_inputs": 6} | kwargs
    with pytest.raises(ValueError, match=message):
        nets.PNN(**args)
