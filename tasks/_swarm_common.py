"""Pieces shared by the multi-robot tasks (predator-prey, collective foraging, mEDEA):
a flat-genome tanh network and the swarm world of a task.

The network is a fully connected feed-forward net, ``n_hidden = 0`` a perceptron:
``o = tanh(W2 tanh(W1 x + b1) + b2)`` (or ``o = tanh(W x + b)``), weights and biases
the genes scaled by ``w_max``; the outputs are wheel commands in [-1, 1].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxevo.numerics import matmul


def net_size(n_in: int, n_hidden: int, n_out: int) -> int:
    """Genes of the net (weights and biases)."""
    if n_hidden == 0:
        return (n_in + 1) * n_out
    return (n_in + 1) * n_hidden + (n_hidden + 1) * n_out


def net_forward(
    genome: jax.Array, x: jax.Array, n_hidden: int, n_out: int, w_max: float
) -> jax.Array:
    """Outputs (n_out,) in [-1, 1] of the net a genome encodes, for inputs x."""
    n_in = x.shape[-1]
    g = genome.astype(jnp.float32) * w_max
    if n_hidden == 0:
        w = g[: n_in * n_out].reshape(n_out, n_in)
        return jnp.tanh(matmul(w, x) + g[n_in * n_out : (n_in + 1) * n_out])
    a = n_in * n_hidden
    w1, b1 = g[:a].reshape(n_hidden, n_in), g[a : a + n_hidden]
    b = a + n_hidden
    w2 = g[b : b + n_hidden * n_out].reshape(n_out, n_hidden)
    b2 = g[b + n_hidden * n_out : b + (n_hidden + 1) * n_out]
    return jnp.tanh(matmul(w2, jnp.tanh(matmul(w1, x) + b1)) + b2)


def active_weights(genome: jax.Array, threshold: jax.Array, w_max: float) -> jax.Array:
    """Genes with ``|w_max g| > threshold`` (float32 count, biases included)."""
    return jnp.sum(jnp.abs(genome * w_max) > threshold).astype(jnp.float32)
