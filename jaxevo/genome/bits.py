"""Bit-string genomes: n bits per parameter, plain binary or Gray code, linear or tabled.

Paper 002 (Blynel & Floreano, "Levels of
dynamics and adaptive behavior in evolutionary neural controllers", section 3.1, figures
3-4).

A bit string is a ``jnp.uint8`` array of 0/1. Each parameter of a field takes ``n_bits``
consecutive bits, most significant bit first, read as an integer level ``k`` in
``[0, 2^n - 1]``: plain binary, or Gray code (``binary = cumulative XOR of the Gray bits``,
so neighbouring levels differ in exactly one bit). A linear field maps level ``k`` to

    value = low + k * (high - low) / (2^n - 1)

(so level 0 is ``low`` and level ``2^n - 1`` is ``high``), evaluated in float64 and
rounded once to float32 through a table of the ``2^n`` levels (``n <= 16``), so decoded
values are the same on every backend; a tabled field maps level ``k`` to ``values[k]`` (e.g. learning rates {0, 0.3, 0.6, 1.0} from 2 bits). Encoding picks the
nearest level.

Fields are laid out either field after field (``order="fields"``) or, for the paper-002
layouts, row after row (``order="rows"``): all fields share a leading axis (the neuron) and
the string holds neuron 0's parameters of every field, then neuron 1's, and so on.

Paper-002 layouts:
- CTRNN (figure 3): per neuron tau, theta, then its incoming weights (``w[i, :]`` from the
  N neurons, then ``w_in[i, :]`` from the I inputs), 5 bits each; 5 neurons with 6 inputs
  give 5 x (2 + 5 + 6) x 5 = 325 bits. Ranges tau [1, 70], theta [-1, 1], w [-5, 5].
- PNN (figure 4): per neuron 1 sign bit (0 -> -1 inhibitory, 1 -> +1 excitatory), 2 bits
  Hebb rule (level = rule: 0 plain, 1 postsynaptic, 2 presynaptic, 3 covariance), 2 bits
  learning rate (levels -> {0.0, 0.3, 0.6, 1.0}); 12 neurons give 12 x 5 = 60 bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.genome._tree import leaf_names, net_template
from jaxevo.genome._tree import same_structure as _same_structure
from jaxevo.types import PRNGKey, PyTree

ORDERS = ("fields", "rows")
MAX_BITS = 16
BitString = jax.Array  # (n_bits,) uint8 of 0/1


@dataclass(frozen=True)
class BitField:
    """One parameter array encoded with ``n_bits`` per element.

    Attributes:
      name: dotted leaf path in the template (``"tau"``, ``"w_in"``), or the key of the
        decoded dict when the encoding has no template.
      n_bits: bits per element (>= 1).
      low, high: linear range (ignored when ``values`` is given).
      gray: read the bits as Gray code.
      values: explicit table of exactly ``2**n_bits`` values indexed by the level.
      shape: element shape; default the template leaf's shape (required without one).
    """

    name: str
    n_bits: int
    low: float = 0.0
    high: float = 1.0
    gray: bool = False
    values: tuple[float, ...] | None = None
    shape: tuple[int, ...] | None = None

    def __post_init__(self):
        if not isinstance(self.n_bits, int) or not 1 <= self.n_bits <= MAX_BITS:
            raise ValueError(
                f"BitField {self.name!r}: n_bits must be an int in [1, {MAX_BITS}], "
                f"got {self.n_bits!r}"
            )
        if self.values is not None:
            object.__setattr__(self, "values", tuple(self.values))
            if len(self.values) != 2**self.n_bits:
                raise ValueError(
                    f"BitField {self.name!r}: values needs exactly 2**n_bits = "
                    f"{2**self.n_bits} entries, got {len(self.values)}"
                )
        elif not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise ValueError(f"BitField {self.name!r}: low and high must be finite")
        elif self.low > self.high:
            raise ValueError(
                f"BitField {self.name!r}: needs low <= high, got [{self.low}, {self.high}]"
            )
        if self.shape is not None:
            object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))

    @property
    def n_levels(self) -> int:
        return 2**self.n_bits

    def level_values(self) -> np.ndarray:
        """Value of every level, float64 (the table, or the linear map)."""
        if self.values is not None:
            return np.asarray(self.values, np.float64)
        k = np.arange(self.n_levels, dtype=np.float64)
        return self.low + k * (self.high - self.low) / (self.n_levels - 1)

    def level_table(self, dtype: Any) -> np.ndarray:
        """Decoded value of every level in ``dtype`` (integer dtypes: rounded)."""
        values = self.level_values()
        if jnp.issubdtype(dtype, jnp.integer) or jnp.issubdtype(dtype, jnp.bool_):
            return np.round(values).astype(np.int32)
        return values.astype(np.float32)


def gray_encode(level: jax.Array) -> jax.Array:
    """Gray code of an integer level: ``k ^ (k >> 1)``."""
    return jnp.bitwise_xor(level, jnp.right_shift(level, 1))


def gray_decode_bits(gray_bits: jax.Array) -> jax.Array:
    """Binary bits (MSB first, last axis) of Gray-coded bits: cumulative XOR."""
    return jnp.cumsum(gray_bits.astype(jnp.int32), axis=-1) % 2


def level_to_bits(level: jax.Array, n_bits: int) -> jax.Array:
    """Integer levels -> bits on a new last axis, most significant bit first (int32)."""
    shifts = jnp.arange(n_bits - 1, -1, -1, dtype=jnp.int32)
    return jnp.right_shift(level[..., None].astype(jnp.int32), shifts) & 1


def bits_to_level(bits: jax.Array) -> jax.Array:
    """Bits on the last axis, most significant first -> integer level (int32)."""
    n_bits = bits.shape[-1]
    weights = jnp.left_shift(1, jnp.arange(n_bits - 1, -1, -1, dtype=jnp.int32))
    return jnp.sum(bits.astype(jnp.int32) * weights, axis=-1)


class BitEncoding:
    """Bit-string genome of a list of ``BitField`` s.

    Hashable by identity (usable as a static jit argument or closed over).

    Attributes:
      fields: the fields, in layout order.
      n_bits: total length of the bit string.
      order: ``"fields"`` or ``"rows"`` (see the module docstring).
      template: params pytree whose leaves are replaced by the decoded fields, or None
        (decode then returns a dict ``{name: array}``).
    """

    def __init__(
        self,
        fields: list[BitField] | tuple[BitField, ...],
        template: PyTree | None = None,
        order: str = "fields",
    ):
        if order not in ORDERS:
            raise ValueError(f"unknown bit order {order!r}; choose one of {ORDERS}")
        fields = tuple(fields)
        if not fields:
            raise ValueError("BitEncoding needs at least one BitField")
        names = [f.name for f in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"BitEncoding field names must be unique, got {names}")
        self.fields = fields
        self.order = order
        self.template = template
        if template is not None:
            template = jax.tree.map(jnp.asarray, template)
            self.template = template
            leaves, self._treedef = jax.tree.flatten(template)
            leaf_index = {name: i for i, name in enumerate(leaf_names(template))}
            self._leaf_of = []
            for f in fields:
                if f.name not in leaf_index:
                    raise ValueError(
                        f"BitField {f.name!r} is not a leaf of the template; "
                        f"valid names: {sorted(leaf_index)}"
                    )
                i = leaf_index[f.name]
                if f.shape is not None and f.shape != leaves[i].shape:
                    raise ValueError(
                        f"BitField {f.name!r} has shape {f.shape} but the template leaf "
                        f"has shape {leaves[i].shape}; omit shape or match it"
                    )
                self._leaf_of.append(i)
            self._shapes = tuple(leaves[i].shape for i in self._leaf_of)
            self._dtypes = tuple(leaves[i].dtype for i in self._leaf_of)
        else:
            if any(f.shape is None for f in fields):
                raise ValueError("BitField shape is required when there is no template")
            self._shapes = tuple(f.shape for f in fields)
            self._dtypes = tuple(_default_dtype(f) for f in fields)
        slots, start = [], 0
        for f, shape, dtype in zip(fields, self._shapes, self._dtypes, strict=True):
            size = int(np.prod(shape, dtype=np.int64))
            slots.append(_Slot(f, shape, size, dtype, start))
            start += size * f.n_bits
        self._slots = tuple(slots)
        self.n_bits = start
        self._position = _positions(self._slots, order)
        self._decode_fields_jit = jax.jit(self._decode_fields)
        self._decode_jit = jax.jit(self._decode)
        self._encode_jit = jax.jit(self._encode)
        self._random_jit = jax.jit(self._random)

    def _check(self, bits: BitString) -> BitString:
        bits = jnp.asarray(bits)
        if bits.shape != (self.n_bits,):
            raise ValueError(
                f"bit string must have shape ({self.n_bits},), got {bits.shape}; "
                "vmap decode over a population"
            )
        return bits

    def decode_fields(self, bits: BitString) -> dict[str, jax.Array]:
        """Bit string -> ``{field name: array}`` in the fields' shapes and dtypes."""
        return self._decode_fields_jit(self._check(bits))

    def _decode_fields(self, bits: BitString) -> dict[str, jax.Array]:
        field_major = (bits != 0).astype(jnp.int32)[self._position]
        out = {}
        for f, shape, size, dtype, start in self._slots:
            chunk = field_major[start : start + size * f.n_bits].reshape(size, f.n_bits)
            if f.gray:
                chunk = gray_decode_bits(chunk)
            level = bits_to_level(chunk)
            value = jnp.asarray(f.level_table(dtype))[level]
            out[f.name] = value.astype(dtype).reshape(shape)
        return out

    def decode(self, bits: BitString) -> PyTree:
        """Bit string (n_bits,) uint8 -> params (template leaves replaced), or a dict."""
        return self._decode_jit(self._check(bits))

    def _decode(self, bits: BitString) -> PyTree:
        decoded = self._decode_fields(bits)
        if self.template is None:
            return decoded
        leaves = list(jax.tree.leaves(self.template))
        for f, i in zip(self.fields, self._leaf_of, strict=True):
            leaves[i] = decoded[f.name]
        return jax.tree.unflatten(self._treedef, leaves)

    def encode(self, params: PyTree) -> BitString:
        """Params (or a dict of the fields) -> bit string of each value's nearest level."""
        if self.template is not None and _same_structure(params, self.template):
            leaves = jax.tree.leaves(params)
            values = {
                f.name: leaves[i]
                for f, i in zip(self.fields, self._leaf_of, strict=True)
            }
        elif isinstance(params, dict):
            values = params
        else:
            raise ValueError(
                "encode needs params with the template's structure or a dict "
                f"{{name: array}} of the fields {[f.name for f in self.fields]}"
            )
        arrays = []
        for f, shape, _, _, _ in self._slots:
            if f.name not in values:
                raise ValueError(f"encode: missing field {f.name!r}")
            x = jnp.asarray(values[f.name])
            if x.shape != shape:
                raise ValueError(
                    f"encode: field {f.name!r} has shape {x.shape}, expected {shape}"
                )
            arrays.append(x)
        return self._encode_jit(tuple(arrays))

    def _encode(self, arrays: tuple[jax.Array, ...]) -> BitString:
        chunks = [
            self._nearest_bits(
                slot.field, x.astype(jnp.float32).reshape(slot.size)
            ).reshape(-1)
            for slot, x in zip(self._slots, arrays, strict=True)
        ]
        field_major = jnp.concatenate(chunks)
        bits = jnp.zeros((self.n_bits,), jnp.uint8)
        return bits.at[self._position].set(field_major.astype(jnp.uint8))

    @staticmethod
    def _nearest_bits(f: BitField, x: jax.Array) -> jax.Array:
        top = f.n_levels - 1
        if f.values is not None:
            table = jnp.asarray(np.asarray(f.values, np.float32))
            level = jnp.argmin(jnp.abs(x[:, None] - table[None, :]), axis=1)
        elif f.high > f.low:
            t = (x - jnp.float32(f.low)) / jnp.float32(f.high - f.low)
            t = jnp.where(jnp.isnan(t), 0.0, t)
            level = jnp.clip(jnp.round(t * top), 0, top)
        else:
            level = jnp.zeros_like(x)
        level = level.astype(jnp.int32)
        if f.gray:
            level = gray_encode(level)
        return level_to_bits(level, f.n_bits)

    def random(self, key: PRNGKey) -> BitString:
        """Uniformly random bit string (each bit 0/1 with probability 1/2), uint8."""
        return self._random_jit(key)

    def _random(self, key: PRNGKey) -> BitString:
        return jax.random.bernoulli(key, 0.5, (self.n_bits,)).astype(jnp.uint8)

    def field_bits(self, name: str) -> np.ndarray:
        """Positions in the string of a field's bits, shaped ``shape + (n_bits,)``."""
        for f, shape, size, _, start in self._slots:
            if f.name == name:
                pos = self._position[start : start + size * f.n_bits]
                return pos.reshape(*shape, f.n_bits)
        raise ValueError(
            f"no field {name!r}; valid names: {[f.name for f in self.fields]}"
        )

    def __repr__(self) -> str:
        names = ", ".join(f.name for f in self.fields)
        return (
            f"BitEncoding(n_bits={self.n_bits}, order={self.order!r}, fields=[{names}])"
        )


def _default_dtype(f: BitField) -> Any:
    if f.values is not None and all(isinstance(v, (int, np.integer)) for v in f.values):
        return jnp.int32
    return jnp.float32


class _Slot(NamedTuple):
    """Where one field lives in the field-major layout."""

    field: BitField
    shape: tuple[int, ...]
    size: int
    dtype: Any
    start: int


def _positions(slots: tuple[_Slot, ...], order: str) -> np.ndarray:
    """Position in the string of each bit of the field-major layout (int32 array)."""
    total = slots[-1].start + slots[-1].size * slots[-1].field.n_bits
    if order == "fields":
        return np.arange(total, dtype=np.int32)
    shapes = [slot.shape for slot in slots]
    rows = {s[0] if len(s) else None for s in shapes}
    if len(rows) != 1 or None in rows:
        raise ValueError(
            "order='rows' needs every field to share the same leading axis; "
            f"got shapes {list(shapes)}"
        )
    n_rows = rows.pop()
    position = np.empty(total, np.int32)
    cursor = 0
    for r in range(n_rows):
        for f, shape, _, _, start in slots:
            row_bits = int(np.prod(shape[1:], dtype=np.int64)) * f.n_bits
            first = start + r * row_bits
            position[first : first + row_bits] = np.arange(cursor, cursor + row_bits)
            cursor += row_bits
    return position


def paper002_ctrnn_bits(
    net: Any,
    *,
    n_bits: int = 5,
    gray: bool = False,
    tau: tuple[float, float] = (1.0, 70.0),
    theta: tuple[float, float] = (-1.0, 1.0),
    weight: tuple[float, float] = (-5.0, 5.0),
) -> BitEncoding:
    """Paper-002 CTRNN genome: per neuron tau, theta, w[i, :], w_in[i, :] x n_bits.

    For ``CTRNN(5, 6)`` this is 5 x 13 x 5 = 325 bits. Leaves not encoded (gain) keep
    the lower end of ``net.param_ranges()`` (gain 1).
    """
    template = _template_with(net, ("tau", "theta", "w", "w_in"), "paper002_ctrnn_bits")
    fields = [
        BitField("tau", n_bits, *tau, gray=gray),
        BitField("theta", n_bits, *theta, gray=gray),
        BitField("w", n_bits, *weight, gray=gray),
        BitField("w_in", n_bits, *weight, gray=gray),
    ]
    return BitEncoding(fields, template, order="rows")


PNN_RATES = (0.0, 0.3, 0.6, 1.0)
PNN_SIGNS = (-1.0, 1.0)
PNN_RULES = (0, 1, 2, 3)


def paper002_pnn_bits(net: Any) -> BitEncoding:
    """Paper-002 PNN genome: per neuron 1 sign bit, 2 rule bits, 2 rate bits.

    For ``PNN(12, 6, has_bias=True)`` (7 inputs with bias, 4 hidden, 1 motor) this is
    12 x 5 = 60 bits.
    """
    template = _template_with(net, ("sign", "rule", "eta"), "paper002_pnn_bits")
    fields = [
        BitField("sign", 1, values=PNN_SIGNS),
        BitField("rule", 2, values=PNN_RULES),
        BitField("eta", 2, values=PNN_RATES),
    ]
    return BitEncoding(fields, template, order="rows")


def _template_with(net: Any, names: tuple[str, ...], who: str) -> PyTree:
    template, _, _ = net_template(net)
    missing = sorted(set(names) - set(leaf_names(template)))
    if missing:
        raise ValueError(
            f"{who} needs a net whose params have fields {list(names)}; "
            f"{type(net).__name__} lacks {missing}"
        )
    return template
