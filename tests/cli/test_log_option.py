"""``jaxevo run --log``: TensorBoard events beside metrics.csv; bad names exit 2."""

import pytest

from jaxevo.cli import main


def test_log_tensorboard_writes_one_scalar_per_generation_and_metric(tmp_path):
    pytest.importorskip("tensorboardX")
    out = tmp_path / "run"
    args = ["run", "toy-reach", "--generations", "4", "--chunk", "2", "--pop", "8"]
    assert (
        main([*args, "--out", str(out), "--log", "tensorboard", "--no-progress"]) == 0
    )
    events = list((out / "tensorboard").glob("events.out.tfevents.*"))
    assert len(events) == 1
    data = events[0].read_bytes()
    # TFRecord payloads carry the scalar tags verbatim: every generation logged "best".
    assert data.count(b"best") >= 4


def test_log_unknown_name_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "toy-reach", "--out", str(out), "--log", "tensorbored"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "choose from tensorboard, wandb" in err[0]
    assert not out.exists()
