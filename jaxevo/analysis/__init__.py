"""Analysis of evolved behaviour: classifying trajectories and sensor traces.

``behaviour`` measures, per trial, the movement type and whether a robot avoids
collisions, finds food and avoids lights, and prints paper 001's tables 1-2 per
generation.
"""

from jaxevo.analysis.behaviour import (
    DEFAULT_THRESHOLDS,
    MOVEMENTS,
    PAPER_WORDS,
    TABLE_COLUMNS,
    BehaviourStats,
    Thresholds,
    behaviour_stats,
    behaviour_table,
    classify,
    movement,
    print_behaviour_table,
    robot_limits,
    summarize,
)

__all__ = [
    "DEFAULT_THRESHOLDS",
    "MOVEMENTS",
    "PAPER_WORDS",
    "TABLE_COLUMNS",
    "BehaviourStats",
    "Thresholds",
    "behaviour_stats",
    "behaviour_table",
    "classify",
    "movement",
    "print_behaviour_table",
    "robot_limits",
    "summarize",
]
