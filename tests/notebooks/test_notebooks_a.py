"""Notebooks 01-03 run top to bottom in small mode (see ``helpers``); 04-07 are in
``test_notebooks_b.py``, so that ``pytest -n 2 --dist loadfile`` gives the two workers
about the same compile work (02 and 04 are the heaviest)."""

import pytest

from tests.notebooks.helpers import check_notebook

EXPECTED = {
    "01_quickstart.ipynb": (
        ["best.gif", "network.png", "best_net.json", "best_controller.py"],
        ["imports only numpy", "largest difference from the JAX activations"],
    ),
    "02_ctrnn_vs_pnn.ipynb": (
        ["fitness.png", "c3.png", "pnn_activity.png"],
        ["black", "random", "plastic synapses"],
    ),
    "03_foraging.ipynb": (
        ["fitness.png", "foraging-recurrent/generation_test.jsonl"],
        ["Avoiding collisions", "replication 0:"],
    ),
}


# Notebooks 02 (70 s on 2 CPU cores) and 03 (25 s) run with JAXEVO_SLOW_TESTS=1; their
# tasks, the C3 tests and paper 001's generation test keep their own tests in
# tests/tasks/test_paper002.py and tests/tasks/test_foraging.py.
SLOW = ("02_ctrnn_vs_pnn.ipynb", "03_foraging.ipynb")


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
        for n in sorted(EXPECTED)
    ],
)
def test_notebook_runs(name, tmp_path, monkeypatch):
    check_notebook(name, *EXPECTED[name], tmp_path, monkeypatch)
