"""The backend the suite runs on, for the few tests that check a property of the CPU.

The suite runs on the CPU (``tests/conftest.py``) and, with ``JAX_PLATFORMS=cuda``, on a
GPU. Bit-identity between different batch compositions (a sweep run together or apart)
and between device counts (1 or 4 fake CPU devices, 1 or 2 processes) holds on the CPU,
where XLA emits the same per-element code whatever the batch. On a GPU XLA chooses
kernels, tilings and reduction trees by shape, so such runs agree only to float32
rounding; those tests are skipped there with the reason.
"""

import os

import pytest

ON_CPU = os.environ.get("JAX_PLATFORMS", "cpu") == "cpu"


def cpu_only(reason: str):
    """Skip the test off the CPU backend, saying which CPU property it checks."""
    return pytest.mark.skipif(
        not ON_CPU, reason=f"a property of the CPU backend: {reason}"
    )
