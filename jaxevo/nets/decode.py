"""Motor mappings and spike-window decoding used by the papers.

- ``rectify``: ENS3 (paper 000, section 3): ``m_i = 0 if out_i < 0 else out_i``.
- ``binary_direction`` / ``centered_speed``: paper 002 (section 3.1): one motor neuron
  drives both wheels, "activations above 0.5 correspond to forward motion, below 0.5 to
  backward motion (the closer to 1 or 0, the faster)".
- Spike windows: paper 003 (the SNN-CPG organisms thesis, "From Spike to Numeric Value"
  and Algorithms 3.4 / 3.5). The spikes of n output neurons are counted over a window
  (5 steps for the sine generator, 10 ticks for the organisms); neuron k gives bit k,
  set when its count exceeds ``threshold``; the bits form the index
  ``bit_0 + 2 bit_1 + 4 bit_2 + ...`` (bit 0 = first output neuron, least significant,
  as in ``f[spikes0 + 2*spikes1 + 4*spikes2]``) into a fixed table of 2^n values.
  The text says "more than one spike" (``threshold=1``); Algorithm 3.5 tests
  ``spikes > 0`` (``threshold=0``), and Algorithm 3.4's ``if (spike > 1) spike = 1``
  followed by indexing with ``spike`` is also equivalent to ``threshold=0``.

``SINE_TABLE`` is Algorithm 3.4's ``sig[spike0 + 2*spike1] * val[spike2]`` with
``sig = {0.0, -1.0, 1.0, 0.0}`` and ``val = {0.7, 1.0}``, laid out by the same index,
``SINE_TABLE[i] = sig[i % 4] * val[i // 4]``. ``LOCOMOTION_TABLE`` is Algorithm 3.5's
``f``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp

SINE_AMPLITUDE = (0.0, -1.0, 1.0, 0.0)
SINE_SCALE = (0.7, 1.0)
SINE_TABLE = tuple(
    SINE_AMPLITUDE[i % 4] * SINE_SCALE[i // 4] for i in range(8)
)  # (0.0, -0.7, 0.7, 0.0, 0.0, -1.0, 1.0, 0.0)
LOCOMOTION_TABLE = (-0.3, 0.3, 0.0, 0.6, -0.6, 0.0, 1.0, -1.0)


def rectify(out: jax.Array) -> jax.Array:
    """ENS3 motor mapping ``max(out, 0)``."""
    return jnp.maximum(out, 0.0)


def binary_direction(out: jax.Array, threshold: float = 0.5) -> jax.Array:
    """+1 (forward) where ``out > threshold``, else -1 (backward), float32."""
    return jnp.where(out > threshold, 1.0, -1.0).astype(jnp.float32)


def centered_speed(out: jax.Array) -> jax.Array:
    """Signed speed ``2 * out - 1`` of a sigmoid motor neuron (0.5 = stop)."""
    return 2.0 * out - 1.0


def spike_bits(spike_counts: jax.Array, threshold: float = 0) -> jax.Array:
    """Bits (int32 0/1) where the spike count exceeds ``threshold``."""
    return (spike_counts > threshold).astype(jnp.int32)


def bits_to_index(bits: jax.Array) -> jax.Array:
    """Index ``sum_k bits[..., k] * 2**k`` (bit 0 least significant), int32."""
    bits = jnp.asarray(bits).astype(jnp.int32)
    weights = jnp.left_shift(1, jnp.arange(bits.shape[-1], dtype=jnp.int32))
    return jnp.sum(bits * weights, axis=-1)


def decode_table(bits: jax.Array, table: Sequence[float] | jax.Array) -> jax.Array:
    """Table value selected by the bit vector (last axis of ``bits``), float32."""
    table = jnp.asarray(table, jnp.float32)
    n_bits = jnp.shape(bits)[-1]
    if table.shape != (2**n_bits,):
        raise ValueError(
            f"decode_table: {n_bits} bits need a table of {2**n_bits} values, "
            f"got shape {table.shape}"
        )
    return table[bits_to_index(bits)]


def spike_window(
    net: Any,
    params: Any,
    state: Any,
    inputs: jax.Array,
    *,
    window: int,
    output_idx: Sequence[int],
    table: Sequence[float] | jax.Array,
    threshold: float = 0,
) -> tuple[Any, jax.Array, jax.Array]:
    """Run a spiking net ``window`` steps (lax.scan) and decode its output spikes.

    Args:
      net, params, state: a network spec whose outputs are spikes (Izhikevich), its
        params and current state.
      inputs: ``(n_inputs,)`` held constant over the window, or ``(window, n_inputs)``.
      window: number of steps counted (paper 003: 5 for the sine, 10 for organisms).
      output_idx: neuron indices of the output bits, bit 0 first.
      table: ``2 ** len(output_idx)`` values, e.g. SINE_TABLE or LOCOMOTION_TABLE.
      threshold: a bit is set when its neuron spiked more than ``threshold`` times.

    Returns:
      (state after the window, decoded float32 value, spike counts of the outputs).
    """
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"spike_window: window must be an int >= 1, got {window!r}")
    idx = tuple(int(i) for i in output_idx)
    if not idx or any(not 0 <= i < net.n_neurons for i in idx):
        raise ValueError(
            f"spike_window: output_idx must be non-empty neuron indices in "
            f"0..{net.n_neurons - 1}, got {tuple(output_idx)!r}"
        )
    inputs = jnp.asarray(inputs, jnp.float32)
    if inputs.ndim == 1:
        inputs = jnp.broadcast_to(inputs, (window, inputs.shape[0]))
    if inputs.shape != (window, net.n_inputs):
        raise ValueError(
            f"spike_window: inputs must have shape ({net.n_inputs},) or "
            f"({window}, {net.n_inputs}), got {inputs.shape}"
        )
    idx_array = jnp.asarray(idx, jnp.int32)

    def body(carry, x):
        st, counts = carry
        st, out = net.step(params, st, x)
        return (st, counts + out[idx_array]), None

    counts0 = jnp.zeros((len(idx),), jnp.float32)
    (state, counts), _ = jax.lax.scan(body, (state, counts0), inputs)
    value = decode_table(spike_bits(counts, threshold), table)
    return state, value, counts
