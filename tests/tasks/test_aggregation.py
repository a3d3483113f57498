"""aggregation (swarm): registration, the fitness terms against NumPy, a tiny run
through the runner with its replay drawing, and a learning check."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo_tasks.aggregation as ag
from jaxevo import tasks as registry

TASK = ag.AGGREGATION
# CI-sized evolution (bench/aggregation_seeds.py runs it for 20 seeds).
TINY = dataclasses.replace(
    TASK, n_robots=4, n_steps=100, n_trials=1, final_window=10, arena_size=0.5
)
TINY_POP = 16
TINY_SEEDS = (100, 101)


def test_registered_with_defaults_and_bad_config_raises():
    assert registry.get("aggregation") is TASK
    assert TASK.genome_size == 11 * 2 + (11 + 2) * 2 + 4
    for field, value in (("n_robots", 1), ("final_window", 10_000), ("n_steps", 0)):
        with pytest.raises(ValueError, match=field) as err:
            dataclasses.replace(TASK, **{field: value})
        assert "\n" not in str(err.value)


def test_terms_match_numpy():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 0.5, (6, 2))
    xy[1] = xy[0] + [0.075, 0.0]  # 0 and 1 chained within 2 r + 2 cm
    xy[2] = xy[1] + [0.0, 0.08]
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    want = d[np.triu_indices(6, 1)].mean()
    np.testing.assert_allclose(
        float(ag.pair_distance(jnp.asarray(xy))), want, rtol=1e-6
    )
    link = 2 * 0.035 + 0.02
    # Components by NumPy flood fill.
    label = -np.ones(6, int)
    for start in range(6):
        if label[start] < 0:
            stack, label[start] = [start], start
            while stack:
                i = stack.pop()
                for j in np.flatnonzero((d[i] <= link) & (label < 0)):
                    label[j] = start
                    stack.append(j)
    want = np.bincount(label).max() / 6
    got = float(ag.largest_cluster(jnp.asarray(xy, jnp.float32), jnp.float32(link)))
    assert want >= 0.5 and got == want


@pytest.mark.learning
@pytest.mark.slow
def test_runner_replay_and_a_small_swarm_learns_to_aggregate(tmp_path):
    """8 generations into a run directory, the replay drawing (PNG, GIF), and the
    learning check against random controllers (generation 0)."""
    from jaxevo.runner import evolve
    from jaxevo.runner.inspect import replay

    run_dir = tmp_path / "run"
    result = evolve(
        TINY, out=run_dir, generations=8, pop_size=TINY_POP, seeds=TINY_SEEDS
    )
    m = result.metrics
    header = (run_dir / "metrics.csv").read_text().splitlines()[0]
    for column in ("term_pair_distance", "term_largest_cluster", "term_dispersion"):
        assert column in header
    # Thresholds from bench/aggregation_seeds.py (20 seeds, 1000-1019, this tiny
    # setup): generation-0 mean (random genomes) -0.276 / -0.251 / -0.210 (min /
    # median / max, metres of mean pair distance, negated); last-generation best
    # -0.0935 / -0.081 / -0.0787 (4 touching e-pucks score about -0.08); last mean
    # minus generation-0 mean +0.063 / +0.121 (min / median). Every seed clears each bound below
    # with a margin of at least 0.016.
    assert np.all(m["mean"][0, 0] < -0.19), m["mean"][0, 0]
    assert np.all(m["best"][-1, 0] > -0.11), m["best"][-1, 0]
    assert np.all(m["mean"][-1, 0] - m["mean"][0, 0] > 0.03)
    png, gif = tmp_path / "replay.png", tmp_path / "replay.gif"
    rollout = replay(run_dir, png, task=TINY)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert rollout["pose"].shape == (TINY.n_steps, 4, 3)
    TINY.render_replay(
        jax.tree_util.tree_map(lambda v: v[:20], rollout), gif, TINY.default_params()
    )
    assert gif.read_bytes()[:4] == b"GIF8"
