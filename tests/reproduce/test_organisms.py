"""The D3 claims of the report, counted from synthetic online records whose gaits and
part fitness are known by construction (no physics here; the driver that writes real
records is tested in tests/tasks/test_organism_tasks.py)."""

import types

import numpy as np
import pytest

from jaxevo.reproduce import organisms
from jaxevo.reproduce.report import NOT_REPRODUCED, REPRODUCED

R, G, P, F = 2, 20, 3, 100
WAVE = 0.5 * np.sin(2 * np.pi * 4 * np.arange(F) / F)
SHIFTED = 0.5 * np.sin(2 * np.pi * 4 * np.arange(F) / F + np.pi / 2)


def _run(tmp_path, hinge, commands=None, metrics=None):
    fitness = np.zeros((R, G, P))
    fitness[:, :, 1] = 1.0  # slot 1 is the best of every generation
    np.savez(
        tmp_path / "online_records.npz",
        fitness=fitness,
        hinge=hinge,
        commands=hinge if commands is None else commands,
    )
    info = {"replications": R, "generations": G, "pop": P, "scale": "paper"}
    return types.SimpleNamespace(path=tmp_path, metrics=metrics or {}, info=info)


def _gait(modules, at):
    """Hinge (R, G, P, F, M): the best slot of generation index g plays at[g]."""
    hinge = np.zeros((R, G, P, F, modules))
    for g, traces in at.items():
        for m, trace in traces.items():
            hinge[:, g, 1, :, m] = trace
    return hinge


def test_quadruped_claims_count_the_constructed_phases(tmp_path):
    # paper ids -> index - 1; generation 2 -> index 1, generation 10 -> index 9
    gen2 = {0: WAVE, 3: -WAVE, 1: WAVE, 2: WAVE, 5: WAVE, 6: SHIFTED}
    gen10 = {0: WAVE, 3: -WAVE, 1: WAVE, 2: WAVE, 5: SHIFTED, 6: -SHIFTED}
    run = _run(tmp_path, _gait(7, {1: gen2, 9: gen10}))
    rows, table = organisms._quadruped(run, "test")
    assert [r["verdict"] for r in rows] == [REPRODUCED] * 5
    assert all(r["ours"]["mean"] == R for r in rows)
    assert table["rows"][0][:3] == ["1-4", "2", "anti-phase, anti-phase"]
    # the diagonal in phase at generation 10 as well: that claim fails
    gen10[5] = WAVE
    run = _run(tmp_path, _gait(7, {1: gen2, 9: gen10}))
    rows, _ = organisms._quadruped(run, "test")
    assert rows[3]["verdict"] == NOT_REPRODUCED and rows[3]["ours"]["mean"] == 0


def test_random_organism_appendix_and_backbone(tmp_path):
    moving = {m: WAVE for m in range(7)}
    hinge = _gait(7, {13: {**moving, 5: np.zeros(F)}})  # module 6 holds still
    commands = _gait(7, {13: {**moving, 0: np.full(F, 0.2), 5: np.zeros(F)}})
    rows, table = organisms._random(_run(tmp_path, hinge, commands))
    assert [r["verdict"] for r in rows] == [REPRODUCED, REPRODUCED]
    assert "quiet modules per replication: 1,6; 1,6" in rows[0]["extra"]
    assert table["rows"][0][1].startswith("0.0 ")  # module 1's commands still
    # module 1 moving its own hinge: no appendix
    rows, _ = organisms._random(_run(tmp_path, hinge, hinge))
    assert rows[0]["verdict"] == NOT_REPRODUCED
    # every module quiet (nets that never spike): neither claim counts
    rows, _ = organisms._random(_run(tmp_path, hinge, np.zeros_like(hinge)))
    assert [r["verdict"] for r in rows] == [NOT_REPRODUCED, NOT_REPRODUCED]


def test_disrupted_collapse_recovery_and_rescore(tmp_path):
    g = np.arange(1, G + 1, dtype=float)[:, None, None] * np.ones((1, 1, R))
    docked = np.where(g <= 10, 1.0, 0.0)
    big = docked * 2.0 + (g > 10) * (g - 11) * 0.1  # collapses to 0, then climbs
    small = docked * 2.0 + (g > 10) * (g - 10) * 0.6  # 2.4 at generation 14
    whole = docked * 2.0 + (g > 10) * 1.0
    metrics = {"part0_best": big, "part1_best": small, "organism_best": whole}
    rows, parts = organisms._disrupted(_run(tmp_path, _gait(5, {}), metrics=metrics))
    assert [r["verdict"] for r in rows] == [REPRODUCED] * 3
    assert parts["small"].shape == (G, R)
    metrics["part1_best"] = docked * 2.0  # the small part never moves again
    rows, _ = organisms._disrupted(_run(tmp_path, _gait(5, {}), metrics=metrics))
    assert rows[1]["verdict"] == NOT_REPRODUCED


@pytest.mark.parametrize(
    "hits, verdict", [([1, 1], REPRODUCED), ([0, 0], NOT_REPRODUCED)]
)
def test_count_rows(hits, verdict, tmp_path):
    row = organisms._count_row(
        "c", "p", np.asarray(hits, bool), _run(tmp_path, _gait(1, {}))
    )
    assert row["verdict"] == verdict
