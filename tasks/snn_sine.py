"""Spiking sine-wave generators evolved by EANT (paper 003, experiments D1 and D2).

Paper: the SNN-CPG organisms thesis, ch. 3.1.4 (sine-wave fitness), 3.3.1 and Algorithm
3.4 (the controller loop), 4.1-4.2 and tables 4.1-4.2 (parameters, results).

Network: Izhikevich (2003) neurons (``jaxevo.nets.Izhikevich``, dt = 1 ms) on a padded
masked graph genome with 1 input ("bias" neuron) and 3 spiking outputs, evolved by the
``"eant"`` strategy (population 100, 200 generations, ELITISM-AND-REMAIN with 20 %,
every 10th generation structural, 10 initial structural mutations, new-neuron-to-link
ratio 0.5, mutation probability 0.3). Not in the paper's tables (our choices, all
settable): weights in [-20, 20] (new ones U(-10, 10), mutation sigma 2), a neuron's
(a, b, c, d) jumps to a random Izhikevich preset with probability 0.2 per parametric
mutation, and one unchanged copy of the best is kept (``strategy.n_elites=0`` for
the table's scheme). The network state persists over the whole evaluation (it is
initialised once, never reset between steps or windows).

Decoding (Algorithm 3.4): at every step ``i`` the net is updated with the current input
and the output spikes are counted; when ``i % window == 0`` (window = 5) the counts give
bits ``b_k = count_k > threshold`` (``threshold = 0``: the listing clips counts above 1
to 1 and indexes with them; the text's "more than one spike" is ``threshold = 1``), the
output becomes ``SINE_TABLE[b0 + 2 b1 + 4 b2] = sig[b0 + 2 b1] * val[b2]`` with
``sig = (0, -1, 1, 0)``, ``val = (0.7, 1)``, the counts restart, and the schedule sets
the input and phase for the next steps. Every step adds
``10 - 5 |sin(phase) - out|`` to the fitness (the listing's ``FitnessSineWave``; the
maximum is 10 per step: 1000 for D1, 2400 for D2).

Schedules:

- D1 ``snn-sine`` (100 steps): constant input ``drive``; the phase advances by
  ``phase_step`` = 45 degrees at every window boundary (starting at step 0), so the
  target walks through sin of multiples of 45 degrees, exactly the values the table
  can produce (0, +-0.7 ~ +-0.707, +-1). *(reconstructed: the thesis lists only the
  variable version; "for the continuous sine wave signal controller the input signal
  does not change"; the input value is not given, 14 is the D2 value that pairs with
  45 degrees per window.)*
- D2 ``snn-variable-sine`` (240 steps): Algorithm 3.4 verbatim, with ``m = i % 240`` at
  each boundary: ``m > 200``: input 14, phase += 45; ``139 < m <= 200``: input 0,
  phase = 0; ``59 < m <= 139``: input 7, phase += 22.5; else input 0, phase = 0. The
  input levels are ``drive * (0, 1/2, 1)`` and the increments ``phase_step * (1/2, 1)``.

The best table-limited fitness (the closest table value at every step) is 998.22 for
D1 and 2359.23 for D2 (``table_bound``); the paper reports 991.79 / 1000 and
2151.62 / 2400 after 200 generations.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.genome import (
    GraphSpec,
    graph_vector_size,
    n_connections,
    output_indices,
    to_izhikevich,
    vector_to_graph,
)
from jaxevo.nets import SINE_TABLE
from jaxevo.strategies import structure as _structure  # noqa: F401  (registers "eant")
from jaxevo.tasks import EvalResult, Task, check_int_fields, register


@struct.dataclass
class SineParams:
    """Sweepable numbers of the sine tasks."""

    drive: jax.Array  # input value (D1) / the top input level (D2: 0, drive/2, drive)
    phase_step: jax.Array  # degrees added per window (D2: phase_step / 2 at mid drive)
    threshold: jax.Array  # a bit is set when its spike count exceeds this
    max_per_step: jax.Array  # 10 in the paper
    error_weight: jax.Array  # 5 in the paper


def sine_schedule(
    n_steps: int, window: int, variable: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Static per-step arrays: (input level, phase in units of phase_step, boundary).

    ``input level`` is the input of step i in units of ``drive``; ``phase units`` is
    the phase (set at the last boundary <= i) in units of ``phase_step``;
    ``boundary`` marks the steps ending a window (``i % window == 0``).
    """
    level = np.zeros(n_steps, np.float32)
    units = np.zeros(n_steps, np.float32)
    boundary = np.arange(n_steps) % window == 0
    cur_level = 0.0 if variable else 1.0
    cur_units = 0.0
    for i in range(n_steps):
        level[i] = cur_level
        if boundary[i]:
            if not variable:
                cur_units += 1.0
            else:
                m = i % 240
                if m > 139:
                    if m > 200:
                        cur_level, cur_units = 1.0, cur_units + 1.0
                    else:
                        cur_level, cur_units = 0.0, 0.0
                elif m > 59:
                    cur_level, cur_units = 0.5, cur_units + 0.5
                else:
                    cur_level, cur_units = 0.0, 0.0
            if cur_units >= 8.0:  # 360 degrees at the default 45 per unit
                cur_units -= 8.0
        units[i] = cur_units
    return level, units, boundary


def table_bound(n_steps: int, window: int, variable: bool, phase_step=45.0) -> float:
    """Fitness of an oracle that outputs the closest table value at every step."""
    _, units, _ = sine_schedule(n_steps, window, variable)
    target = np.sin(np.deg2rad(units * phase_step))
    table = np.asarray(SINE_TABLE)
    err = np.min(np.abs(target[:, None] - table[None, :]), axis=1)
    return float(np.sum(10.0 - 5.0 * err))


@dataclasses.dataclass(frozen=True)
class SnnSine(Task):
    """D1: a spiking net with a constant input generates a sine through SINE_TABLE."""

    max_nodes: int = 12
    n_steps: int = 100
    window: int = 5
    variable: bool = False
    clip_peak: bool = False

    name = "snn-sine"
    description = (
        "paper 003 D1: Izhikevich net, 1 input, 3 spiking outputs -> sine (max 1000)"
    )
    genome_kind = "real"
    low = None
    high = None
    strategy = "eant"
    strategy_params = {
        "rates.p_weight": 0.3,
        "rates.sigma_weight": 2.0,
        "rates.neuron_link_ratio": 0.5,
        "rates.p_delete": 0.0,
        "rates.n_events": 1,
        "n_initial": 10,
        "exploitation_steps": 10,
        "elite_fraction": 0.2,
        "n_elites": 1,
        "rates.p_node": 0.2,
    }
    generations = 200
    pop_size = 100
    seeds = 1
    quick = {"generations": 60, "pop_size": 64}

    def __post_init__(self):
        if self.max_nodes < 5:
            raise ValueError(
                f"{self.name}: max_nodes must be >= 5, got {self.max_nodes}"
            )
        check_int_fields(self, ("n_steps", "window"))

    @property
    def spec(self) -> GraphSpec:
        return GraphSpec(max_nodes=self.max_nodes, n_inputs=1, n_outputs=3)

    @property
    def strategy_options(self):
        return {
            "max_nodes": self.max_nodes,
            "n_inputs": 1,
            "n_outputs": 3,
            "has_bias": False,
            "weight_low": -20.0,
            "weight_high": 20.0,
            "init_weight": 10.0,
            "izh_presets": True,
        }

    @property
    def genome_size(self) -> int:
        return graph_vector_size(self.spec)

    @property
    def max_fitness(self) -> float:
        return 10.0 * self.n_steps

    def default_params(self) -> SineParams:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return SineParams(
            drive=f(14.0),
            phase_step=f(45.0),
            threshold=f(0.0),
            max_per_step=f(10.0),
            error_weight=f(5.0),
        )

    def validate_params(self, params: SineParams) -> None:
        if float(np.min(params.threshold)) < 0:
            raise ValueError("task.threshold must be >= 0 (spike counts are >= 0)")

    def _run(self, key, genome, params):
        spec = self.spec
        g = vector_to_graph(spec, genome)
        net, p = to_izhikevich(spec, g)
        net = dataclasses.replace(net, clip_peak=self.clip_peak)
        out_idx = jnp.asarray(output_indices(spec, "izhikevich"), jnp.int32)
        level, units, boundary = sine_schedule(self.n_steps, self.window, self.variable)
        inputs = jnp.asarray(level)[:, None] * params.drive
        target = jnp.sin(jnp.asarray(units) * params.phase_step * (jnp.pi / 180.0))
        table = jnp.asarray(SINE_TABLE, jnp.float32)
        weights = jnp.asarray([1, 2, 4], jnp.int32)

        def body(carry, x):
            state, counts, out = carry
            u, tgt, edge = x
            state, spikes = net.step(p, state, u)
            counts = counts + spikes[out_idx]
            bits = (counts > params.threshold).astype(jnp.int32)
            decoded = table[jnp.sum(bits * weights)]
            out = jnp.where(edge, decoded, out)
            counts = jnp.where(edge, 0.0, counts)
            reward = params.max_per_step - params.error_weight * jnp.abs(tgt - out)
            record = {
                "output": out,
                "target": tgt,
                "input": u[0],
                "spikes": spikes,
                "v": state.v,
                "reward": reward,
            }
            return (state, counts, out), record

        state0 = net.init(p, key)
        carry0 = (state0, jnp.zeros((3,), jnp.float32), jnp.float32(0.0))
        xs = (inputs, target, jnp.asarray(boundary))
        _, records = jax.lax.scan(body, carry0, xs)
        return records, g

    def evaluate(self, key, genome, params) -> EvalResult:
        records, g = self._run(key, genome, params)
        fitness = jnp.sum(records["reward"])
        return EvalResult(
            fitness=fitness,
            terms={"sine": fitness},
            network_size=n_connections(g).astype(jnp.float32),
        )

    def rollout(self, key, genome, params):
        records, _ = self._run(key, genome, params)
        return records


@dataclasses.dataclass(frozen=True)
class SnnVariableSine(SnnSine):
    """D2: the input switches between 0, 7 and 14, changing the target frequency."""

    n_steps: int = 240
    variable: bool = True

    name = "snn-variable-sine"
    description = (
        "paper 003 D2: Izhikevich net, input 0/7/14 sets the sine frequency (max 2400)"
    )


SNN_SINE = register(SnnSine())
SNN_VARIABLE_SINE = register(SnnVariableSine())
