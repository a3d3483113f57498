"""brax locomotion as jaxevo tasks: ``brax-ant`` and ``brax-halfcheetah`` (MJX backend).

The environment is brax's (``brax.envs``, backend
``mjx``) behind ``jaxevo.envs.organism.brax_interop.BraxEnv``; the fitness is the
episode return (sum of brax's rewards until the first ``done``,
``episode_return``). Any jaxevo network drives it (``net``: ``"additive"`` tanh
network, the default, whose action nodes give actions in [-1, 1], or ``"ctrnn"``,
whose logistic outputs give actions in [0, 1]); the genome is its real encoding
(``jaxevo.genome.RealEncoding``) and any vector strategy evolves it (default OpenES).
On this project's 2-core CPU the first compile of an MJX ant episode takes about 25 s.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.envs.organism.brax_interop import BraxEnv, episode_return
from jaxevo.genome import RealEncoding
from jaxevo.nets import CTRNN, Additive
from jaxevo.tasks import EvalResult, Task, register

NETS = ("additive", "ctrnn")
# (observation size, action size) of brax's default environments, so that registering
# the tasks needs no brax import; checked against the environment when it is built.
# "fast" is brax's trivial test environment (for cheap smoke tests).
SIZES = {"ant": (27, 8), "halfcheetah": (17, 6), "fast": (2, 1)}


@struct.dataclass
class BraxTaskParams:
    """Sweepable numbers (brax keeps its physics in the environment object)."""

    reward_scale: jax.Array


@functools.cache
def _brax_env(env_name: str, backend: str) -> BraxEnv:
    with jax.ensure_compile_time_eval():  # built eagerly even if first used in a trace
        env = BraxEnv.create(env_name, backend=backend)
    sizes = (env.observation_size, env.action_size)
    if sizes != SIZES[env_name]:
        raise ValueError(
            f"brax {env_name!r} has (observation, action) sizes {sizes}, not "
            f"{SIZES[env_name]}: this brax version differs; update SIZES"
        )
    return env


@dataclasses.dataclass(frozen=True)
class BraxTask(Task):
    """A brax environment, a network spec and an episode length (all static)."""

    env_name: str = "ant"
    backend: str = "mjx"
    net_name: str = "additive"
    n_hidden: int = 0
    steps: int = 1000

    name = "brax"
    description = "brax locomotion"
    strategy = "openes"
    generations = 100
    pop_size = 64
    seeds = 1
    low = -1.0
    high = 1.0
    quick = {"generations": 3, "pop_size": 8, "steps": 50}

    def __post_init__(self) -> None:
        if self.env_name not in SIZES:
            raise ValueError(
                f"unknown brax task env {self.env_name!r}; choose from {sorted(SIZES)}"
            )
        if self.net_name not in NETS:
            raise ValueError(f"unknown net {self.net_name!r}; choose from {list(NETS)}")
        for name, low in (("n_hidden", 0), ("steps", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{self.name}: {name} must be an int >= {low}")

    @property
    def env(self) -> BraxEnv:
        """The wrapped brax environment (built on first use, shared)."""
        return _brax_env(self.env_name, self.backend)

    @property
    def sizes(self) -> tuple[int, int]:
        """(observation size, action size), known without building the environment."""
        return SIZES[self.env_name]

    @functools.cached_property
    def net(self) -> Any:
        """The network spec (actions from its last ``action_size`` neurons / nodes)."""
        n_obs, n_act = self.sizes
        if self.net_name == "additive":
            return Additive(
                n_nodes=n_obs + self.n_hidden + n_act,
                n_inputs=n_obs,
                activation_range=(0, 0),
            )
        return CTRNN(n_neurons=self.n_hidden + n_act, n_inputs=n_obs)

    @property
    def output_idx(self) -> tuple[int, ...]:
        """Neurons / nodes whose outputs are the actions."""
        n_act = self.sizes[1]
        total = self.net.n_nodes if self.net_name == "additive" else self.net.n_neurons
        return tuple(range(total - n_act, total))

    @functools.cached_property
    def encoding(self) -> RealEncoding:
        """Real encoding of the net; the additive input buffers carry no genes."""
        net = self.net
        if self.net_name != "additive":
            return RealEncoding.from_net(net)
        rows = np.arange(net.n_nodes) >= net.n_inputs
        low, high = net.param_ranges()
        evolvable = type(low)(
            w=np.broadcast_to(rows[:, None], (net.n_nodes, net.n_nodes)),
            b=rows,
            activation=np.zeros(net.n_nodes, bool),
        )
        return RealEncoding.from_net(net, evolvable=evolvable)

    @property
    def genome_size(self) -> int:
        return self.encoding.size

    def default_params(self) -> BraxTaskParams:
        _ = self.env  # build the environment outside any trace
        return BraxTaskParams(reward_scale=jnp.float32(1.0))

    def decode(self, genome: jax.Array) -> Any:
        """Genome in [-1, 1] -> net params (linear onto the net's ranges)."""
        enc = self.encoding
        return enc.decode(enc.low + 0.5 * (genome + 1.0) * (enc.high - enc.low))

    def evaluate(self, key, genome, params) -> EvalResult:
        total, n = episode_return(
            key, self.decode(genome), self.env, self.net, self.steps, self.output_idx
        )
        fitness = params.reward_scale * total
        return EvalResult(
            fitness=fitness,
            terms={"episode_return": total, "episode_steps": n},
            network_size=jnp.float32(self.genome_size),
        )


def _task(env_name: str, description: str) -> BraxTask:
    attrs = {
        "name": f"brax-{env_name}",
        "description": description,
        "__module__": __name__,
        "__qualname__": f"Brax{env_name.capitalize()}",
    }
    cls = type(f"Brax{env_name.capitalize()}", (BraxTask,), attrs)
    return dataclasses.dataclass(frozen=True)(cls)(env_name=env_name)


BRAX_ANT = register(_task("ant", "brax ant (MJX backend), any network and strategy"))
BRAX_HALFCHEETAH = register(
    _task("halfcheetah", "brax halfcheetah (MJX backend), any network and strategy")
)
