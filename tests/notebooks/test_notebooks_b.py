"""Notebooks 04-08 run top to bottom in small mode (see ``helpers``)."""

import pytest

from tests.notebooks.helpers import check_notebook

EXPECTED = {
    "04_structure.ipynb": (
        ["a1_size.png", "a1_network_0.png", "a2_seed.png", "a2_best.png"],
        ["intact", "A2 best fitness"],
    ),
    "05_spiking_sine.ipynb": (
        ["snn-sine_decoded.png", "snn-sine_activity.png", "snn-sine_network.png"],
        ["snn-sine: best", "intact"],
    ),
    "06_organisms.ipynb": (
        [
            "organism-snake/tracking.png",
            "organism-snake/joints.png",
            "organism-snake/fitness_modules.png",
        ],
        ["STRAIGHTON"],
    ),
    "07_sweeps.ipynb": (["sweep_heatmap.png"], ["best sweep point"]),
    "08_maze_qd.ipynb": (
        ["maze_archive.png", "maze_success.png", "maze_best.png"],
        ["MAP-Elites:", "novelty: success rate"],
    ),
}


# The longest notebooks (1-2 minutes each on 2 CPU cores) run with JAXEVO_SLOW_TESTS=1;
# the organisms' runner path stays in the default suite through tests/tasks.
SLOW = ("04_structure.ipynb", "06_organisms.ipynb", "08_maze_qd.ipynb")


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
        for n in sorted(EXPECTED)
    ],
)
def test_notebook_runs(name, tmp_path, monkeypatch):
    check_notebook(name, *EXPECTED[name], tmp_path, monkeypatch)


def test_every_notebook_is_tested():
    from tests.notebooks import test_notebooks_a
    from tests.notebooks.helpers import NOTEBOOKS

    tested = set(EXPECTED) | set(test_notebooks_a.EXPECTED)
    assert {p.name for p in NOTEBOOKS.glob("*.ipynb")} == tested
