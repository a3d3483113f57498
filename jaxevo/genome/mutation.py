"""Structural and parametric mutation of padded masked graph genomes.

Implements the variation operators of two topology-evolving algorithms on the fixed-size
``GraphGenome`` of ``jaxevo.genome.graph`` (every shape static: masks change, sizes never):

- ENS3 (paper 000, the ENS3 paper, section 2): the variation operator
  V inserts and deletes neurons and connections and alters weights and biases, "its
  action determined by fixed per-neuron and per-connection probabilities"
  (``ens3_structural`` + ``parametric``): every live hidden neuron is deleted with
  ``p_del_neuron``, every live non-input neuron spawns a new hidden neuron with
  ``p_add_neuron``, every link is deleted with ``p_del_link`` and every absent allowed
  link (between live nodes, any direction, self-loops included, never into an input or
  the bias) is inserted with ``p_add_link``.
- EANT as used by EvoRoF (paper 003, the SNN-CPG organisms thesis, ch. 2.2.2, 3.1 and
  tables 4.1-4.2): a structural mutation is a number of discrete events
  (``eant_structural``); each event is a deletion with ``p_delete`` (else an
  insertion) and concerns a new neuron with probability ``neuron_link_ratio`` ("0.4
  means during structural mutation 40% probability for new neurons and 60% of a new
  link"), else a link; the element is drawn uniformly among the candidates (an event
  without candidate does nothing). ``initial_genome`` applies ``n_initial`` such
  mutations to a minimal (or empty) start genome ("number of initial mutations ... to a
  random start genome").

A new neuron takes a free hidden slot (``hidden_allowed``), its per-node parameters are
``NODE_DEFAULTS`` (regular-spiking Izhikevich, tau 1, tanh, ...) and it is wired into the
net with one incoming link from a uniformly drawn live node and one outgoing link to the
neuron that spawned it (ENS3) or to a uniformly drawn live non-input node (EANT); new
link weights are ``U(-init_weight, init_weight)``. Deleting a neuron removes every link
touching it and resets its parameters to ``NODE_DEFAULTS``.

Parametric mutation (``parametric``): each acting link weight, each bias and each
evolvable per-node parameter (``NodeGene``: tau, theta, gain, Izhikevich a-d, Hebb rule
and rate, sign, activation) of a live neuron changes with its own per-gene probability
by ``N(0, sigma^2)`` (node parameters: ``sigma_node`` times the gene's range), clipped to
the range; discrete genes (a ``values`` table, e.g. the Hebb rule 0..3 or the rates
{0, 0.3, 0.6, 1}) jump to a uniformly drawn value; with ``izh_presets`` a neuron's
(a, b, c, d) jump together to a uniformly drawn Izhikevich (2003) preset.

``Constraints`` protect parts of a genome: module expansion (ENS3 section 4: "evolution
adds new neurons and connections to these, probably fixed, structures") and module
fusion ("two evolved modules, with fixed architectures ... the evolution process
generates only an appropriate coupling structure") lock nodes, links, weights and node
parameters and restrict where new links and neurons may appear (``freeze``).

Every function works on one genome; ``jax.vmap`` runs it over a population. Every
output is ``prune``-d, so it satisfies ``is_consistent`` for any input.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.genome.graph import (
    BIAS,
    HIDDEN,
    INPUT,
    INT_NODE_FIELDS,
    NODE_DEFAULTS,
    NODE_FIELDS,
    OUTPUT,
    GraphGenome,
    GraphSpec,
    link_mask,
    live_nodes,
    prune,
)
from jaxevo.nets import IZHIKEVICH_PRESETS
from jaxevo.types import PRNGKey

STARTS = ("minimal", "empty")
FREEZE_MODES = ("none", "structure", "all")
IZH_FIELDS = ("izh_a", "izh_b", "izh_c", "izh_d")
_PRESET_TABLE = np.asarray(list(IZHIKEVICH_PRESETS.values()), np.float32)


# --------------------------------------------------------------------- static config
@dataclass(frozen=True)
class NodeGene:
    """One evolvable per-node field: continuous in ``[low, high]`` or from ``values``."""

    name: str
    low: float = 0.0
    high: float = 1.0
    values: tuple[float, ...] = ()

    def __post_init__(self):
        if self.name not in NODE_FIELDS or self.name == "bias":
            valid = ", ".join(n for n in NODE_FIELDS if n != "bias")
            raise ValueError(
                f"NodeGene: unknown per-node field {self.name!r}; choose one of {valid} "
                "(biases mutate through p_bias)"
            )
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        if self.name in INT_NODE_FIELDS and not self.values:
            raise ValueError(
                f"NodeGene {self.name!r} is an integer code: give values, e.g. "
                f"'{self.name}=0,1,2,3'"
            )
        if not self.values and not float(self.low) < float(self.high):
            raise ValueError(
                f"NodeGene {self.name!r}: low ({self.low}) must be below high "
                f"({self.high})"
            )

    @property
    def discrete(self) -> bool:
        return bool(self.values)

    @classmethod
    def parse(cls, text: str) -> NodeGene:
        """``"tau:1:70"`` (continuous range) or ``"rule=0,1,2,3"`` (value table)."""
        if not isinstance(text, str):
            raise ValueError(f"node gene must be text like 'tau:1:70', got {text!r}")
        try:
            if "=" in text:
                name, values = text.split("=", 1)
                return cls(
                    name.strip(), values=tuple(float(v) for v in values.split(","))
                )
            name, low, high = text.split(":")
            return cls(name.strip(), float(low), float(high))
        except ValueError as err:
            if "NodeGene" in str(err):
                raise
            raise ValueError(
                f"node gene {text!r} must read 'name:low:high' or 'name=v1,v2,...'"
            ) from None


@dataclass(frozen=True)
class MutationConfig:
    """Static mutation settings: the genome layout, ranges and the evolvable node genes.

    Attributes:
        spec: the ``GraphSpec`` of the genomes.
        weight_range: mutated weights are clipped into it.
        init_weight: new links get weights ``U(-init_weight, init_weight)``.
        bias_range: mutated biases are clipped into it.
        node_genes: evolvable per-node fields (``NodeGene`` or their text form).
        izh_presets: mutate (a, b, c, d) jointly by drawing an Izhikevich preset.
    """

    spec: GraphSpec
    weight_range: tuple[float, float] = (-5.0, 5.0)
    init_weight: float = 1.0
    bias_range: tuple[float, float] = (-1.0, 1.0)
    node_genes: tuple[NodeGene, ...] = field(default_factory=tuple)
    izh_presets: bool = False

    def __post_init__(self):
        if not isinstance(self.spec, GraphSpec):
            raise ValueError(
                f"MutationConfig: spec must be a GraphSpec, got {self.spec!r}"
            )
        for name in ("weight_range", "bias_range"):
            low, high = (float(v) for v in getattr(self, name))
            if not low <= high:
                raise ValueError(
                    f"MutationConfig: {name} needs low <= high, got {low}, {high}"
                )
            object.__setattr__(self, name, (low, high))
        if not float(self.init_weight) >= 0:
            raise ValueError(
                f"MutationConfig: init_weight must be >= 0, got {self.init_weight}"
            )
        genes = tuple(
            g if isinstance(g, NodeGene) else NodeGene.parse(g) for g in self.node_genes
        )
        names = [g.name for g in genes]
        if len(set(names)) != len(names):
            raise ValueError(f"MutationConfig: node_genes repeat a field: {names}")
        if self.izh_presets and set(names) & set(IZH_FIELDS):
            raise ValueError(
                "MutationConfig: izh_presets mutates izh_a..izh_d jointly; do not also "
                "list them in node_genes"
            )
        object.__setattr__(self, "node_genes", genes)


@struct.dataclass
class MutationRates:
    """Sweepable mutation numbers (float32 scalars; ``n_events`` int32).

    ENS3 per-element probabilities: ``p_add_neuron`` (per live non-input neuron),
    ``p_del_neuron`` (per live hidden neuron), ``p_add_link`` (per absent allowed link),
    ``p_del_link`` (per link). EANT events: ``n_events`` per structural mutation, each a
    deletion with ``p_delete``, a neuron with ``neuron_link_ratio`` (else a link).
    Parametric: ``p_weight`` / ``sigma_weight`` per link, ``p_bias`` / ``sigma_bias``
    per neuron, ``p_node`` / ``sigma_node`` (fraction of the gene's range) per node gene.
    """

    p_add_neuron: jax.Array
    p_del_neuron: jax.Array
    p_add_link: jax.Array
    p_del_link: jax.Array
    n_events: jax.Array
    neuron_link_ratio: jax.Array
    p_delete: jax.Array
    p_weight: jax.Array
    sigma_weight: jax.Array
    p_bias: jax.Array
    sigma_bias: jax.Array
    p_node: jax.Array
    sigma_node: jax.Array


RATE_DEFAULTS = {
    "p_add_neuron": 0.02,
    "p_del_neuron": 0.02,
    "p_add_link": 0.01,
    "p_del_link": 0.02,
    "n_events": 1,
    "neuron_link_ratio": 0.5,
    "p_delete": 0.0,
    "p_weight": 0.3,
    "sigma_weight": 0.3,
    "p_bias": 0.0,
    "sigma_bias": 0.1,
    "p_node": 0.0,
    "sigma_node": 0.1,
}
RATE_FIELDS = tuple(RATE_DEFAULTS)
PROBABILITY_FIELDS = (
    "p_add_neuron",
    "p_del_neuron",
    "p_add_link",
    "p_del_link",
    "neuron_link_ratio",
    "p_delete",
    "p_weight",
    "p_bias",
    "p_node",
)


def default_rates(**overrides) -> MutationRates:
    """``MutationRates`` from ``RATE_DEFAULTS`` with keyword overrides."""
    unknown = sorted(set(overrides) - set(RATE_FIELDS))
    if unknown:
        raise ValueError(
            f"unknown mutation rate(s) {unknown}; valid: {', '.join(RATE_FIELDS)}"
        )
    values = {**RATE_DEFAULTS, **overrides}
    for name in PROBABILITY_FIELDS:
        v = values[name]
        if isinstance(v, (int, float)) and not 0.0 <= v <= 1.0:
            raise ValueError(f"mutation rate {name} must be in [0, 1], got {v}")
    return MutationRates(
        **{
            k: jnp.asarray(v, jnp.int32 if k == "n_events" else jnp.float32)
            for k, v in values.items()
        }
    )


@struct.dataclass
class Constraints:
    """What mutation may touch (all bool; ``(M,)`` per node, ``(M, M)`` per link).

    Attributes:
        keep_nodes: hidden neurons that are never deleted.
        keep_links: links that are never deleted.
        fixed_weights: links whose weight never changes.
        fixed_nodes: neurons whose bias and per-node parameters never change.
        link_allowed: where a new link may be inserted (row = target, column = source).
        hidden_allowed: hidden slots that may become new neurons.
    """

    keep_nodes: jax.Array
    keep_links: jax.Array
    fixed_weights: jax.Array
    fixed_nodes: jax.Array
    link_allowed: jax.Array
    hidden_allowed: jax.Array


def _free(m: int) -> Constraints:
    no_m, no_mm = jnp.zeros((m,), bool), jnp.zeros((m, m), bool)
    return Constraints(
        keep_nodes=no_m,
        keep_links=no_mm,
        fixed_weights=no_mm,
        fixed_nodes=no_m,
        link_allowed=jnp.ones((m, m), bool),
        hidden_allowed=jnp.ones((m,), bool),
    )


def free_constraints(spec: GraphSpec) -> Constraints:
    """No protection: everything may mutate, links and neurons may appear anywhere."""
    return _free(spec.max_nodes)


# ------------------------------------------------------------- packed representation
@struct.dataclass
class Packed:
    """A graph genome as the four arrays the operators work on (one per kind of data).

    ``nodes`` stacks the per-node fields in ``NODE_FIELDS`` order (integer codes as
    floats), so an operator touches 4 arrays instead of 16: on CPU this cuts compile
    time several-fold. ``graph_to_vector`` is exactly the concatenation of the four.
    """

    node_mask: jax.Array  # (M,) bool
    conn: jax.Array  # (M, M) bool, conn[i, j] = link from j to i
    weight: jax.Array  # (M, M) float32
    nodes: jax.Array  # (len(NODE_FIELDS), M) float32


FIELD_ROW = {name: i for i, name in enumerate(NODE_FIELDS)}
_DEFAULTS = np.asarray([NODE_DEFAULTS[n] for n in NODE_FIELDS], np.float32)
_INT_ROWS = np.asarray([FIELD_ROW[n] for n in INT_NODE_FIELDS])


def pack(g: GraphGenome) -> Packed:
    """``GraphGenome`` -> ``Packed``."""
    nodes = jnp.stack([getattr(g, n).astype(jnp.float32) for n in NODE_FIELDS])
    return Packed(
        node_mask=g.node_mask,
        conn=g.conn_mask,
        weight=g.weight.astype(jnp.float32),
        nodes=nodes,
    )


def unpack(spec: GraphSpec, p: Packed) -> GraphGenome:
    """``Packed`` -> ``GraphGenome`` (integer fields rounded)."""
    fields = {}
    for i, name in enumerate(NODE_FIELDS):
        value = p.nodes[i]
        if name in INT_NODE_FIELDS:
            value = jnp.round(jnp.nan_to_num(value)).astype(jnp.int32)
        fields[name] = value
    return GraphGenome(
        node_mask=p.node_mask,
        role=jnp.asarray(spec.roles()),
        conn_mask=p.conn,
        weight=p.weight,
        **fields,
    )


def from_vector(spec: GraphSpec, vector: jax.Array) -> Packed:
    """A ``graph_to_vector`` vector -> ``Packed`` (masks ``> 0.5``, fixed slots on)."""
    m = spec.max_nodes
    v = jnp.asarray(vector, jnp.float32)
    fixed = jnp.asarray(spec.roles() != HIDDEN)
    nodes = v[m + 2 * m * m :].reshape(len(NODE_FIELDS), m)
    nodes = nodes.at[_INT_ROWS].set(jnp.round(jnp.nan_to_num(nodes[_INT_ROWS])))
    return Packed(
        node_mask=(v[:m] > 0.5) | fixed,
        conn=(v[m : m + m * m] > 0.5).reshape(m, m),
        weight=v[m + m * m : m + 2 * m * m].reshape(m, m),
        nodes=nodes,
    )


def to_vector(p: Packed) -> jax.Array:
    """``Packed`` -> the flat float32 vector of ``graph_to_vector``."""
    parts = [p.node_mask, p.conn, p.weight, p.nodes]
    return jnp.concatenate([jnp.ravel(x).astype(jnp.float32) for x in parts])


class _Roles:
    """Static (numpy) slot masks of a spec."""

    def __init__(self, spec: GraphSpec):
        role = spec.roles()
        self.hidden = role == HIDDEN
        self.fixed = ~self.hidden
        self.receives = (role != INPUT) & (role != BIAS)


def _in(config: MutationConfig, g):
    if isinstance(g, GraphGenome):
        return pack(g), True
    if not isinstance(g, Packed):
        raise ValueError(f"expected a GraphGenome or a Packed genome, got {type(g)}")
    return g, False


def _out(config: MutationConfig, p: Packed, was_graph: bool):
    return unpack(config.spec, p) if was_graph else p


def _live(r: _Roles, p: Packed) -> jax.Array:
    return p.node_mask | r.fixed


def _links(r: _Roles, p: Packed) -> jax.Array:
    live = _live(r, p)
    return p.conn & live[:, None] & live[None, :] & r.receives[:, None]


def _prune(r: _Roles, p: Packed) -> Packed:
    conn = _links(r, p)
    return p.replace(
        node_mask=_live(r, p), conn=conn, weight=jnp.where(conn, p.weight, 0.0)
    )


def prune_packed(config: MutationConfig, p: Packed) -> Packed:
    """``prune`` for a packed genome: fixed slots on, dead or forbidden links removed."""
    return _prune(_Roles(config.spec), p)


def _constraints(p: Packed, constraints: Constraints | None) -> Constraints:
    return _free(p.node_mask.shape[0]) if constraints is None else constraints


def packed_sizes(config: MutationConfig, p: Packed) -> tuple[jax.Array, jax.Array]:
    """(live hidden neurons, acting links) of a packed genome, int32 scalars."""
    r = _Roles(config.spec)
    hidden = jnp.sum(p.node_mask & r.hidden).astype(jnp.int32)
    return hidden, jnp.sum(_links(r, p)).astype(jnp.int32)


def genome_sizes(config: MutationConfig, g) -> tuple[jax.Array, jax.Array]:
    """(live hidden neurons, acting links) of a genome, int32 scalars."""
    return packed_sizes(config, _in(config, g)[0])


def freeze(
    config: MutationConfig, g, mode: str, base: Constraints | None = None
) -> Constraints:
    """Constraints that lock the existing structure of ``g``.

    Args:
        config: the mutation config (its spec gives the slot roles).
        g: the genome whose structure is locked (e.g. the seed of a module expansion).
        mode: ``"none"`` (nothing locked), ``"structure"`` (its neurons and links are
            never deleted; weights and parameters still evolve) or ``"all"`` (also its
            weights and its neurons' parameters are fixed).
        base: constraints to add to (default ``free_constraints``).
    """
    if mode not in FREEZE_MODES:
        raise ValueError(f"unknown freeze mode {mode!r}; choose one of {FREEZE_MODES}")
    p, _ = _in(config, g)
    r = _Roles(config.spec)
    base = _constraints(p, base)
    if mode == "none":
        return base
    links = _links(r, p)
    out = base.replace(
        keep_nodes=base.keep_nodes | (p.node_mask & r.hidden),
        keep_links=base.keep_links | links,
    )
    if mode == "all":
        neurons = _live(r, p) & r.receives
        out = out.replace(
            fixed_weights=out.fixed_weights | links,
            fixed_nodes=out.fixed_nodes | neurons,
        )
    return out


# ------------------------------------------------------------------------ randomness
def _uniform(key: PRNGKey, shape) -> jax.Array:
    """Uniform in (0, 1), never exactly 0 or 1 (float32)."""
    return _to_unit(jax.random.bits(key, shape, jnp.uint32))


def _to_unit(bits: jax.Array) -> jax.Array:
    return (bits >> 8).astype(jnp.float32) * jnp.float32(2.0**-24) + jnp.float32(
        2.0**-25
    )


def _fmix32(h: jax.Array) -> jax.Array:
    """MurmurHash3's 32-bit finaliser (a bijection with full avalanche)."""
    h = h ^ (h >> 16)
    h = h * jnp.uint32(0x85EBCA6B)
    h = h ^ (h >> 13)
    h = h * jnp.uint32(0xC2B2AE35)
    return h ^ (h >> 16)


class _Draws:
    """Uniforms from ONE threefry call, handed out in order.

    Each threefry call site costs compile time (about as much as a whole operator on
    CPU), so an operator draws all its numbers at once, and a loop draws once before
    it and gives iteration ``i`` the stream ``derive(i)``: the base bits mixed with
    ``i`` by MurmurHash3's finaliser.
    """

    def __init__(self, key: PRNGKey | None, n: int, bits: jax.Array | None = None):
        self.bits = jax.random.bits(key, (n,), jnp.uint32) if bits is None else bits
        self.u = _to_unit(self.bits)
        self.used = 0

    def derive(self, i: jax.Array) -> _Draws:
        salt = (jnp.asarray(i).astype(jnp.uint32) + jnp.uint32(1)) * jnp.uint32(
            0x9E3779B9
        )
        return _Draws(None, self.bits.shape[0], _fmix32(self.bits ^ salt))

    def take(self, shape) -> jax.Array:
        n = int(np.prod(shape))
        if self.used + n > self.u.shape[0]:
            raise RuntimeError("internal error: random draws exhausted")
        out = self.u[self.used : self.used + n].reshape(shape)
        self.used += n
        return out


def _gaussian(u, x, p, sigma, allowed):
    p = jnp.asarray(p, jnp.float32)
    t = jnp.clip(u / jnp.maximum(p, 1e-30), 2.0**-25, 1.0 - 2.0**-24)
    z = jnp.sqrt(jnp.float32(2.0)) * jax.lax.erf_inv(2.0 * t - 1.0)
    return jnp.where(allowed & (u < p), x + sigma * z, x)


def gaussian_where(
    key: PRNGKey, x: jax.Array, p: jax.Array, sigma: jax.Array, allowed: jax.Array
) -> jax.Array:
    """``x + N(0, sigma^2)`` where ``allowed`` and a draw ``u < p``; else ``x``.

    One uniform ``u`` per element decides both: given ``u < p``, ``u / p`` is uniform
    on (0, 1) and independent of the event, so ``Phi^-1(u / p)`` is a standard normal.
    """
    return _gaussian(_uniform(key, x.shape), x, p, sigma, allowed)


def _pick(u: jax.Array, candidates: jax.Array) -> jax.Array:
    flat = candidates.reshape(-1)
    scores = jnp.where(flat, u.reshape(-1), -1.0)
    idx = jnp.argmax(scores)
    onehot = (jnp.arange(flat.shape[0]) == idx) & flat[idx]
    return onehot.reshape(candidates.shape)


def pick_one(key: PRNGKey, candidates: jax.Array) -> jax.Array:
    """A one-hot mask (same shape) of one element drawn uniformly among ``candidates``
    (all False when there is none)."""
    return _pick(_uniform(key, candidates.shape), candidates)


def _draw_index(u: jax.Array, weights: jax.Array) -> jax.Array:
    """One index per entry of ``u``, uniform among the True entries of ``weights``."""
    cdf = jnp.cumsum(weights.astype(jnp.int32))
    r = jnp.floor(u * cdf[-1]).astype(jnp.int32)
    idx = jnp.sum(cdf[None, :] <= r[:, None], axis=1)
    return jnp.clip(idx, 0, weights.shape[0] - 1).astype(jnp.int32)


def _table_index(u: jax.Array, n: int) -> jax.Array:
    """Uniform integers in [0, n) from uniforms in (0, 1)."""
    return jnp.minimum(jnp.floor(u * n), n - 1).astype(jnp.int32)


def _reset(p: Packed, nodes_mask: jax.Array) -> jax.Array:
    return jnp.where(nodes_mask[None, :], jnp.asarray(_DEFAULTS)[:, None], p.nodes)


# -------------------------------------------------------------------- candidates
def _candidate_links(r, p, c):
    live = _live(r, p)
    possible = r.receives[:, None] & live[:, None] & live[None, :]
    return possible & ~_links(r, p) & c.link_allowed


def _deletable_links(r, p, c):
    return _links(r, p) & ~c.keep_links


def _deletable_neurons(r, p, c):
    return p.node_mask & r.hidden & ~c.keep_nodes


def _free_slots(r, p, c):
    return r.hidden & ~p.node_mask & c.hidden_allowed


def _spawn_parents(r, p):
    return _live(r, p) & r.receives


def candidate_links(config: MutationConfig, g, constraints=None) -> jax.Array:
    """(M, M) bool: absent links that may be inserted (live ends, receiver not an input
    or the bias, allowed by the constraints; self-loops included)."""
    p, _ = _in(config, g)
    return _candidate_links(_Roles(config.spec), p, _constraints(p, constraints))


def deletable_links(config: MutationConfig, g, constraints=None) -> jax.Array:
    """(M, M) bool: acting links that may be deleted."""
    p, _ = _in(config, g)
    return _deletable_links(_Roles(config.spec), p, _constraints(p, constraints))


def deletable_neurons(config: MutationConfig, g, constraints=None) -> jax.Array:
    """(M,) bool: live hidden neurons that may be deleted."""
    p, _ = _in(config, g)
    return _deletable_neurons(_Roles(config.spec), p, _constraints(p, constraints))


def free_slots(config: MutationConfig, g, constraints=None) -> jax.Array:
    """(M,) bool: hidden slots that may become new neurons."""
    p, _ = _in(config, g)
    return _free_slots(_Roles(config.spec), p, _constraints(p, constraints))


# -------------------------------------------------------------- structural primitives
def _delete_neurons(r, p, kill):
    kill = kill & r.hidden & p.node_mask
    conn = p.conn & ~(kill[:, None] | kill[None, :])
    return p.replace(
        node_mask=p.node_mask & ~kill,
        conn=conn,
        weight=jnp.where(conn, p.weight, 0.0),
        nodes=_reset(p, kill),
    )


def _delete_links(p, kill):
    conn = p.conn & ~kill
    return p.replace(conn=conn, weight=jnp.where(conn, p.weight, 0.0))


def _insert_links(d: _Draws, config, r, p, add):
    live = _live(r, p)
    add = add & ~p.conn & r.receives[:, None] & live[:, None] & live[None, :]
    w = (2.0 * d.take(add.shape) - 1.0) * config.init_weight
    return p.replace(conn=p.conn | add, weight=jnp.where(add, w, p.weight))


def _insert_neurons(d: _Draws, config, r, p, parents, c):
    m = p.node_mask.shape[0]
    parents = parents & _spawn_parents(r, p)
    free = _free_slots(r, p, c)
    slots = jnp.arange(m)
    # The k-th parent (slot order) takes the k-th free slot.
    free_rank = jnp.cumsum(free) - 1
    parent_rank = jnp.cumsum(parents) - 1
    hit = (
        parents[:, None] & free[None, :] & (parent_rank[:, None] == free_rank[None, :])
    )  # (parent, slot)
    new = jnp.any(hit, axis=0)
    parent_of = jnp.argmax(hit, axis=0)
    source_of = _draw_index(d.take((m,)), _live(r, p))
    out_link = (slots[:, None] == parent_of[None, :]) & new[None, :]  # [parent, h]
    in_link = new[:, None] & (slots[None, :] == source_of[:, None])  # [h, source]
    add = (out_link | in_link) & c.link_allowed
    w = (2.0 * d.take((m, m)) - 1.0) * config.init_weight
    return p.replace(
        node_mask=p.node_mask | new,
        conn=p.conn | add,
        weight=jnp.where(add, w, p.weight),
        nodes=_reset(p, new),
    )


def delete_neurons(config: MutationConfig, g, kill: jax.Array):
    """Remove the hidden neurons in ``kill`` (M,), every link touching them, and reset
    their parameters to ``NODE_DEFAULTS`` (inputs, bias and outputs stay)."""
    p, was = _in(config, g)
    return _out(config, _delete_neurons(_Roles(config.spec), p, kill), was)


def delete_links(config: MutationConfig, g, kill: jax.Array):
    """Remove the links in ``kill`` (M, M)."""
    p, was = _in(config, g)
    return _out(config, _delete_links(p, kill), was)


def insert_links(key: PRNGKey, config: MutationConfig, g, add: jax.Array):
    """Insert the links in ``add`` (M, M) that are valid (live ends, receiver not an
    input or the bias), each with a weight ``U(-init_weight, init_weight)``."""
    p, was = _in(config, g)
    r = _Roles(config.spec)
    return _out(config, _insert_links(_Draws(key, add.size), config, r, p, add), was)


def insert_neurons(
    key: PRNGKey, config: MutationConfig, g, parents: jax.Array, constraints=None
):
    """Each neuron in ``parents`` (M,) gets a new hidden neuron feeding it.

    The k-th parent (slot order) takes the k-th free hidden slot; parents beyond the
    free slots get none. The new neuron has default parameters, a link to its parent
    and a link from a live node drawn uniformly (possibly the parent, never itself);
    both links respect ``constraints.link_allowed``.
    """
    p, was = _in(config, g)
    m = p.node_mask.shape[0]
    r, c = _Roles(config.spec), _constraints(p, constraints)
    d = _Draws(key, m + m * m)
    return _out(config, _insert_neurons(d, config, r, p, parents, c), was)


# ----------------------------------------------------------------- ENS3 and EANT
def ens3_structural(
    key: PRNGKey, config: MutationConfig, g, rates: MutationRates, constraints=None
):
    """ENS3 structural variation with per-neuron and per-connection probabilities.

    In order: delete hidden neurons (``p_del_neuron`` each), delete links
    (``p_del_link`` each), spawn neurons (``p_add_neuron`` per live output or hidden
    neuron), insert links (``p_add_link`` per absent allowed link among the nodes
    live after the previous steps).
    """
    p, was = _in(config, g)
    r, c = _Roles(config.spec), _constraints(p, constraints)
    m = p.node_mask.shape[0]
    d = _Draws(key, 3 * m + 4 * m * m)
    kill = _deletable_neurons(r, p, c) & (d.take((m,)) < rates.p_del_neuron)
    p = _delete_neurons(r, p, kill)
    cut = _deletable_links(r, p, c) & (d.take((m, m)) < rates.p_del_link)
    p = _delete_links(p, cut)
    spawn = _spawn_parents(r, p) & (d.take((m,)) < rates.p_add_neuron)
    p = _insert_neurons(d, config, r, p, spawn, c)
    add = _candidate_links(r, p, c) & (d.take((m, m)) < rates.p_add_link)
    p = _insert_links(d, config, r, p, add)
    return _out(config, _prune(r, p), was)


def _event_draws(m: int) -> int:
    return 2 + 3 * m + 4 * m * m


def _eant_event(d: _Draws, config, r, p, rates, c):
    m = p.node_mask.shape[0]
    u = d.take((2,))
    delete = u[0] < rates.p_delete
    neuron = u[1] < rates.neuron_link_ratio
    kill_node = _pick(d.take((m,)), _deletable_neurons(r, p, c)) & delete & neuron
    kill_link = _pick(d.take((m, m)), _deletable_links(r, p, c)) & delete & ~neuron
    has_free = jnp.any(_free_slots(r, p, c))
    grow = ~delete & neuron & has_free
    parent = _pick(d.take((m,)), _spawn_parents(r, p)) & grow
    add_link = _pick(d.take((m, m)), _candidate_links(r, p, c)) & ~delete & ~neuron
    p = _delete_links(_delete_neurons(r, p, kill_node), kill_link)
    p = _insert_neurons(d, config, r, p, parent, c)
    return _prune(r, _insert_links(d, config, r, p, add_link))


def eant_event(
    key: PRNGKey, config: MutationConfig, g, rates: MutationRates, constraints=None
):
    """One EANT structural event: delete (``p_delete``) or insert, a neuron
    (``neuron_link_ratio``) or a link, drawn uniformly among the candidates."""
    p, was = _in(config, g)
    r, c = _Roles(config.spec), _constraints(p, constraints)
    d = _Draws(key, _event_draws(p.node_mask.shape[0]))
    return _out(config, _eant_event(d, config, r, p, rates, c), was)


def eant_structural(
    key: PRNGKey,
    config: MutationConfig,
    g,
    rates: MutationRates,
    constraints=None,
    n_events: jax.Array | int | None = None,
):
    """``n_events`` (default ``rates.n_events``) EANT events applied in sequence."""
    p, was = _in(config, g)
    r, c = _Roles(config.spec), _constraints(p, constraints)
    n = jnp.asarray(rates.n_events if n_events is None else n_events, jnp.int32)
    base = _Draws(key, _event_draws(p.node_mask.shape[0]))
    p = _events(base, config, r, p, rates, c, n)
    return _out(config, p, was)


def _events(base: _Draws, config, r, p, rates, c, n):
    def body(i, p):
        return _eant_event(base.derive(i), config, r, p, rates, c)

    return jax.lax.fori_loop(0, n, body, p)


# -------------------------------------------------------------------- parametric
def parametric(
    key: PRNGKey, config: MutationConfig, g, rates: MutationRates, constraints=None
):
    """Gaussian (or table) changes of weights, biases and node genes; structure kept."""
    p, was = _in(config, g)
    r, c = _Roles(config.spec), _constraints(p, constraints)
    m = p.node_mask.shape[0]
    genes = config.node_genes
    cont = [gn for gn in genes if not gn.discrete]
    disc = [gn for gn in genes if gn.discrete]
    n = m * m + m * (1 + len(cont) + 2 * len(disc) + (2 if config.izh_presets else 0))
    d = _Draws(key, n)
    links = _links(r, p)
    w = _gaussian(
        d.take((m, m)),
        p.weight,
        rates.p_weight,
        rates.sigma_weight,
        links & ~c.fixed_weights,
    )
    lo, hi = config.weight_range
    w = jnp.where(links, jnp.clip(jnp.nan_to_num(w), lo, hi), 0.0)
    neurons = _live(r, p) & r.receives & ~c.fixed_nodes
    nodes = p.nodes
    # Bias and the continuous genes in one block: rows, sigmas and bounds per row.
    rows = np.asarray([FIELD_ROW["bias"]] + [FIELD_ROW[gn.name] for gn in cont])
    low = np.asarray([config.bias_range[0]] + [gn.low for gn in cont], np.float32)
    high = np.asarray([config.bias_range[1]] + [gn.high for gn in cont], np.float32)
    is_bias = np.arange(rows.size) == 0
    prob = jnp.where(is_bias, rates.p_bias, rates.p_node)[:, None]
    sigma = jnp.where(
        is_bias, rates.sigma_bias, rates.sigma_node * jnp.asarray(high - low)
    )[:, None]
    old = nodes[rows]
    new = _gaussian(d.take((rows.size, m)), old, prob, sigma, neurons[None, :])
    new = jnp.clip(jnp.nan_to_num(new), low[:, None], high[:, None])
    nodes = nodes.at[rows].set(jnp.where(neurons[None, :], new, old))
    for gn in disc:
        row = FIELD_ROW[gn.name]
        table = jnp.asarray(gn.values, jnp.float32)
        do = neurons & (d.take((m,)) < rates.p_node)
        pick = table[_table_index(d.take((m,)), table.shape[0])]
        nodes = nodes.at[row].set(jnp.where(do, pick, nodes[row]))
    if config.izh_presets:
        izh = np.asarray([FIELD_ROW[n] for n in IZH_FIELDS])
        do = neurons & (d.take((m,)) < rates.p_node)
        table = jnp.asarray(_PRESET_TABLE)
        preset = table[_table_index(d.take((m,)), table.shape[0])].T  # (4, M)
        nodes = nodes.at[izh].set(jnp.where(do[None, :], preset, nodes[izh]))
    return _out(config, p.replace(weight=w.astype(jnp.float32), nodes=nodes), was)


# ---------------------------------------------------------------------- start genomes
def initial_genome(
    key: PRNGKey,
    config: MutationConfig,
    rates: MutationRates,
    *,
    start: str = "minimal",
    n_initial: jax.Array | int = 0,
    constraints: Constraints | None = None,
    packed: bool = False,
):
    """A start genome: ``"minimal"`` (every input and the bias linked to every output,
    weights ``U(-init_weight, init_weight)``) or ``"empty"`` (no link), then
    ``n_initial`` EANT events (``eant_structural``). Returns a ``GraphGenome`` (a
    ``Packed`` one with ``packed=True``)."""
    if start not in STARTS:
        raise ValueError(f"unknown start genome {start!r}; choose one of {STARTS}")
    spec = config.spec
    m = spec.max_nodes
    role = spec.roles()
    r = _Roles(spec)
    p = pack(spec.empty())
    base = _Draws(key, _event_draws(m))
    if start == "minimal":
        sources = (role == INPUT) | (role == BIAS)
        conn = jnp.asarray((role == OUTPUT)[:, None] & sources[None, :])
        w = 2.0 * base.take((m, m)) - 1.0  # events use base.derive(i)
        p = p.replace(conn=conn, weight=jnp.where(conn, w * config.init_weight, 0.0))
    c = _constraints(p, constraints)
    p = _events(base, config, r, p, rates, c, jnp.asarray(n_initial, jnp.int32))
    return p if packed else unpack(spec, p)


def place_module(
    dst: GraphSpec,
    src: GraphSpec,
    g: GraphGenome,
    slots: tuple[int, ...] | np.ndarray,
    into: GraphGenome | None = None,
) -> GraphGenome:
    """Copy genome ``g`` (layout ``src``) into layout ``dst``, slot ``i`` -> ``slots[i]``.

    Unlike ``embed_graph`` the roles come from ``dst``: an output of a module may become
    a hidden neuron of the larger net (module fusion). Links into a slot that is an
    input or the bias in ``dst`` are dropped. ``into`` (default ``dst.empty()``)
    receives the copy, so modules can be placed one after the other.
    """
    slots = np.asarray(slots, np.int64)
    if slots.shape != (src.max_nodes,) or len(set(slots.tolist())) != src.max_nodes:
        raise ValueError(
            f"place_module: slots must list {src.max_nodes} distinct slots of dst"
        )
    if slots.min() < 0 or slots.max() >= dst.max_nodes:
        raise ValueError(f"place_module: slots must be in [0, {dst.max_nodes})")
    out = dst.empty() if into is None else into
    rows, cols = slots[:, None], slots[None, :]
    fields = {
        name: getattr(out, name).at[slots].set(getattr(g, name)) for name in NODE_FIELDS
    }
    live = live_nodes(g)
    links = link_mask(g)
    placed = out.replace(
        node_mask=out.node_mask.at[slots].set(live | out.node_mask[slots]),
        conn_mask=out.conn_mask.at[rows, cols].set(links),
        weight=out.weight.at[rows, cols].set(jnp.where(links, g.weight, 0.0)),
        **fields,
    )
    return prune(placed.replace(node_mask=placed.node_mask | (placed.role != HIDDEN)))


__all__ = [
    "FIELD_ROW",
    "FREEZE_MODES",
    "RATE_DEFAULTS",
    "RATE_FIELDS",
    "STARTS",
    "Constraints",
    "MutationConfig",
    "MutationRates",
    "NodeGene",
    "Packed",
    "candidate_links",
    "default_rates",
    "deletable_links",
    "deletable_neurons",
    "delete_links",
    "delete_neurons",
    "eant_event",
    "eant_structural",
    "ens3_structural",
    "free_constraints",
    "free_slots",
    "freeze",
    "from_vector",
    "gaussian_where",
    "genome_sizes",
    "initial_genome",
    "insert_links",
    "insert_neurons",
    "pack",
    "packed_sizes",
    "parametric",
    "pick_one",
    "place_module",
    "prune_packed",
    "to_vector",
    "unpack",
]
