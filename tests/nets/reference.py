"""Independent float64 NumPy references written from the papers' equations.

Each function mirrors one step of a jaxevo network for a single individual, written
directly from the equations (paper 002 eq. 2-4, Izhikevich 2003, ENS3) with plain loops
where that is clearer, so that it shares no code with ``jaxevo.nets``.
"""

from __future__ import annotations

import math

import numpy as np


def sigma(x):
    """Logistic function, overflow-free for any float64 x."""
    x = np.asarray(x, np.float64)
    e = np.exp(-np.abs(x))
    return np.where(x >= 0, 1.0 / (1.0 + e), e / (1.0 + e))


def ctrnn_step(y, tau, theta, w, w_in, gain, inputs, dt, variant):
    """Paper 002 eq. 2 (variant 'paper') or Beer 1995 (variant 'beer')."""
    if variant == "paper":
        act = sigma(y - theta)
    else:
        act = sigma(gain * (y + theta))
    n = len(y)
    y_new = np.empty(n)
    for i in range(n):
        s = -y[i]
        s += sum(w[i, j] * act[j] for j in range(n))
        s += sum(w_in[i, k] * inputs[k] for k in range(len(inputs)))
        y_new[i] = y[i] + dt / tau[i] * s
    act_new = (
        sigma(y_new - theta) if variant == "paper" else sigma(gain * (y_new + theta))
    )
    return y_new, act_new


def hebb(rule, w, x, y):
    """Paper 002 section 2.2: one synapse's dw for rule 0..3."""
    if rule == 0:
        return (1 - w) * x * y
    if rule == 1:
        return w * (-1 + x) * y + (1 - w) * x * y
    if rule == 2:
        return w * x * (-1 + y) + (1 - w) * x * y
    f = math.tanh(4 * (1 - abs(x - y)) - 2)
    return (1 - w) * f if f > 0 else w * f


def pnn_step(a, w, sign, rule, eta, inputs, n_inputs, has_bias):
    """Paper 002 eq. 3-4; sensory activations halved for learning (footnote 3)."""
    a, w, sign, rule, eta, inputs = (
        np.asarray(x, np.float64).tolist() for x in (a, w, sign, rule, eta, inputs)
    )
    n = len(a)
    s = [1.0 if v >= 0 else -1.0 for v in sign]
    a_new = []
    for i in range(n):
        net = sum(s[j] * w[i][j] * a[j] for j in range(n))
        a_new.append(
            1.0 / (1.0 + math.exp(-net)) + (inputs[i] if i < n_inputs else 0.0)
        )
    if has_bias:
        a_new[n_inputs] = 1.0
    h = [v / 2.0 if i < n_inputs else v for i, v in enumerate(a_new)]
    w_new = [
        [
            min(
                max(w[i][j] + eta[i] * hebb(int(rule[i]), w[i][j], h[j], h[i]), 0.0),
                1.0,
            )
            for j in range(n)
        ]
        for i in range(n)
    ]
    return np.array(a_new), np.array(w_new)


def izhikevich_step(
    v, u, spikes, a, b, c, d, w, w_in, inputs, dt=1.0, clip_peak=False, dtype=np.float64
):
    """Izhikevich 2003: two dt/2 half-steps for v, one dt step for u, v >= 30 spikes.

    Includes jaxevo's documented clip of v to [-100, 1e4] (or [-100, 30] with
    clip_peak) after each half-step. ``dtype`` sets the arithmetic precision. Scalar
    loops evaluate every expression in neat.iznn's order (current summed neuron by
    neuron, then input by input), so that in float64 the two agree bit for bit.
    """
    # float64 runs on Python floats (IEEE double, fast); float32 on NumPy scalars.
    f = float if dtype == np.float64 else dtype

    def as_f(x):
        x = np.asarray(x, dtype)
        return x.tolist() if f is float else x

    v, u, spikes, a, b, c, d, w, w_in, inputs = (
        as_f(x) for x in (v, u, spikes, a, b, c, d, w, w_in, inputs)
    )
    n = len(v)
    top = f(30.0) if clip_peak else f(1e4)
    half = f(0.5) * f(dt)
    v_new, u_new, fired = [], [], []
    for i in range(n):
        current = f(0.0)
        for j in range(n):
            current = current + spikes[j] * w[i][j]
        for k in range(len(inputs)):
            current = current + inputs[k] * w_in[i][k]
        vi, ui = v[i], u[i]
        for _ in range(2):
            vi = vi + half * (f(0.04) * vi**2 + f(5) * vi + f(140) - ui + current)
            vi = min(max(vi, f(-100.0)), top)
        ui = ui + f(dt) * a[i] * (b[i] * vi - ui)
        spiked = vi >= f(30.0)
        if spiked:
            vi = c[i]
            ui = ui + d[i]
        v_new.append(vi)
        u_new.append(ui)
        fired.append(1.0 if spiked else 0.0)
    return tuple(np.asarray(x, dtype) for x in (v_new, u_new, fired))


def additive_step(o, w, b, activation, inputs, n_inputs):
    """ENS3 discrete time: buffers take the inputs, then o_i = f_i(w_i . o + b_i)."""
    o = o.copy()
    o[:n_inputs] = inputs
    o_new = o.copy()
    for i in range(n_inputs, len(o)):
        net = float(np.dot(w[i], o)) + b[i]
        if activation[i] == 0:
            o_new[i] = math.tanh(net)
        elif activation[i] == 1:
            o_new[i] = float(sigma(net))
        else:
            o_new[i] = net
    return o_new


def to64(tree):
    """Dataclass pytree of jax arrays -> dict of float64 NumPy arrays."""
    return {
        k: np.asarray(v, np.float64)
        for k, v in vars(tree).items()
        if not k.startswith("_")
    }
