"""Test-wide settings: CPU only, float32 as in production, small sizes.

XLA compilation dominates the suite's time on 2 cores, so compiled programs are shared
through JAX's persistent cache between the pytest-xdist workers and the subprocesses that
the CLI and resume tests start (environment variables, so subprocesses inherit them).
"""

import os
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR",
    os.path.join(tempfile.gettempdir(), f"jaxevo-test-xla-cache-{os.getuid()}"),
)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

# On a GPU (JAX_PLATFORMS=cuda), deterministic kernels as the jaxevo command uses.
if os.environ["JAX_PLATFORMS"] != "cpu":
    from jaxevo.determinism import request_deterministic_gpu

    request_deterministic_gpu()


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (a long evolution or many subprocesses) run only with
    ``JAXEVO_SLOW_TESTS=1``, so that the default suite stays within 10 minutes on 2
    CPU cores."""
    if os.environ.get("JAXEVO_SLOW_TESTS"):
        return
    import pytest

    skip = pytest.mark.skip(reason="slow: set JAXEVO_SLOW_TESTS=1 to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
