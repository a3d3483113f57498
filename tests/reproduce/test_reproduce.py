"""`jaxevo reproduce` end to end at the tiny scale, and the committed report's
consistency with the JSON it was rendered from."""

import json
from pathlib import Path

import numpy as np
import pytest

from jaxevo.cli import main
from jaxevo.reproduce import report, runs
from jaxevo.reproduce.experiments import PAPERS, SCALES, experiments
from jaxevo.reproduce.render import render
from jaxevo.runner import rundir
from tests.cli_checks import expect_error

DOCS = Path(__file__).resolve().parents[2] / "docs"
VERDICTS = {
    report.REPRODUCED,
    report.QUALITATIVE,
    report.NOT_REPRODUCED,
    report.NOT_RUN,
    report.NO_VERDICT,
}


def test_tiny_run_and_report(tmp_path, capsys):
    """A tiny D1 sweep through the CLI; the report regenerates from its JSON byte for
    byte and prints the run directory's values; a second call keeps the run."""
    out, doc = tmp_path / "runs", tmp_path / "doc" / "REPRODUCTION.md"
    argv = ["reproduce", "003", "--scale", "tiny", "--out", out, "--doc", doc]
    argv += ["--only", "d1-threshold", "--no-progress"]
    assert main([str(a) for a in argv]) == 0
    text = doc.read_text()
    values = json.loads(doc.with_name(report.VALUES).read_text())
    assert render(values) == text
    path = out / "003" / "d1-threshold"
    summary = rundir.read_json(path / rundir.SUMMARY)
    marker = json.loads((path / runs.MARKER).read_text())
    (section,) = [p for p in values["papers"] if p["paper"] == "003"]
    (sweep,) = [s for s in section["sweeps"] if s["name"] == "d1-threshold"]
    # the default point first, the other tested against it; values = summary.json's
    assert [p["values"]["task.threshold"] for p in sweep["points"]] == [0.0, 1.0]
    for point, ref in zip(sweep["points"], summary["points"], strict=True):
        final = np.asarray(ref["per_replication"])
        assert point["stats"]["mean"] == pytest.approx(final.mean(), rel=1e-6)
        assert point["stats"]["max"] == pytest.approx(final.max(), rel=1e-6)
    vs = sweep["points"][1]["vs_default"]
    assert 0.0 <= vs["p"] <= 1.0 and -1.0 <= vs["rank_biserial"] <= 1.0
    assert sweep["run"]["commit"] == marker["commit"] and marker["wall_s"] > 0
    assert (sweep["run"]["replications"], sweep["run"]["generations"]) == (2, 2)
    # an output that stays 0 scores sum(10 - 5 |sin|) over D2's schedule (~2028)
    assert 2000 < section["notes"][0]["d2"] < 2050
    # the rest is reported as not run; the figure the text shows exists
    assert "003/d1-snn-sine" in values["not_run"] and "**not run**" in text
    name = "repro_paper003_d1_hypotheses.png"
    assert f"(img/{name})" in text and (doc.parent / "img" / name).is_file()
    assert main([str(a) for a in argv]) == 0
    assert "finished before, kept" in capsys.readouterr().out
    assert doc.read_text() == text
    # the D1 row's logic on that run directory (its first point is the default D1)
    found = report.load_runs(out, "tiny")
    d1 = {e.key: e for e in experiments("tiny")}["003/d1-snn-sine"]
    found[d1.key] = report.Run(d1, path)
    rows = report.paper003(found, tmp_path)["rows"]
    (row,) = [r for r in rows if r["claim"].startswith("D1")]
    final = np.asarray(summary["points"][0]["per_replication"])
    assert row["ours"]["mean"] == pytest.approx(final.mean(), rel=1e-6)
    expected = report.band_verdict(
        final.mean(), (0.98 * 991.79, 1.02 * 991.79), (0.9 * 991.79, 1.1 * 991.79)
    )
    assert row["verdict"] == expected != report.NOT_RUN


def test_committed_report_is_rendered_from_its_json():
    values = json.loads((DOCS / report.VALUES).read_text())
    assert render(values) == (DOCS / "REPRODUCTION.md").read_text()
    for section in values["papers"]:
        for _, name in section["figures"]:
            assert (DOCS / "img" / name).is_file(), name
        for r in section["rows"]:
            assert r["verdict"] in VERDICTS


def test_comparison_verdicts():
    better, worse = np.arange(10.0) + 20, np.arange(10.0)
    c = report.comparison("A", better, "B", worse, "A > B", "A better", [])
    assert c["verdict"] == report.REPRODUCED and c["p"] < 1e-3 and c["cles"] == 1.0
    close = report.comparison("A", worse + 0.5, "B", worse, "A > B", "", [])
    assert close["verdict"] == report.QUALITATIVE and close["p"] > 0.05
    flip = report.comparison("A", worse, "B", better, "A > B", "", [])
    assert flip["verdict"] == report.NOT_REPRODUCED


def test_every_scale_lists_every_paper():
    for scale in SCALES:
        keys = [e.key for e in experiments(scale)]
        assert len(keys) == len(set(keys))
        assert {k.split("/")[0] for k in keys} == set(PAPERS)
    paper = {e.key: e for e in experiments("paper")}
    assert (paper["002/rl-pnn"].seeds, paper["002/rl-pnn"].generations) == (10, 100)
    assert paper["003/d1-snn-sine"].seeds == 40 and not paper["003/d1-snn-sine"].reduced
    assert all(e.reduced for e in experiments("tiny"))


def test_bad_input(tmp_path, capsys):
    expect_error(
        capsys,
        ["reproduce", "003", "--scale", "tiny", "--out", tmp_path, "--only", "nope"],
        r"--only: unknown experiment\(s\) nope; valid: d1-snn-sine",
    )
    with pytest.raises(ValueError, match="unknown scale"):
        experiments("huge")
