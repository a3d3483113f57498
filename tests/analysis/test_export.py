"""Exports of networks and graph genomes: JSON round trips and the pure-NumPy step.

The NumPy twin must match the JAX step to 1e-6: per step, from the same state, every
state field and output agree within ``1e-6 * (1 + |x|)`` for CTRNN, PNN and additive
nets. Izhikevich potentials come out of sums of terms up to ~10^3 mV (140, 5 v, w_in x)
whose float32 rounding differs at the last bit between XLA's and NumPy's dot products
and fused multiply-adds, so they are compared at 1e-6 of the largest |v| (100 mV).
"""

import ast
import json
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo import nets
from jaxevo.analysis import activity, export
from jaxevo.genome import GraphSpec, graph_to_vector, to_net

T = 30
KEY = jax.random.key(0)


def _graph_nets():
    spec = GraphSpec(max_nodes=8, n_inputs=3, n_outputs=2, has_bias=True)
    g = spec.dense_random(jax.random.key(5), n_hidden=2, p_connect=0.6)
    g = g.replace(
        tau=jnp.linspace(1.0, 5.0, 8),
        eta=jnp.full((8,), 0.6),
        rule=jnp.arange(8) % 4,
        sign=jnp.where(jnp.arange(8) % 3 == 0, -1.0, 1.0),
    )
    return spec, g


def _cases():
    spec, g = _graph_nets()
    out = {
        "ctrnn": (nets.CTRNN(5, 3), None),
        "ctrnn-beer": (nets.CTRNN(4, 2, variant="beer", gain_range=(0.5, 2.0)), None),
        "pnn": (nets.PNN(9, 3), None),
        "izhikevich": (nets.Izhikevich(6, 2, w_range=(-8.0, 8.0)), None),
        "izhikevich-clip": (nets.Izhikevich(4, 1, clip_peak=True), None),
        "additive": (nets.Additive(7, 3, activation_range=(0, 2)), None),
    }
    for dyn in ("ctrnn", "pnn", "additive"):
        net, params = to_net(spec, g, dyn)
        out[f"graph-{dyn}"] = (net, params)
    return out


CASES = _cases()


def _params(name):
    net, params = CASES[name]
    return net, net.random_params(jax.random.key(1)) if params is None else params


def _inputs(net):
    scale = 15.0 if "Izhikevich" in type(getattr(net, "net", net)).__name__ else 1.0
    return jax.random.uniform(jax.random.key(3), (T, net.n_inputs)) * scale


_record = jax.jit(activity.record, static_argnums=0)  # one compile per net spec


@pytest.mark.parametrize("name", sorted(CASES))
def test_json_round_trip_gives_identical_rollouts(name):
    net, params = _params(name)
    text = export.net_to_json(net, params)
    json.loads(text)  # valid JSON
    net2, params2 = export.net_from_json(text)
    assert net2 == net and type(params2) is type(params)
    for a, b in zip(
        jax.tree_util.tree_leaves(params),
        jax.tree_util.tree_leaves(params2),
        strict=True,
    ):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    xs = _inputs(net)
    out1 = _record(net, params, KEY, xs)["outputs"]
    out2 = _record(net2, params2, KEY, xs)["outputs"]
    np.testing.assert_array_equal(np.asarray(out1), np.asarray(out2))


def test_save_load_and_non_finite_values(tmp_path):
    net = nets.CTRNN(3, 2)
    params = net.random_params(jax.random.key(2))
    w = params.w.at[0, 1].set(jnp.nan).at[1, 2].set(jnp.inf).at[2, 0].set(-jnp.inf)
    params = params.replace(w=w)
    path = export.save_net(tmp_path / "net.json", net, params)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text  # strict JSON
    net2, params2 = export.load_net(path)
    np.testing.assert_array_equal(np.asarray(params2.w), np.asarray(params.w))


def test_bad_documents_raise_value_error():
    net = nets.CTRNN(3, 2)
    doc = export.net_to_dict(net, net.random_params(KEY))
    with pytest.raises(ValueError, match="version"):
        export.net_from_dict({**doc, "version": 99})
    with pytest.raises(ValueError, match="not a jaxevo-net"):
        export.net_from_dict({"format": "other"})
    with pytest.raises(ValueError, match="unknown network type"):
        export.net_from_dict({**doc, "network": {"type": "lstm", "spec": {}}})
    with pytest.raises(ValueError, match="not valid JSON"):
        export.net_from_json("{")
    with pytest.raises(ValueError, match="cannot export a network"):
        export.net_to_dict(object(), net.random_params(KEY))
    bad = dict(doc["params"]["fields"]["w"], data=[1.0])
    with pytest.raises(ValueError, match="needs"):
        export.decode_array(bad)


def test_graph_genome_round_trip():
    spec, g = _graph_nets()
    spec2, g2 = export.genome_from_json(export.genome_to_json(spec, g))
    assert spec2 == spec
    for f in ("node_mask", "role", "conn_mask", "weight", "tau", "rule", "sign"):
        a, b = np.asarray(getattr(g, f)), np.asarray(getattr(g2, f))
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    # the vector form gives the same document
    doc = export.genome_to_dict(spec, graph_to_vector(spec, g))
    _, g3 = export.genome_from_dict(doc)
    np.testing.assert_array_equal(np.asarray(g3.weight), np.asarray(g.weight))
    with pytest.raises(ValueError, match="lacks the fields"):
        export.genome_from_dict({**doc, "fields": {"weight": doc["fields"]["weight"]}})


def _tolerance(name, field, ref):
    if name.startswith("izhikevich") and field == "v":
        return 1e-6 * 100.0
    return 1e-6


@pytest.mark.parametrize("name", sorted(CASES))
def test_numpy_step_matches_jax_step(name):
    net, params = _params(name)
    xs = _inputs(net)
    rec = _record(net, params, KEY, xs)
    start = export.state_to_numpy(net.init(params, KEY))
    fields = list(start)
    states = [start] + [{f: np.asarray(rec[f][t]) for f in fields} for t in range(T)]
    twin = export.numpy_net(net, params)
    for t in range(T):
        new, out = twin.step(states[t], np.asarray(xs[t]))
        assert set(new) == set(fields)
        for f in fields:
            ref = states[t + 1][f]
            assert new[f].dtype == np.float32
            atol = _tolerance(name, f, ref)
            np.testing.assert_allclose(new[f], ref, rtol=1e-6, atol=atol, err_msg=f)
        np.testing.assert_allclose(
            out, np.asarray(rec["outputs"][t]), rtol=1e-6, atol=1e-6
        )


@pytest.mark.parametrize("name", ["ctrnn", "pnn", "additive", "graph-pnn"])
def test_numpy_rollout_follows_jax_rollout(name):
    net, params = _params(name)
    xs = _inputs(net)
    ref = np.asarray(_record(net, params, KEY, xs)["outputs"])
    twin = export.numpy_net(net, params)
    start = export.state_to_numpy(net.init(params, KEY))
    state = twin.init(w=start.get("w"))
    for f in start:  # equal on a CPU; a GPU's sigmoid may differ by an ulp
        np.testing.assert_allclose(state[f], start[f], rtol=2.4e-7, atol=0)
    _, outs = twin.rollout(np.asarray(xs), state)
    np.testing.assert_allclose(outs, ref, rtol=1e-5, atol=1e-5)


def test_exported_module_imports_only_numpy_and_runs_without_jax(tmp_path):
    net, params = _params("graph-pnn")
    path = export.write_numpy_module(tmp_path / "controller.py", net, params)
    tree = ast.parse(path.read_text())
    imported = {
        alias.name.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    } | {
        node.module.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module
    }
    assert imported == {"numpy"}
    xs = np.asarray(_inputs(net))
    w0 = export.state_to_numpy(net.init(params, KEY))["w"]
    np.save(tmp_path / "xs.npy", xs)
    np.save(tmp_path / "w0.npy", w0)
    script = textwrap.dedent(
        f"""
        import sys
        sys.modules["jax"] = None  # any import of jax now fails
        import importlib.util
        import numpy as np
        spec = importlib.util.spec_from_file_location("controller", {str(path)!r})
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        state = mod.init(w=np.load({str(tmp_path / "w0.npy")!r}))
        _, outs = mod.rollout(np.load({str(tmp_path / "xs.npy")!r}), state)
        np.save({str(tmp_path / "out.npy")!r}, outs)
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=60)
    outs = np.load(tmp_path / "out.npy")
    twin = export.numpy_net(net, params)
    _, expected = twin.rollout(xs, twin.init(w=w0))
    np.testing.assert_array_equal(outs, expected)
    module = export.load_numpy_module(path)
    assert module.CONFIG == twin.config
    with pytest.raises(ValueError, match="inputs must have shape"):
        module.step(module.init(seed=0), np.zeros(net.n_inputs + 1))


def test_numpy_pnn_init_draws_weights_in_range():
    net = nets.PNN(6, 2, init_w_range=(0.2, 0.3))
    twin = export.numpy_net(net, net.random_params(KEY))
    w = twin.init(seed=4)["w"]
    assert w.dtype == np.float32 and w.shape == (6, 6)
    assert np.all((w >= 0.2) & (w <= 0.3))
    np.testing.assert_array_equal(w, twin.init(seed=4)["w"])
    assert twin.init(seed=0)["a"][2] == 1.0  # the bias neuron


def test_numpy_step_stays_finite_on_diverging_weights():
    net = nets.CTRNN(3, 1, tau_range=(0.1, 0.1))
    params = net.random_params(KEY).replace(w=jnp.full((3, 3), 1e30))
    twin = export.numpy_net(net, params)
    state = twin.init()
    for _ in range(20):
        state, out = twin.step(state, [1e30])
    assert np.all(np.isfinite(state["y"])) and np.all(np.isfinite(out))
