"""CTRNN (paper 002 eq. 2 and the Beer variant) vs a float64 NumPy reference.

Tolerance: relative error < 1e-5 on the activations A, and on the potentials y
relative to max(|y|, 1) (y crosses zero, where a pure relative error is undefined).
With tau in [1, 70] and dt = 1 the Euler map contracts, so float32 errors do not grow
over the 200 steps (the observed worst case is ~4e-6).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.nets._common import STATE_BOUND
from tests.nets import reference as ref
from tests.nets.helpers import jitted, random_params, trajectory

ROLLOUT = jax.jit(nets.rollout, static_argnums=0)


def reference_rollout(params, inputs, dt, variant):
    p = ref.to64(params)
    y = np.zeros(len(p["tau"]))
    ys, acts = [], []
    for x in inputs.astype(np.float64):
        y, act = ref.ctrnn_step(
            y, p["tau"], p["theta"], p["w"], p["w_in"], p["gain"], x, dt, variant
        )
        ys.append(y)
        acts.append(act)
    return np.array(ys), np.array(acts)


@pytest.mark.parametrize(
    "net",
    [
        nets.CTRNN(5, 6),
        nets.CTRNN(5, 6, dt=0.5, tau_range=(1.0, 5.0)),
        nets.CTRNN(5, 6, variant="beer", gain_range=(0.5, 2.0)),
    ],
    ids=["paper", "paper-dt0.5", "beer"],
)
def test_matches_reference(net):
    for seed in range(4):
        params = random_params(net, seed)
        inputs = np.random.default_rng(seed).uniform(0, 1, (200, 6)).astype(np.float32)
        states, acts = trajectory(net, params, jax.random.key(0), inputs)
        ys_ref, acts_ref = reference_rollout(params, inputs, net.dt, net.variant)
        acts = np.asarray(acts, np.float64)
        assert (np.abs(acts - acts_ref) / acts_ref).max() < 1e-5
        ys = np.asarray(states.y, np.float64)
        assert (np.abs(ys - ys_ref) / np.maximum(np.abs(ys_ref), 1.0)).max() < 1e-5


def test_beer_variant_differs_from_paper():
    paper, beer = nets.CTRNN(3, 2), nets.CTRNN(3, 2, variant="beer")
    params = random_params(paper, 1)
    inputs = jnp.ones((5, 2))
    _, a_paper = ROLLOUT(paper, params, None, inputs)
    _, a_beer = ROLLOUT(beer, params, None, inputs)
    assert np.abs(np.asarray(a_paper) - np.asarray(a_beer)).max() > 1e-3


def test_initial_state_is_zero_and_outputs_are_activations():
    net = nets.CTRNN(4, 2)
    params = random_params(net, 2)
    state = net.init(params, jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(state.y), np.zeros(4, np.float32))
    new, out = jitted(net, "step")(params, state, jnp.zeros(2))
    expected = jax.nn.sigmoid(new.y - params.theta)
    np.testing.assert_allclose(np.asarray(out), np.asarray(expected), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(new.a), np.asarray(out))


@pytest.mark.parametrize("variant", ["paper", "beer"])
def test_state_keeps_the_activation_of_its_potentials(variant):
    """state.a caches A(y): equal to the activation recomputed from state.y at every
    step (float32, rtol 1e-6), and ``state_from_potentials`` rebuilds it."""
    net = nets.CTRNN(5, 6, variant=variant, gain_range=(0.5, 2.0))
    params = random_params(net, 3)
    inputs = np.random.default_rng(3).uniform(0, 1, (50, 6)).astype(np.float32)
    init, states, acts = trajectory(net, params, None, inputs, with_init=True)
    recomputed = jax.vmap(lambda y: net.activation(params, y))(states.y)
    np.testing.assert_allclose(np.asarray(states.a), np.asarray(recomputed), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(states.a), np.asarray(acts))
    np.testing.assert_allclose(
        np.asarray(init.a), np.asarray(net.activation(params, jnp.zeros(5))), rtol=1e-6
    )
    rebuilt = net.state_from_potentials(params, states.y[10])
    np.testing.assert_allclose(np.asarray(rebuilt.a), np.asarray(acts[10]), rtol=1e-6)


def test_unstable_step_saturates_instead_of_overflowing():
    """dt > 2 tau: Euler oscillates with growing amplitude; the state saturates."""
    net = nets.CTRNN(3, 1, dt=1.0, tau_range=(0.2, 0.2))
    params = random_params(net, 0)
    state, acts = ROLLOUT(net, params, None, jnp.ones((200, 1)))
    assert np.isfinite(np.asarray(acts)).all()
    assert np.abs(np.asarray(state.y)).max() == pytest.approx(STATE_BOUND)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": 0.0}, "dt must be"),
        ({"dt": -1.0}, "dt must be"),
        ({"dt": float("nan")}, "dt must be"),
        ({"variant": "euler"}, "choose one of"),
        ({"tau_range": (5.0, 1.0)}, "low <= high"),
        ({"tau_range": (0.0, 1.0)}, "tau_range must be > 0"),
        ({"n_neurons": 0}, "n_neurons must be"),
    ],
)
def test_bad_config_raises(kwargs, message):
    args = {"n_neurons": 3, "n_inputs": 1} | kwargs
    with pytest.raises(ValueError, match=message):
        nets.CTRNN(**args)
