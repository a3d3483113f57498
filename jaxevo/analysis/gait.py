"""Gait analysis of modular organisms: joint phase relations and amplitudes.

Paper: the SNN-CPG organisms thesis, section 4.3 (figures 4.25-4.75), experiment D3,
describes its gaits by reading the recorded hinge angles of every module: pairs that
move "synchronous", "in opposite direction" (anti-phase) or "out of phase", modules
whose output "is close to zero" (a passive "appendix") or that "hold their position"
(a stiff "backbone"). These functions turn those readings into numbers from a
trace of hinge angles (frames, modules), in the thesis' units (hinge position in
[-1, 1] = -90..+90 degrees):

- ``phase_relation(a, b)``: Pearson correlation of two traces, and the phase lag of
  b behind a at the strongest common frequency (the peak of the cross-spectrum of the
  mean-free traces, ``|lag|`` in [0, 180] degrees). ``relation`` names it:
  ``"in phase"`` (lag < 45), ``"anti-phase"`` (lag > 135), ``"out of phase"``
  otherwise, ``"still"`` when either trace moves less than ``still`` (its standard
  deviation).
- ``amplitude(trace)``: standard deviation per module, in degrees.

Pure NumPy on host arrays (the traces come out of a compiled run).
"""

from __future__ import annotations

from typing import Any

import numpy as np

DEGREES_PER_UNIT = 90.0  # hinge position 1 = 90 degrees
IN_PHASE_DEG = 45.0
ANTI_PHASE_DEG = 135.0
STILL = 0.02  # hinge units (~1.8 degrees) of standard deviation


def amplitude(trace: np.ndarray) -> np.ndarray:
    """Standard deviation over frames, in degrees: (F, ...) -> (...)."""
    return DEGREES_PER_UNIT * np.std(np.asarray(trace, np.float64), axis=0)


def phase_relation(a: np.ndarray, b: np.ndarray, still: float = STILL) -> dict:
    """Correlation, phase lag (degrees) and its name for two traces (F,).

    Raises:
      ValueError: traces of different lengths, or shorter than 4 frames.
    """
    a = np.asarray(a, np.float64).ravel()
    b = np.asarray(b, np.float64).ravel()
    if a.shape != b.shape or a.size < 4:
        raise ValueError(
            f"phase_relation needs two traces of equal length >= 4, got {a.size} "
            f"and {b.size} frames"
        )
    a, b = a - a.mean(), b - b.mean()
    if min(a.std(), b.std()) < still:
        return {"correlation": 0.0, "lag_deg": float("nan"), "relation": "still"}
    correlation = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    cross = np.fft.rfft(a) * np.conj(np.fft.rfft(b))
    k = 1 + int(np.argmax(np.abs(cross[1:])))
    lag = float(abs(np.degrees(np.angle(cross[k]))))
    if lag < IN_PHASE_DEG:
        relation = "in phase"
    elif lag > ANTI_PHASE_DEG:
        relation = "anti-phase"
    else:
        relation = "out of phase"
    return {"correlation": correlation, "lag_deg": lag, "relation": relation}


def best_slot_traces(records: dict[str, Any], generation: int) -> dict[str, Any]:
    """The hinge and command traces of the best slot of one generation, per replication.

    Args:
      records: online records with a leading replication axis: ``fitness`` (R, G, P),
        ``hinge`` / ``commands`` (R, G, P, F, M).
      generation: generation index (0-based).

    Returns:
      dict with ``slot`` (R,), ``fitness`` (R,), ``hinge`` / ``commands`` (R, F, M).
    """
    if not 0 <= generation < np.shape(records["fitness"])[1]:
        raise ValueError(f"generation {generation} is not in the records")
    fitness = np.asarray(records["fitness"], np.float64)[:, generation]
    slot = np.argmax(np.where(np.isfinite(fitness), fitness, -np.inf), axis=-1)
    rows = np.arange(fitness.shape[0])
    return {
        "slot": slot,
        "fitness": fitness[rows, slot],
        "hinge": np.asarray(records["hinge"])[rows, generation, slot],
        "commands": np.asarray(records["commands"])[rows, generation, slot],
    }
