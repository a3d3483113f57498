"""Organism-steps per second of the MJX snake: raw ``mjx.step`` vs our env step.

Setup (paper 003 D3): the 5-module snake of ``jaxevo.envs.organism`` (timestep
0.01 s, 10 physics steps per control frame). One call runs ``FRAMES`` control frames for
a batch of B snakes, ``lax.scan`` over frames (and over the 10 substeps inside a frame),
``vmap`` over the batch. On CPU a batch above ``--chunk`` (default 64) is split into
chunks (a probe on this machine saw a plain vmapped ``mjx.step`` deadlock from ~512
organisms per call on CPU): ``--chunk-mode host`` (default) calls the one compiled
chunk function once per chunk, waiting for each, which saves a compilation per batch
size; ``--chunk-mode jit`` runs ``jax.lax.map(...,
batch_size=chunk)`` inside one jit instead. On GPU no chunking by default.

- raw: per frame, write a travelling-wave command into ``ctrl`` and call ``mjx.step``
  10 times: the floor that any wrapper pays.
- env: the same wave through ``OrganismEnv.step`` driven by a trivial closed-loop
  controller (wave + 0.1 x mean neighbour message), which adds the params write-in,
  command sanitising, messages, observation and info.
- peer (the old way): C MuJoCo ``mj_step`` on one thread (``mujoco.rollout``), the same
  model and wave.

Figures are organism physics steps per second (one frame = 10 of them), best of
``ROUNDS`` interleaved rounds of raw and env timings; the overhead is ``raw / env - 1``
at the same batch (target <= 10%).

- per-module evolution: one generation of ``organism-snake`` (``per-module`` GA over
  10-individual module populations, Izhikevich controllers decoded every frame, every
  organism from reset, fitness, tell) vs raw ``mjx.step`` of the same model for the
  same number of physics steps (batch = population); overhead = evo / raw - 1.
- ``--snake-40``: the paper's snake experiment (5 modules, 10 per module, 800 ticks,
  30 generations, online: evaluations follow each other without reset) with 40
  replications in one call (``vmap``), wall time; ``--snake-mode batched`` runs every
  evaluation from reset instead.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import Report, Row, arg_parser, block, finish, time_call  # noqa: E402
from jaxevo.envs.organism import make  # noqa: E402

QUICK_SIZES = (1, 64, 256)
QUICK_EVO = (16, 100)  # (population, ticks per evaluation)
FULL_EVO = (1024, 200)
FULL_SIZES = (1, 1024, 16384)
QUICK_FRAMES = 2
FULL_FRAMES = 10
ROUNDS = 3
HALF_PI = math.pi / 2


def wave_commands(n_frames: int, n_modules: int, dt: float) -> np.ndarray:
    """(n_frames, n_modules) 1 Hz travelling wave, amplitude 0.6 (54 degrees)."""
    t = np.arange(n_frames)[:, None] * dt
    return (0.6 * np.sin(2 * np.pi * t - np.arange(n_modules)[None, :])).astype(
        np.float32
    )


def _batched(fn, batch: int, chunk: int, mode: str):
    """vmap ``fn`` over axis 0, or lax.map in chunks of ``chunk`` (``mode='jit'``)."""
    if chunk and batch > chunk and mode == "jit":
        return lambda *xs: jax.lax.map(lambda x: fn(*x), xs, batch_size=chunk)
    return jax.vmap(fn)


def make_raw(env, commands: jax.Array, batch: int, chunk: int, mode: str):
    """Jitted (B data) -> (B, nq) qpos after the frames, raw mjx.step."""
    model, n_sub = env.model, env.config.n_substeps

    def one(data):
        def frame(d, c):
            d = d.replace(ctrl=c * HALF_PI)
            d, _ = jax.lax.scan(
                lambda d, _: (mjx.step(model, d), None), d, None, length=n_sub
            )
            return d, None

        return jax.lax.scan(frame, data, commands)[0].qpos

    return jax.jit(_batched(one, batch, chunk, mode))


def make_env(env, params, commands: jax.Array, batch: int, chunk: int, mode: str):
    """Jitted (B keys, B states) -> (B, nq) qpos after the frames, env.step."""

    def one(key, state):
        def frame(carry, xs):
            s, msg = carry
            k, c = xs
            command = jnp.clip(c + 0.1 * msg, -1.0, 1.0)  # trivial closed loop
            s, obs, _ = env.step(k, s, command, params)
            return (s, obs.neighbours.mean(axis=1)), None

        keys = jax.random.split(key, commands.shape[0])
        init = (state, jnp.zeros(env.n_modules, jnp.float32))
        return jax.lax.scan(frame, init, (keys, commands))[0][0].data.qpos

    return jax.jit(_batched(one, batch, chunk, mode))


def _host_chunks(fn, args: tuple, batch: int, chunk: int):
    """Call ``fn`` on consecutive slices of ``chunk`` of the batched ``args``."""
    if not chunk or batch <= chunk:
        return lambda: fn(*args)
    slices = [
        jax.tree.map(lambda x, i=i: x[i : i + chunk], args)
        for i in range(0, batch, chunk)
    ]
    return lambda: [block(fn(*a)) for a in slices]  # serial: no two chunks compete


def c_mujoco_rate(env, commands: np.ndarray, min_time: float = 0.5) -> float:
    """Physics steps per second of C MuJoCo on one thread, same model and wave."""
    model = env.mj_model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ctrl = np.repeat(commands * HALF_PI, env.config.n_substeps, axis=0)[None]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    try:
        from mujoco import rollout
    except ImportError:  # older mujoco: a Python loop (slightly pessimistic)
        rollout = None
    best = math.inf
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < min_time:
            if rollout is not None:
                rollout.rollout(model, data, state[None], ctrl)
            else:
                mujoco.mj_setState(model, data, state, spec)
                for c in ctrl[0]:
                    data.ctrl[:] = c
                    mujoco.mj_step(model, data)
            n += ctrl.shape[1]
        best = min(best, (time.perf_counter() - t0) / n)
    return 1.0 / best


def evolution_overhead(report: Report, quick: bool, chunk: int, mode: str) -> None:
    """Per-module evolution generation vs raw mjx.step for the same physics steps."""
    import dataclasses

    from jaxevo import tasks
    from jaxevo_tasks.organism import _batched

    pop, steps = QUICK_EVO if quick else FULL_EVO
    task = dataclasses.replace(tasks.get("organism-snake"), steps=steps)
    strategy = task.make_strategy(pop_size=pop)
    params = task.default_params()
    state = strategy.init(jax.random.key(0), task.strategy_defaults(strategy))
    env = task.env

    def generation():
        return _batched(jax.random.key(1), task, strategy, state, params, 1, False)

    n_frames = steps // 10
    commands = jnp.asarray(wave_commands(n_frames, env.n_modules, env.control_dt))
    data = jax.tree.map(
        lambda x: jnp.broadcast_to(x, (pop, *x.shape)),
        env.reset(jax.random.key(0), params.env).data,
    )
    size = min(pop, chunk) if chunk and mode == "host" else pop
    raw = _host_chunks(make_raw(env, commands, size, chunk, mode), (data,), pop, size)
    first_evo, sec_evo = time_call(generation, repeats=2)
    first_raw, sec_raw = time_call(raw, repeats=2)
    for _ in range(ROUNDS - 1):
        sec_evo = min(sec_evo, time_call(generation, repeats=2)[1])
        sec_raw = min(sec_raw, time_call(raw, repeats=2)[1])
    physics = pop * n_frames * env.config.n_substeps
    overhead = sec_evo / sec_raw - 1.0
    report.add(
        Row(
            figure=f"snake per-module evolution, 1 generation, pop {pop}, {steps} ticks",
            jaxevo=physics / sec_evo,
            peer=physics / sec_raw,
            peer_name="raw mjx.step, same steps",
            unit="organism-steps/s",
            target="overhead <= 10%",
            met=overhead <= 0.10,
            note=(
                f"overhead {100 * overhead:+.1f}%, {sec_evo * 1e3:.0f} ms per "
                f"generation, compile+first {first_evo:.1f} s (raw {first_raw:.1f} s)"
            ),
        )
    )


def snake_40(report: Report, quick: bool, mode: str) -> None:
    """The paper's snake run (30 generations) with 40 replications in one call."""
    import dataclasses

    from jaxevo import tasks
    from jaxevo_tasks.organism import _batched, _online

    task = tasks.get("organism-snake")
    replications, generations = (4, 2) if quick else (40, task.generations)
    if quick:
        task = dataclasses.replace(task, steps=100)
    strategy = task.make_strategy()
    params = task.default_params()
    s_params = task.strategy_defaults(strategy)
    drive = _online if mode == "online" else _batched

    @jax.jit
    def run(keys):
        def one(key):
            k_init, k_run = jax.random.split(key)
            state = strategy.init(k_init, s_params)
            state, records = drive(
                k_run, task, strategy, state, params, generations, False
            )
            return state.best_fitness, records["fitness"]

        return jax.vmap(one)(keys)

    keys = jax.random.split(jax.random.key(0), replications)
    t0 = time.perf_counter()
    block(run.lower(keys).compile())
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    best, fitness = block(run(keys))
    wall = time.perf_counter() - t0
    best = np.asarray(best)
    report.add(
        Row(
            figure=(
                f"snake {mode} evolution: {replications} replications x {generations} "
                f"generations x 10 x {task.steps} ticks"
            ),
            jaxevo=wall,
            unit="s wall",
            note=(
                f"compile {compile_s:.0f} s; best STRAIGHTON mean {best.mean():.3g}, "
                f"max {best.max():.3g}; invalid evaluations "
                f"{int((~np.isfinite(np.asarray(fitness))).sum())}"
            ),
        )
    )


def main(argv: list[str] | None = None) -> Report:
    """Run the organism benchmark; returns the report (also printed)."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument(
        "--sizes", default=None, help="comma-separated batch sizes (overrides defaults)"
    )
    parser.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="chunk size for large batches (default 64 on CPU, 0 = none on GPU)",
    )
    parser.add_argument(
        "--chunk-mode",
        choices=("host", "jit"),
        default="host",
        help="host: one compiled chunk called per chunk; jit: lax.map in one jit",
    )
    parser.add_argument(
        "--snake-40",
        action="store_true",
        help="also run the paper's snake experiment with 40 replications at once",
    )
    parser.add_argument(
        "--snake-mode",
        choices=("online", "batched"),
        default="online",
        help="--snake-40 evaluation mode (online: the paper's, no reset)",
    )
    parser.add_argument(
        "--skip-sweep", action="store_true", help="skip the raw/env batch sweep"
    )
    args = parser.parse_args(argv)
    on_cpu = jax.devices()[0].platform == "cpu"
    chunk = args.chunk if args.chunk is not None else (64 if on_cpu else 0)
    mode = args.chunk_mode
    if args.sizes:
        sizes = tuple(int(s) for s in args.sizes.split(","))
    else:
        sizes = QUICK_SIZES if args.quick else FULL_SIZES
    n_frames = QUICK_FRAMES if args.quick else FULL_FRAMES
    report = Report("organisms")
    env, params = make("snake")
    commands_np = wave_commands(n_frames, env.n_modules, env.control_dt)
    commands = jnp.asarray(commands_np)
    steps_per_call = n_frames * env.config.n_substeps
    state0 = env.reset(jax.random.key(0), params)
    best_env = 0.0
    compiled = {}
    for batch in () if args.skip_sweep else sizes:
        states = jax.tree.map(
            lambda x, b=batch: jnp.broadcast_to(x, (b, *x.shape)), state0
        )
        keys = jax.random.split(jax.random.key(1), batch)
        size = min(batch, chunk) if chunk and mode == "host" else batch
        if size not in compiled:
            compiled[size] = (
                make_raw(env, commands, size, chunk, mode),
                make_env(env, params, commands, size, chunk, mode),
            )
        raw, ours = compiled[size]
        t0 = time.perf_counter()
        run_raw = _host_chunks(raw, (states.data,), batch, size)
        run_env = _host_chunks(ours, (keys, states), batch, size)
        first_raw, sec_raw = time_call(run_raw, repeats=2)
        first_env, sec_env = time_call(run_env, repeats=2)
        for _ in range(ROUNDS - 1):  # interleaved: a busy machine hits both alike
            sec_raw = min(sec_raw, time_call(run_raw, repeats=2)[1])
            sec_env = min(sec_env, time_call(run_env, repeats=2)[1])
        rate_raw = batch * steps_per_call / sec_raw
        rate_env = batch * steps_per_call / sec_env
        best_env = max(best_env, rate_env)
        finite = all(bool(jnp.isfinite(q).all()) for q in jax.tree.leaves(run_env()))
        overhead = rate_raw / rate_env - 1.0
        chunked = ""
        if chunk and batch > chunk:
            how = "host calls" if mode == "host" else "lax.map chunks"
            chunked = f", {batch // chunk} {how} of {chunk}"
        report.add(
            Row(
                figure=f"snake raw mjx.step, batch {batch}",
                jaxevo=rate_raw,
                unit="organism-steps/s",
                note=f"compile+first {first_raw:.1f} s{chunked}",
            )
        )
        report.add(
            Row(
                figure=f"snake env.step + trivial controller, batch {batch}",
                jaxevo=rate_env,
                peer=rate_raw,
                peer_name="raw mjx.step",
                unit="organism-steps/s",
                target="overhead <= 10%",
                met=overhead <= 0.10,
                note=(
                    f"overhead {100 * overhead:+.1f}%, compile+first {first_env:.1f} s"
                    f"{chunked}, finite={finite}, wall {time.perf_counter() - t0:.0f} s"
                ),
            )
        )
    evolution_overhead(report, args.quick, chunk, mode)
    if args.snake_40:
        snake_40(report, args.quick, args.snake_mode)
    if best_env:
        c_rate = c_mujoco_rate(env, commands_np)
        report.add(
            Row(
                figure="snake env.step best batch vs C MuJoCo mj_step (1 thread)",
                jaxevo=best_env,
                peer=c_rate,
                peer_name="C MuJoCo mj_step, 1 thread",
                unit="organism-steps/s",
                note=f"mujoco {mujoco.__version__}, float64",
            )
        )
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
