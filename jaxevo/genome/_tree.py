"""Pytree helpers shared by the encodings: leaf names and parameter templates of nets."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo.types import PyTree


def key_name(entry: Any) -> str:
    """Readable name of one pytree path entry (attribute, dict key or index)."""
    for attr in ("name", "key", "idx"):
        if hasattr(entry, attr):
            return str(getattr(entry, attr))
    return str(entry)


def leaf_names(tree: PyTree) -> list[str]:
    """Dotted path of every leaf, in flattening order (e.g. ``"w_in"``, ``"a.b.0"``)."""
    paths, _ = jax.tree_util.tree_flatten_with_path(tree)
    return [".".join(key_name(e) for e in path) for path, _ in paths]


def same_structure(a: PyTree, b: PyTree) -> bool:
    """True when two pytrees have the same tree structure."""
    return jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)


def broadcast_like(tree: PyTree, template: PyTree, what: str) -> PyTree:
    """Broadcast every leaf of ``tree`` to the shape of the matching template leaf."""
    if not same_structure(tree, template):
        raise ValueError(
            f"{what} must have the same pytree structure as the params template; "
            f"got {jax.tree_util.tree_structure(tree)}, "
            f"expected {jax.tree_util.tree_structure(template)}"
        )
    # NumPy, not jnp: built once per encoding outside any trace, and eager jnp ops
    # would each compile a small program (a second of `import jaxevo_tasks`).
    return jax.tree.map(
        lambda x, t: np.broadcast_to(np.asarray(x), np.shape(t)), tree, template
    )


def net_template(net: Any) -> tuple[PyTree, PyTree, PyTree]:
    """(template, low, high) of a jaxevo net: template = ``low`` cast to the params dtypes.

    The dtypes and shapes come from ``jax.eval_shape(net.random_params, key)``, so integer
    fields (Hebb rules, activations) keep their integer dtype even where ``param_ranges``
    returns floats.
    """
    for method in ("param_ranges", "random_params"):
        if not callable(getattr(net, method, None)):
            raise ValueError(
                f"{type(net).__name__} has no {method}(); pass a jaxevo net "
                "(CTRNN, PNN, Izhikevich, Additive) or build the encoding from a template"
            )
    shapes = jax.eval_shape(net.random_params, jax.random.key(0))
    low, high = net.param_ranges()
    low = broadcast_like(low, shapes, "param_ranges()[0]")
    high = broadcast_like(high, shapes, "param_ranges()[1]")
    template = jax.tree.map(
        lambda x, s: jnp.asarray(np.asarray(x, s.dtype)), low, shapes
    )
    return template, low, high
