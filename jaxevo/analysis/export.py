"""Export evolved networks: JSON (genomes, net specs and params) and pure-NumPy code.

A genome to JSON, and to a plain NumPy step function that needs no JAX. Covers the four dynamics of ``jaxevo.nets`` and the wrappers the graph decoders
produce (``jaxevo.genome.graph``):

- ``CTRNN``: paper 002 eq. 2, forward Euler, ``"paper"`` and ``"beer"`` variants;
- ``PNN``: paper 002 eq. 3-4, the four Hebb rules, bias neuron, halved sensory
  activity in the learning rule;
- ``Izhikevich``: Izhikevich (2003) with two v half-steps and the numerical guards;
- ``Additive``: paper 000's discrete-time additive network with input buffers;
- ``BiasInput`` (an input fixed at 1 appended) and ``MaskedPNN`` (synapses only where a
  mask is 1) around them.

JSON: ``net_to_dict`` / ``net_from_dict`` (and ``save_net`` / ``load_net``) store the
spec's fields and every params array (dtype, shape, flat data; NaN / Inf as strings),
so a round trip restores the exact float32 values and bit-identical rollouts.
``genome_to_dict`` / ``genome_from_dict`` do the same for a ``GraphGenome`` and its
``GraphSpec``.

NumPy: ``numpy_net(net, params)`` returns a ``NumpyNet`` whose ``init`` / ``step``
repeat the JAX equations in float32 NumPy, in the same order (states are dicts of the
JAX state's fields). ``numpy_source`` writes the same functions, the static config and
the params as Python literals into a standalone module that imports only ``numpy``
(``write_numpy_module``); import it and call ``state = init()``,
``state, outputs = step(state, inputs)``. States hold the same fields as the JAX
states (e.g. a CTRNN's potentials ``y`` and, where the JAX state caches them, their
activations ``a``). The PNN draws its initial weights from NumPy's
generator (``init(seed=...)``) or takes them (``init(w=...)``), since JAX keys cannot be
reproduced without JAX.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np

import jaxevo
from jaxevo.genome.graph import (
    BiasInput,
    GraphGenome,
    GraphSpec,
    MaskedPNN,
    MaskedPNNParams,
    vector_to_graph,
)
from jaxevo.nets import (
    CTRNN,
    PNN,
    Additive,
    AdditiveParams,
    CTRNNParams,
    CTRNNState,
    Izhikevich,
    IzhikevichParams,
    PNNParams,
)
from jaxevo.nets._common import STATE_BOUND
from jaxevo.nets.izhikevich import CURRENT_BOUND, U_BOUND, V_MAX, V_MIN, V_PEAK

NET_FORMAT = "jaxevo-net"
GENOME_FORMAT = "jaxevo-graph-genome"
FORMAT_VERSION = 1

NET_TYPES: dict[str, type] = {
    "ctrnn": CTRNN,
    "pnn": PNN,
    "izhikevich": Izhikevich,
    "additive": Additive,
}
WRAPPER_TYPES: dict[str, type] = {"bias_input": BiasInput, "masked_pnn": MaskedPNN}
PARAM_TYPES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        CTRNNParams,
        PNNParams,
        IzhikevichParams,
        AdditiveParams,
        MaskedPNNParams,
    )
}
_NON_FINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


# ------------------------------------------------------------------ array coding
def encode_array(x: Any) -> dict[str, Any]:
    """An array as ``{"dtype", "shape", "data"}`` (flat list; NaN / Inf as strings)."""
    a = np.asarray(x)
    if a.dtype.kind == "f":
        data = [
            float(v) if math.isfinite(v) else ("nan" if math.isnan(v) else repr(v))
            for v in a.astype(np.float64).ravel().tolist()
        ]
    elif a.dtype.kind == "b":
        data = [bool(v) for v in a.ravel().tolist()]
    elif a.dtype.kind in "iu":
        data = [int(v) for v in a.ravel().tolist()]
    else:
        raise ValueError(f"cannot export an array of dtype {a.dtype}; use numbers")
    return {"dtype": a.dtype.name, "shape": list(a.shape), "data": data}


def decode_array(obj: Mapping[str, Any]) -> np.ndarray:
    """Inverse of ``encode_array``."""
    try:
        dtype = np.dtype(obj["dtype"])
        shape = tuple(int(s) for s in obj["shape"])
        data = [_NON_FINITE.get(v, v) if isinstance(v, str) else v for v in obj["data"]]
    except (KeyError, TypeError) as err:
        raise ValueError(
            f"not an encoded array (need dtype, shape, data): {err}"
        ) from None
    if len(data) != math.prod(shape):
        raise ValueError(
            f"encoded array holds {len(data)} values, its shape {shape} needs "
            f"{math.prod(shape)}"
        )
    return np.asarray(data, dtype=dtype).reshape(shape)


def _encode_params(params: Any) -> dict[str, Any]:
    name = type(params).__name__
    if name not in PARAM_TYPES:
        raise ValueError(
            f"cannot export params of type {name}; supported: {sorted(PARAM_TYPES)}"
        )
    fields = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            fields[f.name] = _encode_params(value)
        else:
            fields[f.name] = encode_array(value)
    return {"type": name, "fields": fields}


def _decode_params(obj: Mapping[str, Any]) -> Any:
    name = obj.get("type") if isinstance(obj, Mapping) else None
    if name not in PARAM_TYPES:
        raise ValueError(
            f"unknown params type {name!r}; supported: {sorted(PARAM_TYPES)}"
        )
    cls = PARAM_TYPES[name]
    fields = obj.get("fields", {})
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in fields:
            raise ValueError(f"{name} in the file lacks the field {f.name!r}")
        value = fields[f.name]
        if isinstance(value, Mapping) and "type" in value:
            kwargs[f.name] = _decode_params(value)
        else:
            kwargs[f.name] = jax.numpy.asarray(decode_array(value))
    return cls(**kwargs)


def _spec_fields(spec: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def _encode_net(net: Any) -> dict[str, Any]:
    for name, cls in WRAPPER_TYPES.items():
        if type(net) is cls:
            return {"type": name, "net": _encode_net(net.net)}
    for name, cls in NET_TYPES.items():
        if type(net) is cls:
            return {"type": name, "spec": _spec_fields(net)}
    raise ValueError(
        f"cannot export a network of type {type(net).__name__}; supported: "
        f"{sorted(NET_TYPES) + sorted(WRAPPER_TYPES)}"
    )


def _decode_net(obj: Mapping[str, Any]) -> Any:
    kind = obj.get("type") if isinstance(obj, Mapping) else None
    if kind in WRAPPER_TYPES:
        return WRAPPER_TYPES[kind](_decode_net(obj["net"]))
    if kind not in NET_TYPES:
        raise ValueError(
            f"unknown network type {kind!r}; supported: "
            f"{sorted(NET_TYPES) + sorted(WRAPPER_TYPES)}"
        )
    spec = {k: tuple(v) if isinstance(v, list) else v for k, v in obj["spec"].items()}
    return NET_TYPES[kind](**spec)


def _check_header(obj: Any, fmt: str) -> None:
    if not isinstance(obj, Mapping) or obj.get("format") != fmt:
        found = obj.get("format") if isinstance(obj, Mapping) else type(obj).__name__
        raise ValueError(f"not a {fmt} document (format {found!r})")
    if obj.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{fmt} version {obj.get('version')!r} is not supported; this jaxevo "
            f"reads version {FORMAT_VERSION}"
        )


# ---------------------------------------------------------------------- nets
def net_to_dict(net: Any, params: Any) -> dict[str, Any]:
    """A JSON-able description of a network spec and its params."""
    return {
        "format": NET_FORMAT,
        "version": FORMAT_VERSION,
        "jaxevo_version": jaxevo.__version__,
        "network": _encode_net(net),
        "params": _encode_params(params),
    }


def net_from_dict(obj: Mapping[str, Any]) -> tuple[Any, Any]:
    """Inverse of ``net_to_dict``: ``(net, params)``."""
    _check_header(obj, NET_FORMAT)
    return _decode_net(obj["network"]), _decode_params(obj["params"])


def net_to_json(net: Any, params: Any, *, indent: int | None = None) -> str:
    """``net_to_dict`` as a JSON string."""
    return json.dumps(net_to_dict(net, params), indent=indent)


def net_from_json(text: str) -> tuple[Any, Any]:
    """``(net, params)`` from ``net_to_json`` text."""
    return net_from_dict(_loads(text))


def save_net(path: str | Path, net: Any, params: Any) -> Path:
    """Write ``net_to_json`` to ``path``; returns the path."""
    path = Path(path)
    path.write_text(net_to_json(net, params, indent=1))
    return path


def load_net(path: str | Path) -> tuple[Any, Any]:
    """``(net, params)`` from a file written by ``save_net``."""
    return net_from_json(Path(path).read_text())


def _loads(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"not valid JSON: {err}") from None


# -------------------------------------------------------------------- genomes
def genome_to_dict(spec: GraphSpec, genome: GraphGenome | Any) -> dict[str, Any]:
    """A JSON-able graph genome (a ``GraphGenome`` or its ``graph_to_vector``)."""
    g = genome if isinstance(genome, GraphGenome) else vector_to_graph(spec, genome)
    fields = {f.name: encode_array(getattr(g, f.name)) for f in dataclasses.fields(g)}
    return {
        "format": GENOME_FORMAT,
        "version": FORMAT_VERSION,
        "jaxevo_version": jaxevo.__version__,
        "spec": _spec_fields(spec),
        "fields": fields,
    }


def genome_from_dict(obj: Mapping[str, Any]) -> tuple[GraphSpec, GraphGenome]:
    """Inverse of ``genome_to_dict``: ``(spec, genome)``."""
    _check_header(obj, GENOME_FORMAT)
    spec = GraphSpec(**obj["spec"])
    fields = obj["fields"]
    missing = [f.name for f in dataclasses.fields(GraphGenome) if f.name not in fields]
    if missing:
        raise ValueError(f"the genome document lacks the fields {missing}")
    g = GraphGenome(
        **{
            f.name: jax.numpy.asarray(decode_array(fields[f.name]))
            for f in dataclasses.fields(GraphGenome)
        }
    )
    if g.weight.shape != (spec.max_nodes, spec.max_nodes):
        raise ValueError(
            f"genome weight shape {g.weight.shape} does not match max_nodes="
            f"{spec.max_nodes}"
        )
    return spec, g


def genome_to_json(
    spec: GraphSpec, genome: GraphGenome | Any, *, indent: int | None = None
) -> str:
    """``genome_to_dict`` as a JSON string."""
    return json.dumps(genome_to_dict(spec, genome), indent=indent)


def genome_from_json(text: str) -> tuple[GraphSpec, GraphGenome]:
    """``(spec, genome)`` from ``genome_to_json`` text."""
    return genome_from_dict(_loads(text))


# ------------------------------------------------- pure-NumPy dynamics (exported)
# Every function below uses only ``np`` and the constants passed in ``config``; their
# source is copied verbatim into the modules ``numpy_source`` writes.


def _np_saturate(x, bound):
    x = np.nan_to_num(x, nan=0.0, posinf=bound, neginf=-bound)
    return np.clip(x, -bound, bound).astype(np.float32)


def _np_clip(x, low, high):
    x = np.nan_to_num(x, nan=low, posinf=high, neginf=low)
    return np.clip(x, low, high).astype(np.float32)


def _np_sigmoid(x):
    with np.errstate(over="ignore"):
        return (np.float32(1.0) / (np.float32(1.0) + np.exp(-x))).astype(np.float32)


def _np_activation(code, x):
    return np.where(code == 0, np.tanh(x), np.where(code == 1, _np_sigmoid(x), x))


def _np_hebb(rule, w, x, y):
    xy = x * y
    grow = (1.0 - w) * xy
    post = w * (-1.0 + x) * y + grow
    pre = w * x * (-1.0 + y) + grow
    f = np.tanh(4.0 * (1.0 - np.abs(x - y)) - 2.0)
    cov = np.where(f > 0, (1.0 - w) * f, w * f)
    return np.where(
        rule == 0, grow, np.where(rule == 1, post, np.where(rule == 2, pre, cov))
    )


def _np_inputs(config, inputs):
    x = np.asarray(inputs, np.float32).reshape(-1)
    if x.shape != (config["n_inputs"],):
        raise ValueError(
            f"inputs must have shape ({config['n_inputs']},), got {np.shape(inputs)}"
        )
    if config["bias_input"]:
        x = np.append(x, np.float32(1.0)).astype(np.float32)
    return x


def _np_init(config, params, seed=None, w=None):
    kind, n = config["kind"], config["n_neurons"]
    if kind == "ctrnn":
        y = np.zeros(n, np.float32)
        if not config["keep_activation"]:
            return {"y": y}
        if config["variant"] == "paper":
            return {"y": y, "a": _np_sigmoid(y - params["theta"])}
        return {"y": y, "a": _np_sigmoid(params["gain"] * (y + params["theta"]))}
    if kind == "additive":
        return {"o": np.zeros(n, np.float32)}
    if kind == "izhikevich":
        v = _np_clip(params["c"], config["v_min"], config["v_peak"])
        u = _np_clip(params["b"] * v, -config["u_bound"], config["u_bound"])
        return {"v": v, "u": u, "spikes": np.zeros(n, np.float32)}
    if w is None:
        low, high = config["init_w_range"]
        rng = np.random.default_rng(seed)
        w = rng.uniform(low, high, (n, n))
    w = np.asarray(w, np.float32)
    if "mask" in params:
        w = w * params["mask"]
    a = np.zeros(n, np.float32)
    if config["has_bias"]:
        a[config["n_inputs_net"]] = 1.0
    return {"a": a, "w": w.astype(np.float32)}


def _np_step(config, params, state, inputs):
    x = _np_inputs(config, inputs)
    kind = config["kind"]
    if kind == "ctrnn":
        y = state["y"]
        bound = config["state_bound"]
        if "a" in state:
            act = state["a"]
        elif config["variant"] == "paper":
            act = _np_sigmoid(y - params["theta"])
        else:
            act = _np_sigmoid(params["gain"] * (y + params["theta"]))
        drive = params["w"] @ act + params["w_in"] @ x
        y = _np_saturate(
            y + config["dt"] / params["tau"] * (-y + _np_saturate(drive, bound)), bound
        )
        if config["variant"] == "paper":
            out = _np_sigmoid(y - params["theta"])
        else:
            out = _np_sigmoid(params["gain"] * (y + params["theta"]))
        if config["keep_activation"]:
            return {"y": y, "a": out}, out
        return {"y": y}, out
    if kind == "additive":
        n_in = config["n_inputs_net"]
        o = np.concatenate([x, state["o"][n_in:]]).astype(np.float32)
        net = _np_saturate(
            params["w"][n_in:] @ o + params["b"][n_in:], config["state_bound"]
        )
        hidden = _np_activation(np.round(params["activation"][n_in:]), net)
        o = np.concatenate([x, hidden]).astype(np.float32)
        return {"o": o}, o
    if kind == "izhikevich":
        current = _np_saturate(
            params["w"] @ state["spikes"] + params["w_in"] @ x, config["current_bound"]
        )
        half = np.float32(0.5 * config["dt"])
        v_max = config["v_peak"] if config["clip_peak"] else config["v_max"]
        v, u = state["v"], state["u"]
        for _ in range(2):
            dv = 0.04 * v * v + 5.0 * v + 140.0 - u + current
            v = _np_clip(v + half * dv, config["v_min"], v_max)
        u_bound = config["u_bound"]
        u = _np_clip(
            u + np.float32(config["dt"]) * params["a"] * (params["b"] * v - u),
            -u_bound,
            u_bound,
        )
        fired = v >= config["v_peak"]
        v = _np_clip(np.where(fired, params["c"], v), config["v_min"], config["v_peak"])
        u = _np_clip(np.where(fired, u + params["d"], u), -u_bound, u_bound)
        spikes = fired.astype(np.float32)
        return {"v": v, "u": u, "spikes": spikes}, spikes
    n, n_in = config["n_neurons"], config["n_inputs_net"]
    bound = config["state_bound"]
    w = state["w"]
    if "mask" in params:
        w = w * params["mask"]
    sign = np.where(params["sign"] >= 0, 1.0, -1.0).astype(np.float32)
    external = np.concatenate([x, np.zeros(n - n_in, np.float32)])
    a = _np_sigmoid((w * sign[None, :]) @ state["a"]) + external
    a = _np_saturate(a, bound)
    if config["has_bias"]:
        a[n_in] = 1.0
    halve = np.where(np.arange(n) < n_in, 0.5, 1.0).astype(np.float32)
    h = a * halve
    rule = np.clip(np.round(params["rule"]), 0, 3)
    dw = _np_hebb(rule[:, None], w, h[None, :], h[:, None])
    w = np.clip(_np_saturate(w + params["eta"][:, None] * dw, bound), 0.0, 1.0)
    if "mask" in params:
        w = w * params["mask"]
    return {"a": a, "w": w.astype(np.float32)}, a


_EXPORTED_FUNCTIONS = (
    _np_saturate,
    _np_clip,
    _np_sigmoid,
    _np_activation,
    _np_hebb,
    _np_inputs,
    _np_init,
    _np_step,
)


# ----------------------------------------------------------- config and params
def _unwrap(net: Any) -> tuple[Any, bool, bool]:
    bias_input = masked = False
    while type(net) in WRAPPER_TYPES.values():
        if isinstance(net, BiasInput):
            bias_input = True
        else:
            masked = True
        net = net.net
    if type(net) not in NET_TYPES.values():
        raise ValueError(
            f"no NumPy export for {type(net).__name__}; supported: "
            f"{sorted(NET_TYPES) + sorted(WRAPPER_TYPES)}"
        )
    return net, bias_input, masked


def numpy_config(net: Any) -> dict[str, Any]:
    """Static numbers of the exported step (kind, sizes, dt, bounds, options)."""
    inner, bias_input, _ = _unwrap(net)
    kind = next(k for k, cls in NET_TYPES.items() if type(inner) is cls)
    config: dict[str, Any] = {
        "kind": kind,
        "n_neurons": int(inner.n_neurons),
        "n_inputs": int(inner.n_inputs) - int(bias_input),
        "n_inputs_net": int(inner.n_inputs),
        "bias_input": bias_input,
        "state_bound": STATE_BOUND,
    }
    if kind == "ctrnn":
        state_names = [f.name for f in dataclasses.fields(CTRNNState)]
        config.update(
            dt=float(inner.dt),
            variant=inner.variant,
            keep_activation="a" in state_names,
        )
    elif kind == "izhikevich":
        config.update(
            dt=float(inner.dt),
            clip_peak=bool(inner.clip_peak),
            v_peak=V_PEAK,
            v_min=V_MIN,
            v_max=V_MAX,
            u_bound=U_BOUND,
            current_bound=CURRENT_BOUND,
        )
    elif kind == "pnn":
        config.update(
            has_bias=bool(inner.has_bias),
            init_w_range=[float(v) for v in inner.init_w_range],
        )
    return config


def numpy_params(net: Any, params: Any) -> dict[str, np.ndarray]:
    """The params as a flat dict of float32 / int32 NumPy arrays (``mask`` included)."""
    _, _, masked = _unwrap(net)
    if masked != isinstance(params, MaskedPNNParams):
        raise ValueError(
            f"params of type {type(params).__name__} do not fit a "
            f"{type(net).__name__}; MaskedPNN takes MaskedPNNParams"
        )
    if isinstance(params, MaskedPNNParams):
        flat = {k: np.asarray(v) for k, v in _fields(params.pnn).items()}
        flat["mask"] = np.asarray(params.mask, np.float32)
        return flat
    return {k: np.asarray(v) for k, v in _fields(params).items()}


def _fields(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def state_to_numpy(state: Any) -> dict[str, np.ndarray]:
    """A JAX network state -> the dict of NumPy arrays the exported step uses."""
    return {k: np.asarray(v) for k, v in _fields(state).items()}


@dataclasses.dataclass(frozen=True, eq=False)
class NumpyNet:
    """A network as pure NumPy: ``init`` / ``step`` / ``rollout`` on dict states.

    Attributes:
        config: static numbers (``numpy_config``).
        params: parameter arrays (``numpy_params``).
    """

    config: dict[str, Any]
    params: dict[str, np.ndarray]

    def init(self, seed: int | None = None, w: Any = None) -> dict[str, np.ndarray]:
        """Start state (PNN: weights from ``w`` or ``default_rng(seed)``)."""
        return _np_init(self.config, self.params, seed=seed, w=w)

    def step(
        self, state: Mapping[str, np.ndarray], inputs: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """One step: ``(new state, outputs)`` as in the JAX net."""
        return _np_step(self.config, self.params, state, inputs)

    def rollout(
        self, inputs_seq: Any, state: Mapping[str, np.ndarray] | None = None
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Run over ``inputs_seq`` (T, n_inputs); returns (final state, (T, N) outputs)."""
        state = self.init() if state is None else dict(state)
        outputs = []
        for x in np.asarray(inputs_seq, np.float32):
            state, out = self.step(state, x)
            outputs.append(out)
        return state, np.stack(outputs) if outputs else np.zeros((0,), np.float32)


def numpy_net(net: Any, params: Any) -> NumpyNet:
    """The NumPy twin of a JAX network (same equations, float32)."""
    return NumpyNet(numpy_config(net), numpy_params(net, params))


def _literal(value: Any) -> str:
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            body = _float_list(value.astype(np.float64).tolist())
            return f"np.asarray({body}, dtype=np.float32)"
        return f"np.asarray({value.tolist()!r}, dtype=np.{value.dtype.name})"
    return repr(value)


def _float_list(obj: Any) -> str:
    if isinstance(obj, list):
        return "[" + ", ".join(_float_list(v) for v in obj) + "]"
    if math.isnan(obj):
        return "np.nan"
    if math.isinf(obj):
        return "np.inf" if obj > 0 else "-np.inf"
    return repr(obj)


def numpy_source(net: Any, params: Any, *, name: str = "network") -> str:
    """Source of a standalone module (imports only numpy) running this network."""
    nnet = numpy_net(net, params)
    config, values = nnet.config, nnet.params
    header = (
        f'"""{name}: a {config["kind"]} network exported by jaxevo '
        f"{jaxevo.__version__} as pure NumPy (float32; no JAX needed).\n\n"
        "Usage::\n\n"
        "    state = init()                      # PNN: init(seed=0) or init(w=...)\n"
        "    state, outputs = step(state, inputs)  "
        f"# inputs ({config['n_inputs']},)\n"
        '"""\n\n'
        "import numpy as np\n\n"
    )
    lines = [header, f"CONFIG = {config!r}\n\n"]
    lines.append("PARAMS = {\n")
    for key, value in values.items():
        lines.append(f"    {key!r}: {_literal(value)},\n")
    lines.append("}\n\n\n")
    for fn in _EXPORTED_FUNCTIONS:
        lines.append(inspect.getsource(fn) + "\n\n")
    lines.append(
        "def init(seed=None, w=None):\n"
        '    """The start state (PNN weights from ``w`` or ``default_rng(seed)``)."""\n'
        "    return _np_init(CONFIG, PARAMS, seed=seed, w=w)\n\n\n"
        "def step(state, inputs):\n"
        '    """One step: (new state, outputs)."""\n'
        "    return _np_step(CONFIG, PARAMS, state, inputs)\n\n\n"
        "def rollout(inputs_seq, state=None):\n"
        '    """Run over (T, n_inputs) inputs: (final state, (T, N) outputs)."""\n'
        "    state = init() if state is None else dict(state)\n"
        "    outputs = []\n"
        "    for x in np.asarray(inputs_seq, np.float32):\n"
        "        state, out = step(state, x)\n"
        "        outputs.append(out)\n"
        "    return state, np.stack(outputs)\n"
    )
    return "".join(lines)


def write_numpy_module(
    path: str | Path, net: Any, params: Any, *, name: str | None = None
) -> Path:
    """Write ``numpy_source`` to ``path`` (a ``.py`` file); returns the path."""
    path = Path(path)
    if path.suffix != ".py":
        raise ValueError(f"the NumPy module path must end in .py, got {path.name!r}")
    path.write_text(numpy_source(net, params, name=name or path.stem))
    return path


def load_numpy_module(path: str | Path) -> types.ModuleType:
    """Import a module written by ``write_numpy_module`` (runs its code)."""
    path = Path(path)
    module = types.ModuleType(path.stem)
    module.__file__ = str(path)
    exec(compile(path.read_text(), str(path), "exec"), module.__dict__)
    return module
