"""The network contract for every registered dynamics: registry, shapes, ranges, jit,
vmap over a population of 1000, lax.scan, same key -> bit-identical, no NaN/Inf."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from tests.nets.helpers import jitted, population_params, random_params

SPECS = {
    "ctrnn": {"n_neurons": 5, "n_inputs": 3},
    "pnn": {"n_neurons": 8, "n_inputs": 3},
    "izhikevich": {"n_neurons": 5, "n_inputs": 3},
    "additive": {"n_nodes": 8, "n_inputs": 3},
    "mlp": {"n_inputs": 3, "hidden": (6,), "n_outputs": 2},
}
NAMES = sorted(SPECS)
NETS = {name: nets.make(name, **kwargs) for name, kwargs in SPECS.items()}
ROLLOUT = jax.jit(nets.rollout, static_argnums=0)
POP_ROLLOUT = jax.jit(jax.vmap(nets.rollout, in_axes=(None, 0, 0, 0)), static_argnums=0)
T = 20
POP_KEYS = jax.random.split(jax.random.key(3), 1000)


def inputs_for(net, seed, n_steps=T, scale=1.0):
    rng = np.random.default_rng(seed)
    return (scale * rng.uniform(0, 1, (n_steps, net.n_inputs))).astype(np.float32)


def test_registry_builds_each_class():
    assert set(nets.NETWORKS) == set(NAMES)
    for name, net in NETS.items():
        assert isinstance(net, nets.NETWORKS[name])
        assert hash(net) == hash(nets.make(name, **SPECS[name]))


def test_registry_errors():
    with pytest.raises(ValueError, match=r"choose one of \['additive', 'ctrnn'"):
        nets.make("lstm", n_neurons=3, n_inputs=1)
    with pytest.raises(ValueError, match="unknown argument"):
        nets.make("ctrnn", n_neurons=3, n_inputs=1, n_nodes=4)
    with pytest.raises(ValueError, match="missing required"):
        nets.make("pnn", n_neurons=5)


@pytest.mark.parametrize("name", NAMES)
def test_ranges_and_random_params(name):
    net = NETS[name]
    low, high = net.param_ranges()
    params = population_params(net, POP_KEYS)
    single = random_params(net, 0)
    assert jax.tree.structure(low) == jax.tree.structure(single)
    for lo, hi, p, p1 in zip(
        jax.tree.leaves(low), jax.tree.leaves(high), jax.tree.leaves(params),
        jax.tree.leaves(single), strict=True,
    ):  # fmt: skip
        assert lo.shape == hi.shape == p1.shape == p.shape[1:]
        assert lo.dtype == p1.dtype
        assert (np.asarray(p) >= np.asarray(lo)).all()
        assert (np.asarray(p) <= np.asarray(hi)).all()
        if jnp.issubdtype(p.dtype, jnp.integer):  # every discrete value is drawn
            drawn = np.unique(np.asarray(p))
            np.testing.assert_array_equal(
                drawn, np.arange(int(lo.min()), int(hi.max()) + 1)
            )


@pytest.mark.parametrize("name", NAMES)
def test_outputs_float32_of_n_neurons(name):
    net = NETS[name]
    params = random_params(net, 1)
    state = jitted(net, "init")(params, jax.random.key(0))
    new_state, out = jitted(net, "step")(params, state, jnp.ones(net.n_inputs))
    assert out.shape == (net.n_neurons,) and out.dtype == jnp.float32
    assert jax.tree.structure(new_state) == jax.tree.structure(state)
    for a, b in zip(jax.tree.leaves(new_state), jax.tree.leaves(state), strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype


@pytest.mark.parametrize("name", NAMES)
def test_scan_equals_python_loop_of_jitted_steps(name):
    net = NETS[name]
    params = random_params(net, 2)
    key = jax.random.key(5)
    inputs = inputs_for(net, 2)
    _, scanned = ROLLOUT(net, params, key, inputs)
    step = jitted(net, "step")
    state = jitted(net, "init")(params, key)
    looped = []
    for x in inputs:
        state, out = step(params, state, jnp.asarray(x))
        looped.append(np.asarray(out))
    np.testing.assert_allclose(
        np.asarray(scanned), np.array(looped), rtol=1e-6, atol=1e-6
    )


@pytest.mark.parametrize("name", NAMES)
def test_vmap_population_of_1000(name):
    net = NETS[name]
    pop = 1000
    keys = POP_KEYS
    params = population_params(net, keys)
    inputs = np.stack([inputs_for(net, 0)] * pop)
    inputs = (inputs * np.linspace(0.5, 1.5, pop)[:, None, None]).astype(np.float32)
    states, outs = POP_ROLLOUT(net, params, keys, inputs)
    assert outs.shape == (pop, T, net.n_neurons)
    assert np.isfinite(np.asarray(outs)).all()
    for i in (0, 517, 999):
        one = jax.tree.map(lambda x, i=i: np.asarray(x)[i], params)
        _, out_i = ROLLOUT(net, one, keys[i], inputs[i])
        np.testing.assert_allclose(
            np.asarray(outs[i]), np.asarray(out_i), rtol=1e-6, atol=1e-6
        )
    assert np.asarray(outs).std(axis=0).max() > 0  # individuals differ


@pytest.mark.parametrize("name", NAMES)
def test_same_key_bit_identical(name):
    net = NETS[name]
    inputs = inputs_for(net, 4, n_steps=50)
    runs = []
    for _ in range(2):
        params = random_params(net, 11)
        runs.append(ROLLOUT(net, params, jax.random.key(7), inputs))
    for a, b in zip(jax.tree.leaves(runs[0]), jax.tree.leaves(runs[1]), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    other = random_params(net, 12)
    assert any(
        not np.array_equal(np.asarray(a), np.asarray(b))
        for a, b in zip(
            jax.tree.leaves(random_params(net, 11)), jax.tree.leaves(other), strict=True
        )
    )


def test_pnn_init_key_changes_rollout():
    net = NETS["pnn"]
    params = random_params(net, 0)
    inputs = inputs_for(net, 0)
    _, a = ROLLOUT(net, params, jax.random.key(1), inputs)
    _, b = ROLLOUT(net, params, jax.random.key(2), inputs)
    assert not np.array_equal(np.asarray(a), np.asarray(b))


def extreme_params(net, params, scale):
    """Every real weight-like field multiplied to ~scale (discrete fields kept)."""
    changes = {}
    for field in dataclasses.fields(params):
        if field.name in ("w", "w_in", "b"):
            changes[field.name] = getattr(params, field.name) * scale
    return params.replace(**changes)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("scale", [1e6, -1e6])
def test_no_nan_or_inf_for_extreme_weights_and_inputs(name, scale):
    net = NETS[name]
    if name == "additive":  # include linear units, the unbounded case
        net = nets.Additive(8, 3, activation_range=(0, 2))
    params = extreme_params(net, random_params(net, 0), scale)
    for input_scale in (1e6, -1e6):
        inputs = inputs_for(net, 0, n_steps=200, scale=input_scale)
        state, outs = ROLLOUT(net, params, jax.random.key(0), inputs)
        for leaf in jax.tree.leaves((state, outs)):
            assert np.isfinite(np.asarray(leaf)).all()


@pytest.mark.parametrize("name", NAMES)
def test_wrong_shapes_raise(name):
    net = NETS[name]
    params = random_params(net, 0)
    state = jitted(net, "init")(params, jax.random.key(0))
    with pytest.raises(ValueError, match="inputs must have shape"):
        net.step(params, state, jnp.ones(net.n_inputs + 1))
    with pytest.raises(ValueError, match="inputs_seq must have shape"):
        nets.rollout(net, params, jax.random.key(0), jnp.ones((4, net.n_inputs + 1)))
    size = {"additive": "n_nodes", "mlp": "n_outputs"}.get(name, "n_neurons")
    other = nets.make(name, **(SPECS[name] | {size: SPECS[name][size] + 1}))
    with pytest.raises(ValueError, match="must have shape"):
        net.step(random_params(other, 0), state, jnp.ones(net.n_inputs))
