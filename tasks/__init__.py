"""Built-in jaxevo tasks: importing this package registers every task module in it.

Each module calls ``jaxevo.tasks.register(...)`` at import. A module whose optional
third-party dependency is missing (e.g. mujoco for organism tasks) is skipped and recorded
in ``SKIPPED`` (module name -> reason) instead of breaking every other task.
"""

import importlib
import pkgutil

SKIPPED: dict[str, str] = {}

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    if _info.name.startswith("_"):
        continue
    try:
        importlib.import_module(f"{__name__}.{_info.name}")
    except ModuleNotFoundError as _err:
        _missing = (_err.name or "").split(".")[0]
        if _missing in ("jaxevo", "jaxevo_tasks", ""):
            raise
        SKIPPED[_info.name] = f"needs the {_missing!r} package"
