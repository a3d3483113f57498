"""Every matrix product jaxevo computes is at full float32 precision, on every backend.

On NVIDIA GPUs a float32 product at JAX's default precision runs as TF32 (10-bit
mantissa), so a GPU run would silently compute other dynamics than a CPU run. These tests
trace (``jax.make_jaxpr``, no compilation) every network step, sensor model, world and
swarm step, every registered strategy's ask and tell and the whole generation of every
registered task, MJX organisms included, and find only ``dot_general`` equations whose
precision is HIGHEST for both operands. They run on the CPU, where the jaxpr is the same
as on a GPU.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxevo.envs.world2d as w2
import jaxevo.strategies as S
from jaxevo import nets
from jaxevo.numerics import check_precision, matmul
from tests.strategies.helpers import small, sphere, tell

HIGHEST = jax.lax.Precision.HIGHEST


def _sub_jaxprs(value):
    if isinstance(value, jax.extend.core.ClosedJaxpr):
        yield value.jaxpr
    elif isinstance(value, jax.extend.core.Jaxpr):
        yield value
    elif isinstance(value, tuple | list):
        for item in value:
            yield from _sub_jaxprs(item)


def low_precision_products(closed) -> list[str]:
    """Every floating-point ``dot_general`` of a (closed) jaxpr, nested jaxprs included,
    whose precision is not HIGHEST for both operands, as readable lines."""
    found, stack = [], [closed.jaxpr if hasattr(closed, "jaxpr") else closed]
    while stack:
        jaxpr = stack.pop()
        for eqn in jaxpr.eqns:
            if eqn.primitive.name in ("dot_general", "conv_general_dilated"):
                dtypes = [v.aval.dtype for v in eqn.invars]
                floating = any(jnp.issubdtype(d, jnp.floating) for d in dtypes)
                precision = eqn.params.get("precision")
                full = isinstance(precision, tuple) and all(
                    p == HIGHEST for p in precision
                )
                if floating and not full:
                    shapes = [tuple(v.aval.shape) for v in eqn.invars]
                    where = eqn.source_info.traceback
                    frame = str(where).splitlines()[-1] if where is not None else ""
                    found.append(f"{eqn.primitive.name} {shapes} {precision}: {frame}")
            for value in eqn.params.values():
                stack.extend(_sub_jaxprs(value))
    return found


def assert_full_precision(fn, *args):
    found = low_precision_products(jax.make_jaxpr(fn)(*args))
    assert not found, "products below full float32:\n" + "\n".join(found)


def test_the_checker_sees_a_default_precision_product_even_nested():
    w = jnp.ones((3, 3))

    def bad(x):
        return jax.lax.scan(lambda c, _: (w @ c, None), x, None, length=2)[0]

    def good(x):
        return jax.lax.scan(lambda c, _: (matmul(w, c), None), x, None, length=2)[0]

    assert len(low_precision_products(jax.make_jaxpr(bad)(jnp.ones(3)))) == 1
    assert low_precision_products(jax.make_jaxpr(good)(jnp.ones(3))) == []
    integer = jax.make_jaxpr(lambda a: a @ a)(jnp.ones((2, 2), jnp.int32))
    assert low_precision_products(integer) == []


def test_precision_names_and_the_error_naming_the_fix():
    assert check_precision("highest", "x") == HIGHEST
    assert check_precision("default", "x") == jax.lax.Precision.DEFAULT
    with pytest.raises(ValueError, match="'highest'"):
        check_precision("tf32", "MLP")


NETWORKS = [
    nets.CTRNN(n_neurons=5, n_inputs=3),
    *[
        nets.CTRNN(n_neurons=4, n_inputs=2, variant=v)
        for v in nets.CTRNN_VARIANTS
        if v != "paper"
    ],
    nets.PNN(n_neurons=5, n_inputs=3),
    nets.Izhikevich(n_neurons=4, n_inputs=2),
    nets.Additive(n_nodes=6, n_inputs=2),
    nets.MLP(n_inputs=3, hidden=(8,), n_outputs=2),
]


@pytest.mark.parametrize("net", NETWORKS, ids=lambda n: type(n).__name__)
def test_every_network_step_is_full_precision(net):
    params = net.random_params(jax.random.key(0))
    state = net.init(params, jax.random.key(1))
    assert_full_precision(net.step, params, state, jnp.ones(net.n_inputs))


def test_graph_genomes_decode_and_step_at_full_precision():
    from jaxevo.genome import graph

    spec = graph.GraphSpec(max_nodes=8, n_inputs=2, n_outputs=2)
    genome = spec.dense_random(jax.random.key(0), n_hidden=2, p_connect=0.5)
    for dynamics in graph.DYNAMICS:

        def run(g, x, dynamics=dynamics):
            net, params = graph.to_net(spec, g, dynamics)
            state = net.init(params, jax.random.key(1))
            return net.step(params, state, x)

        assert_full_precision(run, genome, jnp.ones(2))


SENSOR_CONFIGS = [
    w2.WorldConfig(),
    w2.WorldConfig(ir_model="table", light_occlusion=True, camera=True),
    w2.WorldConfig(ir_rays=3, rangefinder=True, bumpers=True, noise="gaussian"),
    w2.WorldConfig(unroll_max=0, camera=True, noise="uniform", noise_mode="additive"),
]


@pytest.mark.parametrize("config", SENSOR_CONFIGS, ids=range(len(SENSOR_CONFIGS)))
def test_every_sensor_model_and_the_world_step_are_full_precision(config):
    params = w2.make_params(w2.foraging_arena())
    key = jax.random.key(0)
    state = w2.reset(key, params, config)
    assert_full_precision(
        lambda s: w2.step(key, s, jnp.array([0.3, -0.2]), params, config), state
    )


@pytest.mark.parametrize("name", S.names())
def test_every_strategy_ask_and_tell_is_full_precision(name):
    if name == "evosax":
        pytest.importorskip("evosax")
    strategy = small(name)
    state = strategy.init(jax.random.key(0), strategy.default_params())

    def generation(state, key):
        genomes, state = strategy.ask(key, state)
        return tell(strategy, state, genomes, sphere(genomes))

    assert_full_precision(generation, state, jax.random.key(1))


def _generation_program(name: str):
    from jaxevo.runner import compiled, sharding
    from jaxevo.runner.config import make_config, resolve

    plan = resolve(make_config(name, quick=True, seeds=1, pop_size=None))
    mesh = sharding.make_mesh(1)
    init = compiled.build_init(plan.task, plan.strategy, mesh)
    states = jax.eval_shape(init, plan.strategy_params, plan.seeds)
    chunk = compiled.build_chunk(plan.task, plan.strategy, mesh, 1, plan.shard_axis)
    return chunk, (states, plan.task_params, plan.seeds, np.int32(0), np.int32(1))


def _task_names():
    from jaxevo.tasks import names

    return names()


# Every organism task steps the same OrganismEnv and every brax task the same BraxEnv:
# their physics is traced once below instead of once per task (10-13 s each on 2 cores).
BODY_TASKS = ("organism", "brax")


@pytest.mark.parametrize(
    "name", [n for n in _task_names() if not n.startswith(BODY_TASKS)]
)
def test_every_task_generation_is_full_precision(name):
    chunk, args = _generation_program(name)
    assert_full_precision(chunk, *args)


def test_mjx_organism_reset_and_step_are_full_precision():
    pytest.importorskip("mujoco.mjx")
    from jaxevo.envs.organism import make

    env, params = make("quadruped")
    key = jax.random.key(0)
    state = env.reset(key, params)
    commands = jnp.zeros(env.n_modules)
    assert_full_precision(
        lambda k: env.step(k, env.reset(k, params), commands, params), key
    )
    assert state.frame == 0


def test_brax_reset_and_step_are_full_precision():
    pytest.importorskip("brax")
    from jaxevo.envs.organism.brax_interop import BraxEnv

    env = BraxEnv.create("ant", backend="mjx")
    key = jax.random.key(0)
    action = jnp.zeros(env.action_size)
    assert_full_precision(lambda k: env.step(k, env.reset(k), action), key)


def test_deterministic_gpu_flag_is_added_once_and_respects_the_user():
    from jaxevo.determinism import DETERMINISTIC_GPU_FLAG, request_deterministic_gpu

    env = {"XLA_FLAGS": "--xla_cpu_max_isa=AVX2"}
    assert request_deterministic_gpu(env)
    assert env["XLA_FLAGS"] == f"--xla_cpu_max_isa=AVX2 {DETERMINISTIC_GPU_FLAG}"
    assert not request_deterministic_gpu(env)
    assert env["XLA_FLAGS"].count("deterministic") == 1
    opted_out = {"JAXEVO_GPU_DETERMINISTIC": "0"}
    assert not request_deterministic_gpu(opted_out) and "XLA_FLAGS" not in opted_out
    own = {"XLA_FLAGS": "--xla_gpu_exclude_nondeterministic_ops=true"}
    assert not request_deterministic_gpu(own)
    empty = {}
    assert (
        request_deterministic_gpu(empty)
        and empty["XLA_FLAGS"] == DETERMINISTIC_GPU_FLAG
    )
