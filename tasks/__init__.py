"""Built-in jaxevo tasks: importing this package registers every task module in it.

Each module calls ``jaxevo.tasks.register(...)`` at import. A module whose optional
third-party dependency is missing (e.g. mujoco for organism tasks) is skipped and recorded
in ``SKIPPED`` (module name -> reason) instead of breaking every other task.
"""

import importlib
import pkgutil
import sys

SKIPPED: dict[str, str] = {}


def _run_as_main() -> str | None:
    """The module of this package that ``python -m jaxevo_tasks.NAME`` is starting, if
    any: it is left to ``runpy`` (importing it here first would make runpy warn), and
    its ``__main__`` block imports it, registering its tasks, before running."""
    argv = getattr(sys, "orig_argv", [])
    for flag, target in zip(argv, argv[1:], strict=False):
        if flag == "-m" and target.startswith(f"{__name__}."):
            return target[len(__name__) + 1 :]
    return None


_MAIN = _run_as_main()
for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if _info.name.startswith("_") or _info.name == _MAIN:
        continue
    try:
        importlib.import_module(f"{__name__}.{_info.name}")
    except ModuleNotFoundError as _err:
        _missing = (_err.name or "").split(".")[0]
        if _missing in ("jaxevo", "jaxevo_tasks", ""):
            raise
        SKIPPED[_info.name] = f"needs the {_missing!r} package"
