"""The network contract shared by every dynamics in ``jaxevo.nets``, and ``rollout``.

A network is a frozen (hashable) dataclass spec, usable as a static jit argument, with
``init(params, key) -> state``, ``step(params, state, inputs) -> (state, outputs)``
(inputs ``(n_inputs,)``, outputs float32 ``(n_neurons,)``), ``param_ranges() ->
(low, high)`` and ``random_params(key) -> params``. Params and states are
``flax.struct.dataclass`` pytrees, so every function vmaps over a population and runs
inside ``lax.scan``. ``param_ranges`` returns params
pytrees of constant NumPy arrays (integer dtype for discrete fields such as Hebb rules
and activation codes); ``random_params`` draws all fields from one key.
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp

from jaxevo.types import PRNGKey, PyTree


class Network(Protocol):
    """Structural type of a jaxevo network spec."""

    n_neurons: int
    n_inputs: int

    def init(self, params: PyTree, key: PRNGKey) -> PyTree: ...

    def step(
        self, params: PyTree, state: PyTree, inputs: jax.Array
    ) -> tuple[PyTree, jax.Array]: ...

    def param_ranges(self) -> tuple[PyTree, PyTree]: ...

    def random_params(self, key: PRNGKey) -> PyTree: ...


def rollout(
    net: Network, params: PyTree, key: PRNGKey, inputs_seq: jax.Array
) -> tuple[Any, jax.Array]:
    """Run ``net`` from ``init(params, key)`` over ``inputs_seq`` (T, n_inputs).

    Returns:
      (final state, outputs of every step, float32 (T, n_neurons)).
    """
    inputs_seq = jnp.asarray(inputs_seq, jnp.float32)
    if inputs_seq.ndim != 2 or inputs_seq.shape[1] != net.n_inputs:
        raise ValueError(
            f"rollout: inputs_seq must have shape (T, {net.n_inputs}), "
            f"got {inputs_seq.shape}"
        )
    state = net.init(params, key)

    def body(st, x):
        return net.step(params, st, x)

    return jax.lax.scan(body, state, inputs_seq)
