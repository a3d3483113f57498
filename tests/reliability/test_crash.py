"""Crash safety: a run SIGKILLed at a random moment and at every stage of its writes
(torn temporary files of the checkpoint, the best genomes and the config, a kill between
the two renames of the checkpoint rotation, half-appended metrics rows) resumes and ends
bit-identical to an uninterrupted run. The harness is bench/crash.py's (20 trials of a
paper task there); here one toy-task run directory takes kills in a row (the default
suite three at forced stages; with JAXEVO_SLOW_TESTS=1 all six forced stages, one
during start-up and one at a random generation), then resumes to the end."""

import signal

import numpy as np
import pytest

from bench import crash
from jaxevo.runner import evolve, rundir

GENERATIONS = 40
KILLS = [
    crash.Kill("config-torn-tmp", 1),  # before the run has a config.json
    crash.Kill("ckpt-torn-tmp", 2),
    crash.Kill("ckpt-between-renames", 1),  # latest gone, previous still there
    crash.Kill("metrics-torn-append", 2),
    crash.Kill("ckpt-before-rename", 1),
    crash.Kill("best-torn-tmp", 2),
]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run of crash.TOY_ARGS, in this process."""
    out = tmp_path_factory.mktemp("crash") / "reference"
    evolve(
        "toy-reach", out=out, pop_size=8, seeds=1, strategy="snes",
        generations=GENERATIONS, chunk=2,
    )  # fmt: skip
    return out


def test_harness_args_match_the_reference_config():
    args = crash.TOY_ARGS
    assert args[args.index("--generations") + 1] == str(GENERATIONS)
    assert args[args.index("--chunk") + 1] == "2"


# The default suite kills at the first three forced stages (about 25 s of child
# processes); JAXEVO_SLOW_TESTS=1 runs all six and the two random kills.
@pytest.mark.parametrize(
    "n_forced, random_kills",
    [(3, False), pytest.param(len(KILLS), True, marks=pytest.mark.slow)],
    ids=["three-forced", "eight"],
)
def test_kills_in_a_row_then_resume_is_bit_identical(
    tmp_path, reference, n_forced, random_kills
):
    env = crash.child_env()
    run_dir = tmp_path / "killed"
    rng = np.random.default_rng(11)
    randoms = [
        crash.Kill("random", delay_s=float(rng.uniform(0.1, 1.5))),  # in start-up
        crash.Kill(
            "random",
            delay_s=float(rng.uniform(0.0, 0.3)),
            after_generations=int(rng.integers(2, 10)),
        ),
    ]
    stderr = []
    for kill in [*KILLS[:n_forced], *(randoms if random_kills else [])]:
        rc, err = crash.run_child(crash.TOY_ARGS, run_dir, env, kill, timeout=300)
        stderr.append(err)
        assert rc == -signal.SIGKILL, f"{kill}: rc {rc}: {err}"
        if kill.stage == "config-torn-tmp":
            leftovers = sorted(p.name for p in run_dir.iterdir())
            assert rundir.CONFIG not in leftovers
            assert any(".tmp-" in n for n in leftovers)
    rc, err = crash.run_child(crash.TOY_ARGS, run_dir, env, None, timeout=300)
    stderr.append(err)
    assert rc == 0, err
    assert crash.compare(run_dir, reference) == ""
    # the resume after the kill between the renames fell back to previous.msgpack
    between = [k.stage for k in KILLS].index("ckpt-between-renames")
    assert "latest.msgpack is missing; resuming from" in stderr[between + 1]


def test_compare_detects_a_different_run(tmp_path, reference):
    import shutil

    other = tmp_path / "other"
    shutil.copytree(reference, other)
    metrics = other / rundir.METRICS
    lines = metrics.read_text().splitlines(keepends=True)
    lines[-1] = lines[-1].replace(",", ",1", 1)
    metrics.write_text("".join(lines))
    assert crash.compare(other, reference) == "metrics.csv differs"
