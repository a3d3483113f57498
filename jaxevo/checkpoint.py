"""Checkpoints that survive SIGKILL: msgpack (no pickle), checksummed, written atomically.

A checkpoint file is a msgpack map ``{"magic", "version", "jaxevo_version", "sha256",
"payload"}`` whose payload (``flax.serialization.msgpack_serialize``) holds a pytree's
leaves, free-shaped named arrays (e.g. metrics so far) and a JSON metadata string. Files
are written to a temporary name, fsynced and renamed, so a reader sees either the old or
the new file, never half of one; the SHA-256 of the header fields and the payload is
verified on load, so any flipped byte is detected. Nothing
here executes code: msgpack maps, raw array bytes and JSON only (no pickle).
``save_rotating`` keeps ``latest`` and ``previous``; ``load_latest`` falls back to
``previous`` when ``latest`` is missing or corrupt, and names every file it rejected.

``version`` is the file format: this jaxevo writes ``VERSION`` and reads
``MIN_VERSION .. VERSION``; a file of another format is refused with the jaxevo version
that reads it. Format 1 (the first jaxevo 0.1.0 files) hashed the payload only; format 2
also hashes magic, format and writer version.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import jax
import msgpack
import numpy as np
from flax import serialization

import jaxevo
from jaxevo.types import PyTree

MAGIC = "jaxevo-checkpoint"
VERSION = 2  # checkpoint file format written here
MIN_VERSION = 1  # oldest format this jaxevo still reads
LATEST = "latest.msgpack"
PREVIOUS = "previous.msgpack"
TMP_MARK = ".tmp-"


class CheckpointError(ValueError):
    """A checkpoint is missing, corrupt or does not fit the run (message names the file)."""


class Checkpoint(NamedTuple):
    """A loaded checkpoint: the restored pytree, the named arrays, the metadata."""

    state: PyTree
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]
    path: Path


def _is_key(leaf: Any) -> bool:
    dtype = getattr(leaf, "dtype", None)
    return dtype is not None and jax.dtypes.issubdtype(dtype, jax.dtypes.prng_key)


def _stored_shape_dtype(ref: Any) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype a template leaf (array or ShapeDtypeStruct) is stored with."""
    if _is_key(ref):
        ref = jax.eval_shape(jax.random.key_data, ref)
    dtype = ref.dtype if hasattr(ref, "dtype") else np.asarray(ref).dtype
    shape = ref.shape if hasattr(ref, "shape") else np.shape(ref)
    return tuple(shape), np.dtype(dtype)


def _leaf_to_numpy(leaf: Any) -> np.ndarray:
    if _is_key(leaf):
        leaf = jax.random.key_data(leaf)
    return np.asarray(jax.device_get(leaf))


def fsync_dir(directory: Path) -> None:
    """Flush a directory entry (after a rename) where the OS allows it."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write bytes to ``path`` via a fsynced temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def encode(
    state: PyTree,
    arrays: Mapping[str, np.ndarray] | None = None,
    meta: Mapping | None = None,
) -> bytes:
    """Serialise a pytree, named arrays and metadata into checksummed bytes."""
    leaves = jax.tree_util.tree_leaves(state)
    content = {
        "leaves": {str(i): _leaf_to_numpy(x) for i, x in enumerate(leaves)},
        "arrays": {str(k): np.asarray(v) for k, v in (arrays or {}).items()},
        "meta": json.dumps(dict(meta or {}), sort_keys=True),
    }
    payload = serialization.msgpack_serialize(content)
    return msgpack.packb(
        {
            "magic": MAGIC,
            "version": VERSION,
            "jaxevo_version": jaxevo.__version__,
            "sha256": digest(VERSION, jaxevo.__version__, payload),
            "payload": payload,
        },
        use_bin_type=True,
    )


def digest(version: int, writer: str, payload: bytes) -> str:
    """Hex SHA-256 stored in a checkpoint of format ``version``: of the payload alone
    (format 1) or of magic, format, writer version and payload (format >= 2)."""
    sha = hashlib.sha256()
    if version >= 2:
        sha.update(f"{MAGIC}\0{version}\0{writer}\0".encode())
    sha.update(payload)
    return sha.hexdigest()


def format_message(
    what: str, kind: str, found: Any, writer: Any, low: int, high: int
) -> str | None:
    """The one-line refusal of a file whose format this jaxevo does not read, or None.

    Args:
        what: the file, as named in the message.
        kind: "checkpoint" or "run".
        found: the format number recorded in the file.
        writer: the jaxevo version recorded in the file (or None).
        low, high: the formats this jaxevo reads.
    """
    writer = writer if isinstance(writer, str) and writer else "unknown"
    if isinstance(found, bool) or not isinstance(found, int):
        return f"{what} records no valid {kind} format ({found!r}): it is corrupt"
    if low <= found <= high:
        return None
    head = f"{what} was written by jaxevo {writer} ({kind} format {found}); "
    if found > high:
        return (
            head + f"this jaxevo {jaxevo.__version__} reads {kind} format <= {high}: "
            "upgrade with pip install -U jaxevo"
        )
    pin = f"pip install jaxevo=={writer}" if writer != "unknown" else "an older jaxevo"
    return (
        head + f"this jaxevo {jaxevo.__version__} reads {kind} formats {low}..{high}: "
        f"read it with {pin}"
    )


def decode(data: bytes, template: PyTree, *, name: str = "checkpoint") -> Checkpoint:
    """Verify and restore bytes from ``encode`` onto ``template``'s structure."""
    try:
        outer = msgpack.unpackb(data, raw=False)
    except Exception as err:
        raise CheckpointError(f"{name} is corrupt (not msgpack: {err})") from err
    if not isinstance(outer, dict) or outer.get("magic") != MAGIC:
        raise CheckpointError(f"{name} is not a jaxevo checkpoint")
    refusal = format_message(
        name,
        "checkpoint",
        outer.get("version"),
        outer.get("jaxevo_version"),
        MIN_VERSION,
        VERSION,
    )
    if refusal:
        raise CheckpointError(refusal)
    payload, writer = outer.get("payload"), outer.get("jaxevo_version", "")
    if not isinstance(payload, bytes) or not isinstance(writer, str):
        raise CheckpointError(f"{name} is corrupt (bad header)")
    if digest(outer["version"], writer, payload) != outer.get("sha256"):
        raise CheckpointError(f"{name} is corrupt (checksum mismatch)")
    content = _restore_content(payload, name)
    template_leaves, treedef = jax.tree_util.tree_flatten(template)
    stored = content["leaves"]
    if len(stored) != len(template_leaves):
        raise CheckpointError(
            f"{name} holds {len(stored)} arrays but this run's state has "
            f"{len(template_leaves)}: it was written by another task or strategy"
        )
    leaves = []
    for i, ref in enumerate(template_leaves):
        value = np.asarray(stored[str(i)])
        shape, dtype = _stored_shape_dtype(ref)
        if value.shape != shape or value.dtype != dtype:
            raise CheckpointError(
                f"{name} does not fit this run (array {i}: {value.dtype}{value.shape} "
                f"vs {dtype}{shape}): another task or config wrote it"
            )
        if _is_key(ref):
            impl = jax.random.key_impl(ref) if isinstance(ref, jax.Array) else None
            value = jax.random.wrap_key_data(value, impl=impl)
        leaves.append(value)
    arrays = {k: np.asarray(v) for k, v in content["arrays"].items()}
    return Checkpoint(
        jax.tree_util.tree_unflatten(treedef, leaves),
        arrays,
        content["meta"],
        Path(name),
    )


def _restore_content(payload: bytes, name: str) -> dict[str, Any]:
    """The payload's leaves, arrays and metadata, checked for the expected layout.

    The checksum only proves the bytes are the ones written; this also refuses a
    well-formed file of another layout with a CheckpointError instead of a KeyError.
    """
    try:
        content = serialization.msgpack_restore(payload)
        leaves, arrays = content["leaves"], content["arrays"]
        meta = json.loads(content["meta"])
        ok = (
            isinstance(leaves, dict)
            and set(leaves) == {str(i) for i in range(len(leaves))}
            and isinstance(arrays, dict)
            and isinstance(meta, dict)
            and all(isinstance(v, np.ndarray) for v in leaves.values())
            and all(isinstance(v, np.ndarray) for v in arrays.values())
        )
    except Exception as err:
        raise CheckpointError(
            f"{name} is corrupt (bad payload: {type(err).__name__})"
        ) from err
    if not ok:
        raise CheckpointError(f"{name} is corrupt (bad payload layout)")
    return {"leaves": leaves, "arrays": arrays, "meta": meta}


def save(
    path: str | Path,
    state: PyTree,
    arrays: Mapping[str, np.ndarray] | None = None,
    meta: Mapping | None = None,
) -> None:
    """Write one checkpoint file atomically."""
    write_atomic(path, encode(state, arrays, meta))


def load(path: str | Path, template: PyTree) -> Checkpoint:
    """Read and verify one checkpoint file; CheckpointError names the file."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise CheckpointError(f"cannot read checkpoint {path}: {err.strerror}") from err
    ckpt = decode(data, template, name=str(path))
    return ckpt._replace(path=path)


def save_rotating(
    directory: str | Path,
    state: PyTree,
    arrays: Mapping[str, np.ndarray] | None = None,
    meta: Mapping | None = None,
) -> Path:
    """Write ``latest`` atomically, keeping the one before as ``previous``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    latest, previous = directory / LATEST, directory / PREVIOUS
    tmp = directory / f"{LATEST}{TMP_MARK}{os.getpid()}"
    data = encode(state, arrays, meta)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if latest.exists():
            os.replace(latest, previous)
        os.replace(tmp, latest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(directory)
    return latest


def remove_stale_tmp(directory: str | Path) -> None:
    """Delete temporary files left by a process killed mid-write."""
    for path in Path(directory).glob(f"*{TMP_MARK}*"):
        path.unlink(missing_ok=True)


def load_latest(
    directory: str | Path, template: PyTree, *, warn: Any = None
) -> Checkpoint:
    """Load ``latest``, else ``previous``; CheckpointError naming each file rejected.

    Args:
        directory: the checkpoints folder.
        template: a pytree with the structure, shapes and dtypes of the saved state.
        warn: optional callable given one line when ``latest`` is rejected but
            ``previous`` loads.
    """
    directory = Path(directory)
    problems = []
    for name in (LATEST, PREVIOUS):
        path = directory / name
        if not path.exists():
            problems.append(f"{path} is missing")
            continue
        try:
            ckpt = load(path, template)
        except CheckpointError as err:
            problems.append(str(err))
            continue
        if problems and warn is not None and name == PREVIOUS:
            warn(f"{problems[0]}; resuming from {path}")
        return ckpt
    raise CheckpointError("no usable checkpoint: " + "; ".join(problems))
