"""The hard-maze study (``jaxevo.reproduce.maze``): its report from run directories,
the committed report against its JSON, and (slow) a tiny study run end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from jaxevo.reproduce import maze
from jaxevo.runner.rundir import INDEX_COLUMNS

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _fake_arm(out: Path, arm: str, distance: np.ndarray, pop: int) -> None:
    """A finished arm: metrics.csv with term_distance / term_solved (G, R) and the
    study marker."""
    path = out / arm
    path.mkdir(parents=True)
    header = [*INDEX_COLUMNS, "best", "term_distance", "term_solved"]
    lines = [",".join(header)]
    for g, row in enumerate(distance):
        for r, d in enumerate(row):
            lines.append(f"{r},0,{g},{-d},{d},{float(d <= 0.05)}")
    (path / "metrics.csv").write_text("\n".join(lines) + "\n")
    settings = {"arm": arm, "pop_size": pop, "seeds": distance.shape[1],
                "generations": distance.shape[0], "reduced": True}  # fmt: skip
    record = {"settings": settings, "commit": "abc", "machine": "test",
              "started": "s", "finished": "f", "wall_s": 1.0}  # fmt: skip
    (path / maze.MARKER).write_text(json.dumps(record))


def test_report_counts_successes_and_compares_the_arms(tmp_path):
    """Solved replications, evaluations to the first success ((generation + 1) x
    pop), closest distances and the two tests (against scipy) from the run files."""
    ga = np.full((4, 5), 0.39)
    ga[2:, 0] = 0.04  # one fitness replication solves at generation 2
    ns = np.linspace(0.8, 0.3, 4)[:, None].repeat(5, 1)
    ns[1:, 1] = 0.03  # novelty: replications 1, 2, 3 solve at 1, 3, 2
    ns[3, 2] = 0.02
    ns[2:, 3] = 0.01
    _fake_arm(tmp_path, "ga", ga, pop=10)
    _fake_arm(tmp_path, "novelty", ns, pop=10)
    values = maze.collect(tmp_path, "tiny", tmp_path / "img", replays=False)
    g, n = values["arms"]["ga"], values["arms"]["novelty"]
    assert (g["solved"], n["solved"]) == (1, 3)
    assert g["evaluations_to_solve"] == [30, None, None, None, None]
    assert n["evaluations_to_solve"] == [None, 20, 40, 30, None]
    assert n["median_evaluations_to_solve"] == 30
    assert n["best_distance"] == [0.3, 0.03, 0.02, 0.01, 0.3]
    c = values["comparisons"]["novelty"]
    ref = stats.fisher_exact([[3, 2], [1, 4]])
    assert c["fisher_p"] == pytest.approx(ref.pvalue)
    mw = stats.mannwhitneyu(n["best_distance"], g["best_distance"], alternative="less")
    assert c["mann_whitney_p"] == pytest.approx(mw.pvalue)
    assert (tmp_path / "img" / maze.FIGURE).is_file()
    maze.write(values, tmp_path / "MAZE.md")
    text = (tmp_path / "MAZE.md").read_text()
    assert "| novelty search | 3 of 5 | n/a | 30 |" in text
    assert text == maze.render(json.loads((tmp_path / maze.VALUES).read_text()))


def test_report_without_finished_arms(tmp_path):
    values = maze.collect(tmp_path, "tiny", tmp_path / "img")
    assert values["arms"] == values[
        "comparisons"
    ] == {} and "No finished arm yet." in maze.render(values)


def test_committed_maze_report_is_rendered_from_its_json():
    values = json.loads((DOCS / maze.VALUES).read_text())
    assert maze.render(values) == (DOCS / "MAZE.md").read_text()
    assert (DOCS / "img" / values["figure"]).is_file()
    assert values["scale"] == "paper" and {"ga", "novelty"} <= set(values["arms"])


@pytest.mark.slow
def test_tiny_study_runs_keeps_and_moves_stale_runs(tmp_path):
    """Both arms run into run directories with markers; a second call keeps them; a
    marker with other settings makes the arm run again, the old one moved aside."""
    logs: list[str] = []
    argv = ["--scale", "tiny", "--out", str(tmp_path), "--doc", str(tmp_path / "M.md")]
    assert maze.main(argv, log=logs.append) == 0
    assert (tmp_path / "ga" / maze.MARKER).is_file()
    assert (tmp_path / "novelty" / maze.MARKER).is_file()
    assert (tmp_path / "map-elites" / maze.MARKER).is_file()
    logs.clear()
    maze.main(argv, log=logs.append)
    assert sum("finished before, kept" in line for line in logs) == 3
    marker = tmp_path / "ga" / maze.MARKER
    record = json.loads(marker.read_text())
    record["settings"]["generations"] = 99
    marker.write_text(json.dumps(record))
    logs.clear()
    maze.main([*argv, "--arms", "ga"], log=logs.append)
    assert any("moved to" in line for line in logs)
    assert list(tmp_path.glob("ga.stale-*"))
    assert "2 replications x 2 generations" in (tmp_path / "M.md").read_text()
