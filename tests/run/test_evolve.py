"""The runner: sweeps and replications as vmapped axes equal separate runs, resume equals
an uninterrupted run (in-process interruption, corrupt latest checkpoint, SIGKILL in a
subprocess), 4 fake CPU devices equal 1, NaN fitness never spreads, the toy task learns.

Every comparison is bit-exact (np.array_equal) unless stated otherwise. One small config
(toy-reach, SNES, pop 8, chunk 4) is reused so that one compiled program serves most runs.
"""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from jaxevo import checkpoint
from jaxevo.runner import evolve, load_config, make_config, resume, rundir
from jaxevo.tasks import EvalResult, Task
from tests.backend import cpu_only
from tests.cli_checks import inherited_xla_flags

ROOT = Path(__file__).resolve().parents[2]
KW = dict(generations=12, pop_size=8, strategy="snes", chunk=4)
SPEEDS = ["0.1", "0.15", "0.2"]
N_SEEDS = 4


def _assert_same_run(a_metrics, b_metrics, a_genomes=None, b_genomes=None):
    assert set(a_metrics) == set(b_metrics)
    for name in a_metrics:
        assert np.array_equal(a_metrics[name], b_metrics[name], equal_nan=True), name
    if a_genomes is not None:
        assert np.array_equal(a_genomes, b_genomes)


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env.update(
        PYTHONPATH=str(ROOT),
        JAX_PLATFORMS="cpu",
        XLA_FLAGS=inherited_xla_flags(),
        **extra,
    )
    return env


@pytest.fixture(scope="module")
def cache_env(tmp_path_factory):
    """Subprocess environment sharing one persistent compilation cache."""
    cache = tmp_path_factory.mktemp("jax_cache")
    return _env(
        JAX_COMPILATION_CACHE_DIR=str(cache),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
    )


@pytest.fixture(scope="module")
def single_runs():
    """The 12 separate runs: one sweep value and one seed each."""
    return {
        (s, r): evolve("toy-reach", seeds=[r], overrides={"env.speed": v}, **KW)
        for s, v in enumerate(SPEEDS)
        for r in range(N_SEEDS)
    }


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    """3 sweep values x 4 seeds in one call, into a run directory."""
    out = tmp_path_factory.mktemp("sweep") / "run"
    result = evolve(
        "toy-reach", seeds=N_SEEDS, sweep={"env.speed": SPEEDS}, out=out, **KW
    )
    return result, out


@cpu_only("a sweep in one call equals separate runs bit for bit")
def test_sweep_3x4_in_one_call_equals_12_separate_runs(sweep_run, single_runs):
    result, _ = sweep_run
    assert result.best_genomes.shape == (3, N_SEEDS, 30)
    for (s, r), single in single_runs.items():
        _assert_same_run(
            {k: v[:, s, r] for k, v in result.metrics.items()},
            {k: v[:, 0, 0] for k, v in single.metrics.items()},
            result.best_genomes[s, r],
            single.best_genomes[0, 0],
        )
    assert result.points == [{"env.speed": v} for v in SPEEDS]
    # the sweep changed something: different speeds, different fitness
    assert not np.array_equal(
        result.metrics["best"][:, 0], result.metrics["best"][:, 2]
    )


@cpu_only("a sweep in one call equals separate runs bit for bit")
def test_strategy_param_sweep_equals_separate_runs():
    sweep = evolve(
        "toy-reach", seeds=[1], sweep={"strategy.lr_mean": ["0.5", "1"]}, **KW
    )
    for s, value in enumerate(["0.5", "1"]):
        single = evolve(
            "toy-reach", seeds=[1], overrides={"strategy.lr_mean": value}, **KW
        )
        _assert_same_run(
            {k: v[:, s] for k, v in sweep.metrics.items()},
            {k: v[:, 0] for k, v in single.metrics.items()},
            sweep.best_genomes[s],
            single.best_genomes[0],
        )
    assert float(sweep.states.params.lr_mean[1, 0]) == 1.0
    assert not np.array_equal(sweep.best_genomes[0], sweep.best_genomes[1])


def test_run_directory_is_complete(sweep_run):
    result, out = sweep_run
    names, parsed = rundir.read_metrics(out / rundir.METRICS)
    header = (out / rundir.METRICS).read_text().splitlines()[0].split(",")
    assert header == [
        "replication", "sweep_point", "generation", "best", "mean", "std",
        "best_so_far", "n_invalid", "network_size", "term_distance", "term_effort",
    ]  # fmt: skip
    _assert_same_run(parsed, result.metrics)
    assert len((out / rundir.METRICS).read_text().splitlines()) == 1 + 12 * 3 * N_SEEDS
    config = json.loads((out / rundir.CONFIG).read_text())
    assert config["format"] == 1 and config["jaxevo_version"] == "0.1.0"
    assert load_config(out) == result.config
    best = rundir.read_best(out / rundir.BEST)
    assert np.array_equal(best["genomes"], result.best_genomes)
    assert np.array_equal(best["fitness"], result.best_fitness)
    assert list(best["seeds"]) == [0, 1, 2, 3]
    summary = json.loads((out / rundir.SUMMARY).read_text())
    assert summary["generations_done"] == 12 and len(summary["points"]) == 3
    point = summary["points"][1]
    assert point["values"] == {"env.speed": "0.15"}
    np.testing.assert_allclose(point["per_replication"], result.best_fitness[1])
    with Image.open(out / rundir.PLOTS / "fitness.png") as image:
        assert image.format == "PNG" and image.size[0] > 100
    ckpts = sorted(p.name for p in (out / rundir.CHECKPOINTS).iterdir())
    assert ckpts == [checkpoint.LATEST, checkpoint.PREVIOUS]
    # best_so_far is monotone and equals the strategy state's best fitness at the end
    bsf = result.metrics["best_so_far"]
    assert np.all(np.diff(bsf, axis=0) >= 0)
    assert np.array_equal(bsf[-1], result.best_fitness)


class _StopAfter:
    def __init__(self, generation):
        self.generation = generation
        self.seen = []

    def __call__(self, info):
        self.seen.append(info.generation)
        if info.generation >= self.generation:
            raise KeyboardInterrupt


def test_interrupted_then_resumed_with_other_chunk_equals_uninterrupted(
    tmp_path, single_runs
):
    out = tmp_path / "run"
    stop = _StopAfter(8)
    with pytest.raises(KeyboardInterrupt):
        evolve(
            "toy-reach", seeds=[2], overrides={"env.speed": "0.15"}, out=out,
            callbacks=[stop], **KW,
        )  # fmt: skip
    assert stop.seen == [4, 8]
    names, partial = rundir.read_metrics(out / rundir.METRICS)
    assert partial["best"].shape == (8, 1, 1)
    assert not (out / rundir.SUMMARY).exists()
    result = resume(out, chunk=3)
    reference = single_runs[(1, 2)]
    _assert_same_run(
        result.metrics, reference.metrics, result.best_genomes, reference.best_genomes
    )
    _assert_same_run(rundir.read_metrics(out / rundir.METRICS)[1], reference.metrics)
    assert load_config(out).chunk == 3


def test_extend_and_fall_back_past_a_corrupt_latest_checkpoint(
    tmp_path, single_runs, capsys
):
    out = tmp_path / "run"
    evolve(
        "toy-reach", seeds=[0], overrides={"env.speed": "0.1"}, out=out,
        progress=True, **{**KW, "generations": 8},
    )  # fmt: skip
    bar = capsys.readouterr().err
    assert "toy-reach" in bar and "gen/s" in bar and "best=" in bar
    latest = out / rundir.CHECKPOINTS / checkpoint.LATEST
    latest.write_bytes(latest.read_bytes()[:-7])  # corrupt the generation-8 checkpoint
    warnings = []
    result = resume(out, generations=12, warn=warnings.append)
    assert len(warnings) == 1 and "latest.msgpack is corrupt" in warnings[0]
    reference = single_runs[(0, 0)]
    _assert_same_run(
        result.metrics, reference.metrics, result.best_genomes, reference.best_genomes
    )
    assert load_config(out).generations == 12
    with pytest.raises(ValueError, match="already has 12 generations"):
        resume(out, generations=10)


def test_resume_before_the_first_checkpoint_starts_over(tmp_path, single_runs):
    out = tmp_path / "run"
    out.mkdir()
    config = make_config("toy-reach", seeds=[3], overrides={"env.speed": "0.2"}, **KW)
    rundir.write_json(out / rundir.CONFIG, config.to_json())
    result = resume(out)
    reference = single_runs[(2, 3)]
    _assert_same_run(
        result.metrics, reference.metrics, result.best_genomes, reference.best_genomes
    )


def test_resume_refuses_a_checkpoint_of_another_config(tmp_path):
    out = tmp_path / "run"
    evolve("toy-reach", seeds=[0], out=out, **{**KW, "generations": 4})
    data = json.loads((out / rundir.CONFIG).read_text())
    data["overrides"] = {"task.effort_weight": "0.5"}
    (out / rundir.CONFIG).write_text(json.dumps(data))
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(checkpoint.CheckpointError, match="different run config"):
        resume(out)
    after = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert before == after


def test_api_errors_before_anything_is_written(tmp_path):
    existing = tmp_path / "existing"
    evolve("toy-reach", seeds=[0], out=existing, **{**KW, "generations": 4})
    before = sorted(p.name for p in existing.iterdir())
    with pytest.raises(ValueError, match="already holds a run; use --resume"):
        evolve("toy-reach", out=existing, **KW)
    assert sorted(p.name for p in existing.iterdir()) == before
    new = tmp_path / "never"
    with pytest.raises(ValueError, match="only 1 local device"):
        evolve("toy-reach", out=new, devices=2, **KW)
    with pytest.raises(ValueError, match="evolves real genomes but task 'toy-bits'"):
        evolve("toy-bits", strategy="snes", out=new, generations=2)
    with pytest.raises(ValueError, match="both set and swept"):
        evolve(
            "toy-reach", overrides={"env.speed": 1}, sweep={"env.speed": [1, 2]},
            out=new,
        )  # fmt: skip
    with pytest.raises(ValueError, match="static"):
        evolve("toy-reach", sweep={"pop": [4, 8]}, out=new)
    with pytest.raises(ValueError, match="unknown strategy 'nope'; valid:"):
        evolve("toy-reach", strategy="nope", out=new)
    assert not new.exists()


def test_a_run_directory_has_one_writer_at_a_time(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    config = make_config("toy-reach", seeds=[0], **KW)
    rundir.write_json(out / rundir.CONFIG, config.to_json())
    with rundir.locked(out):
        with pytest.raises(ValueError, match="in use by another jaxevo process"):
            resume(out)
    assert sorted(p.name for p in out.iterdir()) == [rundir.LOCK, rundir.CONFIG]


@dataclasses.dataclass(frozen=True)
class PoisonBits(Task):
    """OneMax whose fitness is NaN when bits 0 and 1 are set, +inf when bits 2, 3 are."""

    name = "poison-bits"
    description = "test: onemax with NaN / inf individuals"
    genome_kind = "bits"
    low = None
    high = None
    strategy = "ga"

    @property
    def genome_size(self):
        return 16

    def default_params(self):
        return {"weight": jnp.ones(16, jnp.float32)}

    def evaluate(self, key, genome, params):
        bits = genome.astype(jnp.float32)
        ones = jnp.sum(bits * params["weight"])
        fitness = jnp.where(bits[0] * bits[1] > 0, jnp.nan, ones)
        fitness = jnp.where(bits[2] * bits[3] > 0, jnp.inf, fitness)
        return EvalResult(fitness, {"ones": ones}, jnp.sum(bits))


def test_nan_and_inf_fitness_never_spread():
    result = evolve(PoisonBits(), generations=10, pop_size=16, seeds=2, chunk=5)
    m = result.metrics
    assert m["n_invalid"].dtype == np.int32 and m["n_invalid"].sum() > 0
    for name in ("best", "mean", "std", "best_so_far", "term_ones"):
        assert np.all(np.isfinite(m[name])), name
    assert np.all(m["best_so_far"] <= 16)
    genomes = result.best_genomes
    assert genomes.dtype == np.uint8
    assert not np.any((genomes[..., 0] == 1) & (genomes[..., 1] == 1))
    assert not np.any((genomes[..., 2] == 1) & (genomes[..., 3] == 1))
    for leaf in jax.tree_util.tree_leaves(result.states):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            assert np.all(np.isfinite(leaf) | (np.asarray(leaf) == -np.inf))


def _toy_reach_mean_fitness():
    """Jitted genome batch -> mean toy-reach fitness over 64 fixed random starts."""
    from jaxevo_tasks.toy import TOY_REACH as task

    params = task.default_params()
    keys = jax.random.split(jax.random.key(99), 64)

    def mean_fitness(genome):
        evaluate = jax.vmap(task.evaluate, (0, None, None))
        return jnp.mean(evaluate(keys, genome, params).fitness)

    return jax.jit(jax.vmap(mean_fitness))


def toy_reach_evolved(seeds):
    """SNES, pop 8, 40 generations on toy-reach, one replication per seed: per seed the
    best genome's mean fitness over 64 random starts."""
    result = evolve("toy-reach", seeds=list(seeds), **{**KW, "generations": 40})
    return np.asarray(_toy_reach_mean_fitness()(jnp.asarray(result.best_genomes[0])))


def toy_reach_mean_gain(seeds):
    """Per seed: population mean fitness, last generation minus first."""
    result = evolve("toy-reach", seeds=list(seeds), **{**KW, "generations": 40})
    mean = np.asarray(result.metrics["mean"][:, 0])
    return mean[-1] - mean[0]


@pytest.mark.learning
def test_toy_task_learns_beyond_any_random_genome():
    """Threshold -0.35 on the mean fitness over 64 random starts: none of 256 genomes
    drawn uniformly in the task's bounds reaches it (their best is about -0.48). SNES,
    pop 8, 40 generations reaches it on 15 of 20 seeds (probe toy-reach, seeds
    1000-1019: -0.93 - -0.22, median -0.27), so the best of 4 seeds must (fails with
    probability 0.4 %); the population mean gains 0.92 - 1.91 (probe toy-reach-gain),
    asserted > 0.5 on every seed."""
    from jaxevo_tasks.toy import TOY_REACH as task

    mean_fitness = _toy_reach_mean_fitness()
    random = jax.random.uniform(
        jax.random.key(5), (256, task.genome_size), minval=task.low, maxval=task.high
    )
    threshold = -0.35
    assert float(jnp.max(mean_fitness(random))) < threshold
    result = evolve("toy-reach", seeds=[0, 1, 2, 3], **{**KW, "generations": 40})
    evolved = mean_fitness(jnp.asarray(result.best_genomes[0]))
    assert float(jnp.max(evolved)) > threshold, evolved
    mean = np.asarray(result.metrics["mean"][:, 0])
    assert (mean[-1] > mean[0] + 0.5).all(), mean[[0, -1]]


def _wait_for_rows(path, rows, proc, timeout=180.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return
        if path.exists() and path.read_text().count("\n") >= 1 + rows:
            return
        time.sleep(0.02)


def test_sigkill_mid_run_then_resume_is_bit_exact(tmp_path, cache_env):
    generations = 60
    reference_dir = tmp_path / "reference"
    reference = evolve(
        "toy-reach", seeds=[0], out=reference_dir, **{**KW, "generations": generations}
    )
    killed = tmp_path / "killed"
    cmd = [
        sys.executable, "-m", "jaxevo", "run", "toy-reach", "--generations",
        str(generations), "--pop", "8", "--seeds", "1", "--strategy", "snes",
        "--chunk", "1", "--out", str(killed), "--no-progress",
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd,
        env=cache_env,
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    _wait_for_rows(killed / rundir.METRICS, 6, proc)
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL, err.decode()[-2000:]
    done = len((killed / rundir.METRICS).read_text().splitlines()) - 1
    assert 6 <= done < generations
    resumed = subprocess.run(
        [sys.executable, "-m", "jaxevo", "run", "--resume", str(killed), "--no-progress"],
        env=cache_env, cwd=tmp_path, capture_output=True, timeout=300,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
    assert (killed / rundir.METRICS).read_bytes() == (
        reference_dir / rundir.METRICS
    ).read_bytes()
    best = rundir.read_best(killed / rundir.BEST)
    assert np.array_equal(best["genomes"], reference.best_genomes)
    assert np.array_equal(best["fitness"], reference.best_fitness)
    assert not list((killed / rundir.CHECKPOINTS).glob(f"*{checkpoint.TMP_MARK}*"))


@cpu_only("fake CPU devices / processes equal one device bit for bit")
def test_four_fake_cpu_devices_equal_one_device(tmp_path, single_runs, cache_env):
    env = dict(
        cache_env,
        XLA_FLAGS=inherited_xla_flags("--xla_force_host_platform_device_count=4"),
    )
    out = tmp_path / "four"
    base = [sys.executable, "-m", "jaxevo", "run", "toy-reach", "--generations", "12",
            "--seeds", str(N_SEEDS), "--sweep", "env.speed=" + ",".join(SPEEDS),
            "--strategy", "snes", "--chunk", "4", "--no-progress"]  # fmt: skip
    proc = subprocess.run(
        [*base, "--pop", "8", "--out", str(out)],
        env=env, cwd=tmp_path, capture_output=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    assert json.loads((out / rundir.SUMMARY).read_text())["devices"] == 4
    _, four = rundir.read_metrics(out / rundir.METRICS)
    best = rundir.read_best(out / rundir.BEST)
    for (s, r), single in single_runs.items():
        _assert_same_run(
            {k: v[:, s, r] for k, v in four.items()},
            {k: v[:, 0, 0] for k, v in single.metrics.items()},
            best["genomes"][s, r],
            single.best_genomes[0, 0],
        )
    bad = subprocess.run(
        [*base, "--pop", "6", "--seeds", "3", "--out", str(tmp_path / "bad")],
        env=env, cwd=tmp_path, capture_output=True, timeout=300,
    )  # fmt: skip
    assert bad.returncode == 2
    err = bad.stderr.decode().strip()
    assert err.count("\n") == 0 and "not divisible by the 4 devices" in err, err
    assert not (tmp_path / "bad").exists()


@dataclasses.dataclass(frozen=True)
class BadOutputs(PoisonBits):
    """Breaks the evaluate contract: a non-identifier term name or a vector fitness."""

    kind: str = "term"

    def evaluate(self, key, genome, params):
        out = super().evaluate(key, genome, params)
        if self.kind == "term":
            return out._replace(terms={"two words": out.fitness})
        return out._replace(fitness=jnp.stack([out.fitness, out.fitness]))


@pytest.mark.parametrize(
    "kind, message",
    [("term", "term name 'two words' must be an identifier"),
     ("vector", "must return a scalar fitness, got shape \\(2,\\)")],
)  # fmt: skip
def test_evaluate_contract_is_checked_before_running(tmp_path, kind, message):
    with pytest.raises(ValueError, match=message):
        evolve(BadOutputs(kind=kind), generations=2, pop_size=10, out=tmp_path / "r")
    assert not (tmp_path / "r").exists()
