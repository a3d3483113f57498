"""Feed-forward multilayer perceptron, the stateless policy of the QD / RL literature.

``h_0 = x``, ``h_{l+1} = f_l(h_l @ W_l + b_l)`` with ``W_l`` of shape (in, out): ReLU (or
tanh / sigmoid) hidden layers and a tanh output by default, QDax's ``MLP`` (the policy of
Kheperax and of most MAP-Elites robotics benchmarks). It follows the network contract of
``jaxevo.nets.base`` with an empty state, so it plugs into every task and decoder the
recurrent dynamics do; ``n_neurons`` is the number of outputs.

Its products are full float32 by default. ``precision="default"`` trades that for the
backend's fastest float32 product (TF32 on NVIDIA GPUs), which pays off only for wide
layers (hundreds of units) on a GPU; results then differ from a CPU run's in the third
significant digit, so it is an explicit choice, never the default.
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
    uniform_fields,
)
from jaxevo.numerics import check_precision, matmul

MLP_ACTIVATIONS = {
    "relu": jax.nn.relu,
    "tanh": jnp.tanh,
    "sigmoid": jax.nn.sigmoid,
    "linear": lambda x: x,
}


@struct.dataclass
class MLPParams:
    """Kernels ``(in, out)`` and biases ``(out,)`` of every layer, input side first."""

    kernels: tuple[jax.Array, ...]
    biases: tuple[jax.Array, ...]


@struct.dataclass
class MLPState:
    """An MLP has no state; the empty pytree keeps the ``init`` / ``step`` contract."""


@dataclass(frozen=True)
class MLP:
    """MLP spec: layer sizes, activations, weight range and matmul precision.

    Attributes:
        n_inputs: inputs per step.
        hidden: hidden layer widths, e.g. ``(8,)``; ``()`` is a single linear layer.
        n_outputs: outputs (``n_neurons`` of the contract).
        hidden_activation, output_activation: one of ``MLP_ACTIVATIONS``.
        w_range: range of every kernel and bias entry (``param_ranges``).
        precision: ``"highest"`` (full float32 on every backend) or ``"default"``.
    """

    n_inputs: int
    hidden: tuple[int, ...] = (8,)
    n_outputs: int = 2
    hidden_activation: str = "relu"
    output_activation: str = "tanh"
    w_range: tuple[float, float] = (-1.0, 1.0)
    precision: str = "highest"

    def __post_init__(self):
        check_size("MLP", "n_inputs", self.n_inputs, 1)
        check_size("MLP", "n_outputs", self.n_outputs, 1)
        hidden = self.hidden
        if not isinstance(hidden, tuple | list):
            raise ValueError(f"MLP: hidden must be a tuple of ints, got {hidden!r}")
        for width in hidden:
            check_size("MLP", "hidden width", width, 1)
        object.__setattr__(self, "hidden", tuple(int(w) for w in hidden))
        for name in ("hidden_activation", "output_activation"):
            if getattr(self, name) not in MLP_ACTIVATIONS:
                raise ValueError(
                    f"MLP: {name}={getattr(self, name)!r}; choose one of "
                    f"{sorted(MLP_ACTIVATIONS)}"
                )
        object.__setattr__(self, "w_range", check_range("MLP", "w_range", self.w_range))
        check_precision(self.precision, "MLP")

    @property
    def n_neurons(self) -> int:
        return self.n_outputs

    @property
    def layer_shapes(self) -> list[tuple[int, int]]:
        """Kernel shapes ``(in, out)``, input layer first."""
        sizes = [self.n_inputs, *self.hidden, self.n_outputs]
        return list(zip(sizes[:-1], sizes[1:], strict=True))

    @property
    def n_params(self) -> int:
        """Kernel and bias entries in all (the genome length of a direct encoding)."""
        return sum(a * b + b for a, b in self.layer_shapes)

    def param_ranges(self) -> tuple[MLPParams, MLPParams]:
        """(low, high) params pytrees: ``w_range`` for every entry."""

        def bound(k):
            value = self.w_range[k]
            return MLPParams(
                kernels=tuple(full(s, value) for s in self.layer_shapes),
                biases=tuple(full((s[1],), value) for s in self.layer_shapes),
            )

        return bound(0), bound(1)

    def random_params(self, key: jax.Array) -> MLPParams:
        """Parameters drawn uniformly in ``param_ranges``."""
        specs = [(s, self.w_range) for s in self.layer_shapes]
        specs += [((s[1],), self.w_range) for s in self.layer_shapes]
        drawn = uniform_fields(key, specs)
        n = len(self.layer_shapes)
        return MLPParams(kernels=tuple(drawn[:n]), biases=tuple(drawn[n:]))

    def from_flat(self, genome: jax.Array) -> MLPParams:
        """Params from a flat vector laid out as QDax's: for each layer its kernel
        (row-major ``(in, out)``) then its bias."""
        check_shape("MLP", "genome", genome, (self.n_params,))
        genome = jnp.asarray(genome, jnp.float32)
        kernels, biases, offset = [], [], 0
        for a, b in self.layer_shapes:
            kernels.append(genome[offset : offset + a * b].reshape(a, b))
            offset += a * b
            biases.append(genome[offset : offset + b])
            offset += b
        return MLPParams(kernels=tuple(kernels), biases=tuple(biases))

    def init(self, params: MLPParams, key: jax.Array) -> MLPState:
        """The empty state (nothing to initialise; the key is unused)."""
        del params, key
        return MLPState()

    def apply(self, params: MLPParams, inputs: jax.Array) -> jax.Array:
        """Outputs (n_outputs,) for ``inputs`` (..., n_inputs); batch axes broadcast."""
        precision = check_precision(self.precision, "MLP")
        h = jnp.asarray(inputs, jnp.float32)
        last = len(params.kernels) - 1
        for i, (w, b) in enumerate(zip(params.kernels, params.biases, strict=True)):
            h = matmul(h, w, precision) + b
            name = self.output_activation if i == last else self.hidden_activation
            h = MLP_ACTIVATIONS[name](h)
        return h

    def step(
        self, params: MLPParams, state: MLPState, inputs: jax.Array
    ) -> tuple[MLPState, jax.Array]:
        """One forward pass; returns (the empty state, outputs)."""
        check_shape("MLP", "inputs", inputs, (self.n_inputs,))
        if len(params.kernels) != len(self.layer_shapes):
            raise ValueError(
                f"MLP: params have {len(params.kernels)} layers, the spec "
                f"{len(self.layer_shapes)}"
            )
        for i, (w, b, shape) in enumerate(
            zip(params.kernels, params.biases, self.layer_shapes, strict=True)
        ):
            check_shape("MLP", f"kernel {i}", w, shape)
            check_shape("MLP", f"bias {i}", b, (shape[1],))
        return state, self.apply(params, inputs)
