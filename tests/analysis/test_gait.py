"""Gait analysis against closed forms: phase lags of shifted sines, NumPy's
correlation, amplitudes of known sines, and the best slot of a generation."""

import numpy as np
import pytest

from jaxevo.analysis.gait import amplitude, best_slot_traces, phase_relation

FRAMES = np.arange(100)


def _sine(phase_deg, amp=0.5, cycles=5):
    return amp * np.sin(2 * np.pi * cycles * FRAMES / 100 + np.radians(phase_deg))


@pytest.mark.parametrize(
    ("shift", "relation"),
    [(0, "in phase"), (30, "in phase"), (90, "out of phase"), (180, "anti-phase")],
)
def test_phase_of_shifted_sines(shift, relation):
    noise = 0.05 * np.random.default_rng(0).normal(size=FRAMES.size)
    a, b = _sine(0) + noise, _sine(shift)
    out = phase_relation(a, b)
    assert out["relation"] == relation
    assert out["lag_deg"] == pytest.approx(shift, abs=4.0)
    assert out["correlation"] == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)


def test_a_still_joint_has_no_phase():
    out = phase_relation(_sine(0), np.full(FRAMES.size, 0.3))
    assert out["relation"] == "still" and np.isnan(out["lag_deg"])


def test_amplitude_in_degrees():
    trace = np.stack([_sine(0, amp=1.0), _sine(0, amp=0.1), np.zeros(100)], -1)
    # std of a sine over whole cycles = amp / sqrt(2); hinge 1 = 90 degrees
    np.testing.assert_allclose(
        amplitude(trace), 90 * np.array([1.0, 0.1, 0.0]) / np.sqrt(2), atol=1e-9
    )


def test_best_slot_skips_nan():
    fitness = np.array([[[1.0, np.nan, 3.0]], [[np.nan, 2.0, 0.5]]])  # (R, G, P)
    hinge = np.arange(2 * 1 * 3 * 4 * 2, dtype=float).reshape(2, 1, 3, 4, 2)
    out = best_slot_traces({"fitness": fitness, "hinge": hinge, "commands": -hinge}, 0)
    assert out["slot"].tolist() == [2, 1]
    assert out["fitness"].tolist() == [3.0, 2.0]
    np.testing.assert_array_equal(out["hinge"][1], hinge[1, 0, 1])
    with pytest.raises(ValueError, match="generation 1 is not in the records"):
        best_slot_traces({"fitness": fitness, "hinge": hinge, "commands": hinge}, 1)


def test_bad_traces():
    with pytest.raises(ValueError, match="equal length >= 4"):
        phase_relation(np.zeros(5), np.zeros(6))
