"""Several processes in one run through jax.distributed (jaxevo.runner.distributed).

Two ``jaxevo run`` processes on this machine, 2 fake CPU devices each, joined through a
coordinator on 127.0.0.1, evolve CMA-ES over 2 sweep points x 2 replications with the
population sharded over all 4 devices. Their run directory (written by process 0 only)
is bit-identical to the 1-device run in this process: the SPMD program is the one a
single process compiles for 4 devices, and the only cross-process operation, the
all-gather of the evaluation results, moves bits without arithmetic. Process 1 prints
nothing. Every subprocess runs under a timeout, so a hang fails instead of blocking CI.
"""

import argparse
import contextlib
import json
import socket
import subprocess
import sys

import jax
import numpy as np
import pytest

from jaxevo import cli
from jaxevo.runner import distributed, evolve, rundir, sharding
from tests.backend import cpu_only
from tests.run.test_sharding import (
    CMA,
    CMA_ARGS,
    SPEEDS,
    TIMEOUT_S,
    assert_same_as,
    subprocess_env,
)


def _free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cma_reference():
    """CMA-ES in this process on its one CPU device."""
    assert jax.process_count() == 1 and jax.device_count() == 1
    return evolve("toy-reach", sweep={"env.speed": SPEEDS}, **CMA)


def _run_two_processes(tmp_path, out, extra_args=()):
    port = _free_port()
    env = sharding.host_device_env(2, subprocess_env())
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "jaxevo",
                *CMA_ARGS,
                "--out",
                str(out),
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                "2",
                "--process-id",
                str(i),
                *extra_args,
            ],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )  # fmt: skip
        for i in range(2)
    ]
    outputs = []
    try:
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
            outputs.append((proc.returncode, stdout.decode(), stderr.decode()))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    return outputs


@cpu_only("fake CPU devices / processes equal one device bit for bit")
def test_two_processes_equal_one_device(tmp_path, cma_reference):
    out = tmp_path / "two"
    (rc0, stdout0, err0), (rc1, stdout1, err1) = _run_two_processes(tmp_path, out)
    assert rc0 == 0, err0[-2000:]
    assert rc1 == 0, err1[-2000:]
    assert f"run directory: {out}" in stdout0
    assert "run directory" not in stdout1 and "task toy-reach" not in stdout1
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert summary["devices"] == 4
    assert_same_as(out, cma_reference)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        rundir.BEST, rundir.CHECKPOINTS, rundir.CONFIG, rundir.METRICS,
        rundir.PLOTS, rundir.SUMMARY,
    ]  # fmt: skip
    lines = (out / rundir.METRICS).read_text().splitlines()
    assert len(lines) == 1 + 8 * 2 * 2  # written once, not once per process
    assert not np.isnan(cma_reference.metrics["best"]).any()


def test_make_cluster_checks_every_field():
    assert distributed.make_cluster(None) is None
    assert distributed.make_cluster("10.0.0.1:1234", "2", "1") == (
        distributed.Cluster("10.0.0.1:1234", 2, 1)
    )
    assert distributed.make_cluster("auto") == distributed.Cluster("auto")
    bad = {
        (None, 2, 0): "need --coordinator HOST:PORT",
        ("10.0.0.1", 2, 0): "--coordinator must be HOST:PORT",
        ("h:99999", 2, 0): "--coordinator must be HOST:PORT",
        ("h:1234", None, 0): "needs --num-processes N and --process-id I",
        ("h:1234", 2, 2): "--process-id must be in 0..1, got 2",
        ("h:1234", 0, 0): "--num-processes must be >= 1, got 0",
        ("h:1234", "two", 0): "--num-processes must be an integer, got 'two'",
    }
    for args, message in bad.items():
        with pytest.raises(ValueError, match=message.replace(".", r"\.")) as err:
            distributed.make_cluster(*args)
        assert "\n" not in str(err.value)


def test_flags_override_the_environment():
    env = {
        distributed.ENV_COORDINATOR: "10.0.0.1:1234",
        distributed.ENV_NUM_PROCESSES: "4",
        distributed.ENV_PROCESS_ID: "3",
    }
    assert distributed.from_env(env) == distributed.Cluster("10.0.0.1:1234", 4, 3)
    assert distributed.from_env({}) is None
    parser = argparse.ArgumentParser()
    distributed.add_arguments(parser)
    args = parser.parse_args(["--process-id", "1"])
    assert distributed.from_args(args, env) == distributed.Cluster(
        "10.0.0.1:1234", 4, 1
    )
    assert distributed.from_args(parser.parse_args([]), {}) is None


def test_initialize_refuses_to_start_after_jax(capsys):
    jax.devices()  # the backend exists from here on
    assert distributed.initialize(None) is False
    with pytest.raises(ValueError, match="must start before JAX runs anything"):
        distributed.initialize(distributed.Cluster("127.0.0.1:1234", 2, 0))
    assert not distributed.is_initialized() and distributed.is_primary()
    assert distributed.describe() == "process 0 of 1, 1 device(s), 1 local"
    code = cli.main(["run", "toy-reach", "--coordinator", "nowhere", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == cli.EXIT_USAGE
    assert err.startswith("jaxevo: error: --coordinator must be HOST:PORT") and (
        "\n" not in err
    )
