"""bench/RESULTS.md's generated section is what bench/render_results.py makes of the committed
result files, and the renderer reads benchmark logs and test runs correctly."""

from bench import render_results as R
from bench.common import Row, format_row


def test_committed_section_renders_from_the_committed_files():
    text = R.RESULTS.read_text()
    assert R.current_section(text) == R.render(), (
        "bench/RESULTS.md is stale: run python bench/render_results.py"
    )


def test_log_rows_read_back_what_format_row_printed():
    rows = [
        Row(
            "world pop=65536",
            7.48e8,
            1160.0,
            "numpy loop",
            "robot-steps/s",
            ">=1e9",
            False,
        ),
        Row("ctrnn pop=10 unroll=4", 3.25e10, unit="neuron-steps/s"),
        Row("flops per robot-step (analytic)", 9430.0, unit="flop"),
    ]
    log = "\n".join(
        ["## world2d", format_row(rows[0]), "    a note", format_row(rows[1]), "noise"]
        + [format_row(rows[2])]
    )
    parsed = R.rows_from_log(log)
    assert [r["figure"] for r in parsed] == [r.figure for r in rows]
    assert parsed[0]["jaxevo"] == 7.48e8 and parsed[0]["peer"] == 1160.0
    assert parsed[0]["peer_name"] == "numpy loop" and parsed[0]["met"] is False
    assert parsed[0]["target"] == ">=1e9" and parsed[0]["note"] == "a note"
    assert parsed[1]["unit"] == "neuron-steps/s" and parsed[1]["met"] is None
    assert parsed[2]["jaxevo"] == 9430.0


def test_test_outcomes_of_a_pytest_log(tmp_path):
    log = tmp_path / "run.log"
    log.write_text(
        "....F\nFAILED tests/a.py::test_x - AssertionError\n"
        "1 failed, 4 passed, 2 skipped in 3.0s\n"
    )
    counts, failed = R.test_outcomes(log)
    assert counts == {"failed": 1, "passed": 4, "skipped": 2}
    assert failed == ["tests/a.py::test_x"]
