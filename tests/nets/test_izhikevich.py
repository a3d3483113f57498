"""Izhikevich network vs a float64 NumPy reference and vs neat-python's ``neat.iznn``.

Precision (see jaxevo/nets/izhikevich.py, "Sensitivity"): the 2003 dt = 1 ms Euler map
is chaotic in most regimes, so free-running float32 and float64 spike trains can only be
compared exactly where the map is not (strong drive, mode-locked firing, or
``clip_peak=True``). Everywhere else the comparison is step by step ("teacher-forced"):
both implementations advance from the same state at each of the steps, which checks the
step map itself over the whole trajectory without the chaotic amplification.
Tolerances: spikes exactly equal; v within 1e-5 of its 130 mV operating range
([-100, 30] mV) per step, u within 1e-5 relative (floor 1).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from tests.nets import reference as ref
from tests.nets.helpers import random_params

neat_iznn = pytest.importorskip("neat.iznn")

V_TOL = 1e-5 * 130.0
_CACHE = {}


def _cached(kind, net, build):
    if (kind, net) not in _CACHE:
        _CACHE[kind, net] = build(net)
    return _CACHE[kind, net]


def _build_free_run(net):
    def run(params, inputs):
        def body(state, x):
            state, out = net.step(params, state, x)
            return state, (out, state.v, state.u)

        return jax.lax.scan(body, net.init(params, None), inputs)[1]

    return jax.jit(run)


def _build_batched_step(net):
    """Our step applied to T given states at once: (params, v, u, spikes, inputs)."""

    def one(params, v, u, spikes, x):
        state = nets.IzhikevichState(v=v, u=u, spikes=spikes)
        new, out = net.step(params, state, x)
        return new.v, new.u, out

    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, 0)))


def free_run(net, params, inputs):
    """Our float32 trajectory: (spikes, v, u), each (T, N) NumPy arrays."""
    run = _cached("free", net, _build_free_run)
    spikes, v, u = run(params, jnp.asarray(inputs, jnp.float32))
    return np.asarray(spikes), np.asarray(v), np.asarray(u)


def forced_steps(net, params, v, u, spikes, inputs):
    """Our step from each given state (T, N) (float64 inputs rounded to float32)."""
    step = _cached("batched", net, _build_batched_step)
    args = (jnp.asarray(x, jnp.float32) for x in (v, u, spikes, inputs))
    return tuple(np.asarray(x) for x in step(params, *args))


def ref_trajectory(params, inputs, dt=1.0, clip_peak=False, dtype=np.float64):
    """Reference states (v, u, spikes), each (T + 1, N), the start state first."""
    p = ref.to64(params)
    v = p["c"].astype(dtype)
    u = p["b"].astype(dtype) * v
    s = np.zeros_like(v)
    states = [(v, u, s)]
    for x in inputs:
        v, u, s = ref.izhikevich_step(
            v, u, s, p["a"], p["b"], p["c"], p["d"], p["w"], p["w_in"], x,
            dt=dt, clip_peak=clip_peak, dtype=dtype,
        )  # fmt: skip
        states.append((v, u, s))
    return tuple(np.array(x) for x in zip(*states, strict=True))


def ref_free_run(params, inputs, **kwargs):
    """Reference spike trains (T, N)."""
    return ref_trajectory(params, inputs, **kwargs)[2][1:]


def build_neat(params):
    """neat.iznn network equal to ``params``: neurons 0..N-1, input pins -1..-I."""
    p = ref.to64(params)
    n, n_in = p["w_in"].shape
    neurons = {}
    for i in range(n):
        links = [(j, float(p["w"][i, j])) for j in range(n)]
        links += [(-k - 1, float(p["w_in"][i, k])) for k in range(n_in)]
        neurons[i] = neat_iznn.IZNeuron(
            0.0, float(p["a"][i]), float(p["b"][i]), float(p["c"][i]),
            float(p["d"][i]), links,
        )  # fmt: skip
    return neat_iznn.IZNN(neurons, [-k - 1 for k in range(n_in)], list(range(n)))


def neat_trajectory(params, inputs, dt=1.0):
    """neat.iznn states (v, u, fired), each (T + 1, N), the start state first."""
    network = build_neat(params)
    order = sorted(network.neurons)

    def snapshot():
        return tuple(
            [getattr(network.neurons[i], name) for i in order]
            for name in ("v", "u", "fired")
        )

    states = [snapshot()]
    for x in inputs:
        network.set_inputs([float(v) for v in x])
        network.advance(dt)
        states.append(snapshot())
    return tuple(np.array(x, np.float64) for x in zip(*states, strict=True))


def random_network(net, seed):
    """Random params in the default ranges and random inputs in [0, 10]."""
    params = random_params(net, seed)
    inputs = np.random.default_rng(seed).uniform(0, 10, (1000, net.n_inputs))
    return params, inputs.astype(np.float32)


def moderate_network(net, seed):
    """Random presets, w in [-5, 10], w_in in [0, 10], inputs in [0, 1.5]: v stays
    above -100 mV, so neither jaxevo's clip nor neat's overflow guard ever acts."""
    rng = np.random.default_rng(seed)
    names = sorted(nets.IZHIKEVICH_PRESETS)
    chosen = [names[k] for k in rng.integers(0, len(names), net.n_neurons)]
    w = rng.uniform(-5, 10, (net.n_neurons, net.n_neurons))
    w_in = rng.uniform(0, 10, (net.n_neurons, net.n_inputs))
    params = net.preset_params(chosen, w=w, w_in=w_in)
    inputs = rng.uniform(0, 1.5, (1000, net.n_inputs)).astype(np.float32)
    return params, inputs


def locked_network(net, seed):
    """Strongly driven, excitatory network of RS / chattering / FS neurons.

    Currents of 40-60 plus excitatory coupling put every neuron in a mode-locked
    regime, where spike timing is insensitive to rounding.
    """
    rng = np.random.default_rng(seed)
    names = ["regular_spiking", "chattering", "fast_spiking"]
    chosen = [names[k] for k in rng.integers(0, 3, net.n_neurons)]
    w = rng.uniform(5, 20, (net.n_neurons, net.n_neurons))
    w_in = rng.uniform(40, 60, (net.n_neurons, net.n_inputs))
    params = net.preset_params(chosen, w=w, w_in=w_in)
    return params, np.ones((1000, net.n_inputs), np.float32)


NET = nets.Izhikevich(5, 2)
ROLLOUT = jax.jit(nets.rollout, static_argnums=0)


def test_presets_match_neat_constants():
    pairs = {
        "regular_spiking": neat_iznn.REGULAR_SPIKING_PARAMS,
        "intrinsically_bursting": neat_iznn.INTRINSICALLY_BURSTING_PARAMS,
        "chattering": neat_iznn.CHATTERING_PARAMS,
        "fast_spiking": neat_iznn.FAST_SPIKING_PARAMS,
        "low_threshold": neat_iznn.LOW_THRESHOLD_SPIKING_PARAMS,
    }
    for name, theirs in pairs.items():
        assert nets.IZHIKEVICH_PRESETS[name] == tuple(theirs[k] for k in "abcd")


def test_preset_params_and_errors():
    net = nets.Izhikevich(3, 1)
    p = net.preset_params(["regular_spiking", "fast_spiking", "chattering"])
    np.testing.assert_array_equal(np.asarray(p.a), np.float32([0.02, 0.1, 0.02]))
    np.testing.assert_array_equal(np.asarray(p.c), np.float32([-65, -65, -50]))
    assert p.w.shape == (3, 3) and p.w_in.shape == (3, 1)
    with pytest.raises(ValueError, match="choose one of"):
        net.preset_params("tonic_bursting")
    with pytest.raises(ValueError, match="need 1 or 3"):
        net.preset_params(["regular_spiking"] * 2)
    with pytest.raises(ValueError, match="w must have shape"):
        net.preset_params("regular_spiking", w=np.zeros((2, 2)))


@pytest.mark.parametrize(
    ("clip_peak", "drives"),
    [(False, (50.0, 80.0, 100.0)), (True, (5.0, 10.0, 20.0, 40.0))],
)
def test_regular_spiking_exact_spike_times(clip_peak, drives):
    """1000 steps of one RS neuron at constant drive: float32 == float64 spike times."""
    net = nets.Izhikevich(1, 1, clip_peak=clip_peak)
    for drive in drives:
        params = net.preset_params("regular_spiking", w_in=[[drive]])
        inputs = np.ones((1000, 1), np.float32)
        ours, _, _ = free_run(net, params, inputs)
        expected = ref_free_run(params, inputs, clip_peak=clip_peak)
        assert expected.sum() >= 10
        np.testing.assert_array_equal(np.flatnonzero(ours), np.flatnonzero(expected))


def test_default_scheme_is_chaotic_at_moderate_drive():
    """Why the exact tests pick their regimes: at drive 10 even NumPy float32 and
    float64 spike trains of the same RS neuron part before 1000 ms, while with
    clip_peak they do not."""
    net = nets.Izhikevich(1, 1)
    params = net.preset_params("regular_spiking", w_in=[[10.0]])
    inputs = np.ones((1000, 1), np.float32)
    f32 = ref_free_run(params, inputs, dtype=np.float32)
    f64 = ref_free_run(params, inputs)
    assert not np.array_equal(f32, f64)
    f32 = ref_free_run(params, inputs, clip_peak=True, dtype=np.float32)
    f64 = ref_free_run(params, inputs, clip_peak=True)
    np.testing.assert_array_equal(f32, f64)


def assert_forced_match(net, params, inputs, v, u, spikes):
    """Our step from each state t of a float64 trajectory vs its state t + 1."""
    v1, u1, s1 = forced_steps(net, params, v[:-1], u[:-1], spikes[:-1], inputs)
    np.testing.assert_array_equal(s1, spikes[1:])
    np.testing.assert_allclose(v1, v[1:], rtol=0, atol=V_TOL)
    u_err = np.abs(u1 - u[1:]) / np.maximum(np.abs(u[1:]), 1.0)
    assert u_err.max() < 1e-5


@pytest.mark.parametrize("clip_peak", [False, True])
def test_step_matches_reference_on_random_networks(clip_peak):
    """Default ranges (w in [-20, 20]), random inputs, 1000 teacher-forced steps."""
    net = nets.Izhikevich(5, 2, clip_peak=clip_peak)
    for seed in range(3):
        params, inputs = random_network(net, seed)
        v, u, spikes = ref_trajectory(params, inputs, clip_peak=clip_peak)
        assert spikes.sum() > 50 and v.min() == -100.0  # the v clip is exercised
        assert_forced_match(net, params, inputs, v, u, spikes)


def test_free_run_matches_reference_in_locked_regime():
    for seed in range(3):
        params, inputs = locked_network(NET, seed)
        ours, _, _ = free_run(NET, params, inputs)
        np.testing.assert_array_equal(ours, ref_free_run(params, inputs))


@pytest.mark.parametrize("seed", [0, 1])
def test_reference_equals_neat_scheme(seed):
    """The NumPy reference and neat.iznn, both float64, agree bit for bit (1000 ms)."""
    params, inputs = moderate_network(NET, seed)
    theirs = neat_trajectory(params, inputs)
    assert theirs[0].min() > -100.0  # neither side's clip acts on this network
    assert theirs[2].sum() > 100
    for got, expected in zip(theirs, ref_trajectory(params, inputs), strict=True):
        np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("dt", [1.0, 0.5])
def test_step_matches_neat_iznn_over_1000_steps(dt):
    """Our step from each of neat.iznn's 1000 states gives neat's next state."""
    net = nets.Izhikevich(5, 2, dt=dt)
    params, inputs = moderate_network(net, 7)
    v, u, fired = neat_trajectory(params, inputs, dt=dt)
    assert fired.sum() > 40
    assert_forced_match(net, params, inputs, v, u, fired)


def test_same_spike_trains_as_neat_iznn_over_1000_ms():
    """Free-running spike trains identical to neat.iznn for 1000 ms (locked regime)."""
    for seed in range(3):
        params, inputs = locked_network(NET, seed)
        ours, _, _ = free_run(NET, params, inputs)
        theirs = neat_trajectory(params, inputs)[2][1:]
        assert theirs.sum() > 1000
        np.testing.assert_array_equal(ours, theirs)


def test_init_state():
    params = random_params(NET, 3)
    state = NET.init(params, None)
    np.testing.assert_array_equal(np.asarray(state.v), np.asarray(params.c))
    np.testing.assert_array_equal(np.asarray(state.u), np.asarray(params.b * params.c))
    assert not np.asarray(state.spikes).any()


def test_huge_currents_stay_finite_and_in_range():
    net = nets.Izhikevich(4, 2)
    key = jax.random.key(0)
    for scale in (1e6, -1e6, 1e30):
        params = random_params(net, 0)
        params = params.replace(w=params.w * scale, w_in=params.w_in * abs(scale))
        inputs = jnp.full((50, 2), abs(scale))
        state, spikes = ROLLOUT(net, params, key, inputs)
        for x in (state.v, state.u, spikes):
            assert np.isfinite(np.asarray(x)).all()
        assert (np.asarray(state.v) >= -100).all() and (np.asarray(state.v) <= 30).all()
