"""Discrete-time additive network: ENS3 neuromodules, Elman and feed-forward nets.

Paper 000 (the ENS3 paper, section 2): "standard additive neurons
with sigmoidal transfer functions for output and internal units, and simply buffers as
input units" (tanh, bias terms zero; any recurrence and self-connections allowed; no
connections *into* input units). In discrete time, with ``N = n_nodes`` and nodes
``0 .. n_inputs-1`` the input buffers::

    o(t + 1) = f(w @ o(t) + b)

Exact update order of one step: (1) the current inputs are written into the buffers,
``o[:n_inputs] = inputs(t)``; (2) every other node is computed from that full vector,
``o_i <- f_i(sum_j w_ij o_j + b_i)``, i.e. from the *current* inputs and the *previous*
activities of the non-input nodes. A signal therefore crosses one layer of links per
step: a feed-forward path of depth k (input -> ... -> output over k links) reaches the
output k steps after the input enters, as in the paper's discrete-time model, and a
layered feed-forward net is the special case of a ``w`` with only forward links.
Rows ``0 .. n_inputs-1`` of ``w``, ``b`` and ``activation`` (the buffers' incoming side)
are ignored. ``w[i, j]`` is the weight from node j to node i.

``activation`` is an int32 code per node: 0 tanh, 1 logistic sigmoid, 2 linear
(identity). Linear units with recurrence can grow without bound; their pre-activations
saturate at ``+-STATE_BOUND`` instead of overflowing. The step returns the new ``o``
(all nodes, buffers included). ``init`` sets ``o = 0``.

Default ranges: w [-5, 5], b [-1, 1] (paper: biases zero; pass ``b_range=(0, 0)``),
activation codes {0, 1} (tanh or sigmoid; ``activation_range=(0, 0)`` is the paper's
all-tanh net).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.nets._common import (
    check_range,
    check_shape,
    check_size,
    full,
    saturate,
    uniform_fields,
)
from jaxevo.numerics import matmul

ACTIVATIONS = ("tanh", "sigmoid", "linear")


@struct.dataclass
class AdditiveParams:
    """Weights w (N, N), biases b (N,), activation codes (N,) int32 (see ACTIVATIONS)."""

    w: jax.Array
    b: jax.Array
    activation: jax.Array


@struct.dataclass
class AdditiveState:
    """Node outputs ``o`` (N,); the first ``n_inputs`` hold the last inputs."""

    o: jax.Array


def apply_activation(code: jax.Array, x: jax.Array) -> jax.Array:
    """Per-element transfer function: 0 tanh, 1 sigmoid, anything else linear."""
    return jnp.where(code == 0, jnp.tanh(x), jnp.where(code == 1, jax.nn.sigmoid(x), x))


@dataclass(frozen=True)
class Additive:
    """Additive network spec: ``n_nodes`` in total, the first ``n_inputs`` are buffers."""

    n_nodes: int
    n_inputs: int
    w_range: tuple[float, float] = (-5.0, 5.0)
    b_range: tuple[float, float] = (-1.0, 1.0)
    activation_range: tuple[int, int] = (0, 1)

    def __post_init__(self):
        check_size("Additive", "n_nodes", self.n_nodes, 1)
        check_size("Additive", "n_inputs", self.n_inputs, 0)
        if self.n_nodes <= self.n_inputs:
            raise ValueError(
                f"Additive: n_nodes ({self.n_nodes}) must exceed n_inputs "
                f"({self.n_inputs}): the first n_inputs nodes are input buffers"
            )
        for name in ("w_range", "b_range"):
            object.__setattr__(
                self, name, check_range("Additive", name, getattr(self, name))
            )
        low, high = check_range("Additive", "activation_range", self.activation_range)
        if low != int(low) or high != int(high) or low < 0 or high >= len(ACTIVATIONS):
            raise ValueError(
                f"Additive: activation_range must be integer codes in "
                f"0..{len(ACTIVATIONS) - 1} ({', '.join(ACTIVATIONS)}), "
                f"got {self.activation_range!r}"
            )
        object.__setattr__(self, "activation_range", (int(low), int(high)))

    @property
    def n_neurons(self) -> int:
        """Length of the output vector (= ``n_nodes``), as for the other nets."""
        return self.n_nodes

    def param_ranges(self) -> tuple[AdditiveParams, AdditiveParams]:
        """(low, high) params pytrees; activation codes as int32."""
        n = self.n_nodes

        def bound(k):
            return AdditiveParams(
                w=full((n, n), self.w_range[k]),
                b=full((n,), self.b_range[k]),
                activation=full((n,), self.activation_range[k], jnp.int32),
            )

        return bound(0), bound(1)

    def random_params(self, key: jax.Array) -> AdditiveParams:
        """Weights and biases uniform in their ranges, activation codes uniform."""
        n = self.n_nodes
        low, high = self.activation_range
        w, b, act = uniform_fields(
            key,
            [((n, n), self.w_range), ((n,), self.b_range), ((n,), (low, high + 1))],
        )
        activation = jnp.clip(jnp.floor(act), low, high).astype(jnp.int32)
        return AdditiveParams(w=w, b=b, activation=activation)

    def init(self, params: AdditiveParams, key: jax.Array) -> AdditiveState:
        """``o = 0`` (the key is unused)."""
        del key
        return AdditiveState(o=jnp.zeros(jnp.shape(params.b), jnp.float32))

    def step(
        self, params: AdditiveParams, state: AdditiveState, inputs: jax.Array
    ) -> tuple[AdditiveState, jax.Array]:
        """Write inputs into the buffers, then update every other node once."""
        self._check(params, state, inputs)
        n_in = self.n_inputs
        inputs = jnp.asarray(inputs, jnp.float32)
        o = jnp.concatenate([inputs, state.o[n_in:]])
        net = saturate(matmul(params.w[n_in:], o) + params.b[n_in:])
        hidden = apply_activation(jnp.round(params.activation[n_in:]), net)
        o = jnp.concatenate([inputs, hidden])
        return AdditiveState(o=o), o

    def _check(self, params: AdditiveParams, state: AdditiveState, inputs) -> None:
        n = self.n_nodes
        check_shape("Additive", "params.w", params.w, (n, n))
        check_shape("Additive", "params.b", params.b, (n,))
        check_shape("Additive", "params.activation", params.activation, (n,))
        check_shape("Additive", "state.o", state.o, (n,))
        check_shape("Additive", "inputs", inputs, (self.n_inputs,))
