"""Quadruped contacts at every physics step; the disrupted organism's dock and undock.

References: the morphology's docking table (which pairs must never touch), the parts of
the paper's disrupted organism (section 4.3.6: {1, 2, 5} and {3, 4}), and distances
between part centres measured from the MJX state.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxevo.envs.organism import make

TABLE = np.array([-0.3, 0.3, 0.0, 0.6, -0.6, 0.0, 1.0, -1.0], np.float32)  # paper's f


def record(state, obs, info):
    contact = state.data._impl.contact
    return {
        "dist": contact.dist,
        "geom": contact.geom,
        "finite": info["finite"],
        "part_com": info["part_com_xy"],
        "neighbours": obs.neighbours,
        "docked": obs.docked,
        "undocked": info["undocked"],
        "anchor": state.data.xanchor,
    }


@pytest.fixture(scope="module")
def quadruped_rollout():
    """3 s of random commands from the paper's table, one frame per physics step."""
    env, params = make("quadruped", n_substeps=1)
    rng = np.random.default_rng(0)
    held = TABLE[rng.integers(0, 8, size=(30, env.n_modules))]
    commands = jnp.asarray(np.repeat(held, 10, axis=0))  # a new command every 10 ticks
    key = jax.random.key(0)
    _, rec = env.rollout(key, env.reset(key, params), commands, params, record)
    return env, rec


def test_quadruped_docked_neighbours_never_touch(quadruped_rollout):
    env, rec = quadruped_rollout
    assert bool(rec["finite"].all())
    modules = env.geom_module[np.asarray(rec["geom"][0])]
    pairs = [frozenset(m) for m in modules.tolist()]
    docked = {frozenset((i, p)) for i, p in enumerate(env.morphology.parent) if p != -1}
    assert not any(p in docked for p in pairs)
    module_module = np.array([len(p) == 2 and -1 not in p for p in pairs])
    assert module_module.sum() > 0  # sibling legs and spine ends are candidates
    active = np.asarray(rec["dist"]) < 0
    touching = {pairs[k] for k in np.nonzero(active.any(axis=0) & module_module)[0]}
    assert not touching & docked


@pytest.fixture(scope="module")
def disrupted():
    env, params = make("disrupted")
    t = np.arange(40)[:, None] * 0.1
    commands = np.zeros((40, 5), np.float32)
    # part {3, 4} (index 2, 3) crawls away in +x as an inchworm; part {1, 2, 5} rests
    commands[:, 2] = 0.6 * np.sin(4 * np.pi * t[:, 0])
    commands[:, 3] = 0.6 * np.sin(4 * np.pi * t[:, 0] - 2.0)
    key = jax.random.key(0)
    start = env.reset(key, params)
    run = lambda s: env.rollout(key, s, jnp.asarray(commands), params, record)  # noqa: E731
    _, docked = run(start)
    _, undocked = run(env.undock(start))
    return env, start, docked, undocked


def _separation(part_com):
    part_com = np.asarray(part_com)
    return np.linalg.norm(part_com[:, 0] - part_com[:, 1], axis=-1)


def _dock_gap(env, rec):
    """Distance between the centres (hinge anchors) of modules 1 and 2 (the weld)."""
    h = [
        mujoco.mj_name2id(env.mj_model, mujoco.mjtObj.mjOBJ_JOINT, f"h{i}")
        for i in (1, 2)
    ]
    anchor = np.asarray(rec["anchor"])
    return np.linalg.norm(anchor[:, h[0]] - anchor[:, h[1]], axis=-1)


def test_weld_holds_while_docked(disrupted):
    env, _, docked, undocked = disrupted
    edge = env.config.module_size
    np.testing.assert_allclose(_dock_gap(env, docked), edge, atol=0.005)
    assert _dock_gap(env, undocked)[-1] > edge + 0.05  # the open dock separates
    assert not bool(docked["undocked"].any())
    assert bool(docked["finite"].all())
    # the weld's two modules are collision candidates (separate bodies) but never touch
    modules = env.geom_module[np.asarray(docked["geom"][0])]
    weld_pair = [set(m.tolist()) == {1, 2} for m in modules]
    assert any(weld_pair)
    assert not (np.asarray(docked["dist"])[:, weld_pair] < 0).any()


def test_parts_move_apart_after_undocking(disrupted):
    env, start, _, undocked = disrupted
    sep0 = float(np.linalg.norm(np.diff(np.asarray(env.part_com_xy(start)), axis=0)))
    sep = _separation(undocked["part_com"])
    assert sep[-1] - sep0 > 0.08, sep  # measured here: +0.145 m in 4 s
    assert (sep[20:] > sep0 + 0.02).all()
    assert bool(undocked["undocked"].all())
    assert bool(undocked["finite"].all())
    assert env.morphology.part_of == (0, 0, 1, 1, 0)


def test_messages_stop_at_an_open_dock(disrupted):
    env, _, docked, undocked = disrupted
    # module 1 (paper id 2) holds module 2 (id 3) on its front face, which sends it
    # its commands only while docked
    assert env.morphology.neighbours[1, 0] == 2
    assert np.abs(np.asarray(docked["neighbours"][:, 1, 0])).max() > 0.5
    np.testing.assert_array_equal(undocked["neighbours"][:, 1, 0], 0.0)
    np.testing.assert_array_equal(undocked["neighbours"][:, 2, 1], 0.0)
    # the dock mask the controllers see: face 0 of module 1 docked, then open
    np.testing.assert_array_equal(docked["docked"][:, 1, 0], 1.0)
    np.testing.assert_array_equal(undocked["docked"][:, 1, 0], 0.0)
    expected = (env.morphology.neighbours >= 0).astype(np.float32)
    expected[1, 0] = expected[2, 1] = 0.0
    np.testing.assert_array_equal(undocked["docked"][-1], expected)
    # rigid docks inside each part still pass messages
    np.testing.assert_array_equal(
        undocked["neighbours"][:, 3, 1], docked["neighbours"][:, 3, 1]
    )


def test_undock_needs_a_breakable_edge(quadruped_rollout):
    env, _ = quadruped_rollout
    state = env.reset(jax.random.key(0), env.default_params())
    with pytest.raises(ValueError, match="no breakable edge"):
        env.undock(state)
