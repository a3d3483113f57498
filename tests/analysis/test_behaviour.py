"""Behaviour classifier (paper 001 tables 1-2) on hand-made trajectories."""

from __future__ import annotations

import io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.analysis import (
    MOVEMENTS,
    behaviour_stats,
    behaviour_table,
    classify,
    print_behaviour_table,
    robot_limits,
    summarize,
)
from jaxevo.envs.world2d import epuck

STEP, TURN = robot_limits(epuck())  # 12.9 mm, 0.49 rad per 100 ms
BOUNDS = np.array([0.0, 0.0, 1.0, 1.0])
T = 200


def _path(x, y, heading):
    return np.stack([x, y, heading], axis=-1).astype(np.float32)


def still():
    return _path(np.full(T, 0.5), np.full(T, 0.5), np.full(T, 0.3))


def spinning():
    return _path(np.full(T, 0.5), np.full(T, 0.5), 0.4 * TURN * np.arange(1, T + 1))


def straight(direction=1.0):
    x = 0.3 + direction * 0.5 * STEP * np.arange(1, T + 1) / 2
    return _path(x, np.full(T, 0.5), np.zeros(T))


def circle(radius=0.08):
    phi = 0.9 * STEP / radius * np.arange(1, T + 1)  # 90 % of full speed
    x, y = 0.5 + radius * np.sin(phi), 0.5 - radius * np.cos(phi)
    return _path(x, y, phi)


def lawnmower():
    """Forward at full speed along rows 10 cm apart, turning at the ends."""
    points, heading = [], []
    x, y, direction = 0.05, 0.05, 1.0
    while len(points) < T:
        x += direction * STEP
        if not 0.05 <= x <= 0.95:
            x = float(np.clip(x, 0.05, 0.95))
            direction, y = -direction, y + 0.1
        points.append((x, y % 1.0))
        heading.append(0.0 if direction > 0 else np.pi)
    points = np.array(points)
    return _path(points[:, 0], points[:, 1], np.array(heading))


def _stats(poses, **kwargs):
    n = poses.shape[0]
    return behaviour_stats(
        poses,
        kwargs.pop("collided", np.zeros(n, bool)),
        BOUNDS,
        max_step=STEP,
        max_turn=TURN,
        **kwargs,
    )


@pytest.mark.parametrize(
    "make, expected",
    [
        (still, "still"),
        (spinning, "spinning"),
        (lambda: straight(-1.0), "backward"),
        (circle, "circular"),
        (lawnmower, "exploring"),
        (straight, "straight"),
    ],
)
def test_hand_made_trajectories_get_their_movement(make, expected):
    assert classify(_stats(make()))["movement"] == expected


def test_stats_match_a_numpy_reference_on_a_straight_line():
    poses = straight()
    stats = _stats(poses)
    # 0.25 * STEP per step forward, no turning; the first step counts as no motion.
    np.testing.assert_allclose(float(stats.mean_speed), 0.25 * (T - 1) / T, rtol=1e-5)
    np.testing.assert_allclose(float(stats.mean_abs_turn), 0.0, atol=1e-7)
    cells = {(int(x * 10), int(y * 10)) for x, y, _ in poses}
    np.testing.assert_allclose(float(stats.coverage), len(cells) / 100, rtol=1e-6)
    backward = _stats(straight(-1.0), start_pose=np.array([0.3, 0.5, 0.0]))
    np.testing.assert_allclose(float(backward.mean_speed), -0.25, rtol=1e-5)


def test_spinning_turn_rate_is_measured_through_the_wrap():
    stats = _stats(spinning(), start_pose=np.array([0.5, 0.5, 0.0]))
    np.testing.assert_allclose(float(stats.mean_turn), 0.4, rtol=1e-4)
    assert float(stats.mean_abs_speed) < 1e-6


def test_collision_food_and_light_criteria():
    poses = lawnmower()
    collided = np.zeros(T, bool)
    collided[:5] = True  # 2.5 % of the steps
    food = np.zeros(T)
    food[100:110] = 1.0  # 5 %
    light = np.zeros((T, 4))
    light[:20, 2] = 0.6  # 10 % of the steps near a light
    stats = _stats(poses, collided=collided, on_food=food, light=light)
    np.testing.assert_allclose(float(stats.collision_fraction), 0.025, rtol=1e-6)
    np.testing.assert_allclose(float(stats.food_fraction), 0.05, rtol=1e-6)
    np.testing.assert_allclose(float(stats.light_fraction), 0.10, rtol=1e-6)
    np.testing.assert_allclose(float(stats.light_mean), 0.6 * 0.1, rtol=1e-5)
    labels = classify(stats)
    assert labels == {
        "movement": "exploring",
        "avoiding_collisions": False,
        "finding_food": True,
        "avoiding_lights": False,
    }
    clean = classify(_stats(poses))
    assert clean["avoiding_collisions"] and clean["avoiding_lights"]
    assert not clean["finding_food"]


def test_stats_jit_and_vmap_over_trials_equal_the_loop():
    batch = np.stack([still(), spinning(), circle(), straight()])
    fn = jax.jit(
        jax.vmap(
            lambda p: behaviour_stats(
                p, jnp.zeros(T, bool), BOUNDS, max_step=STEP, max_turn=TURN
            )
        )
    )
    batched = fn(jnp.asarray(batch))
    for i, poses in enumerate(batch):
        one = _stats(poses)
        np.testing.assert_allclose(batched.mean_turn[i], one.mean_turn, rtol=1e-6)
        np.testing.assert_allclose(batched.coverage[i], one.coverage, rtol=1e-6)
    summary = summarize(batched)
    assert summary["trials"] == 4 and summary["movement"] in MOVEMENTS


def test_summarize_uses_the_papers_yes_sometimes_no():
    poses = np.stack([lawnmower()] * 5)
    collided = np.zeros((5, T), bool)
    collided[:2, :10] = True  # 2 of 5 trials collide
    food = np.ones((5, T))
    stats = jax.vmap(
        lambda p, c, f: behaviour_stats(
            p, c, BOUNDS, max_step=STEP, max_turn=TURN, on_food=f
        )
    )(poses, collided, food)
    row = summarize(stats)
    assert row["movement"] == "exploring"
    assert row["avoiding_collisions"] == "Sometimes"
    assert row["finding_food"] == "Yes"
    assert row["avoiding_lights"] == "Yes"
    stats = jax.vmap(
        lambda p: behaviour_stats(
            p, jnp.ones(T, bool), BOUNDS, max_step=STEP, max_turn=TURN
        )
    )(poses)
    assert summarize(stats)["avoiding_collisions"] == "No"
    with pytest.raises(ValueError, match="summarize"):
        classify(stats)


def test_table_prints_the_papers_columns_per_generation():
    rows = [
        {
            "generation": g,
            "movement": m,
            "avoiding_collisions": "Yes",
            "finding_food": "Sometimes",
            "avoiding_lights": "No",
            "fitness": 1.5 * g,
        }
        for g, m in enumerate(["backward", "circular", "exploring"])
    ]
    text = behaviour_table(rows, extra=["fitness"])
    lines = text.splitlines()
    assert lines[0].split("  ")[0] == "Generation"
    assert "Avoiding collisions" in lines[0] and "Avoiding lights" in lines[0]
    assert lines[1].split()[:2] == ["0", "Backward"]
    assert lines[3].split()[:2] == ["2", "Forward"]  # paper word for exploring
    assert behaviour_table(rows, paper_words=False).splitlines()[3].split()[1] == (
        "exploring"
    )
    out = io.StringIO()
    print_behaviour_table(rows, file=out)
    assert out.getvalue() == behaviour_table(rows) + "\n"
