"""Bad input, table-driven: more than 50 malformed command lines and run configs
(unknown keys, wrong types, out-of-range values, a population not divisible by the
devices, impossible shapes, missing files, an unwritable output, a full disk) each give
ONE line on stderr and exit code 2, never a traceback, and never change an existing run
directory. A full disk mid-run keeps the last good checkpoint: the run resumes and
ends bit-identical to an uninterrupted one."""

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from jaxevo import checkpoint
from jaxevo.cli import main
from jaxevo.runner import evolve, rundir
from tests.cli_checks import expect_error, snapshot

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--pop", "8", "--seeds", "2", "--strategy", "snes", "--chunk", "2",
         "--no-progress"]  # fmt: skip
TOY = ["run", "toy-reach", *SMALL]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 4-generation toy run (2 seeds, 2 checkpoints)."""
    out = tmp_path_factory.mktemp("bad") / "run"
    assert main([*TOY, "--generations", "4", "--out", str(out)]) == 0
    return out


# (id, argv with {out} = a new run directory, pattern of the one line)
COMMAND_LINES = [
    ("unknown-task", ["run", "nope"], r"unknown task 'nope'; valid tasks: .*toy-reach"),
    ("unknown-key", [*TOY, "--set", "task.nope=1"], r"unknown key 'task.nope'; valid keys: env\."),
    ("unknown-scope", [*TOY, "--set", "world.x=1"], r"unknown scope 'world'; valid: task, env, strategy"),
    ("no-scope", [*TOY, "--set", "speed=1"], r"must start with one of task\., env\., strategy\."),
    ("not-assignment", [*TOY, "--set", "env.speed"], r"expected key=value"),
    ("empty-value", [*TOY, "--set", "env.speed="], r"expected key=value"),
    ("wrong-type-float", [*TOY, "--set", "env.speed=fast"], r"env.speed expects a float, got 'fast'"),
    ("nan-value", [*TOY, "--set", "env.speed=nan"], r"env.speed must be a finite number"),
    ("inf-value", [*TOY, "--set", "task.effort_weight=inf"], r"must be a finite number"),
    ("float32-overflow", [*TOY, "--set", "env.speed=1e40"], r"env.speed must be a finite float32 \(\|value\| <= 3.403e\+38\)"),
    ("out-of-range-task", [*TOY, "--set", "env.speed=-1"], r"speed must be > 0"),
    ("out-of-range-strategy", [*TOY, "--set", "strategy.sigma_init=-1"], r"sigma_init.*outside"),
    ("static-strategy-option", [*TOY, "--set", "strategy.antithetic=1"], r"not a tunable parameter"),
    ("static-pop-set", [*TOY, "--set", "pop=8"], r"'pop' is static.*--pop"),
    ("set-twice", [*TOY, "--set", "env.speed=1", "--set", "env.speed=2"], r"given twice"),
    ("sweep-static", [*TOY, "--sweep", "strategy.pop_size=8,16"], r"static"),
    ("sweep-repeat", [*TOY, "--sweep", "env.speed=0.1,0.1"], r"repeats a value"),
    ("sweep-empty-item", [*TOY, "--sweep", "env.speed=0.1,,0.2"], r"empty value"),
    ("sweep-and-set", [*TOY, "--sweep", "env.speed=1,2", "--set", "env.speed=2"], r"both set and swept"),
    ("sweep-bad-value", [*TOY, "--sweep", "env.speed=0.1,slow"], r"env.speed expects a float, got 'slow'"),
    ("generations-zero", [*TOY, "--generations", "0"], r"generations must be >= 1, got 0"),
    ("generations-text", [*TOY, "--generations", "ten"], r"invalid int value: 'ten'"),
    ("generations-huge", [*TOY, "--generations", str(2**40)], r"generations must be <= 2147483647"),
    ("pop-one", ["run", "toy-reach", "--pop", "1"], r"pop must be >= 2, got 1"),
    ("pop-float", ["run", "toy-reach", "--pop", "8.5"], r"invalid int value: '8.5'"),
    ("pop-huge", ["run", "toy-reach", "--pop", "100000000000"], r"pop must be <= 2147483647"),
    ("seeds-zero", [*TOY, "--seeds", "0"], r"seeds must be >= 1"),
    ("seed-negative", [*TOY, "--seed", "-1"], r"seed must be in \[0, 2147483647\]"),
    ("seed-too-big", [*TOY, "--seed", "2147483648"], r"seed must be in \[0, 2147483647\]"),
    ("seed-plus-seeds", [*TOY, "--seed", "2147483647", "--seeds", "3"], r"seed \+ seeds must stay <= 2147483647"),
    ("chunk-zero", [*TOY, "--chunk", "0"], r"chunk must be >= 1"),
    ("devices-zero", [*TOY, "--devices", "0"], r"devices must be >= 1"),
    ("devices-too-many", [*TOY, "--devices", "3"], r"devices=3 but only 1 local device"),
    ("unknown-strategy", ["run", "toy-reach", "--strategy", "nope"], r"unknown strategy 'nope'; valid: .*snes"),
    ("kind-mismatch", ["run", "toy-bits", "--strategy", "snes"], r"evolves real genomes but task 'toy-bits'"),
    ("odd-pop-antithetic", ["run", "toy-reach", "--pop", "7", "--strategy", "openes"], r"even pop_size"),
    ("missing-task-file", ["run", "missing_task.py"], r"does not exist or is not a .py file"),
    ("no-task", ["run"], r"run needs TASK"),
    ("no-command", [], r"give a command: list, run, replay or show"),
    ("unknown-command", ["frobnicate"], r"invalid choice: 'frobnicate'"),
    ("unknown-flag", [*TOY, "--bogus"], r"unrecognized arguments: --bogus"),
    ("flag-without-value", ["run", "toy-reach", "--pop"], r"expected one argument"),
]  # fmt: skip


@pytest.mark.parametrize(
    "argv, pattern", [pytest.param(a, p, id=i) for i, a, p in COMMAND_LINES]
)
def test_bad_command_line(capsys, tmp_path, argv, pattern):
    out = tmp_path / "out"
    extra = ["--out", out] if argv[:1] == ["run"] and "--pop" != argv[-1] else []
    expect_error(capsys, [*argv, *extra], pattern)
    assert not out.exists()


@pytest.mark.parametrize("pop, devices, pattern", [
    (6, None, r"pop 6 is not divisible by the 4 devices it is sharded over, nor are "
              r"the \d+ seeds or 1 sweep points; use a multiple of 4 \(e.g. --pop 4 "
              r"or 8, or --seeds 4\) or --devices 3$"),
    (8, 3, r"pop 8 is not divisible by the 3 devices"),
    (8, 5, r"devices=5 but only 4 local device"),
])  # fmt: skip
def test_population_not_divisible_by_devices(
    capsys, tmp_path, monkeypatch, pop, devices, pattern
):
    for name in ("device_count", "local_device_count"):
        monkeypatch.setattr(jax, name, lambda *a, **k: 4)
    argv = ["run", "toy-reach", "--pop", pop, "--out", tmp_path / "o", "--no-progress"]
    expect_error(capsys, [*argv, *(["--devices", devices] if devices else [])], pattern)
    assert not (tmp_path / "o").exists()


DELETE = object()
# (id, config.json text, or changes to it: key -> value or DELETE, pattern)
CONFIGS = [
    ("not-json", "{not json", r"config.json is corrupt or unreadable"),
    ("not-object", "[1, 2]", r"config.json is not a JSON object"),
    ("format-newer", {"format": 7}, r"\(run format 7\).*upgrade with pip install -U jaxevo"),
    ("format-older", {"format": 0, "jaxevo_version": "0.0.1"}, r"read it with pip install jaxevo==0.0.1"),
    ("format-missing", {"format": None}, r"records no valid run format"),
    ("unknown-key", {"colour": "red"}, r"has unknown key\(s\) colour; valid keys: task, generations"),
    ("missing-key", {"pop_size": DELETE}, r"lacks pop_size"),
    ("task-type", {"task": 7}, r"task must be a non-empty string, got 7"),
    ("task-unknown", {"task": "nope"}, r"unknown task 'nope'"),
    ("task-file-missing", {"task": "/nonexistent/t.py"}, r"task file '/nonexistent/t.py' does not exist"),
    ("generations-type", {"generations": "ten"}, r"generations must be an integer, got 'ten'"),
    ("generations-float", {"generations": 2.5}, r"generations must be an integer, got 2.5"),
    ("generations-fewer", {"generations": 2}, r"already has 4 generations; --generations must be >= 4"),
    ("pop-zero", {"pop_size": 0}, r"pop must be >= 2, got 0"),
    ("pop-bool", {"pop_size": True}, r"pop_size must be an integer, got True"),
    ("seeds-type", {"seeds": 3}, r"seeds must be a list of integers, got 3"),
    ("seeds-repeat", {"seeds": [0, 0]}, r"seeds \[0, 0\] repeat a value"),
    ("seeds-negative", {"seeds": [-1, 2]}, r"seed must be in \[0, 2147483647\], got -1"),
    ("seeds-empty", {"seeds": []}, r"seeds must name at least one seed"),
    ("strategy-unknown", {"strategy": "nope"}, r"unknown strategy 'nope'"),
    ("strategy-other", {"strategy": "openes"}, r"no usable checkpoint: .*written by another task or strategy"),
    ("strategy-options-type", {"strategy_options": [1]}, r"strategy_options must be an object"),
    ("strategy-option-unknown", {"strategy_options": {"antithetic": True}}, r"unknown option\(s\) antithetic for strategy 'snes'"),
    ("overrides-type", {"overrides": "env.speed=1"}, r"overrides must be an object"),
    ("override-shape", {"overrides": {"env.speed": [1, 2]}}, r"env.speed has shape \(\); got a value of shape \(2,\)"),
    ("override-type", {"overrides": {"env.speed": {"a": 1}}}, r"env.speed expects a float"),
    ("override-null", {"overrides": {"env.speed": None}}, r"env.speed expects a float, got None"),
    ("override-unknown", {"overrides": {"env.nope": 1}}, r"unknown key 'env.nope'"),
    ("override-changed", {"overrides": {"env.speed": 0.3}}, r"different run config"),
    ("sweep-type", {"sweep": {"env.speed": 3}}, r"sweep must be an object of lists"),
    ("sweep-shape", {"sweep": {"env.speed": [[1, 2], [3, 4]]}}, r"shape \(\); got a value of shape \(2,\)"),
    ("sweep-empty", {"sweep": {"env.speed": []}}, r"sweep of 'env.speed' has no values"),
    ("chunk-zero", {"chunk": 0}, r"chunk must be >= 1, got 0"),
    ("quick-type", {"quick": "yes"}, r"quick must be true or false, got 'yes'"),
    ("devices-type", {"devices": "all"}, r"devices must be an integer or null"),
    ("devices-too-many", {"devices": 9}, r"devices=9 but only 1 local device"),
]  # fmt: skip


@pytest.mark.parametrize(
    "change, pattern", [pytest.param(c, p, id=i) for i, c, p in CONFIGS]
)
def test_bad_run_config_is_one_line_and_changes_nothing(
    capsys, tmp_path, finished, change, pattern
):
    run = shutil.copytree(finished, tmp_path / "run")
    config = run / rundir.CONFIG
    if isinstance(change, str):
        config.write_text(change)
    else:
        data = json.loads(config.read_text())
        for key, value in change.items():
            if value is DELETE:
                del data[key]
            else:
                data[key] = value
        config.write_text(json.dumps(data))
    before = snapshot(run)
    expect_error(capsys, ["run", "--resume", run, "--no-progress"], pattern)
    assert snapshot(run) == before


def test_existing_run_directory_is_never_touched(capsys, tmp_path, finished):
    before = snapshot(finished)
    afile = tmp_path / "file.txt"
    afile.write_text("keep")
    cases = [
        ([*TOY, "--out", finished], r"already holds a run; use --resume"),
        ([*TOY, "--out", afile], r"exists and is not a directory"),
        ([*TOY, "--out", afile / "run"], r"cannot create run directory .*Not a directory"),
        (["run", "--resume", finished, "--pop", "16"], r"--pop cannot change when resuming"),
        (["run", "--resume", finished, "--sweep", "env.speed=1,2"], r"--sweep cannot change"),
        (["run", "--resume", finished, "--chunk", "0"], r"chunk must be >= 1"),
        (["run", "--resume", finished, "--devices", "2"], r"only 1 local device"),
        (["run", "--resume", finished, "--generations", "-5"], r"generations must be >= 1"),
        (["run", "--resume", tmp_path / "missing"], r"run directory .*missing does not exist"),
        (["run", "--resume", afile], r"is a file, not a jaxevo run directory"),
        (["show", tmp_path], r"is not a jaxevo run directory \(no config.json\)"),
        (["replay", finished, "--out", tmp_path / "r.bmp"], r"must end in .png or .gif"),
        (["replay", finished, "--replication", "-1", "--out", tmp_path / "r.png"],
         r"--replication -1 is out of range; valid: 0..1"),
        (["replay", finished, "--out", tmp_path / "nodir" / "r.png"], r"does not exist"),
    ]  # fmt: skip
    for argv, pattern in cases:
        expect_error(capsys, argv, pattern)
    assert snapshot(finished) == before
    assert afile.read_text() == "keep"


class _FullDisk:
    """Stands in for ``open``: after ``allowed`` binary writes, writes half of the
    data and raises ENOSPC, as a full disk does."""

    def __init__(self, allowed=0):
        self.allowed = allowed
        self.failed = 0

    def __call__(self, path, mode="r", *args, **kwargs):
        fh = open(path, mode, *args, **kwargs)
        if "r" in mode and "+" not in mode:
            return fh
        if self.allowed > 0:
            self.allowed -= 1
            return fh
        return _FullFile(fh, self, path)


class _FullFile:
    def __init__(self, fh, disk, path):
        self.fh, self.disk, self.path = fh, disk, str(path)

    def write(self, data):
        self.fh.write(data[: len(data) // 2])
        self.fh.flush()
        self.disk.failed += 1
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.path)

    def __getattr__(self, name):
        return getattr(self.fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()


def _fill_disk(monkeypatch, allowed=0):
    disk = _FullDisk(allowed)
    for module in (checkpoint, rundir):
        monkeypatch.setattr(module, "open", disk, raising=False)
    return disk


def test_full_disk_on_resume_is_one_line_and_changes_nothing(
    capsys, tmp_path, finished, monkeypatch
):
    run = shutil.copytree(finished, tmp_path / "run")
    before = snapshot(run)
    disk = _fill_disk(monkeypatch)
    expect_error(
        capsys,
        ["run", "--resume", run, "--generations", "8", "--no-progress"],
        r"No space left on device: .*config.json.tmp-\d+; free some space \(the run "
        r"directory keeps its last checkpoint\) and continue with `jaxevo run --resume",
    )
    assert disk.failed == 1
    assert snapshot(run) == before


def test_full_disk_mid_run_keeps_the_last_checkpoint(
    capsys, tmp_path, finished, monkeypatch
):
    reference = tmp_path / "reference"
    evolve("toy-reach", out=reference, pop_size=8, seeds=2, strategy="snes",
           generations=8, chunk=2)  # fmt: skip
    run = tmp_path / "run"
    disk = _fill_disk(monkeypatch, allowed=8)  # config, then a few chunks' files
    expect_error(
        capsys,
        [*TOY, "--generations", "8", "--out", run],
        r"No space left on device: ",
    )
    monkeypatch.undo()
    assert disk.failed == 1
    latest = run / rundir.CHECKPOINTS / checkpoint.LATEST
    assert latest.exists() and not list(run.rglob(f"*{checkpoint.TMP_MARK}*"))
    assert main(["run", "--resume", str(run), "--no-progress"]) == 0
    capsys.readouterr()
    assert (run / rundir.METRICS).read_bytes() == (
        reference / rundir.METRICS
    ).read_bytes()
    best, expected = (rundir.read_best(d / rundir.BEST) for d in (run, reference))
    assert best["genomes"].tobytes() == expected["genomes"].tobytes()


def _read_only_location(tmp_path):
    """A directory where creating files fails for real, or None (root, no /sys)."""
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        return locked
    probe = Path("/sys/jaxevo-probe")
    try:
        probe.mkdir()
    except OSError:
        return Path("/sys")
    probe.rmdir()
    return None


def test_read_only_output_is_one_line(capsys, tmp_path, monkeypatch):
    location = _read_only_location(tmp_path)
    if location is not None:
        expect_error(
            capsys,
            [*TOY, "--out", location / "run"],
            r"cannot create run directory .*(Permission denied|not permitted|Read-only)",
        )
    # a directory that exists but refuses writes (simulated for root)
    out = tmp_path / "ro"
    out.mkdir()
    monkeypatch.setattr(os, "access", lambda path, mode, **k: mode == os.F_OK)
    expect_error(capsys, [*TOY, "--out", out], r"--out .*ro is not readable")
    monkeypatch.setattr(os, "access", lambda path, mode, **k: not (mode & os.W_OK))
    expect_error(capsys, [*TOY, "--out", out], r"run directory .*ro is not writable")
    assert list(out.iterdir()) == []


def test_read_only_run_directory_on_resume(capsys, tmp_path, finished, monkeypatch):
    run = shutil.copytree(finished, tmp_path / "run")
    before = snapshot(run)

    def read_only(path, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return open(path, mode, *args, **kwargs)

    for module in (checkpoint, rundir):
        monkeypatch.setattr(module, "open", read_only, raising=False)
    expect_error(
        capsys,
        ["run", "--resume", run, "--generations", "6", "--no-progress"],
        r"Read-only file system: .*\.lock",
    )
    assert snapshot(run) == before


def test_bad_input_in_a_subprocess_is_one_line_without_traceback(tmp_path, finished):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env.update(PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu")
    run = shutil.copytree(finished, tmp_path / "run")
    data = json.loads((run / rundir.CONFIG).read_text())
    (run / rundir.CONFIG).write_text(json.dumps({**data, "seeds": "0,1"}))
    script = (
        "import sys\nfrom jaxevo.cli import main\n"
        "codes = [main(a.split('|')) for a in sys.argv[1:]]\n"
        "print(codes)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script,
         f"run|toy-reach|--set|env.speed=1e40|--out|{tmp_path / 'o'}",
         f"run|--resume|{run}", "show|" + str(tmp_path / "missing")],
        env=env, cwd=tmp_path, capture_output=True, timeout=120,
    )  # fmt: skip
    err = proc.stderr.decode().strip().splitlines()
    assert proc.stdout.decode().splitlines()[-1] == "[2, 2, 2]", proc.stderr.decode()
    assert len(err) == 3 and all(line.startswith("jaxevo: error: ") for line in err)
    assert "Traceback" not in proc.stderr.decode()
    assert not (tmp_path / "o").exists()
