"""Paper 003 D3 in the report: the organisms' online runs, their claims and gaits.

The thesis (section 4.3) describes one or two runs per organism by their fitness and
by reading the recorded joint angles. Each claim becomes a count over our
replications (``jaxevo.analysis.gait`` reads the hinge traces of the best slot of the
generation the thesis names; it counts generations from 1, our index is one less):

- snake: it crawls after 2 generations (the best of generation 2 moves >= 5 cm);
- quadruped (run 1, 5 exploitation steps): at generation 2 the spine modules 1 and 4
  move in anti-phase, the front feet 2 and 3 and the diagonal 3 and 6 in phase; at
  generation 10 the diagonal 3 and 6 no longer in phase;
- random organism: at generation 14 module 1 is a passive "appendix" (its commands
  barely move, its hinge is moved by the others) and module 6 a stiff "backbone"
  (commands and hinge still), while most of modules 2-5 do the work;
- disrupted organism: after undocking at generation 11 the 3-module part's fitness
  collapses below the organism's of generation 10, the 2-module part is back at that
  level by generation 14, and the 3-module part scores again by generation 20.

A count is *reproduced* when at least half of the replications show it,
*qualitative only* when at least one does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.analysis.gait import STILL, amplitude, best_slot_traces, phase_relation
from jaxevo.reproduce import report as R

CRAWL = 0.5  # STRAIGHTON of 5 cm
# (paper id a, paper id b, generation, relations that satisfy the thesis)
QUADRUPED_PAIRS = (
    ("spine 1-4", 1, 4, 2, ("anti-phase",)),
    ("front feet 2-3", 2, 3, 2, ("in phase",)),
    ("diagonal 3-6", 3, 6, 2, ("in phase",)),
    ("diagonal 3-6", 3, 6, 10, ("anti-phase", "out of phase")),  # both moving
    ("rear feet 6-7", 6, 7, 10, ("anti-phase", "out of phase")),
)
TABLE_PAIRS = ((1, 4), (2, 3), (3, 6), (6, 7), (2, 6), (3, 7))
QUIET_DEG = 90.0 * STILL  # commands moving less than this (degrees, std) are quiet


def _records(run: R.Run) -> dict[str, np.ndarray]:
    from jaxevo_tasks.organism import ONLINE_RECORDS

    with np.load(run.path / ONLINE_RECORDS) as data:
        return {k: np.asarray(data[k]) for k in data.files}


def _count_row(claim, paper, hits, run, extra="") -> dict[str, Any]:
    n = len(hits)
    count = float(np.sum(hits))
    return R.row(
        claim,
        paper,
        [count],
        run,
        f"reproduced: >= {(n + 1) // 2} of {n}, qualitative: >= 1",
        R.band_verdict(count, ((n + 1) // 2, n), (1, n)),
        digits=0,
        statistic=f"replications of {n}",
        extra=extra,
    )


def _generation(records, g: int) -> int:
    """Thesis generation g (from 1) as an index, clipped to the run."""
    return min(g, records["fitness"].shape[1]) - 1


def _snake(run: R.Run) -> list[dict[str, Any]]:
    best = np.asarray(run.metrics["best"])[:, 0, :]
    g = min(2, best.shape[0]) - 1
    return [
        _count_row(
            "D3 snake: the best organism of generation 2 moves forward >= 5 cm "
            "(STRAIGHTON >= 0.5)",
            "crawls after 2 generations",
            best[g] >= CRAWL,
            run,
            R._fmt_spread("final best STRAIGHTON", R.spread(run.final_best()), 2),
        )
    ]


def _relations(records, a: int, b: int, g: int) -> list[dict[str, Any]]:
    traces = best_slot_traces(records, _generation(records, g))["hinge"]
    return [phase_relation(h[:, a - 1], h[:, b - 1]) for h in traces]


def _quadruped(run: R.Run, label: str) -> tuple[list, dict]:
    records = _records(run)
    rows = []
    for name, a, b, g, wanted in QUADRUPED_PAIRS:
        found = _relations(records, a, b, g)
        rows.append(
            _count_row(
                f"D3 quadruped ({label}), generation {g}: {name} {' / '.join(wanted)}",
                "thesis, run 1 (figures 4.27-4.37)",
                [f["relation"] in wanted for f in found],
                run,
                "relations: " + ", ".join(f["relation"] for f in found),
            )
        )
    header = ["pair (paper ids)", "generation", "relation per replication", "r"]
    cells = []
    for a, b in TABLE_PAIRS:
        for g in (2, 10):
            found = _relations(records, a, b, g)
            r = [f["correlation"] for f in found]
            cells.append(
                [
                    f"{a}-{b}",
                    str(g),
                    ", ".join(f["relation"] for f in found),
                    ", ".join(f"{x:+.2f}" for x in r),
                ]
            )
    table = {
        "kind": "grid",
        "caption": f"D3 quadruped ({label}): phase relations of the hinge traces "
        "of the best organism of the generation (r: correlation), per replication.",
        "header": header,
        "rows": cells,
    }
    return rows, table


def _random(run: R.Run) -> tuple[list, dict]:
    records = _records(run)
    traces = best_slot_traces(records, _generation(records, 14))
    commands = np.stack([amplitude(c) for c in traces["commands"]])  # (R, M)
    hinges = np.stack([amplitude(h) for h in traces["hinge"]])
    quiet = commands < QUIET_DEG
    # "most of the labour movement is on the axis with the robots two to six"
    labour = (~quiet[:, 1:5]).sum(-1) >= 3
    rows = [
        _count_row(
            "D3 random organism, generation 14: module 1 nearly passive (its "
            f"commands move < {QUIET_DEG:.1f} degrees std) while its hinge moves and "
            "at least 3 of modules 2-5 command movements",
            "a rudimentary appendix (figures 4.57-4.59)",
            quiet[:, 0] & (hinges[:, 0] >= QUIET_DEG) & labour,
            run,
            "quiet modules per replication: "
            + "; ".join(
                ",".join(str(m + 1) for m in np.flatnonzero(q)) or "none" for q in quiet
            ),
        ),
        _count_row(
            "D3 random organism, generation 14: module 6 holds its position "
            f"(commands and hinge < {QUIET_DEG:.1f} degrees std) while at least 3 of "
            "modules 2-5 command movements",
            "a stiffened backbone",
            quiet[:, 5] & (hinges[:, 5] < QUIET_DEG) & labour,
            run,
        ),
    ]
    table = {
        "kind": "grid",
        "caption": "D3 random organism, generation 14, best organism: standard "
        "deviation (degrees) of each module's commands and hinge angle, mean over "
        "the replications (min-max).",
        "header": ["module (paper id)", "commands", "hinge"],
        "rows": [
            [
                str(m + 1),
                f"{commands[:, m].mean():.1f} ({commands[:, m].min():.1f}-"
                f"{commands[:, m].max():.1f})",
                f"{hinges[:, m].mean():.1f} ({hinges[:, m].min():.1f}-"
                f"{hinges[:, m].max():.1f})",
            ]
            for m in range(commands.shape[1])
        ],
    }
    return rows, table


def _disrupted(run: R.Run) -> tuple[list, dict]:
    # part 0 = modules {1, 2, 5}, part 1 = {3, 4} (paper ids)
    big, small = (np.asarray(run.metrics[f"part{p}_best"])[:, 0, :] for p in (0, 1))
    whole = np.asarray(run.metrics["organism_best"])[:, 0, :]
    n_gen = big.shape[0]

    def at(g):
        return min(g, n_gen) - 1

    before = whole[at(10)]  # the docked organism's best of generation 10
    rows = [
        _count_row(
            "D3 disrupted: after undocking (generation 11) the 3-module part's best "
            "falls below the organism's best of generation 10",
            "a complete collapse of the fitness (figure 4.75 a)",
            big[at(11)] < before,
            run,
        ),
        _count_row(
            "D3 disrupted: the 2-module part's best at generation 14 reaches the "
            "organism's best of generation 10",
            "very good fitness results in the 14th generation (figure 4.75 b)",
            small[at(14)] >= before,
            run,
            R._fmt_spread("2-module part, generation 14", R.spread(small[at(14)]), 2)
            + "; "
            + R._fmt_spread("organism, generation 10", R.spread(before), 2),
        ),
        _count_row(
            "D3 disrupted: the 3-module part scores (> 0) at generation 20",
            "positively rated in generation 20",
            big[at(20)] > 0,
            run,
        ),
    ]
    return rows, {"big": big, "small": small}


def _parts_figure(parts: Mapping[str, np.ndarray], path: Path) -> None:
    fig, axes = R._figure()
    ax = axes[0]
    for label, key in (
        ("3-module part {1,2,5}", "big"),
        ("2-module part {3,4}", "small"),
    ):
        R.mean_band(ax, np.arange(1, parts[key].shape[0] + 1), parts[key], label)
    ax.axvline(10.5, color="0.5", linestyle=":", label="undocking")
    ax.set_xlabel("generation (from 1)")
    ax.set_ylabel("best STRAIGHTON of the part")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


D3_CLAIMS = {
    "003/d3-snake": "D3 snake: the best organism of generation 2 moves forward",
    "003/d3-quadruped-e5": "D3 quadruped (5 exploitation steps): gait phases",
    "003/d3-quadruped-e10": "D3 quadruped (10 exploitation steps): gait phases",
    "003/d3-random": "D3 random organism: appendix and backbone",
    "003/d3-disrupted": "D3 disrupted organism: recovery after undocking",
}


def section(found: Mapping[str, R.Run | None], img: Path) -> dict[str, Any]:
    """Rows, tables, the e5 / e10 comparison and figures of D3."""
    rows, tables, comparisons, figures = [], [], [], []
    for key, claim in D3_CLAIMS.items():
        run = found.get(key)
        if run is None:
            rows.append(R.not_run_row(claim, "thesis section 4.3", key))
            continue
        if key == "003/d3-snake":
            rows += _snake(run)
        elif key.startswith("003/d3-quadruped"):
            label = "5 exploitation steps" if key.endswith("e5") else "10 steps"
            more, table = _quadruped(run, label)
            rows += more
            tables.append(table)
        elif key == "003/d3-random":
            more, table = _random(run)
            rows += more
            tables.append(table)
        else:
            more, parts = _disrupted(run)
            rows += more
            _parts_figure(parts, img / "repro_paper003_disrupted.png")
            figures.append(
                ("D3 disrupted: best of each part", "repro_paper003_disrupted.png")
            )
    e5, e10 = found.get("003/d3-quadruped-e5"), found.get("003/d3-quadruped-e10")
    if e5 is not None and e10 is not None:
        # the thesis states no winner: the test is reported, without a verdict
        comparisons.append(
            R.comparison(
                "5 steps",
                e5.final_best(),
                "10 steps",
                e10.final_best(),
                "quadruped: 5 exploitation steps reach a higher best than 10",
                "open (the thesis ran both to see which is better)",
                [e5, e10],
                digits=2,
            )
            | {"verdict": R.NO_VERDICT}
        )
    remarks = []
    quad = [found.get(k) for k in ("003/d3-quadruped-e5", "003/d3-quadruped-e10")]
    n = next((len(r.config["seeds"]) for r in quad if r is not None), None)
    if n is not None:
        need = (n + 1) // 2
        chance = sum(
            math.comb(n, k) * (1 / 3) ** k * (2 / 3) ** (n - k)
            for k in range(need, n + 1)
        )
        remarks.append(
            f"The gait counts are weak evidence at {n} replications: a phase relation "
            f"that a run shows by chance one time in three is counted in at least "
            f"{need} of {n} replications with probability {chance:.2f}. The two "
            "quadruped runs share their seeds, and their first structural generation "
            "is the 5th or the 10th, so their generation-2 gaits are the same runs."
        )
    have = {
        key.split("/")[1]: found[key] for key in D3_CLAIMS if found.get(key) is not None
    }
    if have:
        R.curves_figure(
            have,
            "best_so_far",
            img / "repro_paper003_organisms.png",
            "best so far (STRAIGHTON)",
        )
        figures.append(("D3 organisms: best so far", "repro_paper003_organisms.png"))
    return {
        "rows": rows,
        "tables": tables,
        "comparisons": comparisons,
        "remarks": remarks,
        "figures": figures,
    }
