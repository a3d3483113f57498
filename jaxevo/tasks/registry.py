"""Task registry: tasks by name (gymnax-style), built-ins from the ``jaxevo_tasks``
package (the repository's ``tasks/`` folder), and user tasks loaded from a ``.py`` file.

Built-in tasks register themselves when ``jaxevo_tasks`` is imported (its ``__init__``
imports every module in it); ``get`` / ``names`` import it on first use. A task file's
folder goes on ``sys.path`` (as ``python FILE.py`` does), so modules beside it import;
``user_code_frame`` tells an error raised in a task file from one in jaxevo.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path

from jaxevo.tasks.base import Task, check_task

_REGISTRY: dict[str, Task] = {}
_DISCOVERED = False
_LOADING_FILE = False  # while a task file runs, its register() calls add nothing
_TASK_FILES: set[str] = set()  # resolved paths of the task files loaded


def register(task: Task) -> Task:
    """Add a task under its name; a second task with the same name is refused."""
    check_task(task)
    if _LOADING_FILE:
        return task
    if task.name in _REGISTRY:
        raise ValueError(
            f"task {task.name!r} is already registered; choose another name"
        )
    _REGISTRY[task.name] = task
    return task


def _discover() -> None:
    global _DISCOVERED
    if not _DISCOVERED:
        _DISCOVERED = True
        package = importlib.import_module("jaxevo_tasks")
        if getattr(package, "__file__", None) is None:
            # An editable install made before tasks/__init__.py existed maps ``tasks``
            # to a namespace package, whose __init__ never runs: import its modules.
            for info in pkgutil.iter_modules(package.__path__):
                if not info.name.startswith("_"):
                    importlib.import_module(f"jaxevo_tasks.{info.name}")


def names() -> list[str]:
    """Names of every registered task, sorted."""
    _discover()
    return sorted(_REGISTRY)


def tasks() -> list[Task]:
    """Every registered task, sorted by name."""
    return [_REGISTRY[n] for n in names()]


def get(name: str) -> Task:
    """The task registered as ``name``; ValueError listing the valid names otherwise."""
    _discover()
    if name not in _REGISTRY:
        valid = ", ".join(sorted(_REGISTRY)) or "(none)"
        raise ValueError(
            f"unknown task {name!r}; valid tasks: {valid} (or a path to a .py task file)"
        )
    return _REGISTRY[name]


def load_task_file(path: str | Path, *, folder: str | Path | None = None) -> Task:
    """Load a user task from a Python file that defines ``TASK = MyTask(...)``.

    The file is imported as a fresh module whose ``register`` calls add nothing to the
    registry; without ``TASK`` the single ``Task`` instance among its globals is taken.

    Args:
        path: the ``.py`` file.
        folder: the folder put on ``sys.path`` for the modules the file imports
            (default: the file's own; a run directory's copy passes the original's).
    """
    global _LOADING_FILE
    _discover()  # built-ins first, so a file importing them cannot hide them
    path = Path(path)
    if path.suffix != ".py" or not path.is_file():
        raise ValueError(f"task file {str(path)!r} does not exist or is not a .py file")
    folder = str(Path(folder).resolve() if folder else path.resolve().parent)
    if Path(folder).is_dir() and folder not in sys.path:
        sys.path.insert(0, folder)  # a sibling ``import helper`` works
    _TASK_FILES.update({str(path.resolve()), str(Path(folder) / path.name)})
    module_name = f"_jaxevo_task_file_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ValueError(f"cannot import task file {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    _LOADING_FILE = True
    try:
        spec.loader.exec_module(module)
    except Exception as err:
        sys.modules.pop(module_name, None)
        raise ValueError(
            f"task file {str(path)!r} failed to import: {type(err).__name__}: {err}"
        ) from err
    finally:
        _LOADING_FILE = False
    task = getattr(module, "TASK", None)
    if task is None:
        found = [v for v in vars(module).values() if isinstance(v, Task)]
        if len(found) != 1:
            raise ValueError(
                f"task file {str(path)!r} must define TASK = <Task instance> "
                f"(found {len(found)} Task instances)"
            )
        task = found[0]
    check_task(task)
    return task


def resolve(name_or_path: str | Path) -> Task:
    """A registered name, or a path to a .py task file."""
    text = str(name_or_path)
    if text.endswith(".py") or "/" in text:
        return load_task_file(text)
    return get(text)


def user_code_frame(
    err: BaseException,
) -> tuple[BaseException, str, int, str] | None:
    """(error, file, line, function): the innermost frame inside a loaded task file or
    a module beside it, of ``err``'s traceback or else of its causes' (the error is the
    one whose traceback holds it); None if there is none."""
    folders = {str(Path(f).parent) for f in _TASK_FILES} & set(sys.path)
    found = None
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        seen.add(id(err))
        tb = err.__traceback__
        while tb is not None:
            name = tb.tb_frame.f_code.co_filename
            if name in _TASK_FILES or str(Path(name).parent) in folders:
                found = (err, name, tb.tb_lineno, tb.tb_frame.f_code.co_name)
            tb = tb.tb_next
        if found is not None:
            return found
        err = err.__cause__ or err.__context__
    return None
