"""Padded masked graph genome: fixed ``max_nodes`` slots, node and connection masks.

The representation on which the structure strategies (``jaxevo.strategies.structure``)
evolve structure (ENS3, paper 000, the ENS3 paper; EANT spiking
networks, paper 003, the SNN-CPG organisms thesis): every shape is static, topology
changes flip masks. A genome holds, for ``M = max_nodes`` slots,

- ``node_mask (M,)`` bool, ``role (M,)`` int32 (``INPUT``, ``HIDDEN``, ``OUTPUT``,
  ``BIAS``), ``conn_mask (M, M)`` bool and ``weight (M, M)`` float32 with the nets'
  convention ``weight[i, j]`` = link from j to i (diagonal = self-loop, allowed);
- per-node parameters ``bias, tau, theta, gain, izh_a..izh_d, eta, sign`` (float32) and
  ``rule, activation`` (int32), so one genome decodes into any of the four dynamics.

Slot layout of a ``GraphSpec``: ``[0, n_inputs)`` inputs, then the bias slot (if
``has_bias``), then ``n_outputs`` outputs, then hidden slots. Input, bias and output
nodes are always present; hidden slots are switched by ``node_mask``.

The effective weight matrix keeps a link only where it exists, both ends are live and it
does not enter an input or the bias:
``W_eff = where(conn_mask & live[:, None] & live[None, :] & receives[:, None], weight, 0)``
(``where``, not a product, so a NaN/Inf weight of a dead link is exactly 0). A masked-out
node or link therefore has exactly zero effect on every other neuron; dead nodes also get
neutral per-node parameters (``NODE_DEFAULTS``) so they stay finite and quiet.

Decoders (net spec built statically from the ``GraphSpec``; see ``neuron_slots``):
- ``to_additive``: all M slots are nodes (inputs are the Additive net's buffers); the bias
  slot's links, whose source is the constant 1, are folded exactly into ``b``.
- ``to_ctrnn`` / ``to_izhikevich``: inputs are separate, neurons are the non-input slots
  (outputs first, then hidden); ``w_in`` = the effective weight columns of the input
  slots. With ``has_bias`` the bias slot becomes one more input fixed at 1 (the net is
  wrapped in ``BiasInput``, which appends it).
- ``to_pnn``: all M slots are PNN neurons (inputs, bias, outputs, hidden, matching the
  PNN's layout of inputs then bias first); plastic synapses exist only on the graph's
  links (``MaskedPNN`` holds the other magnitudes at exactly 0). Unlike the fully
  recurrent PNN of paper 002, graph inputs receive no links.

``embed_graph`` copies a genome into a larger layout (ENS3 module expansion: new inputs
unconnected); ``graph_to_vector`` / ``vector_to_graph`` flatten a genome for vector
strategies (or use ``RealEncoding`` with a ``GraphGenome`` template and an ``evolvable``
mask to evolve only chosen fields, e.g. the coupling weights of a module fusion).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.nets import (
    CTRNN,
    IZHIKEVICH_PRESETS,
    PNN,
    Additive,
    AdditiveParams,
    CTRNNParams,
    Izhikevich,
    IzhikevichParams,
    PNNParams,
)
from jaxevo.types import PRNGKey

INPUT = 0
HIDDEN = 1
OUTPUT = 2
BIAS = 3
ROLE_NAMES = ("input", "hidden", "output", "bias")

N_RULES = 4
N_ACTIVATIONS = 3
REGULAR_SPIKING = tuple(float(x) for x in IZHIKEVICH_PRESETS["regular_spiking"])

NODE_DEFAULTS = {
    "bias": 0.0,
    "tau": 1.0,
    "theta": 0.0,
    "gain": 1.0,
    "izh_a": REGULAR_SPIKING[0],
    "izh_b": REGULAR_SPIKING[1],
    "izh_c": REGULAR_SPIKING[2],
    "izh_d": REGULAR_SPIKING[3],
    "rule": 0,
    "eta": 0.0,
    "sign": 1.0,
    "activation": 0,
}
"""Per-node values of new and dead nodes: tau 1, gain 1, regular-spiking Izhikevich
(a, b, c, d) = (0.02, 0.2, -65, 8), plain Hebb rule with rate 0, excitatory, tanh."""

NODE_FIELDS = tuple(NODE_DEFAULTS)
INT_NODE_FIELDS = ("rule", "activation")
DYNAMICS = ("additive", "ctrnn", "izhikevich", "pnn")


@struct.dataclass
class GraphGenome:
    """One padded masked graph; every field has a leading axis of ``max_nodes``."""

    node_mask: jax.Array
    role: jax.Array
    conn_mask: jax.Array
    weight: jax.Array
    bias: jax.Array
    tau: jax.Array
    theta: jax.Array
    gain: jax.Array
    izh_a: jax.Array
    izh_b: jax.Array
    izh_c: jax.Array
    izh_d: jax.Array
    rule: jax.Array
    eta: jax.Array
    sign: jax.Array
    activation: jax.Array


@dataclass(frozen=True)
class GraphSpec:
    """Static sizes of a graph genome: ``max_nodes`` slots, inputs, outputs, bias slot."""

    max_nodes: int
    n_inputs: int
    n_outputs: int
    has_bias: bool = False

    def __post_init__(self):
        for name, minimum in (("max_nodes", 1), ("n_inputs", 0), ("n_outputs", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise ValueError(
                    f"GraphSpec: {name} must be an int >= {minimum}, got {value!r}"
                )
        if not isinstance(self.has_bias, bool):
            raise ValueError(
                f"GraphSpec: has_bias must be True or False, got {self.has_bias!r}"
            )
        if self.max_nodes < self.n_fixed:
            raise ValueError(
                f"GraphSpec: max_nodes ({self.max_nodes}) must hold the {self.n_fixed} "
                "input, bias and output slots"
            )

    @property
    def n_bias(self) -> int:
        return int(self.has_bias)

    @property
    def first_output(self) -> int:
        """Slot of the first output node."""
        return self.n_inputs + self.n_bias

    @property
    def first_hidden(self) -> int:
        """Slot of the first hidden node."""
        return self.first_output + self.n_outputs

    @property
    def n_fixed(self) -> int:
        """Number of always-present slots (inputs, bias, outputs)."""
        return self.first_hidden

    @property
    def max_hidden(self) -> int:
        """Number of hidden slots."""
        return self.max_nodes - self.n_fixed

    def roles(self) -> np.ndarray:
        """Role of every slot (int32 numpy array of INPUT/BIAS/OUTPUT/HIDDEN)."""
        role = np.full(self.max_nodes, HIDDEN, np.int32)
        role[: self.n_inputs] = INPUT
        role[self.n_inputs : self.first_output] = BIAS
        role[self.first_output : self.first_hidden] = OUTPUT
        return role

    def empty(self) -> GraphGenome:
        """Inputs, bias and outputs present, no hidden node, no link, default params."""
        m = self.max_nodes
        role = jnp.asarray(self.roles())
        per_node = {
            name: jnp.full(
                (m,),
                value,
                jnp.int32 if name in INT_NODE_FIELDS else jnp.float32,
            )
            for name, value in NODE_DEFAULTS.items()
        }
        return GraphGenome(
            node_mask=role != HIDDEN,
            role=role,
            conn_mask=jnp.zeros((m, m), bool),
            weight=jnp.zeros((m, m), jnp.float32),
            **per_node,
        )

    def minimal(
        self, key: PRNGKey, connect: bool = True, weight_scale: float = 1.0
    ) -> GraphGenome:
        """No hidden node; with ``connect`` every input (and bias) links to every output.

        Weights of the links ~ U[-weight_scale, weight_scale] from ``key``.
        """
        g = self.empty()
        if not connect:
            return g
        role = self.roles()
        source = (role == INPUT) | (role == BIAS)
        conn = jnp.asarray((role == OUTPUT)[:, None] & source[None, :])
        return _with_random_links(key, g, conn, weight_scale)

    def dense_random(
        self,
        key: PRNGKey,
        n_hidden: int | jax.Array,
        p_connect: float | jax.Array,
        weight_scale: float = 1.0,
    ) -> GraphGenome:
        """First ``n_hidden`` hidden slots live; each allowed link present w.p. ``p_connect``.

        Allowed links: between live nodes, any direction, self-loops included, never into
        an input or the bias. Weights ~ U[-weight_scale, weight_scale]; per-node
        parameters are ``NODE_DEFAULTS``. ``n_hidden`` and ``p_connect`` may be traced.
        """
        if isinstance(n_hidden, (int, np.integer)) and not (
            0 <= n_hidden <= self.max_hidden
        ):
            raise ValueError(
                f"n_hidden must be in [0, {self.max_hidden}] for this GraphSpec, "
                f"got {n_hidden}"
            )
        if isinstance(p_connect, (int, float)) and not 0.0 <= p_connect <= 1.0:
            raise ValueError(f"p_connect must be in [0, 1], got {p_connect}")
        k_conn, k_weight = jax.random.split(key)
        g = self.empty()
        slot = jnp.arange(self.max_nodes)
        node_mask = g.node_mask | (slot < self.first_hidden + n_hidden)
        allowed = _receives(g.role)[:, None] & node_mask[:, None] & node_mask[None, :]
        m = self.max_nodes
        conn = allowed & jax.random.bernoulli(k_conn, p_connect, (m, m))
        return _with_random_links(
            k_weight, g.replace(node_mask=node_mask), conn, weight_scale
        )


def _with_random_links(
    key: PRNGKey, g: GraphGenome, conn: jax.Array, weight_scale: float
) -> GraphGenome:
    m = conn.shape[0]
    w = jax.random.uniform(key, (m, m), jnp.float32, -1.0, 1.0) * weight_scale
    return g.replace(conn_mask=conn, weight=jnp.where(conn, w, 0.0))


def _receives(role: jax.Array) -> jax.Array:
    """Slots that may receive links (not inputs, not the bias)."""
    return (role != INPUT) & (role != BIAS)


def live_nodes(g: GraphGenome) -> jax.Array:
    """(M,) bool: nodes that exist (node mask; input, bias and output always)."""
    return g.node_mask | (g.role != HIDDEN)


def link_mask(g: GraphGenome) -> jax.Array:
    """(M, M) bool: links that act (present, both ends live, not into input/bias)."""
    live = live_nodes(g)
    return g.conn_mask & live[:, None] & live[None, :] & _receives(g.role)[:, None]


def effective_weights(g: GraphGenome) -> jax.Array:
    """(M, M) float32 weights with every absent or dead link exactly 0."""
    return jnp.where(link_mask(g), g.weight, 0.0).astype(jnp.float32)


def n_hidden(g: GraphGenome) -> jax.Array:
    """Number of live hidden nodes (int32 scalar)."""
    return jnp.sum(g.node_mask & (g.role == HIDDEN)).astype(jnp.int32)


def n_connections(g: GraphGenome) -> jax.Array:
    """Number of acting links, self-loops included (int32 scalar)."""
    return jnp.sum(link_mask(g)).astype(jnp.int32)


def prune(g: GraphGenome) -> GraphGenome:
    """Make a genome consistent: fixed slots on, dead or forbidden links removed."""
    conn = link_mask(g)
    return g.replace(
        node_mask=live_nodes(g),
        conn_mask=conn,
        weight=jnp.where(conn, g.weight, 0.0).astype(jnp.float32),
    )


def violations(g: GraphGenome, spec: GraphSpec | None = None) -> dict[str, jax.Array]:
    """Each consistency rule -> scalar bool True where the genome breaks it.

    Rules: ``link_into_input`` (a link enters an input or the bias), ``dead_link`` (a
    link touches a masked-out node), ``missing_fixed_node`` (an input, bias or output
    slot is masked out), ``bad_code`` (rule outside 0..3 or activation outside 0..2, a
    role outside 0..3) and, with ``spec``, ``wrong_roles`` (roles differ from the
    spec's slot layout).
    """
    live = g.node_mask
    found = {
        "link_into_input": jnp.any(g.conn_mask & ~_receives(g.role)[:, None]),
        "dead_link": jnp.any(g.conn_mask & ~(live[:, None] & live[None, :])),
        "missing_fixed_node": jnp.any(~g.node_mask & (g.role != HIDDEN)),
        "bad_code": jnp.any((g.rule < 0) | (g.rule >= N_RULES))
        | jnp.any((g.activation < 0) | (g.activation >= N_ACTIVATIONS))
        | jnp.any((g.role < 0) | (g.role > BIAS)),
    }
    if spec is not None:
        if g.role.shape != (spec.max_nodes,):
            raise ValueError(
                f"genome has {g.role.shape[0]} slots, the spec max_nodes={spec.max_nodes}"
            )
        found["wrong_roles"] = jnp.any(g.role != jnp.asarray(spec.roles()))
    return found


def is_consistent(g: GraphGenome, spec: GraphSpec | None = None) -> jax.Array:
    """Scalar bool: no rule of ``violations`` is broken (self-loops are allowed)."""
    return ~jnp.any(jnp.stack(list(violations(g, spec).values())))


def _check_genome(spec: GraphSpec, g: GraphGenome) -> None:
    m = spec.max_nodes
    if g.weight.shape != (m, m) or g.node_mask.shape != (m,):
        raise ValueError(
            f"genome shapes {g.node_mask.shape}/{g.weight.shape} do not match "
            f"GraphSpec(max_nodes={m}); vmap the decoder over a population"
        )


def _node_param(g: GraphGenome, live: jax.Array, name: str) -> jax.Array:
    value = getattr(g, name)
    return jnp.where(live, value, NODE_DEFAULTS[name]).astype(value.dtype)


def neuron_slots(spec: GraphSpec, dynamics: str) -> np.ndarray:
    """Graph slot of each neuron of the decoded net (index = the net's neuron index)."""
    if dynamics not in DYNAMICS:
        raise ValueError(f"unknown dynamics {dynamics!r}; choose one of {DYNAMICS}")
    if dynamics in ("additive", "pnn"):
        return np.arange(spec.max_nodes)
    return np.arange(spec.first_output, spec.max_nodes)


def output_indices(spec: GraphSpec, dynamics: str) -> np.ndarray:
    """Indices of the output nodes in the decoded net's ``outputs`` vector."""
    slots = neuron_slots(spec, dynamics)
    return np.flatnonzero((slots >= spec.first_output) & (slots < spec.first_hidden))


@dataclass(frozen=True)
class BiasInput:
    """A net whose last input is fixed at 1 (the graph's bias slot); same contract."""

    net: Any

    @property
    def n_neurons(self) -> int:
        return self.net.n_neurons

    @property
    def n_inputs(self) -> int:
        return self.net.n_inputs - 1

    def init(self, params: Any, key: PRNGKey) -> Any:
        """The wrapped net's initial state."""
        return self.net.init(params, key)

    def step(self, params: Any, state: Any, inputs: jax.Array) -> tuple[Any, jax.Array]:
        """One step of the wrapped net on ``concat(inputs, [1])``."""
        inputs = jnp.asarray(inputs, jnp.float32)
        if inputs.shape != (self.n_inputs,):
            raise ValueError(
                f"BiasInput: inputs must have shape ({self.n_inputs},), got {inputs.shape}"
            )
        return self.net.step(params, state, jnp.append(inputs, jnp.float32(1.0)))

    def param_ranges(self) -> tuple[Any, Any]:
        """The wrapped net's ranges."""
        return self.net.param_ranges()

    def random_params(self, key: PRNGKey) -> Any:
        """The wrapped net's random params."""
        return self.net.random_params(key)


@struct.dataclass
class MaskedPNNParams:
    """PNN params plus the (N, N) float32 0/1 mask of the synapses that exist."""

    pnn: PNNParams
    mask: jax.Array


@dataclass(frozen=True)
class MaskedPNN:
    """PNN whose synapses exist only where ``mask`` is 1; the others stay exactly 0.

    Magnitudes are multiplied by the mask after ``init`` and after (and before) every
    step, so an absent synapse carries nothing and, the Hebb rules being local to each
    synapse, never influences another one.
    """

    net: PNN

    @property
    def n_neurons(self) -> int:
        return self.net.n_neurons

    @property
    def n_inputs(self) -> int:
        return self.net.n_inputs

    def init(self, params: MaskedPNNParams, key: PRNGKey) -> Any:
        """PNN init (w ~ U[0, 0.1] from ``key``) with the absent synapses zeroed."""
        state = self.net.init(params.pnn, key)
        return state.replace(w=state.w * params.mask)

    def step(
        self, params: MaskedPNNParams, state: Any, inputs: jax.Array
    ) -> tuple[Any, jax.Array]:
        """One PNN step on the masked synapses; returns (state, activations)."""
        state = state.replace(w=state.w * params.mask)
        state, a = self.net.step(params.pnn, state, inputs)
        return state.replace(w=state.w * params.mask), a

    def param_ranges(self) -> tuple[MaskedPNNParams, MaskedPNNParams]:
        """PNN ranges; mask in [0, 1]."""
        low, high = self.net.param_ranges()
        n = self.net.n_neurons
        return (
            MaskedPNNParams(low, jnp.zeros((n, n), jnp.float32)),
            MaskedPNNParams(high, jnp.ones((n, n), jnp.float32)),
        )

    def random_params(self, key: PRNGKey) -> MaskedPNNParams:
        """Random PNN params, every synapse present."""
        n = self.net.n_neurons
        return MaskedPNNParams(
            self.net.random_params(key), jnp.ones((n, n), jnp.float32)
        )


def to_additive(spec: GraphSpec, g: GraphGenome) -> tuple[Additive, AdditiveParams]:
    """Discrete-time additive net over all slots (inputs are its buffers).

    Bias-slot links are folded into ``b`` (its activity is the constant 1); the bias
    slot itself gets ``b = 1`` and a linear activation, so it reads 1 after one step.
    Dead nodes get b = 0 and tanh, so they read exactly 0.
    """
    _check_genome(spec, g)
    live = live_nodes(g)
    w = effective_weights(g)
    b = _node_param(g, live, "bias")
    activation = jnp.clip(_node_param(g, live, "activation"), 0, N_ACTIVATIONS - 1)
    if spec.has_bias:
        k = spec.n_inputs
        b = (b + w[:, k]).at[k].set(1.0)
        w = w.at[:, k].set(0.0)
        activation = activation.at[k].set(2)
    net = Additive(n_nodes=spec.max_nodes, n_inputs=spec.n_inputs)
    return net, AdditiveParams(w=w, b=b, activation=activation.astype(jnp.int32))


def _separate_inputs(spec: GraphSpec, g: GraphGenome):
    w = effective_weights(g)
    neurons = neuron_slots(spec, "ctrnn")
    w_rec = w[neurons][:, neurons]
    w_in = w[neurons][:, : spec.first_output]
    return neurons, w_rec, w_in


def _wrap(spec: GraphSpec, net: Any) -> Any:
    return BiasInput(net) if spec.has_bias else net


def to_ctrnn(
    spec: GraphSpec, g: GraphGenome, dt: float = 1.0, variant: str = "paper"
) -> tuple[Any, CTRNNParams]:
    """CTRNN over the non-input slots; ``w_in`` = effective columns of the input slots.

    Returns ``(CTRNN, params)``, the net wrapped in ``BiasInput`` when the spec has a
    bias slot. Dead neurons get tau 1, theta 0, gain 1 (their potential stays 0).
    """
    _check_genome(spec, g)
    neurons, w_rec, w_in = _separate_inputs(spec, g)
    live = live_nodes(g)

    def node(name):
        return _node_param(g, live, name)[neurons]

    net = CTRNN(
        n_neurons=int(neurons.size),
        n_inputs=spec.first_output,
        dt=dt,
        variant=variant,
    )
    params = CTRNNParams(
        tau=node("tau"), theta=node("theta"), w=w_rec, w_in=w_in, gain=node("gain")
    )
    return _wrap(spec, net), params


def to_izhikevich(
    spec: GraphSpec, g: GraphGenome, dt: float = 1.0
) -> tuple[Any, IzhikevichParams]:
    """Izhikevich net over the non-input slots, inputs as in ``to_ctrnn``.

    Dead neurons get the regular-spiking preset and no input, so they never spike.
    """
    _check_genome(spec, g)
    neurons, w_rec, w_in = _separate_inputs(spec, g)
    live = live_nodes(g)

    def node(name):
        return _node_param(g, live, name)[neurons]

    net = Izhikevich(n_neurons=int(neurons.size), n_inputs=spec.first_output, dt=dt)
    params = IzhikevichParams(
        a=node("izh_a"),
        b=node("izh_b"),
        c=node("izh_c"),
        d=node("izh_d"),
        w=w_rec,
        w_in=w_in,
    )
    return _wrap(spec, net), params


def to_pnn(spec: GraphSpec, g: GraphGenome) -> tuple[MaskedPNN, MaskedPNNParams]:
    """Plastic net over all slots with synapses only on the graph's acting links.

    ``sign`` is taken as +1 where >= 0 else -1, ``rule`` clipped to 0..3. Dead neurons
    get rate 0; their synapses are absent.
    """
    _check_genome(spec, g)
    live = live_nodes(g)
    sign = jnp.where(_node_param(g, live, "sign") >= 0, 1.0, -1.0).astype(jnp.float32)
    rule = jnp.clip(_node_param(g, live, "rule"), 0, N_RULES - 1).astype(jnp.int32)
    eta = _node_param(g, live, "eta")
    net = PNN(n_neurons=spec.max_nodes, n_inputs=spec.n_inputs, has_bias=spec.has_bias)
    params = MaskedPNNParams(
        pnn=PNNParams(sign=sign, rule=rule, eta=eta),
        mask=link_mask(g).astype(jnp.float32),
    )
    return MaskedPNN(net), params


_DECODERS = {
    "additive": to_additive,
    "ctrnn": to_ctrnn,
    "izhikevich": to_izhikevich,
    "pnn": to_pnn,
}


def to_net(
    spec: GraphSpec, g: GraphGenome, dynamics: str, **options
) -> tuple[Any, Any]:
    """Decode into the named dynamics (one of ``DYNAMICS``); options go to the decoder."""
    if dynamics not in _DECODERS:
        raise ValueError(f"unknown dynamics {dynamics!r}; choose one of {DYNAMICS}")
    return _DECODERS[dynamics](spec, g, **options)


def slot_map(
    src: GraphSpec,
    dst: GraphSpec,
    *,
    input_map: tuple[int, ...] | None = None,
    output_map: tuple[int, ...] | None = None,
    hidden_offset: int = 0,
) -> np.ndarray:
    """Slot in ``dst`` of every slot of ``src`` (see ``embed_graph``), int numpy array."""
    input_map = tuple(range(src.n_inputs)) if input_map is None else tuple(input_map)
    output_map = (
        tuple(range(src.n_outputs)) if output_map is None else tuple(output_map)
    )
    for name, mapping, n_src, n_dst in (
        ("input_map", input_map, src.n_inputs, dst.n_inputs),
        ("output_map", output_map, src.n_outputs, dst.n_outputs),
    ):
        if (
            len(mapping) != n_src
            or len(set(mapping)) != n_src
            or not all(0 <= k < n_dst for k in mapping)
        ):
            raise ValueError(
                f"{name} must list {n_src} distinct indices in [0, {n_dst}), "
                f"got {mapping}"
            )
    if src.has_bias and not dst.has_bias:
        raise ValueError("embed_graph: the source has a bias slot, the target has none")
    if not 0 <= hidden_offset <= dst.max_hidden - src.max_hidden:
        raise ValueError(
            f"hidden_offset must be in [0, {dst.max_hidden - src.max_hidden}] to fit "
            f"{src.max_hidden} hidden slots into {dst.max_hidden}, got {hidden_offset}"
        )
    slots = list(input_map)
    if src.has_bias:
        slots.append(dst.n_inputs)
    slots += [dst.first_output + k for k in output_map]
    slots += [dst.first_hidden + hidden_offset + h for h in range(src.max_hidden)]
    return np.asarray(slots, np.int32)


def embed_graph(
    src: GraphSpec,
    dst: GraphSpec,
    g: GraphGenome,
    *,
    input_map: tuple[int, ...] | None = None,
    output_map: tuple[int, ...] | None = None,
    hidden_offset: int = 0,
) -> GraphGenome:
    """Copy a ``src`` genome into a (larger) ``dst`` layout; the rest stays unconnected.

    Module expansion (ENS3, paper 000): new inputs start with no links. Input ``i`` goes
    to input ``input_map[i]``, output ``k`` to output ``output_map[k]`` (identity by
    default), hidden slot ``h`` to hidden slot ``hidden_offset + h``; the bias slot to
    the bias slot. Unmapped slots keep ``dst.empty()`` values.
    """
    _check_genome(src, g)
    index = slot_map(
        src,
        dst,
        input_map=input_map,
        output_map=output_map,
        hidden_offset=hidden_offset,
    )
    out = dst.empty()
    rows, cols = index[:, None], index[None, :]
    fields = {
        name: getattr(out, name).at[index].set(getattr(g, name)) for name in NODE_FIELDS
    }
    return out.replace(
        node_mask=out.node_mask.at[index].set(live_nodes(g)),
        conn_mask=out.conn_mask.at[rows, cols].set(g.conn_mask),
        weight=out.weight.at[rows, cols].set(g.weight),
        **fields,
    )


def graph_vector_size(spec: GraphSpec) -> int:
    """Length of ``graph_to_vector``: 2 M^2 + 13 M."""
    m = spec.max_nodes
    return 2 * m * m + (1 + len(NODE_FIELDS)) * m


def graph_to_vector(spec: GraphSpec, g: GraphGenome) -> jax.Array:
    """Flat float32 vector: node_mask, conn_mask (0/1), weight, then the node fields.

    Order: ``node_mask (M), conn_mask (M*M), weight (M*M)``, then ``NODE_FIELDS`` (M
    each). The role is not stored (it follows from the spec).
    """
    _check_genome(spec, g)
    parts = [g.node_mask, g.conn_mask, g.weight] + [getattr(g, f) for f in NODE_FIELDS]
    return jnp.concatenate([jnp.ravel(p).astype(jnp.float32) for p in parts])


def vector_to_graph(spec: GraphSpec, vector: jax.Array) -> GraphGenome:
    """Inverse of ``graph_to_vector``: masks are ``> 0.5``, integer fields rounded.

    Fixed slots are forced present; other violations (dead links) are left for the
    decoders to ignore or for ``prune``.
    """
    size = graph_vector_size(spec)
    vector = jnp.asarray(vector, jnp.float32)
    if vector.shape != (size,):
        raise ValueError(
            f"graph vector must have shape ({size},) for this GraphSpec, "
            f"got {vector.shape}"
        )
    m = spec.max_nodes
    role = jnp.asarray(spec.roles())
    node_mask = (vector[:m] > 0.5) | (role != HIDDEN)
    conn_mask = (vector[m : m + m * m] > 0.5).reshape(m, m)
    weight = vector[m + m * m : m + 2 * m * m].reshape(m, m)
    start = m + 2 * m * m
    fields = {}
    for i, name in enumerate(NODE_FIELDS):
        value = vector[start + i * m : start + (i + 1) * m]
        if name in INT_NODE_FIELDS:
            value = jnp.round(jnp.nan_to_num(value)).astype(jnp.int32)
        fields[name] = value
    return GraphGenome(
        node_mask=node_mask, role=role, conn_mask=conn_mask, weight=weight, **fields
    )
