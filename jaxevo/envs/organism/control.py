"""Per-module controllers of an organism: one network per module, decoded every frame.

Paper: the SNN-CPG organisms thesis, Algorithm 3.5 (``LocomotionAgent::onTickMessage``)
and section 4.3 (experiment D3). Every module runs its own network (default: 3
Izhikevich neurons, the paper's minimal start genome) with 5 inputs

    inputs[0..3] = 25 * m_f + 25 for a docked neighbour at face f (front, back, left,
                   right) whose last message is m_f, else 0;    inputs[4] = 50 (tonic)

for ``window`` ticks (10) of the network; the output neurons' spike counts in the
window give bits (a neuron is a bit when it spiked more than ``threshold`` times,
Algorithm 3.5 tests ``> 0``), the bits index the table
``f = {-0.3, 0.3, 0.0, 0.6, -0.6, 0.0, 1.0, -1.0}`` (``jaxevo.nets.LOCOMOTION_TABLE``)
and the value becomes the module's hinge command and its message to its neighbours.

Timing: one control frame = ``window`` network ticks, then one ``OrganismEnv.step``
(``n_substeps`` physics steps, one per tick by default) with the decoded commands. The
messages a module reads in frame f are its neighbours' commands of frame f - 1 (none in
the first frame), as in the paper. The paper's physics runs the ticks of frame f while
still executing the commands of frame f - 1; here they execute the commands of frame f.
The commands and messages are the same sequence; the physics is only shifted by one
frame (the network senses no physics, only messages).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.envs.organism.env import OrganismEnv, OrganismParams, OrganismState
from jaxevo.envs.organism.fitness import FITNESS
from jaxevo.nets import LOCOMOTION_TABLE, Izhikevich, spike_window
from jaxevo.types import PRNGKey, PyTree

N_INPUTS = 5
TONIC = 50.0


@dataclasses.dataclass(frozen=True)
class ModuleController:
    """Static spec of the per-module controller (hashable: a static jit argument).

    Attributes:
      net: any spiking network spec of ``jaxevo.nets`` with ``n_inputs == 5``
        (default: 3 Izhikevich neurons, all outputs).
      output_idx: the output neurons, bit 0 first.
      table: the decoding table (``2 ** len(output_idx)`` values).
      window: network ticks per control frame (paper: 10).
      threshold: a bit is set when its neuron spiked more than ``threshold`` times.
      tonic: the constant tonic drive input (paper: 50).
      message_scale, message_offset: neighbour input = scale * message + offset (25, 25).
    """

    net: Any = Izhikevich(n_neurons=3, n_inputs=N_INPUTS)
    output_idx: tuple[int, ...] = (0, 1, 2)
    table: tuple[float, ...] = LOCOMOTION_TABLE
    window: int = 10
    threshold: float = 0
    tonic: float = TONIC
    message_scale: float = 25.0
    message_offset: float = 25.0

    def __post_init__(self) -> None:
        if self.net.n_inputs != N_INPUTS:
            raise ValueError(
                f"ModuleController.net must take {N_INPUTS} inputs (4 neighbours + "
                f"tonic), got n_inputs={self.net.n_inputs}."
            )
        if len(self.table) != 2 ** len(self.output_idx):
            raise ValueError(
                f"ModuleController.table needs 2**{len(self.output_idx)} values for "
                f"{len(self.output_idx)} output neurons, got {len(self.table)}."
            )
        if not isinstance(self.window, int) or self.window < 1:
            raise ValueError("ModuleController.window must be an integer >= 1.")

    def inputs(self, neighbours: jax.Array, docked: jax.Array) -> jax.Array:
        """(n_modules, 5) network inputs from the messages and dock mask (n_modules, 4)."""
        msg = (self.message_scale * neighbours + self.message_offset) * docked
        tonic = jnp.full((neighbours.shape[0], 1), self.tonic, jnp.float32)
        return jnp.concatenate([msg, tonic], axis=1)


@functools.partial(jax.jit, static_argnames=("env", "n_frames", "controller"))
def run_frames(
    key: PRNGKey,
    per_module_params: PyTree,
    env: OrganismEnv,
    env_params: OrganismParams,
    state: OrganismState,
    net_state: PyTree,
    n_frames: int,
    controller: ModuleController = ModuleController(),
) -> tuple[OrganismState, PyTree, dict[str, jax.Array]]:
    """Run ``n_frames`` control frames from (state, net_state) without resetting.

    For the paper's online evolution, where one evaluation goes on from where the
    previous one left the organism. ``net_state`` has a leading module axis.

    Returns:
      (state, net_state, trajectory) with trajectory ``com_xy`` (n_frames, 2),
      ``part_com_xy`` (n_frames, n_parts, 2), ``module_xy`` (n_frames, n_modules,
      2), ``commands`` and ``hinge``
      (n_frames, n_modules), ``qpos`` (n_frames, nq) for replay and video,
      ``finite`` (n_frames,).
    """
    net = controller.net
    obs0 = env.observe(state)
    first = state.frame == 0  # no messages before the first decode

    def decide(params, st, x):
        return spike_window(
            net,
            params,
            st,
            x,
            window=controller.window,
            output_idx=controller.output_idx,
            table=controller.table,
            threshold=controller.threshold,
        )

    def frame(carry, k):
        s, ns, neighbours, docked, started = carry
        x = controller.inputs(neighbours, docked * started)
        ns, commands, _ = jax.vmap(decide)(per_module_params, ns, x)
        s, obs, info = env.step(k, s, commands, env_params)
        out = {
            "com_xy": info["com_xy"],
            "part_com_xy": info["part_com_xy"],
            "module_xy": info["module_xy"],
            "commands": commands,
            "hinge": obs.hinge,
            "qpos": s.data.qpos,
            "finite": info["finite"],
        }
        return (s, ns, obs.neighbours, obs.docked, jnp.float32(1.0)), out

    started = jnp.where(first, 0.0, 1.0).astype(jnp.float32)
    carry = (state, net_state, obs0.neighbours, obs0.docked, started)
    keys = jax.random.split(key, n_frames)
    (state, net_state, *_), trajectory = jax.lax.scan(frame, carry, keys)
    return state, net_state, trajectory


def set_docked(env: OrganismEnv, state: OrganismState, docked: Any) -> OrganismState:
    """Close (``docked`` true) or open every breakable dock; traced ``docked`` is fine.

    A no-op for organisms without a breakable edge.
    """
    if not env.morphology.breakable_edges:
        return state
    data = state.data
    on = jnp.asarray(docked, bool)
    active = jnp.where(
        on, jnp.ones_like(data.eq_active), jnp.zeros_like(data.eq_active)
    )
    return state.replace(data=data.replace(eq_active=active))


@functools.partial(jax.jit, static_argnames=("env", "steps", "controller"))
def evaluate_organism(
    key: PRNGKey,
    per_module_params: PyTree,
    env: OrganismEnv,
    env_params: OrganismParams,
    steps: int,
    controller: ModuleController = ModuleController(),
    undocked: Any = False,
) -> tuple[dict[str, jax.Array], dict[str, jax.Array]]:
    """One evaluation from reset: ``steps`` network ticks (``steps // window`` frames).

    Args:
      key: split for the reset, the networks' init and the frames.
      per_module_params: network params with a leading ``n_modules`` axis (module i
        runs ``per_module_params[i]``).
      env, env_params: the organism and its params.
      steps: network ticks per evaluation (paper: 800 snake, 1000 the others); must
        be a multiple of ``controller.window``.
      controller: the module controller spec.
      undocked: (traced) bool, open the breakable docks right after the reset (the
        parts of a disrupted organism evolving apart).

    Returns:
      (fitness, trajectory): fitness ``STRAIGHTON`` and ``DISTANCE`` of the whole
      organism's centre (NaN where the physics diverged: the worst under
      ``jaxevo.types``); trajectory as in ``run_frames`` with ``com_xy`` of shape
      (n_frames + 1, 2), ``part_com_xy`` (n_frames + 1, n_parts, 2) and
      ``module_xy`` (n_frames + 1, n_modules, 2) starting at reset.
    """
    if steps % controller.window or steps < controller.window:
        raise ValueError(
            f"steps ({steps}) must be a positive multiple of the window "
            f"({controller.window} ticks per frame)."
        )
    n = env.n_modules
    leaves = jax.tree_util.tree_leaves(per_module_params)
    if not leaves or any(jnp.shape(x)[:1] != (n,) for x in leaves):
        raise ValueError(
            f"per_module_params must have a leading axis of n_modules={n} on every leaf."
        )
    k_reset, k_net, k_run = jax.random.split(key, 3)
    state = set_docked(
        env, env.reset(k_reset, env_params), ~jnp.asarray(undocked, bool)
    )
    net_state = jax.vmap(controller.net.init)(
        per_module_params, jax.random.split(k_net, n)
    )
    start = env.observe(state).com_xy
    start_parts = env.part_com_xy(state)
    start_modules = env.module_xy(state)
    _, _, trajectory = run_frames(
        k_run,
        per_module_params,
        env,
        env_params,
        state,
        net_state,
        steps // controller.window,
        controller,
    )
    com = jnp.concatenate([start[None], trajectory["com_xy"]])
    parts = jnp.concatenate([start_parts[None], trajectory["part_com_xy"]])
    modules = jnp.concatenate([start_modules[None], trajectory["module_xy"]])
    trajectory = {
        **trajectory,
        "com_xy": com,
        "part_com_xy": parts,
        "module_xy": modules,
    }
    finite = jnp.all(trajectory["finite"])
    fitness = {
        name: jnp.where(finite, fn(com), jnp.nan) for name, fn in FITNESS.items()
    }
    return fitness, trajectory
