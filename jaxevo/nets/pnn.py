"""Plastic neural network (PNN) with four Hebb rules, after Floreano & Urzelai (2000).

Paper 002 (Blynel & Floreano 2002, section 2.2, eq. 3-4 and footnote 3).

Neuron layout (``N = n_neurons``, ``I = n_inputs``): neurons ``0 .. I-1`` are the
sensory neurons, neuron ``I`` is the bias neuron when ``has_bias`` (activation fixed to
1), the rest are hidden neurons and, last, the motor neurons (paper 002: 12 neurons = 6
sensory + 1 bias, 4 hidden, 1 motor; fully recurrent, 144 synapses). Every neuron,
sensory and bias included, has plastic synapses from every neuron (self included).

One step, from activations ``a(n)`` and weight magnitudes ``w(n)`` in [0, 1]::

    a_i(n+1) = sigma(sum_j s_j w_ij(n) a_j(n)) + I_i          (eq. 3)

with ``s_j = +1`` if ``sign_j >= 0`` else ``-1`` (the sign of all *outgoing* synapses of
neuron j), ``I_i`` the external input for sensory neurons and 0 for the others; the bias
neuron's activation is then set to 1. Sensory activations are in [0, 2], the others in
[0, 1]. Then every synapse learns (eq. 4), ``w_ij += eta_i * dw(rule_i)``, with rule and
rate chosen per *postsynaptic* neuron i, presynaptic activity ``x = h_j`` and
postsynaptic activity ``y = h_i`` where ``h = a(n+1)`` with the sensory entries divided
by 2 (footnote 3: "the activation of input neurons are divided by 2 to scale them into
[0, 1]"; the bias neuron already is 1 and is not halved). The network itself keeps using
the unhalved ``a(n+1)`` in eq. 3. Rules (codes of ``PNNParams.rule``):

    0 plain          dw = (1 - w) x y
    1 postsynaptic   dw = w (-1 + x) y + (1 - w) x y
    2 presynaptic    dw = w x (-1 + y) + (1 - w) x y
    3 covariance     dw = (1 - w) F if F > 0 else w F,  F = tanh(4 (1 - |x - y|) - 2)

Weights are clipped to [0, 1] (the self-limiting terms keep them there in exact
arithmetic). ``init`` draws ``w ~ U[0, 0.1]`` from its key and starts with all
activations 0 except the bias neuron at 1. The step returns ``a(n+1)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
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

PNN_RULES = ("plain", "postsynaptic", "presynaptic", "covariance")
PNN_ETA_VALUES = (0.0, 0.3, 0.6, 1.0)


@struct.dataclass
class PNNParams:
    """Genetically specified PNN properties, one per neuron (N,).

    sign: float, >= 0 -> excitatory, < 0 -> inhibitory outgoing synapses (presynaptic).
    rule: int32 Hebb rule 0..3 of the incoming synapses (postsynaptic), see PNN_RULES.
    eta: float learning rate of the incoming synapses (paper: 0, 0.3, 0.6 or 1.0).
    """

    sign: jax.Array
    rule: jax.Array
    eta: jax.Array


@struct.dataclass
class PNNState:
    """Activations ``a`` (N,) and synaptic magnitudes ``w`` (N, N) in [0, 1]."""

    a: jax.Array
    w: jax.Array


def hebb_delta(rule: jax.Array, w: jax.Array, x: jax.Array, y: jax.Array) -> jax.Array:
    """Weight change ``dw`` of the four rules; ``rule`` broadcasts against ``w``."""
    xy = x * y
    grow = (1.0 - w) * xy
    plain = grow
    post = w * (-1.0 + x) * y + grow
    pre = w * x * (-1.0 + y) + grow
    f = jnp.tanh(4.0 * (1.0 - jnp.abs(x - y)) - 2.0)
    cov = jnp.where(f > 0, (1.0 - w) * f, w * f)
    return jnp.where(
        rule == 0, plain, jnp.where(rule == 1, post, jnp.where(rule == 2, pre, cov))
    )


@dataclass(frozen=True)
class PNN:
    """PNN spec: ``n_neurons`` in total (sensory and bias included), ``n_inputs`` sensory."""

    n_neurons: int
    n_inputs: int
    has_bias: bool = True
    eta_values: tuple[float, ...] = PNN_ETA_VALUES
    init_w_range: tuple[float, float] = (0.0, 0.1)

    def __post_init__(self):
        check_size("PNN", "n_neurons", self.n_neurons, 1)
        check_size("PNN", "n_inputs", self.n_inputs, 0)
        if not isinstance(self.has_bias, bool):
            raise ValueError(
                f"PNN: has_bias must be True or False, got {self.has_bias!r}"
            )
        if self.n_neurons <= self.n_inputs + int(self.has_bias):
            raise ValueError(
                f"PNN: n_neurons ({self.n_neurons}) must exceed n_inputs + bias "
                f"({self.n_inputs + int(self.has_bias)}) to leave room for a motor neuron"
            )
        etas = tuple(float(e) for e in self.eta_values)
        if not etas or any(not 0.0 <= e <= 1.0 for e in etas):
            raise ValueError(
                f"PNN: eta_values must be a non-empty tuple of rates in [0, 1], got "
                f"{self.eta_values!r}"
            )
        object.__setattr__(self, "eta_values", etas)
        low, high = check_range("PNN", "init_w_range", self.init_w_range)
        if low < 0.0 or high > 1.0:
            raise ValueError(f"PNN: init_w_range must lie in [0, 1], got {(low, high)}")
        object.__setattr__(self, "init_w_range", (low, high))

    @property
    def bias_index(self) -> int | None:
        """Index of the bias neuron (``n_inputs``), or None without bias."""
        return self.n_inputs if self.has_bias else None

    def param_ranges(self) -> tuple[PNNParams, PNNParams]:
        """(low, high): sign [-1, 1] (its sign is used), rule 0..3, eta [min, max]."""
        n = self.n_neurons
        low = PNNParams(
            sign=full((n,), -1.0),
            rule=full((n,), 0, jnp.int32),
            eta=full((n,), min(self.eta_values)),
        )
        high = PNNParams(
            sign=full((n,), 1.0),
            rule=full((n,), len(PNN_RULES) - 1, jnp.int32),
            eta=full((n,), max(self.eta_values)),
        )
        return low, high

    def random_params(self, key: jax.Array) -> PNNParams:
        """Signs +-1, rules 0..3 and rates from ``eta_values``, uniformly at random."""
        n, n_rules, n_etas = self.n_neurons, len(PNN_RULES), len(self.eta_values)
        u_sign, u_rule, u_eta = uniform_fields(
            key, [((n,), (0.0, 1.0)), ((n,), (0.0, n_rules)), ((n,), (0.0, n_etas))]
        )
        sign = jnp.where(u_sign < 0.5, 1.0, -1.0).astype(jnp.float32)
        rule = jnp.clip(jnp.floor(u_rule), 0, n_rules - 1).astype(jnp.int32)
        eta_index = jnp.clip(jnp.floor(u_eta), 0, n_etas - 1).astype(jnp.int32)
        eta = jnp.asarray(self.eta_values, jnp.float32)[eta_index]
        return PNNParams(sign=sign, rule=rule, eta=eta)

    def init(self, params: PNNParams, key: jax.Array) -> PNNState:
        """Weights ~ U[init_w_range] (paper: [0, 0.1]) from ``key``; a = 0, bias = 1."""
        del params
        n = self.n_neurons
        low, high = self.init_w_range
        w = jax.random.uniform(key, (n, n), jnp.float32, low, high)
        return PNNState(a=self._with_bias(jnp.zeros((n,), jnp.float32)), w=w)

    def step(
        self, params: PNNParams, state: PNNState, inputs: jax.Array
    ) -> tuple[PNNState, jax.Array]:
        """Eq. 3 then eq. 4 (see module docstring); returns (state, a(n+1))."""
        self._check(params, state, inputs)
        n, n_in = self.n_neurons, self.n_inputs
        sign = jnp.where(params.sign >= 0, 1.0, -1.0).astype(jnp.float32)
        external = jnp.concatenate(
            [jnp.asarray(inputs, jnp.float32), jnp.zeros((n - n_in,), jnp.float32)]
        )
        a = jax.nn.sigmoid(matmul(state.w * sign[None, :], state.a)) + external
        a = self._with_bias(saturate(a))
        halve = np.where(np.arange(n) < n_in, 0.5, 1.0).astype(np.float32)
        h = a * halve
        rule = jnp.clip(jnp.round(params.rule), 0, len(PNN_RULES) - 1)
        dw = hebb_delta(rule[:, None], state.w, h[None, :], h[:, None])
        w = jnp.clip(saturate(state.w + params.eta[:, None] * dw), 0.0, 1.0)
        return PNNState(a=a, w=w), a

    def _with_bias(self, a: jax.Array) -> jax.Array:
        if self.has_bias:
            return a.at[self.n_inputs].set(1.0)
        return a

    def _check(self, params: PNNParams, state: PNNState, inputs: jax.Array) -> None:
        n = self.n_neurons
        for name in ("sign", "rule", "eta"):
            check_shape("PNN", f"params.{name}", getattr(params, name), (n,))
        check_shape("PNN", "state.a", state.a, (n,))
        check_shape("PNN", "state.w", state.w, (n, n))
        check_shape("PNN", "inputs", inputs, (self.n_inputs,))
