"""Files: every flipped byte of a checkpoint is detected and the file named; an older
checkpoint format still loads, a newer one or an older run format names the jaxevo that
reads it; nothing jaxevo loads runs code (no unpickling anywhere in resume / show /
replay, object arrays and foreign payloads refused); leftovers of a killed start are
ignored and cleaned."""

import hashlib
import io
import json
import pickle
import shutil

import jax.numpy as jnp
import msgpack
import numpy as np
import pytest
from flax import serialization

import jaxevo
from jaxevo import checkpoint as C
from jaxevo.cli import main
from jaxevo.runner import evolve, load_config, resume, rundir
from jaxevo.runner.config import CONFIG_FORMAT, RunConfig
from jaxevo.runner.inspect import replay, table

KW = dict(pop_size=8, seeds=2, strategy="snes", generations=4, chunk=2)


def _state():
    return {"mean": jnp.arange(6, dtype=jnp.float32), "n": jnp.int32(3)}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("files") / "run"
    evolve("toy-reach", out=out, **KW)
    return out


def _copy(run_dir, tmp_path, name="copy"):
    return shutil.copytree(run_dir, tmp_path / name)


def test_every_flipped_byte_of_a_checkpoint_is_detected_and_named(tmp_path):
    path = tmp_path / "c.msgpack"
    C.save(path, _state(), {"best": np.ones((2, 1, 1), np.float32)}, {"g": 1})
    good = path.read_bytes()
    rng = np.random.default_rng(0)
    positions = sorted(
        set(rng.integers(0, len(good), 200).tolist()) | {0, len(good) - 1}
    )
    for pos in positions:
        data = bytearray(good)
        data[pos] ^= 1 << int(rng.integers(0, 8))
        path.write_bytes(bytes(data))
        with pytest.raises(C.CheckpointError) as info:
            C.load(path, _state())
        assert str(path) in str(info.value) and "\n" not in str(info.value)
    path.write_bytes(good[: len(good) // 2])
    with pytest.raises(C.CheckpointError, match=f"{path} is corrupt"):
        C.load(path, _state())


def _format1_bytes(state, meta):
    """A checkpoint as jaxevo 0.1.0 first wrote it (payload-only hash)."""
    content = {
        "leaves": {"0": np.arange(6, dtype=np.float32), "1": np.asarray(3, np.int32)},
        "arrays": {},
        "meta": json.dumps(meta),
    }
    payload = serialization.msgpack_serialize(content)
    return msgpack.packb(
        {
            "magic": C.MAGIC,
            "version": 1,
            "sha256": hashlib.sha256(payload).hexdigest(),
            "payload": payload,
        },
        use_bin_type=True,
    )


def test_an_older_checkpoint_format_loads_and_a_newer_one_names_the_upgrade(tmp_path):
    path = tmp_path / "old.msgpack"
    path.write_bytes(_format1_bytes(_state(), {"generation": 7}))
    ckpt = C.load(path, _state())
    assert ckpt.meta == {"generation": 7}
    np.testing.assert_array_equal(ckpt.state["mean"], np.arange(6))
    outer = msgpack.unpackb(C.encode(_state()), raw=False)
    assert outer["version"] == C.VERSION == 2
    assert outer["jaxevo_version"] == jaxevo.__version__
    for version, writer, pattern in [
        (3, "0.9.1", r"written by jaxevo 0.9.1 \(checkpoint format 3\); this jaxevo "
         r"0.1.0 reads checkpoint format <= 2: upgrade with pip install -U jaxevo"),
        (0, "0.0.5", r"\(checkpoint format 0\).*formats 1..2: read it with pip install "
         r"jaxevo==0.0.5"),
        ("2", "0.1.0", r"records no valid checkpoint format \('2'\)"),
    ]:  # fmt: skip
        outer["version"], outer["jaxevo_version"] = version, writer
        path.write_bytes(msgpack.packb(outer, use_bin_type=True))
        with pytest.raises(C.CheckpointError, match=pattern):
            C.load(path, _state())


def test_a_well_formed_checkpoint_of_another_layout_is_refused(tmp_path):
    path = tmp_path / "c.msgpack"
    for content, pattern in [
        ({"leaves": {"a": np.zeros(1)}, "arrays": {}, "meta": "{}"}, "layout"),
        ({"leaves": {}, "arrays": {}, "meta": "[]"}, "layout"),
        ({"leaves": {}, "arrays": {}}, "bad payload: KeyError"),
        ({"leaves": {}, "arrays": {}, "meta": "{nope"}, "bad payload: JSONDecodeError"),
    ]:
        payload = serialization.msgpack_serialize(content)
        outer = {"magic": C.MAGIC, "version": 2, "jaxevo_version": "0.1.0",
                 "sha256": C.digest(2, "0.1.0", payload), "payload": payload}  # fmt: skip
        path.write_bytes(msgpack.packb(outer, use_bin_type=True))
        with pytest.raises(C.CheckpointError, match=pattern):
            C.load(path, {})


def test_a_checkpoint_with_bad_metadata_is_named_not_a_traceback(tmp_path, run_dir):
    copy = _copy(run_dir, tmp_path)
    latest = copy / rundir.CHECKPOINTS / C.LATEST
    outer = msgpack.unpackb(latest.read_bytes(), raw=False)
    content = serialization.msgpack_restore(outer["payload"])
    for meta_change, pattern in [
        ({"generation": "four"}, "bad generation"),
        ({"generation": 3}, r"metrics 'best' have shape \(4, 1, 2\), expected \(3, 1, 2\)"),
    ]:  # fmt: skip
        meta = {**json.loads(content["meta"]), **meta_change}
        payload = serialization.msgpack_serialize({**content, "meta": json.dumps(meta)})
        sha = C.digest(outer["version"], outer["jaxevo_version"], payload)
        C.write_atomic(
            latest,
            msgpack.packb(
                {**outer, "payload": payload, "sha256": sha}, use_bin_type=True
            ),
        )
        (copy / rundir.CHECKPOINTS / C.PREVIOUS).unlink(missing_ok=True)
        with pytest.raises(C.CheckpointError, match=pattern):
            resume(copy, generations=6)


def test_run_format_newer_and_older_name_the_jaxevo_that_reads_them(tmp_path, run_dir):
    data = json.loads((run_dir / rundir.CONFIG).read_text())
    assert data["format"] == CONFIG_FORMAT == 1
    for fmt, writer, pattern in [
        (2, "0.4.0", r"written by jaxevo 0.4.0 \(run format 2\); this jaxevo 0.1.0 "
         r"reads run format <= 1: upgrade with pip install -U jaxevo"),
        (0, "0.0.3", r"\(run format 0\); this jaxevo 0.1.0 reads run formats 1..1: "
         r"read it with pip install jaxevo==0.0.3"),
        (None, None, r"records no valid run format \(None\): it is corrupt"),
    ]:  # fmt: skip
        with pytest.raises(ValueError, match=pattern):
            RunConfig.from_json({**data, "format": fmt, "jaxevo_version": writer})


def test_a_config_without_optional_fields_still_loads(tmp_path, run_dir):
    copy = _copy(run_dir, tmp_path)
    data = json.loads((copy / rundir.CONFIG).read_text())
    del data["devices"]
    (copy / rundir.CONFIG).write_text(json.dumps(data))
    assert load_config(copy).devices is None
    result = resume(copy, generations=6)
    assert result.metrics["best"].shape == (6, 1, 2)


class _Bomb:
    """Unpickling this writes a file: proof that a loader executed foreign code."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_no_loader_unpickles_or_runs_code(tmp_path, run_dir, monkeypatch, capsys):
    calls = []

    def refuse(*args, **kwargs):
        calls.append(args)
        raise AssertionError("pickle used")

    class Refusing(pickle.Unpickler):
        def __init__(self, *args, **kwargs):
            refuse()

    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(pickle, "Unpickler", Refusing)
    copy = _copy(run_dir, tmp_path)
    assert resume(copy, generations=6).metrics["best"].shape == (6, 1, 2)
    assert "6/6 generations" in table(copy)
    replay(copy, tmp_path / "r.png")
    assert main(["show", str(copy)]) == 0
    assert calls == []
    capsys.readouterr()

    # an object array (a pickle inside the npz) is refused, its code never runs
    marker = tmp_path / "pwned"
    buffer = io.BytesIO()
    bomb = np.empty(1, object)
    bomb[0] = _Bomb(marker)
    monkeypatch.undo()
    np.savez(buffer, genomes=bomb, fitness=np.zeros((1, 2)), seeds=np.arange(2))
    (copy / rundir.BEST).write_bytes(buffer.getvalue())
    with pytest.raises(ValueError, match="best_genomes.npz is corrupt .*pickle"):
        rundir.read_best(copy / rundir.BEST)
    # a checkpoint leaf claiming dtype object is refused too
    ext = msgpack.ExtType(
        1, msgpack.packb(((1,), b"object", pickle.dumps(_Bomb(marker))))
    )
    payload = msgpack.packb(
        {"leaves": {"0": ext}, "arrays": {}, "meta": "{}"}, use_bin_type=True
    )
    outer = {"magic": C.MAGIC, "version": 2, "jaxevo_version": "0.1.0",
             "sha256": C.digest(2, "0.1.0", payload), "payload": payload}  # fmt: skip
    with pytest.raises(C.CheckpointError, match="bad payload"):
        C.decode(msgpack.packb(outer, use_bin_type=True), {"x": jnp.zeros(1)})
    assert not marker.exists()


def test_leftovers_of_a_killed_start_are_ignored_then_removed(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / rundir.LOCK).write_text("")
    (out / f"{rundir.CONFIG}{C.TMP_MARK}123").write_text('{"half')
    evolve("toy-reach", out=out, **KW)
    assert not list(out.rglob(f"*{C.TMP_MARK}*"))
    assert load_config(out).generations == 4
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="already holds files"):
        evolve("toy-reach", out=busy, **KW)
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]


def test_resume_removes_stale_temporary_files(tmp_path, run_dir):
    copy = _copy(run_dir, tmp_path)
    stale = [
        copy / f"{rundir.METRICS}{C.TMP_MARK}9",
        copy / rundir.CHECKPOINTS / f"{C.LATEST}{C.TMP_MARK}9",
        copy / rundir.PLOTS / f"fitness.png{C.TMP_MARK}9",
    ]
    for path in stale:
        path.write_bytes(b"half")
    resume(copy)
    assert not any(path.exists() for path in stale)
