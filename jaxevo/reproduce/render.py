"""Render the reproduction report (``jaxevo.reproduce.report.collect``'s dict) as
Markdown. Every number printed here comes from that dict; the text around it names
settings and sources only."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

TITLES = {
    "000": "Paper 000: ENS3 structure evolution (simulated Khepera)",
    "001": "Paper 001: foraging with poisonous food (simulated e-puck)",
    "002": "Paper 002: CTRNNs versus plastic networks (simulated Khepera)",
    "003": "Paper 003: spiking networks evolved by EANT",
}
INTROS = {
    "000": (
        "Task `ens3-obstacle-avoidance` (`tasks/ens3.py`), strategy `ens3`, as the "
        "paper ran A1: 1000 steps per trial, a start genome of input buffers and "
        "outputs only (a few random links), arenas made harder during the run and "
        "the size costs raised in two steps (the schedule is in "
        "`jaxevo/reproduce/experiments.py`). The fitness, mutation rates, cost "
        "values and fixed population size are reconstructions (the paper's "
        "equations and figures are damaged); they are listed in the task's "
        "docstring. The `obstacle-avoidance` task is a fixed-topology GA on the "
        "same fitness, not ENS3."
    ),
    "001": (
        "Tasks `foraging-recurrent` and `foraging-feedforward` (`tasks/foraging.py`), "
        "with the paper's per-generation test of the elite in fresh trials and the "
        "behaviour classifier of `jaxevo/analysis/behaviour.py`. The arena layout, "
        "sensor ranges and the switched-off sensor noise are reconstructions, listed "
        "in the task's docstring."
    ),
    "002": (
        "Tasks `rl-ctrnn`, `rl-pnn`, `lightswitch-ctrnn`, `lightswitch-pnn` "
        "(`tasks/paper002.py`), GA `ga-paper002`, at the paper's sizes. The tests "
        "after evolution (C3) use each replication's best of the last generation, as "
        "the paper does; the best-so-far genomes are tested too (second table). "
        "Arena sizes, noise model and wall shades are reconstructions, listed in the "
        "task's docstring."
    ),
    "003": (
        "Tasks `snn-sine` (D1) and `snn-variable-sine` (D2) (`tasks/snn_sine.py`), "
        "strategy `eant`; the D3 organisms (`tasks/organism.py`) with EANT-evolved "
        "module networks (`encoding=graph`) in the thesis' online evolution (one "
        "organism, never reset), with the thesis' exploitation steps, mutation "
        "probability and generations per organism, each module credited with the "
        "fitness of its own position; the thesis documents one or two "
        "runs per organism, we run more replications of each. "
        "D1's phase schedule and input value are reconstructions (the thesis lists "
        "only D2's). The D1 hypotheses are sweeps of one setting each, all "
        "replications of a sweep in one call, each point against the task's default "
        "(the first point) with a two-sided Mann-Whitney U test."
    ),
}


def _num(x: float | None, digits: int) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def _ours(r: Mapping[str, Any]) -> str:
    s, d = r["ours"], r["digits"]
    if s is None or not s["n"]:
        return "none" if s is not None else NOT_RUN_TEXT
    if s["n"] == 1:
        text = _num(s["mean"], d)
    else:
        best = s["min"] if r.get("lower_is_better") else s["max"]
        text = f"{_num(s['mean'], d)} +- {_num(s['std'], d)} (best {_num(best, d)})"
    if r["statistic"]:
        text += f" [{r['statistic']}]"
    if r["extra"]:
        text += f"; {r['extra']}"
    return text


NOT_RUN_TEXT = "**not run**"


def _settings(info: Mapping[str, Any] | None) -> str:
    if info is None:
        return NOT_RUN_TEXT
    return (
        f"{info['replications']} x {info['generations']} gens x pop {info['pop']}, "
        f"{info['scale']}; `{info['commit']}`, {info['date']}"
    )


def _rows(rows) -> list[str]:
    out = [
        "| claim | paper | ours: mean +- std (best) | band | settings, commit, date "
        "| verdict |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        out.append(
            f"| {r['claim']} | {r['paper']} | {_ours(r)} | {r['band'] or '-'} | "
            f"{_settings(r['run'])} | **{r['verdict']}** |"
        )
    return out


def _comparisons(items) -> list[str]:
    if not items:
        return []
    out = [
        "",
        "Comparisons (one-sided Mann-Whitney U over the replications, A > B; "
        "effect: difference of means, common-language effect size P(A > B) and "
        "rank-biserial r):",
        "",
        "| claim | paper | A: mean +- std | B: mean +- std | difference | "
        "P(A > B) | r | U | p | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in items:
        d = c["digits"]
        a, b = c["a_stats"], c["b_stats"]
        out.append(
            f"| {c['claim']} | {c['paper']} | {c['a']}: {_num(a['mean'], d)} +- "
            f"{_num(a['std'], d)} (n {a['n']}) | {c['b']}: {_num(b['mean'], d)} +- "
            f"{_num(b['std'], d)} (n {b['n']}) | {_num(c['difference_of_means'], d)} "
            f"| {c['cles']:.2f} | {c['rank_biserial']:.2f} | {c['u']:.1f} | "
            f"{_p(c['p'])} ({c['method']}) | **{c['verdict']}** |"
        )
    return out


def _c3_table(table) -> list[str]:
    which = {
        "last_generation": "best of the last generation (as the paper)",
        "best_so_far": "best so far (the GA's noisy record; for comparison)",
    }[table["genomes"]]
    out = [
        "",
        f"C3 tests of the {which}: {table['trials']} trials per replication and "
        "condition; mean +- std of the trial fitness, share of tests completing "
        "the sequence.",
        "",
        "| condition | CTRNN | PNN |",
        "| --- | --- | --- |",
    ]
    for r in table["rows"]:
        cells = []
        for net in ("CTRNN", "PNN"):
            s = r.get(net)
            cells.append(
                "-"
                if s is None
                else f"{s['mean']:.3f} +- {s['std']:.3f}, {s['solved']:.0%} completed"
            )
        out.append(f"| {r['condition']} | {cells[0]} | {cells[1]} |")
    return out


def _behaviour_table(table) -> list[str]:
    out = [
        "",
        f"Behaviour of the elite per generation, {table['net']}: the most common "
        "movement over the replications and how many replications pass each "
        "criterion in all their tests.",
        "",
        "| generation | movement | avoiding collisions | finding food | avoiding "
        "lights | all (task completed) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in table["rows"]:
        n = r["replications"]
        out.append(
            f"| {r['generation']} | {r['movement']} | {r['avoiding_collisions']}/{n} | "
            f"{r['finding_food']}/{n} | {r['avoiding_lights']}/{n} | "
            f"{r['complete']}/{n} |"
        )
    return out


def _grid(table) -> list[str]:
    out = ["", table["caption"], ""]
    out.append("| " + " | ".join(table["header"]) + " |")
    out.append("|" + " --- |" * len(table["header"]))
    out += ["| " + " | ".join(cells) + " |" for cells in table["rows"]]
    return out


SWEEPS = {
    "d1-events": "EANT events (each a new neuron or link) per structural mutation",
    "d1-delete": "share of the structural events that delete a neuron or a link",
    "d1-sigma": (
        "sigma of the weight mutation: EANT's learning rate read as the task's "
        "default, as an absolute sigma, or as a fraction of the weight bound"
    ),
    "d1-threshold": (
        "a decoded bit is set when its spike count in the window exceeds the "
        "threshold (more than zero spikes, the default, or more than one)"
    ),
    "d1-phase": "degrees the target phase advances per window",
}


def _sweeps(sweeps) -> list[str]:
    if not sweeps:
        return []
    out = ["", "The D1 hypotheses, one sweep each:", ""]
    out += [f"- `{name}`: {text};" for name, text in SWEEPS.items()]
    out[-1] = out[-1][:-1] + "."
    out += [
        "",
        "D1 hypotheses (`snn-sine`, one sweep each; final best per replication; "
        "the first point is the task's default; the table bound is the best fitness "
        "the output table allows under that schedule):",
        "",
        "| sweep | point | mean +- std (best) | table bound | mean / bound | vs default: "
        "difference, r, p (two-sided) | settings, commit, date |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in sweeps:
        if s.get("missing"):
            out.append(f"| {s['name']} | - | {NOT_RUN_TEXT} | - | - | - | - |")
            continue
        for point in s["points"]:
            st = point["stats"]
            vs = point.get("vs_default")
            versus = (
                "default"
                if vs is None
                else f"{vs['difference_of_means']:+.1f}, {vs['rank_biserial']:+.2f}, "
                f"{_p(vs['p'])}"
            )
            out.append(
                f"| {s['name']} | {point['label']} | {st['mean']:.1f} +- "
                f"{st['std']:.1f} ({st['max']:.1f}) | {point['bound']:.2f} | "
                f"{point['share_of_bound']:.1%} | {versus} | {_settings(s['run'])} |"
            )
    return out


def _machines(values) -> list[str]:
    out = [
        "",
        "## Runs",
        "",
        "| experiment | task | replications x generations x pop | scale | wall s | "
        "load average (start, end) | machine | commit | finished |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, info in sorted(values["runs"].items()):
        out.append(
            f"| {key} | {info['task']} | {info['replications']} x "
            f"{info['generations']} x {info['pop']} | {info['scale']} | "
            f"{info['wall_s']:.0f} | {_load(info.get('load_average'))} | "
            f"{info['machine']} | `{info['commit']}` | {info['date']} |"
        )
    out += [
        "",
        "Wall times are of a shared CPU running other jobs at the same time (the "
        "load average says how busy it was; the runs ran at low priority): they "
        "are no speed measurement (bench/ holds those).",
    ]
    if values["not_run"]:
        out += [
            "",
            "Not run (no finished run directory): "
            + ", ".join(values["not_run"])
            + ".",
        ]
    return out


def _load(load) -> str:
    if not load or None in load:
        return "not recorded"
    return f"{load[0]:.1f}, {load[1]:.1f}"


def render(values: Mapping[str, Any]) -> str:
    """The Markdown report of ``values`` (deterministic: same dict, same bytes)."""
    lines = [
        "# Reproductions",
        "",
        "Generated by `" + values["command"] + "` (the run directories of "
        "`jaxevo/reproduce/experiments.py`, then the report); "
        "`jaxevo reproduce all --report-only` regenerates this file, its figures and "
        "`reproduction.json` (every value printed here) from existing run "
        "directories. Nothing below is typed by hand. Verdicts: a row is "
        "*reproduced* when our value lies in the band it states, *qualitative only* "
        "in its outer band, else *not reproduced*; a comparison is *reproduced* "
        "when a one-sided Mann-Whitney U test over the replications gives "
        "p < 0.05 in the paper's direction, *qualitative only* when only the "
        "medians agree in direction. Spreads are over replications "
        "(population std). Rows of experiments without a finished run say "
        "*not run*.",
    ]
    for section in values["papers"]:
        paper = section["paper"]
        lines += ["", f"## {TITLES[paper]}", "", INTROS[paper], ""]
        lines += _rows(section["rows"])
        lines += _comparisons(section["comparisons"])
        for table in section.get("tables", []):
            if table["kind"] == "c3":
                lines += _c3_table(table)
            elif table["kind"] == "behaviour":
                lines += _behaviour_table(table)
            elif table["kind"] == "grid":
                lines += _grid(table)
        lines += _sweeps(section.get("sweeps", []))
        for note in section.get("notes", []):
            lines += [
                "",
                f"{note['text']} {note['d1']:.2f} (D1) and {note['d2']:.2f} (D2).",
            ]
        for remark in section.get("remarks", []):
            lines += ["", remark]
        for caption, name in section.get("figures", []):
            lines += ["", f"![{caption}](img/{name})"]
    lines += _machines(values)
    return "\n".join(lines) + "\n"
