"""Topology evolution throughput: generations / s, jaxevo ENS3 vs TensorNEAT, same task.

Task: 3-bit parity (TensorNEAT's ``XOR3d``: 8 patterns, fitness = -MSE) with recurrent
networks activated 10 steps per pattern from a reset state (TensorNEAT's
``RecurrentGenome(activate_time=10)`` resets at every call; ours runs the padded masked
additive tanh net of the graph genome, output mapped to [0, 1] by ``(o + 1) / 2``).
One generation = ask -> evaluate the whole population -> tell (selection + structural
and parametric mutation), all in one jitted program; ``GENS`` generations per timed
call (2 with ``--quick``) in a ``lax.scan`` for jaxevo, TensorNEAT's own jitted
``Pipeline.step`` called as many times (its way of running). Warm-up (compile) excluded, block_until_ready.

Sizes: population 1k / 10k x max nodes 32 / 128 (``--quick``: 1k x 32). TensorNEAT's
``max_conns`` is 4 x max_nodes (ours: any of the M^2 links).

TensorNEAT is imported from ``--tensorneat-path DIR`` (a checkout whose ``src/`` holds
the ``tensorneat`` package, or the package's parent); it needs ``sympy`` and
``networkx`` (and its own pins: brax, gymnax, jaxopt, optax, flax, mujoco for other
problems). Without it the peer column is left empty.

    python bench/topology.py --quick --tensorneat-path /tmp/tensorneat
"""

from __future__ import annotations

import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from bench.common import Report, Row, arg_parser, finish, time_call  # noqa: E402
from jaxevo import strategies  # noqa: E402
from jaxevo.genome import (  # noqa: E402
    GraphSpec,
    graph_vector_size,
    output_indices,
    to_additive,
    vector_to_graph,
)
from jaxevo.strategies import structure  # noqa: E402, F401

INPUTS = np.array(
    [[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], np.float32
)
TARGETS = (INPUTS.sum(axis=1) % 2).astype(np.float32)
ACTIVATE = 10
GENS = 5


def xor3d_fitness(spec: GraphSpec, genome: jax.Array) -> jax.Array:
    """-MSE over the 8 patterns, each from a reset state after ACTIVATE steps."""
    net, params = to_additive(spec, vector_to_graph(spec, genome))
    out = int(output_indices(spec, "additive")[0])

    def pattern(x):
        state = net.init(params, jax.random.key(0))

        def body(st, _):
            st, o = net.step(params, st, x)
            return st, None

        state, _ = jax.lax.scan(body, state, None, length=ACTIVATE)
        return 0.5 * (state.o[out] + 1.0)

    pred = jax.vmap(pattern)(jnp.asarray(INPUTS))
    return -jnp.mean((pred - jnp.asarray(TARGETS)) ** 2)


def jaxevo_runner(pop: int, max_nodes: int, gens: int = GENS):
    """(jitted call running GENS generations, initial state) for the ENS3 strategy."""
    spec = GraphSpec(max_nodes=max_nodes, n_inputs=3, n_outputs=1, has_bias=True)
    strategy = strategies.make(
        "ens3",
        pop_size=pop,
        genome_size=graph_vector_size(spec),
        max_nodes=max_nodes,
        n_inputs=3,
        n_outputs=1,
        has_bias=True,
        init_weight=2.0,
    )
    params = strategy.default_params()
    state = strategy.init(jax.random.key(0), params)
    fitness = jax.vmap(lambda g: xor3d_fitness(spec, g))

    def gen(state, key):
        genomes, state = strategy.ask(key, state)
        state, metrics = strategy.tell(state, genomes, fitness(genomes))
        return state, metrics["best"]

    @jax.jit
    def run(state, key):
        return jax.lax.scan(gen, state, jax.random.split(key, gens))

    return run, state


def _import_tensorneat(path: str | None):
    if not path:
        return None
    for candidate in (os.path.join(path, "src"), path):
        if os.path.isdir(os.path.join(candidate, "tensorneat")):
            sys.path.insert(0, candidate)
            break
    try:
        import tensorneat  # noqa: F401
    except Exception as err:  # a missing dependency: report, skip the peer
        print(f"# TensorNEAT not usable from {path!r}: {type(err).__name__}: {err}")
        return None
    return sys.modules["tensorneat"]


def tensorneat_runner(tn, pop: int, max_nodes: int, gens: int = GENS):
    """(call running GENS generations, state) of TensorNEAT's NEAT on XOR3d."""
    from tensorneat.algorithm.neat import NEAT
    from tensorneat.common import ACT
    from tensorneat.genome import RecurrentGenome
    from tensorneat.pipeline import Pipeline
    from tensorneat.problem.func_fit import XOR3d

    algorithm = NEAT(
        pop_size=pop,
        species_size=20,
        survival_threshold=0.01,
        genome=RecurrentGenome(
            num_inputs=3,
            num_outputs=1,
            max_nodes=max_nodes,
            max_conns=4 * max_nodes,
            output_transform=ACT.sigmoid,
            activate_time=ACTIVATE,
        ),
    )
    pipeline = Pipeline(
        algorithm, XOR3d(), generation_limit=10**9, fitness_target=1e9, seed=0
    )
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        state = pipeline.setup()
    step = jax.jit(pipeline.step)

    def run(state, key):
        del key
        best = None
        for _ in range(gens):
            state, _, fitness = step(state)
            best = fitness
        return state, best

    return run, state


def _gens_per_s(run, state, gens: int, quick: bool) -> tuple[float, float]:
    box = {"state": state}
    key = jax.random.key(1)

    def call():
        box["state"], best = run(box["state"], key)
        return best

    repeats, min_time = (2, 0.05) if quick else (3, 0.5)
    first, per_call = time_call(call, repeats=repeats, min_time=min_time)
    return first, gens / per_call


def main(argv=None) -> Report:
    parser = arg_parser(__doc__.split("\n")[0])
    parser.add_argument(
        "--tensorneat-path", default=None, help="TensorNEAT checkout (peer; optional)"
    )
    args = parser.parse_args(argv)
    sizes = (
        [(1000, 32)]
        if args.quick
        else [(1000, 32), (1000, 128), (10000, 32), (10000, 128)]
    )
    tn = _import_tensorneat(args.tensorneat_path)
    gens = 2 if args.quick else GENS
    report = Report(name="topology")
    for pop, nodes in sizes:
        t0 = time.perf_counter()
        run, state = jaxevo_runner(pop, nodes, gens)
        compile_s, ours = _gens_per_s(run, state, gens, args.quick)
        note = f"jaxevo compile+first {compile_s:.1f}s"
        peer = None
        if tn is not None:
            try:
                run_tn, state_tn = tensorneat_runner(tn, pop, nodes, gens)
                compile_tn, peer = _gens_per_s(run_tn, state_tn, gens, args.quick)
                note += f"; TensorNEAT compile+first {compile_tn:.1f}s"
            except Exception as err:  # report the peer's failure, keep our number
                note += f"; TensorNEAT failed: {type(err).__name__}: {err}"[:200]
        report.add(
            Row(
                figure=f"gens/s XOR3d pop {pop} max_nodes {nodes}",
                jaxevo=ours,
                peer=peer,
                peer_name="TensorNEAT NEAT (RecurrentGenome)" if tn is not None else "",
                unit="gen/s",
                target=">= 2x TensorNEAT",
                met=None if peer is None else ours >= 2.0 * peer,
                note=note + f"; wall {time.perf_counter() - t0:.0f}s",
            )
        )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
