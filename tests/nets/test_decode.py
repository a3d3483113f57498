"""Motor mappings and spike-window decoding (papers 000, 002, 003)."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.nets import decode


def test_motor_mappings():
    out = jnp.array([-0.7, 0.0, 0.3, 0.5, 0.51, 1.0])
    np.testing.assert_array_equal(
        decode.rectify(out), np.float32([0.0, 0.0, 0.3, 0.5, 0.51, 1.0])
    )
    np.testing.assert_array_equal(decode.binary_direction(out), [-1, -1, -1, -1, 1, 1])
    np.testing.assert_array_equal(
        decode.binary_direction(out, threshold=0.0)[:3], [-1, -1, 1]
    )
    np.testing.assert_allclose(
        decode.centered_speed(jnp.array([0.0, 0.5, 1.0])), [-1, 0, 1]
    )
    assert decode.binary_direction(out).dtype == jnp.float32


def test_bits_to_index_is_little_endian():
    for bits in itertools.product([0, 1], repeat=3):
        expected = bits[0] + 2 * bits[1] + 4 * bits[2]
        assert int(decode.bits_to_index(jnp.array(bits))) == expected
    batch = jnp.array([[1, 0, 0], [0, 0, 1], [1, 1, 1]])
    np.testing.assert_array_equal(decode.bits_to_index(batch), [1, 4, 7])


def test_tables_follow_the_papers_code():
    """Algorithm 3.4: sig[s0 + 2 s1] * val[s2]; Algorithm 3.5: f[s0 + 2 s1 + 4 s2]."""
    sig, val = (0.0, -1.0, 1.0, 0.0), (0.7, 1.0)
    f = (-0.3, 0.3, 0.0, 0.6, -0.6, 0.0, 1.0, -1.0)
    for s0, s1, s2 in itertools.product([0, 1], repeat=3):
        bits = jnp.array([s0, s1, s2])
        sine = float(decode.decode_table(bits, nets.SINE_TABLE))
        assert sine == pytest.approx(sig[s0 + 2 * s1] * val[s2])
        loco = float(decode.decode_table(bits, nets.LOCOMOTION_TABLE))
        assert loco == pytest.approx(f[s0 + 2 * s1 + 4 * s2])
    assert nets.SINE_TABLE == pytest.approx((0.0, -0.7, 0.7, 0.0, 0.0, -1.0, 1.0, 0.0))


def test_spike_bits_threshold():
    counts = jnp.array([0, 1, 2, 5])
    np.testing.assert_array_equal(decode.spike_bits(counts, 0), [0, 1, 1, 1])
    np.testing.assert_array_equal(decode.spike_bits(counts, 1), [0, 0, 1, 1])
    assert decode.spike_bits(counts).dtype == jnp.int32


def test_decode_table_size_error():
    with pytest.raises(ValueError, match="need a table of 8 values"):
        decode.decode_table(jnp.array([0, 1, 1]), (0.0, 1.0))


def window_net():
    """Neurons 0 and 2 driven hard (spike often), neuron 1 silent."""
    net = nets.Izhikevich(3, 1)
    params = net.preset_params(
        "regular_spiking", w_in=jnp.array([[60.0], [0.0], [60.0]])
    )
    return net, params


def test_spike_window_counts_and_decodes():
    net, params = window_net()
    state = net.init(params, None)
    run = jax.jit(
        lambda p, s, x: decode.spike_window(
            net, p, s, x, window=10, output_idx=(0, 1, 2), table=nets.LOCOMOTION_TABLE
        )
    )
    new_state, value, counts = run(params, state, jnp.ones(1))
    _, spikes = nets.rollout(net, params, None, jnp.ones((10, 1)))
    expected_counts = np.asarray(spikes).sum(0)
    np.testing.assert_array_equal(np.asarray(counts), expected_counts)
    assert expected_counts[0] > 1 and expected_counts[1] == 0
    assert float(value) == pytest.approx(nets.LOCOMOTION_TABLE[1 + 4])
    # the window's state carries on: a second window continues the trajectory
    _, _, counts2 = run(params, new_state, jnp.ones(1))
    _, spikes20 = nets.rollout(net, params, None, jnp.ones((20, 1)))
    np.testing.assert_array_equal(np.asarray(counts2), np.asarray(spikes20)[10:].sum(0))


def test_spike_window_threshold_and_input_sequence():
    net, params = window_net()
    state = net.init(params, None)
    inputs = jnp.zeros((5, 1)).at[0].set(1.0)  # one driven step only
    _, value0, counts = decode.spike_window(
        net,
        params,
        state,
        inputs,
        window=5,
        output_idx=(0, 2),
        table=(0.0, 1.0, 2.0, 3.0),
    )
    assert np.asarray(counts).max() <= 1
    _, value1, _ = decode.spike_window(
        net, params, state, inputs, window=5, output_idx=(0, 2),
        table=(0.0, 1.0, 2.0, 3.0), threshold=1,
    )  # fmt: skip
    assert float(value1) == 0.0
    expected = int(counts[0] > 0) + 2 * int(counts[1] > 0)
    assert float(value0) == expected


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": 0}, "window must be"),
        ({"output_idx": (0, 3)}, "output_idx"),
        ({"output_idx": ()}, "output_idx"),
        ({"inputs": jnp.ones((4, 1))}, "inputs must have shape"),
    ],
)
def test_spike_window_errors(kwargs, message):
    net, params = window_net()
    args = {
        "inputs": jnp.ones(1), "window": 5, "output_idx": (0, 1, 2),
        "table": nets.SINE_TABLE,
    } | kwargs  # fmt: skip
    with pytest.raises(ValueError, match=message):
        decode.spike_window(net, params, net.init(params, None), **args)
