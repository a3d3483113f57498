"""The installed package layout: every package listed, built-in tasks not shadowable."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[2]


def test_every_package_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "jaxevo").rglob("__init__.py")
    }
    assert found - listed == set(), "add these packages to pyproject.toml"
    assert config["package-dir"] == {"jaxevo_tasks": "tasks"}
    assert "tasks" not in listed  # a generic top-level name a user's tasks.py hides


def test_a_tasks_module_in_the_working_folder_hides_no_builtin(tmp_path):
    (tmp_path / "tasks.py").write_text("raise RuntimeError('the user module ran')\n")
    (tmp_path / "tasks").mkdir()
    code = (
        "from jaxevo.tasks import names; n = names(); "
        "assert 'obstacle-avoidance' in n and 'rl-ctrnn' in n, n; print(len(n))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) >= 16
