"""What a new user hits: their own mistakes (a task file that raises, an unavailable
backend, bad XLA_FLAGS, a multi-process join that never completes) are one line and
exit code 2, never "internal error"; no command silently changes data; task files run
from any folder and survive in the run directory; parameters are listed and settable
element by element; the README's and docs/TASKS.md's commands work."""

import errno
import importlib
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from jaxevo import __version__
from jaxevo.cli import build_parser
from jaxevo.cli import main as cli_main
from jaxevo.runner import make_config, resolve, rundir
from tests.cli_checks import expect_error, snapshot

evolve_module = importlib.import_module("jaxevo.runner.evolve")

ROOT = Path(__file__).resolve().parents[2]
TINY = ["--generations", "2", "--pop", "4", "--seeds", "1", "--chunk", "2",
        "--no-progress"]  # fmt: skip


def main(argv) -> int:
    return cli_main([str(a) for a in argv])


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS",)}
    env.update({"PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu", **extra})
    return env


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.slow
def test_environment_mistakes_are_one_line_and_exit_2(tmp_path):
    """Subprocesses (JAX starts once per process), run concurrently."""
    run = ["run", "toy-reach", "--out", str(tmp_path / "o")]

    def join(process_id):  # a port of its own: the two cases must not meet
        return ["--coordinator", f"127.0.0.1:{_free_port()}", "--num-processes", "2",
                "--process-id", str(process_id)]  # fmt: skip

    cases = {
        "cuda": (["list"], {"JAX_PLATFORMS": "cuda"},
                 r"JAX_PLATFORMS=cuda cannot start on this machine.*JAX_PLATFORMS=cpu"),
        "bogus": (["list"], {"JAX_PLATFORMS": "bogus"},
                  r"JAX_PLATFORMS=bogus cannot start.*Unable to initialize backend 'bogus'"),
        "flags": (["list"], {"XLA_FLAGS": "--xla_bogus_flag=1"},
                  r"XLA_FLAGS='--xla_bogus_flag=1' is not valid \(Unknown flag in "
                  r"XLA_FLAGS: --xla_bogus_flag=1\); fix the flag or unset XLA_FLAGS"),
        "worker": ([*run, *join(1), "--distributed-timeout", "2"], {},
                   r"process 1 of 2 found no complete run through coordinator "
                   r"127.0.0.1:\d+ within 2 s: .*--distributed-timeout SECONDS / "
                   r"JAXEVO_DISTRIBUTED_TIMEOUT"),
        "primary": ([*run, *join(0)],
                    {"JAXEVO_DISTRIBUTED_TIMEOUT": "2"},
                    r"process 0 of 2 found no complete run .* within 2 s"),
    }  # fmt: skip
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-m", "jaxevo", *argv],
            env=_env(**extra),
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, (argv, extra, _) in cases.items()
    }
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=240)
        lines = err.strip().splitlines()
        assert proc.returncode == 2, (name, err)
        if name in ("worker", "primary"):  # the waiting line, then the error
            assert len(lines) == 2, (name, err)
            assert re.match(r"jaxevo: waiting up to 2 s for 2 process\(es\)", lines[0])
        else:
            assert len(lines) == 1, (name, err)
        assert lines[-1].startswith("jaxevo: error: "), (name, err)
        assert re.search(cases[name][2], lines[-1]), (name, lines[-1])
        assert "internal error" not in err and "Traceback" not in err
        assert out == ""
    assert not (tmp_path / "o").exists()


def test_an_unresolvable_coordinator_is_one_line_before_any_wait(capsys, tmp_path):
    expect_error(
        capsys,
        ["run", "toy-reach", "--out", tmp_path / "o", "--coordinator", "nohost.invalid:1",
         "--num-processes", "2", "--process-id", "0"],
        r"--coordinator nohost.invalid:1: host 'nohost.invalid' does not resolve .*; "
        r"give process 0's address as HOST:PORT",
        stdout_empty=True,
    )  # fmt: skip
    assert not (tmp_path / "o").exists()


TASK_TEMPLATE = """
import dataclasses
import jax.numpy as jnp
from jaxevo.tasks import EvalResult, Task
import helper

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
        f = helper.score(genome, params["target"])
        return EvalResult(f, {"bowl": f}, jnp.float32(3.0))

    def rollout(self, key, genome, params):
        return {"pose": jnp.stack([genome[:2]] * 4)}

TASK = Bowl()
"""
HELPER_OK = "def score(g, t):\n    return -((g - t) ** 2).sum()\n"
HELPER_BAD = "def score(g, t):\n    return g.no_such_attribute\n"


def _task_folder(path: Path, helper: str) -> Path:
    path.mkdir()
    (path / "bowl.py").write_text(TASK_TEMPLATE)
    (path / "helper.py").write_text(helper)
    (path / "tasks.py").write_text("raise RuntimeError('the user tasks.py ran')\n")
    return path / "bowl.py"


def test_a_raising_task_file_from_a_folder_with_tasks_py_is_the_users_error(tmp_path):
    """``python -m jaxevo`` puts the working folder (holding a tasks.py) first on the
    path; the task file's sibling helper imports, its exception is named, rc 2."""
    task = _task_folder(tmp_path / "work", HELPER_BAD)
    proc = subprocess.run(
        [sys.executable, "-m", "jaxevo", "run", "bowl.py", "--out", "o", *TINY],
        env=_env(), cwd=task.parent, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert re.fullmatch(
        r"jaxevo: error: the task file raised AttributeError in score \(\S+helper.py:2\)"
        r": .*no_such_attribute.*; fix the task \(JAXEVO_DEBUG=1 shows the traceback\)",
        proc.stderr.strip(),
    ), proc.stderr
    assert not (task.parent / "o").exists()


def test_a_task_file_is_kept_in_the_run_directory(capsys, tmp_path):
    task = _task_folder(tmp_path / "work", HELPER_OK)
    out = tmp_path / "run"
    assert main(["run", task, "--out", out, *TINY]) == 0
    config = rundir.read_json(out / rundir.CONFIG)
    assert config["task"] == str(task.resolve()) and config["task_file"] == "task.py"
    assert (out / "task.py").read_text() == TASK_TEMPLATE
    task.unlink()  # the original is gone; the helper stays beside where it was
    assert main(["run", "--resume", out, "--generations", "4", "--no-progress"]) == 0
    assert main(["replay", out, "--out", tmp_path / "r.png"]) == 0
    assert "4/4 generations (finished)" in capsys.readouterr().out
    assert rundir.read_metrics(out / rundir.METRICS)[1]["best"].shape == (4, 1, 1)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 2-generation toy-reach run."""
    out = tmp_path_factory.mktemp("new_user") / "run"
    assert main(["run", "toy-reach", "--out", str(out), *TINY]) == 0
    return out


def test_resume_without_checkpoints_is_refused_and_changes_nothing(
    capsys, tmp_path, finished
):
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    shutil.rmtree(run / rundir.CHECKPOINTS)
    before = snapshot(run)
    expect_error(
        capsys,
        ["run", "--resume", run, "--generations", "4"],
        r"holds no checkpoint but the run has results: resuming would restart it at "
        r"generation 0 and overwrite metrics.csv",
    )
    assert snapshot(run) == before


def test_a_start_that_fails_before_its_first_checkpoint_leaves_out_reusable(
    capsys, tmp_path, monkeypatch
):
    def out_of_memory(*args, **kwargs):
        raise evolve_module.compiled.DeviceMemoryError("the device ran out of memory")

    monkeypatch.setattr(evolve_module, "_init_states", out_of_memory)
    out, empty = tmp_path / "run", tmp_path / "empty"
    empty.mkdir()
    for target in (out, empty):
        expect_error(capsys, ["run", "toy-reach", "--out", target, *TINY], "memory")
    assert not out.exists()  # created by the run: removed
    assert list(empty.iterdir()) == []  # there before: kept, emptied
    rundir.prepare_new(out)  # the same --out is accepted again


@pytest.mark.parametrize(
    "error, code, expected",
    [
        (KeyboardInterrupt(), 130, "jaxevo: interrupted; continue with `jaxevo run "
         "--resume {out}`"),
        (OSError(errno.ENOSPC, "No space left on device"), 2,
         "jaxevo: error: No space left on device; free some space (the run directory "
         "keeps its last checkpoint) and continue with `jaxevo run --resume {out}`"),
    ],
)  # fmt: skip
def test_interrupt_and_full_disk_hints_name_the_run_directory(
    capsys, tmp_path, monkeypatch, error, code, expected
):
    real_save, calls = evolve_module._save, []

    def fail_second(*args, **kwargs):  # after the first checkpoint
        calls.append(1)
        if len(calls) > 1:
            raise error
        real_save(*args, **kwargs)

    monkeypatch.setattr(evolve_module, "_save", fail_second)
    out = tmp_path / "run"
    argv = ["run", "toy-reach", "--out", str(out), *TINY, "--generations", "4"]
    assert main(argv) == code
    assert capsys.readouterr().err.strip() == expected.format(out=out)


NAN_TASK = """
import dataclasses
import jax.numpy as jnp
from jaxevo.tasks import EvalResult, Task

@dataclasses.dataclass(frozen=True)
class Invalid(Task):
    name = "invalid"
    description = "every fitness is NaN"
    strategy = "snes"

    @property
    def genome_size(self):
        return 3

    def default_params(self):
        return {"scale": jnp.float32(1.0)}

    def evaluate(self, key, genome, params):
        f = jnp.float32(jnp.nan) * genome.sum() * params["scale"]
        return EvalResult(f, {"f": f}, jnp.float32(3.0))

TASK = Invalid()
"""


def test_an_all_invalid_run_warns_once_and_leaks_no_numpy_warning(capsys, tmp_path):
    path = tmp_path / "invalid.py"
    path.write_text(NAN_TASK)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["run", path, "--out", tmp_path / "run", *TINY]) == 0
        assert main(["show", tmp_path / "run"]) == 0
    assert [w for w in caught if issubclass(w.category, RuntimeWarning)] == []
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "jaxevo: warning: every individual was invalid (non-finite fitness) in 1 of 1 "
        "(sweep point, replication) run(s): check the task's evaluate for NaN / inf "
        "(a division by zero, an unstable network)"
    ]


def test_list_task_prints_every_parameter_and_how_to_change_it(capsys):
    assert main(["list", "toy-reach"]) == 0
    out = capsys.readouterr().out
    rows = {
        line.split()[0]: line.split()[1:]
        for line in out.splitlines()
        if line[:2] == "  "
    }
    assert rows["env.target"][0] == "float32[2]"
    assert re.match(r"\[ ?0\.6, -0\.4\]", " ".join(rows["env.target"][1:]))
    assert rows["env.speed"][:2] == ["float32", "0.15"]
    assert rows["task.effort_weight"][:2] == ["float32", "0.05"]
    assert rows["strategy.sigma_init"][:1] == ["float32"]
    assert rows["n_steps"][:2] == ["int", "20"]
    static = out.index("static fields")
    assert out.index("env.speed") < static < out.index("  n_steps")
    assert "generations 60 (--quick 20)" in out and "KEY[i]=VALUE" in out


def test_static_fields_and_vector_elements(capsys):
    expect_error(
        capsys,
        ["run", "toy-reach", "--set", "task.n_steps=5"],
        r"'task.n_steps' is a static field of task 'toy-reach' \(= 20; .*TASK = "
        r"dataclasses.replace\(jaxevo.tasks.get\('toy-reach'\), n_steps=...\)",
    )
    plan = resolve(make_config("toy-reach", overrides={"env.target[1]": "0.25"}))
    assert np.array_equal(plan.task_params.env.target, np.float32([[0.6, 0.25]]))
    plan = resolve(
        make_config(
            "toy-reach",
            overrides={"env.target": "0.1", "env.target[0]": "-2"},
            sweep={"env.target[1]": ["0.3", "0.4"]},
        )
    )
    assert np.array_equal(
        plan.task_params.env.target, np.float32([[-2, 0.3], [-2, 0.4]])
    )
    for key, pattern in [
        ("env.target[2]", r"env.target\[2\]: index out of range; env.target has "
                          r"shape \(2,\) \(valid: env.target\[0..1\]\)"),
        ("env.target[0,1]", r"index out of range"),
        ("env.speed[0]", r"env.speed is a scalar; set it without an index"),
        ("env.target[x]", r"an element index is non-negative integers"),
        ("env.nope[0]", r"unknown key 'env.nope\[0\]'"),
    ]:  # fmt: skip
        expect_error(capsys, ["run", "toy-reach", "--set", f"{key}=1"], pattern)


def _readme_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    lines = [
        line.split("#")[0].strip()
        for block in re.findall(r"```bash\n(.*?)```", text, re.S)
        for line in block.splitlines()
    ]
    return [shlex.split(line)[1:] for line in lines if line.startswith("jaxevo ")]


def test_every_readme_command_parses_and_its_keys_exist(tmp_path):
    """Each README `jaxevo run` / `replay` line: its flags parse and its --set /
    --sweep keys resolve on its task (replay: the quick start's task)."""
    commands = _readme_commands()
    assert len(commands) >= 8
    for argv in commands:
        args = build_parser().parse_args(argv)
        if args.command not in ("run", "replay"):
            continue
        task = getattr(args, "task", None) or "obstacle-avoidance"
        if task.endswith(".py") or args.command == "run" and args.resume:
            continue
        sets = dict(a.split("=", 1) for a in args.set)
        sweeps = {
            k: v.split(",")
            for k, v in (a.split("=", 1) for a in getattr(args, "sweep", []))
        }
        quick = getattr(args, "quick", False)
        resolve(make_config(task, overrides=sets, sweep=sweeps, quick=quick, seeds=1))


def test_docs_tasks_example_runs_resumes_and_replays(capsys, tmp_path):
    text = (ROOT / "docs" / "TASKS.md").read_text()
    example = re.search(r"## A complete task file.*?```python\n(.*?)```", text, re.S)
    path = tmp_path / "point_reach.py"
    path.write_text(example[1])
    out = tmp_path / "run"
    argv = ["run", path, "--quick", "--generations", "2", "--pop", "4",
            "--set", "task.target[1]=0.2", "--out", out, "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    assert (
        main(["replay", out, "--set", "task.target=0.9", "--out", tmp_path / "p.png"])
        == 0
    )
    assert main(["list", path]) == 0
    out_text = capsys.readouterr().out
    assert "task.speed" in out_text and "n_steps" in out_text
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_small_cli_mistakes(capsys, tmp_path, finished):
    expect_error(
        capsys, ["run", "toy-reach", "--generations", "ten"],
        r"^jaxevo: error: run: argument --generations: invalid int value: 'ten'$",
    )  # fmt: skip
    expect_error(capsys, [], r"^jaxevo: error: give a command: list, run")
    afile = tmp_path / "file.txt"
    afile.write_text("x")
    expect_error(capsys, ["show", afile], r"is a file, not a jaxevo run directory")
    expect_error(capsys, ["run", "toy-reach", "--out", ""], r"--out is empty")
    expect_error(
        capsys,
        ["replay", finished, "--seed", "-5", "--out", tmp_path / "r.png"],
        r"seed must be in \[0, 2147483647\], got -5",
    )
    assert not (tmp_path / "r.png").exists()
    for flag, text in (("--version", f"jaxevo {__version__}"), ("--help", "")):
        with pytest.raises(SystemExit) as exit_info:
            main([flag])
        assert exit_info.value.code == 0
        out = capsys.readouterr().out
        assert text in out
    description = " ".join(build_parser().format_help().split("\n\n")[1].split())
    assert description == (
        "The ``jaxevo`` command line: list tasks, run / resume / sweep evolution, "
        "replay the best individual, show a run's results."
    )


def test_replay_captions_interpolation_and_mp4_refusal(capsys, tmp_path, finished):
    from jaxevo.plot import organism

    frames = np.full((2, 120, 160, 3), 200, np.uint8)
    shown = organism.caption(frames, [["title", "step 1/2"], ["title", "step 2/2"]])
    box = shown[:, 8:30, 10:60].astype(int)
    assert shown.shape == frames.shape and np.array_equal(
        shown[:, -20:], frames[:, -20:]
    )
    assert box.min() < 100 and box.max() > 150  # dark box, light text
    assert not np.array_equal(shown[0], shown[1])  # each frame its own caption
    qpos = np.array([[0.0, 1.0], [1.0, 3.0]])
    assert np.allclose(
        organism._interpolate(qpos, 4)[:, 1], [1.0, 1.5, 2.0, 2.5, 3.0]
    )  # 4 display frames per control frame, linear
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        expect_error(
            capsys,
            ["replay", finished, "--out", tmp_path / "r.mp4"],
            r"writing .mp4 needs the imageio-ffmpeg package \(pip install "
            r"imageio-ffmpeg\); or write a .gif",
        )
        assert not (tmp_path / "r.mp4").exists()


def test_a_task_without_rollout_is_refused_at_once(capsys, tmp_path):
    run = tmp_path / "brax"
    run.mkdir()
    rundir.write_json(
        run / rundir.CONFIG, make_config("brax-ant", quick=True).to_json()
    )
    expect_error(
        capsys,
        ["replay", run, "--out", tmp_path / "b.png"],
        r"cannot replay: task 'brax-ant' defines no rollout",
    )


def test_many_sweep_points_plot_as_a_heat_map(tmp_path):
    from PIL import Image

    from jaxevo.plot import curves

    rng = np.random.default_rng(0)
    best = np.maximum.accumulate(rng.normal(size=(5, 200, 2)), axis=0)
    labels = [f"env.speed={v:.2f}" for v in np.linspace(0.01, 2, 200)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no legend / layout warnings
        curves.plot_fitness({"best_so_far": best, "mean": best - 1}, tmp_path / "f.png",
                            labels, "toy-reach")  # fmt: skip
    with Image.open(tmp_path / "f.png") as image:
        assert image.size == (1500, 500)
