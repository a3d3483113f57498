"""Tasks: the ``Task`` contract and the registry of experiments.

Paper tasks live in the top-level ``tasks`` package and register themselves on import;
``get(name)`` / ``names()`` import it on first use. See ``jaxevo.tasks.base`` for the
contract a task implements.
"""

from jaxevo.tasks.base import (
    EvalResult,
    Task,
    check_choice_fields,
    check_int_fields,
    check_task,
)
from jaxevo.tasks.coevolution import CoevolutionTask, is_coevolution
from jaxevo.tasks.registry import get, load_task_file, names, register, resolve, tasks
from jaxevo.tasks.teams import TeamTask, clone, is_heterogeneous_team, team_fitness

__all__ = [
    "CoevolutionTask",
    "EvalResult",
    "Task",
    "TeamTask",
    "check_choice_fields",
    "check_int_fields",
    "check_task",
    "clone",
    "get",
    "is_coevolution",
    "is_heterogeneous_team",
    "load_task_file",
    "names",
    "register",
    "resolve",
    "tasks",
    "team_fitness",
]
