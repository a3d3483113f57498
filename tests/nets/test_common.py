"""The numeric guards of jaxevo.nets._common against their NumPy definitions.

``saturate`` and ``clip_finite`` must equal ``np.clip(np.nan_to_num(...))`` exactly
(bit for bit) on finite, huge, infinite and NaN float32 inputs.
"""

import jax
import numpy as np
import pytest

from jaxevo.nets._common import STATE_BOUND, clip_finite, saturate

VALUES = np.array(
    [0.0, -0.0, 1.5, -2.25, 1e15, -1e15, 3e15, -3e38, 3e38, np.inf, -np.inf, np.nan],
    np.float32,
)


@pytest.mark.parametrize("bound", [STATE_BOUND, 10.0])
def test_saturate_equals_nan_to_num_then_clip(bound):
    expected = np.clip(
        np.nan_to_num(VALUES, nan=0.0, posinf=bound, neginf=-bound), -bound, bound
    ).astype(np.float32)
    got = np.asarray(jax.jit(saturate, static_argnums=1)(VALUES, bound))
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize(("low", "high"), [(-100.0, 30.0), (-1e6, 1e6)])
def test_clip_finite_equals_nan_to_num_then_clip(low, high):
    expected = np.clip(
        np.nan_to_num(VALUES, nan=low, posinf=high, neginf=low), low, high
    ).astype(np.float32)
    got = np.asarray(jax.jit(clip_finite, static_argnums=(1, 2))(VALUES, low, high))
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, expected)
