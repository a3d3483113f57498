"""Activity recording: a network's internal state at every step of a rollout.

Neuron states, spikes and synaptic weights over a rollout (PNN weights change). Works for every dynamics of ``jaxevo.nets`` (and the graph
decoders' ``BiasInput`` / ``MaskedPNN`` wrappers), whose states are
``flax.struct.dataclass`` pytrees: CTRNN potentials ``y`` (paper 002 eq. 2), PNN
activations ``a`` and synaptic magnitudes ``w`` that change by the Hebb rules (paper 002
eq. 3-4), Izhikevich ``v``, ``u`` and ``spikes`` (Izhikevich 2003, paper 003), additive
node outputs ``o`` (paper 000).

Two ways:

- ``record(net, params, key, inputs_seq)``: open loop, ``lax.scan`` over given inputs;
  returns every state field and the outputs with a leading time axis. Pure, so it jits
  (``net`` static) and vmaps over params, keys and inputs.
- ``tap(net)``: closed loop inside any task that records the net's outputs (the
  paper-002 tasks' ``rollout_controller`` records ``activations``). The tapped net's
  outputs are ``concat(flattened state, outputs)``: the original outputs stay last, so
  a task reading its motor neurons as the last outputs runs unchanged, and
  ``Tapped.unpack`` turns the recorded vectors back into named state fields.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.types import PRNGKey, PyTree

OUTPUTS = "outputs"


def state_fields(state: PyTree) -> dict[str, jax.Array]:
    """The fields of a network state dataclass as a name -> array dict."""
    if not dataclasses.is_dataclass(state):
        raise ValueError(
            f"a network state must be a dataclass pytree, got {type(state).__name__}"
        )
    return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}


def record(
    net: Any, params: PyTree, key: PRNGKey, inputs_seq: jax.Array
) -> dict[str, jax.Array]:
    """Run ``net`` from ``init(params, key)`` over ``inputs_seq`` (T, n_inputs).

    Returns:
      name -> array with a leading T axis: every field of the state after each step
      (e.g. PNN ``a`` (T, N) and ``w`` (T, N, N)) and ``"outputs"`` (T, N).
    """
    inputs_seq = jnp.asarray(inputs_seq, jnp.float32)
    if inputs_seq.ndim != 2 or inputs_seq.shape[1] != net.n_inputs:
        raise ValueError(
            f"record: inputs_seq must have shape (T, {net.n_inputs}), "
            f"got {inputs_seq.shape}"
        )

    def body(state, x):
        state, out = net.step(params, state, x)
        return state, {**state_fields(state), OUTPUTS: out}

    _, records = jax.lax.scan(body, net.init(params, key), inputs_seq)
    return records


def _state_shapes(net: Any) -> dict[str, tuple[int, ...]]:
    def start(key):
        return net.init(net.random_params(key), key)

    shapes = state_fields(jax.eval_shape(start, jax.random.key(0)))
    return {name: tuple(s.shape) for name, s in shapes.items()}


@dataclass(frozen=True)
class Tapped:
    """A net whose outputs carry its flattened state in front of the real outputs.

    Same contract as the wrapped net (``init``, ``step``, ``param_ranges``,
    ``random_params``); ``n_neurons`` grows by ``n_state``.
    """

    net: Any

    @functools.cached_property
    def shapes(self) -> dict[str, tuple[int, ...]]:
        """State field -> shape, in the order they are packed."""
        return _state_shapes(self.net)

    @functools.cached_property
    def n_state(self) -> int:
        """Number of state values packed in front of the outputs."""
        return sum(math.prod(s) for s in self.shapes.values())

    @property
    def n_neurons(self) -> int:
        return self.n_state + self.net.n_neurons

    @property
    def n_inputs(self) -> int:
        return self.net.n_inputs

    def init(self, params: PyTree, key: PRNGKey) -> PyTree:
        """The wrapped net's start state."""
        return self.net.init(params, key)

    def step(
        self, params: PyTree, state: PyTree, inputs: jax.Array
    ) -> tuple[PyTree, jax.Array]:
        """The wrapped step; outputs ``concat(flattened new state, outputs)``."""
        state, out = self.net.step(params, state, inputs)
        flat = [jnp.ravel(v).astype(jnp.float32) for v in state_fields(state).values()]
        return state, jnp.concatenate([*flat, jnp.asarray(out, jnp.float32)])

    def param_ranges(self) -> tuple[PyTree, PyTree]:
        """The wrapped net's ranges."""
        return self.net.param_ranges()

    def random_params(self, key: PRNGKey) -> PyTree:
        """The wrapped net's random params."""
        return self.net.random_params(key)

    def unpack(self, outputs: Any) -> dict[str, Any]:
        """Recorded tapped outputs (..., n_neurons) -> state fields and ``"outputs"``.

        Leading axes (time, trials, ...) are kept: ``w`` of a PNN recorded over T steps
        comes back as (T, N, N).
        """
        outputs = jnp.asarray(outputs)
        if outputs.shape[-1:] != (self.n_neurons,):
            raise ValueError(
                f"unpack: the last axis must be the tapped net's {self.n_neurons} "
                f"outputs, got shape {outputs.shape}"
            )
        lead = outputs.shape[:-1]
        out, start = {}, 0
        for name, shape in self.shapes.items():
            size = math.prod(shape)
            out[name] = outputs[..., start : start + size].reshape(lead + shape)
            start += size
        out[OUTPUTS] = outputs[..., start:]
        return out


def tap(net: Any) -> Tapped:
    """Wrap ``net`` so that a task's recorded outputs include its state (see module)."""
    if not callable(getattr(net, "step", None)) or not callable(
        getattr(net, "init", None)
    ):
        raise ValueError(
            f"tap: {type(net).__name__} is not a network (needs init and step)"
        )
    return Tapped(net)
