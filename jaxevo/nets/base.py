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


# Steps per iteration of a rollout's time loop on an accelerator. On an H100 a 10-neuron
# CTRNN population of 10,000 ran 5.5x faster unrolled 10 times (Izhikevich 7x): the
# loop's per-iteration overhead exceeds a small network's work (bench/scan_unroll.py).
ACCELERATOR_UNROLL = 10


def default_unroll(n_steps: int) -> int:
    """Unroll factor of a time loop of ``n_steps``: 1 on the CPU, where unrolling slows
    the program down (Izhikevich, pop 1,000: 1.6x slower at 4, 5.7x at 25) and would
    change nothing else, ``ACCELERATOR_UNROLL`` elsewhere."""
    if jax.default_backend() == "cpu":
        return 1
    return max(1, min(ACCELERATOR_UNROLL, n_steps))


def rollout(
    net: Network,
    params: PyTree,
    key: PRNGKey,
    inputs_seq: jax.Array,
    unroll: int | None = None,
) -> tuple[Any, jax.Array]:
    """Run ``net`` from ``init(params, key)`` over ``inputs_seq`` (T, n_inputs).

    ``unroll``: steps per iteration of the ``lax.scan`` (None: ``default_unroll``); the
    steps computed are the same.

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

    if unroll is None:
        unroll = default_unroll(inputs_seq.shape[0])
    return jax.lax.scan(body, state, inputs_seq, unroll=unroll)
