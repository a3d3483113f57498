"""How much a rollout gains from unrolling its time loop (``lax.scan(..., unroll=k)``).

On a GPU a ``lax.scan`` becomes a device loop whose every iteration launches the step's
few small kernels and checks the loop condition; for a 10-neuron network the work of one
step at pop 10,000 (1e5 neuron updates, ~4 MB of traffic) takes less time than that
overhead, so the rollout runs far below the card's limits. Unrolling ``k`` steps into one
iteration lets XLA fuse them and pays the overhead once per ``k`` steps. This benchmark
times, for the CTRNN and Izhikevich populations of ``bench/nets.py`` and the world of
``bench/world2d.py``, the same rollout at several unroll factors (same results: the
unrolled program computes the same steps).

    python bench/scan_unroll.py [--quick] [--json FILE]
"""

from __future__ import annotations

import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jaxevo.envs.world2d as w2  # noqa: E402
from bench import world2d as W  # noqa: E402
from bench.common import Report, Row, arg_parser, finish, time_call  # noqa: E402
from bench.nets import population_rollout  # noqa: E402
from jaxevo import nets  # noqa: E402

STEPS = 100
UNROLLS = (1, 4, 10, 25)


def main(argv=None) -> Report:
    args = arg_parser(__doc__.splitlines()[0]).parse_args(argv)
    report = Report("scan_unroll")
    net_pops = (1000,) if args.quick else (10_000, 100_000)
    world_pops = (1024,) if args.quick else (65_536, 1_048_576)
    inputs = np.random.default_rng(0).uniform(0, 1, (STEPS, 5)).astype(np.float32)
    for name, net in (
        ("ctrnn", nets.CTRNN(n_neurons=10, n_inputs=5)),
        ("izhikevich", nets.Izhikevich(n_neurons=10, n_inputs=5)),
    ):
        for pop in net_pops:
            keys = jax.random.split(jax.random.key(0), pop)
            params = jax.jit(jax.vmap(net.random_params))(keys)
            reference = None
            for unroll in UNROLLS:
                run = population_rollout(net, unroll=unroll)
                out = np.asarray(run(params, keys, inputs)[1])
                reference = out if reference is None else reference
                _, seconds = time_call(lambda r=run, p=params, k=keys: r(p, k, inputs))
                report.add(
                    Row(
                        f"{name} pop={pop} unroll={unroll}",
                        pop * net.n_neurons * STEPS / seconds,
                        unit="neuron-steps/s",
                        note=f"max |out - unroll 1| {np.max(np.abs(out - reference)):.2g}",
                    )
                )
    world = w2.World(W.CONFIG)
    params = w2.make_params(W.bench_arena(), w2.khepera())
    for pop in world_pops:
        ctrnns = W.ctrnn_params(jax.random.key(pop), pop)
        keys = jax.random.split(jax.random.key(pop + 1), pop)
        for unroll in (1, 4, 10):
            run = jax.jit(
                jax.vmap(W.make_rollout(world, unroll=unroll), in_axes=(0, 0, None))
            )
            _, seconds = time_call(
                lambda r=run, k=keys, c=ctrnns: r(k, c, params), repeats=3
            )
            report.add(
                Row(
                    f"world2d pop={pop} unroll={unroll}",
                    pop * W.N_STEPS / seconds,
                    unit="robot-steps/s",
                )
            )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
