"""The jaxevo command line: list / run / resume / replay / show, and every bad input
giving ONE line on stderr, exit code 2, no traceback, nothing on disk changed."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from jaxevo import checkpoint
from jaxevo.cli import main
from jaxevo.runner import make_config, rundir
from jaxevo.tasks import names
from tests.cli_checks import expect_error, snapshot

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--pop", "8", "--seeds", "2", "--strategy", "snes", "--chunk", "4",
         "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 4-generation run with a 2-value sweep and 2 seeds."""
    out = tmp_path_factory.mktemp("cli") / "run"
    rc = main(
        ["run", "toy-reach", "--generations", "4", "--sweep", "env.speed=0.1,0.2",
         "--out", str(out), *SMALL]
    )  # fmt: skip
    assert rc == 0
    return out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _expect_error(capsys, argv, pattern):
    expect_error(capsys, argv, pattern, stdout_empty=True)


RUN_ERRORS = [
    (["run", "nope"], r"unknown task 'nope'; valid tasks: .*toy-reach"),
    (["run", "toy-reach", "--set", "task.nope=1"],
     r"unknown key 'task.nope'; valid keys: env.target, env.speed, env.start_range, task.effort_weight"),
    (["run", "toy-reach", "--set", "env.speed=fast"],
     r"env.speed expects a float, got 'fast'"),
    (["run", "toy-reach", "--set", "env.speed=-1"], r"speed must be > 0"),
    (["run", "toy-reach", "--set", "strategy.sigma_init=-1"], r"sigma_init.*outside"),
    (["run", "toy-reach", "--set", "strategy.nope=1"], r"not a tunable parameter"),
    (["run", "toy-reach", "--set", "speed"], r"expected key=value"),
    (["run", "toy-reach", "--set", "speed=1"], r"must start with one of task\."),
    (["run", "toy-reach", "--set", "env.speed=1", "--set", "env.speed=2"],
     r"given twice"),
    (["run", "toy-reach", "--sweep", "pop=8,16"], r"'pop' is static.*--pop"),
    (["run", "toy-reach", "--sweep", "env.speed=0.1,0.1"], r"repeats a value"),
    (["run", "toy-reach", "--sweep", "env.speed=1", "--set", "env.speed=2"],
     r"both set and swept"),
    (["run", "toy-reach", "--generations", "0"], r"generations must be >= 1, got 0"),
    (["run", "toy-reach", "--generations", "ten"], r"invalid int value: 'ten'"),
    (["run", "toy-reach", "--pop", "1"], r"pop must be >= 2, got 1"),
    (["run", "toy-reach", "--seeds", "0"], r"seeds must be >= 1"),
    (["run", "toy-reach", "--seed", "-1"], r"seed must be in \[0, 2147483647\]"),
    (["run", "toy-reach", "--chunk", "0"], r"chunk must be >= 1"),
    (["run", "toy-reach", "--devices", "3"], r"only 1 local device"),
    (["run", "toy-reach", "--strategy", "nope"], r"unknown strategy 'nope'; valid: .*snes"),
    (["run", "toy-bits", "--strategy", "snes"], r"evolves real genomes but task 'toy-bits'"),
    (["run", "toy-reach", "--pop", "7", "--strategy", "openes"], r"even pop_size"),
    (["run", "missing_task.py"], r"does not exist or is not a .py file"),
    (["run"], r"run needs TASK"),
    ([], r"give a command: list, run, replay or show"),
    (["frobnicate"], r"invalid choice: 'frobnicate'"),
    (["run", "toy-reach", "--bogus"], r"unrecognized arguments: --bogus"),
]  # fmt: skip


@pytest.mark.parametrize("argv, pattern", RUN_ERRORS)
def test_run_bad_input(capsys, tmp_path, argv, pattern):
    out = tmp_path / "out"
    _expect_error(
        capsys, [*argv, *(["--out", out] if argv[:1] == ["run"] else [])], pattern
    )
    assert not out.exists()


def test_bad_task_file(capsys, tmp_path):
    path = tmp_path / "broken.py"
    path.write_text("def f(:\n")
    _expect_error(
        capsys, ["run", path, "--out", tmp_path / "o"], r"failed to import: SyntaxError"
    )


def test_existing_runs_and_files_are_never_touched(capsys, tmp_path, finished):
    before = snapshot(finished)
    afile = tmp_path / "file.txt"
    afile.write_text("keep")
    other = tmp_path / "other"
    cases = [
        (["run", "toy-reach", "--out", finished], r"already holds a run; use --resume"),
        (["run", "toy-reach", "--out", afile], r"exists and is not a directory"),
        (["run", "--resume", finished, "--pop", "16"],
         r"--pop cannot change when resuming"),
        (["run", "--resume", finished, "--set", "env.speed=1", "--quick"],
         r"--set, --quick cannot change when resuming"),
        (["run", "--resume", finished, "--generations", "2"],
         r"already has 4 generations; --generations must be >= 4"),
        (["run", "toy-bits", "--resume", finished], r"does not match the run's task"),
        (["run", "--resume", finished, "--out", other], r"either --out"),
        (["replay", finished, "--out", tmp_path / "x.jpg"], r"must end in .png or .gif"),
        (["replay", finished], r"the following arguments are required: --out"),
        (["replay", finished, "--replication", "5", "--out", tmp_path / "r.png"],
         r"--replication 5 is out of range; valid: 0..1"),
        (["replay", finished, "--sweep-point", "2", "--out", tmp_path / "r.png"],
         r"--sweep-point 2 is out of range; valid: 0..1"),
        (["replay", finished, "--set", "strategy.sigma_init=1", "--out", tmp_path / "r.png"],
         r"replay changes only task\./env\. keys"),
        (["replay", finished, "--set", "env.nope=1", "--out", tmp_path / "r.png"],
         r"unknown key 'env.nope'"),
        (["replay", finished, "--out", tmp_path / "no" / "r.png"], r"does not exist"),
    ]  # fmt: skip
    for argv, pattern in cases:
        _expect_error(capsys, argv, pattern)
    assert snapshot(finished) == before
    assert afile.read_text() == "keep" and not other.exists()
    assert not (tmp_path / "r.png").exists()


def test_missing_and_corrupt_run_directories(capsys, tmp_path, finished):
    empty = tmp_path / "empty"
    empty.mkdir()
    for command in (["show"], ["run", "--resume"], ["replay"]):
        extra = ["--out", tmp_path / "r.png"] if command == ["replay"] else []
        _expect_error(
            capsys, [*command, tmp_path / "missing", *extra], r"does not exist"
        )
        _expect_error(capsys, [*command, empty, *extra], r"not a jaxevo run directory")

    bad_config = _copy(finished, tmp_path / "bad_config")
    (bad_config / rundir.CONFIG).write_text("{not json")
    _expect_error(capsys, ["show", bad_config], r"config.json is corrupt")
    (bad_config / rundir.CONFIG).write_text('{"format": 99, "jaxevo_version": "9.0"}')
    _expect_error(
        capsys,
        ["run", "--resume", bad_config],
        r"written by jaxevo 9.0 \(run format 99\).*pip install -U jaxevo",
    )

    bad_ckpt = _copy(finished, tmp_path / "bad_ckpt")
    latest = bad_ckpt / rundir.CHECKPOINTS / checkpoint.LATEST
    latest.write_bytes(latest.read_bytes()[:-5])  # a 1-chunk run has no previous
    before = snapshot(bad_ckpt)
    _expect_error(
        capsys, ["run", "--resume", bad_ckpt, "--generations", "8"],
        r"no usable checkpoint: .*latest.msgpack is corrupt.*previous.msgpack is missing",
    )  # fmt: skip
    assert snapshot(bad_ckpt) == before

    bad_npz = _copy(finished, tmp_path / "bad_npz")
    (bad_npz / rundir.BEST).write_bytes(b"PK\x03\x04junk")
    _expect_error(
        capsys,
        ["replay", bad_npz, "--out", tmp_path / "r.png"],
        r"best_genomes.npz is corrupt",
    )

    bad_csv = _copy(finished, tmp_path / "bad_csv")
    (bad_csv / rundir.METRICS).write_text("hello\n")
    _expect_error(capsys, ["show", bad_csv], r"metrics.csv is corrupt")


def test_list_shows_one_task_per_line(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split()[0] for line in lines] == names()
    reach = next(line for line in lines if line.startswith("toy-reach "))
    assert "tanh net drives a point" in reach


def test_show_prints_a_table(capsys, finished):
    assert main(["show", str(finished)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "task toy-reach" in out[0] and "4/4 generations (finished)" in out[0]
    assert out[1].split()[:2] == ["point", "env.speed"]
    assert [row.split()[:2] for row in out[2:]] == [["0", "0.1"], ["1", "0.2"]]


@pytest.mark.parametrize("suffix", [".png", ".gif"])
def test_replay_writes_a_valid_picture(capsys, tmp_path, finished, suffix):
    out = tmp_path / f"replay{suffix}"
    argv = ["replay", str(finished), "--replication", "1", "--sweep-point", "1",
            "--set", "env.speed=0.3", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    magic = {".png": b"\x89PNG\r\n\x1a\n", ".gif": b"GIF89a"}[suffix]
    assert out.read_bytes()[: len(magic)] == magic
    with Image.open(out) as image:
        assert image.format == suffix[1:].upper()
        if suffix == ".gif":
            assert image.n_frames > 1


def test_resume_extends_a_run(capsys, tmp_path, finished):
    run = _copy(finished, tmp_path / "run")
    assert (
        main(["run", "--resume", str(run), "--generations", "6", "--no-progress"]) == 0
    )
    assert "6/6 generations (finished)" in capsys.readouterr().out
    _, metrics = rundir.read_metrics(run / rundir.METRICS)
    assert metrics["best"].shape == (6, 2, 2)
    _, first = rundir.read_metrics(finished / rundir.METRICS)
    assert np.array_equal(metrics["best"][:4], first["best"])


TASK_FILE = """
import dataclasses
import jax.numpy as jnp
from jaxevo.tasks import EvalResult, Task

@dataclasses.dataclass(frozen=True)
class Bowl(Task):
    name = "bowl"
    description = "fitness = -|x - target|^2"
    strategy = "snes"

    @property
    def genome_size(self):
        return 3

    def default_params(self):
        return {"target": jnp.float32(0.5)}

    def evaluate(self, key, genome, params):
        f = -jnp.sum((genome - params["target"]) ** 2)
        return EvalResult(f, {"bowl": f}, jnp.float32(3.0))

TASK = Bowl()
"""


def test_run_a_task_file_and_resume_it(capsys, tmp_path):
    path = tmp_path / "bowl.py"
    path.write_text(TASK_FILE)
    out = tmp_path / "run"
    assert main(["run", str(path), "--generations", "3", "--set", "task.target=1",
                 "--out", str(out), "--pop", "6", "--no-progress"]) == 0  # fmt: skip
    assert "task " + str(path.resolve()) in capsys.readouterr().out
    assert (
        main(["run", "--resume", str(out), "--generations", "5", "--no-progress"]) == 0
    )
    _, metrics = rundir.read_metrics(out / rundir.METRICS)
    assert metrics["term_bowl"].shape == (5, 1, 1)
    capsys.readouterr()
    _expect_error(
        capsys,
        ["replay", out, "--out", tmp_path / "r.png"],
        r"cannot replay: .*no rollout",
    )


def test_quick_uses_the_tasks_quick_sizes():
    config = make_config("toy-reach", quick=True)
    assert (config.generations, config.pop_size, len(config.seeds)) == (20, 16, 2)
    assert config.quick and make_config("toy-reach").generations == 60


def test_subprocess_error_is_one_line_without_traceback(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env.update(PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-m", "jaxevo", "run", "nope", "--out", str(tmp_path / "o")],
        env=env, cwd=tmp_path, capture_output=True, timeout=120,
    )  # fmt: skip
    err = proc.stderr.decode()
    assert proc.returncode == 2
    assert err.count("\n") == 1 and err.startswith("jaxevo: error: unknown task 'nope'")
    assert proc.stdout == b"" and not (tmp_path / "o").exists()
