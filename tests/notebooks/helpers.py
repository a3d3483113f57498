"""Execute a notebook of ``notebooks/`` in small mode with nbclient.

The kernel is the running interpreter (``sys.executable -m ipykernel_launcher``, from a
kernel spec written into the test's temporary directory, so no installed Jupyter kernel
is needed or used), started with ``JAXEVO_NOTEBOOK_SMALL=1``, ``JAXEVO_NOTEBOOK_OUT``
set to a temporary folder (every file a notebook writes goes there), matplotlib's Agg
backend and JAX on the CPU. Any cell error fails the test; so does a notebook committed
with outputs.
"""

import json
import sys
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
CELL_TIMEOUT = 300  # seconds per cell


def committed_without_outputs(nb) -> bool:
    """True when no code cell holds outputs or an execution count."""
    return all(
        not cell.get("outputs") and cell.get("execution_count") is None
        for cell in nb.cells
        if cell.cell_type == "code"
    )


def run_notebook(name: str, tmp_path: Path, monkeypatch) -> tuple[object, Path]:
    """Execute ``notebooks/<name>``; returns (the executed notebook, its output dir)."""
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    path = NOTEBOOKS / name
    nb = nbformat.read(path, as_version=4)
    assert committed_without_outputs(nb), f"{name} is committed with outputs"
    spec_dir = tmp_path / "kernels" / "python3"
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "jaxevo test kernel",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    out = tmp_path / "out"
    monkeypatch.setenv("JAXEVO_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("JAXEVO_NOTEBOOK_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("JAX_PLATFORMS", "cpu")
    manager = KernelManager(
        kernel_name="python3",
        kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(tmp_path / "kernels")]),
    )
    client = NotebookClient(
        nb,
        km=manager,
        timeout=CELL_TIMEOUT,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    return nb, out


def cell_text(nb) -> str:
    """Every stream and text/plain output of the executed notebook, joined."""
    parts = []
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            if output.get("output_type") == "stream":
                parts.append(output.get("text", ""))
            elif "data" in output and "text/plain" in output["data"]:
                parts.append(output["data"]["text/plain"])
    return "\n".join(parts)


def check_notebook(name, files, phrases, tmp_path, monkeypatch) -> None:
    """Run a notebook; assert it wrote ``files`` under its output folder, printed each
    of ``phrases``, displayed images, and left ``notebooks/`` unchanged."""
    before = sorted(p.name for p in NOTEBOOKS.iterdir())
    nb, out = run_notebook(name, tmp_path, monkeypatch)
    assert sorted(p.name for p in NOTEBOOKS.iterdir()) == before
    for file in files:
        assert (out / file).is_file(), f"{name} did not write {file}"
    text = cell_text(nb)
    for phrase in phrases:
        assert phrase in text, f"{name} printed no {phrase!r}"
    assert images(nb) >= 1, f"{name} displayed no image"


def images(nb) -> int:
    """Number of PNG / GIF images displayed by the executed notebook."""
    return sum(
        1
        for cell in nb.cells
        for output in cell.get("outputs", [])
        if set(output.get("data", {})) & {"image/png", "image/gif"}
    )
