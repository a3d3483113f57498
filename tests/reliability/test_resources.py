"""Resources: a device out-of-memory error becomes one line naming a population (or a
seeds count) that fits, from the compiled program's memory analysis; a run's host
callbacks and logging keep no device arrays alive (bench/soak.py measures the same
over an hour: host and device memory)."""

import re

import jax
import numpy as np
import pytest

from jaxevo.cli import main
from jaxevo.runner import compiled, evolve

OOM_TEXT = "RESOURCE_EXHAUSTED: Out of memory while trying to allocate 7.45GiB."


def _oom_chunk(monkeypatch, limit_fraction):
    """Make every compiled chunk fail as a full device would, reporting a memory limit
    of ``limit_fraction`` of what the program needs; returns the sizes seen."""
    real_build = compiled.build_chunk
    seen = {}

    def build(task, strategy, mesh, chunk, *more):
        real = real_build(task, strategy, mesh, chunk, *more)

        def run(*args):
            leaves = jax.tree_util.tree_leaves(args)
            if any(isinstance(x, jax.core.Tracer) for x in leaves):
                return real(*args)  # tracing (eval_shape of the metric names)
            raise jax.errors.JaxRuntimeError(OOM_TEXT)

        run.lower = real.lower
        return run

    real_bytes = compiled.program_bytes

    def program_bytes(fn, *args):
        seen["used"] = real_bytes(fn, *args)
        return seen["used"]

    monkeypatch.setattr(compiled, "build_chunk", build)
    monkeypatch.setattr(compiled, "program_bytes", program_bytes)
    monkeypatch.setattr(
        compiled, "device_memory_limit", lambda *a: int(seen["used"] * limit_fraction)
    )
    return seen


def test_device_oom_is_one_line_with_a_population_that_fits(
    capsys, tmp_path, monkeypatch
):
    seen = _oom_chunk(monkeypatch, 0.25)
    argv = ["run", "toy-reach", "--pop", "32", "--seeds", "2", "--strategy", "snes",
            "--generations", "2", "--out", str(tmp_path / "run"), "--no-progress"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err and "7.45GiB" not in err
    assert seen["used"] > 0
    # 0.8 x limit / (bytes per individual) = 0.2 x 64 individuals fit: 12, over 2 seeds
    assert re.fullmatch(
        r"jaxevo: error: the device ran out of memory evaluating pop 32 x 2 seed\(s\) "
        r"x 1 sweep point\(s\) = 64 individuals per generation \(needs about \S+ GiB, "
        r"the device has \S+ GiB\); use --pop 6 or fewer --seeds / --sweep values "
        r"\(memory grows with pop x seeds x sweep points\)",
        err,
    ), err


def test_oom_error_from_the_api_is_typed(tmp_path, monkeypatch):
    _oom_chunk(monkeypatch, 0.5)
    with pytest.raises(compiled.DeviceMemoryError, match="use --pop 12"):
        evolve("toy-reach", pop_size=32, seeds=2, strategy="snes", generations=2)


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        (dict(pop_size=32, n_seeds=1, used=None, limit=None),
         r"= 32 individuals per generation; try --pop 16 \(half\)"),
        (dict(pop_size=32, n_seeds=8, used=1000, limit=500),
         r"use --pop 12, or keep the population with --seeds 3 or fewer"),
        (dict(pop_size=30, n_seeds=1, used=None, limit=None, n_devices=4),
         r"try --pop 12 \(half\)"),
        (dict(pop_size=32, n_seeds=1, used=None, limit=None, accepts=lambda p: p % 5 == 0),
         r"try --pop 15 \(half\)"),
        (dict(pop_size=4, n_seeds=1, used=1000, limit=10),
         r"even the smallest population does not fit: use fewer --seeds"),
        (dict(pop_size=64, n_seeds=1, used=1000, limit=10**9),
         r"use --pop 32 or fewer"),  # never more than half of what failed
    ],
)  # fmt: skip
def test_memory_advice(kwargs, expected):
    message = compiled.memory_advice(
        pop_size=kwargs["pop_size"],
        n_points=1,
        n_seeds=kwargs["n_seeds"],
        n_devices=kwargs.get("n_devices", 1),
        used_bytes=kwargs["used"],
        limit_bytes=kwargs["limit"],
        accepts=kwargs.get("accepts"),
    )
    assert re.search(expected, message), message
    assert "\n" not in message


def test_is_out_of_memory():
    assert compiled.is_out_of_memory(jax.errors.JaxRuntimeError(OOM_TEXT))
    assert compiled.is_out_of_memory(RuntimeError("CUDA error: out of memory"))
    assert not compiled.is_out_of_memory(RuntimeError("INVALID_ARGUMENT: shapes"))
    assert not compiled.is_out_of_memory(ValueError(OOM_TEXT))


def test_program_bytes_comes_from_the_compiled_program():
    double = jax.jit(lambda x: x * 2.0)
    small = compiled.program_bytes(double, np.zeros(1000, np.float32))
    large = compiled.program_bytes(double, np.zeros(100_000, np.float32))
    assert small >= 8000 and large >= 800_000 and large > 50 * small
    assert compiled.program_bytes(lambda x: x, np.zeros(3)) is None  # not jitted


def test_callbacks_and_logging_keep_no_device_arrays_alive(tmp_path):
    """After warm-up, the number of live device arrays is the same after every chunk
    (a leak from callbacks, metrics or checkpoints would grow it by one per chunk)."""
    counts = []

    def count(info):
        counts.append(len(jax.live_arrays()))

    evolve(
        "toy-reach", out=tmp_path / "run", pop_size=8, seeds=2, strategy="snes",
        generations=16, chunk=1, callbacks=[count],
    )  # fmt: skip
    assert len(counts) == 16
    assert len(set(counts[2:])) == 1, counts
