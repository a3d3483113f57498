"""A run directory on disk: config, metrics, best genomes, checkpoints, plots, summary.

Layout::

    DIR/config.json          resolved RunConfig + format + jaxevo version
    DIR/metrics.csv          one row per (generation, sweep point, replication)
    DIR/best_genomes.npz     genomes (S, R, D), fitness (S, R), seeds (R,)
    DIR/archive.npz          QD / MO strategies: the final archive or parents (S, R, ...)
    DIR/checkpoints/         latest.msgpack, previous.msgpack (jaxevo.checkpoint)
    DIR/plots/fitness.png    curves across replications, per sweep point
    DIR/summary.json         final numbers per sweep point

Every file except the appended ``metrics.csv`` is written atomically (temporary file,
fsync, rename); ``metrics.csv`` is rewritten from the checkpoint on resume, so rows
appended after the last checkpoint never survive a crash as duplicates. A process killed
at any moment leaves at most a lock file and temporary files beside them, which
``remove_leftovers`` deletes and ``prepare_new`` ignores.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxevo.checkpoint import TMP_MARK, remove_stale_tmp, write_atomic

CONFIG = "config.json"
METRICS = "metrics.csv"
BEST = "best_genomes.npz"
ARCHIVE = "archive.npz"
SUMMARY = "summary.json"
CHECKPOINTS = "checkpoints"
PLOTS = "plots"
LOCK = ".lock"
INDEX_COLUMNS = ("replication", "sweep_point", "generation")
INT_COLUMNS = (*INDEX_COLUMNS, "n_invalid")


def _is_leftover(path: Path) -> bool:
    """A lock or temporary file that a killed jaxevo process may leave behind."""
    return path.is_file() and (path.name == LOCK or TMP_MARK in path.name)


def prepare_new(out: str | Path) -> Path:
    """Create a fresh run directory; refuse one that already holds anything (but the
    leftovers of a start killed before it wrote its config)."""
    path = Path(out)
    if path.exists():
        if not path.is_dir():
            raise ValueError(
                f"--out {path} exists and is not a directory; choose another"
            )
        if not os.access(path, os.R_OK | os.X_OK):
            raise ValueError(f"--out {path} is not readable; choose another")
        if not all(_is_leftover(p) for p in path.iterdir()):
            what = "a run" if (path / CONFIG).exists() else "files"
            raise ValueError(
                f"--out {path} already holds {what}; use --resume {path} to continue it "
                "or choose another --out"
            )
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(
            f"cannot create run directory {path}: {err.strerror or err}"
        ) from err
    if not os.access(path, os.W_OK):
        raise ValueError(f"run directory {path} is not writable; choose another --out")
    return path


def remove_leftovers(run_dir: Path) -> None:
    """Delete the temporary files a process killed mid-write left in a run directory."""
    for folder in (run_dir, run_dir / CHECKPOINTS, run_dir / PLOTS):
        if folder.is_dir():
            remove_stale_tmp(folder)


def existing(run_dir: str | Path) -> Path:
    """A run directory that must exist and hold a config.json."""
    path = Path(run_dir)
    if not path.is_dir():
        raise ValueError(f"run directory {path} does not exist")
    if not (path / CONFIG).is_file():
        raise ValueError(f"{path} is not a jaxevo run directory (no {CONFIG})")
    return path


def write_json(path: str | Path, obj: Any) -> None:
    """Write JSON atomically."""
    write_atomic(path, (json.dumps(obj, indent=1, sort_keys=False) + "\n").encode())


def read_json(path: str | Path) -> Any:
    """Read a JSON file; ValueError naming the file if it is unreadable or corrupt."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path} is missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path} is corrupt or unreadable ({err})") from err


@contextlib.contextmanager
def locked(run_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on a run directory (one writer at a time)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no locking
        yield
        return
    fh = open(run_dir / LOCK, "a")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValueError(
                f"run directory {run_dir} is in use by another jaxevo process"
            ) from None
        yield
    finally:
        fh.close()


def columns(metric_names: Sequence[str]) -> list[str]:
    """CSV header: index columns then the metrics in their given order."""
    return [*INDEX_COLUMNS, *metric_names]


def _cell(name: str, value: Any) -> str:
    if name in INT_COLUMNS:
        return str(int(value))
    return str(np.float32(value))


def format_rows(
    metrics: Mapping[str, np.ndarray], names: Sequence[str], first_generation: int
) -> str:
    """CSV lines for metrics of shape (G, S, R), generation-major."""
    n_gen, n_points, n_seeds = np.shape(metrics[names[0]])
    cols = [np.asarray(metrics[n]) for n in names]
    lines = []
    for g in range(n_gen):
        for s in range(n_points):
            for r in range(n_seeds):
                cells = [str(r), str(s), str(first_generation + g)]
                cells += [
                    _cell(n, c[g, s, r]) for n, c in zip(names, cols, strict=True)
                ]
                lines.append(",".join(cells))
    return "".join(line + "\n" for line in lines)


def rewrite_metrics(
    path: Path, names: Sequence[str], metrics: Mapping[str, np.ndarray]
) -> None:
    """Write the whole metrics.csv atomically (header + all rows)."""
    header = ",".join(columns(names)) + "\n"
    body = format_rows(metrics, names, 0) if len(metrics[names[0]]) else ""
    write_atomic(path, (header + body).encode())


def append_metrics(path: Path, text: str) -> None:
    """Append rows to metrics.csv and flush them."""
    with open(path, "a") as fh:
        fh.write(text)
        fh.flush()


def read_metrics(path: str | Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """Parse metrics.csv into arrays of shape (G, S, R) per metric column.

    Incomplete trailing generations (a crash mid-append) are dropped.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{path} is missing") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path} is unreadable ({err})") from err
    lines = text.splitlines()
    if lines and not text.endswith("\n"):
        lines = lines[:-1]  # a row cut short by a crash
    if not lines or not lines[0].startswith(",".join(INDEX_COLUMNS)):
        raise ValueError(f"{path} is corrupt (bad header)")
    header = lines[0].split(",")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise ValueError(f"{path} is corrupt (line {number})")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ValueError(f"{path} is corrupt (line {number})") from None
    names = header[len(INDEX_COLUMNS) :]
    if not rows:
        return names, {n: np.zeros((0, 0, 0), np.float32) for n in names}
    table = np.asarray(rows)
    n_seeds = int(table[:, 0].max()) + 1
    n_points = int(table[:, 1].max()) + 1
    per_gen = n_seeds * n_points
    n_gen = len(table) // per_gen
    table = table[: n_gen * per_gen].reshape(n_gen, n_points, n_seeds, -1)
    return names, {
        n: table[..., len(INDEX_COLUMNS) + i].astype(np.float32)
        for i, n in enumerate(names)
    }


def write_best(
    path: Path, genomes: np.ndarray, fitness: np.ndarray, seeds: np.ndarray
) -> None:
    """best_genomes.npz: genomes (S, R, D), fitness (S, R), seeds (R,)."""
    buffer = io.BytesIO()
    np.savez(buffer, genomes=genomes, fitness=fitness, seeds=seeds)
    write_atomic(path, buffer.getvalue())


def read_best(path: str | Path) -> dict[str, np.ndarray]:
    """Load best_genomes.npz (no pickle); ValueError naming the file if bad."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in ("genomes", "fitness", "seeds")}
    except FileNotFoundError:
        raise ValueError(
            f"{path} is missing: the run has no finished chunk yet"
        ) from None
    except Exception as err:
        raise ValueError(f"{path} is corrupt ({type(err).__name__}: {err})") from err
    return out


def write_archive(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """archive.npz: a QD / MO strategy's ``export_archive`` arrays (no pickle)."""
    buffer = io.BytesIO()
    np.savez(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    write_atomic(path, buffer.getvalue())


def read_archive(path: str | Path) -> dict[str, np.ndarray]:
    """Load archive.npz (no pickle); ValueError naming the file if bad."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ValueError(
            f"{path} is missing: the run has no finished chunk yet"
        ) from None
    except Exception as err:
        raise ValueError(f"{path} is corrupt ({type(err).__name__}: {err})") from err
