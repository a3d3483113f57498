"""Competitive co-evolution in the runner (jaxevo.tasks.coevolution, strategies.coevolution).

Generation 0 is rebuilt by hand (both asks from the generation key, the opponents, a
NumPy float64 evaluation of a probe game, both tells) for every replication; opponent
sources and the halls of fame follow their definitions; resume is bit-identical,
generation_best.npz included; the master tournament and CIAO data equal a direct
loop; bad input is one ValueError line; toy-pursuit's pursuers improve against every
generation's evaders.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from jaxevo.analysis.coevolution import (
    PLOT_FILES,
    ciao,
    master_tournament,
    match_matrix,
    run_tournament,
    tournament_generations,
)
from jaxevo.runner import compiled, evolve, make_config, resolve, resume, rundir
from jaxevo.runner.inspect import table
from jaxevo.strategies import make
from jaxevo.strategies.coevolution import Pair
from jaxevo.tasks import CoevolutionTask, EvalResult, get

PURSUIT = dict(generations=15, pop_size=16, seeds=4, chunk=15, strategy="snes")
TRIALS = 4  # matches per pair in the master tournament of the learning tests


@struct.dataclass
class GameParams:
    bonus: jax.Array


@dataclasses.dataclass(frozen=True)
class ProbeGame(CoevolutionTask):
    """a chases b: f_a = -|g_a - g_b[:2]|^2, f_b = -f_a + bonus * g_b[2]."""

    name = "probe-game"
    description = "test probe"
    populations = ("hunter", "runner")
    strategy = "snes"

    @property
    def genome_sizes(self):
        return 2, 3

    def default_params(self):
        return GameParams(bonus=jnp.float32(0.5))

    def evaluate_match(self, key, genome_a, genome_b, params):
        f = -jnp.sum((genome_a - genome_b[:2]) ** 2)
        a = EvalResult(fitness=f, terms={"gap": -f}, network_size=jnp.float32(2))
        b = EvalResult(
            fitness=-f + params.bonus * genome_b[2],
            terms={"gap": -f},
            network_size=jnp.float32(3),
        )
        return a, b

    def rollout_match(self, key, genome_a, genome_b, params):
        return {"pose": jnp.stack([genome_a, genome_b[:2]])}


def _game(ga, gb, bonus=0.5):
    f = -np.sum((ga - gb[:2]) ** 2)
    return f, -f + bonus * gb[2]


def test_one_generation_equals_a_hand_built_reference():
    task = ProbeGame(n_opponents=3)
    kw = dict(generations=1, pop_size=6, seeds=[1, 4])
    result = evolve(task, **kw)
    plan = resolve(make_config(task, **kw), task)
    pair = plan.strategy
    params = jax.tree_util.tree_map(lambda x: x[0], plan.strategy_params)
    n = task.n_opponents
    for r, seed in enumerate(plan.seeds):
        seed_key = jax.random.key(int(seed))
        state = pair.init(compiled.init_key(seed_key), params)
        ask_key, eval_key = jax.random.split(compiled.generation_key(seed_key, 0))
        (ga, gb), state = pair.ask(ask_key, state)
        draw_key = jax.random.split(eval_key)[0]
        k_a, k_b = jax.random.split(draw_key)
        pick_a = np.asarray(jax.random.randint(jax.random.split(k_a)[0], (6, n), 0, 6))
        pick_b = np.asarray(jax.random.randint(jax.random.split(k_b)[0], (6, n), 0, 6))
        a, b = np.asarray(ga, np.float64), np.asarray(gb, np.float64)
        fa = [np.mean([_game(a[i], b[j])[0] for j in pick_a[i]]) for i in range(6)]
        fb = [np.mean([_game(a[i], b[j])[1] for i in pick_b[j]]) for j in range(6)]
        m = {k: v[0, 0, r] for k, v in result.metrics.items()}
        np.testing.assert_allclose(m["best"], max(fa), rtol=1e-5)
        np.testing.assert_allclose(m["mean"], np.mean(fa), rtol=1e-5)
        np.testing.assert_allclose(m["runner_best"], max(fb), rtol=1e-5)
        np.testing.assert_allclose(m["runner_mean"], np.mean(fb), rtol=1e-5)
        assert m["network_size"] == 2 and m["runner_network_size"] == 3
        gen_best = result.generation_best
        np.testing.assert_array_equal(gen_best["hunter"][0, 0, r], ga[np.argmax(fa)])
        np.testing.assert_array_equal(gen_best["runner"][0, 0, r], gb[np.argmax(fb)])
        best = result.best_genomes[0, r]
        np.testing.assert_array_equal(
            best, np.concatenate([ga[np.argmax(fa)], gb[np.argmax(fb)]])
        )


def test_opponents_come_from_their_source():
    key = jax.random.key(7)
    current = jnp.arange(5, dtype=jnp.float32)[:, None] * jnp.ones((5, 2))
    hall = 100 + jnp.arange(4, dtype=jnp.float32)[:, None] * jnp.ones((4, 2))

    def draw(count, mode, n=4):
        out = compiled._opponents(key, current, hall, jnp.int32(count), n, mode)
        return np.asarray(out[..., 0])

    assert np.all(draw(0, "current") < 5)
    assert np.all(draw(0, "hall_of_fame") < 5)  # empty hall: the current generation
    assert set(np.unique(draw(2, "hall_of_fame"))) <= {100, 101}  # filled rows only
    assert set(np.unique(draw(9, "hall_of_fame"))) <= {100, 101, 102, 103}
    both = draw(3, "both")
    assert np.all(both[:, :2] < 5) and np.all(both[:, 2:] >= 100)
    np.testing.assert_array_equal(draw(3, "both"), both)  # same key, same draw


def test_halls_of_fame_keep_each_generations_best():
    pair = Pair(
        make("snes", pop_size=4, genome_size=2),
        make("snes", pop_size=4, genome_size=3),
        hall_of_fame=2,
    )
    state = pair.init(jax.random.key(0))
    ga = jnp.arange(8, dtype=jnp.float32).reshape(4, 2)
    gb = jnp.arange(12, dtype=jnp.float32).reshape(4, 3)
    fits = [jnp.array([0.0, 3.0, 1.0, 2.0]), jnp.array([5.0, 0.0, jnp.nan, 1.0])]
    state, _ = pair.tell(state, ga, fits[0], gb, fits[1])
    np.testing.assert_array_equal(state.hall_a[0], ga[1])
    np.testing.assert_array_equal(state.hall_b[0], gb[0])
    nan = jnp.full((4,), jnp.nan)
    state, _ = pair.tell(state, ga, nan, gb, jnp.array([0.0, 0.0, 0.0, 9.0]))
    assert int(state.count_a) == 1 and int(state.count_b) == 2  # no valid: no entry
    state, _ = pair.tell(state, ga, jnp.array([9.0, 0, 0, 0]), gb, fits[0])
    np.testing.assert_array_equal(state.hall_b[0], gb[1])  # the ring buffer wrapped
    np.testing.assert_array_equal(state.hall_b[1], gb[3])
    np.testing.assert_array_equal(state.hall_a, ga[np.array([1, 0])])


def test_resume_is_bit_identical_with_generation_best_and_plots(tmp_path):
    task = get("toy-pursuit")
    kw = dict(pop_size=8, seeds=2, chunk=2, strategy="snes")
    evolve(task, generations=4, out=tmp_path / "whole", **kw)
    evolve(task, generations=2, out=tmp_path / "part", **kw)
    resume(tmp_path / "part", generations=4)
    for name in ("metrics.csv",):
        assert (tmp_path / "whole" / name).read_bytes() == (
            tmp_path / "part" / name
        ).read_bytes()
    for name in (rundir.BEST, rundir.GENERATION_BEST, "coevolution.npz"):
        with (
            np.load(tmp_path / "whole" / name) as a,
            np.load(tmp_path / "part" / name) as b,
        ):
            assert set(a.files) == set(b.files)
            for key in a.files:
                assert np.array_equal(a[key], b[key]), (name, key)
    best = rundir.read_generation_best(tmp_path / "whole" / rundir.GENERATION_BEST)
    assert best["pursuer"].shape == (4, 1, 2, task.genome_sizes[0])
    shown = table(tmp_path / "whole")
    for plot in PLOT_FILES:
        assert (tmp_path / "whole" / "plots" / plot).is_file()
        assert plot in shown
    assert "evader (second population)" in shown


def test_tournament_equals_a_direct_loop():
    task = ProbeGame()
    params = task.default_params()
    rng = np.random.default_rng(0)
    ga = rng.normal(size=(3, 2)).astype(np.float32)
    gb = rng.normal(size=(4, 3)).astype(np.float32)
    fa, fb = match_matrix(task, params, ga, gb, jax.random.key(0))
    for i in range(3):
        for j in range(4):
            ref = _game(ga[i].astype(np.float64), gb[j].astype(np.float64))
            np.testing.assert_allclose((fa[i, j], fb[i, j]), ref, rtol=1e-5, atol=1e-6)
    score_a, score_b = master_tournament(fa, fb)
    np.testing.assert_allclose(score_a, fa.mean(axis=1))
    np.testing.assert_allclose(score_b, fb.mean(axis=0))
    square = rng.normal(size=(3, 3))
    lower = ciao(square)
    assert np.isnan(lower[0, 1]) and np.isnan(lower[1, 2])
    np.testing.assert_array_equal(lower[np.tril_indices(3)], square[np.tril_indices(3)])
    np.testing.assert_array_equal(tournament_generations(100, 5), [0, 25, 50, 74, 99])
    # run_tournament over (G, S, R, D) records: one sweep point, one replication.
    data = run_tournament(
        task,
        jax.tree_util.tree_map(lambda x: np.asarray(x)[None], params),
        {"hunter": ga[:3, None, None], "runner": gb[:3, None, None]},
    )
    np.testing.assert_allclose(data["fitness_hunter"][0, 0], fa[:, :3])


@pytest.mark.parametrize(
    "make_it, message",
    [
        (lambda: ProbeGame(opponents="random"), "opponents='random'; choose one of"),
        (lambda: ProbeGame(n_opponents=0), "n_opponents must be an int >= 1, got 0"),
        (lambda: ProbeGame(opponents="both", n_opponents=1), "needs n_opponents >= 2"),
        (lambda: ProbeGame(hall_of_fame=0), "hall_of_fame must be an int >= 1"),
        (
            lambda: Pair(
                make("snes", pop_size=4, genome_size=2),
                make("snes", pop_size=6, genome_size=2),
            ),
            "same pop_size, got 4 and 6",
        ),
    ],
)
def test_bad_coevolution_input_is_one_value_error_line(make_it, message):
    with pytest.raises(ValueError, match=message) as info:
        make_it()
    assert "\n" not in str(info.value)


@pytest.mark.learning
def test_toy_pursuit_pursuers_beat_every_generations_evaders():
    # bench/coevo_thresholds.py, these settings, seeds 0-19: the pursuers' master-score
    # gain (mean of the last 3 generations minus generation 0) was min -0.022, median
    # 0.552 (19/20 > 0); its mean over seeds 4i..4i+3 was 0.376 to 0.865 over the 5
    # groups. Asserted: the mean over seeds 0-3 > 0.15.
    task = get("toy-pursuit")
    result = evolve(task, **PURSUIT)
    plan = resolve(make_config(task, **PURSUIT))
    data = run_tournament(
        task, plan.task_params, result.generation_best, n_trials=TRIALS
    )
    score, _ = master_tournament(data["fitness_pursuer"], data["fitness_evader"])
    gain = score[0, :, -3:].mean(axis=1) - score[0, :, 0]
    assert gain.mean() > 0.15, gain
