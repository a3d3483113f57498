"""Activity recording: open-loop ``record`` and the closed-loop ``tap`` wrapper.

The PNN reference is an independent float64 NumPy implementation of paper 002 eq. 3-4
(sigmoid of the signed weighted sum plus the sensory input, bias neuron fixed at 1,
Hebb rules on the halved sensory activities), compared at 1e-5 over 12 steps.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.analysis import activity
from jaxevo.plot.activity import plot_activity, plot_decoded

KEY = jax.random.key(0)
PNN = nets.PNN(7, 2)
IZH = nets.Izhikevich(4, 1)

record = jax.jit(activity.record, static_argnums=0)


def _pnn_reference(sign, rule, eta, w, inputs, n_in=2):
    """float64 paper-002 PNN: returns (a, w) after every step."""
    n = w.shape[0]
    w = w.astype(np.float64)
    a = np.zeros(n)
    a[n_in] = 1.0
    s = np.where(sign >= 0, 1.0, -1.0)
    out_a, out_w = [], []
    for x in inputs:
        ext = np.concatenate([x, np.zeros(n - n_in)])
        a = 1.0 / (1.0 + np.exp(-((w * s[None, :]) @ a))) + ext
        a[n_in] = 1.0
        h = a * np.where(np.arange(n) < n_in, 0.5, 1.0)
        dw = np.zeros_like(w)
        for i in range(n):
            for j in range(n):
                xx, yy, ww = h[j], h[i], w[i, j]
                if rule[i] == 0:
                    d = (1 - ww) * xx * yy
                elif rule[i] == 1:
                    d = ww * (-1 + xx) * yy + (1 - ww) * xx * yy
                elif rule[i] == 2:
                    d = ww * xx * (-1 + yy) + (1 - ww) * xx * yy
                else:
                    f = np.tanh(4 * (1 - abs(xx - yy)) - 2)
                    d = (1 - ww) * f if f > 0 else ww * f
                dw[i, j] = d
        w = np.clip(w + eta[:, None] * dw, 0.0, 1.0)
        out_a.append(a.copy())
        out_w.append(w.copy())
    return np.stack(out_a), np.stack(out_w)


@pytest.fixture(scope="module")
def pnn_case():
    params = nets.PNNParams(
        sign=jnp.asarray([1, -1, 1, 1, -1, 1, 1], jnp.float32),
        rule=jnp.asarray([0, 1, 2, 3, 0, 1, 3], jnp.int32),
        eta=jnp.asarray([0.3, 0.6, 1.0, 0.3, 0.6, 1.0, 0.3], jnp.float32),
    )
    xs = jax.random.uniform(jax.random.key(1), (12, 2))
    return params, xs, record(PNN, params, KEY, xs)


def test_record_pnn_weights_follow_the_hebb_rules(pnn_case):
    params, xs, rec = pnn_case
    assert set(rec) == {"a", "w", "outputs"}
    assert rec["w"].shape == (12, 7, 7) and rec["a"].shape == (12, 7)
    w0 = np.asarray(PNN.init(params, KEY).w)
    a_ref, w_ref = _pnn_reference(
        np.asarray(params.sign),
        np.asarray(params.rule),
        np.asarray(params.eta),
        w0,
        np.asarray(xs, np.float64),
    )
    np.testing.assert_allclose(np.asarray(rec["a"]), a_ref, atol=1e-5)
    np.testing.assert_allclose(np.asarray(rec["w"]), w_ref, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(rec["outputs"]), np.asarray(rec["a"]))
    assert float(np.abs(np.asarray(rec["w"][-1]) - w0).max()) > 0.05  # plastic


def test_record_is_deterministic_and_vmaps(pnn_case):
    params, xs, rec = pnn_case
    again = record(PNN, params, KEY, xs)
    for name in rec:
        np.testing.assert_array_equal(np.asarray(again[name]), np.asarray(rec[name]))
    keys = jax.random.split(KEY, 3)
    batched = jax.jit(
        jax.vmap(activity.record, in_axes=(None, None, 0, None)), static_argnums=0
    )(PNN, params, keys, xs)
    assert batched["w"].shape == (3, 12, 7, 7)
    one = record(PNN, params, keys[1], xs)
    np.testing.assert_allclose(
        np.asarray(batched["w"][1]), np.asarray(one["w"]), rtol=0, atol=1e-7
    )


def test_record_izhikevich_spikes_and_bad_inputs():
    params = IZH.preset_params("regular_spiking", w_in=jnp.full((4, 1), 12.0))
    rec = record(IZH, params, KEY, jnp.ones((60, 1)))
    assert set(rec) == {"v", "u", "spikes", "outputs"}
    np.testing.assert_array_equal(np.asarray(rec["spikes"]), np.asarray(rec["outputs"]))
    assert float(rec["spikes"].sum()) > 0
    with pytest.raises(ValueError, match=r"shape \(T, 1\)"):
        activity.record(IZH, params, KEY, jnp.ones((5, 2)))


def _closed_loop(net, params, key, drive):
    """A loop where the last output ("motor") is fed back as the second input."""

    def body(carry, x):
        state, motor = carry
        state, out = net.step(params, state, jnp.stack([x, motor]))
        return (state, out[-1]), out

    run = jax.jit(lambda k, d: jax.lax.scan(body, (net.init(params, k), 0.0), d)[1])
    return run(key, drive)


def test_tap_keeps_outputs_last_and_unpacks_the_state(pnn_case):
    params, xs, rec = pnn_case
    tapped = activity.tap(PNN)
    assert tapped.n_state == 7 + 49 and tapped.n_neurons == 7 + 49 + 7
    assert tapped.n_inputs == PNN.n_inputs

    outs = _closed_loop(tapped, params, KEY, xs[:, 0])
    fields = tapped.unpack(outs)
    assert fields["w"].shape == (12, 7, 7)
    np.testing.assert_array_equal(
        np.asarray(fields["outputs"]), np.asarray(fields["a"])
    )
    plain = _closed_loop(PNN, params, KEY, xs[:, 0])  # the same loop without the tap
    np.testing.assert_array_equal(np.asarray(fields["outputs"]), np.asarray(plain))
    with pytest.raises(ValueError, match="last axis"):
        tapped.unpack(outs[:, :-1])
    with pytest.raises(ValueError, match="not a network"):
        activity.tap(object())


def test_plot_activity_panels(tmp_path, pnn_case):
    _, _, rec = pnn_case
    spikes = np.zeros((12, 3))
    spikes[::3, 1] = 1
    fig = plot_activity({**rec, "spikes": spikes}, tmp_path / "a.png", title="pnn")
    assert (tmp_path / "a.png").stat().st_size > 2000
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes[:4]] == ["a", "w", "spikes", "outputs"]
    assert len(axes[0].get_lines()) == 7  # one trace per neuron
    assert 1 <= len(axes[1].get_lines()) <= 16  # the synapses that change most
    raster = axes[2].collections
    assert len(raster) == 3 and len(raster[1].get_segments()) == 4  # 4 spikes
    with pytest.raises(ValueError, match="unknown fields"):
        plot_activity(rec, fields=["x"])
    fig = plot_decoded(np.sin(np.arange(10)), np.zeros(10), inputs=np.ones(10))
    assert len(fig.axes[0].get_lines()) == 3
