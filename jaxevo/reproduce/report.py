"""The reproduction report, computed from run directories and rendered from its JSON.

``collect(out, scale)`` reads every run directory of ``jaxevo reproduce`` under
``out``, computes each claim's value, spread, statistics and verdict, draws the figures
and returns the report as a JSON-able dict; ``render(values)`` turns that dict into the
Markdown document, using no number that is not in the dict; ``write`` stores both
(``REPRODUCTION.md`` and ``reproduction.json`` beside it).

Verdicts, each computed from the band a row states:

- a paper value: ``reproduced`` when ours (the replication mean unless the row says
  otherwise) lies in the inner band, ``qualitative only`` in the outer one, else
  ``not reproduced``;
- a paper comparison (A better than B): a one-sided Mann-Whitney U test over the
  replications (``jaxevo.reproduce.stats``); ``reproduced`` when p < 0.05 in the
  paper's direction, ``qualitative only`` when only the direction agrees, else
  ``not reproduced``.

An experiment without a finished run directory gives rows marked ``not run``.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.reproduce import runs
from jaxevo.reproduce.experiments import D1_HYPOTHESES, Experiment, experiments
from jaxevo.reproduce.render import render
from jaxevo.reproduce.stats import mann_whitney

VALUES = "reproduction.json"
ALPHA = 0.05
REPRODUCED = "reproduced"
QUALITATIVE = "qualitative only"
NOT_REPRODUCED = "not reproduced"
NOT_RUN = "not run"
NO_VERDICT = "no paper value"


# --------------------------------------------------------------------- run dirs
class Run:
    """A finished run directory: config, metrics (G, S, R), summary, marker."""

    def __init__(self, exp: Experiment, path: Path):
        from jaxevo.runner import rundir

        self.exp = exp
        self.path = path
        self.config = rundir.read_json(path / rundir.CONFIG)
        _, self.metrics = rundir.read_metrics(path / rundir.METRICS)
        self.summary = rundir.read_json(path / rundir.SUMMARY)
        self.marker = json.loads((path / runs.MARKER).read_text())

    @property
    def info(self) -> dict[str, Any]:
        """Settings and provenance of the run, as the rows print them."""
        return {
            "experiment": self.exp.key,
            "task": self.exp.task
            + "".join(f", {k}={v}" for k, v in sorted(self.exp.task_fields.items())),
            "replications": len(self.config["seeds"]),
            "generations": self.summary["generations_done"],
            "pop": self.config["pop_size"],
            "scale": "reduced" if self.exp.reduced else "paper",
            "commit": self.marker["commit"],
            "date": self.marker["finished"],
            "machine": self.marker["machine"],
            "wall_s": self.marker["wall_s"],
            "load_average": self.marker.get("load_average"),
        }

    def final_best(self, point: int = 0) -> np.ndarray:
        """(R,) best-so-far fitness of every replication at the end."""
        return np.asarray(self.metrics["best_so_far"][-1, point], np.float64)

    def last_generation(self, point: int = 0) -> np.ndarray:
        """(R,) best fitness of the last generation."""
        return np.asarray(self.metrics["best"][-1, point], np.float64)

    def json(self, name: str) -> Any:
        """A JSON file of the run directory."""
        return json.loads((self.path / name).read_text())


def load_runs(out: Path, scale: str) -> dict[str, Run | None]:
    """Experiment key -> its finished Run, or None."""
    found: dict[str, Run | None] = {}
    for exp in experiments(scale):
        path = runs.run_dir(out, exp)
        current = runs.is_done(path) and runs.is_current(path, exp)
        found[exp.key] = Run(exp, path) if current else None
    return found


# --------------------------------------------------------------------- numbers
def spread(values: Sequence[float]) -> dict[str, float]:
    """Mean, std (population), min, max, n of finite values."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
        "n": int(v.size),
    }


def band_verdict(value: float | None, inner: tuple, outer: tuple) -> str:
    """``reproduced`` in [inner], ``qualitative only`` in [outer], else not."""
    if value is None:
        return NOT_RUN
    if inner[0] <= value <= inner[1]:
        return REPRODUCED
    if outer[0] <= value <= outer[1]:
        return QUALITATIVE
    return NOT_REPRODUCED


def comparison(
    name_a: str,
    a: Sequence[float],
    name_b: str,
    b: Sequence[float],
    claim: str,
    paper: str,
    runs_used: Sequence[Run],
    digits: int = 3,
) -> dict[str, Any]:
    """Paper claim "A > B": one-sided Mann-Whitney U of A against B, effect sizes."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    test = mann_whitney(a, b, alternative="greater")
    direction = float(np.median(a)) > float(np.median(b))
    if test.p < ALPHA:
        verdict = REPRODUCED
    elif direction:
        verdict = QUALITATIVE
    else:
        verdict = NOT_REPRODUCED
    return {
        "claim": claim,
        "paper": paper,
        "a": name_a,
        "b": name_b,
        "a_stats": spread(a),
        "b_stats": spread(b),
        "a_median": float(np.median(a)),
        "b_median": float(np.median(b)),
        "difference_of_means": float(a.mean() - b.mean()),
        "u": test.u1,
        "p": test.p,
        "method": test.method,
        "cles": test.cles,
        "rank_biserial": test.rank_biserial,
        "verdict": verdict,
        "digits": digits,
        "runs": [r.info for r in runs_used],
    }


def row(
    claim: str,
    paper: str,
    values: Sequence[float] | None,
    run: Run | None,
    band: str,
    verdict: str,
    *,
    digits: int = 1,
    unit: str = "",
    extra: str = "",
    statistic: str = "",
    lower_is_better: bool = False,
) -> dict[str, Any]:
    """One claim of a paper against our replications."""
    return {
        "lower_is_better": lower_is_better,
        "claim": claim,
        "paper": paper,
        "ours": spread(values) if values is not None else None,
        "statistic": statistic,
        "unit": unit,
        "digits": digits,
        "band": band,
        "verdict": verdict if run is not None else NOT_RUN,
        "extra": extra,
        "run": run.info if run is not None else None,
    }


def not_run_row(claim: str, paper: str, key: str) -> dict[str, Any]:
    """A claim whose experiment did not finish."""
    out = row(claim, paper, None, None, "", NOT_RUN)
    out["missing"] = key
    return out


# --------------------------------------------------------------------- figures
def _figure(nrows: int = 1, ncols: int = 1, size=(7.0, 3.2)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    return fig, axes


def mean_band(ax, x: np.ndarray, values: np.ndarray, label: str) -> None:
    """Plot the mean over the last axis of ``values`` (x, R) and its min-max band."""
    (line,) = ax.plot(x, values.mean(-1), label=label)
    ax.fill_between(
        x, values.min(-1), values.max(-1), alpha=0.2, color=line.get_color()
    )


def curves_figure(
    runs_by_label: Mapping[str, Run], metric: str, path: Path, ylabel: str
) -> None:
    """Mean (line) and min-max (band) over replications of ``metric`` per run."""
    fig, axes = _figure()
    ax = axes[0]
    for label, run in runs_by_label.items():
        values = np.asarray(run.metrics[metric])[:, 0, :]
        mean_band(ax, np.arange(values.shape[0]), values, label)
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def sweep_figure(entries: Sequence[dict[str, Any]], path: Path) -> None:
    """Box plots of the final best per sweep point, one panel per hypothesis."""
    fig, axes = _figure(1, len(entries), size=(2.6 * len(entries), 3.0))
    for ax, entry in zip(axes, entries, strict=True):
        data = [p["per_replication"] for p in entry["points"]]
        ax.boxplot(data)
        ax.set_xticks(range(1, len(data) + 1))
        ax.set_xticklabels(
            [", ".join(str(v) for v in p["values"].values()) for p in entry["points"]],
            fontsize=7,
        )
        setting = ", ".join(k.split(".")[-1] for k in entry["points"][0]["values"])
        ax.set_title(f"{entry['name']} ({setting})", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("final best fitness")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


# --------------------------------------------------------------------- paper 002
RL_SOLVED = 0.4  # a replication "solves" the RL task: re-evaluated fitness >= this
LS_SOLVED = 0.5  # a light-switch replication is successful: share of tests completed


def _c3_scores(run: Run, which: str) -> dict[str, np.ndarray]:
    data = run.json(runs.C3)[which]
    return {k: np.asarray(v, np.float64) for k, v in data.items()}


def _c3_table(c3: Mapping[str, Mapping[str, np.ndarray]]) -> list[dict[str, Any]]:
    out = []
    for condition in ("white", "grey", "black", "random"):
        entry = {"condition": condition}
        for net, scores in c3.items():
            s = scores[condition]
            entry[net] = {
                "mean": float(s.mean()),
                "std": float(s.std()),
                "solved": float((s > 0).mean()),
            }
        out.append(entry)
    return out


def paper002(found: Mapping[str, Run | None], img: Path) -> dict[str, Any]:
    """Paper 002 rows, comparisons, the C3 tables and figures."""
    rl_c, rl_p = found["002/rl-ctrnn"], found["002/rl-pnn"]
    ls_c, ls_p = found["002/lightswitch-ctrnn"], found["002/lightswitch-pnn"]
    rows, comparisons, tables, figures = [], [], [], []
    # C1: the CTRNN's stable level
    claim = "rl-ctrnn: generations until the replication mean of the best reaches "
    claim += "90 % of its final level (mean of the last 10 generations)"
    if rl_c is not None:
        curve = np.asarray(rl_c.metrics["best"])[:, 0, :].mean(-1)
        level = 0.9 * curve[-10:].mean()
        reach = float(np.flatnonzero(curve >= level)[0])
        rows.append(
            row(
                claim,
                "~40 (fig. 6)",
                [reach],
                rl_c,
                "reproduced in [20, 60], qualitative in [0, 100]",
                band_verdict(reach, (20, 60), (0, 100)),
                digits=0,
                statistic="one value (the curve of the mean)",
            )
        )
    else:
        rows.append(not_run_row(claim, "~40 (fig. 6)", "002/rl-ctrnn"))
    reeval = {}
    for label, run in (("CTRNN", rl_c), ("PNN", rl_p)):
        if run is not None:
            reeval[label] = np.asarray(run.json(runs.REEVAL)["fitness"]).mean(-1)
    for label, run, paper, bands in (
        ("rl-ctrnn", rl_c, "not given", None),
        ("rl-pnn", rl_p, "1 of 10 (fig. 8)", ((0, 3), (0, 5))),
    ):
        claim = (
            f"{label}: replications whose last-generation best, re-evaluated "
            f"({runs.REEVAL_TRIALS} fresh evaluations), scores >= {RL_SOLVED}"
        )
        net = "CTRNN" if run is rl_c else "PNN"
        if run is None:
            rows.append(not_run_row(claim, paper, f"002/{label}"))
            continue
        scores = reeval[net]
        solved = float((scores >= RL_SOLVED).sum())
        if bands is None:
            band, verdict = "", NO_VERDICT
        else:
            (lo, hi), (olo, ohi) = bands
            band = f"reproduced in [{lo}, {hi}], qualitative in [{olo}, {ohi}]"
            verdict = band_verdict(solved, (lo, hi), (olo, ohi))
        rows.append(
            row(
                claim,
                paper,
                [solved],
                run,
                band,
                verdict,
                digits=0,
                statistic="count",
                extra=_fmt_spread("re-evaluated fitness", spread(scores), 3),
            )
        )
    if rl_c is not None and rl_p is not None:
        comparisons.append(
            comparison(
                "rl-ctrnn",
                reeval["CTRNN"],
                "rl-pnn",
                reeval["PNN"],
                "C1: CTRNNs score higher than PNNs (re-evaluated last-generation best)",
                "CTRNNs better; PNNs solve it in 1 of 10 replications",
                [rl_c, rl_p],
            )
        )
    # C2 / C3
    c3: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for which in ("last_generation", "best_so_far"):
        c3[which] = {}
        for net, run in (("CTRNN", ls_c), ("PNN", ls_p)):
            if run is not None:
                c3[which][net] = _c3_scores(run, which)
    last = c3["last_generation"]
    for label, net, run in (
        ("lightswitch-ctrnn", "CTRNN", ls_c),
        ("lightswitch-pnn", "PNN", ls_p),
    ):
        claim = (
            f"{label}: successful replications (the last-generation best completes "
            f"the sequence in >= {LS_SOLVED:.0%} of the white-wall tests)"
        )
        paper = "all (figs. 11-12)"
        if run is None:
            rows.append(not_run_row(claim, paper, f"002/{label}"))
            continue
        white = last[net]["white"]
        count = float(((white > 0).mean(-1) >= LS_SOLVED).sum())
        n = white.shape[0]
        rows.append(
            row(
                claim,
                paper,
                [count],
                run,
                f"reproduced in [{n - 1}, {n}], qualitative in [{n // 2}, {n}]",
                band_verdict(count, (n - 1, n), (n // 2, n)),
                digits=0,
                statistic="count",
                extra=_fmt_spread(
                    "best-of-generation fitness", spread(run.last_generation()), 3
                ),
            )
        )
    if ls_c is not None and ls_p is not None:
        comparisons.append(
            comparison(
                "lightswitch-ctrnn",
                last["CTRNN"]["white"].mean(-1),
                "lightswitch-pnn",
                last["PNN"]["white"].mean(-1),
                "C2: CTRNNs score higher than PNNs (white-wall tests of the "
                "last-generation best)",
                "PNNs solve it with a lower fitness",
                [ls_c, ls_p],
            )
        )
        ctrnn, pnn = last["CTRNN"], last["PNN"]
        for condition, paper, inner, outer in (
            ("grey", "1/3 of the trials", (0.18, 0.48), (0.05, 0.7)),
            ("black", "1 of 20 trials", (0.0, 0.15), (0.0, 0.3)),
        ):
            share = (ctrnn[condition] > 0).mean(-1)
            rows.append(
                row(
                    f"C3 CTRNN, {condition} walls: share of tests completing the "
                    "sequence",
                    paper,
                    share,
                    ls_c,
                    f"reproduced in [{inner[0]}, {inner[1]}], qualitative in "
                    f"[{outer[0]}, {outer[1]}]",
                    band_verdict(float(share.mean()), inner, outer),
                    digits=2,
                )
            )
        comparisons.append(
            comparison(
                "PNN",
                (pnn["black"] > 0).mean(-1),
                "CTRNN",
                (ctrnn["black"] > 0).mean(-1),
                "C3: under black walls PNNs complete the sequence more often than "
                "CTRNNs (share of tests per replication)",
                "CTRNNs collapse (1 of 20), PNNs still solve it",
                [ls_p, ls_c],
            )
        )
        comparisons.append(
            comparison(
                "PNN",
                pnn["black"].mean(-1) / np.maximum(pnn["white"].mean(-1), 1e-9),
                "CTRNN",
                ctrnn["black"].mean(-1) / np.maximum(ctrnn["white"].mean(-1), 1e-9),
                "C3: PNNs keep a larger share of their white-wall fitness under black "
                "walls (black / white per replication)",
                "PNNs adapt, CTRNNs collapse",
                [ls_p, ls_c],
            )
        )
        for net, run in (("CTRNN", ls_c), ("PNN", ls_p)):
            ratio = last[net]["random"].mean(-1) / np.maximum(
                last[net]["white"].mean(-1), 1e-9
            )
            rows.append(
                row(
                    f"C3 {net}, random switch and light placement: fitness / "
                    "white-wall fitness",
                    "small drop, both cope",
                    ratio,
                    run,
                    "reproduced in [0.7, 1.5], qualitative in [0.4, 1.5]",
                    band_verdict(float(np.mean(ratio)), (0.7, 1.5), (0.4, 1.5)),
                    digits=2,
                )
            )
        for which in ("last_generation", "best_so_far"):
            tables.append(
                {
                    "kind": "c3",
                    "genomes": which,
                    "trials": ls_c.json(runs.C3)["trials"],
                    "rows": _c3_table(c3[which]),
                }
            )
        _c3_figure(c3["last_generation"], img / "repro_paper002_c3.png")
        figures.append(("C3 tests, last-generation best", "repro_paper002_c3.png"))
    have = {
        k.split("/")[1]: r
        for k, r in found.items()
        if k.startswith("002/") and r is not None
    }
    if have:
        curves_figure(have, "best", img / "repro_paper002_curves.png", "best fitness")
        figures.append(
            ("best of each generation, mean and range", "repro_paper002_curves.png")
        )
    return {
        "paper": "002",
        "rows": rows,
        "comparisons": comparisons,
        "tables": tables,
        "figures": figures,
    }


def _c3_figure(c3: Mapping[str, Mapping[str, np.ndarray]], path: Path) -> None:
    from jaxevo_tasks._paper002_c3 import C3Result, plot

    results = [
        C3Result(run_dir=path.parent, task=f"lightswitch-{net.lower()}", scores=dict(s))
        for net, s in c3.items()
    ]
    plot(results, path)


# --------------------------------------------------------------------- paper 003
def _table_bound(task: str, phase_step: float = 45.0) -> float:
    from jaxevo_tasks.snn_sine import table_bound

    variable = task == "snn-variable-sine"
    return table_bound(240 if variable else 100, 5, variable, phase_step)


def _silent_score(variable: bool) -> float:
    """Fitness of an output that stays 0 (a net that never spikes: table entry 0)."""
    from jaxevo_tasks.snn_sine import sine_schedule

    n = 240 if variable else 100
    _, units, _ = sine_schedule(n, 5, variable)
    target = np.sin(np.deg2rad(units * 45.0))
    return float(np.sum(10.0 - 5.0 * np.abs(target)))


def _point_label(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in values.items())


def paper003(found: Mapping[str, Run | None], img: Path) -> dict[str, Any]:
    """Paper 003 D1 / D2 / D3 rows, the D1 hypothesis sweeps and figures."""
    rows, comparisons, tables, figures, notes = [], [], [], [], []
    for key, task, paper_value in (
        ("003/d1-snn-sine", "snn-sine", 991.79),
        ("003/d2-variable-sine", "snn-variable-sine", 2151.62),
    ):
        run = found[key]
        label = "D1" if task == "snn-sine" else "D2"
        top = 10.0 * (100 if task == "snn-sine" else 240)
        claim = f"{label} {task}: best fitness after the last generation (of {top:.0f})"
        paper = f"{paper_value} (40 replications)"
        if run is None:
            rows.append(not_run_row(claim, paper, key))
            continue
        final = run.final_best()
        mean = float(final.mean())
        rows.append(
            row(
                claim,
                paper,
                final,
                run,
                "mean within 2 % of the paper: reproduced, within 10 %: qualitative",
                band_verdict(
                    mean,
                    (0.98 * paper_value, 1.02 * paper_value),
                    (0.9 * paper_value, 1.1 * paper_value),
                ),
                digits=1,
                extra=f"table-limited maximum {_table_bound(task):.2f}",
            )
        )
    notes.append(
        {
            "text": "An output that stays 0 (a network that never spikes) scores",
            "d1": _silent_score(False),
            "d2": _silent_score(True),
        }
    )
    sweeps = []
    for name in D1_HYPOTHESES:
        run = found[f"003/{name}"]
        if run is None:
            sweeps.append({"name": name, "missing": True})
            continue
        points = []
        for s, point in enumerate(run.summary["points"]):
            values = point["values"]
            phase = float(values.get("task.phase_step", 45.0))
            bound = _table_bound("snn-sine", phase)
            points.append(
                {
                    "label": _point_label(values),
                    "values": values,
                    "stats": spread(run.final_best(s)),
                    "per_replication": run.final_best(s).tolist(),
                    "bound": bound,
                    "share_of_bound": float(run.final_best(s).mean()) / bound,
                }
            )
        base = run.final_best(0)
        for s, point in enumerate(points[1:], start=1):
            test = mann_whitney(run.final_best(s), base, alternative="two-sided")
            point["vs_default"] = {
                "u": test.u1,
                "p": test.p,
                "rank_biserial": test.rank_biserial,
                "difference_of_means": float(run.final_best(s).mean() - base.mean()),
            }
        sweeps.append({"name": name, "points": points, "run": run.info})
    remarks = []
    phase = next((s for s in sweeps if s["name"] == "d1-phase" and "points" in s), None)
    if phase is not None:
        fast, slow = phase["points"][0], phase["points"][1]
        remarks.append(
            f"The thesis' D1 value {991.79} lies "
            + ("above" if 991.79 > slow["bound"] else "below")
            + f" the table bound of a {slow['values']['task.phase_step']}-degree "
            f"schedule ({slow['bound']:.2f}); after the sweep's generations our mean "
            f"reaches {fast['share_of_bound']:.1%} of the bound at "
            f"{fast['values']['task.phase_step']} degrees per window and "
            f"{slow['share_of_bound']:.1%} at {slow['values']['task.phase_step']}."
        )
    done = [s for s in sweeps if not s.get("missing")]
    if done:
        sweep_figure(done, img / "repro_paper003_d1_hypotheses.png")
        figures.append(
            (
                "D1 hypotheses: final best per replication",
                "repro_paper003_d1_hypotheses.png",
            )
        )
    sine_runs = {
        k.split("/")[1]: found[k]
        for k in ("003/d1-snn-sine", "003/d2-variable-sine")
        if found[k] is not None
    }
    if sine_runs:
        curves_figure(
            sine_runs,
            "best_so_far",
            img / "repro_paper003_sine.png",
            "best so far",
        )
        figures.append(("D1 and D2: best so far", "repro_paper003_sine.png"))
    from jaxevo.reproduce import organisms

    d3 = organisms.section(found, img)
    rows += d3["rows"]
    tables += d3["tables"]
    comparisons += d3["comparisons"]
    figures += d3["figures"]
    remarks += d3["remarks"]
    return {
        "paper": "003",
        "rows": rows,
        "comparisons": comparisons,
        "tables": tables,
        "sweeps": sweeps,
        "notes": notes,
        "remarks": remarks,
        "figures": figures,
    }


# --------------------------------------------------------------------- paper 001
def _completes(row: Mapping[str, Any]) -> bool:
    return (
        row["movement"] in ("exploring", "straight")
        and row["avoiding_collisions"] == "Yes"
        and row["finding_food"] == "Yes"
        and row["avoiding_lights"] == "Yes"
    )


def _behaviour(run: Run) -> list[dict[str, Any]]:
    from jaxevo.analysis.behaviour import PAPER_WORDS

    lines = (run.path / "generation_test.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines if line.strip()]
    out = []
    for g in sorted({r["generation"] for r in rows}):
        group = [r for r in rows if r["generation"] == g and r["sweep_point"] == 0]
        words = Counter(PAPER_WORDS[r["movement"]] for r in group)
        entry = {
            "generation": g,
            "replications": len(group),
            "movement": words.most_common(1)[0][0],
            "complete": sum(_completes(r) for r in group),
        }
        for key in ("avoiding_collisions", "finding_food", "avoiding_lights"):
            entry[key] = sum(r[key] == "Yes" for r in group)
        out.append(entry)
    return out


def paper001(found: Mapping[str, Run | None], img: Path) -> dict[str, Any]:
    """Paper 001 rows (generation from which the task is completed), the comparison
    of the two nets, the behaviour tables and the figure."""
    rows, comparisons, tables, figures, movement = [], [], [], [], []
    for key, label, paper_gen in (
        ("001/foraging-recurrent", "recurrent (b)", 3),
        ("001/foraging-feedforward", "feed-forward (a)", 10),
    ):
        run = found[key]
        claim = (
            f"{label}: first generation whose elites complete the task (forward, "
            "avoiding collisions, finding food, avoiding lights in all 5 tests) in "
            "at least half of the replications"
        )
        paper = f"~{paper_gen} (tables 1-2)"
        if run is None:
            rows.append(not_run_row(claim, paper, key))
            continue
        behaviour = _behaviour(run)
        first = _first_complete(behaviour)
        verdict = (
            NOT_REPRODUCED
            if first is None
            else band_verdict(first, (paper_gen - 2, paper_gen + 2), (0, 29))
        )
        rows.append(
            row(
                claim,
                paper,
                [first] if first is not None else [],
                run,
                f"reproduced in [{paper_gen - 2}, {paper_gen + 2}], qualitative: any "
                "generation",
                verdict,
                digits=0,
                statistic="one value",
                extra=("never" if first is None else "")
                + _fmt_spread(
                    "; best-of-generation fitness, last generation",
                    spread(run.last_generation()),
                    0,
                ),
            )
        )
        tables.append({"kind": "behaviour", "net": label, "rows": behaviour})
        moves = Counter(b["movement"] for b in behaviour)
        movement.append(
            f"{label}: {moves.most_common(1)[0][0]} in {moves.most_common(1)[0][1]} "
            f"of {len(behaviour)} generations, forward in {moves.get('Forward', 0)}"
        )
    rec, ff = found["001/foraging-recurrent"], found["001/foraging-feedforward"]
    if rec is not None and ff is not None:
        comparisons.append(
            comparison(
                "recurrent",
                rec.last_generation(),
                "feed-forward",
                ff.last_generation(),
                "the recurrent net reaches a higher best fitness (last generation)",
                "recurrent completes the task earlier and more regularly",
                [rec, ff],
                digits=1,
            )
        )
    readings, remark = _foraging_readings(found)
    remarks = [remark] if remark else []
    if movement:
        remarks.append(
            "The elites' most common movement in the per-generation test (the paper's "
            "completing elites move forward): " + "; ".join(movement) + "."
        )
    if readings is not None:
        tables.append(readings)
    main = ("001/foraging-recurrent", "001/foraging-feedforward")
    have = {k.split("/")[1]: found[k] for k in main if found[k] is not None}
    if have:
        curves_figure(have, "best", img / "repro_paper001_fitness.png", "best fitness")
        figures.append(("best of each generation", "repro_paper001_fitness.png"))
    return {
        "paper": "001",
        "rows": rows,
        "comparisons": comparisons,
        "tables": tables,
        "remarks": remarks,
        "figures": figures,
    }


# The paper: the recurrent net completes the task from about generation 3, the
# feed-forward one from about 10; a reading matches when both are within 2.
PAPER001_FIRST = {"recurrent": 3, "feedforward": 10}


def _first_complete(behaviour: Sequence[Mapping[str, Any]]) -> int | None:
    return next(
        (b["generation"] for b in behaviour if 2 * b["complete"] >= b["replications"]),
        None,
    )


def _foraging_readings(found: Mapping[str, Run | None]) -> tuple[dict | None, str]:
    """The table of paper 001's open readings (each against the default run of the
    same net) and the sentence naming the readings that match the paper."""
    from jaxevo.reproduce.experiments import FORAGING_NETS, FORAGING_READINGS

    cells, matches, missing = [], [], []
    for reading in ("default", *FORAGING_READINGS):
        first_of = {}
        for net, task in FORAGING_NETS.items():
            key = f"001/{task}" if reading == "default" else f"001/{net}-{reading}"
            run = found.get(key)
            if run is None:
                missing.append(key)
                continue
            behaviour = _behaviour(run)
            first = _first_complete(behaviour)
            first_of[net] = first
            last = run.last_generation()
            versus = "-"
            base = found.get(f"001/{task}")
            if reading != "default" and base is not None:
                test = mann_whitney(last, base.last_generation(), "two-sided")
                versus = (
                    f"{last.mean() - base.last_generation().mean():+.1f}, "
                    f"r {test.rank_biserial:+.2f}, p {test.p:.3f}"
                )
            cells.append(
                [
                    reading,
                    net,
                    "never" if first is None else str(first),
                    f"{max(b['complete'] for b in behaviour)}/"
                    f"{behaviour[0]['replications']}",
                    f"{last.mean():.1f} +- {last.std():.1f}",
                    versus,
                    f"{run.info['replications']} x {run.info['generations']} x pop "
                    f"{run.info['pop']}; `{run.info['commit']}`",
                ]
            )
        if len(first_of) == 2 and all(
            first is not None and abs(first - PAPER001_FIRST[net]) <= 2
            for net, first in first_of.items()
        ):
            matches.append(reading)
    if not cells:
        return None, ""
    table = {
        "kind": "grid",
        "caption": "The readings the paper leaves open, each run for both nets "
        "(light range 0.15 / 0.5 m instead of 0.3; 5 % Gaussian sensor noise; the "
        "printed fitness sqrt(|ml + mr|) instead of sqrt(|ml - mr|); forward speed "
        "only, V = max(0, ml + mr) instead of |ml + mr|; single-point "
        "crossover at rate 0.5): the first generation whose elites complete the "
        "task in at least half of the replications, the most replications "
        "completing at any generation, the best fitness of the last generation and "
        "its difference from the default reading of the same net (two-sided "
        "Mann-Whitney U). Fitness values of readings that change the fitness or "
        "the sensors are not comparable with the default's.",
        "header": [
            "reading",
            "net",
            "completed from",
            "most completing",
            "last-generation best",
            "vs default",
            "settings, commit",
        ],
        "rows": cells,
    }
    if missing:
        remark = "Readings not run yet: " + ", ".join(missing) + "."
    elif matches:
        remark = (
            "Readings under which the recurrent net completes the task from about "
            "generation 3 and the feed-forward one from about 10 (both within 2): "
            + ", ".join(matches)
            + "."
        )
    else:
        remark = (
            "No reading tried makes the recurrent net complete the task from about "
            "generation 3 and the feed-forward one from about 10 (both within 2)."
        )
    return table, remark


# --------------------------------------------------------------------- paper 000
def paper000(found: Mapping[str, Run | None], img: Path) -> dict[str, Any]:
    """Paper 000 A1 rows (learning speed, growth then shrinking, the smallest good
    network) and figures."""
    run = found["000/a1-paper"]
    rows, figures = [], []
    claim = "A1: generations until the best reaches half the maximum fitness"
    paper = "~100 (simple arena; its threshold is not given)"
    claim2 = (
        "A1: the best network grows hidden neurons before the size costs are raised "
        "and ends with fewer (replications)"
    )
    paper2 = "~5 hidden / ~20 links, then shrinking (figs. 2-3, damaged)"
    claim3 = "A1: hidden neurons of the smallest network with half the maximum "
    claim3 += "fitness in the final populations, after the size costs are raised"
    paper3 = "0 (fig. 3)"
    if run is None:
        for c, p in ((claim, paper), (claim2, paper2), (claim3, paper3)):
            rows.append(not_run_row(c, p, "000/a1-paper"))
        return {"paper": "000", "rows": rows, "comparisons": [], "tables": [],
                "figures": []}  # fmt: skip
    from jaxevo import tasks

    task = tasks.get(run.config["task"])
    if run.config["quick"]:
        task = task.quick_task()
    level = 0.5 * task.max_fitness
    best = np.asarray(run.metrics["best_so_far"])[:, 0, :]
    reached = [
        float(np.flatnonzero(best[:, r] >= level)[0])
        for r in range(best.shape[1])
        if np.any(best[:, r] >= level)
    ]
    median = float(np.median(reached)) if reached else None
    rows.append(
        row(
            claim,
            paper,
            reached,
            run,
            "median in [50, 200]: reproduced, in [10, 500]: qualitative",
            band_verdict(median, (50, 200), (10, 500)) if reached else NOT_REPRODUCED,
            digits=0,
            extra=f"median {_num(median, 1)}; {len(reached)} of {best.shape[1]} "
            "replications reached it",
            lower_is_better=True,
        )
    )
    overrides = run.config["overrides"]
    raise_at = int(overrides.get("strategy.cost_raise_start", best.shape[0]))
    hidden = np.asarray(run.metrics["strategy_best_hidden"])[:, 0, :]  # (G, R)
    links = np.asarray(run.metrics["strategy_best_links"])[:, 0, :]
    peak = hidden[:raise_at].max(0)
    grew = (peak >= 1) & (hidden[-1] < peak)
    n = hidden.shape[1]
    rows.append(
        row(
            claim2,
            paper2,
            [float(grew.sum())],
            run,
            f"reproduced: >= {(n + 1) // 2} of {n}, qualitative: >= 1",
            band_verdict(float(grew.sum()), ((n + 1) // 2, n), (1, n)),
            digits=0,
            statistic=f"replications of {n}",
            extra=_fmt_spread("peak hidden before the raise", spread(peak), 1)
            + "; "
            + _fmt_spread("at the end", spread(hidden[-1]), 1)
            + "; "
            + _fmt_spread("peak links", spread(links[:raise_at].max(0)), 1)
            + "; "
            + _fmt_spread("at the end", spread(links[-1]), 1),
        )
    )
    size = _ens3_smallest(run, task, level)
    rows.append(
        row(
            claim3,
            paper3,
            [size["hidden"]] if size else [],
            run,
            "reproduced: 0, qualitative: at most 2",
            band_verdict(size["hidden"], (0, 0), (0, 2)) if size else NOT_REPRODUCED,
            digits=0,
            statistic="one value",
            extra=(
                f"{size['links']:.0f} links, fitness {size['fitness']:.0f}"
                if size
                else "no final individual reaches it"
            ),
        )
    )
    curves_figure(
        {"ens3-obstacle-avoidance": run},
        "best_so_far",
        img / "repro_paper000_ens3.png",
        "best so far",
    )
    figures.append(("A1: best so far", "repro_paper000_ens3.png"))
    _sizes_figure(run, img / "repro_paper000_sizes.png")
    figures.append(
        ("A1: size of the best network (mean, min-max)", "repro_paper000_sizes.png")
    )
    rows += _a2_rows(found["000/a2-paper"])
    return {
        "paper": "000",
        "rows": rows,
        "comparisons": [],
        "tables": [],
        "figures": figures,
    }


A2_CLAIMS = (
    ("found", "finds the lit lamp (share of the trials)", "finds the lamp"),
    ("followed", "follows the lamp when it moves at half time (share)",
     "follows it when moved"),
)  # fmt: skip


def _a2_rows(run: Run | None) -> list[dict[str, Any]]:
    """A2's qualitative claims, from the lamp tests of every replication's best."""
    prefix = "A2 (seeded with the best A1 network): the best network "
    detour_claim = prefix + "goes straight to the lamp (path / straight distance)"
    if run is None:
        claims = [prefix + text for _, text, _ in A2_CLAIMS] + [detour_claim]
        return [not_run_row(c, "qualitative", "000/a2-paper") for c in claims]
    lamp = run.json(runs.LAMP)
    reps = lamp["replications"]
    seed = lamp.get("seed")
    out = []
    for key, text, paper in A2_CLAIMS:
        shares = [float(np.mean(r[key])) for r in reps]
        median = float(np.median(shares))
        extra = f"median {median:.2f} over {len(reps)} replications x "
        extra += f"{lamp['trials']} trials"
        if seed is not None:
            extra += f"; the A1 seed network: {np.mean(seed[key]):.2f}"
        out.append(
            row(
                prefix + text,
                paper,
                shares,
                run,
                "median >= 0.75: reproduced, >= 0.25: qualitative",
                band_verdict(median, (0.75, 1.0), (0.25, 1.0)),
                digits=2,
                extra=extra,
            )
        )
    detours = [
        float(np.nanmedian(np.asarray(r["detour"], np.float64)))
        for r in reps
        if np.any(r["found"])
    ]
    median = float(np.median(detours)) if detours else None
    out.append(
        row(
            detour_claim,
            "goes straight to it",
            detours,
            run,
            "median <= 1.5: reproduced, <= 3: qualitative",
            band_verdict(median, (1.0, 1.5), (1.0, 3.0)) if detours else NOT_REPRODUCED,
            digits=2,
            extra=f"median of the replications' medians {_num(median, 2)}; "
            f"{len(detours)} replications found a lamp",
            lower_is_better=True,
        )
    )
    return out


def _sizes_figure(run: Run, path: Path) -> None:
    """Hidden neurons and links of the best network per generation, with the arena
    levels and cost steps of the run marked."""
    fig, axes = _figure(1, 2, size=(9.0, 3.2))
    overrides = run.config["overrides"]
    marks = [
        (g, f"level {k + 1}")
        for k, g in enumerate(overrides.get("task.level_from", []))
        if g >= 0
    ]
    for key, label in (
        ("strategy.cost_start", "costs"),
        ("strategy.cost_raise_start", "costs raised"),
    ):
        if key in overrides:
            marks.append((overrides[key], label))
    for ax, metric, label in zip(
        axes,
        ("strategy_best_hidden", "strategy_best_links"),
        ("hidden", "links"),
        strict=True,
    ):
        values = np.asarray(run.metrics[metric])[:, 0, :]
        mean_band(ax, np.arange(values.shape[0]), values, "mean over replications")
        for x, text in marks:
            ax.axvline(x, color="0.5", linestyle=":")
            ax.text(x, ax.get_ylim()[1], text, rotation=90, va="top", fontsize=6)
        ax.set_xlabel("generation")
        ax.set_ylabel(f"{label} of the best network")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def _ens3_smallest(run: Run, task, level: float) -> dict[str, float] | None:
    import jax
    import jax.numpy as jnp

    from jaxevo.genome import mutation as mut

    with np.load(run.path / runs.FINAL_POPULATION, allow_pickle=False) as data:
        pop = np.asarray(data["population"])[0].reshape(-1, task.genome_size)
    params = task.default_params()
    keys = jax.random.split(jax.random.key(7), pop.shape[0])
    ev = jax.jit(jax.vmap(task.evaluate, in_axes=(0, 0, None)))
    fit = np.asarray(ev(keys, jnp.asarray(pop), params).fitness)
    cfg = mut.MutationConfig(task.spec)
    hidden, links = (
        np.asarray(x)
        for x in jax.vmap(
            lambda v: mut.packed_sizes(cfg, mut.from_vector(task.spec, v))
        )(jnp.asarray(pop))
    )
    good = np.flatnonzero(fit >= level)
    if good.size == 0:
        return None
    pick = good[np.lexsort((links[good], hidden[good]))[0]]
    return {
        "hidden": float(hidden[pick]),
        "links": float(links[pick]),
        "fitness": float(fit[pick]),
    }


# --------------------------------------------------------------------- collect
SECTIONS: dict[str, Callable] = {
    "000": paper000,
    "001": paper001,
    "002": paper002,
    "003": paper003,
}


def collect(out: str | Path, scale: str, img_dir: str | Path) -> dict[str, Any]:
    """Every value the report prints, from the run directories under ``out``."""
    out, img = Path(out), Path(img_dir)
    img.mkdir(parents=True, exist_ok=True)
    found = load_runs(out, scale)
    papers = [SECTIONS[p](found, img) for p in sorted(SECTIONS)]
    missing = [k for k, r in found.items() if r is None]
    dates = sorted(r.marker["finished"] for r in found.values() if r is not None)
    return _jsonable(
        {
            "scale": scale,
            "command": f"jaxevo reproduce all --scale {scale}",
            "runs": {k: r.info for k, r in found.items() if r is not None},
            "not_run": missing,
            "last_run": dates[-1] if dates else None,
            "papers": papers,
        }
    )


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write(
    values: Mapping[str, Any],
    doc: str | Path,
    *,
    values_name: str = VALUES,
    render_values: Callable[[Mapping[str, Any]], str] | None = None,
) -> None:
    """Write the JSON (``values_name``) beside the document, then the document
    rendered from it (``render_values``, default this report's ``render``)."""
    doc = Path(doc)
    doc.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(values, indent=1, sort_keys=True) + "\n"
    (doc.with_name(values_name)).write_text(text)
    doc.write_text((render_values or render)(json.loads(text)))


# --------------------------------------------------------------------- render
def _num(x: float | None, digits: int) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _fmt_spread(label: str, s: Mapping[str, Any], digits: int) -> str:
    if not s.get("n"):
        return f"{label}: none"
    return (
        f"{label} {_num(s['mean'], digits)} +- {_num(s['std'], digits)} "
        f"(best {_num(s['max'], digits)})"
    )
