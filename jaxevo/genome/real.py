"""Real-valued genome: any params pytree with a range per parameter <-> one flat vector.

A network spec with a range per parameter is
raveled (``jax.flatten_util.ravel_pytree``) into one float32 vector so that every vector
strategy (GA, OpenES, SNES, CMA-ES, PGPE) works on every network. Decoding clips each gene
to its range ``[low, high]``; integer and boolean leaves (Hebb rules, activation codes) are
rounded to the nearest integer and cast back to their dtype. A per-element ``evolvable``
mask selects which parameters are genes: frozen ones keep the template's values (module
fusion, expansion). By default a parameter is evolvable when its range is not degenerate
(``low < high``), so e.g. the CTRNN gain with range [1, 1] is not a gene.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from jaxevo.genome._tree import broadcast_like, net_template, same_structure
from jaxevo.types import Genome, PRNGKey, PyTree


def _is_integer_dtype(dtype: Any) -> bool:
    return bool(jnp.issubdtype(dtype, jnp.integer) or jnp.issubdtype(dtype, jnp.bool_))


def _flat_numpy(tree: PyTree, dtype: Any) -> np.ndarray:
    """The leaves of ``tree`` raveled and joined in ``ravel_pytree``'s order (NumPy)."""
    leaves = [np.ravel(np.asarray(x)).astype(dtype) for x in jax.tree.leaves(tree)]
    return np.concatenate(leaves) if leaves else np.zeros((0,), dtype)


class RealEncoding:
    """Flat float32 genome of the evolvable entries of a params pytree, with ranges.

    Hashable by identity, so it can be closed over or passed as a static jit argument.
    Build it outside of jit (the template and ranges must be concrete).

    Attributes:
      size: number of genes (evolvable scalars).
      low, high: (size,) float32 ranges of the genes.
      template: the params pytree that gives structure, dtypes and frozen values.
    """

    def __init__(
        self,
        template: PyTree,
        low: PyTree,
        high: PyTree,
        evolvable: PyTree | None = None,
    ):
        """Encoding of ``template``'s leaves in ``[low, high]`` (pytrees like template).

        Args:
          template: params pytree; frozen entries keep its values.
          low, high: pytrees of the same structure (leaves broadcastable to the leaves).
          evolvable: optional pytree of bools (per leaf or per element); default
            ``low < high`` element-wise.
        """
        template = jax.tree.map(jnp.asarray, template)
        low_tree = broadcast_like(low, template, "low")
        high_tree = broadcast_like(high, template, "high")
        flat_template, self._unravel = ravel_pytree(template)
        flat_low = _flat_numpy(low_tree, np.float32)
        flat_high = _flat_numpy(high_tree, np.float32)
        if not (np.all(np.isfinite(flat_low)) and np.all(np.isfinite(flat_high))):
            raise ValueError(
                "RealEncoding ranges must be finite; got NaN or Inf bounds"
            )
        if np.any(flat_low > flat_high):
            raise ValueError("RealEncoding needs low <= high for every parameter")
        is_int_tree = jax.tree.map(
            lambda t: np.full(t.shape, _is_integer_dtype(t.dtype)), template
        )
        flat_is_int = _flat_numpy(is_int_tree, bool)
        if evolvable is None:
            flat_evolvable = flat_low < flat_high
        else:
            evolvable_tree = broadcast_like(evolvable, template, "evolvable")
            flat_evolvable = _flat_numpy(evolvable_tree, bool)
        self._index = np.flatnonzero(flat_evolvable).astype(np.int32)
        self._flat_template = jnp.asarray(flat_template, jnp.float32)
        self._is_int = jnp.asarray(flat_is_int[self._index])
        self.template = template
        self.size = int(self._index.size)
        self.low = jnp.asarray(flat_low[self._index])
        self.high = jnp.asarray(flat_high[self._index])
        self._leaf_shapes = [jnp.shape(t) for t in jax.tree.leaves(template)]
        self._clip_jit = jax.jit(self._clip)
        self._decode_jit = jax.jit(self._decode)
        self._encode_jit = jax.jit(self._encode)
        self._random_jit = jax.jit(self._random)

    @classmethod
    def from_net(
        cls,
        net: Any,
        *,
        template: PyTree | None = None,
        evolvable: PyTree | None = None,
    ) -> RealEncoding:
        """Encoding of a jaxevo net's params in ``net.param_ranges()``.

        The default template is the range's lower end cast to the params dtypes (so a
        degenerate range such as gain [1, 1] fixes the value).
        """
        default_template, low, high = net_template(net)
        return cls(
            default_template if template is None else template, low, high, evolvable
        )

    def _check(self, vector: jax.Array) -> jax.Array:
        vector = jnp.asarray(vector)
        if vector.shape != (self.size,):
            raise ValueError(
                f"genome must have shape ({self.size},), got {vector.shape}; "
                "vmap decode over a population"
            )
        return vector.astype(jnp.float32)

    def clip(self, vector: Genome) -> Genome:
        """Clip genes to their ranges and round integer genes (NaN integer genes -> low)."""
        return self._clip_jit(self._check(vector))

    def _clip(self, vector: Genome) -> Genome:
        clipped = jnp.clip(vector, self.low, self.high)
        rounded = jnp.round(jnp.where(jnp.isnan(clipped), self.low, clipped))
        return jnp.where(self._is_int, rounded, clipped)

    def decode(self, vector: Genome) -> PyTree:
        """Genome (size,) -> params pytree (clipped, integer leaves rounded and cast)."""
        return self._decode_jit(self._check(vector))

    def _decode(self, vector: Genome) -> PyTree:
        flat = self._flat_template.at[self._index].set(self._clip(vector))
        return self._unravel(flat)

    def encode(self, params: PyTree) -> Genome:
        """Params pytree -> genome (size,) float32 (not clipped: decode clips)."""
        if not same_structure(params, self.template):
            raise ValueError(
                "params must have the template's pytree structure "
                f"{jax.tree_util.tree_structure(self.template)}"
            )
        leaves = tuple(jnp.asarray(p) for p in jax.tree.leaves(params))
        shapes = [p.shape for p in leaves]
        if shapes != self._leaf_shapes:
            raise ValueError(
                f"params leaf shapes {shapes} differ from the template's "
                f"{self._leaf_shapes}"
            )
        return self._encode_jit(leaves)

    def _encode(self, leaves: tuple[jax.Array, ...]) -> Genome:
        flat = jnp.concatenate([jnp.ravel(p).astype(jnp.float32) for p in leaves])
        return flat[self._index]

    def random(self, key: PRNGKey) -> Genome:
        """Uniform genome in the ranges; integer genes uniform over the integers."""
        return self._random_jit(key)

    def _random(self, key: PRNGKey) -> Genome:
        u = jax.random.uniform(key, (self.size,), jnp.float32)
        real = self.low + u * (self.high - self.low)
        integer = jnp.minimum(
            jnp.floor(self.low + u * (self.high - self.low + 1.0)), self.high
        )
        return jnp.where(self._is_int, integer, real)

    def __repr__(self) -> str:
        return f"RealEncoding(size={self.size})"
