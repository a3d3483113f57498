"""Lehman & Stanley's (2011) hard-maze experiment: objective fitness against novelty
search, from run directories to a report regenerated from them.

    python -m jaxevo.reproduce.maze [--scale paper|quick|tiny] [--out DIR]
        [--arms ga novelty] [--report-only] [--doc FILE]

Each arm (``jaxevo_tasks.maze.arm_settings``: the GA told the fitness
``-distance to the goal``, or novelty search over the same GA with Lehman &
Stanley's dynamic archive threshold) is one run directory ``OUT/<arm>`` of the
``hard-maze`` task, every replication a vmapped axis of one program, plus the marker
``study.json`` (the settings, the commit of the code, the machine, start and end
time, wall seconds), written last. A finished arm with today's settings is kept; an
unfinished one (no marker) with today's settings is resumed from its checkpoint,
bit-exactly; any other is moved aside to ``<arm>.stale-<time>``. Two processes may
run the two arms at once (``--arms ga`` and ``--arms novelty``, same ``--out``).

The report (``docs/MAZE.md`` at paper scale, else ``OUT/MAZE.md``; ``maze.json``
beside it holds every value it prints, ``img/`` its figure) reads every finished arm:
the replications that reached the goal (success: within the task's success radius at
the end of an episode, in any generation), the evaluations until the first success,
the smallest final distance to the goal, and the comparisons of every arm with the
fitness arm: Fisher's exact test of the success counts, Mann-Whitney U of the smallest
distances. A third arm, MAP-Elites (the task's own grid and emitter), is not in the
paper: it shows where quality-diversity stands on the same budget.

Scales: ``paper`` is the paper's population (250) for 500 generations (125,000
evaluations per replication), 10 replications; ``quick`` and ``tiny`` are reduced.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

TASK = "hard-maze"
MARKER = "study.json"
VALUES = "maze.json"
FIGURE = "maze_hard_distance.png"


@dataclasses.dataclass(frozen=True)
class Scale:
    """Replications, population and generations of one arm."""

    seeds: int
    pop_size: int
    generations: int
    reduced: bool = False

    @property
    def evaluations(self) -> int:
        """Evaluations per replication."""
        return self.pop_size * self.generations


SCALES = {
    "paper": Scale(seeds=10, pop_size=250, generations=500),
    "quick": Scale(seeds=4, pop_size=100, generations=60, reduced=True),
    "tiny": Scale(seeds=2, pop_size=8, generations=2, reduced=True),
}


def _settings(arm: str, scale: Scale) -> dict[str, Any]:
    from jaxevo.tasks import get
    from jaxevo_tasks.maze import arm_settings

    options, overrides = arm_settings(get(TASK), arm)
    return {
        "task": TASK,
        "arm": arm,
        **dataclasses.asdict(scale),
        "strategy_options": options,
        "overrides": overrides,
    }


def _started_config_matches(path: Path, settings: Mapping[str, Any]) -> bool:
    """Whether an unfinished run directory was started with ``settings``."""
    from jaxevo.runner import load_config

    try:
        config = load_config(path)
    except ValueError:
        return False
    return (
        config.task == settings["task"]
        and config.strategy == settings["arm"]
        and config.generations == settings["generations"]
        and config.pop_size == settings["pop_size"]
        and list(config.seeds) == list(range(settings["seeds"]))
        and dict(config.overrides) == settings["overrides"]
        and all(
            config.strategy_options.get(k) == v
            for k, v in settings["strategy_options"].items()
        )
    )


def run_arm(out: str | Path, arm: str, scale: Scale, log=print) -> Path:
    """Run (or resume, or keep) one arm's run directory ``out/<arm>``."""
    from jaxevo.reproduce.runs import code_commit, machine, move_aside, utc
    from jaxevo.runner import evolve, resume, rundir

    code = code_commit()
    settings = _settings(arm, scale)
    path = Path(out) / arm
    marker = path / MARKER
    if marker.is_file():
        if json.loads(marker.read_text()).get("settings") == settings:
            log(f"maze: {arm}: finished before, kept ({path})")
            return path
    resumable = not marker.is_file() and _started_config_matches(path, settings)
    if path.exists() and not resumable:
        aside = move_aside(path, "stale")
        log(f"maze: {arm}: a run with other settings moved to {aside}")
    started, t0 = utc(), time.perf_counter()
    if path.exists() and (path / rundir.CHECKPOINTS).is_dir():
        log(f"maze: {arm}: resuming the unfinished run in {path}")
        resume(path)
    else:
        if path.exists():  # started, but no checkpoint yet: start again
            move_aside(path, "unfinished")
        path.parent.mkdir(parents=True, exist_ok=True)
        log(f"maze: {arm}: running {TASK} ({started})")
        evolve(
            TASK,
            out=path,
            strategy=arm,
            seeds=scale.seeds,
            generations=scale.generations,
            pop_size=scale.pop_size,
            strategy_options=settings["strategy_options"],
            overrides=settings["overrides"],
        )
    wall = time.perf_counter() - t0
    record = {
        "settings": settings,
        "commit": code,
        "machine": machine(),
        "started": started,
        "finished": utc(),
        "wall_s": round(wall, 1),
    }
    marker.write_text(json.dumps(record, indent=1) + "\n")
    log(f"maze: {arm}: done in {wall:.0f} s")
    return path


# ------------------------------------------------------------------- the report
def arm_values(path: Path) -> dict[str, Any]:
    """Success, evaluations to success and distances of one finished arm."""
    from jaxevo.runner import rundir

    record = json.loads((path / MARKER).read_text())
    pop = record["settings"]["pop_size"]
    _, metrics = rundir.read_metrics(path / rundir.METRICS)
    solved = np.asarray(metrics["term_solved"])[:, 0, :] > 0.5  # (G, R)
    distance = np.asarray(metrics["term_distance"], np.float64)[:, 0, :]
    first = [int(np.argmax(c)) if c.any() else None for c in solved.T]
    evaluations = [None if g is None else (g + 1) * pop for g in first]
    reached = [e for e in evaluations if e is not None]
    best = distance.min(0)
    from jaxevo.tasks import get

    radius = float(np.asarray(get(TASK).default_params().success_radius))
    return {
        "success_radius": radius,
        "commit": record["commit"],
        "machine": record["machine"],
        "started": record["started"],
        "finished": record["finished"],
        "wall_s": record["wall_s"],
        "settings": record["settings"],
        "replications": int(solved.shape[1]),
        "solved": len(reached),
        "first_solved_generation": first,
        "evaluations_to_solve": evaluations,
        "median_evaluations_to_solve": float(np.median(reached)) if reached else None,
        "best_distance": [round(float(d), 4) for d in best],
        "median_best_distance": round(float(np.median(best)), 4),
        "best_so_far_distance": np.minimum.accumulate(distance, axis=0),
    }


def collect(
    out: str | Path, scale: str, img_dir: str | Path, *, replays: bool = True
) -> dict[str, Any]:
    """Every value of the report, from the finished arms under ``out`` (``replays``:
    also replay every replication's best individual and draw one path per arm)."""
    from jaxevo.reproduce.stats import fisher_exact, mann_whitney
    from jaxevo_tasks.maze import ARMS

    out = Path(out)
    arms = {}
    for arm in ARMS:
        if (out / arm / MARKER).is_file():
            arms[arm] = arm_values(out / arm)
    values: dict[str, Any] = {"task": TASK, "scale": scale, "arms": {}}
    if arms:
        img = Path(img_dir)
        img.mkdir(parents=True, exist_ok=True)
        _distance_figure(arms, img / FIGURE)
        values["figure"] = FIGURE
        if replays:
            values["paths"] = _replays(out, arms, img)
    for arm, v in arms.items():
        values["arms"][arm] = {
            k: x for k, x in v.items() if k != "best_so_far_distance"
        }
    values["comparisons"] = {}
    if "ga" in arms:
        ga = arms["ga"]
        for arm, v in arms.items():
            if arm == "ga":
                continue
            fisher = fisher_exact(
                v["solved"], v["replications"], ga["solved"], ga["replications"]
            )
            mw = mann_whitney(v["best_distance"], ga["best_distance"], "less")
            values["comparisons"][arm] = {
                "fisher_p": fisher.p,
                "mann_whitney_p": mw.p,
                "mann_whitney_method": mw.method,
                "cles_closer": 1.0 - mw.cles,
            }
    return values


def _replays(out: Path, arms: Mapping[str, dict[str, Any]], img: Path) -> list[list]:
    """Replay every arm's best individual of each replication (``jaxevo replay``'s
    program, key 0): adds ``replay_distance`` / ``replay_solved`` per replication to
    ``arms`` and draws the first replication whose replay reaches the goal (else
    replication 0). Returns [[arm, replication, file], ...]."""
    import tempfile

    from jaxevo.runner.inspect import replay

    drawn = []
    with tempfile.TemporaryDirectory() as scratch:
        for arm, v in arms.items():
            distances = []
            for r in range(v["replications"]):
                rollout = replay(out / arm, Path(scratch) / f"{r}.png", replication=r)
                distances.append(round(float(rollout["distance"][-1]), 4))
            solved = [bool(d < v["success_radius"]) for d in distances]
            v["replay_distance"], v["replay_solved"] = distances, sum(solved)
            v["moved_start_solved"] = _robustness(out / arm, v["success_radius"])
            replication = solved.index(True) if any(solved) else 0
            name = f"maze_hard_{arm}_path.png"
            (Path(scratch) / f"{replication}.png").replace(img / name)
            drawn.append([arm, replication, name])
    return drawn


#: start offsets (m) of the robustness check, each along x and along y
START_OFFSETS = (-1e-3, -1e-4, -1e-5, -1e-6, 1e-6, 1e-5, 1e-4, 1e-3)


def _robustness(path: Path, radius: float) -> list[float]:
    """Per replication, the share of ``START_OFFSETS`` start positions (moved along x
    or y, 16 in all) from which its best individual reaches the goal."""
    import jax
    import jax.numpy as jnp

    from jaxevo.runner import rundir
    from jaxevo.tasks import get

    task = get(TASK)
    params = task.default_params()
    arena = params.env.arena
    offsets = np.zeros((2 * len(START_OFFSETS), 4), np.float32)
    for i, d in enumerate(START_OFFSETS):
        offsets[2 * i, [0, 2]] = d
        offsets[2 * i + 1, [1, 3]] = d

    def distance(genome, offset):
        moved = arena.replace(start_region=arena.start_region + offset)
        p = params.replace(env=params.env.replace(arena=moved))
        return task.evaluate(jax.random.key(0), genome, p).terms["distance"]

    over_starts = jax.vmap(distance, in_axes=(None, 0))
    genomes = jnp.asarray(rundir.read_best(path / rundir.BEST)["genomes"][0])
    d = jax.jit(jax.vmap(over_starts, in_axes=(0, None)))(genomes, jnp.asarray(offsets))
    return [round(float(x), 3) for x in np.mean(np.asarray(d) < radius, axis=1)]


def _distance_figure(arms: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    from jaxevo.reproduce.report import _figure

    fig, (solved_ax, dist_ax) = _figure(1, 2, size=(9.0, 3.4))
    for arm, v in arms.items():
        curves = v["best_so_far_distance"]  # (G, R)
        pop = v["settings"]["pop_size"]
        x = (np.arange(curves.shape[0]) + 1) * pop
        first = np.asarray(
            [np.inf if e is None else e for e in v["evaluations_to_solve"]]
        )
        share = (first[None, :] <= x[:, None]).mean(1)
        name = ARM_NAMES.get(arm, arm)
        (line,) = solved_ax.step(x, share, where="post", label=name)
        dist_ax.plot(x, np.median(curves, 1), color=line.get_color(), label=name)
        dist_ax.plot(x, curves, color=line.get_color(), alpha=0.25, lw=0.7)
    solved_ax.set_ylabel("replications solved")
    solved_ax.set_ylim(-0.02, 1.02)
    dist_ax.set_ylabel("closest final distance to the goal (m)")
    for ax in (solved_ax, dist_ax):
        ax.set_xlabel("evaluations")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def write(values: Mapping[str, Any], doc: str | Path) -> None:
    """Write the JSON (``maze.json``) beside the document, then the document
    rendered from it."""
    from jaxevo.reproduce import report

    report.write(values, doc, values_name=VALUES, render_values=render)


ARM_NAMES = {
    "ga": "objective fitness (GA)",
    "novelty": "novelty search",
    "map-elites": "MAP-Elites",
}


def _evals(x: float | None) -> str:
    return "n/a" if x is None else f"{x:,.0f}"


def render(values: Mapping[str, Any]) -> str:
    """The report document from its JSON values (byte for byte)."""
    lines = [
        "# Deceptive maze: objective fitness against novelty search",
        "",
        "Generated by `python -m jaxevo.reproduce.maze --report-only` from the run "
        "directories; do not edit by hand.",
        "",
        'Lehman & Stanley (2011), "Abandoning objectives: evolution through the search '
        'for novelty alone": in their hard maze, novelty search (NEAT) solved nearly '
        "every run and objective-based NEAT few. Task `hard-maze` "
        "(`jaxevo_tasks.maze`: the paper's map, robot and sensors; a fixed-topology "
        "feed-forward net instead of NEAT; fitness `-final distance to the goal`). "
        "The fitness and novelty arms run the same GA (truncation 20 %, one elite, "
        "every gene mutated with sigma 0.1); novelty search tells it the k-NN "
        "novelty (k = 15) of the final (x, y) instead of the fitness, with Lehman & "
        "Stanley's dynamic archive threshold starting at 6 cm.",
        "",
    ]
    arms = values["arms"]
    if "map-elites" in arms:
        lines[-2] += (
            " MAP-Elites, not in the paper, keeps the best individual of each cell "
            "of a 20 x 20 grid over the final (x, y) and varies its elites "
            "(iso-line, sigma 0.1): quality-diversity on the same budget."
        )
    if not arms:
        return "\n".join([*lines, "No finished arm yet.", ""])
    first = next(iter(arms.values()))
    s = first["settings"]
    scale = values["scale"] + (" (reduced)" if s["reduced"] else "")
    lines += [
        f"Scale: {scale}: {s['seeds']} replications x {s['generations']} generations "
        f"x population {s['pop_size']} ({s['pop_size'] * s['generations']:,} "
        "evaluations per replication)"
        + (
            ": the paper's population; the budget is ours (the paper is not in "
            "this repository to check its run length)."
            if values["scale"] == "paper"
            else "."
        ),
        "",
        "| arm | solved | best replayed: solves | median evaluations to solve "
        "(solved ones) | median closest distance (m) "
        "| commit | machine | finished | wall |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for arm, v in arms.items():
        replayed = v.get("replay_solved")
        lines.append(
            f"| {ARM_NAMES.get(arm, arm)} | {v['solved']} of {v['replications']} "
            f"| {'n/a' if replayed is None else replayed} "
            f"| {_evals(v['median_evaluations_to_solve'])} "
            f"| {v['median_best_distance']:.3f} | `{v['commit']}` | {v['machine']} "
            f"| {v['finished']} | {v['wall_s']:.0f} s |"
        )
    lines.append("")
    for arm, v in arms.items():
        firsts = ", ".join(_evals(e) for e in v["evaluations_to_solve"])
        dists = ", ".join(f"{d:.3f}" for d in v["best_distance"])
        line = (
            f"- {ARM_NAMES.get(arm, arm)}: evaluations to the first success per "
            f"replication: {firsts}; closest distance per replication: {dists}"
        )
        if v.get("replay_distance") is not None:
            again = ", ".join(f"{d:.3f}" for d in v["replay_distance"])
            moved = ", ".join(f"{m:.2f}" for m in v["moved_start_solved"])
            line += (
                f"; its best individual replayed ends at: {again}; share of the 16 "
                f"moved starts from which it reaches the goal: {moved}"
            )
        lines.append(line + ".")
    if any(v.get("replay_distance") is not None for v in arms.values()):
        lines += [
            "",
            "*Replayed*: `jaxevo replay`'s program (one genome, key 0; the task has "
            "no noise) re-runs each replication's best individual. Where it ends "
            "elsewhere than in evolution, the path is chaotic: it slides along walls, "
            "and the float rounding of a differently compiled program (one genome "
            "instead of a batch of 250 in a scan) sends it another way. "
            '"Solved" counts what evolution scored. *Moved starts*: the same best '
            "individual started 1 um to 1 mm away along x or y (16 starts: "
            f"{', '.join(f'{d:g}' for d in START_OFFSETS)} m); a share well below 1 "
            "means that a solution is one path among neighbours that fail.",
        ]
    for arm, c in values["comparisons"].items():
        v, ga = arms[arm], arms["ga"]
        name = ARM_NAMES.get(arm, arm)
        lines += [
            "",
            f"{name[0].upper()}{name[1:]} solved {v['solved']} of "
            f"{v['replications']} replications, objective fitness {ga['solved']} of "
            f"{ga['replications']} (Fisher's exact test, two-sided: "
            f"p = {c['fisher_p']:.2g}). Closest distance to the goal, {name} against "
            "fitness: one-sided Mann-Whitney U "
            f"p = {c['mann_whitney_p']:.2g} ({c['mann_whitney_method']}); one of its "
            "replications ends closer than a fitness one with probability "
            f"{c['cles_closer']:.2f}.",
        ]
    c = values["comparisons"].get("novelty")
    if c:
        ns, ga = arms["novelty"], arms["ga"]
        ordered = ns["solved"] > ga["solved"] and c["fisher_p"] < 0.05
        verdict = "reproduced" if ordered else "not reproduced"
        lines += [
            "",
            f"**Verdict: the paper's ordering (novelty search solves the hard maze "
            f"more often than objective fitness) is {verdict}** "
            f"({ns['solved']} against {ga['solved']} of {ns['replications']}, "
            f"p = {c['fisher_p']:.2g}). The paper's rate (nearly every run) is not "
            f"matched: {ns['solved']} of {ns['replications']} within "
            f"{ns['settings']['pop_size'] * ns['settings']['generations']:,} "
            "evaluations (our controller is a fixed-topology net; the paper's "
            "evolved with NEAT).",
        ]
    if values.get("figure"):
        lines += [
            "",
            f"![success and distance to the goal over evaluations](img/{values['figure']})",
            "",
            "Left: share of the replications that reached the goal so far. Right: "
            "closest final distance to the goal so far (median line, replications "
            "faint). The dead end that the straight line to the goal runs into lies "
            "0.39 m from the goal.",
        ]
    for arm, replication, name in values.get("paths", []):
        lines += [
            "",
            f"![{arm} path](img/{name})",
            "",
            f"{ARM_NAMES.get(arm, arm)}: the best individual of replication "
            f"{replication} replayed (`jaxevo replay`).",
        ]
    lines.append("")
    return "\n".join(lines)


def default_doc(scale: str, out: Path) -> Path:
    """Where the report goes by default."""
    if scale == "paper":
        return Path(__file__).resolve().parents[2] / "docs" / "MAZE.md"
    return out / "MAZE.md"


def main(argv: Sequence[str] | None = None, log=print) -> int:
    """Run the arms (unless ``--report-only``), then regenerate the report."""
    from jaxevo_tasks.maze import ARMS

    parser = argparse.ArgumentParser(
        prog="python -m jaxevo.reproduce.maze", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--scale", choices=tuple(SCALES), default="paper")
    parser.add_argument("--out", help="folder of the run directories")
    parser.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS))
    parser.add_argument(
        "--doc", help="the report (default docs/MAZE.md at paper scale)"
    )
    parser.add_argument("--report-only", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path("runs") / f"maze-{args.scale}"
    doc = Path(args.doc) if args.doc else default_doc(args.scale, out)
    if not args.report_only:
        for arm in args.arms:
            run_arm(out, arm, SCALES[args.scale], log=log)
    write(collect(out, args.scale, doc.parent / "img"), doc)
    log(f"maze: wrote {doc} and {doc.with_name(VALUES)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
