"""Rendering of the 2D world writes valid PNG and GIF files."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from jaxevo.envs import world2d as w2
from jaxevo.plot import world as plot_world_module

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GIF_MAGICS = (b"GIF87a", b"GIF89a")


@pytest.fixture(scope="module")
def rollout():
    world = w2.World(w2.WorldConfig(camera=True, camera_pixels=8))
    params = w2.make_params(w2.lightswitch_arena(), w2.khepera())
    commands = jnp.tile(jnp.array([[1.0, 0.6]]), (12, 1))
    final, (_, info) = jax.jit(world.rollout)(jax.random.key(0), params, commands)
    return world, params, final, info


def test_png_of_arena_with_trajectories_rays_and_zones(rollout, tmp_path):
    world, params, final, info = rollout
    path = tmp_path / "world.png"
    poses = np.stack([info.pose, info.pose + np.array([0.05, 0.02, 0.0])])
    fig = plot_world_module.plot_world(
        params.arena,
        poses,
        params=params,
        state=final,
        config=world.config,
        camera_rays=True,
        title="light switch",
        path=path,
    )
    assert fig.axes and path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size[0] > 100 and im.size[1] > 50
        pixels = np.asarray(im.convert("L"))
    assert pixels.min() < 50 and pixels.max() > 200  # black stripe/zone and white floor


def test_gif_animation_of_a_rollout(rollout, tmp_path):
    _, params, _, info = rollout
    light_on = np.zeros((12, 1), bool)
    light_on[6:] = True
    path = plot_world_module.animate_rollout(
        params.arena, info.pose, tmp_path / "run.gif", light_on=light_on, stride=2
    )
    assert path.read_bytes()[:6] in GIF_MAGICS
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 6


def test_plot_rejects_batched_arena_and_bad_paths(rollout, tmp_path):
    _, params, _, info = rollout
    batched = w2.stack_arenas([params.arena, params.arena])
    with pytest.raises(ValueError, match="unbatched"):
        plot_world_module.plot_world(batched)
    with pytest.raises(ValueError, match=".gif or .mp4"):
        plot_world_module.animate_rollout(params.arena, info.pose, tmp_path / "a.avi")
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        plot_world_module.animate_rollout(
            params.arena, info.pose[:, :2], tmp_path / "a.gif"
        )


def test_swarm_png_and_gif_draw_every_robot_in_its_colour(tmp_path):
    arena = w2.make_arena(w2.box_walls(0, 0, 1, 1), bounds=(0, 0, 1, 1))
    t = np.linspace(0, 1, 20)[:, None]
    starts = np.array([[0.2, 0.2], [0.8, 0.2], [0.5, 0.8]])
    xy = starts[None] + t[..., None] * (np.array([0.5, 0.5]) - starts)[None] * 0.7
    poses = np.concatenate([xy, np.zeros((20, 3, 1))], axis=-1)
    path = tmp_path / "swarm.png"
    plot_world_module.plot_swarm(
        arena, poses, radius=0.05, shade=[0.0, 0.5, 1.0], led=[0, 0, 1], path=path
    )
    with Image.open(path) as im:
        rgb = np.asarray(im.convert("RGB")).astype(int)
    # The first three trajectory colours (tab:blue, tab:orange, tab:green) and the
    # black body of robot 0 and the gold LED halo of robot 2 are all on the picture.
    for colour in ((31, 119, 180), (255, 127, 14), (44, 160, 44), (0, 0, 0)):
        assert np.any(np.abs(rgb - colour).sum(-1) < 40), colour
    assert np.any((rgb[..., 0] > 200) & (rgb[..., 1] > 180) & (rgb[..., 2] < 120))
    gif = plot_world_module.animate_swarm(
        arena, poses, tmp_path / "swarm.gif", radius=0.05, stride=5
    )
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 4
    with pytest.raises(ValueError, match=r"\(T, K, 3\)"):
        plot_world_module.plot_swarm(arena, poses[:, 0])
