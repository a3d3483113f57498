"""``jaxevo reproduce``: run the four papers' experiments and write the report.

``jaxevo reproduce PAPER|all [--scale paper|quick|tiny] [--out DIR]`` runs the
experiments of ``jaxevo.reproduce.experiments`` one after the other into run
directories under ``DIR`` (finished ones are kept), then regenerates the report from
every run directory found there: the document (``docs/REPRODUCTION.md`` at paper
scale, ``DIR/REPRODUCTION.md`` otherwise), its figures (``img/`` beside it) and
``reproduction.json`` beside it, every value the document prints. ``--only NAME,...``
runs a subset, ``--report-only`` none. ``jaxevo.reproduce.report.render`` turns the JSON back into the
document byte for byte.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxevo.reproduce.experiments import PAPERS, SCALES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``reproduce`` subcommand's arguments."""
    parser.add_argument("paper", choices=(*PAPERS, "all"), help="paper id or all")
    parser.add_argument("--scale", choices=SCALES, default="paper")
    parser.add_argument(
        "--out", help="folder of the run directories (default runs/reproduce-SCALE)"
    )
    parser.add_argument(
        "--doc",
        help="the report (default docs/REPRODUCTION.md at paper scale, else "
        "OUT/REPRODUCTION.md); figures go to img/ beside it",
    )
    parser.add_argument(
        "--only",
        default="",
        metavar="NAME,...",
        help="run only these experiments (names as in OUT/PAPER/NAME); the report "
        "still covers every run directory found",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="only regenerate the report"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def default_doc(scale: str, out: Path) -> Path:
    """Where the report goes by default."""
    if scale == "paper":
        return Path(__file__).resolve().parents[2] / "docs" / "REPRODUCTION.md"
    return out / "REPRODUCTION.md"


def main(args: argparse.Namespace, log=print) -> int:
    """Run (unless ``--report-only``) and report; returns the exit code."""
    from jaxevo.reproduce import report, runs
    from jaxevo.reproduce.experiments import experiments

    papers = PAPERS if args.paper == "all" else (args.paper,)
    out = Path(args.out) if args.out else Path("runs") / f"reproduce-{args.scale}"
    doc = Path(args.doc) if args.doc else default_doc(args.scale, out)
    chosen = experiments(args.scale, papers)
    only = [name for name in args.only.split(",") if name]
    unknown = sorted(set(only) - {e.name for e in chosen})
    if unknown:
        raise ValueError(
            f"--only: unknown experiment(s) {', '.join(unknown)}; valid: "
            + ", ".join(e.name for e in chosen)
        )
    if not args.report_only:
        for exp in chosen:
            if not only or exp.name in only:
                runs.run_experiment(exp, out, progress=not args.no_progress, log=log)
    values = report.collect(out, args.scale, img_dir=doc.parent / "img")
    report.write(values, doc)
    log(f"reproduce: wrote {doc} and {doc.with_name(report.VALUES)}")
    return 0
