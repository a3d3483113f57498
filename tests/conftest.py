"""Test-wide settings: CPU only, float32 as in production, small sizes."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
