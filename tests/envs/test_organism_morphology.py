"""Organism morphologies, MJCF generation and fitness terms (no MJX compilation here).

References: the paper's layouts (the SNN-CPG organisms thesis, tables 4.3 and 4.6,
4.9, section 4.3.6), C MuJoCo's own forward kinematics for the hinge convention, and float64
NumPy for STRAIGHTON / DISTANCE (Algorithms 3.2 and 3.3).
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxevo.envs.organism import (
    FITNESS,
    BodyConfig,
    Morphology,
    OrganismEnv,
    disrupted,
    distance,
    get_fitness,
    make,
    preset_morphology,
    quadruped,
    random_organism,
    random_tree,
    snake,
    straight_on,
    to_mjcf,
)
from jaxevo.envs.organism.mjcf import segments
from jaxevo.types import clean_fitness

PRESETS = {
    "snake": snake(),
    "quadruped": quadruped(),
    "random": random_organism(),
    "random-tree": random_tree(jax.random.key(0)),
    "disrupted": disrupted(),
    "mixed-axes": random_tree(jax.random.key(1), axes=("pitch", "yaw", "roll")),
    "quadruped-yaw-legs": quadruped(leg_axis="yaw"),
}


def _geom(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def _joint(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)


def test_paper_layouts():
    assert snake().n_modules == 5
    assert snake().grid_cells == tuple((i, 0) for i in range(5))
    q = quadruped()
    # table 4.6 (ids 1..7 = index + 1): 2 . 6 / 1 4 5 / 3 . 7, centre 4 at the origin
    cells = dict(zip(range(1, 8), q.grid_cells, strict=True))
    assert cells == {
        1: (-1, 0),
        2: (-1, 1),
        3: (-1, -1),
        4: (0, 0),
        5: (1, 0),
        6: (1, 1),
        7: (1, -1),
    }
    # table 4.9: 3 above 1; 1 2 4 in a row; 5, 6 (and 7, reconstructed) below 2
    cells = dict(zip(range(1, 8), random_organism().grid_cells, strict=True))
    assert cells == {
        1: (-1, 0),
        2: (0, 0),
        3: (-1, 1),
        4: (1, 0),
        5: (0, -1),
        6: (0, -2),
        7: (0, -3),
    }
    assert preset_morphology("random") == random_organism()
    assert preset_morphology("random-tree", 3) == random_tree(jax.random.key(3))
    d = disrupted()
    parts = [{i for i in range(5) if d.part_of[i] == p} for p in range(2)]
    assert parts == [{0, 1, 4}, {2, 3}]  # paper ids {1, 2, 5} and {3, 4}
    assert d.breakable_edges == (2,)


@pytest.mark.parametrize("name", list(PRESETS))
def test_mjcf_loads_with_expected_bodies(name):
    morph = PRESETS[name]
    config = BodyConfig()
    model = mujoco.MjModel.from_xml_string(to_mjcf(morph, config))
    n = morph.n_modules
    assert model.nu == n
    assert model.njnt == n + len(morph.part_roots)  # hinges + one free joint per part
    assert model.neq == len(morph.breakable_edges)
    np.testing.assert_allclose(model.body_mass[1:].sum(), n * config.module_mass)
    # every hinge: +-90 degrees, position servo ctrl range +-pi/2
    hinge = [_joint(model, f"h{i}") for i in range(n)]
    np.testing.assert_allclose(model.jnt_range[hinge], [[-np.pi / 2, np.pi / 2]] * n)
    np.testing.assert_allclose(model.actuator_ctrlrange, [[-np.pi / 2, np.pi / 2]] * n)
    # shallow segment tree (see mjcf docstring): a line of 5 is at most 4 deep
    assert max(segments(morph).depth) <= 4
    env = OrganismEnv.build(morph, config)  # MJX model and data from C MuJoCo
    assert env.data0.qpos.shape == (model.nq,)


@pytest.mark.parametrize("name", list(PRESETS))
def test_hinge_convention_and_rest_pose(name):
    """qpos of h{i} = rotation of half b relative to half a about the module's axis."""
    morph = PRESETS[name]
    model = mujoco.MjModel.from_xml_string(to_mjcf(morph))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    s = BodyConfig().module_size
    centres = []
    for i in range(morph.n_modules):
        a, b = _geom(model, f"m{i}a_box"), _geom(model, f"m{i}b_box")
        centre = (data.geom_xpos[a] + data.geom_xpos[b]) / 2
        centres.append(centre)
        np.testing.assert_allclose(
            centre, data.xanchor[_joint(model, f"h{i}")], atol=1e-9
        )
        np.testing.assert_allclose(centre[2], s / 2 + 1e-3, atol=1e-9)  # lying flat
    centres = np.array(centres)
    np.testing.assert_allclose(centres[:, :2].mean(axis=0), 0.0, atol=1e-9)
    for i, p in enumerate(morph.parent):  # docked neighbours one module edge apart
        if p != -1:
            np.testing.assert_allclose(np.linalg.norm(centres[i] - centres[p]), s)
    for i in range(morph.n_modules):
        data = mujoco.MjData(model)
        data.qpos[model.jnt_qposadr[_joint(model, f"h{i}")]] = 0.4
        mujoco.mj_forward(model, data)
        ra = data.geom_xmat[_geom(model, f"m{i}a_box")].reshape(3, 3)
        rb = data.geom_xmat[_geom(model, f"m{i}b_box")].reshape(3, 3)
        rel = ra.T @ rb  # half b in half a's (= the module's) frame
        axis = {"pitch": 1, "yaw": 2, "roll": 0}[morph.axis[i]]
        u, v = [(1, 2), (2, 0), (0, 1)][axis]
        np.testing.assert_allclose(np.arctan2(rel[v, u], rel[u, u]), 0.4, atol=1e-9)


def test_neighbour_table_is_symmetric():
    for morph in PRESETS.values():
        table = morph.neighbours
        for i in range(morph.n_modules):
            for f in range(4):
                j = table[i, f]
                if j >= 0:
                    assert i in table[j]
        assert (table >= 0).sum() == 2 * (morph.n_modules - 1)


def test_random_tree_same_key_same_tree():
    a = random_tree(jax.random.key(3))
    b = random_tree(jax.random.key(3))
    assert a == b
    trees = {random_tree(jax.random.key(k)).parent for k in range(8)}
    assert len(trees) > 1
    for k in range(8):
        tree = random_tree(jax.random.key(k), axes=("pitch", "yaw"))
        assert tree.n_modules == 7
        assert len(set(tree.grid_cells)) == 7


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(parent=(-1, -1), face=(-1, -1)), "exactly one root"),
        (dict(parent=(-1, 0), face=(-1, 5)), "face 5"),
        (dict(parent=(-1, 0, 0), face=(-1, 0, 0)), "already holds"),
        (dict(parent=(-1, 0, 1), face=(-1, 0, 1)), "back"),
        (dict(parent=(-1, 2, 1), face=(-1, 0, 0)), "tree"),
        (dict(parent=(-1, 0, 1, 2, 3), face=(-1, 0, 2, 2, 2)), "same grid cell"),
        (dict(parent=(-1, 0), face=(-1, 0), axis=("pitch", "twist")), "unknown hinge"),
        (dict(parent=(-1, 0), face=(-1, 0), axis=("pitch",)), "one per module"),
    ],
)
def test_invalid_morphologies_raise(kwargs, match):
    n = len(kwargs["parent"])
    kwargs = {"axis": ("pitch",) * n, "breakable": (False,) * n, **kwargs}
    with pytest.raises(ValueError, match=match):
        Morphology(name="bad", **kwargs)


def test_bad_names_and_configs_raise():
    with pytest.raises(ValueError, match="choose from"):
        make("hexapod")
    with pytest.raises(ValueError, match="valid"):
        make("snake", stiffness=3.0)
    with pytest.raises(ValueError, match="n_substeps"):
        BodyConfig(n_substeps=0)
    with pytest.raises(ValueError, match="weld_timeconst"):
        BodyConfig(timestep=0.02, weld_timeconst=0.02)
    with pytest.raises(ValueError, match="integrator"):
        BodyConfig(integrator="RK4")
    assert dataclasses.replace(BodyConfig(), friction=0.5).friction == 0.5


def _reference_fitness(com: np.ndarray) -> tuple[float, float]:
    com = com.astype(np.float64)
    dx = com[-1, 0] - com[0, 0]
    straight = 10.0 * dx if dx > 0 else 0.0
    path = 0.0
    for t in range(1, len(com)):
        path += np.sqrt(
            (com[t, 0] - com[t - 1, 0]) ** 2 + (com[t, 1] - com[t - 1, 1]) ** 2
        )
    return straight, path


def test_fitness_matches_numpy_reference():
    rng = np.random.default_rng(0)
    trajectories = np.cumsum(rng.normal(0, 0.02, size=(6, 81, 2)), axis=1)
    trajectories[0, -1, 0] = trajectories[0, 0, 0] - 0.3  # moved backwards: 0
    got_s = jax.jit(jax.vmap(straight_on))(jnp.asarray(trajectories, jnp.float32))
    got_d = jax.jit(jax.vmap(distance))(jnp.asarray(trajectories, jnp.float32))
    for k, traj in enumerate(trajectories):
        ref_s, ref_d = _reference_fitness(traj)
        np.testing.assert_allclose(got_s[k], ref_s, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(got_d[k], ref_d, rtol=1e-5)
    assert got_s[0] == 0.0
    assert get_fitness("STRAIGHTON") is straight_on and set(FITNESS) == {
        "STRAIGHTON",
        "DISTANCE",
    }


def test_fitness_of_diverged_trajectory_is_worst():
    traj = jnp.zeros((5, 2)).at[3:, 0].set(jnp.nan)  # diverged from frame 3 on
    for fn in FITNESS.values():
        assert clean_fitness(fn(traj)[None])[0] == -jnp.inf
    with pytest.raises(ValueError, match="shape"):
        straight_on(jnp.zeros((4, 3)))
    with pytest.raises(ValueError, match="choose from"):
        get_fitness("SPEED")
