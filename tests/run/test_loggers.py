"""TensorBoard and Weights & Biases loggers (optional extras, no network needed).

TensorBoard: the event file is read back by parsing its TFRecord framing (8-byte
length, 4-byte CRC, payload, 4-byte CRC) and tensorboardX's ``Event`` protobuf. W&B: a
fake ``wandb`` module in ``sys.modules`` records every call.
"""

import struct
import sys
import types

import numpy as np
import pytest

from jaxevo.runner import loggers


def _events(log_dir):
    from tensorboardX.proto import event_pb2

    files = sorted(log_dir.glob("events.out.tfevents.*"))
    assert len(files) == 1
    data = files[0].read_bytes()
    out, pos = [], 0
    while pos < len(data):
        (length,) = struct.unpack("<Q", data[pos : pos + 8])
        payload = data[pos + 12 : pos + 12 + length]
        out.append(event_pb2.Event.FromString(payload))
        pos += 12 + length + 4
    return out


def test_tensorboard_event_file_holds_the_scalars(tmp_path):
    (logger,) = loggers.make_loggers(
        ["tensorboard"], tmp_path, {"task": "toy", "pop": 8}
    )
    logger.log(0, {"best": 1.5, "mean": np.float32(0.25)})
    logger.log(1, {"best": 2.0, "mean": float("nan")})
    logger.close()
    scalars = [
        (e.step, v.tag, v.simple_value)
        for e in _events(tmp_path / "tensorboard")
        for v in e.summary.value
        if v.HasField("simple_value")
    ]
    assert scalars[:3] == [(0, "best", 1.5), (0, "mean", 0.25), (1, "best", 2.0)]
    assert scalars[3][:2] == (1, "mean") and np.isnan(scalars[3][2])
    texts = [v.tag for e in _events(tmp_path / "tensorboard") for v in e.summary.value]
    assert any("config" in t for t in texts)


class _FakeRun:
    def __init__(self, calls):
        self.calls = calls

    def log(self, metrics, step):
        self.calls.append(("log", dict(metrics), step))

    def finish(self):
        self.calls.append(("finish",))


@pytest.fixture
def fake_wandb(monkeypatch):
    calls = []
    module = types.ModuleType("wandb")

    def init(**kwargs):
        calls.append(("init", kwargs))
        return _FakeRun(calls)

    module.init = init
    monkeypatch.setitem(sys.modules, "wandb", module)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    return calls


def test_wandb_logger_calls(tmp_path, fake_wandb):
    config = {"task": "toy", "wandb_project": "proj"}
    (logger,) = loggers.make_loggers("wandb", tmp_path / "run1", config)
    logger.log(3, {"best": np.float64(2.5)})
    logger.close()
    kind, kwargs = fake_wandb[0]
    assert kind == "init"
    assert kwargs["mode"] == "offline" and kwargs["project"] == "proj"
    assert kwargs["config"] == config and kwargs["name"] == "run1"
    assert fake_wandb[1:] == [("log", {"best": 2.5}, 3), ("finish",)]


def test_wandb_mode_from_config_and_environment(tmp_path, fake_wandb, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "disabled")
    loggers.make_loggers(["wandb"], tmp_path, {})[0].close()
    assert fake_wandb[0][1]["mode"] == "disabled"
    loggers.make_loggers(["wandb"], tmp_path, {"wandb_mode": "online"})
    assert fake_wandb[2][1]["mode"] == "online"
    with pytest.raises(ValueError, match="offline, online, disabled"):
        loggers.make_loggers(["wandb"], tmp_path, {"wandb_mode": "cloud"})


def test_bad_names_and_missing_packages(tmp_path, monkeypatch):
    assert loggers.make_loggers([], tmp_path, {}) == []
    with pytest.raises(ValueError, match="choose from tensorboard, wandb"):
        loggers.make_loggers(["csv"], tmp_path, {})
    with pytest.raises(ValueError, match="repeat"):
        loggers.make_loggers(["wandb", "wandb"], tmp_path, {})
    monkeypatch.setitem(sys.modules, "wandb", None)
    with pytest.raises(ValueError, match=r"pip install jaxevo\[wandb\]"):
        loggers.make_loggers(["wandb"], tmp_path, {})
    monkeypatch.setitem(sys.modules, "tensorboardX", None)
    with pytest.raises(ValueError, match=r"pip install jaxevo\[tensorboard\]"):
        loggers.make_loggers(["tensorboard"], tmp_path, {})


def test_chunk_scalars_and_callback(tmp_path, fake_wandb):
    metrics = {
        "best_so_far": np.array(
            [[[1.0, 3.0], [2.0, np.nan]], [[4.0, 5.0], [6.0, 7.0]]]
        ),
        "mean": np.zeros((2, 2, 2)),
    }
    rows = loggers.chunk_scalars(metrics, 10)
    assert [g for g, _ in rows] == [10, 11]
    assert rows[0][1]["best_so_far/point0"] == 2.0
    assert rows[0][1]["best_so_far_max/point0"] == 3.0
    assert rows[0][1]["best_so_far/point1"] == 2.0  # NaN replications left out
    callback = loggers.LoggerCallback(loggers.make_loggers(["wandb"], tmp_path, {}))
    callback(types.SimpleNamespace(generation=12, metrics=metrics))
    callback.close()
    logged = [c for c in fake_wandb if c[0] == "log"]
    assert [c[2] for c in logged] == [10, 11]
    assert fake_wandb[-1] == ("finish",)
