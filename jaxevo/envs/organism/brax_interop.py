"""Brax environments in the jaxevo environment contract (a stub).

``BraxEnv`` wraps any environment of ``brax.envs`` (ant, halfcheetah, ... on the MJX
backend, or the trivial ``fast`` one) as ``reset(key, params) -> state`` and
``step(key, state, action, params) -> (state, obs, info)``, so that any jaxevo network
can drive it; ``episode_return`` runs one network for a fixed number of steps and sums
the rewards until the first ``done`` (the usual neuroevolution fitness). brax's own
dynamics are deterministic, so the step key is unused; ``params`` is accepted for the
contract and ignored (brax keeps its physics in the environment object).

Actions are the network's outputs at ``output_idx``, clipped to [-1, 1] (non-finite
values count as 0), as brax's MJX environments expect.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.numerics import full_precision
from jaxevo.types import PRNGKey, PyTree


@dataclasses.dataclass(frozen=True, eq=False)
class BraxEnv:
    """A brax environment behind the jaxevo contract; hashed by identity (static)."""

    name: str
    env: Any  # brax.envs.Env

    @classmethod
    def create(cls, name: str, **kwargs: Any) -> BraxEnv:
        """``brax.envs.get_environment(name, **kwargs)`` wrapped (ValueError if unknown)."""
        from brax import envs

        try:
            env = envs.get_environment(name, **kwargs)
        except KeyError:
            known = sorted(getattr(envs, "_envs", {}))  # brax's registry (private)
            raise ValueError(
                f"unknown brax environment {name!r}; choose from {known}."
            ) from None
        return cls(name=name, env=env)

    @property
    def observation_size(self) -> int:
        """Length of the (flat) observation vector (from the shape of a reset, which
        ``eval_shape`` computes without staging brax's reset into a caller's trace)."""
        state = jax.eval_shape(self.env.reset, jax.random.key(0))
        return int(state.obs.shape[-1])

    @property
    def action_size(self) -> int:
        """Number of actuators."""
        return int(self.env.action_size)

    @functools.partial(jax.jit, static_argnums=0)
    def reset(self, key: PRNGKey, params: Any = None) -> Any:
        """brax ``reset`` (its state pytree); ``params`` is ignored."""
        del params
        with full_precision():
            return self.env.reset(key)

    @functools.partial(jax.jit, static_argnums=0)
    def step(
        self, key: PRNGKey, state: Any, action: jax.Array, params: Any = None
    ) -> tuple[Any, jax.Array, dict[str, jax.Array]]:
        """One brax step; info has ``reward``, ``done`` and ``finite`` (obs finite)."""
        del key, params
        if action.shape != (self.action_size,):
            raise ValueError(
                f"action must have shape ({self.action_size},), got {action.shape}."
            )
        action = jnp.clip(jnp.where(jnp.isfinite(action), action, 0.0), -1.0, 1.0)
        with full_precision():
            state = self.env.step(state, action)
        info = {
            "reward": state.reward,
            "done": state.done,
            "finite": jnp.all(jnp.isfinite(state.obs)),
        }
        return state, state.obs, info


@functools.partial(jax.jit, static_argnames=("env", "net", "steps", "output_idx"))
def episode_return(
    key: PRNGKey,
    net_params: PyTree,
    env: BraxEnv,
    net: Any,
    steps: int,
    output_idx: Sequence[int] | None = None,
) -> tuple[jax.Array, jax.Array]:
    """Sum of rewards of ``net`` driving ``env`` for ``steps`` steps or until done.

    Args:
      key: split for the reset and the network's init.
      net_params: params of ``net`` (a ``jaxevo.nets`` spec whose ``n_inputs`` equals
        the observation size).
      env: the wrapped brax environment.
      net: the network spec.
      steps: maximum episode length.
      output_idx: neurons giving the actions (default: the first ``action_size``).

    Returns:
      (return, number of steps before done); NaN return if an observation diverged.
    """
    idx = tuple(range(env.action_size)) if output_idx is None else tuple(output_idx)
    if len(idx) != env.action_size:
        raise ValueError(
            f"output_idx needs {env.action_size} neurons (one per action), got {idx}."
        )
    if net.n_inputs != env.observation_size:
        raise ValueError(
            f"net.n_inputs ({net.n_inputs}) must equal the observation size "
            f"({env.observation_size}) of {env.name!r}."
        )
    k_env, k_net = jax.random.split(key)
    state = env.reset(k_env)
    net_state = net.init(net_params, k_net)
    pick = jnp.asarray(idx, jnp.int32)

    def body(carry, _):
        s, ns, total, alive, finite, n = carry
        ns, out = net.step(net_params, ns, s.obs)
        s, _, info = env.step(k_env, s, out[pick])
        total = total + alive * info["reward"]
        finite = finite & (info["finite"] | (alive == 0))
        n = n + alive
        alive = alive * (1.0 - info["done"])
        return (s, ns, total, alive, finite, n), None

    init = (
        state,
        net_state,
        jnp.float32(0),
        jnp.float32(1),
        jnp.bool_(True),
        jnp.float32(0),
    )
    (_, _, total, _, finite, n), _ = jax.lax.scan(body, init, None, length=steps)
    return jnp.where(finite, total, jnp.nan), n
