"""RealEncoding: round trip vs a NumPy clip reference, integer rounding, masks, jit/vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.genome import RealEncoding

CTRNN = nets.CTRNN(n_neurons=5, n_inputs=6)
PNN = nets.PNN(n_neurons=12, n_inputs=6, has_bias=True)
ENC = RealEncoding.from_net(CTRNN)
PNN_ENC = RealEncoding.from_net(PNN)


def ctrnn_params(seed):
    """Random CTRNN params in the paper ranges, drawn with NumPy."""
    rng = np.random.default_rng(seed)

    def u(low, high, shape):
        return jnp.asarray(rng.uniform(low, high, shape).astype(np.float32))

    return nets.CTRNNParams(
        tau=u(1, 70, 5),
        theta=u(-1, 1, 5),
        w=u(-5, 5, (5, 5)),
        w_in=u(-5, 5, (5, 6)),
        gain=u(0.5, 2, 5),
    )


def pnn_params(seed):
    """Valid random PNN params (signs +-1, rules 0..3, paper rates), drawn with NumPy."""
    rng = np.random.default_rng(seed)
    return nets.PNNParams(
        sign=jnp.asarray(rng.choice([-1.0, 1.0], 12).astype(np.float32)),
        rule=jnp.asarray(rng.integers(0, 4, 12).astype(np.int32)),
        eta=jnp.asarray(rng.choice([0.0, 0.3, 0.6, 1.0], 12).astype(np.float32)),
    )


def test_sizes_skip_degenerate_ranges():
    # CTRNN: tau 5 + theta 5 + w 25 + w_in 30; gain has range [1, 1] and is frozen.
    assert ENC.size == 65
    assert PNN_ENC.size == 36
    params = ENC.decode(jnp.zeros(ENC.size))
    np.testing.assert_array_equal(params.gain, np.ones(5, np.float32))


def test_round_trip_equals_clip_reference():
    low, high = np.asarray(ENC.low, np.float64), np.asarray(ENC.high, np.float64)
    span = high - low
    rng = np.random.default_rng(0)
    for _ in range(5):
        v = rng.uniform(low - span, high + span).astype(np.float32)
        back = np.asarray(ENC.encode(ENC.decode(jnp.asarray(v))), np.float64)
        expected = np.clip(v.astype(np.float64), low, high)
        np.testing.assert_allclose(back, expected, rtol=0, atol=1e-6)
    params = ENC.decode(ENC.high)
    np.testing.assert_array_equal(params.tau, np.full(5, 70.0, np.float32))
    np.testing.assert_array_equal(params.w, np.full((5, 5), 5.0, np.float32))


def test_decode_places_genes_in_the_right_leaves():
    params = ctrnn_params(3).replace(gain=jnp.ones(5))
    decoded = ENC.decode(ENC.encode(params))
    for name in ("tau", "theta", "w", "w_in", "gain"):
        np.testing.assert_array_equal(getattr(decoded, name), getattr(params, name))


def test_integer_fields_rounded_and_cast():
    genome = np.array(PNN_ENC.encode(pnn_params(0)))
    rule_slots = np.arange(12, 24)  # leaf order of PNNParams: sign, rule, eta
    genome[rule_slots] = [
        2.4,
        2.6,
        -1.0,
        7.0,
        0.49,
        0.51,
        1.5,
        2.5,
        3.0,
        0.0,
        1.0,
        np.nan,
    ]
    params = PNN_ENC.decode(jnp.asarray(genome))
    assert params.rule.dtype == jnp.int32
    # round half to even (2.5 -> 2, 1.5 -> 2), clip to [0, 3], NaN -> low (0)
    np.testing.assert_array_equal(params.rule, [2, 3, 0, 3, 0, 1, 2, 2, 3, 0, 1, 0])
    back = PNN_ENC.encode(params)
    np.testing.assert_array_equal(back[rule_slots], np.asarray(params.rule, np.float32))


def test_evolvable_mask_and_template():
    template = ctrnn_params(1)
    low, high = CTRNN.param_ranges()
    evolvable = jax.tree.map(lambda x: True, template).replace(w=False, gain=False)
    enc = RealEncoding(template, low, high, evolvable=evolvable)
    assert enc.size == 5 + 5 + 30
    params = enc.decode(enc.random(jax.random.key(2)))
    np.testing.assert_array_equal(params.w, template.w)
    np.testing.assert_array_equal(params.gain, template.gain)
    assert not np.array_equal(params.w_in, template.w_in)
    # per-element mask: only the diagonal of w evolves
    per_element = evolvable.replace(
        tau=False, theta=False, w_in=False, w=jnp.eye(5, dtype=bool)
    )
    enc = RealEncoding(template, low, high, evolvable=per_element)
    assert enc.size == 5
    params = enc.decode(jnp.full((5,), 2.0))
    expected = np.where(np.eye(5, dtype=bool), 2.0, np.asarray(template.w))
    np.testing.assert_array_equal(params.w, expected.astype(np.float32))


def test_random_in_ranges_and_integers_uniform():
    keys = jax.random.split(jax.random.key(4), 1000)
    genomes = jax.vmap(PNN_ENC.random)(keys)
    low, high = np.asarray(PNN_ENC.low), np.asarray(PNN_ENC.high)
    g = np.asarray(genomes)
    assert np.all(g >= low) and np.all(g <= high)
    rules = g[:, 12:24].ravel()
    np.testing.assert_array_equal(rules, np.round(rules))
    # 12000 draws of a uniform over {0, 1, 2, 3}: each frequency 0.25 +- 0.02 (> 5 sigma)
    freq = np.bincount(rules.astype(int), minlength=4) / rules.size
    assert np.all(np.abs(freq - 0.25) < 0.02), freq


def test_same_key_same_genome_and_jit_vmap():
    a = ENC.random(jax.random.key(7))
    b = ENC.random(jax.random.key(7))
    c = ENC.random(jax.random.key(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    pop = jax.vmap(ENC.random)(jax.random.split(jax.random.key(9), 1000))
    decoded = jax.jit(jax.vmap(ENC.decode))(pop)
    assert decoded.w.shape == (1000, 5, 5) and decoded.w_in.shape == (1000, 5, 6)
    one = ENC.decode(pop[17])
    for name in ("tau", "w", "w_in"):
        np.testing.assert_array_equal(getattr(decoded, name)[17], getattr(one, name))
    step = jax.jit(jax.vmap(lambda v: ENC.encode(ENC.decode(v))))
    np.testing.assert_array_equal(step(pop), pop)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="shape"):
        ENC.decode(jnp.zeros(ENC.size + 1))
    low, high = CTRNN.param_ranges()
    template = ctrnn_params(0)
    with pytest.raises(ValueError, match="structure"):
        RealEncoding(template, {"tau": 0.0}, high)
    with pytest.raises(ValueError, match="low <= high"):
        RealEncoding(template, high, low)
    with pytest.raises(ValueError, match="structure"):
        ENC.encode({"tau": jnp.zeros(5)})
    with pytest.raises(ValueError, match="param_ranges"):
        RealEncoding.from_net(object())
