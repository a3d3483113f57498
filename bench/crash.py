"""Crash safety: SIGKILL runs at random moments and inside checkpoint writes,
resume them, and compare with an uninterrupted run bit for bit.

Each trial is one run directory of a paper task (``obstacle-avoidance``, paper 000 A1,
tiny sizes) driven through the real ``jaxevo`` command line in subprocesses. A trial
kills its run once or more, either after a random delay (seeded) or at a chosen stage of
a write, forced by hooks that this script installs in the child process:

* ``ckpt-torn-tmp``: the checkpoint's temporary file is cut to half its bytes, then the
  process dies before fsync and rename (a torn write);
* ``ckpt-before-rename``: killed with a complete temporary file, before any rename;
* ``ckpt-between-renames``: killed after ``latest`` became ``previous`` and before the
  new ``latest`` exists;
* ``best-torn-tmp`` / ``config-torn-tmp``: a torn ``best_genomes.npz`` or
  ``config.json`` temporary file;
* ``metrics-torn-append``: half of a chunk's ``metrics.csv`` rows appended, then killed.

After each kill the run continues with ``jaxevo run --resume DIR`` (or starts again when
the kill came before ``config.json`` existed); a trial counts only if at least one of its
kills landed (the process died of SIGKILL), and the finished directory must hold the
reference's ``metrics.csv`` byte for byte and the same best genomes, best fitness and
final strategy state. Children run on CPU (the property is about the host side: files,
renames, fsync), so the figure does not depend on the accelerator.

``python bench/crash.py`` runs 20 trials; ``--quick`` runs 3 on the toy task.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.common import Report, Row, arg_parser, finish  # noqa: E402

STAGES = (
    "ckpt-torn-tmp",
    "ckpt-before-rename",
    "ckpt-between-renames",
    "best-torn-tmp",
    "config-torn-tmp",
    "metrics-torn-append",
)
PAPER_ARGS = (
    "obstacle-avoidance", "--quick", "--pop", "8", "--seeds", "2",
    "--generations", "12", "--chunk", "1",
)  # fmt: skip
TOY_ARGS = (
    "toy-reach", "--pop", "8", "--seeds", "1", "--strategy", "snes",
    "--generations", "40", "--chunk", "2",
)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Kill:
    """One kill: ``stage`` (one of STAGES, at its ``nth`` occurrence in the child) or
    ``"random"``: ``delay_s`` seconds after the start, or, with ``after_generations``,
    ``delay_s`` seconds after metrics.csv shows that many generations beyond those it
    held at the start (so that the kill lands however fast the machine runs)."""

    stage: str
    nth: int = 1
    delay_s: float = 0.0
    after_generations: int | None = None


@dataclasses.dataclass
class TrialResult:
    """What one trial did: kills that landed, whether the result matched, why not."""

    kills: list[str]
    landed: int
    identical: bool
    problem: str = ""
    wall_s: float = 0.0


# ------------------------------------------------------------------ child side
def _kill_self() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _install_hooks(stage: str, nth: int) -> None:
    """Patch os.fsync / os.replace / rundir.append_metrics to die at ``stage``."""
    from jaxevo.runner import rundir

    count = {"n": 0}

    def hit() -> bool:
        count["n"] += 1
        return count["n"] == nth

    target = {
        "ckpt-torn-tmp": "latest.msgpack.tmp-",
        "best-torn-tmp": "best_genomes.npz.tmp-",
        "config-torn-tmp": "config.json.tmp-",
    }.get(stage)
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        if target is not None:
            try:
                name = os.path.basename(os.readlink(f"/proc/self/fd/{fd}"))
            except OSError:
                name = ""
            if name.startswith(target) and hit():
                os.ftruncate(fd, os.fstat(fd).st_size // 2)
                _kill_self()
        return real_fsync(fd)

    def replace(src, dst, *args, **kwargs):
        src_name, dst_name = os.path.basename(src), os.path.basename(dst)
        before = stage == "ckpt-before-rename" and src_name.startswith(
            "latest.msgpack.tmp-"
        )
        if before and hit():
            _kill_self()
        real_replace(src, dst, *args, **kwargs)
        between = stage == "ckpt-between-renames" and (src_name, dst_name) == (
            "latest.msgpack",
            "previous.msgpack",
        )
        if between and hit():
            _kill_self()

    real_append = rundir.append_metrics

    def append_metrics(path, text):
        if stage == "metrics-torn-append" and hit():
            with open(path, "a") as fh:
                fh.write(text[: len(text) // 2])
                fh.flush()
                os.fsync(fh.fileno())
            _kill_self()
        real_append(path, text)

    os.fsync = fsync
    os.replace = replace
    rundir.append_metrics = append_metrics


def child_main(argv: Sequence[str]) -> int:
    """``crash.py --child STAGE NTH -- jaxevo args``: run the CLI with kill hooks."""
    stage, nth = argv[0], int(argv[1])
    jaxevo_args = list(argv[3:])
    if stage != "none":
        _install_hooks(stage, nth)
    from jaxevo.cli import main

    return main(jaxevo_args)


# ----------------------------------------------------------------- parent side
def child_env(cache_dir: str | Path | None = None) -> dict[str, str]:
    """Environment of the children: CPU, this repository first, a shared XLA cache,
    this process's ``XLA_FLAGS`` without a forced device count (so that an ISA flag
    such as ``--xla_cpu_max_isa`` reaches the children that are compared with this
    process's results)."""
    env = dict(os.environ)
    env.update(
        XLA_FLAGS=" ".join(
            flag
            for flag in os.environ.get("XLA_FLAGS", "").split()
            if not flag.startswith("--xla_force_host_platform_device_count")
        ),
        PYTHONPATH=str(ROOT),
        JAX_PLATFORMS="cpu",
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0",
    )
    if cache_dir is not None:
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache_dir)
    env.setdefault(
        "JAX_COMPILATION_CACHE_DIR",
        os.path.join(tempfile.gettempdir(), f"jaxevo-crash-xla-cache-{os.getuid()}"),
    )
    return env


def _command(stage: str, nth: int, jaxevo_args: Sequence[str]) -> list[str]:
    return [
        sys.executable,
        str(Path(__file__).resolve()),
        "--child",
        stage,
        str(nth),
        "--",
        *jaxevo_args,
    ]


def _jaxevo_args(run_args: Sequence[str], run_dir: Path) -> list[str]:
    """Start the run, or resume it once its config.json exists."""
    if (run_dir / "config.json").exists():
        return ["run", "--resume", str(run_dir), "--no-progress"]
    return ["run", *run_args, "--out", str(run_dir), "--no-progress"]


def run_child(
    run_args: Sequence[str], run_dir: Path, env: dict, kill: Kill | None, timeout: float
) -> tuple[int, str]:
    """One child process; returns (return code, stderr tail)."""
    stage = "none" if kill is None or kill.stage == "random" else kill.stage
    nth = 1 if kill is None else kill.nth
    done = last_generation(run_dir / "metrics.csv")
    proc = subprocess.Popen(
        _command(stage, nth, _jaxevo_args(run_args, run_dir)),
        env=env,
        cwd=run_dir.parent,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    if kill is not None and kill.stage == "random":
        if kill.after_generations is not None:
            total = int(run_args[list(run_args).index("--generations") + 1])
            target = min(done + kill.after_generations, total - 2)
            _wait_for_generation(run_dir / "metrics.csv", target, proc)
        try:
            proc.wait(timeout=kill.delay_s)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err.decode(errors="replace")[-2000:]


def last_generation(metrics_csv: Path) -> int:
    """The generation of metrics.csv's last complete row (-1 if none)."""
    try:
        text = metrics_csv.read_text()
    except OSError:
        return -1
    lines = text.split("\n")[1:-1]  # header and a possibly unfinished last line off
    try:
        return int(lines[-1].split(",")[2]) if lines else -1
    except (IndexError, ValueError):
        return -1


def _wait_for_generation(metrics_csv: Path, generation: int, proc, timeout=900.0):
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if last_generation(metrics_csv) >= generation:
            return
        time.sleep(0.01)


def run_reference(run_args: Sequence[str], run_dir: Path, env: dict) -> float:
    """An uninterrupted run in a child; returns its wall seconds."""
    t0 = time.perf_counter()
    rc, err = run_child(run_args, run_dir, env, None, timeout=900)
    if rc != 0:
        raise RuntimeError(f"reference run failed ({rc}): {err}")
    return time.perf_counter() - t0


def compare(run_dir: Path, reference: Path) -> str:
    """'' when the finished run equals the reference bit for bit, else the difference."""
    from flax import serialization

    from jaxevo.checkpoint import LATEST
    from jaxevo.runner import rundir

    a, b = run_dir / rundir.METRICS, reference / rundir.METRICS
    if not a.exists() or a.read_bytes() != b.read_bytes():
        return "metrics.csv differs"
    best_a, best_b = (rundir.read_best(d / rundir.BEST) for d in (run_dir, reference))
    for name in ("genomes", "fitness", "seeds"):
        if best_a[name].tobytes() != best_b[name].tobytes():
            return f"best_genomes.npz {name} differ"

    def state(d: Path):
        import msgpack

        outer = msgpack.unpackb((d / rundir.CHECKPOINTS / LATEST).read_bytes())
        content = serialization.msgpack_restore(outer["payload"])
        return content["leaves"], content["arrays"]

    (leaves_a, arrays_a), (leaves_b, arrays_b) = state(run_dir), state(reference)
    for x, y in ((leaves_a, leaves_b), (arrays_a, arrays_b)):
        if sorted(x) != sorted(y) or any(x[k].tobytes() != y[k].tobytes() for k in x):
            return "final checkpoint state differs"
    tmp = [p.name for p in run_dir.rglob("*.tmp-*")]
    if tmp:
        return f"temporary files left: {tmp}"
    return ""


def trial(
    run_args: Sequence[str],
    run_dir: Path,
    reference: Path,
    kills: Sequence[Kill],
    env: dict,
    timeout: float = 900,
) -> TrialResult:
    """Kill a run at each of ``kills`` in turn, finish it, compare with ``reference``."""
    t0 = time.perf_counter()
    landed = 0
    labels = []
    for kill in kills:
        rc, err = run_child(run_args, run_dir, env, kill, timeout)
        label = kill.stage
        if kill.stage == "random":
            at = (
                ""
                if kill.after_generations is None
                else f"+{kill.after_generations}gen+"
            )
            label = f"random@{at}{kill.delay_s:.2f}s"
        labels.append(label)
        if rc == -signal.SIGKILL:
            landed += 1
        elif rc != 0:
            return TrialResult(labels, landed, False, f"{label}: rc {rc}: {err}")
    rc, err = run_child(run_args, run_dir, env, None, timeout)
    if rc != 0:
        return TrialResult(labels, landed, False, f"final resume: rc {rc}: {err}")
    problem = compare(run_dir, reference)
    return TrialResult(labels, landed, not problem, problem, time.perf_counter() - t0)


def plan_kills(
    n_trials: int, generations: int, seed: int, startup_s: float = 2.0
) -> list[list[Kill]]:
    """Per trial two kills, drawn from ``seed``: a staged kill (cycling through STAGES)
    or, every third trial, a kill at a random moment of the start-up (before config.json
    exists, mostly), then a kill at a random moment of the run (a random number of
    generations into the child, plus a random fraction of a second)."""
    rng = np.random.default_rng(seed)
    plans = []
    for i in range(n_trials):
        during = Kill(
            "random",
            delay_s=float(rng.uniform(0.0, 0.3)),
            after_generations=int(rng.integers(1, max(2, generations // 2))),
        )
        if i % 3 == 2:
            first = Kill("random", delay_s=float(rng.uniform(0.1, startup_s)))
        else:
            stage = STAGES[(i - i // 3) % len(STAGES)]
            nth = 1 if stage == "config-torn-tmp" else int(rng.integers(1, 3))
            first = Kill(stage, nth=nth)
        plans.append([first, during])
    return plans


def main(argv: Sequence[str] | None = None) -> Report:
    """Run the trials and report how many finished bit-identical."""
    parser = arg_parser(__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=None, help="default 20 (3 quick)")
    parser.add_argument("--workers", type=int, default=None, help="parallel trials")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    n_trials = args.trials or (3 if args.quick else 20)
    run_args = TOY_ARGS if args.quick else PAPER_ARGS
    cores = os.cpu_count() or 1
    workers = args.workers or max(1, min(4, cores // 4))
    env = child_env()
    report = Report("crash")
    with tempfile.TemporaryDirectory(prefix="jaxevo-crash-") as tmp:
        tmp = Path(tmp)
        run_reference(run_args, tmp / "warmup", env)  # fills the XLA cache
        ref_wall = run_reference(run_args, tmp / "reference", env)
        generations = int(run_args[run_args.index("--generations") + 1])
        plans = plan_kills(n_trials, generations, args.seed)
        with ThreadPoolExecutor(workers) as pool:
            results = list(
                pool.map(
                    lambda ip: trial(
                        run_args, tmp / f"trial{ip[0]}", tmp / "reference", ip[1], env
                    ),
                    enumerate(plans),
                )
            )
    for i, res in enumerate(results):
        status = "identical" if res.identical else f"DIFFERENT: {res.problem}"
        print(f"trial {i}: kills {res.kills} ({res.landed} landed): {status}")
    good = sum(r.identical and r.landed > 0 for r in results)
    landed = sum(r.landed for r in results)
    unkilled = sum(r.landed == 0 for r in results)
    task = run_args[0]
    report.add(
        Row(
            f"{task}: runs SIGKILLed then resumed, bit-identical to uninterrupted",
            float(good),
            unit=f"of {n_trials}",
            target=f"{n_trials}/{n_trials}",
            met=good == n_trials,
            note=(
                f"{landed} kills landed ({unkilled} runs never killed count as "
                f"failures); reference run {ref_wall:.1f} s; CPU children"
            ),
        )
    )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        sys.exit(child_main(sys.argv[2:]))
    main()
