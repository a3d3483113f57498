"""Neuron-steps per second of the four network dynamics.

Each jaxevo figure times one jitted program: ``vmap`` over a population of a
``lax.scan`` of ``--steps`` ``net.step`` calls (10 neurons, 5 inputs, the same input
sequence for everyone) that sums the outputs in its carry, as a fitness does, and
returns the final states and the sums. Neuron-steps = population x neurons x steps.
One extra row times ``nets.rollout`` (every step's outputs kept, then summed) for the
CTRNN at pop 1000. Every row's note adds the rate from the process CPU time (the
code's own cost; on a shared, loaded CPU the wall time also measures the neighbours),
the peer's CPU-time rate and the CPU-time ratio, and the FLOP/s of the weight products
alone (2 flops per link) for comparison with the roofline rows: a dense float32
matmul (jax and NumPy) and the jax streaming bandwidth of this device.

Peers, in the same run and on the same sizes:
- neat-python 2.0.0 on CPU (pure Python, one individual at a time): ``neat.ctrnn``
  for the CTRNN, ``neat.iznn`` for Izhikevich (same scheme as ours), and
  ``neat.nn.RecurrentNetwork`` for the additive net (same discrete-time update). A
  few individuals are timed and the rate per neuron-step reported: it is sequential,
  so the same at any population, which makes the comparison at pop 10k-100k fair.
  neat's CTRNN integrates its own form, ``tau dy/dt = -y + f(b + sum w y)``, with the
  same links (15 per neuron) and one Euler step of dt = 1 per ``advance`` call.
- the PNN has no neat-python counterpart: its peer is a NumPy implementation
  vectorised over the population (float32, CPU), timed at min(pop, 10000).
- with ``--neat-gpu-path DIR`` (a copy of ``neat/gpu`` from neat-python's repository,
  newer than PyPI's 2.0.0) and CuPy installed: neat's CuPy GPU evaluators
  ``evaluate_ctrnn_batch`` / ``evaluate_iznn_batch`` on the same population (their
  call includes host-device copies of parameters, inputs and the output trajectory,
  as in neat's own use). Skipped cleanly when CuPy or the path is missing.

Targets on the CTRNN and Izhikevich rows: >= 1000x neat-python's CPU path
and >= 100x its CuPy evaluators. Populations: 1, 1000, 10000 (``--quick``) and
100000 (full run, meant for the GPU).

Neurons: CTRNN / Izhikevich 10 neurons with 5 external inputs; PNN 10 neurons in all
(5 sensory + bias + 4); additive 5 input buffers + 10 computed nodes.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import time
import types
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxevo import nets

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script
from bench.common import (
    Report,
    Row,
    arg_parser,
    cpu_load_note,
    cpu_seconds_per_call,
    finish,
    time_call,
)

N_NEURONS = 10
N_INPUTS = 5
UNIT = "neuron-steps/s"


def make_nets() -> dict[str, nets.Network]:
    """The four benchmarked specs, each with 10 updated neurons."""
    return {
        "ctrnn": nets.CTRNN(N_NEURONS, N_INPUTS),
        "pnn": nets.PNN(N_NEURONS, N_INPUTS),
        "izhikevich": nets.Izhikevich(N_NEURONS, N_INPUTS),
        "additive": nets.Additive(N_INPUTS + N_NEURONS, N_INPUTS),
    }


def bench_inputs(n_steps: int, scale: float) -> np.ndarray:
    """Deterministic input sequence (T, 5) in [0, scale]."""
    rng = np.random.default_rng(0)
    return (scale * rng.uniform(0, 1, (n_steps, N_INPUTS))).astype(np.float32)


def input_scale(name: str) -> float:
    """Izhikevich currents need tens of units to spike; the others take [0, 1]."""
    return 10.0 if name == "izhikevich" else 1.0


def population_params(net, pop: int):
    keys = jax.random.split(jax.random.key(0), pop)
    return jax.jit(jax.vmap(net.random_params))(keys), keys


def population_rollout(net, trajectory: bool = False, unroll: int | None = None):
    """jitted ``(params, keys, xs) -> (final states, time-summed outputs)``, vmapped.

    Default: a ``lax.scan`` of ``net.step`` that sums the outputs in its carry, the
    loop a task's fitness runs, unrolled ``unroll`` steps per iteration (None: as
    ``nets.default_unroll`` says, 10 on a GPU, none on the CPU). ``trajectory=True``: ``nets.rollout``, which returns
    every step's outputs (T, pop, N), summed afterwards.
    """

    def summed(params, key, xs):
        def body(carry, x):
            state, total = carry
            state, out = net.step(params, state, x)
            return (state, total + out), None

        start = (net.init(params, key), jnp.zeros((net.n_neurons,), jnp.float32))
        steps = nets.default_unroll(len(xs)) if unroll is None else unroll
        return jax.lax.scan(body, start, xs, unroll=steps)[0]

    def full(params, key, xs):
        state, outs = nets.rollout(net, params, key, xs)
        return state, outs.sum(axis=0)

    return jax.jit(jax.vmap(full if trajectory else summed, in_axes=(0, 0, None)))


def jaxevo_rate(
    net, pop: int, inputs: np.ndarray, trajectory: bool = False
) -> dict[str, float]:
    """Wall and process-CPU-time neuron-steps/s of a population rollout and its
    compile + first call seconds."""
    run = population_rollout(net, trajectory)
    params, keys = population_params(net, pop)
    xs = jnp.asarray(inputs)
    work = pop * N_NEURONS * len(inputs)
    first, seconds = time_call(lambda: run(params, keys, xs))
    cpu = cpu_seconds_per_call(lambda: run(params, keys, xs))
    return {"rate": work / seconds, "cpu_rate": work / cpu, "first": first}


def matvec_flop(name: str) -> int:
    """Multiply-add flops per neuron-step of the weight products alone (2 per link):
    15 links per neuron (10 recurrent + 5 inputs) for CTRNN, Izhikevich and the
    additive net, 10 for the PNN (plus its 10 Hebbian updates, not counted)."""
    return 2 * (N_NEURONS if name == "pnn" else N_NEURONS + N_INPUTS)


def _numpy_params(net, n: int):
    params, _ = population_params(net, n)
    return jax.tree.map(lambda x: np.asarray(x, np.float64), params)


def _timed(fn, neuron_steps: int) -> tuple[float, float]:
    """Best of 3 (wall-clock, process-CPU-time) rates of a host-side loop."""
    best, best_cpu = math.inf, math.inf
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return neuron_steps / best, neuron_steps / best_cpu


def neat_ctrnn_rate(net, inputs: np.ndarray, n_individuals: int = 3):
    """neat.ctrnn.CTRNN of the same size (10 neurons x 15 links), dt = 1."""
    from neat.activations import sigmoid_activation
    from neat.aggregations import sum_aggregation
    from neat.ctrnn import CTRNN, CTRNNNodeEval

    p = _numpy_params(net, n_individuals)
    in_keys = [-k - 1 for k in range(N_INPUTS)]
    networks = []
    for m in range(n_individuals):
        evals = {}
        for i in range(N_NEURONS):
            links = [(j, float(p.w[m, i, j])) for j in range(N_NEURONS)]
            links += [(in_keys[k], float(p.w_in[m, i, k])) for k in range(N_INPUTS)]
            evals[i] = CTRNNNodeEval(
                float(p.tau[m, i]), sigmoid_activation, sum_aggregation,
                float(p.theta[m, i]), 1.0, links,
            )  # fmt: skip
        networks.append(CTRNN(in_keys, list(range(N_NEURONS)), evals))
    rows = [list(map(float, x)) for x in inputs]

    def run():
        for network in networks:
            network.reset()
            for x in rows:
                network.advance(x, 1.0, 1.0)

    return _timed(run, n_individuals * N_NEURONS * len(inputs))


def neat_iznn_rate(net, inputs: np.ndarray, n_individuals: int = 3):
    """neat.iznn.IZNN of the same size (10 neurons x 15 links), dt = 1 ms."""
    from neat.iznn import IZNN, IZNeuron

    p = _numpy_params(net, n_individuals)
    in_keys = [-k - 1 for k in range(N_INPUTS)]
    networks = []
    for m in range(n_individuals):
        neurons = {}
        for i in range(N_NEURONS):
            links = [(j, float(p.w[m, i, j])) for j in range(N_NEURONS)]
            links += [(in_keys[k], float(p.w_in[m, i, k])) for k in range(N_INPUTS)]
            neurons[i] = IZNeuron(
                0.0, float(p.a[m, i]), float(p.b[m, i]), float(p.c[m, i]),
                float(p.d[m, i]), links,
            )  # fmt: skip
        networks.append(IZNN(neurons, in_keys, list(range(N_NEURONS))))
    rows = [list(map(float, x)) for x in inputs]

    def run():
        for network in networks:
            network.reset()
            for x in rows:
                network.set_inputs(x)
                network.advance(1.0)

    return _timed(run, n_individuals * N_NEURONS * len(inputs))


def neat_recurrent_rate(net, inputs: np.ndarray, n_individuals: int = 3):
    """neat.nn.RecurrentNetwork with 10 tanh nodes over 15 sources (additive net)."""
    from neat.activations import tanh_activation
    from neat.aggregations import sum_aggregation
    from neat.nn import RecurrentNetwork

    p = _numpy_params(net, n_individuals)
    in_keys = [-k - 1 for k in range(N_INPUTS)]
    networks = []
    for m in range(n_individuals):
        evals = []
        for i in range(N_NEURONS):
            row = N_INPUTS + i
            links = [(j, float(p.w[m, row, N_INPUTS + j])) for j in range(N_NEURONS)]
            links += [(in_keys[k], float(p.w[m, row, k])) for k in range(N_INPUTS)]
            evals.append(
                (i, tanh_activation, sum_aggregation, float(p.b[m, row]), 1.0, links)
            )
        networks.append(RecurrentNetwork(in_keys, list(range(N_NEURONS)), evals))
    rows = [list(map(float, x)) for x in inputs]

    def run():
        for network in networks:
            network.reset()
            for x in rows:
                network.activate(x)

    return _timed(run, n_individuals * N_NEURONS * len(inputs))


def numpy_pnn_rate(net, pop: int, inputs: np.ndarray):
    """Population-vectorised NumPy PNN (float32): eq. 3 + the four Hebb rules."""
    pop = min(pop, 10_000)
    p = jax.tree.map(lambda x: np.asarray(x), population_params(net, pop)[0])
    n, n_in = net.n_neurons, net.n_inputs
    sign = np.where(p.sign >= 0, 1.0, -1.0).astype(np.float32)[:, None, :]
    rule = p.rule[:, :, None]
    eta = p.eta[:, :, None].astype(np.float32)
    halve = np.where(np.arange(n) < n_in, 0.5, 1.0).astype(np.float32)
    ext = np.zeros((len(inputs), n), np.float32)
    ext[:, :n_in] = inputs
    w0 = np.random.default_rng(0).uniform(0, 0.1, (pop, n, n)).astype(np.float32)

    def run():
        w = w0.copy()
        a = np.zeros((pop, n), np.float32)
        a[:, n_in] = 1.0
        for x in ext:
            net_in = np.einsum("pij,pj->pi", w * sign, a)
            a = 1.0 / (1.0 + np.exp(-net_in)) + x
            a[:, n_in] = 1.0
            h = a * halve
            pre, post = h[:, None, :], h[:, :, None]
            grow = (1 - w) * pre * post
            f = np.tanh(4 * (1 - np.abs(pre - post)) - 2)
            dw = np.select(
                [rule == 0, rule == 1, rule == 2],
                [grow, w * (pre - 1) * post + grow, w * pre * (post - 1) + grow],
                np.where(f > 0, (1 - w) * f, w * f),
            )
            w = np.clip(w + eta * dw, 0.0, 1.0)

    return _timed(run, pop * N_NEURONS * len(inputs))


def load_neat_gpu(path: str | None):
    """neat-python's ``neat/gpu`` CuPy backend from ``path``, or (None, reason)."""
    if not path:
        return None, "no --neat-gpu-path"
    if importlib.util.find_spec("cupy") is None:
        return None, "cupy not installed"
    root = Path(path)
    if not (root / "_cupy_backend.py").exists():
        root = root / "neat" / "gpu"
    if not (root / "_cupy_backend.py").exists():
        return None, f"no _cupy_backend.py under {path}"
    try:
        if "neat" not in sys.modules:
            try:
                import neat  # noqa: F401
            except ImportError:
                sys.modules["neat"] = types.ModuleType("neat")
                sys.modules["neat"].__path__ = []
        spec = importlib.util.spec_from_file_location(
            "neat.gpu", root / "__init__.py", submodule_search_locations=[str(root)]
        )
        package = importlib.util.module_from_spec(spec)
        sys.modules["neat.gpu"] = package
        spec.loader.exec_module(package)
        spec = importlib.util.spec_from_file_location(
            "neat.gpu._cupy_backend", root / "_cupy_backend.py"
        )
        backend = importlib.util.module_from_spec(spec)
        sys.modules["neat.gpu._cupy_backend"] = backend
        spec.loader.exec_module(backend)
        if not package.gpu_available():
            return None, "no CUDA device visible to CuPy"
    except Exception as err:  # a broken optional peer must not stop the benchmark
        return None, f"neat/gpu import failed: {err}"
    return backend, ""


def _gpu_time(fn) -> float:
    fn()  # warm-up: kernel compilation
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def neat_gpu_rate(backend, name: str, net, pop: int, inputs: np.ndarray) -> float:
    """neat/gpu CuPy evaluator on ``pop`` individuals of our sizes (float32)."""
    p = jax.tree.map(
        lambda x: np.asarray(x, np.float32), population_params(net, pop)[0]
    )
    m = N_INPUTS + N_NEURONS
    weights = np.zeros((pop, m, m), np.float32)
    weights[:, N_INPUTS:, N_INPUTS:] = p.w
    weights[:, N_INPUTS:, :N_INPUTS] = p.w_in

    def slots(values, fill):
        out = np.full((pop, m), fill, np.float32)
        out[:, N_INPUTS:] = values
        return out

    packed = {
        "W": weights,
        "bias": np.zeros((pop, m), np.float32),
        "node_mask": np.ones((pop, m), bool),
        "num_inputs": N_INPUTS,
        "num_outputs": N_NEURONS,
        "max_nodes": m,
    }
    if name == "ctrnn":
        packed |= {
            "bias": slots(-p.theta, 0.0),
            "response": np.ones((pop, m), np.float32),
            "tau": slots(p.tau, 1.0),
            "activation_id": np.zeros((pop, m), np.int32),
        }
        seconds = _gpu_time(lambda: backend.evaluate_ctrnn_batch(packed, inputs, 1.0))
    else:
        packed |= {
            "a": slots(p.a, 0.0),
            "b": slots(p.b, 0.0),
            "c": slots(p.c, -65.0),
            "d": slots(p.d, 0.0),
        }
        seconds = _gpu_time(
            lambda: backend.evaluate_iznn_batch(packed, inputs, 1.0, len(inputs))
        )
    return pop * N_NEURONS * len(inputs) / seconds


NEAT_CPU = {
    "ctrnn": ("neat-python 2.0.0 ctrnn (CPU, Python)", neat_ctrnn_rate),
    "izhikevich": ("neat-python 2.0.0 iznn (CPU, Python)", neat_iznn_rate),
    "additive": (
        "neat-python 2.0.0 nn.RecurrentNetwork (CPU, Python)",
        neat_recurrent_rate,
    ),
}


def roofline(quick: bool) -> list[Row]:
    """Reference ceilings of this device: dense float32 matmul (jax and NumPy) and
    streaming bandwidth (jax ``a * x + b`` over 64 MiB, read + write counted)."""
    n = 1024 if quick else 4096
    rng = np.random.default_rng(0)
    a_np = rng.standard_normal((n, n)).astype(np.float32)
    a = jnp.asarray(a_np)
    matmul = jax.jit(lambda x: x @ x)
    _, seconds = time_call(lambda: matmul(a))
    rows = [
        Row(
            f"roofline: jax float32 matmul {n}^2",
            2 * n**3 / seconds / 1e9,
            unit="GFLOP/s",
        )
    ]
    if jax.devices()[0].platform == "cpu":
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            a_np @ a_np
            best = min(best, time.perf_counter() - t0)
        rows.append(
            Row(
                f"roofline: NumPy float32 matmul {n}^2",
                2 * n**3 / best / 1e9,
                unit="GFLOP/s",
            )
        )
    x = jnp.asarray(rng.standard_normal(16 * 2**20).astype(np.float32))
    axpb = jax.jit(lambda v: 1.5 * v + 0.5)
    _, seconds = time_call(lambda: axpb(x))
    rows.append(
        Row(
            "roofline: jax stream a*x+b, 64 MiB",
            2 * x.nbytes / seconds / 1e9,
            unit="GB/s",
        )
    )
    return rows


TARGETS = {"cpu": (">= 1000x neat CPU", 1000.0), "gpu": (">= 100x neat/gpu", 100.0)}


def main(argv: list[str] | None = None) -> Report:
    """Run the benchmark (``--quick``: populations 1, 1000 and 10000, small roofline)."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="rollout length")
    parser.add_argument(
        "--neat-gpu-path",
        default=None,
        help="folder holding neat-python's neat/gpu (or its parent) for the CuPy peer",
    )
    args = parser.parse_args(argv)
    pops = (1, 1000, 10_000) if args.quick else (1, 1000, 10_000, 100_000)
    report = Report(name="nets")
    gpu_backend, gpu_reason = load_neat_gpu(args.neat_gpu_path)
    has_neat = importlib.util.find_spec("neat") is not None
    for row in roofline(args.quick):
        report.add(row)
    for name, net in make_nets().items():
        inputs = bench_inputs(args.steps, input_scale(name))
        peer_name, peer, peer_cpu = "", None, None
        if name in NEAT_CPU and has_neat:
            peer_name, rate_fn = NEAT_CPU[name]
            peer, peer_cpu = rate_fn(net, inputs)
        for pop in pops:
            measured = jaxevo_rate(net, pop, inputs)
            rate = measured["rate"]
            note = (
                f"compile+first call {measured['first']:.2f} s; process CPU time: "
                f"{measured['cpu_rate']:.3g} neuron-steps/s"
            )
            row_peer, row_peer_name, row_peer_cpu = peer, peer_name, peer_cpu
            target, met = "", None
            if name == "pnn":
                row_peer_name = "NumPy vectorised over the population (CPU)"
                row_peer, row_peer_cpu = numpy_pnn_rate(net, pop, inputs)
                if pop > 10_000:
                    note += "; NumPy peer timed at pop 10000"
            elif name in NEAT_CPU and not has_neat:
                note += "; neat-python not installed, no peer"
            elif name in NEAT_CPU:
                note += (
                    "; neat timed on 3 individuals, one after another: its cost per "
                    "neuron-step does not depend on the population, so the rate "
                    "holds at any pop"
                )
            if row_peer_cpu:
                note += (
                    f"; peer CPU time {row_peer_cpu:.3g}, CPU-time ratio "
                    f"{measured['cpu_rate'] / row_peer_cpu:.3g}x ({cpu_load_note()})"
                )
            note += (
                f"; weight products alone: "
                f"{matvec_flop(name) * measured['cpu_rate'] / 1e9:.3g} GFLOP/s "
                "per CPU-second"
            )
            if name in ("ctrnn", "izhikevich") and row_peer:
                target, bound = TARGETS["cpu"]
                met = rate / row_peer >= bound
            figure = f"{name} pop={pop} {N_NEURONS} neurons x {args.steps} steps"
            report.add(
                Row(figure, rate, row_peer, row_peer_name, UNIT, target, met, note)
            )
            if name == "ctrnn" and pop == 1000:
                full = jaxevo_rate(net, pop, inputs, trajectory=True)
                report.add(
                    Row(
                        figure + " via nets.rollout (every step's outputs kept)",
                        full["rate"],
                        row_peer,
                        row_peer_name,
                        UNIT,
                        note=f"process CPU time: {full['cpu_rate']:.3g} neuron-steps/s",
                    )
                )
            if name in ("ctrnn", "izhikevich"):
                if gpu_backend is not None:
                    gpu = neat_gpu_rate(gpu_backend, name, net, pop, inputs)
                    target, bound = TARGETS["gpu"]
                    report.add(
                        Row(
                            figure + " vs neat/gpu",
                            rate,
                            gpu,
                            "neat-python neat/gpu CuPy (incl. host-device copies)",
                            UNIT,
                            target,
                            rate / gpu >= bound,
                        )
                    )
                elif pop == pops[-1] and args.neat_gpu_path:
                    report.add(
                        Row(
                            figure + " vs neat/gpu",
                            rate,
                            None,
                            "",
                            UNIT,
                            note=gpu_reason,
                        )
                    )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
