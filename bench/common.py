"""Shared benchmark helpers: warm-up excluded, block_until_ready, device named.

Every benchmark in bench/ times a jitted callable with ``time_call`` and reports rows
through ``Report`` so that bench/run_all.py can print one table and write JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import jax


def device_name() -> str:
    """Human-readable name of the default device (e.g. 'NVIDIA H100 80GB HBM3' or 'cpu')."""
    dev = jax.devices()[0]
    kind = getattr(dev, "device_kind", dev.platform)
    if dev.platform == "cpu":
        return (
            f"cpu ({platform.processor() or platform.machine()}, {_cpu_count()} cores)"
        )
    return f"{kind} x{jax.device_count()}"


def _cpu_count() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def block(tree: Any) -> Any:
    """Wait for every array in a pytree."""
    return jax.tree_util.tree_map(
        lambda x: x.block_until_ready() if hasattr(x, "block_until_ready") else x, tree
    )


def time_call(
    fn: Callable[[], Any], *, repeats: int = 5, min_time: float = 0.2
) -> tuple[float, float]:
    """Time ``fn()``; returns (compile_plus_first_call_s, best_seconds_per_call).

    The first call (compilation) is excluded from the measurement. Each timed sample runs
    ``fn`` enough times to last at least ``min_time`` seconds; the best sample is reported.
    """
    t0 = time.perf_counter()
    block(fn())
    first = time.perf_counter() - t0
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            out = fn()
        block(out)
        dt = time.perf_counter() - t0
        if dt >= min_time or n >= 1 << 20:
            break
        n *= 2
    best = dt / n
    for _ in range(repeats - 1):
        t0 = time.perf_counter()
        for _ in range(n):
            out = fn()
        block(out)
        best = min(best, (time.perf_counter() - t0) / n)
    return first, best


def cpu_seconds_per_call(fn: Callable[[], Any], *, repeats: int = 3) -> float:
    """Best process CPU seconds (all threads) per ``fn()`` call, warm-up excluded.

    On a shared, loaded CPU the wall time says more about the neighbours than about the
    code; ``cores / cpu_seconds`` is the rate the code would reach with every core to
    itself (an upper bound when threads wait on each other).
    """
    block(fn())
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        block(fn())
        best = min(best, time.process_time() - t0)
    return best


def cpu_load_note() -> str:
    """'load 1.2 on 2 cores' (the 1-minute load average), for CPU rows."""
    import os

    return f"load {os.getloadavg()[0]:.1f} on {_cpu_count()} cores"


@dataclass
class Row:
    """One measured figure: what, ours, a peer's, the unit, and the target if any."""

    figure: str
    jaxevo: float | None
    peer: float | None = None
    peer_name: str = ""
    unit: str = ""
    target: str = ""
    met: bool | None = None
    note: str = ""


@dataclass
class Report:
    """A benchmark's rows plus where and when they were measured."""

    name: str
    device: str = field(default_factory=device_name)
    date: str = field(default_factory=lambda: datetime.date.today().isoformat())
    jax_version: str = jax.__version__
    rows: list[Row] = field(default_factory=list)

    def add(self, row: Row) -> None:
        self.rows.append(row)
        print(format_row(row), flush=True)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "device": self.device,
            "date": self.date,
            "jax": self.jax_version,
            "rows": [asdict(r) for r in self.rows],
        }


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.3g}"


def format_row(row: Row) -> str:
    ratio = ""
    if row.jaxevo is not None and row.peer:
        ratio = f" ratio={row.jaxevo / row.peer:.3g}x"
    met = "" if row.met is None else (" MET" if row.met else " MISSED")
    peer = f" peer[{row.peer_name}]={_fmt(row.peer)}" if row.peer_name else ""
    target = f" target={row.target}" if row.target else ""
    return (
        f"{row.figure}: jaxevo={_fmt(row.jaxevo)} {row.unit}{peer}{ratio}{target}{met}"
    )


def arg_parser(description: str) -> argparse.ArgumentParser:
    """Common flags: --quick (small sizes, for CPU smoke runs) and --json PATH."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help="small sizes only")
    parser.add_argument("--json", default=None, help="write the report as JSON here")
    return parser


def finish(report: Report, json_path: str | None) -> None:
    """Print the header line and write JSON if asked."""
    print(
        f"# {report.name} on {report.device}, jax {report.jax_version}, {report.date}"
    )
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(report.to_json(), fh, indent=1)
