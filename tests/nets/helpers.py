"""Jitted helpers shared by the nets tests (compiled once per network spec)."""

import jax
import jax.numpy as jnp

_TRAJECTORY = {}


def trajectory(net, params, key, inputs, with_init=False):
    """(states of every step stacked on axis 0, outputs (T, N)) of a rollout.

    With ``with_init`` the start state ``net.init(params, key)`` comes first.
    """
    if net not in _TRAJECTORY:

        def run(params, key, inputs):
            def body(state, x):
                state, out = net.step(params, state, x)
                return state, (state, out)

            init = net.init(params, key)
            return init, *jax.lax.scan(body, init, inputs)[1]

        _TRAJECTORY[net] = jax.jit(run)
    init, states, outs = _TRAJECTORY[net](params, key, jnp.asarray(inputs, jnp.float32))
    return (init, states, outs) if with_init else (states, outs)


_JITTED = {}


def jitted(net, method):
    """``jax.jit`` of ``net.<method>``, compiled once per (spec, method)."""
    if (net, method) not in _JITTED:
        _JITTED[net, method] = jax.jit(getattr(net, method))
    return _JITTED[net, method]


def random_params(net, seed):
    """``net.random_params(jax.random.key(seed))``, jitted."""
    return jitted(net, "random_params")(jax.random.key(seed))


def population_params(net, keys):
    """``vmap(net.random_params)(keys)``, jitted once per spec."""
    if (net, "population") not in _JITTED:
        _JITTED[net, "population"] = jax.jit(jax.vmap(net.random_params))
    return _JITTED[net, "population"](keys)
