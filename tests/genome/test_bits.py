"""BitEncoding: exact level round trips, Gray code, paper-002 layouts vs a NumPy parser."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.genome import (
    BitEncoding,
    BitField,
    gray_encode,
    paper002_ctrnn_bits,
    paper002_pnn_bits,
)

CTRNN = nets.CTRNN(n_neurons=5, n_inputs=6)
PNN = nets.PNN(n_neurons=12, n_inputs=6, has_bias=True)
CTRNN_BITS = paper002_ctrnn_bits(CTRNN)
PNN_BITS = paper002_pnn_bits(PNN)


def level_bits(n_bits, gray):
    """All 2^n levels as rows of MSB-first bits, reference in NumPy."""
    k = np.arange(2**n_bits)
    code = k ^ (k >> 1) if gray else k
    return ((code[:, None] >> np.arange(n_bits - 1, -1, -1)) & 1).astype(np.uint8)


LEVEL_CASES = [(n, gray) for n in (1, 2, 3, 5, 8) for gray in (False, True)]


def test_every_level_round_trips_exactly():
    # one encoding holding, per (n_bits, gray) case, one element per level
    fields = [
        BitField(f"x{n}{'g' if gray else 'b'}", n, -1.5, 4.0, gray=gray, shape=(2**n,))
        for n, gray in LEVEL_CASES
    ]
    enc = BitEncoding(fields)
    bits = np.concatenate([level_bits(n, gray).ravel() for n, gray in LEVEL_CASES])
    decoded = enc.decode(jnp.asarray(bits))
    for f in fields:
        value = np.asarray(decoded[f.name], np.float64)
        expected = -1.5 + np.arange(2**f.n_bits) * 5.5 / (2**f.n_bits - 1)
        np.testing.assert_allclose(value, expected, rtol=0, atol=1e-6)
        assert value[0] == -1.5 and value[-1] == 4.0, f.name
    back = enc.encode(decoded)
    assert back.dtype == jnp.uint8
    np.testing.assert_array_equal(back, bits)


def test_gray_code_neighbours_differ_by_one_bit():
    np.testing.assert_array_equal(gray_encode(jnp.arange(8)), [0, 1, 3, 2, 6, 7, 5, 4])
    for n_bits in (2, 4, 6):
        rows = level_bits(n_bits, gray=True)
        enc = BitEncoding([BitField("x", n_bits, 0.0, 1.0, gray=True, shape=())])
        values = np.asarray(jax.vmap(enc.decode)(jnp.asarray(rows))["x"])
        levels = np.round(values * (2**n_bits - 1)).astype(int)
        np.testing.assert_array_equal(levels, np.arange(2**n_bits))
        assert np.all(np.abs(np.diff(rows.astype(int), axis=0)).sum(axis=1) == 1)


def test_known_hand_values():
    plain = BitEncoding([BitField("tau", 5, 1.0, 70.0, shape=())])
    gray = BitEncoding([BitField("tau", 5, 1.0, 70.0, gray=True, shape=())])
    bits = jnp.asarray([1, 0, 1, 1, 0], jnp.uint8)
    # plain 10110 = 22; Gray 10110 -> binary 11011 = 27
    assert float(plain.decode(bits)["tau"]) == pytest.approx(1 + 22 * 69 / 31, abs=1e-5)
    assert float(gray.decode(bits)["tau"]) == pytest.approx(1 + 27 * 69 / 31, abs=1e-5)
    table = BitEncoding([BitField("eta", 2, values=(0.0, 0.3, 0.6, 1.0), shape=(4,))])
    decoded = table.decode(jnp.asarray([0, 0, 0, 1, 1, 0, 1, 1], jnp.uint8))["eta"]
    np.testing.assert_allclose(decoded, [0.0, 0.3, 0.6, 1.0], atol=1e-7)
    rule = BitEncoding([BitField("rule", 2, values=(0, 1, 2, 3), shape=(2,))])
    assert rule.decode(jnp.asarray([1, 0, 1, 1], jnp.uint8))["rule"].dtype == jnp.int32


def test_encode_picks_the_nearest_level():
    enc = BitEncoding([BitField("x", 2, 0.0, 3.0, shape=(6,))])  # levels 0, 1, 2, 3
    bits = enc.encode({"x": jnp.asarray([0.4, 0.6, 2.49, -7.0, 9.0, np.nan])})
    np.testing.assert_array_equal(
        enc.decode(bits)["x"], np.asarray([0, 1, 2, 0, 3, 0], np.float32)
    )
    table = BitEncoding([BitField("eta", 2, values=(0.0, 0.3, 0.6, 1.0), shape=(3,))])
    bits = table.encode({"eta": jnp.asarray([0.16, 0.44, 0.9])})
    np.testing.assert_allclose(table.decode(bits)["eta"], [0.3, 0.3, 1.0], atol=1e-7)


def parse_ctrnn_reference(bits, n=5, i=6):
    """Paper-002 CTRNN layout read by hand: per neuron tau, theta, n + i weights."""

    def value(chunk, low, high):
        k = int("".join(str(int(b)) for b in chunk), 2)
        return low + k * (high - low) / 31.0

    tau, theta = np.zeros(n), np.zeros(n)
    w, w_in = np.zeros((n, n)), np.zeros((n, i))
    pos = 0
    for neuron in range(n):
        genes = [bits[pos + 5 * g : pos + 5 * g + 5] for g in range(2 + n + i)]
        tau[neuron] = value(genes[0], 1.0, 70.0)
        theta[neuron] = value(genes[1], -1.0, 1.0)
        w[neuron] = [value(c, -5.0, 5.0) for c in genes[2 : 2 + n]]
        w_in[neuron] = [value(c, -5.0, 5.0) for c in genes[2 + n :]]
        pos += 5 * (2 + n + i)
    return tau, theta, w, w_in


def test_paper002_ctrnn_layout():
    assert CTRNN_BITS.n_bits == 325
    strings = jnp.asarray(np.random.default_rng(0).integers(0, 2, (20, 325), np.uint8))
    decoded = jax.jit(jax.vmap(CTRNN_BITS.decode))(strings)
    for s in range(20):
        bits = np.asarray(strings[s])
        for name, ref in zip(
            ("tau", "theta", "w", "w_in"), parse_ctrnn_reference(bits), strict=True
        ):
            np.testing.assert_allclose(
                getattr(decoded, name)[s], ref, rtol=1e-6, atol=1e-5
            )
    assert np.all((decoded.tau >= 1) & (decoded.tau <= 70))
    assert np.all((decoded.theta >= -1) & (decoded.theta <= 1))
    assert np.all(np.abs(decoded.w) <= 5) and np.all(np.abs(decoded.w_in) <= 5)
    np.testing.assert_array_equal(decoded.gain, np.ones((20, 5), np.float32))
    np.testing.assert_array_equal(jax.vmap(CTRNN_BITS.encode)(decoded), strings)
    # neuron 1's tau occupies bits 65..69
    np.testing.assert_array_equal(CTRNN_BITS.field_bits("tau")[1], np.arange(65, 70))
    _, out = nets.rollout(
        CTRNN, CTRNN_BITS.decode(strings[0]), jax.random.key(0), jnp.ones((20, 6))
    )
    assert np.all(np.isfinite(out))


def test_paper002_pnn_layout():
    assert PNN_BITS.n_bits == 60
    strings = jnp.asarray(np.random.default_rng(1).integers(0, 2, (50, 60), np.uint8))
    decoded = jax.jit(jax.vmap(PNN_BITS.decode))(strings)
    assert decoded.rule.dtype == jnp.int32
    s = np.asarray(strings).reshape(50, 12, 5)
    np.testing.assert_array_equal(decoded.sign, np.where(s[..., 0] == 1, 1.0, -1.0))
    np.testing.assert_array_equal(decoded.rule, 2 * s[..., 1] + s[..., 2])
    rates = np.asarray([0.0, 0.3, 0.6, 1.0], np.float32)
    np.testing.assert_array_equal(decoded.eta, rates[2 * s[..., 3] + s[..., 4]])
    np.testing.assert_array_equal(jax.vmap(PNN_BITS.encode)(decoded), strings)
    params = nets.PNNParams(
        sign=jnp.asarray([1.0, -1.0] * 6),
        rule=jnp.asarray([0, 1, 2, 3] * 3, jnp.int32),
        eta=jnp.asarray([0.0, 0.3, 0.6, 1.0, 1.0, 0.6] * 2),
    )
    again = PNN_BITS.decode(PNN_BITS.encode(params))
    for name in ("sign", "rule", "eta"):
        np.testing.assert_array_equal(getattr(again, name), getattr(params, name))


def test_random_bits_same_key_and_fair():
    a = CTRNN_BITS.random(jax.random.key(5))
    np.testing.assert_array_equal(a, CTRNN_BITS.random(jax.random.key(5)))
    assert a.dtype == jnp.uint8 and set(np.unique(a)) <= {0, 1}
    pop = jax.vmap(CTRNN_BITS.random)(jax.random.split(jax.random.key(6), 1000))
    assert not np.array_equal(pop[0], pop[1])
    # 325000 fair bits: mean 0.5 +- 0.005 (> 5 sigma)
    assert abs(float(pop.mean()) - 0.5) < 0.005
    decoded = jax.jit(jax.vmap(CTRNN_BITS.decode))(pop)
    assert decoded.w.shape == (1000, 5, 5)


def test_rows_order_interleaves_fields():
    enc = BitEncoding(
        [BitField("a", 1, shape=(3,)), BitField("b", 2, shape=(3, 2))], order="rows"
    )
    assert enc.n_bits == 15
    np.testing.assert_array_equal(enc.field_bits("a").ravel(), [0, 5, 10])
    np.testing.assert_array_equal(enc.field_bits("b")[1].ravel(), [6, 7, 8, 9])
    fields = BitEncoding([BitField("a", 1, shape=(3,)), BitField("b", 2, shape=(3, 2))])
    np.testing.assert_array_equal(fields.field_bits("b")[0].ravel(), [3, 4, 5, 6])
    for bits in itertools.islice(itertools.product([0, 1], repeat=15), 0, 2**15, 997):
        arr = jnp.asarray(bits, jnp.uint8)
        np.testing.assert_array_equal(enc.encode(enc.decode(arr)), arr)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="order"):
        BitEncoding([BitField("a", 1, shape=(3,))], order="neurons")
    with pytest.raises(ValueError, match="2\\*\\*n_bits"):
        BitField("eta", 2, values=(0.0, 1.0))
    with pytest.raises(ValueError, match="n_bits"):
        BitField("x", 0)
    with pytest.raises(ValueError, match="low <= high"):
        BitField("x", 3, 1.0, 0.0)
    with pytest.raises(ValueError, match="leading axis"):
        BitEncoding(
            [BitField("a", 1, shape=(3,)), BitField("b", 1, shape=(4,))], order="rows"
        )
    template = CTRNN.param_ranges()[0]
    with pytest.raises(ValueError, match="valid names"):
        BitEncoding([BitField("tau_", 5)], template)
    with pytest.raises(ValueError, match="shape"):
        BitEncoding([BitField("tau", 5, shape=(4,))], template)
    with pytest.raises(ValueError, match="shape"):
        CTRNN_BITS.decode(jnp.zeros(324, jnp.uint8))
    with pytest.raises(ValueError, match="fields"):
        paper002_pnn_bits(CTRNN)
