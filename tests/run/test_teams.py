"""Teams in the runner (jaxevo.tasks.teams): heterogeneous teams of K evaluated together.

One generation of the runner is rebuilt by hand (strategy ask from the generation key,
the teams, a NumPy float64 evaluation of a probe task, the credit, tell) for every
sweep point and replication, with fixed and regrouped teams and both credits; resume
and the 2-device mesh are bit-identical; homogeneous teams are plain tasks; bad input
is one ValueError line; toy-team learns.
"""

import dataclasses
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from jaxevo.runner import compiled, evolve, make_config, resolve, resume
from jaxevo.runner.sharding import host_device_env
from jaxevo.tasks import EvalResult, TeamTask, clone
from jaxevo.tasks.teams import team_fitness
from tests.run.test_sharding import ROOT, TIMEOUT_S, subprocess_env

K = 2
LEARN = dict(generations=15, pop_size=32, seeds=4, chunk=15, strategy="ga")
SLOT = 0.01  # the probe's bonus per member slot, so that the slot order matters


@struct.dataclass
class ProbeParams:
    scale: jax.Array


@dataclasses.dataclass(frozen=True)
class ProbeTeam(TeamTask):
    """Member fitness -scale |g|^2 + 0.01 slot; team fitness the members' min."""

    give_team: bool = True

    name = "probe-team"
    description = "test probe"
    strategy = "snes"

    @property
    def genome_size(self) -> int:
        return 3

    def default_params(self):
        return ProbeParams(scale=jnp.float32(1.0))

    def evaluate_team(self, key, genomes, params):
        own = -params.scale * jnp.sum(genomes**2, axis=1)
        own = own + SLOT * jnp.arange(self.team_size)
        return EvalResult(
            fitness=own,
            terms={"first": genomes[:, 0]},
            network_size=jnp.arange(self.team_size, dtype=jnp.float32),
            team_fitness=jnp.min(own) if self.give_team else None,
        )


def _reference(task, plan, s, r):
    """Generation 0 of sweep point s, replication r, by hand: (credit, team, genomes,
    state after tell)."""
    strategy = plan.strategy
    params = jax.tree_util.tree_map(lambda x: x[s], plan.strategy_params)
    seed_key = jax.random.key(int(plan.seeds[r]))
    state = strategy.init(compiled.init_key(seed_key), params)
    ask_key, eval_key = jax.random.split(compiled.generation_key(seed_key, 0))
    genomes, state = strategy.ask(ask_key, state)
    pop = genomes.shape[0]
    order = np.arange(pop)
    if task.regroup:
        order = np.asarray(jax.random.permutation(jax.random.split(eval_key)[0], pop))
    scale = float(plan.task_params.scale[s])
    g = np.asarray(genomes, np.float64)
    credit, teams = np.zeros(pop), []
    for members in order.reshape(-1, task.team_size):
        own = -scale * np.sum(g[members] ** 2, axis=1) + SLOT * np.arange(K)
        team = own.min() if task.give_team else own.mean()
        teams.append(team)
        credit[members] = team if task.credit == "team" else own
    state, _ = strategy.tell(state, genomes, jnp.asarray(credit, jnp.float32))
    return credit, np.asarray(teams), g, state


@pytest.mark.parametrize(
    "regroup, credit, give_team",
    [(False, "team", True), (True, "individual", False)],
)
def test_one_generation_equals_a_hand_built_reference(regroup, credit, give_team):
    task = ProbeTeam(team_size=K, regroup=regroup, credit=credit, give_team=give_team)
    kw = dict(generations=1, pop_size=8, seeds=[3, 5], sweep={"task.scale": [1, 2]})
    result = evolve(task, **kw)
    plan = resolve(make_config(task, **kw), task)
    for s in range(2):
        for r in range(2):
            credit_ref, teams, genomes, state = _reference(task, plan, s, r)
            m = {k: v[0, s, r] for k, v in result.metrics.items()}
            np.testing.assert_allclose(m["best"], credit_ref.max(), rtol=1e-6)
            np.testing.assert_allclose(m["mean"], credit_ref.mean(), rtol=1e-5)
            np.testing.assert_allclose(m["team_best"], teams.max(), rtol=1e-6)
            np.testing.assert_allclose(m["team_mean"], teams.mean(), rtol=1e-5)
            best = int(np.argmax(credit_ref))
            assert m["term_first"] == np.float32(genomes[best, 0])
            np.testing.assert_allclose(
                result.best_genomes[s, r], np.asarray(state.best_genome), rtol=1e-6
            )
            mean = np.asarray(result.states.mean)[s, r]
            np.testing.assert_allclose(mean, state.mean, rtol=1e-5, atol=1e-6)


def test_resume_is_bit_identical(tmp_path):
    task = ProbeTeam(team_size=K, regroup=True, credit="individual")
    kw = dict(pop_size=8, seeds=2, chunk=2, sweep={"task.scale": [1, 2]})
    whole = evolve(task, generations=4, **kw)
    evolve(task, generations=2, out=tmp_path / "run", **kw)
    resumed = resume(tmp_path / "run", generations=4, task=task)
    for name in whole.metrics:
        assert np.array_equal(whole.metrics[name], resumed.metrics[name]), name
    assert np.array_equal(whole.best_genomes, resumed.best_genomes)


@pytest.fixture(scope="module")
def team_run():
    """toy-team, heterogeneous teams of 2 with team credit, GA: the learning run."""
    return evolve("toy-team", **LEARN)


@pytest.mark.learning
def test_toy_team_learns(team_run):
    # bench/coevo_thresholds.py, these settings, seeds 0-19: the gain of the
    # generation-mean team fitness, mean(team_mean[-3:]) - team_mean[0], was
    # min 0.311, median 0.734 (20/20 > 0); asserted: > 0.15 for each of 4 seeds.
    team_mean = team_run.metrics["team_mean"][:, 0]
    gain = team_mean[-3:].mean(axis=0) - team_mean[0]
    assert np.all(gain > 0.15), gain


@pytest.mark.slow
def test_two_devices_are_bit_identical(team_run, tmp_path):
    # 16 teams split 8 + 8 over a mesh of 2 fake CPU devices: bit-identical.
    code = (
        "import sys, numpy as np; from jaxevo.runner import evolve; "
        f"r = evolve('toy-team', devices=2, **{LEARN!r}); "
        "np.savez(sys.argv[1], **r.metrics, genomes=r.best_genomes)"
    )
    out = tmp_path / "two.npz"
    env = host_device_env(2, subprocess_env())
    subprocess.run(
        [sys.executable, "-c", code, str(out)],
        env=env,
        cwd=ROOT,
        check=True,
        timeout=TIMEOUT_S,
    )
    two = np.load(out)
    for name in team_run.metrics:
        assert np.array_equal(two[name], team_run.metrics[name]), name
    assert np.array_equal(two["genomes"], team_run.best_genomes)


def test_homogeneous_teams_clone_one_genome():
    task = ProbeTeam(team_size=3, homogeneous=True)
    genome = jnp.array([0.5, -0.2, 0.1], jnp.float32)
    out = task.evaluate(jax.random.key(0), genome, task.default_params())
    own = -np.sum(np.asarray(genome, np.float64) ** 2) + SLOT * np.arange(3)
    np.testing.assert_allclose(out.fitness, own.min(), rtol=1e-6)
    assert clone(genome, 3).shape == (3, 3)
    np.testing.assert_array_equal(clone(genome, 3)[2], genome)
    # A plain task for the runner: any population, no team columns.
    result = evolve(task, generations=1, pop_size=7)
    assert "team_best" not in result.metrics
    mean_of = task.evaluate_team(
        jax.random.key(0), clone(genome, 3), task.default_params()
    )
    assert team_fitness(mean_of._replace(team_fitness=None)) == pytest.approx(
        float(np.mean(np.asarray(mean_of.fitness)))
    )


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: ProbeTeam(team_size=0), "team_size must be an int >= 1, got 0"),
        (lambda: ProbeTeam(credit="both"), "credit='both'; choose one of"),
        (lambda: clone(jnp.zeros(3), 0), "team size k must be an int >= 1"),
        (
            lambda: evolve(ProbeTeam(team_size=3), generations=1, pop_size=8),
            r"pop 8 does not split into teams of team_size=3 .*--pop 6 or 9",
        ),
    ],
)
def test_bad_team_input_is_one_value_error_line(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)
