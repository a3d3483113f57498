"""Neuron-steps per second of the four network dynamics (issue 2, "Benchmark").

Each jaxevo figure times one jitted program: ``vmap`` over a population of
``rollout`` (``lax.scan`` of ``--steps`` steps, 10 neurons, 5 inputs, the same input
sequence for everyone), returning the final states and the time-summed outputs (what
a fitness function consumes). Neuron-steps = population x neurons x steps.

Peers, in the same run and on the same sizes:
- neat-python 2.0.0 on CPU (pure Python, one individual at a time): ``neat.ctrnn``
  for the CTRNN, ``neat.iznn`` for Izhikevich (same scheme as ours), and
  ``neat.nn.RecurrentNetwork`` for the additive net (same discrete-time update). A
  few individuals are timed and the rate (sequential, so independent of the
  population) is reported per neuron-step. neat's CTRNN integrates its own form,
  ``tau dy/dt = -y + f(b + sum w y)``, at equal size and connectivity.
- the PNN has no neat-python counterpart: its peer is a NumPy implementation
  vectorised over the population (float32, CPU), timed at min(pop, 10000).
- with ``--neat-gpu-path DIR`` (a copy of ``neat/gpu`` from neat-python's repository,
  newer than PyPI's 2.0.0) and CuPy installed: neat's CuPy GPU evaluators
  ``evaluate_ctrnn_batch`` / ``evaluate_iznn_batch`` on the same population (their
  call includes host-device copies of parameters, inputs and the output trajectory,
  as in neat's own use). Skipped cleanly when CuPy or the path is missing.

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

try:
    from bench.common import Report, Row, arg_parser, finish, time_call
except ImportError:  # run as a script: python bench/nets.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bench.common import Report, Row, arg_parser, finish, time_call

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


def jaxevo_rate(net, pop: int, inputs: np.ndarray) -> tuple[float, float]:
    """(neuron-steps/s, compile+first-call seconds) of a population rollout."""

    def one(params, key, xs):
        state, outs = nets.rollout(net, params, key, xs)
        return state, outs.sum(axis=0)

    run = jax.jit(jax.vmap(one, in_axes=(0, 0, None)))
    params, keys = population_params(net, pop)
    xs = jnp.asarray(inputs)
    first, seconds = time_call(lambda: run(params, keys, xs))
    return pop * N_NEURONS * len(inputs) / seconds, first


def _numpy_params(net, n: int):
    params, _ = population_params(net, n)
    return jax.tree.map(lambda x: np.asarray(x, np.float64), params)


def _timed(fn, neuron_steps: int) -> float:
    """Best of 3 wall-clock rates of a host-side loop."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return neuron_steps / best


def neat_ctrnn_rate(net, inputs: np.ndarray, n_individuals: int = 3) -> float:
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


def neat_iznn_rate(net, inputs: np.ndarray, n_individuals: int = 3) -> float:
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


def neat_recurrent_rate(net, inputs: np.ndarray, n_individuals: int = 3) -> float:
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


def numpy_pnn_rate(net, pop: int, inputs: np.ndarray) -> float:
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


def main(argv: list[str] | None = None) -> Report:
    """Run the benchmark; ``--quick`` uses populations 1 and 1000 only."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="rollout length")
    parser.add_argument(
        "--neat-gpu-path",
        default=None,
        help="folder holding neat-python's neat/gpu (or its parent) for the CuPy peer",
    )
    args = parser.parse_args(argv)
    pops = (1, 1000) if args.quick else (1, 1000, 100_000)
    report = Report(name="nets")
    gpu_backend, gpu_reason = load_neat_gpu(args.neat_gpu_path)
    has_neat = importlib.util.find_spec("neat") is not None
    for name, net in make_nets().items():
        inputs = bench_inputs(args.steps, input_scale(name))
        peer_name, peer = "", None
        if name in NEAT_CPU and has_neat:
            peer_name, rate_fn = NEAT_CPU[name]
            peer = rate_fn(net, inputs)
        for pop in pops:
            rate, first = jaxevo_rate(net, pop, inputs)
            note = f"compile+first call {first:.2f} s"
            row_peer, row_peer_name = peer, peer_name
            if name == "pnn":
                row_peer_name = "NumPy vectorised over the population (CPU)"
                row_peer = numpy_pnn_rate(net, pop, inputs)
                if pop > 10_000:
                    note += "; NumPy peer timed at pop 10000"
            elif name in NEAT_CPU and not has_neat:
                note += "; neat-python not installed, no peer"
            elif name in NEAT_CPU:
                note += "; neat rate is per individual, sequential (3 timed)"
            figure = f"{name} pop={pop} {N_NEURONS} neurons x {args.steps} steps"
            report.add(Row(figure, rate, row_peer, row_peer_name, UNIT, note=note))
            if name in ("ctrnn", "izhikevich"):
                if gpu_backend is not None:
                    gpu = neat_gpu_rate(gpu_backend, name, net, pop, inputs)
                    report.add(
                        Row(
                            figure + " vs neat/gpu",
                            rate,
                            gpu,
                            "neat-python neat/gpu CuPy (incl. host-device copies)",
                            UNIT,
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
