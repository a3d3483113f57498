"""From a genome to a controller: the genome maps and policies the tasks share.

- ``GenomeMap``: a normalised genome ``g in [-1, 1]^D`` <-> a network's params through a
  ``RealEncoding`` (gene i maps linearly onto the parameter's range), the encoding of
  the papers' GAs (paper 000's ENS3 fixed-topology runs, paper 001's e-puck nets).
- ``Policy``: a controller as two pure functions, ``init(key)`` and
  ``step(state, inputs) -> (state, command, activations)``, decoded from a genome or
  written by hand; every task's rollout drives one.
- ``additive_encoding`` / ``ctrnn_encoding``: an ``Additive`` net with inputs, hidden and
  output nodes and the links that evolve (feed-forward, Elman context or fully
  recurrent: ``additive_weight_mask``), or a fully connected CTRNN, with their maps.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.genome.real import RealEncoding
from jaxevo.nets import CTRNN, Additive, AdditiveParams

RECURRENCES = ("none", "hidden", "full")


class Policy(NamedTuple):
    """A controller as two pure functions (hand-written or decoded from a genome).

    Attributes:
        init: ``init(key) -> state``.
        step: ``step(state, inputs) -> (state, command (2,), activations (A,))``.
    """

    init: Callable[[jax.Array], Any]
    step: Callable[[Any, jax.Array], tuple[Any, jax.Array, jax.Array]]


@dataclasses.dataclass(frozen=True, eq=False)
class GenomeMap:
    """Normalised genome ``g in [-1, 1]^D`` <-> a net's params through a RealEncoding.

    Gene i maps linearly to ``low_i + (g_i + 1) / 2 * (high_i - low_i)``.
    """

    encoding: RealEncoding

    @property
    def size(self) -> int:
        """Number of genes."""
        return self.encoding.size

    def decode(self, genome: jax.Array) -> Any:
        """Genome (D,) in [-1, 1] -> net params (out-of-range genes are clipped, NaN
        genes read as 0)."""
        enc = self.encoding
        g = jnp.clip(jnp.nan_to_num(jnp.asarray(genome, jnp.float32)), -1.0, 1.0)
        return enc.decode(enc.low + 0.5 * (g + 1.0) * (enc.high - enc.low))

    def encode(self, params: Any) -> jax.Array:
        """Net params -> genome (D,) in [-1, 1] (constant genes map to 0)."""
        enc = self.encoding
        value = enc.encode(params)
        span = enc.high - enc.low
        safe = jnp.where(span > 0, span, 1.0)
        return jnp.where(span > 0, 2.0 * (value - enc.low) / safe - 1.0, 0.0)


def additive_weight_mask(
    n_inputs: int, n_hidden: int, n_outputs: int, recurrence: str
) -> np.ndarray:
    """Which weights ``w[i, j]`` (from j to i) of ``additive_encoding``'s net evolve.

    Always input -> hidden, input -> output and hidden -> output; ``recurrence``
    ``"hidden"`` adds every hidden -> hidden link (self-connections included, an Elman
    context), ``"full"`` every link among hidden and output nodes.
    """
    if recurrence not in RECURRENCES:
        raise ValueError(f"recurrence={recurrence!r}; choose one of {RECURRENCES}")
    n = n_inputs + n_hidden + n_outputs
    hidden = slice(n_inputs, n_inputs + n_hidden)
    mask = np.zeros((n, n), bool)
    mask[hidden, :n_inputs] = True
    mask[n_inputs + n_hidden :, : n_inputs + n_hidden] = True
    if recurrence == "hidden":
        mask[hidden, hidden] = True
    elif recurrence == "full":
        mask[n_inputs:, n_inputs:] = True
    return mask


def additive_encoding(
    n_inputs: int,
    n_hidden: int,
    n_outputs: int,
    *,
    recurrence: str,
    bias: bool,
    w_max: float,
    b_max: float,
    activation: int = 0,
) -> tuple[Additive, GenomeMap]:
    """An Additive net (inputs, hidden, outputs in that node order) and its genome map.

    Evolvable: the weights of ``additive_weight_mask(..., recurrence)``; hidden and
    output biases when ``bias``. ``activation`` is the fixed transfer code
    of every node (0 tanh, 1 sigmoid).
    """
    n = n_inputs + n_hidden + n_outputs
    net = Additive(
        n_nodes=n,
        n_inputs=n_inputs,
        w_range=(-w_max, w_max),
        b_range=(-b_max, b_max) if bias else (0.0, 0.0),
        activation_range=(activation, activation),
    )
    w_mask = additive_weight_mask(n_inputs, n_hidden, n_outputs, recurrence)
    b_mask = np.zeros((n,), bool)
    b_mask[n_inputs:] = bias
    evolvable = AdditiveParams(w=w_mask, b=b_mask, activation=np.zeros((n,), bool))
    template = AdditiveParams(
        w=np.zeros((n, n), np.float32),
        b=np.zeros((n,), np.float32),
        activation=np.full((n,), activation, np.int32),
    )
    low, high = net.param_ranges()
    return net, GenomeMap(RealEncoding(template, low, high, evolvable))


def ctrnn_encoding(n_inputs: int, n_neurons: int) -> tuple[CTRNN, GenomeMap]:
    """A fully connected CTRNN (paper-002 ranges, dt = 1 step) and its genome map."""
    net = CTRNN(n_neurons=n_neurons, n_inputs=n_inputs)
    return net, GenomeMap(RealEncoding.from_net(net))


def active_connections(weights: jax.Array, mask: np.ndarray, threshold) -> jax.Array:
    """Number of connections in ``mask`` whose weight exceeds ``threshold`` in size."""
    return jnp.sum((jnp.abs(weights) > threshold) & mask).astype(jnp.float32)
