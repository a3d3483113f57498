"""Brax interop stub: brax's trivial ``fast`` environment behind the jaxevo contract.

Reference: brax ``fast`` in float64 NumPy from its definition (dt = 0.02; every step
with a positive action adds dt to the velocity, the position moves by velocity * dt, and
the reward is the position).
"""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxevo.envs.organism.brax_interop import BraxEnv, episode_return
from jaxevo.nets import CTRNN

STEPS = 25


def fast_return(actions_positive: np.ndarray, dt: float = 0.02) -> float:
    vel = pos = total = 0.0
    for positive in actions_positive:
        vel += dt * float(positive)
        pos += vel * dt
        total += pos
    return total


@pytest.fixture(scope="module")
def fast():
    return BraxEnv.create("fast")


def test_episode_return_matches_reference(fast):
    net = CTRNN(n_neurons=2, n_inputs=fast.observation_size)
    params = jax.vmap(net.random_params)(jax.random.split(jax.random.key(0), 3))
    keys = jax.random.split(jax.random.key(1), 3)
    returns, n = jax.vmap(lambda k, p: episode_return(k, p, fast, net, STEPS))(
        keys, params
    )
    # a CTRNN's outputs are logistic, so the action is always positive
    np.testing.assert_allclose(returns, fast_return(np.ones(STEPS)), rtol=1e-5)
    np.testing.assert_array_equal(n, STEPS)
    again, _ = jax.vmap(lambda k, p: episode_return(k, p, fast, net, STEPS))(
        keys, params
    )
    np.testing.assert_array_equal(again, returns)


def test_step_sanitises_actions(fast):
    state = fast.reset(jax.random.key(0))
    key = jax.random.key(1)
    for action, moved in ((jnp.array([jnp.nan]), False), (jnp.array([5.0]), True)):
        s, obs, info = fast.step(key, state, action)
        assert (float(obs[1]) > 0) == moved  # velocity grows only for a positive action
        assert bool(info["finite"]) and info["reward"].shape == ()


def test_bad_arguments_raise(fast):
    net = CTRNN(n_neurons=2, n_inputs=3)
    params = net.random_params(jax.random.key(0))
    with pytest.raises(ValueError, match="observation size"):
        episode_return(jax.random.key(0), params, fast, net, STEPS)
    net = CTRNN(n_neurons=2, n_inputs=2)
    with pytest.raises(ValueError, match="output_idx"):
        episode_return(
            jax.random.key(0),
            net.random_params(jax.random.key(0)),
            fast,
            net,
            STEPS,
            (0, 1),
        )
    with pytest.raises(ValueError, match="choose from"):
        BraxEnv.create("unicycle")
    with pytest.raises(ValueError, match="shape"):
        fast.step(jax.random.key(0), fast.reset(jax.random.key(0)), jnp.zeros(2))


def _brax_task(env_name: str, steps: int):
    import dataclasses

    import jaxevo.tasks as T

    return dataclasses.replace(T.get("brax-ant"), env_name=env_name, steps=steps)


def test_brax_task_runs_through_the_runner_on_the_fast_env():
    """Cheap smoke test of the brax task path (brax's trivial env compiles in seconds)."""
    from jaxevo.runner import evolve

    task = _brax_task("fast", STEPS)
    result = evolve(task, generations=2, pop_size=4)
    m = result.metrics
    assert np.isfinite(m["best"]).all() and (m["term_episode_steps"] == STEPS).all()
    # additive tanh net: actions in [-1, 1]; the return is at most the all-positive one
    assert (m["best"] <= fast_return(np.ones(STEPS)) + 1e-4).all()
    np.testing.assert_allclose(m["best"], m["term_episode_return"], rtol=1e-6)


@pytest.mark.skipif(
    not os.environ.get("JAXEVO_SLOW_TESTS"),
    reason="brax-ant's MJX compile takes ~1-2.5 min on a 2-core CPU; "
    "set JAXEVO_SLOW_TESTS=1 to run it",
)
@pytest.mark.parametrize("env_name", ["ant", "halfcheetah"])
def test_brax_locomotion_task_two_tiny_generations(env_name):
    from jaxevo.runner import evolve

    result = evolve(_brax_task(env_name, 10), generations=2, pop_size=4)
    assert np.isfinite(result.metrics["best"]).all()
