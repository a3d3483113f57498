"""Continuous-time recurrent neural network (CTRNN), forward-Euler integrated.

Paper 002 (Blynel & Floreano 2002, eq. 1-2, after Yamauchi & Beer 1994), variant
``"paper"``::

    A_j(n)     = sigma(y_j(n) - theta_j)
    y_i(n + 1) = y_i(n) + dt / tau_i * (-y_i(n) + sum_j w_ij A_j(n) + sum_k w_in_ik I_k)

with the logistic ``sigma``, ``y(0) = 0``, ``dt = 1`` and the ranges tau in [1, 70],
theta in [-1, 1], w in [-5, 5] (the paper's inputs are in [0, 1]). ``gain`` is unused.

Variant ``"beer"`` (Beer 1995, "On the dynamics of small continuous-time recurrent
neural networks"): ``A_j = sigma(gain_j * (y_j + theta_j))`` with the same Euler update;
theta is then a bias added to the state and gain a per-neuron slope.

Forward Euler on this linear leak is stable only while ``dt < 2 * min(tau)`` (paper 002,
after Hines & Carnevale 1998); with the default ranges (tau >= 1, dt = 1) it always is.
Outside that regime the state oscillates with growing amplitude; it then saturates at
``+-STATE_BOUND`` instead of overflowing, so no NaN/Inf ever appears.

The step returns the activations ``A(n + 1) = sigma(y(n + 1) - theta)`` of the updated
state; ``state.y`` holds the potentials and ``state.a`` their activations ``A(n)``,
kept so that each step evaluates the sigmoid once (it is the step's output and the
next step's recurrent input; recomputing it cost ~30% of a population step on CPU).
``init`` sets both; code that edits ``y`` by hand must reset ``a`` with
``state_from_potentials``. ``w[i, j]`` is the weight from neuron j to i.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct

from jaxevo.nets._common import (
    check_positive,
    check_range,
    check_shape,
    check_size,
    full,
    saturate,
    uniform_fields,
)
from jaxevo.numerics import matmul

CTRNN_VARIANTS = ("paper", "beer")


@struct.dataclass
class CTRNNParams:
    """Evolvable CTRNN parameters (float32): tau, theta, gain (N,), w (N, N), w_in (N, I)."""

    tau: jax.Array
    theta: jax.Array
    w: jax.Array
    w_in: jax.Array
    gain: jax.Array


@struct.dataclass
class CTRNNState:
    """Neuron potentials ``y`` (N,) and their activations ``a = A(y)`` (N,)."""

    y: jax.Array
    a: jax.Array


@dataclass(frozen=True)
class CTRNN:
    """CTRNN spec: sizes, Euler step ``dt``, activation variant and parameter ranges."""

    n_neurons: int
    n_inputs: int
    dt: float = 1.0
    variant: str = "paper"
    tau_range: tuple[float, float] = (1.0, 70.0)
    theta_range: tuple[float, float] = (-1.0, 1.0)
    w_range: tuple[float, float] = (-5.0, 5.0)
    w_in_range: tuple[float, float] = (-5.0, 5.0)
    gain_range: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self):
        check_size("CTRNN", "n_neurons", self.n_neurons, 1)
        check_size("CTRNN", "n_inputs", self.n_inputs, 0)
        if self.variant not in CTRNN_VARIANTS:
            raise ValueError(
                f"CTRNN: unknown variant {self.variant!r}; choose one of {CTRNN_VARIANTS}"
            )
        object.__setattr__(self, "dt", check_positive("CTRNN", "dt", self.dt))
        for name in ("tau_range", "theta_range", "w_range", "w_in_range", "gain_range"):
            object.__setattr__(
                self, name, check_range("CTRNN", name, getattr(self, name))
            )
        if self.tau_range[0] <= 0:
            raise ValueError(f"CTRNN: tau_range must be > 0, got {self.tau_range}")

    def param_ranges(self) -> tuple[CTRNNParams, CTRNNParams]:
        """(low, high) params pytrees; defaults are paper 002's ranges, gain fixed at 1."""
        n, i = self.n_neurons, self.n_inputs

        def bound(k):
            return CTRNNParams(
                tau=full((n,), self.tau_range[k]),
                theta=full((n,), self.theta_range[k]),
                w=full((n, n), self.w_range[k]),
                w_in=full((n, i), self.w_in_range[k]),
                gain=full((n,), self.gain_range[k]),
            )

        return bound(0), bound(1)

    def random_params(self, key: jax.Array) -> CTRNNParams:
        """Parameters drawn uniformly in ``param_ranges``."""
        n, i = self.n_neurons, self.n_inputs
        tau, theta, w, w_in, gain = uniform_fields(
            key,
            [
                ((n,), self.tau_range),
                ((n,), self.theta_range),
                ((n, n), self.w_range),
                ((n, i), self.w_in_range),
                ((n,), self.gain_range),
            ],
        )
        return CTRNNParams(tau=tau, theta=theta, w=w, w_in=w_in, gain=gain)

    def init(self, params: CTRNNParams, key: jax.Array) -> CTRNNState:
        """``y(0) = 0`` (the key is unused: the CTRNN start state is deterministic)."""
        del key
        y = jnp.zeros_like(jnp.asarray(params.tau, jnp.float32))
        return self.state_from_potentials(params, y)

    def state_from_potentials(self, params: CTRNNParams, y: jax.Array) -> CTRNNState:
        """The state with potentials ``y`` and their activations."""
        y = jnp.asarray(y, jnp.float32)
        return CTRNNState(y=y, a=self.activation(params, y))

    def activation(self, params: CTRNNParams, y: jax.Array) -> jax.Array:
        """Firing rates A of potentials y for this spec's variant."""
        if self.variant == "paper":
            return jax.nn.sigmoid(y - params.theta)
        return jax.nn.sigmoid(params.gain * (y + params.theta))

    def step(
        self, params: CTRNNParams, state: CTRNNState, inputs: jax.Array
    ) -> tuple[CTRNNState, jax.Array]:
        """One forward-Euler step of length ``dt``; returns (state, A of the new state)."""
        self._check(params, state, inputs)
        y = state.y
        drive = matmul(params.w, state.a) + matmul(params.w_in, inputs)
        y = saturate(y + self.dt / params.tau * (-y + saturate(drive)))
        a = self.activation(params, y)
        return CTRNNState(y=y, a=a), a

    def _check(self, params: CTRNNParams, state: CTRNNState, inputs: jax.Array) -> None:
        n, i = self.n_neurons, self.n_inputs
        for name, shape in (
            ("tau", (n,)),
            ("theta", (n,)),
            ("w", (n, n)),
            ("w_in", (n, i)),
            ("gain", (n,)),
        ):
            check_shape("CTRNN", f"params.{name}", getattr(params, name), shape)
        check_shape("CTRNN", "state.y", state.y, (n,))
        check_shape("CTRNN", "state.a", state.a, (n,))
        check_shape("CTRNN", "inputs", inputs, (i,))
