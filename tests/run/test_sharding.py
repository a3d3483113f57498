"""Sharding the population over a device mesh (jaxevo.runner.sharding).

The device planning is a pure function, tested for every message; the mesh on the one
real CPU device; the CPU thread-pool fix in a fresh process; and the regression that
motivated it: CMA-ES with 2 sweep points x 2 replications (a batch of 4 ``eigh``) on 4
fake CPU devices used to hang on 2 cores. It now finishes, under a timeout, and its
metrics and genomes are bit-identical to the in-process 1-device run (the same
(S, R) layout: only the evaluation is sharded, and it is fenced by an optimization
barrier, see jaxevo.runner.compiled).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from jaxevo.runner import evolve, rundir, sharding
from tests.backend import cpu_only
from tests.cli_checks import inherited_xla_flags

ROOT = Path(__file__).resolve().parents[2]
# CMA-ES, pop 8, 2 speeds x 2 seeds: one batched eigh of 4 matrices per generation.
CMA = dict(generations=8, pop_size=8, strategy="cmaes", chunk=4, seeds=2)
SPEEDS = ["0.1", "0.2"]
CMA_ARGS = [
    "run", "toy-reach", "--generations", "8", "--pop", "8", "--seeds", "2",
    "--strategy", "cmaes", "--chunk", "4", "--sweep", "env.speed=0.1,0.2",
    "--no-progress",
]  # fmt: skip
TIMEOUT_S = 240


def subprocess_env(**extra) -> dict:
    """This process's environment (its compilation cache and other XLA flags
    included) on CPU, without any forced device count or thread-pool size of its
    own; ``XLA_FLAGS`` in ``extra`` are added to the inherited ones."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "NPROC")}
    extra.setdefault("XLA_FLAGS", "")
    extra["XLA_FLAGS"] = inherited_xla_flags(*extra["XLA_FLAGS"].split())
    env.update(PYTHONPATH=str(ROOT), JAX_PLATFORMS="cpu", **extra)
    return env


def assert_same_as(run_dir: Path, result) -> None:
    """metrics.csv and best_genomes.npz of ``run_dir`` equal ``result`` bit for bit."""
    _, metrics = rundir.read_metrics(run_dir / rundir.METRICS)
    assert set(metrics) == set(result.metrics)
    for name, value in result.metrics.items():
        assert np.array_equal(metrics[name], value, equal_nan=True), name
    best = rundir.read_best(run_dir / rundir.BEST)
    assert np.array_equal(best["genomes"], result.best_genomes)
    assert np.array_equal(best["fitness"], result.best_fitness)


@pytest.fixture(scope="module")
def cma_one_device():
    """The reference: CMA-ES in this process on its one CPU device."""
    assert jax.device_count() == 1
    return evolve("toy-reach", sweep={"env.speed": SPEEDS}, **CMA)


def _plan(requested, pop, n_global=4, n_local=4, n_processes=1):
    return sharding.plan_devices(
        requested, pop, n_global=n_global, n_local=n_local, n_processes=n_processes
    )


def test_plan_devices_defaults_to_every_device_of_every_process():
    assert _plan(None, 8) == 4
    assert _plan(2, 8) == 2
    assert _plan(None, 8, n_global=4, n_local=2, n_processes=2) == 4
    assert _plan(2, 8, n_global=4, n_local=2, n_processes=2) == 2


@pytest.mark.parametrize(
    ("requested", "pop", "counts", "message"),
    [
        (8, 8, (4, 4, 1), "devices=8 but only 4 local device(s) exist; use --devices 1..4"),
        (None, 6, (4, 4, 1), "pop 6 is not divisible by the 4 devices it is sharded over, nor are the 1 seeds or 1 sweep points; use a multiple of 4 (e.g. --pop 4 or 8, or --seeds 4) or --devices 3"),
        (3, 8, (4, 2, 2), "devices=3 must be a multiple of the 2 processes and at most their 4 devices; use --devices 2, 4 or leave it unset"),
        (6, 12, (4, 2, 2), "devices=6 must be a multiple of the 2 processes"),
        (None, 10, (4, 2, 2), "pop 10 is not divisible by the 4 devices"),
    ],
)  # fmt: skip
def test_plan_devices_refuses_bad_counts_in_one_line(requested, pop, counts, message):
    n_global, n_local, n_processes = counts
    with pytest.raises(ValueError) as err:
        _plan(requested, pop, n_global, n_local, n_processes)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_mesh_on_this_process_devices():
    mesh = sharding.make_mesh(1)
    assert mesh.axis_names == (sharding.POP_AXIS,) and mesh.devices.shape == (1,)
    assert sharding.mesh_devices(1) == jax.local_devices()[:1]
    assert sharding.check_devices(None, 8) == 1
    x = jax.device_put(
        np.arange(8.0, dtype=np.float32), sharding.along_population(mesh, 0)
    )
    assert x.sharding.spec == jax.sharding.PartitionSpec(sharding.POP_AXIS)
    assert sharding.replicated(mesh).is_fully_replicated


def test_forced_devices_and_pool_size():
    assert sharding.forced_host_devices("") == 1
    flags = "--xla_foo=1 --xla_force_host_platform_device_count=4"
    assert sharding.forced_host_devices(flags) == 4
    assert sharding.cpu_pool_size(4, cores=2) == 10
    assert sharding.cpu_pool_size(1, cores=16) == 16


def test_host_device_env_replaces_the_device_count():
    base = {"XLA_FLAGS": "--xla_force_host_platform_device_count=8 --xla_foo=1"}
    env = sharding.host_device_env(2, base)
    assert env["XLA_FLAGS"] == "--xla_foo=1 --xla_force_host_platform_device_count=2"
    assert env["NPROC"] == str(sharding.cpu_pool_size(2))
    assert env["JAX_PLATFORMS"] == "cpu"
    assert base["XLA_FLAGS"].startswith("--xla_force_host_platform_device_count=8")
    with pytest.raises(ValueError, match="n_devices must be >= 1"):
        sharding.host_device_env(0)


def test_importing_the_runner_sizes_the_cpu_pool_before_jax_starts():
    code = (
        "import os, json, jaxevo.runner, jax; "
        "print(json.dumps([os.environ.get('NPROC'), jax.device_count()]))"
    )
    flags = "--xla_force_host_platform_device_count=4"
    out = [
        subprocess.run(
            [sys.executable, "-c", code],
            env=subprocess_env(XLA_FLAGS=flags, **extra),
            capture_output=True,
            timeout=TIMEOUT_S,
            check=True,
        ).stdout
        for extra in ({}, {"NPROC": "7"})
    ]
    assert json.loads(out[0]) == [str(sharding.cpu_pool_size(4)), 4]
    assert json.loads(out[1]) == ["7", 4]  # an explicit NPROC is left alone


@cpu_only("fake CPU devices / processes equal one device bit for bit")
def test_cmaes_on_four_fake_devices_finishes_and_equals_one_device(
    tmp_path, cma_one_device
):
    out = tmp_path / "four"
    env = subprocess_env(XLA_FLAGS="--xla_force_host_platform_device_count=4")
    proc = subprocess.run(
        [sys.executable, "-m", "jaxevo", *CMA_ARGS, "--out", str(out)],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        timeout=TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    assert json.loads((out / rundir.SUMMARY).read_text())["devices"] == 4
    assert_same_as(out, cma_one_device)


# SNES on toy-reach, 2 speeds x 4 seeds, pop 6: 4 devices divide only the seeds, 2 devices
# with pop 5 and 1 seed only the sweep points.
FALLBACK_RUNS = {
    "seeds": dict(pop_size=6, seeds=4, devices=4),
    "sweep points": dict(pop_size=5, seeds=1, devices=2),
}
FALLBACK = dict(generations=4, strategy="snes", chunk=2, sweep={"env.speed": SPEEDS})


def test_plan_falls_back_to_seeds_then_sweep_points():
    assert sharding.shard_axis(4, 8, 3, 1) == 2
    assert sharding.shard_axis(4, 6, 4, 1) == 1
    assert sharding.shard_axis(2, 5, 1, 2) == 0
    assert sharding.shard_axis(4, 6, 3, 2) is None
    assert (
        sharding.plan_devices(None, 6, n_global=4, n_local=4, n_processes=1, n_seeds=4)
        == 4
    )


@cpu_only("fake CPU devices / processes equal one device bit for bit")
def test_seed_and_sweep_sharding_equal_one_device_bit_for_bit(tmp_path):
    code = (
        "import json, sys; from jaxevo.runner import evolve; "
        "runs = json.loads(sys.argv[1]); base = json.loads(sys.argv[2]); "
        "[evolve('toy-reach', out=sys.argv[3] + '/' + name, **base, **kw) "
        "for name, kw in runs.items()]"
    )
    env = subprocess_env(XLA_FLAGS="--xla_force_host_platform_device_count=4")
    proc = subprocess.run(
        [sys.executable, "-c", code, json.dumps(FALLBACK_RUNS), json.dumps(FALLBACK),
         str(tmp_path)],
        env=env, cwd=tmp_path, capture_output=True, timeout=TIMEOUT_S,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    for name, kw in FALLBACK_RUNS.items():
        summary = json.loads((tmp_path / name / rundir.SUMMARY).read_text())
        assert summary["devices"] == kw["devices"]
        assert summary["sharded_over"] == name
        one = {k: v for k, v in kw.items() if k != "devices"}
        assert_same_as(tmp_path / name, evolve("toy-reach", **FALLBACK, **one))
