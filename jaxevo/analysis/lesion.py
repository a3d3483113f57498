"""Lesion analysis: remove a neuron or a link, re-evaluate, tabulate the fitness drops.

The classic probe of evolved controllers (e.g. the hidden units and loops of
paper 000's ENS3 networks, the slow neurons of paper 002's CTRNNs): knock out one part,
evaluate again on the same trials, see how much fitness is lost.

Units are numbered per network (``units(net)`` gives their labels):

- ``CTRNN`` / ``Izhikevich``: the inputs ``in0 ..`` first, then the neurons ``n0 ..``
  (``n<k>`` is ``outputs[k]``); inside a ``BiasInput`` the last input is ``bias``.
- ``Additive`` / ``PNN``: their nodes / neurons in order (inputs first, labelled
  ``in<k>``; the PNN bias neuron ``bias``; the rest ``n<k>`` = ``outputs[k]``).
- graph genomes (``graph_*``): the slots, labelled ``in<k>``, ``bias``, ``out<k>``,
  ``h<k>`` by role.

A link ``(i, j)`` is the connection from unit j to unit i (the nets' ``w[i, j]``).
Lesions act on arrays only, so every lesioned variant has the same shapes and all of
them are evaluated in one vmapped, jitted call:

- fixed-topology nets: a lesioned link's weight is set to 0 (``where``, so even a NaN
  weight is removed); a lesioned unit loses every incoming and outgoing link (and, for
  the additive net, its bias), so it neither receives nor sends anything and rests at
  its own resting output; PNN synapses are plastic state, so a PNN is wrapped in
  ``MaskedPNN`` whose mask holds the lesioned synapses at exactly 0;
- graph genomes: the connection mask loses the link (or every link of the unit) and a
  hidden unit's node mask is cleared.

``lesion_study(evaluate, net, params)`` / ``graph_lesion_study(evaluate, spec, genome)``
evaluate the intact network and every lesion with the same ``evaluate`` closure (use one
fixed key inside it: common random numbers, so a lesion that changes nothing gives
exactly the intact fitness) and return a ``LesionResult`` with the table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.genome.graph import (
    BIAS,
    HIDDEN,
    INPUT,
    OUTPUT,
    BiasInput,
    GraphGenome,
    GraphSpec,
    MaskedPNN,
    MaskedPNNParams,
    link_mask,
    live_nodes,
    vector_to_graph,
)
from jaxevo.nets import CTRNN, PNN, Additive, Izhikevich
from jaxevo.types import PyTree

KINDS = ("none", "unit", "link")


class Lesion(NamedTuple):
    """One lesion: ``kind`` (``"none"``, ``"unit"``, ``"link"``), ``target`` (``()``,
    ``(unit,)`` or ``(i, j)`` for the link from j to i) and a readable ``label``."""

    kind: str
    target: tuple[int, ...]
    label: str


INTACT = Lesion("none", (), "intact")


# ------------------------------------------------------------------ unit numbering
def _inner(net: Any) -> tuple[Any, bool]:
    """(the dynamics inside the wrappers, whether a BiasInput wraps it)."""
    bias_input = False
    while isinstance(net, BiasInput | MaskedPNN):
        bias_input = bias_input or isinstance(net, BiasInput)
        net = net.net
    if not isinstance(net, CTRNN | Izhikevich | Additive | PNN):
        raise ValueError(
            f"lesions need a CTRNN, PNN, Izhikevich or Additive net (or their "
            f"BiasInput / MaskedPNN wrappers), got {type(net).__name__}"
        )
    return net, bias_input


def units(net: Any) -> list[str]:
    """Label of every unit of ``net`` in lesion numbering (see the module docstring)."""
    inner, bias_input = _inner(net)
    n_in = inner.n_inputs
    if isinstance(inner, CTRNN | Izhikevich):
        labels = [f"in{k}" for k in range(n_in)]
        if bias_input:
            labels[-1] = "bias"
        return labels + [f"n{k}" for k in range(inner.n_neurons)]
    labels = [f"in{k}" for k in range(n_in)]
    rest = [f"n{k}" for k in range(n_in, inner.n_neurons)]
    if isinstance(inner, PNN) and inner.has_bias:
        rest[0] = "bias"
    return labels + rest


def unit_roles(net: Any) -> np.ndarray:
    """(U,) int32 role per unit: ``INPUT``, ``BIAS`` or ``HIDDEN`` (every neuron)."""
    inner, bias_input = _inner(net)
    labels = units(net)
    role = np.full(len(labels), HIDDEN, np.int32)
    role[: inner.n_inputs] = INPUT
    role[[i for i, label in enumerate(labels) if label == "bias"]] = BIAS
    return role


def output_unit(net: Any, k: int) -> int:
    """Unit index of ``outputs[k]`` of the net's step."""
    inner, _ = _inner(net)
    if not 0 <= k < inner.n_neurons:
        raise ValueError(f"output {k} is out of range; valid: 0..{inner.n_neurons - 1}")
    return inner.n_inputs + k if isinstance(inner, CTRNN | Izhikevich) else k


def weight_matrix(net: Any, params: PyTree, state: PyTree | None = None) -> np.ndarray:
    """(U, U) float32 weights in unit numbering, ``[i, j]`` from unit j to unit i.

    PNN: ``sign_j * w_ij`` with the magnitudes of ``state`` (its ``w``), or with 1 for
    every existing synapse when no state is given; absent (masked) synapses are 0.
    """
    inner, _ = _inner(net)
    base = params.pnn if isinstance(params, MaskedPNNParams) else params
    if isinstance(inner, CTRNN | Izhikevich):
        n_in, n = inner.n_inputs, inner.n_neurons
        w = np.zeros((n_in + n, n_in + n), np.float32)
        w[n_in:, :n_in] = np.asarray(base.w_in)
        w[n_in:, n_in:] = np.asarray(base.w)
        return w
    if isinstance(inner, Additive):
        return np.asarray(base.w, np.float32).copy()
    n = inner.n_neurons
    magnitude = np.ones((n, n), np.float32) if state is None else np.asarray(state.w)
    if isinstance(params, MaskedPNNParams):
        magnitude = np.where(np.asarray(params.mask) > 0, magnitude, 0.0)
    sign = np.where(np.asarray(base.sign) >= 0, 1.0, -1.0).astype(np.float32)
    return (magnitude * sign[None, :]).astype(np.float32)


def unit_lesions(net: Any, which: Sequence[int] | None = None) -> list[Lesion]:
    """A unit lesion for every unit of ``net`` (or the ``which`` ones)."""
    labels = units(net)
    chosen = range(len(labels)) if which is None else which
    out = []
    for u in chosen:
        if not 0 <= int(u) < len(labels):
            raise ValueError(f"unit {u} is out of range; valid: 0..{len(labels) - 1}")
        out.append(Lesion("unit", (int(u),), f"unit {labels[int(u)]}"))
    return out


def link_lesions(
    net: Any, params: PyTree, *, min_abs: float = 0.0, state: PyTree | None = None
) -> list[Lesion]:
    """A link lesion for every existing link with ``|w| > min_abs`` (weight_matrix)."""
    w = weight_matrix(net, params, state)
    labels = units(net)
    present = np.abs(w) > min_abs
    return [
        Lesion("link", (int(i), int(j)), f"link {labels[j]}->{labels[i]}")
        for i, j in zip(*np.nonzero(present), strict=True)
    ]


def lesion_masks(
    n_units: int, lesions: Sequence[Lesion]
) -> tuple[np.ndarray, np.ndarray]:
    """Stacked keep masks: units (L, U) and links (L, U, U), False where removed."""
    keep_unit = np.ones((len(lesions), n_units), bool)
    keep_link = np.ones((len(lesions), n_units, n_units), bool)
    for k, les in enumerate(lesions):
        if les.kind not in KINDS:
            raise ValueError(f"unknown lesion kind {les.kind!r}; choose one of {KINDS}")
        if les.kind == "none":
            continue
        size = 1 if les.kind == "unit" else 2
        if len(les.target) != size or not all(0 <= t < n_units for t in les.target):
            raise ValueError(
                f"lesion {les.label!r}: target {les.target} must be {size} unit "
                f"index(es) in 0..{n_units - 1}"
            )
        if les.kind == "unit":
            keep_unit[k, les.target[0]] = False
        else:
            keep_link[k, les.target[0], les.target[1]] = False
    return keep_unit, keep_link


# ------------------------------------------------------------- applying lesions
def _keep(keep_unit: jax.Array, keep_link: jax.Array) -> jax.Array:
    return keep_link & keep_unit[:, None] & keep_unit[None, :]


def apply_lesion(
    net: Any, params: PyTree, keep_unit: jax.Array, keep_link: jax.Array
) -> tuple[Any, PyTree]:
    """``(net, params)`` with the masked-out units and links removed (traceable).

    Args:
      keep_unit: (U,) bool, False for a lesioned unit.
      keep_link: (U, U) bool, False for a lesioned link (from j to i at ``[i, j]``).
    Returns:
      the lesioned ``(net, params)``; a PNN comes back wrapped in ``MaskedPNN``.
    """
    if isinstance(net, BiasInput):
        inner, inner_params = apply_lesion(net.net, params, keep_unit, keep_link)
        return BiasInput(inner), inner_params
    keep = _keep(jnp.asarray(keep_unit, bool), jnp.asarray(keep_link, bool))
    if isinstance(net, MaskedPNN | PNN):
        pnn = net.net if isinstance(net, MaskedPNN) else net
        if isinstance(params, MaskedPNNParams):
            base, mask = params.pnn, params.mask
        else:
            base, mask = params, jnp.ones(keep.shape, jnp.float32)
        mask = jnp.where(keep, mask, 0.0).astype(jnp.float32)
        return MaskedPNN(pnn), MaskedPNNParams(pnn=base, mask=mask)
    if isinstance(net, Additive):
        return net, params.replace(
            w=jnp.where(keep, params.w, 0.0).astype(jnp.float32),
            b=jnp.where(keep_unit, params.b, 0.0).astype(jnp.float32),
        )
    if isinstance(net, CTRNN | Izhikevich):
        n_in = net.n_inputs
        return net, params.replace(
            w=jnp.where(keep[n_in:, n_in:], params.w, 0.0).astype(jnp.float32),
            w_in=jnp.where(keep[n_in:, :n_in], params.w_in, 0.0).astype(jnp.float32),
        )
    _inner(net)  # raises the ValueError naming the supported nets
    raise AssertionError("unreachable")


def lesioned(net: Any, params: PyTree, which: Lesion) -> tuple[Any, PyTree]:
    """One lesioned copy of ``(net, params)``."""
    keep_unit, keep_link = lesion_masks(len(units(net)), [which])
    return apply_lesion(net, params, keep_unit[0], keep_link[0])


def graph_units(spec: GraphSpec, genome: GraphGenome | Any) -> list[str]:
    """Label of every slot of a graph genome: ``in<k>``, ``bias``, ``out<k>``, ``h<k>``."""
    role = spec.roles()
    counts = {INPUT: 0, OUTPUT: 0, HIDDEN: 0}
    names = {INPUT: "in", OUTPUT: "out", HIDDEN: "h"}
    labels = []
    for r in role:
        if r == BIAS:
            labels.append("bias")
            continue
        labels.append(f"{names[int(r)]}{counts[int(r)]}")
        counts[int(r)] += 1
    return labels


def _graph(spec: GraphSpec, genome: GraphGenome | Any) -> GraphGenome:
    if isinstance(genome, GraphGenome):
        return genome
    return vector_to_graph(spec, jnp.asarray(genome))


def graph_unit_lesions(spec: GraphSpec, genome: GraphGenome | Any) -> list[Lesion]:
    """A unit lesion for every live node of a graph genome."""
    g = _graph(spec, genome)
    labels = graph_units(spec, g)
    live = np.asarray(live_nodes(g))
    return [
        Lesion("unit", (int(u),), f"unit {labels[u]}") for u in np.flatnonzero(live)
    ]


def graph_link_lesions(spec: GraphSpec, genome: GraphGenome | Any) -> list[Lesion]:
    """A link lesion for every acting link of a graph genome."""
    g = _graph(spec, genome)
    labels = graph_units(spec, g)
    links = np.asarray(link_mask(g))
    return [
        Lesion("link", (int(i), int(j)), f"link {labels[j]}->{labels[i]}")
        for i, j in zip(*np.nonzero(links), strict=True)
    ]


def apply_graph_lesion(
    g: GraphGenome, keep_unit: jax.Array, keep_link: jax.Array
) -> GraphGenome:
    """The genome without the masked-out slots and links (traceable)."""
    keep = _keep(jnp.asarray(keep_unit, bool), jnp.asarray(keep_link, bool))
    hidden = g.role == HIDDEN
    return g.replace(
        node_mask=jnp.where(hidden, g.node_mask & keep_unit, g.node_mask),
        conn_mask=g.conn_mask & keep,
    )


# ------------------------------------------------------------------- studies
@dataclasses.dataclass
class LesionResult:
    """Fitness of the intact network and of every lesion (same evaluation key).

    Attributes:
      lesions: the lesions, ``INTACT`` first.
      fitness: (L,) float64 fitness per lesion (NaN / Inf kept as evaluated).
    """

    lesions: list[Lesion]
    fitness: np.ndarray

    @property
    def baseline(self) -> float:
        """Fitness of the intact network."""
        return float(self.fitness[0])

    @property
    def drops(self) -> np.ndarray:
        """(L - 1,) fitness lost by each lesion (intact minus lesioned)."""
        return self.baseline - self.fitness[1:]

    def rows(self) -> list[dict[str, Any]]:
        """One dict per lesion: label, kind, target, fitness, drop, relative drop."""
        scale = abs(self.baseline)
        out = []
        for les, fit in zip(self.lesions[1:], self.fitness[1:], strict=True):
            drop = self.baseline - float(fit)
            out.append(
                {
                    "lesion": les.label,
                    "kind": les.kind,
                    "target": les.target,
                    "fitness": float(fit),
                    "drop": drop,
                    "relative_drop": drop / scale if scale > 0 else float("nan"),
                }
            )
        return out

    def table(self, *, sort: bool = True, top: int | None = None) -> str:
        """Plain-text table, largest drop first (with ``sort``), ``top`` rows at most."""
        rows = self.rows()
        if sort:
            rows.sort(key=lambda r: -r["drop"] if np.isfinite(r["drop"]) else -np.inf)
        if top is not None:
            rows = rows[:top]
        header = ["lesion", "fitness", "drop", "drop %"]
        lines = [["intact", f"{self.baseline:.4g}", "", ""]]
        for r in rows:
            pct = r["relative_drop"] * 100
            lines.append(
                [
                    r["lesion"],
                    f"{r['fitness']:.4g}",
                    f"{r['drop']:.4g}",
                    f"{pct:.1f}" if np.isfinite(pct) else "-",
                ]
            )
        widths = [max(len(x[i]) for x in [header, *lines]) for i in range(4)]
        return "\n".join(
            "  ".join(
                c.ljust(w) if k == 0 else c.rjust(w)
                for k, (c, w) in enumerate(zip(line, widths, strict=True))
            )
            for line in [header, *lines]
        )


def _fitness_of(out: Any) -> jax.Array:
    return jnp.asarray(getattr(out, "fitness", out), jnp.float32).reshape(())


def _run_batched(one: Callable, masks: tuple[np.ndarray, np.ndarray], batch_size):
    fn = jax.jit(jax.vmap(one))
    n = masks[0].shape[0]
    size = n if batch_size is None else int(batch_size)
    if size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    out = []
    for start in range(0, n, size):
        chunk = [m[start : start + size] for m in masks]
        pad = size - chunk[0].shape[0]
        if pad:
            chunk = [np.concatenate([c, np.repeat(c[-1:], pad, axis=0)]) for c in chunk]
        out.append(np.asarray(fn(*chunk))[: size - pad])
    return np.concatenate(out).astype(np.float64)


def lesion_study(
    evaluate: Callable[[Any, PyTree], Any],
    net: Any,
    params: PyTree,
    lesions: Sequence[Lesion] | None = None,
    *,
    batch_size: int | None = None,
) -> LesionResult:
    """Evaluate a net intact and under each lesion, all in one vmapped call.

    Args:
      evaluate: ``evaluate(net, params) -> fitness`` (a scalar or anything with a
        ``.fitness``, e.g. a task's ``EvalResult``); traced, so it must be pure. Use a
        fixed key inside it.
      net, params: the network (CTRNN, PNN, Izhikevich, Additive or their wrappers).
      lesions: default every unit (``unit_lesions``).
      batch_size: evaluate this many variants per call (one compile; memory bound).
    """
    chosen = [INTACT, *(unit_lesions(net) if lesions is None else lesions)]
    masks = lesion_masks(len(units(net)), chosen)

    def one(keep_unit, keep_link):
        return _fitness_of(evaluate(*apply_lesion(net, params, keep_unit, keep_link)))

    return LesionResult(chosen, _run_batched(one, masks, batch_size))


def graph_lesion_study(
    evaluate: Callable[[GraphGenome], Any],
    spec: GraphSpec,
    genome: GraphGenome | Any,
    lesions: Sequence[Lesion] | None = None,
    *,
    batch_size: int | None = None,
) -> LesionResult:
    """``lesion_study`` for a graph genome (a ``GraphGenome`` or its vector).

    Args:
      evaluate: ``evaluate(genome: GraphGenome) -> fitness``, e.g.
        ``lambda g: task.evaluate(key, graph_to_vector(spec, g), params)``.
      lesions: default every live node (``graph_unit_lesions``).
    """
    g = _graph(spec, genome)
    chosen = [INTACT, *(graph_unit_lesions(spec, g) if lesions is None else lesions)]
    masks = lesion_masks(spec.max_nodes, chosen)

    def one(keep_unit, keep_link):
        return _fitness_of(evaluate(apply_graph_lesion(g, keep_unit, keep_link)))

    return LesionResult(chosen, _run_batched(one, masks, batch_size))
