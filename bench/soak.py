"""Soak: run a paper task for a long time (``--minutes``, or a number of
``--generations``) into a run directory, with checkpoints and metrics written after
every chunk, and sample host and device memory at intervals: they must stay flat (no
growth from callbacks, logging or checkpoints).

Sampled after every chunk: host resident memory (``/proc/self/statm``; peak RSS from
``resource`` where that is missing), device memory in use (``memory_stats()``; None on
CPU) and the number of live device arrays. Growth is measured from the first sample
after warm-up (a fifth of the run) to the last. The metrics history that the runner
keeps for checkpoints grows by design, by (metrics x sweep points x seeds) float32 per
generation; its size is reported beside the growth.

    python bench/soak.py --minutes 60            # the hour-long soak
    python bench/soak.py --generations 20000
    python bench/soak.py --quick                 # CPU smoke run (< 2 minutes)
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.common import Report, Row, arg_parser, finish  # noqa: E402
from jaxevo.runner import evolve  # noqa: E402

MB = 2.0**20


def host_rss_bytes() -> int:
    """Current resident set size of this process (peak RSS if /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def device_bytes_in_use() -> int | None:
    """Bytes in use on the first device, None where the backend does not say (CPU)."""
    try:
        stats = jax.local_devices()[0].memory_stats()
    except Exception:
        return None
    return None if not stats else int(stats.get("bytes_in_use", 0))


class Sampler:
    """Host callback: one memory sample after every chunk, printed every ``every_s``."""

    def __init__(self, deadline: float | None, every_s: float):
        self.samples: list[dict] = []
        self.deadline = deadline
        self.every_s = every_s
        self.last_print = 0.0
        self.t0 = time.perf_counter()

    def __call__(self, info) -> None:
        now = time.perf_counter() - self.t0
        sample = {
            "t": now,
            "generation": info.generation,
            "rss": host_rss_bytes(),
            "device": device_bytes_in_use(),
            "arrays": len(jax.live_arrays()),
        }
        self.samples.append(sample)
        if now - self.last_print >= self.every_s:
            self.last_print = now
            device = "-" if sample["device"] is None else f"{sample['device'] / MB:.1f}"
            print(
                f"t={now:7.1f}s gen={info.generation:7d} host_rss={sample['rss'] / MB:8.1f}"
                f" MB device={device} MB live_arrays={sample['arrays']}",
                flush=True,
            )
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            raise _TimeUp


class _TimeUp(Exception):
    pass


def growth(samples: list[dict], key: str) -> tuple[float | None, dict, dict]:
    """(last - first sample after warm-up) of ``key``, and those two samples."""
    start = samples[len(samples) // 5]
    end = samples[-1]
    if start[key] is None or end[key] is None:
        return None, start, end
    return float(end[key] - start[key]), start, end


def main(argv: Sequence[str] | None = None) -> Report:
    """Run the soak and report host / device memory growth and live-array growth."""
    parser = arg_parser(__doc__.split("\n")[0])
    parser.add_argument("--task", default="obstacle-avoidance")
    parser.add_argument("--minutes", type=float, default=None, help="default 2.5")
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--pop", type=int, default=None)
    parser.add_argument("--seeds", type=int, default=None)
    parser.add_argument("--chunk", type=int, default=None)
    parser.add_argument("--every", type=float, default=None, help="print every s")
    args = parser.parse_args(argv)
    if args.quick:
        pop, seeds, chunk = args.pop or 16, args.seeds or 2, args.chunk or 1
        minutes = args.minutes if args.minutes is not None else 1.0
    else:
        pop, seeds, chunk = args.pop or 256, args.seeds or 8, args.chunk or 5
        minutes = args.minutes if args.minutes is not None else 2.5
    if args.generations is not None:
        generations, deadline = args.generations, None
    else:
        generations = 10**7
        deadline = time.perf_counter() + 60.0 * minutes
    every = args.every or (10.0 if args.quick else 30.0)
    sampler = Sampler(deadline, every)
    report = Report("soak")
    with tempfile.TemporaryDirectory(prefix="jaxevo-soak-") as tmp:
        t0 = time.perf_counter()
        try:
            evolve(
                args.task,
                out=Path(tmp) / "run",
                quick=True,
                pop_size=pop,
                seeds=seeds,
                generations=generations,
                chunk=chunk,
                callbacks=[sampler],
            )
        except _TimeUp:
            pass
        wall = time.perf_counter() - t0
    samples = sampler.samples
    if len(samples) < 5:
        raise RuntimeError(f"only {len(samples)} chunks ran; give more --minutes")
    done = samples[-1]["generation"]
    rate = (done - samples[0]["generation"]) / (samples[-1]["t"] - samples[0]["t"])
    rss, start, end = growth(samples, "rss")
    history_mb = (end["generation"] - start["generation"]) * 10 * seeds * 4 / MB
    setup = f"{args.task} --quick --pop {pop} --seeds {seeds} --chunk {chunk}"
    note = (
        f"{setup}; {done} generations in {wall:.0f} s; gen {start['generation']} -> "
        f"{end['generation']}, {len(samples)} samples"
    )
    report.add(Row("generations per second", rate, unit="gen/s", note=setup))
    report.add(
        Row(
            "host RSS growth after warm-up",
            rss / MB,
            unit="MB",
            target=f"< 10 MB + metrics history ({history_mb:.2f} MB)",
            met=rss / MB < 10.0 + history_mb,
            note=f"{start['rss'] / MB:.0f} -> {end['rss'] / MB:.0f} MB; {note}",
        )
    )
    device, dstart, dend = growth(samples, "device")
    report.add(
        Row(
            "device memory growth after warm-up",
            None if device is None else device / MB,
            unit="MB",
            target="< 1 MB",
            met=None if device is None else device / MB < 1.0,
            note="not reported by the CPU backend"
            if device is None
            else f"{dstart['device'] / MB:.1f} -> {dend['device'] / MB:.1f} MB",
        )
    )
    arrays, astart, aend = growth(samples, "arrays")
    report.add(
        Row(
            "live device arrays growth after warm-up",
            arrays,
            unit="arrays",
            target="0",
            met=arrays == 0,
            note=f"{astart['arrays']} -> {aend['arrays']}",
        )
    )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
