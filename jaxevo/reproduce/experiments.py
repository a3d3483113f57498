"""The experiments of the four papers, at three scales, as runner configurations.

Every experiment is one ``jaxevo`` run directory (``OUT/<paper>/<name>``): a task, its
replications, generations, population, ``--set`` overrides and ``--sweep`` axes, and a
post-step (paper 002's tests after evolution, paper 001's per-generation test).

Scales:

- ``paper``: the papers' settings where this CPU can run them; the experiments the
  papers ran far longer than a CPU allows (ENS3, the organisms) are reduced and
  marked so (``reduced=True``).
- ``quick``: every experiment reduced (a few replications, short runs, the tasks'
  ``quick`` sizes), minutes on a laptop.
- ``tiny``: 2 replications x 2 generations of tiny populations, for the tests.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

PAPERS = ("000", "001", "002", "003")
SCALES = ("paper", "quick", "tiny")


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One run directory of the reproduction.

    Attributes:
        paper: "000".."003".
        name: the run directory's name under ``OUT/<paper>``.
        task: registered task name.
        seeds: replications.
        generations: generations.
        pop_size: population (None = the task's).
        overrides: ``--set`` values.
        strategy_options: static strategy options on top of the task's (e.g. the
            GA's ``crossover``).
        task_fields: static task fields on top of the registered task's (a task file
            ``OUT/<paper>/<name>.task.py`` holds the variant, and the run keeps a copy;
            ``{out}`` in a text value is the folder of the run directories).
        sweep: ``--sweep`` axes (their product are the sweep points).
        quick: apply the task's ``quick`` sizes (shorter rollouts).
        chunk: generations per compiled chunk.
        post: ``"c3"`` (paper 002 tests after evolution), ``"foraging"`` (paper 001's
            per-generation test), ``"lamp"`` (paper 000 A2's lamp tests of every
            replication's best), ``"online"`` (paper 003's organisms: the thesis'
            online evolution, never reset, instead of the runner; ``overrides``
            ``strategy.*`` set the per-module strategy's params) or ``""``.
        reduced: smaller than the paper's settings.
    """

    paper: str
    name: str
    task: str
    seeds: int
    generations: int
    pop_size: int | None = None
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    strategy_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    task_fields: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    sweep: Mapping[str, tuple] = dataclasses.field(default_factory=dict)
    quick: bool = False
    chunk: int = 10
    post: str = ""
    reduced: bool = False

    @property
    def key(self) -> str:
        """``paper/name``, the experiment's id."""
        return f"{self.paper}/{self.name}"


# The first value of each sweep is the task's default. EANT's "learning rate 0.3" read
# as the weight mutation's sigma: the task's 2 (a tenth of the weight bound 20), an
# absolute 0.3, or 0.3 of the bound (6).
D1_HYPOTHESES = {
    "d1-threshold": {"task.threshold": (0.0, 1.0)},
    "d1-phase": {"task.phase_step": (45.0, 22.5)},
    "d1-events": {"strategy.rates.n_events": (1, 3, 5)},
    "d1-delete": {"strategy.rates.p_delete": (0.0, 0.2, 0.4)},
    "d1-sigma": {"strategy.rates.sigma_weight": (2.0, 0.3, 6.0)},
}
# Paper 001 leaves these open; each reading is run for both nets (the first entry of
# each reading's pair: ``--set`` overrides, the second: static task fields, the third:
# static strategy options). Light range: the default 0.3 m, shorter and longer.
FORAGING_READINGS = {
    "light-0.15": ({"env.sensors.light_range": 0.15}, {}, {}),
    "light-0.5": ({"env.sensors.light_range": 0.5}, {}, {}),
    "noise": ({}, {"noise": "gaussian"}, {}),
    "fitness-printed": ({}, {"sqrt_term": "paper"}, {}),
    "forward-speed": ({}, {"speed_term": "forward"}, {}),
    "crossover": (
        {"strategy.crossover_rate": 0.5},
        {},
        {"crossover": "single_point"},
    ),
}
FORAGING_NETS = {
    "recurrent": "foraging-recurrent",
    "feedforward": "foraging-feedforward",
}
# Paper 003 D3: the thesis' runs (tables 4.4-4.13): organism, generations,
# exploitation steps, mutation probability; EANT-evolved module networks, online
# evolution, each module credited the fitness of its own position. The thesis
# documents 2 runs per organism (one of the disrupted one); we
# run D3_REPLICATIONS of each.
D3_REPLICATIONS = 4
D3_RUNS = {
    "d3-snake": ("snake", 30, 10, 0.3),
    "d3-quadruped-e5": ("quadruped", 30, 5, 0.3),
    "d3-quadruped-e10": ("quadruped", 30, 10, 0.3),
    "d3-random": ("random", 30, 5, 0.5),
    "d3-disrupted": ("disrupted", 20, 5, 0.3),
}
# Paper 000 A1 as the paper ran it: 1000 steps, a start genome of input buffers and
# outputs only (3 random links), harder arenas during the run (levels up to 1 from
# generation 60, 2 from 80, 3 from 100 of 120) and the size costs in two steps (per
# hidden neuron 5 and per link 0.5 from generation 40, four times that from 90; the
# second step is the neuron 20 / link 2 per 1000 steps of bench/topology_full.py).
A1_PAPER = {
    "task.level_from": [60, 80, 100],
    "strategy.n_initial": 3,
    "strategy.neuron_cost": 5.0,
    "strategy.connection_cost": 0.5,
    "strategy.cost_start": 40,
    "strategy.cost_raise_start": 90,
    "strategy.cost_raise_factor": 4.0,
}


def _paper_scale() -> list[Experiment]:
    rl = [
        Experiment("002", name, name, 10, 100, 100) for name in ("rl-ctrnn", "rl-pnn")
    ]
    light = [
        Experiment("002", name, name, 10, 100, 100, post="c3")
        for name in ("lightswitch-ctrnn", "lightswitch-pnn")
    ]
    # The D1 hypotheses: 8 replications x 100 generations per point (reduced: each
    # point is compared with the default point of the same sweep, same seeds).
    hypotheses = [
        Experiment(
            "003", name, "snn-sine", 8, 100, 100, sweep=axes, chunk=20, reduced=True
        )
        for name, axes in D1_HYPOTHESES.items()
    ]
    foraging = [
        Experiment("001", name, name, 10, 30, 100, chunk=1, post="foraging")
        for name in ("foraging-recurrent", "foraging-feedforward")
    ]
    organisms = [
        Experiment(
            "003",
            name,
            f"organism-{organism}",
            D3_REPLICATIONS,
            generations,
            10,
            overrides={
                "strategy.base.exploitation_steps": exploitation,
                "strategy.base.rates.p_weight": p_weight,
            },
            task_fields={"encoding": "graph", "credit": "own"},
            post="online",
        )
        for name, (organism, generations, exploitation, p_weight) in D3_RUNS.items()
    ]
    readings = [
        Experiment(
            "001",
            f"{net}-{reading}",
            task,
            10,
            30,
            100,
            overrides=sets,
            task_fields=fields,
            strategy_options=options,
            chunk=1,
            post="foraging",
        )
        for reading, (sets, fields, options) in FORAGING_READINGS.items()
        for net, task in FORAGING_NETS.items()
    ]
    return [
        Experiment("003", "d1-snn-sine", "snn-sine", 40, 200, 100, chunk=20),
        *hypotheses,
        *rl,
        *light,
        *foraging,
        *readings,
        Experiment(
            "003", "d2-variable-sine", "snn-variable-sine", 40, 200, 100, chunk=20
        ),
        Experiment(
            "000",
            "a1-paper",
            "ens3-obstacle-avoidance",
            10,
            120,
            50,
            overrides=A1_PAPER,
            strategy_options={"start": "empty"},
        ),
        Experiment(
            "000",
            "a2-paper",
            "ens3-phototaxis",
            10,
            60,
            50,
            overrides={"task.level_from": [30, 40, 50]},
            task_fields={"seed_from": "{out}/000/a1-paper"},
            post="lamp",
        ),
        *organisms,
    ]


def _reduce(exp: Experiment, seeds: int, generations: int, pop: int) -> Experiment:
    sweep = exp.sweep
    overrides = dict(exp.overrides)
    if "strategy.cost_start" in overrides:
        overrides["strategy.cost_start"] = generations // 2
    if "strategy.cost_raise_start" in overrides:
        overrides["strategy.cost_raise_start"] = generations - 1
    if "task.level_from" in overrides:
        overrides["task.level_from"] = [generations] * 3
    return dataclasses.replace(
        exp,
        seeds=min(exp.seeds, seeds),
        generations=min(exp.generations, generations),
        pop_size=min(exp.pop_size or pop, pop),
        overrides=overrides,
        sweep=sweep,
        quick=True,
        chunk=1 if exp.chunk == 1 else min(exp.chunk, generations),
        reduced=True,
    )


def experiments(scale: str, papers: tuple[str, ...] = PAPERS) -> list[Experiment]:
    """The experiments of ``papers`` at ``scale``, in the order they run (at paper
    scale the cheapest first: on a shared 2-core CPU a paper-002 task did not finish
    its first chunk in 25 minutes while the sine sweeps take minutes)."""
    if scale not in SCALES:
        raise ValueError(f"unknown scale {scale!r}; valid: {', '.join(SCALES)}")
    unknown = sorted(set(papers) - set(PAPERS))
    if unknown:
        raise ValueError(
            f"unknown paper(s) {', '.join(unknown)}; valid: {', '.join(PAPERS)}, all"
        )
    out = _paper_scale()
    if scale == "quick":
        out = [_reduce(e, 3, 20, 32) for e in out]
    elif scale == "tiny":
        out = [_reduce(e, 2, 2, 8) for e in out]
    return [e for e in out if e.paper in papers]
