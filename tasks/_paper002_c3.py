"""Paper 002's tests after evolution (Blynel & Floreano 2002, section 4.2, figs. 14-15).

The best individual of each replication of a light-switch run is tested in changed
environments, ``trials`` single trials each (paper: 10 replications x 10 tests):

- ``white`` / ``grey`` / ``black``: walls of IR reflectance 1, 0.5 and 0.1
  (``env.wall_shade``; "the responses of infrared proximity sensors are lower for
  darker walls"). With ``camera=True`` the camera sees the darker walls too
  (``env.camera_wall_shade``).
- ``random``: the switch area (with its stripe) and the light (with its grey area)
  placed at random along the walls at every trial (``env.random_layout``).

A test's score is the trial fitness (lit steps on the grey area / steps); ``solved`` is
the share of tests with a score > 0 (the robot completed the sequence). The run's own
``--set`` overrides stay applied. The genomes are ``best_genomes.npz``: the best so far
of each replication, unless ``evaluate_run`` gets others (the paper takes the best of
the last generation: ``jaxevo reproduce`` passes it).

Command line::

    python -m jaxevo_tasks._paper002_c3 RUN_DIR [RUN_DIR ...] [--trials 10] [--out c3.png]

prints the table and writes the bar plot (default ``<first RUN_DIR>/plots/c3.png``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from jaxevo.runner import load_config, rundir
from jaxevo.runner.config import load_task, make_strategy, params_for_point
from jaxevo.runner.params import apply, sweep_points

WALLS = {"white": 1.0, "grey": 0.5, "black": 0.1}
CONDITIONS = (*WALLS, "random")


def conditions(camera: bool = False) -> dict[str, dict[str, Any]]:
    """Condition name -> env overrides of the paper's four tests."""
    out: dict[str, dict[str, Any]] = {}
    for name, shade in WALLS.items():
        out[name] = {"env.wall_shade": shade}
        if camera:
            out[name]["env.camera_wall_shade"] = shade
    out["random"] = {"env.random_layout": True}
    return out


@dataclasses.dataclass
class C3Result:
    """Scores of one run directory.

    Attributes:
        run_dir: the run directory.
        task: its task name.
        scores: condition -> (replications, trials) trial fitness.
    """

    run_dir: Path
    task: str
    scores: dict[str, np.ndarray]

    def summary(self) -> dict[str, dict[str, float]]:
        """condition -> mean, std (over all tests), solved share, worst replication."""
        out = {}
        for name, s in self.scores.items():
            out[name] = {
                "mean": float(s.mean()),
                "std": float(s.std()),
                "solved": float((s > 0).mean()),
                "worst_replication": float(s.mean(axis=1).min()),
            }
        return out


def evaluate_run(
    run_dir: str | Path,
    *,
    trials: int = 10,
    seed: int = 0,
    camera: bool = False,
    sweep_point: int = 0,
    genomes: np.ndarray | None = None,
) -> C3Result:
    """Test the best genome of every replication of one light-switch run directory.

    ``genomes`` (R, D) replaces the run's best-so-far genomes (e.g. the best of the
    last generation, which the paper tests).
    """
    from jaxevo_tasks.paper002 import LightSwitchTask

    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an int >= 1, got {trials!r}")
    path = rundir.existing(run_dir)
    config = load_config(path)
    task = load_task(config.task)
    if config.quick:
        task = task.quick_task()
    if not isinstance(task, LightSwitchTask):
        raise ValueError(
            f"{path}: C3 tests need a lightswitch-ctrnn or lightswitch-pnn run, "
            f"not {config.task!r}"
        )
    best = rundir.read_best(path / rundir.BEST)
    points = sweep_points(config.sweep)
    if not 0 <= sweep_point < len(points):
        raise ValueError(
            f"sweep_point {sweep_point} is out of range; valid: 0..{len(points) - 1}"
        )
    strategy = make_strategy(config, task)
    base, strategy_params = params_for_point(
        task, strategy, config, points[sweep_point]
    )
    if genomes is None:
        genomes = np.asarray(best["genomes"][sweep_point])
    genomes = np.asarray(genomes)
    if genomes.shape != best["genomes"][sweep_point].shape:
        raise ValueError(
            f"genomes must have the shape {best['genomes'][sweep_point].shape} of the "
            f"run's best genomes, got {genomes.shape}"
        )
    test_task = dataclasses.replace(task, n_trials=trials)
    scores_fn = jax.jit(jax.vmap(test_task.trial_fitness, in_axes=(0, 0, None)))
    keys = jax.random.split(jax.random.key(seed), genomes.shape[0])
    scores = {}
    for name, overrides in conditions(camera).items():
        params, _ = apply(base, strategy_params, overrides)
        task.validate_params(params)
        scores[name] = np.asarray(scores_fn(keys, genomes, params))
    return C3Result(run_dir=path, task=config.task, scores=scores)


def table(results: Sequence[C3Result]) -> str:
    """Plain-text table: per run and condition the mean, std and solved share."""
    header = ["task", "condition", "mean", "std", "solved", "worst rep"]
    rows = []
    for result in results:
        for name, stats in result.summary().items():
            rows.append(
                [
                    result.task,
                    name,
                    f"{stats['mean']:.3f}",
                    f"{stats['std']:.3f}",
                    f"{stats['solved']:.2f}",
                    f"{stats['worst_replication']:.3f}",
                ]
            )
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    return "\n".join(
        "  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True))
        for row in [header, *rows]
    )


def plot(results: Sequence[C3Result], path: str | Path) -> None:
    """Bar plot like figures 14-15: one panel per run, one bar per condition."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.6 * len(results), 3.4))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, len(results), sharey=True))
    colours = {"white": "white", "grey": "0.6", "black": "0.15", "random": "tab:blue"}
    for ax, result in zip(axes, results, strict=True):
        names = list(result.scores)
        stats = result.summary()
        means = [stats[n]["mean"] for n in names]
        stds = [stats[n]["std"] for n in names]
        ax.bar(
            names,
            means,
            yerr=stds,
            capsize=4,
            color=[colours.get(n, "0.5") for n in names],
            edgecolor="k",
        )
        ax.set_title(result.task, fontsize=10)
        ax.set_ylim(0.0, 1.0)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("fitness (mean +- std over tests)")
    fig.tight_layout()
    fig.savefig(Path(path), dpi=90)


def c3_tests(
    run_dirs: str | Path | Sequence[str | Path],
    *,
    trials: int = 10,
    seed: int = 0,
    camera: bool = False,
    out: str | Path | None = None,
) -> list[C3Result]:
    """Run the tests on every run directory, write the bar plot, return the results.

    Args:
        run_dirs: one or more light-switch run directories (e.g. a CTRNN and a PNN run).
        trials: single-trial tests per replication and condition (paper: 10).
        seed: key of the tests.
        camera: the camera sees the darker walls too.
        out: the bar plot (.png); default ``<first run dir>/plots/c3.png``.
    """
    if isinstance(run_dirs, str | Path):
        run_dirs = [run_dirs]
    if not run_dirs:
        raise ValueError("c3_tests needs at least one run directory")
    results = [
        evaluate_run(d, trials=trials, seed=seed, camera=camera) for d in run_dirs
    ]
    if out is None:
        out = results[0].run_dir / rundir.PLOTS / "c3.png"
    out = Path(out)
    if out.suffix.lower() != ".png":
        raise ValueError(f"--out {out} must end in .png")
    out.parent.mkdir(parents=True, exist_ok=True)
    plot(results, out)
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: print the C3 table and write the bar plot; 2 on bad input."""
    parser = argparse.ArgumentParser(
        prog="python -m jaxevo_tasks._paper002_c3", description=__doc__.split("\n")[0]
    )
    parser.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    parser.add_argument("--trials", type=int, default=10, help="tests per replication")
    parser.add_argument("--seed", type=int, default=0, help="key of the tests")
    parser.add_argument("--camera", action="store_true", help="camera sees dark walls")
    parser.add_argument("--out", help="bar plot .png (default RUN_DIR/plots/c3.png)")
    args = parser.parse_args(argv)
    try:
        results = c3_tests(
            args.run_dirs,
            trials=args.trials,
            seed=args.seed,
            camera=args.camera,
            out=args.out,
        )
    except ValueError as err:
        print(f"c3: error: {str(err).splitlines()[0]}", file=sys.stderr)
        return 2
    print(table(results))
    out = args.out or results[0].run_dir / rundir.PLOTS / "c3.png"
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
