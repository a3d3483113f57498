"""Checks shared by the CLI and bad-input tests: run-directory snapshots, error exits."""

import os
import re
from pathlib import Path

from jaxevo.cli import main
from jaxevo.runner import rundir


def snapshot(path: Path) -> dict:
    """Every file's bytes under ``path`` (the lock file aside)."""
    return {
        str(p.relative_to(path)): p.read_bytes()
        for p in sorted(path.rglob("*"))
        if p.is_file() and p.name != rundir.LOCK
    }


def expect_error(capsys, argv, pattern, *, stdout_empty: bool = False):
    """``jaxevo argv`` exits 2 with one ``jaxevo: error:`` line matching ``pattern``."""
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert rc == 2, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("jaxevo: error: "), lines[0]
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in captured.err
    if stdout_empty:
        assert captured.out == "", captured.out


def inherited_xla_flags(*extra: str) -> str:
    """This process's ``XLA_FLAGS`` without a forced CPU device count, plus ``extra``:
    a subprocess whose result is compared bit for bit with this process's must run
    the same code, so flags such as ``--xla_cpu_max_isa`` are passed on."""
    kept = [
        flag
        for flag in os.environ.get("XLA_FLAGS", "").split()
        if not flag.startswith("--xla_force_host_platform_device_count")
    ]
    return " ".join([*kept, *extra])
