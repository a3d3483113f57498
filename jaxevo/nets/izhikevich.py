"""Izhikevich (2003) spiking neurons in a recurrent network.

Paper 003 (the SNN-CPG organisms thesis, section 2.2.1) uses the model of Izhikevich,
"Simple model of spiking neurons", IEEE Trans. Neural Networks 14(6), 2003::

    v' = 0.04 v^2 + 5 v + 140 - u + I,   u' = a (b v - u),
    if v >= 30 mV: spike, v <- c, u <- u + d.

Integration, as in the 2003 paper's MATLAB code and neat-python's ``neat.iznn``
(``IZNeuron.advance``): per step of ``dt`` ms (default 1 ms) ``v`` takes two Euler
half-steps of ``dt / 2`` with the same ``u`` and ``I``, then ``u`` one Euler step of
``dt`` using the new ``v``; a neuron whose new ``v`` is >= 30 spikes this step and is
reset (neat-python tests ``v > 30``: the two differ only if v lands on 30.0 exactly). The input current of step n is

    I(n) = w @ spikes(n - 1) + w_in @ inputs(n)

(``w[i, j]`` from neuron j to neuron i), i.e. the spikes of the previous step, exactly as
``neat.iznn.IZNN.advance`` (with node bias 0). ``init`` starts at ``v = c``,
``u = b * c`` and no spikes, as neat-python does; the 2003 code starts every neuron at
``v = -65``, which is the same for the presets whose c is -65.

Numerical safety (no NaN/Inf for any finite weights and inputs): the current is clipped
to ``+-CURRENT_BOUND``, ``v`` to ``[V_MIN, V_MAX]`` after each half-step, the state
``u`` to ``+-U_BOUND`` and ``v`` after the reset to ``[V_MIN, V_PEAK]``. In normal
operation (moderate currents, v above -100 mV) none of these clips acts: a neuron that
spikes overshoots 30 mV during its step (up to ~1e3 mV) well below ``V_MAX``, so ``u``
gets the same update as in the unclipped scheme. neat-python instead catches Python's
OverflowError; the two agree wherever neither guard triggers.

Sensitivity: with dt = 1 ms this Euler map is chaotic in most regimes, because the
post-spike ``u`` depends on how far ``v`` overshot 30 mV within the step, and the
upswing amplifies any rounding ~10x per step. For a regular-spiking neuron at constant
drives between ~5 and ~40, float32 and float64 spike trains part after a few hundred
steps (and float64 and 80-bit ones after a few hundred more); in mode-locked regimes
(strong drive, excitatory coupling) they stay identical. Tasks should therefore treat
long free-running spike trains as reproducible per device and precision only.
``clip_peak=True`` clips ``v`` at 30 mV after each half-step, so ``u`` never sees the
overshoot: spike timing then becomes far less sensitive to rounding (a regular-spiking
neuron gives the same float32 and 80-bit spike trains over 2000 ms at every constant
drive tried, 4 to 60), at the cost of departing from the 2003 / neat-python scheme in
the steps where a neuron fires.

The step returns the spikes (float32 0/1) of all neurons; the membrane potential is in
``state.v``. Default evolvable ranges: a [0.02, 0.1], b [0.2, 0.25], c [-65, -50],
d [2, 8] (spanning the presets below) and w, w_in [-20, 20] (tasks may override).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.nets._common import (
    check_positive,
    check_range,
    check_shape,
    check_size,
    clip_finite,
    full,
    saturate,
    uniform_fields,
)
from jaxevo.numerics import matmul

#: (a, b, c, d) of the named firing patterns of Izhikevich (2003), fig. 2.
IZHIKEVICH_PRESETS = {
    "regular_spiking": (0.02, 0.2, -65.0, 8.0),
    "intrinsically_bursting": (0.02, 0.2, -55.0, 4.0),
    "chattering": (0.02, 0.2, -50.0, 2.0),
    "fast_spiking": (0.1, 0.2, -65.0, 2.0),
    "low_threshold": (0.02, 0.25, -65.0, 2.0),
}

V_PEAK = 30.0
V_MIN = -100.0
V_MAX = 1e4
U_BOUND = 1e6
CURRENT_BOUND = 1e8


@struct.dataclass
class IzhikevichParams:
    """Per-neuron a, b, c, d (N,), recurrent weights w (N, N), input weights w_in (N, I)."""

    a: jax.Array
    b: jax.Array
    c: jax.Array
    d: jax.Array
    w: jax.Array
    w_in: jax.Array


@struct.dataclass
class IzhikevichState:
    """Membrane potential ``v`` (mV), recovery ``u`` and last step's ``spikes`` (0/1)."""

    v: jax.Array
    u: jax.Array
    spikes: jax.Array


@dataclass(frozen=True)
class Izhikevich:
    """Izhikevich network spec: sizes, step ``dt`` (ms), peak clipping and ranges."""

    n_neurons: int
    n_inputs: int
    dt: float = 1.0
    clip_peak: bool = False
    a_range: tuple[float, float] = (0.02, 0.1)
    b_range: tuple[float, float] = (0.2, 0.25)
    c_range: tuple[float, float] = (-65.0, -50.0)
    d_range: tuple[float, float] = (2.0, 8.0)
    w_range: tuple[float, float] = (-20.0, 20.0)
    w_in_range: tuple[float, float] = (-20.0, 20.0)

    def __post_init__(self):
        check_size("Izhikevich", "n_neurons", self.n_neurons, 1)
        check_size("Izhikevich", "n_inputs", self.n_inputs, 0)
        object.__setattr__(self, "dt", check_positive("Izhikevich", "dt", self.dt))
        if not isinstance(self.clip_peak, bool):
            raise ValueError(
                f"Izhikevich: clip_peak must be True or False, got {self.clip_peak!r}"
            )
        for name in (
            "a_range",
            "b_range",
            "c_range",
            "d_range",
            "w_range",
            "w_in_range",
        ):
            pair = check_range("Izhikevich", name, getattr(self, name))
            object.__setattr__(self, name, pair)

    def param_ranges(self) -> tuple[IzhikevichParams, IzhikevichParams]:
        """(low, high) params pytrees from the spec's ranges."""
        n, i = self.n_neurons, self.n_inputs

        def bound(k):
            return IzhikevichParams(
                a=full((n,), self.a_range[k]),
                b=full((n,), self.b_range[k]),
                c=full((n,), self.c_range[k]),
                d=full((n,), self.d_range[k]),
                w=full((n, n), self.w_range[k]),
                w_in=full((n, i), self.w_in_range[k]),
            )

        return bound(0), bound(1)

    def random_params(self, key: jax.Array) -> IzhikevichParams:
        """Parameters drawn uniformly in ``param_ranges``."""
        n, i = self.n_neurons, self.n_inputs
        a, b, c, d, w, w_in = uniform_fields(
            key,
            [
                ((n,), self.a_range),
                ((n,), self.b_range),
                ((n,), self.c_range),
                ((n,), self.d_range),
                ((n, n), self.w_range),
                ((n, i), self.w_in_range),
            ],
        )
        return IzhikevichParams(a=a, b=b, c=c, d=d, w=w, w_in=w_in)

    def preset_params(
        self,
        name: str | Sequence[str],
        w: jax.Array | None = None,
        w_in: jax.Array | None = None,
    ) -> IzhikevichParams:
        """Params with (a, b, c, d) of a preset (one name, or one per neuron).

        Args:
          name: a key of ``IZHIKEVICH_PRESETS`` or a sequence of ``n_neurons`` keys.
          w, w_in: weights; zeros when omitted.
        """
        n, i = self.n_neurons, self.n_inputs
        names = [name] * n if isinstance(name, str) else list(name)
        if len(names) != n:
            raise ValueError(
                f"Izhikevich.preset_params: need 1 or {n} preset names, got {len(names)}"
            )
        for nm in names:
            if nm not in IZHIKEVICH_PRESETS:
                raise ValueError(
                    f"unknown Izhikevich preset {nm!r}; choose one of "
                    f"{sorted(IZHIKEVICH_PRESETS)}"
                )
        abcd = np.asarray([IZHIKEVICH_PRESETS[nm] for nm in names], np.float32)
        w = jnp.zeros((n, n), jnp.float32) if w is None else jnp.asarray(w, jnp.float32)
        w_in = (
            jnp.zeros((n, i), jnp.float32)
            if w_in is None
            else jnp.asarray(w_in, jnp.float32)
        )
        check_shape("Izhikevich.preset_params", "w", w, (n, n))
        check_shape("Izhikevich.preset_params", "w_in", w_in, (n, i))
        cols = [jnp.asarray(abcd[:, k]) for k in range(4)]
        return IzhikevichParams(*cols, w=w, w_in=w_in)

    def init(self, params: IzhikevichParams, key: jax.Array) -> IzhikevichState:
        """``v = c``, ``u = b * c``, no spikes (the key is unused)."""
        del key
        v = clip_finite(jnp.asarray(params.c, jnp.float32), V_MIN, V_PEAK)
        u = clip_finite(params.b * v, -U_BOUND, U_BOUND)
        return IzhikevichState(v=v, u=u, spikes=jnp.zeros_like(v))

    def step(
        self, params: IzhikevichParams, state: IzhikevichState, inputs: jax.Array
    ) -> tuple[IzhikevichState, jax.Array]:
        """One step of ``dt`` ms (two v half-steps, one u step); returns (state, spikes)."""
        self._check(params, state, inputs)
        current = saturate(
            matmul(params.w, state.spikes) + matmul(params.w_in, inputs), CURRENT_BOUND
        )
        half = 0.5 * self.dt
        v_max = V_PEAK if self.clip_peak else V_MAX
        v, u = state.v, state.u
        for _ in range(2):
            dv = 0.04 * v * v + 5.0 * v + 140.0 - u + current
            v = clip_finite(v + half * dv, V_MIN, v_max)
        u = clip_finite(u + self.dt * params.a * (params.b * v - u), -U_BOUND, U_BOUND)
        fired = v >= V_PEAK
        v = clip_finite(jnp.where(fired, params.c, v), V_MIN, V_PEAK)
        u = clip_finite(jnp.where(fired, u + params.d, u), -U_BOUND, U_BOUND)
        spikes = fired.astype(jnp.float32)
        return IzhikevichState(v=v, u=u, spikes=spikes), spikes

    def _check(
        self, params: IzhikevichParams, state: IzhikevichState, inputs: jax.Array
    ) -> None:
        n, i = self.n_neurons, self.n_inputs
        for name in ("a", "b", "c", "d"):
            check_shape("Izhikevich", f"params.{name}", getattr(params, name), (n,))
        check_shape("Izhikevich", "params.w", params.w, (n, n))
        check_shape("Izhikevich", "params.w_in", params.w_in, (n, i))
        for name in ("v", "u", "spikes"):
            check_shape("Izhikevich", f"state.{name}", getattr(state, name), (n,))
        check_shape("Izhikevich", "inputs", inputs, (i,))
