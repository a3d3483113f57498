"""Organism plots (tracking, joint angles, fitness) and the headless MuJoCo render."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jaxevo.plot import organism as plot


def test_tracking_draws_every_path(tmp_path):
    t = np.linspace(0, 1, 20)
    paths = [np.stack([t, 0 * t], 1), np.stack([t, t], 1), np.stack([-t, t], 1)]
    fig = plot.tracking(paths, labels=["organism", "A", "B"], path=tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000
    lines = fig.axes[0].get_lines()
    assert len(lines) == 9  # path, start, end per path
    np.testing.assert_allclose(lines[3].get_xydata(), paths[1])
    with pytest.raises(ValueError, match="labels"):
        plot.tracking(paths, labels=["one"])
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        plot.tracking(np.zeros((5, 3)))


def test_joint_angles_and_fitness(tmp_path):
    commands = np.sign(np.sin(np.arange(30)[:, None] * 0.3 + np.arange(5)))
    hinge = 0.9 * commands
    fig = plot.joint_angles(commands, hinge, dt=0.1, path=tmp_path / "j.png")
    assert len(fig.axes) == 5
    np.testing.assert_allclose(fig.axes[2].get_lines()[1].get_ydata(), hinge[:, 2])
    with pytest.raises(ValueError, match="n_modules"):
        plot.joint_angles(commands, hinge[:, :3])
    fitness = np.array([[0.0, 1.0], [np.nan, 2.0], [3.0, 2.5]])
    fig = plot.fitness_per_generation(
        fitness, labels=["m1", "m2"], path=tmp_path / "f.png"
    )
    assert len(fig.axes[0].get_lines()) == 2
    assert (tmp_path / "f.png").exists()


RENDER = textwrap.dedent(
    """
    import sys
    import numpy as np
    from jaxevo.envs.organism import OrganismEnv, snake
    from jaxevo.plot.organism import render_frames, render_video
    env = OrganismEnv.build(snake())
    q = np.tile(np.asarray(env.data0.qpos), (2, 1))
    q[1, env.hinge_qpos] = 0.8
    try:
        frames = render_frames(env, q, width=96, height=64)
    except RuntimeError as err:
        print("NO-GL", err)
        sys.exit(0)
    assert frames.shape == (2, 64, 96, 3) and frames.dtype == np.uint8
    assert frames.std() > 5 and np.abs(frames[0].astype(int) - frames[1]).sum() > 0
    assert render_video(env, q, sys.argv[1], width=96, height=64) == 2
    print("RENDERED")
    """
)


def test_render_video_headless(tmp_path):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(
        [sys.executable, "-c", RENDER, str(tmp_path / "snake.gif")],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    if "NO-GL" in out.stdout:
        pytest.skip(f"no OpenGL context here: {out.stdout.strip()[:200]}")
    assert "RENDERED" in out.stdout
    assert (tmp_path / "snake.gif").stat().st_size > 0
