"""Learning-test statistics of the team, co-evolution and swarm tasks over 20 seeds.

Not a speed benchmark: it measures, offline, the statistics whose thresholds
tests/run/test_teams.py, tests/run/test_coevolution.py and
tests/tasks/test_swarm_tasks.py assert, with the tests' settings (imported from the
tests), and prints min / median / max over the seeds, how many are > 0, and the means
of consecutive groups of 4 seeds (the tests run seeds 0-3). Run:

    python bench/coevo_thresholds.py [--seeds 20] [--only team pursuit ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jaxevo.analysis.coevolution import master_tournament, run_tournament  # noqa: E402
from jaxevo.runner import evolve, make_config, resolve  # noqa: E402
from jaxevo.tasks import get  # noqa: E402
from tests.run.test_coevolution import PURSUIT, TRIALS  # noqa: E402
from tests.run.test_teams import LEARN  # noqa: E402
from tests.tasks.test_swarm_tasks import FORAGING, PREDATOR  # noqa: E402

MEDEA_LIFETIMES = 40
MEDEA_SWARMS = 8  # group size of the printed means


def medea_gain(spread: np.ndarray) -> np.ndarray:
    """Per swarm: mean spread of the second half of the lifetimes minus the first 5."""
    half = spread.shape[1] // 2
    return spread[:, half:].mean(axis=1) - spread[:, :5].mean(axis=1)


def _stats(name: str, values: np.ndarray, group: int = 4) -> None:
    values = np.asarray(values, np.float64)
    means = np.round(
        values[: values.size // group * group].reshape(-1, group).mean(1), 3
    )
    print(
        f"{name}: min {values.min():.4f} median {np.median(values):.4f} "
        f"max {values.max():.4f}, > 0 in {np.sum(values > 0)}/{values.size}; "
        f"means of seeds {group}i..{group}i+{group - 1}: {means}",
        flush=True,
    )


def _gain(values: np.ndarray) -> np.ndarray:
    """mean of the last 3 entries minus the first, along axis 0."""
    return values[-3:].mean(axis=0) - values[0]


def team(n: int) -> None:
    result = evolve("toy-team", **{**LEARN, "seeds": n})
    _stats("toy-team team_mean gain", _gain(result.metrics["team_mean"][:, 0]))


def _tournament(name: str, kw: dict, n: int) -> None:
    task = get(name)
    kw = {**kw, "seeds": n}
    result = evolve(task, **kw)
    plan = resolve(make_config(task, **kw))
    data = run_tournament(
        plan.task, plan.task_params, result.generation_best, n_trials=TRIALS
    )
    first, second = task.populations
    a, b = master_tournament(data[f"fitness_{first}"], data[f"fitness_{second}"])
    _stats(f"{name} {first} master-score gain", _gain(a[0].T))
    _stats(f"{name} {second} master-score gain", _gain(b[0].T))


def pursuit(n: int) -> None:
    _tournament("toy-pursuit", PURSUIT, n)


def predator_prey(n: int) -> None:
    _tournament("predator-prey", PREDATOR, n)


def collective(n: int) -> None:
    result = evolve("collective-foraging", **{**FORAGING, "seeds": n})
    _stats(
        "collective-foraging team_mean gain", _gain(result.metrics["team_mean"][:, 0])
    )


def medea(n: int) -> None:
    from jaxevo_tasks.medea import online_evolution

    task = get("medea")
    params = task.default_params()
    keys = jax.vmap(jax.random.key)(np.arange(n))
    run = jax.jit(
        jax.vmap(lambda k: online_evolution(k, task, params, MEDEA_LIFETIMES))
    )
    spread = np.asarray(run(keys)["spread"])
    _stats("medea spread gain", medea_gain(spread), group=MEDEA_SWARMS)


def medea_control(n: int) -> None:
    """mEDEA against its control (genomes copied from any active robot), same keys:
    per swarm, the mean spread of the second half of the lifetimes, mEDEA - control."""
    from jaxevo_tasks.medea import late_spread

    late = {}
    for transfer in ("heard", "random"):
        task = dataclasses.replace(get("medea"), transfer=transfer)
        late[transfer] = late_spread(np.arange(n), task, MEDEA_LIFETIMES)
        _stats(f"medea ({transfer}) late spread", late[transfer], group=MEDEA_SWARMS)
    difference = late["heard"] - late["random"]
    _stats("medea - control late spread", difference, group=MEDEA_SWARMS)
    from scipy.stats import wilcoxon

    test = wilcoxon(late["heard"], late["random"])
    print(
        f"medea vs control, paired by key: Wilcoxon signed-rank W {test.statistic:.1f}, "
        f"two-sided p {test.pvalue:.2g}; mean difference {difference.mean():+.3f}",
        flush=True,
    )


MEASURES = {
    "team": team,
    "pursuit": pursuit,
    "predator-prey": predator_prey,
    "collective": collective,
    "medea": medea,
    "medea-control": medea_control,
}

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="medea: use 24")
    parser.add_argument("--only", nargs="*", choices=sorted(MEASURES))
    args = parser.parse_args()
    for name in args.only or MEASURES:
        MEASURES[name](args.seeds)
