"""Checkpoints: msgpack + checksum round trip (typed keys included), atomic rotation,
corruption detected and named, fallback to the previous file."""

import os

import jax
import jax.numpy as jnp
import msgpack
import numpy as np
import pytest

from jaxevo import checkpoint as C


def _state(offset=0.0):
    return {
        "mean": jnp.arange(4, dtype=jnp.float32) + offset,
        "keys": jax.random.split(jax.random.key(7), 3),
        "gen": (jnp.int32(5), jnp.zeros((2, 2), jnp.uint8)),
    }


def _equal(a, b):
    a = jax.tree_util.tree_map(
        lambda x: jax.random.key_data(x) if C._is_key(x) else x, a
    )
    b = jax.tree_util.tree_map(
        lambda x: jax.random.key_data(x) if C._is_key(x) else x, b
    )
    return all(
        np.array_equal(x, y)
        for x, y in zip(
            jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True
        )
    )


def test_round_trip_with_typed_keys_arrays_and_meta(tmp_path):
    state = _state()
    arrays = {"best": np.linspace(0, 1, 6, dtype=np.float32).reshape(3, 2)}
    C.save(tmp_path / "c.msgpack", state, arrays, {"generation": 12})
    for template in (state, jax.eval_shape(lambda: state)):
        ckpt = C.load(tmp_path / "c.msgpack", template)
        assert _equal(ckpt.state, state)
        assert C._is_key(ckpt.state["keys"])
        np.testing.assert_array_equal(ckpt.arrays["best"], arrays["best"])
        assert ckpt.meta == {"generation": 12}
    assert [p.name for p in tmp_path.iterdir()] == ["c.msgpack"]  # no temp left


def test_file_is_plain_msgpack_with_checksum(tmp_path):
    C.save(tmp_path / "c.msgpack", _state())
    outer = msgpack.unpackb((tmp_path / "c.msgpack").read_bytes(), raw=False)
    assert outer["magic"] == C.MAGIC and len(outer["sha256"]) == 64


def test_corruption_is_detected_and_named(tmp_path):
    path = tmp_path / "c.msgpack"
    C.save(path, _state())
    data = bytearray(path.read_bytes())
    data[-3] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(
        C.CheckpointError, match=f"{path} is corrupt .checksum mismatch."
    ):
        C.load(path, _state())
    path.write_bytes(b"\x00garbage")
    with pytest.raises(C.CheckpointError, match=f"{path} is"):
        C.load(path, _state())


def test_mismatched_template_is_refused(tmp_path):
    C.save(tmp_path / "c.msgpack", _state())
    other = dict(_state(), mean=jnp.zeros(5))
    with pytest.raises(C.CheckpointError, match="does not fit this run"):
        C.load(tmp_path / "c.msgpack", other)
    with pytest.raises(C.CheckpointError, match="holds 4 arrays"):
        C.load(tmp_path / "c.msgpack", {"a": jnp.zeros(1)})


def test_rotation_keeps_previous_and_falls_back(tmp_path):
    warnings = []
    C.save_rotating(tmp_path, _state(0.0), meta={"g": 1})
    C.save_rotating(tmp_path, _state(1.0), meta={"g": 2})
    assert sorted(p.name for p in tmp_path.iterdir()) == [C.LATEST, C.PREVIOUS]
    assert C.load_latest(tmp_path, _state()).meta == {"g": 2}
    latest = tmp_path / C.LATEST
    latest.write_bytes(latest.read_bytes()[:-10])  # torn write of the newest
    ckpt = C.load_latest(tmp_path, _state(), warn=warnings.append)
    assert ckpt.meta == {"g": 1} and ckpt.path == tmp_path / C.PREVIOUS
    assert len(warnings) == 1 and str(latest) in warnings[0]
    os.remove(latest)  # killed between the two renames: previous still loads
    assert C.load_latest(tmp_path, _state()).meta == {"g": 1}
    (tmp_path / C.PREVIOUS).write_bytes(b"x")
    with pytest.raises(
        C.CheckpointError, match="no usable checkpoint.*previous.msgpack"
    ):
        C.load_latest(tmp_path, _state())


def test_remove_stale_tmp(tmp_path):
    (tmp_path / f"{C.LATEST}{C.TMP_MARK}123").write_bytes(b"half")
    C.save_rotating(tmp_path, _state())
    C.remove_stale_tmp(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == [C.LATEST]
