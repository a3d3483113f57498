"""Run every benchmark in one process and print one table.

Usage::

    python bench/run_all.py [--quick] [--only nets,strategies] [--out DIR]
        [--neat-gpu-path DIR] [--tensorneat-path DIR] [--peer-python PY]
        [--max-seconds S]

Each benchmark module exposes ``main(argv) -> Report``; a failing benchmark is reported
as a row with its error and does not stop the others. With ``--out``, every report is
written as JSON and the table as Markdown (``results.md``) for bench/RESULTS.md; both
are rewritten after each benchmark, so a run cut short (a device's time limit) keeps
what finished. ``--max-seconds`` starts no benchmark once that many seconds have passed
and lists the ones left as skipped rows.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
import traceback
from pathlib import Path

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.common import Report, Row, device_name  # noqa: E402

BENCHES = (
    "nets",
    "strategies",
    "world2d",
    "topology",
    "organisms",
    "paper002_full",
    "qd",
)
# Extra flags that only some benchmarks take.
PATH_FLAGS = {
    "nets": "--neat-gpu-path",
    "topology": "--tensorneat-path",
    "qd": "--peer-python",
}


def _ratio(row: Row) -> str:
    if row.jaxevo is None or not row.peer:
        return "-"
    return f"{row.jaxevo / row.peer:.3g}x"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def table(reports: list[Report]) -> str:
    """One Markdown table: figure, jaxevo, peer, ratio, target, met."""
    lines = [
        "| bench | figure | jaxevo | peer | ratio | target | met | note |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for rep in reports:
        for r in rep.rows:
            met = "-" if r.met is None else ("yes" if r.met else "no")
            peer = f"{_num(r.peer)} ({r.peer_name})" if r.peer_name else "-"
            lines.append(
                f"| {rep.name} | {r.figure} | {_num(r.jaxevo)} {r.unit} | {peer} | "
                f"{_ratio(r)} | {r.target or '-'} | {met} | {r.note} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", default=",".join(BENCHES))
    parser.add_argument("--out", default=None)
    parser.add_argument("--neat-gpu-path", default=None)
    parser.add_argument("--tensorneat-path", default=None)
    parser.add_argument(
        "--peer-python", default=None, help="Python with qdax + kheperax (bench qd)"
    )
    parser.add_argument(
        "--max-seconds",
        type=float,
        default=None,
        help="start no benchmark after this many seconds (the rest become skipped rows)",
    )
    args = parser.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = sorted(set(names) - set(BENCHES))
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; valid: {', '.join(BENCHES)}")
    out = Path(args.out) if args.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    reports: list[Report] = []
    started = time.perf_counter()
    for name in names:
        elapsed = time.perf_counter() - started
        if args.max_seconds is not None and elapsed > args.max_seconds:
            rep = Report(name=name)
            note = f"not started: {elapsed:.0f} s > --max-seconds {args.max_seconds:g}"
            rep.rows.append(Row(figure="(skipped)", jaxevo=None, note=note))
            reports.append(rep)
            continue
        bench_argv = ["--quick"] if args.quick else []
        flag = PATH_FLAGS.get(name)
        path = getattr(args, flag.lstrip("-").replace("-", "_")) if flag else None
        if path:
            bench_argv += [flag, path]
        if out:
            bench_argv += ["--json", str(out / f"{name}.json")]
        print(f"## {name} {' '.join(bench_argv)}", flush=True)
        t0 = time.perf_counter()
        try:
            module = importlib.import_module(f"bench.{name}")
            reports.append(module.main(bench_argv))
        except Exception as exc:  # noqa: BLE001 - one failing bench must not stop the rest
            traceback.print_exc()
            rep = Report(name=name)
            rep.rows.append(Row(figure="(failed)", jaxevo=None, note=repr(exc)[:200]))
            reports.append(rep)
        print(f"## {name} took {time.perf_counter() - t0:.1f} s", flush=True)
        if out:
            _write(out, reports)
    text = _write(out, reports) if out else _text(reports)
    print(text)
    return 0


def _text(reports: list[Report]) -> str:
    return f"Device: {device_name()}\n\n" + table(reports)


def _write(out: Path, reports: list[Report]) -> str:
    """(Re)write results.md and all.json with the reports so far; returns the table."""
    text = _text(reports)
    (out / "results.md").write_text(text + "\n")
    (out / "all.json").write_text(json.dumps([r.to_json() for r in reports]))
    return text


if __name__ == "__main__":
    raise SystemExit(main())
