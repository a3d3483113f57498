"""Dotted keys into the task and strategy params pytrees, for ``--set`` and ``--sweep``.

Keys are ``task.<path>`` (the task's ``default_params()``), ``env.<path>`` (shortcut for
``task.env.<path>`` when the task params have an ``env`` field) and ``strategy.<path>``
(the strategy's ``default_params()``); ``<path>`` names dataclass fields, dict keys or
sequence indices joined by dots. A value is parsed to the leaf's dtype (float32, int32
or bool) and broadcast to its shape, so ``env.arena.wall_shade=0.1`` darkens every wall;
``KEY[i]`` (``KEY[i,j]`` for a matrix) sets one element, ``env.arena.wall_shade[2]=0.1``
the third wall only.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np

from jaxevo.types import PyTree

SCOPES = ("task", "env", "strategy")
# Names that fix array shapes or loop lengths: never sweepable in one call.
STATIC_KEYS = {
    "generations": "--generations",
    "pop": "--pop",
    "pop_size": "--pop",
    "seeds": "--seeds",
    "seed": "--seed",
    "chunk": "--chunk",
    "strategy": "--strategy",
}
_INDEX = re.compile(r"^(?P<base>[^\[\]]+)\[(?P<index>[^\[\]]*)\]$")
_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


def _path_entry(entry: Any) -> str:
    for attr in ("name", "key", "idx"):
        if hasattr(entry, attr):
            return str(getattr(entry, attr))
    return str(entry)


def leaf_paths(tree: PyTree) -> dict[str, Any]:
    """Every leaf of a pytree by its dotted path (``a.b.0``)."""
    flat = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {".".join(_path_entry(e) for e in path): leaf for path, leaf in flat}


def canonical_dtype(leaf: Any) -> np.dtype:
    """float32 / int32 / bool / uint8 for a params leaf (Python scalars included)."""
    dtype = np.asarray(leaf).dtype
    if dtype.kind == "f":
        return np.dtype(np.float32)
    if dtype.kind == "b":
        return np.dtype(bool)
    if dtype.kind in "iu":
        return np.dtype(np.int32) if dtype.kind == "i" else dtype
    raise ValueError(
        f"params leaf of dtype {dtype} cannot be set from the command line"
    )


def normalize(tree: PyTree) -> PyTree:
    """Params pytree with every leaf a NumPy array of its canonical dtype."""
    return jax.tree_util.tree_map(
        lambda x: np.asarray(jax.device_get(x), canonical_dtype(x)), tree
    )


def split_index(key: str) -> tuple[str, tuple[int, ...] | None]:
    """``"env.x[2]"`` -> ``("env.x", (2,))``, ``"env.m[1,0]"`` -> ``("env.m", (1, 0))``;
    a key without brackets -> ``(key, None)``; ValueError for a malformed index."""
    if "[" not in key and "]" not in key:
        return key, None
    match = _INDEX.match(key)
    texts = match["index"].split(",") if match else []
    if not match or not all(t.strip().isdigit() for t in texts):
        raise ValueError(
            f"key {key!r}: an element index is non-negative integers in one pair of "
            "brackets at the end, e.g. env.arena.wall_shade[2]=0.1 or task.w[1,0]=0.5"
        )
    return match["base"], tuple(int(t) for t in texts)


def split_key(key: str) -> tuple[str, str]:
    """('task' | 'strategy', path inside that tree) for a user key; ValueError if bad."""
    if not isinstance(key, str) or "." not in key:
        if key in STATIC_KEYS:
            raise ValueError(static_message(key))
        raise ValueError(
            f"key {key!r} must start with one of {', '.join(s + '.' for s in SCOPES)} "
            "(e.g. strategy.sigma_init=0.1)"
        )
    scope, path = key.split(".", 1)
    if scope not in SCOPES:
        if scope in STATIC_KEYS:
            raise ValueError(static_message(scope))
        raise ValueError(
            f"key {key!r} has unknown scope {scope!r}; valid: {', '.join(SCOPES)}"
        )
    if scope == "env":
        return "task", f"env.{path}"
    return scope, path


def static_message(key: str) -> str:
    """The one-line refusal for a static (shape-fixing) name used as a params key."""
    flag = STATIC_KEYS.get(key, "--" + key)
    return (
        f"{key!r} is static (it fixes array shapes or the loop length) and cannot be set "
        f"or swept as a parameter: use {flag}, one run per value"
    )


def valid_keys(task_params: PyTree, strategy_params: PyTree) -> list[str]:
    """Every addressable key, ``env.*`` shown in place of ``task.env.*``."""
    keys = []
    for path in leaf_paths(task_params):
        keys.append(f"env.{path[4:]}" if path.startswith("env.") else f"task.{path}")
    keys += [f"strategy.{p}" for p in leaf_paths(strategy_params)]
    return keys


def parse_value(key: str, value: Any, leaf: Any) -> np.ndarray:
    """``value`` (text or number) as an array of the leaf's dtype and shape."""
    dtype = canonical_dtype(leaf)
    shape = np.shape(leaf)
    with np.errstate(over="ignore"):
        if isinstance(value, str):
            scalar = _parse_text(key, value.strip(), dtype)
            array = np.asarray(scalar, dtype)
        else:
            array = _coerce(key, value, dtype)
    if dtype.kind == "f" and not np.all(np.isfinite(array)):
        limit = float(np.finfo(dtype).max)
        raise ValueError(
            f"{key} must be a finite {dtype.name} (|value| <= {limit:.4g}), "
            f"got {value!r}"
        )
    if array.shape != shape:
        try:
            array = np.broadcast_to(array, shape).copy()
        except ValueError:
            raise ValueError(
                f"{key} has shape {shape}; got a value of shape {array.shape}"
            ) from None
    return array


def _kind_name(dtype: np.dtype) -> str:
    return {"f": "a float", "b": "a bool (true/false)"}.get(dtype.kind, "an int")


def _parse_text(key: str, text: str, dtype: np.dtype) -> Any:
    if dtype.kind == "b":
        if text.lower() in _TRUE:
            return True
        if text.lower() in _FALSE:
            return False
    elif dtype.kind == "f":
        try:
            number = float(text)
        except ValueError:
            number = None
        if number is not None:
            if not np.isfinite(number):
                raise ValueError(f"{key} must be a finite number, got {text!r}")
            return number
    else:
        try:
            number = int(text)
        except ValueError:
            number = None
        if number is not None:
            return _check_int_range(key, number, dtype)
    raise ValueError(f"{key} expects {_kind_name(dtype)}, got {text!r}")


def _check_int_range(key: str, number: int, dtype: np.dtype) -> int:
    info = np.iinfo(dtype)
    if not info.min <= number <= info.max:
        raise ValueError(f"{key} must be in [{info.min}, {info.max}], got {number}")
    return number


def _coerce(key: str, value: Any, dtype: np.dtype) -> np.ndarray:
    array = np.asarray(value)
    ok = (
        (dtype.kind == "b" and array.dtype.kind == "b")
        or (dtype.kind == "f" and array.dtype.kind in "iuf")
        or (dtype.kind in "iu" and array.dtype.kind in "iu")
    )
    if not ok:
        raise ValueError(f"{key} expects {_kind_name(dtype)}, got {value!r}")
    if dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{key} must be a finite number, got {value!r}")
    if dtype.kind in "iu":
        for number in array.reshape(-1).tolist():
            _check_int_range(key, int(number), dtype)
    return array.astype(dtype)


def _replace_leaf(tree: PyTree, path: str, new: np.ndarray) -> PyTree:
    def swap(key_path, leaf):
        here = ".".join(_path_entry(e) for e in key_path)
        return new if here == path else leaf

    return jax.tree_util.tree_map_with_path(swap, tree)


def apply(
    task_params: PyTree, strategy_params: PyTree, values: Mapping[str, Any]
) -> tuple[PyTree, PyTree]:
    """Return both params pytrees with ``values`` (key -> text or number) applied."""
    trees = {"task": task_params, "strategy": strategy_params}
    for key, value in values.items():
        base, index = split_index(key)
        scope, path = split_key(base)
        paths = {scope: leaf_paths(trees[scope])}
        if path not in paths[scope]:
            if scope == "strategy" and "." not in path:
                raise ValueError(
                    f"unknown key {key!r}: not a tunable parameter of the strategy "
                    "(static options cannot be set or swept); valid keys: "
                    + ", ".join(valid_keys(task_params, strategy_params))
                )
            raise ValueError(
                f"unknown key {key!r}; valid keys: "
                + ", ".join(valid_keys(task_params, strategy_params))
            )
        leaf = paths[scope][path]
        if index is None:
            parsed = parse_value(key, value, leaf)
        else:
            parsed = _set_element(key, value, leaf, index)
        trees[scope] = _replace_leaf(trees[scope], path, parsed)
    return trees["task"], trees["strategy"]


def _set_element(key: str, value: Any, leaf: Any, index: tuple[int, ...]) -> np.ndarray:
    """A copy of ``leaf`` with the element at ``index`` parsed from ``value``."""
    array = np.array(leaf, canonical_dtype(leaf))
    base = key.split("[")[0]
    if array.ndim == 0:
        raise ValueError(f"{base} is a scalar; set it without an index: {base}=VALUE")
    if len(index) != array.ndim or any(
        not 0 <= i < n for i, n in zip(index, array.shape, strict=False)
    ):
        valid = ",".join(f"0..{n - 1}" for n in array.shape)
        raise ValueError(
            f"{key}: index out of range; {base} has shape {array.shape} (valid: "
            f"{base}[{valid}])"
        )
    array[index] = parse_value(key, value, array[index])
    return array


def parse_assignment(text: str) -> tuple[str, str]:
    """``"key=value"`` -> (key, value text); ValueError naming the expected form."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise ValueError(f"expected key=value (e.g. task.speed=0.2), got {text!r}")
    return key.strip(), value.strip()


def parse_sweep(text: str) -> tuple[str, list[str]]:
    """``"key=v1,v2,..."`` -> (key, [value texts])."""
    key, value = parse_assignment(text)
    values = [v.strip() for v in value.split(",")]
    if any(not v for v in values):
        raise ValueError(f"sweep {text!r} has an empty value; use key=v1,v2,...")
    if len(set(values)) != len(values):
        raise ValueError(f"sweep {text!r} repeats a value")
    return key, values


def sweep_points(sweep: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Cartesian product of the sweep's values, first key varying slowest."""
    keys = list(sweep)
    if not keys:
        return [{}]
    return [
        dict(zip(keys, combo, strict=True))
        for combo in itertools.product(*sweep.values())
    ]


def stack(trees: Sequence[PyTree]) -> PyTree:
    """Stack equally-shaped pytrees along a new leading axis."""
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *trees)
