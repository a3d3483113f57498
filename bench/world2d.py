"""Robot-steps per second of the 2D world with a CTRNN controller, vs a NumPy loop.

Setup: Khepera, 8 IR (ray model) + 8 ambient light sensors, a 1 m arena of
20 walls (4 box + 16 interior) and 8 cylinders, 2 lights; a 10-neuron CTRNN per robot
(paper 002, eq. 2, dt = 1):

    y <- y + dt / tau * (-y + W @ sigmoid(y - theta) + W_in @ I),   I = [ir, light]

whose neurons 0 and 1 give the wheel commands ``2 * sigmoid(y - theta) - 1``. One
rollout = ``lax.scan`` over 100 control steps of the vmapped (world.step + CTRNN), each
robot with its own CTRNN parameters and start pose, all in one shared arena (one row
also runs a different arena per robot). The peer is the old single-robot way: a Python
loop over robots and steps doing the same step in float64 NumPy (vectorised over
sensors x elements within one robot), timed on a subset and reported per robot-step.

Analytic cost of one robot-step (S = 8 IR rays, W = 20 walls, C = 8 cylinders,
Ls = 8 light sensors, L = 2 lights, N = 10 neurons, I = 16 inputs), counting every
add, multiply, divide, sqrt, transcendental, compare and select as one flop:

    IR ray vs walls      22 S W        ray vs cylinders    18 S C
    nearest + shade       4 S (W + C)  IR curve + frames   26 S
    light               21 Ls L + 16 Ls
    swept collision     115 W + 33 C   kinematics          30
    CTRNN               2 N^2 + 2 N I + 8 N

Bytes: the scan body reads and writes the per-robot state (pose, step, CTRNN y: 16
floats each way) and reads the per-robot CTRNN parameters (N^2 + N I + 2 N floats) from
memory every step; the shared arena stays in cache. Roofline fractions use these counts
(H100 SXM: 67 TFLOP/s fp32 non-tensor, 3.35 TB/s HBM3); intermediates XLA may spill
between fusions are not counted, so the real traffic is higher. CPU peaks: n/a.

Swarm rows (``world2d.Swarm``): the same robots and controllers, K robots per arena
(K = 1, 4, 16, 32) at an equal total number of robots (the population divided into
arenas of K), each robot with its own CTRNN, all stepped together. On top of a single
robot's step each robot pays for the K - 1 others:

    IR rays vs other bodies   (22 + 4) S (K - 1)     (S = 8 rays, as cylinders)
    pair contacts            ~90 (K - 1) per round   (two swept circle entries per pair;
                                                      >= 1 round, 2+ when robots touch)

so a robot-step costs a + b K and an arena-step K (a + b K): the robot-robot sensing
and collisions are O(K^2) per arena, and robot-steps/s at a fixed total falls like
1 / (a + b K) once b K dominates a (a ~ 9.4e3 flop, b ~ 300 flop with one contact
round). LEDs, the camera and comm are off in these rows (each adds O(K) per robot).
K = 1 runs the single-robot code (``Swarm`` runs the ``World`` functions under ``vmap``
over its one robot); the row "pop=N (World, the K=1 peer)" of ``--swarm-only`` is its
peer (K = 1 at 0.96x of it on CPU: bench/RESULTS.md).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import (  # noqa: E402
    Report,
    Row,
    _cpu_count,
    arg_parser,
    cpu_load_note,
    cpu_seconds_per_call,
    finish,
    time_call,
)
from jaxevo.envs import world2d as w2  # noqa: E402

N_NEURONS = 10
N_STEPS = 100
S_IR, N_WALLS, N_CYL, S_LIGHT, N_LIGHTS = 8, 20, 8, 8, 2
N_INPUTS = S_IR + S_LIGHT
QUICK_POPS = (1024, 16384)
SWARM_KS = (1, 4, 16, 32)
SWARM_TOTAL = {True: 4096, False: 16384}  # robots in all, by --quick
FULL_POPS = (1024, 16384, 65536, 262144, 1048576)
PEAKS = {  # device_kind substring -> (fp32 non-tensor FLOP/s, memory B/s)
    "H100": (67e12, 3.35e12),
    "H200": (67e12, 4.8e12),
    "A100": (19.5e12, 2.0e12),
}
CONFIG = w2.WorldConfig(ir=True, light=True, ground=False, camera=False)


def flops_per_step() -> int:
    """Analytic flop count of one robot-step (see module docstring)."""
    s, w, c, ls, lt, n, i = S_IR, N_WALLS, N_CYL, S_LIGHT, N_LIGHTS, N_NEURONS, N_INPUTS
    world = 22 * s * w + 18 * s * c + 4 * s * (w + c) + 26 * s
    world += 21 * ls * lt + 16 * ls + 115 * w + 33 * c + 30
    return world + 2 * n * n + 2 * n * i + 8 * n


def bytes_per_step() -> int:
    """Analytic per-robot memory traffic of one step (see module docstring)."""
    n, i = N_NEURONS, N_INPUTS
    return 4 * (2 * 16 + n * n + n * i + 2 * n)


def bench_arena(seed: int = 0):
    """The benchmark arena: 1 m box, 16 interior walls, 8 cylinders, 2 lights."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0.15, 0.85, (N_WALLS - 4, 2))
    angle = rng.uniform(0, np.pi, N_WALLS - 4)
    half = 0.5 * rng.uniform(0.08, 0.2, N_WALLS - 4)
    d = half[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    walls = (
        w2.box_walls(0.0, 0.0, 1.0, 1.0)
        + np.concatenate([centre - d, centre + d], -1).tolist()
    )
    cylinders = np.concatenate(
        [rng.uniform(0.1, 0.9, (N_CYL, 2)), rng.uniform(0.02, 0.04, (N_CYL, 1))], -1
    )
    return w2.make_arena(
        walls,
        wall_shade=rng.choice([1.0, 0.5, 0.1], N_WALLS),
        cylinders=cylinders.tolist(),
        lights=[[0.2, 0.8], [0.8, 0.2]],
        bounds=(0.0, 0.0, 1.0, 1.0),
        start_region=(0.05, 0.05, 0.95, 0.95),
    )


def ctrnn_params(key, pop: int) -> dict[str, jax.Array]:
    """Random CTRNN parameters in paper 002's ranges, one set per robot."""
    k = jax.random.split(key, 4)
    n, i = N_NEURONS, N_INPUTS
    return {
        "tau": jax.random.uniform(k[0], (pop, n), minval=1.0, maxval=70.0),
        "theta": jax.random.uniform(k[1], (pop, n), minval=-1.0, maxval=1.0),
        "w": jax.random.uniform(k[2], (pop, n, n), minval=-5.0, maxval=5.0),
        "w_in": jax.random.uniform(k[3], (pop, n, i), minval=-5.0, maxval=5.0),
    }


def ctrnn_step(net, y, inputs):
    """Paper 002 eq. 2 with dt = 1; returns the new state and the two wheel commands."""
    a = jax.nn.sigmoid(y - net["theta"])
    y = y + (-y + net["w"] @ a + net["w_in"] @ inputs) / net["tau"]
    out = jax.nn.sigmoid(y[:2] - net["theta"][:2])
    return y, 2.0 * out - 1.0


def make_rollout(world: w2.World, n_steps: int = N_STEPS, unroll: int = 1):
    """One robot's closed-loop rollout -> distance travelled (``unroll`` steps per
    iteration of its time loop)."""

    def one(key, net, params):
        k_reset, k_obs, k_run = jax.random.split(key, 3)
        state = world.reset(k_reset, params)
        obs = world.observe(k_obs, state, params)

        def body(carry, k):
            s, y, inputs, dist = carry
            y, command = ctrnn_step(net, y, inputs)
            s, obs, info = world.step(k, s, command, params)
            return (
                s,
                y,
                jnp.concatenate([obs.ir, obs.light]),
                dist + info.displacement,
            ), None

        init = (state, jnp.zeros(N_NEURONS), jnp.concatenate([obs.ir, obs.light]), 0.0)
        keys = jax.random.split(k_run, n_steps)
        (_, _, _, dist), _ = jax.lax.scan(body, init, keys, unroll=unroll)
        return dist

    return one


# ---------------------------------------------------------------- NumPy peer


def _np_falloff(d, d0, d_max):
    g = (d0 / (d + d0)) ** 2
    g_max = (d0 / (d_max + d0)) ** 2
    return np.clip((g - g_max) / (1 - g_max), 0, 1)


class NumpyWorld:
    """The same robot step for one robot in float64 NumPy (the old single-robot way)."""

    def __init__(self, params: w2.WorldParams):
        to_np = lambda x: np.asarray(x, np.float64)  # noqa: E731
        a, r, s = (
            jax.tree_util.tree_map(to_np, t)
            for t in (params.arena, params.robot, params.sensors)
        )
        self.walls = a.walls[np.asarray(params.arena.wall_mask)]
        self.wall_shade = a.wall_shade[np.asarray(params.arena.wall_mask)]
        self.cyl = a.cylinders[np.asarray(params.arena.cylinder_mask)]
        self.cyl_shade = a.cylinder_shade[np.asarray(params.arena.cylinder_mask)]
        self.lights = a.lights[np.asarray(params.arena.light_mask)]
        self.intensity = a.light_intensity[np.asarray(params.arena.light_mask)]
        self.robot, self.sensors = r, s

    def _frames(self, x, y, h, pos, dirs):
        r = self.robot.radius
        return (
            x + r * np.cos(h + pos),
            y + r * np.sin(h + pos),
            np.cos(h + dirs),
            np.sin(h + dirs),
        )

    def observe(self, x, y, h):
        px, py, ux, uy = self._frames(
            x, y, h, self.robot.ir_positions, self.robot.ir_directions
        )
        a, e = self.walls[:, :2], self.walls[:, 2:] - self.walls[:, :2]
        wx, wy = a[:, 0] - px[:, None], a[:, 1] - py[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = ux[:, None] * e[:, 1] - uy[:, None] * e[:, 0]
            t = (wx * e[:, 1] - wy * e[:, 0]) / den
            s = (wx * uy[:, None] - wy * ux[:, None]) / den
        tw = np.where((t >= 0) & (s >= 0) & (s <= 1), t, np.inf)
        cx, cy = self.cyl[:, 0] - px[:, None], self.cyl[:, 1] - py[:, None]
        b = cx * ux[:, None] + cy * uy[:, None]
        disc = b * b - (cx * cx + cy * cy - self.cyl[:, 2] ** 2)
        tc = b - np.sqrt(np.maximum(disc, 0))
        tc = np.where((disc >= 0) & (tc >= 0), tc, np.inf)
        t_all = np.concatenate([tw, tc], axis=1)
        shade = np.concatenate([self.wall_shade, self.cyl_shade])[np.argmin(t_all, 1)]
        t_min = t_all.min(1)
        ir = np.where(np.isfinite(t_min), shade, 0) * _np_falloff(
            t_min, self.sensors.ir_d0, self.sensors.ir_range
        )
        px, py, ux, uy = self._frames(
            x, y, h, self.robot.light_positions, self.robot.light_directions
        )
        vx, vy = self.lights[:, 0] - px[:, None], self.lights[:, 1] - py[:, None]
        d = np.hypot(vx, vy)
        cos_a = (vx * ux[:, None] + vy * uy[:, None]) / d
        light = np.clip(
            np.sum(
                self.intensity
                * np.maximum(cos_a, 0)
                * _np_falloff(d, self.sensors.light_d0, self.sensors.light_range),
                1,
            ),
            0,
            1,
        )
        return np.concatenate([ir, light])

    def _contact(self, p0, d):
        """First contact fraction of the move, vectorised over walls and cylinders."""
        r = self.robot.radius
        a, e = self.walls[:, :2], self.walls[:, 2:] - self.walls[:, :2]
        length2 = np.sum(e * e, 1)
        n = np.stack([-e[:, 1], e[:, 0]], 1) / np.sqrt(length2)[:, None]
        rel = p0 - a
        s0, sd = np.sum(rel * n, 1), n @ d
        sign = np.where(s0 >= 0, 1.0, -1.0)
        h0, hd = sign * s0, sign * sd
        proj = np.sum(rel * e, 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (h0 - r) / -hd
        along = proj + t * (e @ d)
        side = (hd < 0) & (h0 >= r) & (t <= 1) & (along >= 0) & (along <= length2)
        band = (hd < 0) & (h0 < r) & (proj >= 0) & (proj <= length2)
        t_side = np.where(side, t, np.where(band, 0.0, np.inf))
        centres = np.concatenate([a, a + e, self.cyl[:, :2]])
        radii = np.concatenate([np.full(2 * len(a), r), self.cyl[:, 2] + r])
        w = p0 - centres
        qa, qb, qc = d @ d, w @ d, np.sum(w * w, 1) - radii**2
        disc = qb * qb - qa * qc
        with np.errstate(divide="ignore", invalid="ignore"):
            tq = (-qb - np.sqrt(np.maximum(disc, 0))) / qa
        enter = (qc >= 0) & (qb < 0) & (disc >= 0) & (tq <= 1)
        t_circ = np.where(
            (qc < 0) & (qb < 0), 0.0, np.where(enter, np.maximum(tq, 0), np.inf)
        )
        return min(t_side.min(), t_circ.min())

    def step(self, x, y, h, command):
        rb = self.robot
        vl, vr = np.clip(command, -1, 1) * rb.max_speed
        v, phi = 0.5 * (vl + vr), (vr - vl) / rb.wheel_base * rb.dt
        half = 0.5 * phi
        chord = (
            v * rb.dt * (np.sin(half) / half if abs(half) > 1e-3 else 1 - half**2 / 6)
        )
        d = chord * np.array([np.cos(h + half), np.sin(h + half)])
        t_hit = self._contact(np.array([x, y]), d)
        if t_hit <= 1:
            length = np.linalg.norm(d)
            d = d * max(t_hit - 1e-5 / max(length, 1e-12), 0.0)
        h = np.pi - np.mod(np.pi - (h + phi), 2 * np.pi)
        return x + d[0], y + d[1], h, float(np.linalg.norm(d))


def numpy_rollouts(world_np: NumpyWorld, nets, poses, n_steps: int) -> np.ndarray:
    """Per-robot Python loop; returns the distance each robot travelled."""
    out = []
    for i in range(poses.shape[0]):
        net = {k: np.asarray(v[i], np.float64) for k, v in nets.items()}
        x, y, h = poses[i]
        y_net = np.zeros(N_NEURONS)
        inputs = world_np.observe(x, y, h)
        dist = 0.0
        for _ in range(n_steps):
            a = 1 / (1 + np.exp(-(y_net - net["theta"])))
            y_net = y_net + (-y_net + net["w"] @ a + net["w_in"] @ inputs) / net["tau"]
            command = 2 / (1 + np.exp(-(y_net[:2] - net["theta"][:2]))) - 1
            x, y, h, moved = world_np.step(x, y, h, command)
            dist += moved
            inputs = world_np.observe(x, y, h)
        out.append(dist)
    return np.asarray(out)


def make_swarm_rollout(swarm: w2.Swarm, n_steps: int = N_STEPS):
    """Closed-loop rollouts of A arenas of K robots, each robot with its own CTRNN.

    The world step is vmapped over arenas; the controllers run on the flat (A K)
    robot axis (a CTRNN vmapped over K inside the arena vmap would lower its matvec to
    a dot with two batch dimensions, far slower on CPU). Returns (A, K) distances.
    """
    k = swarm.n_robots
    reset = jax.vmap(swarm.reset, in_axes=(0, None))
    observe = jax.vmap(swarm.observe, in_axes=(0, 0, None))
    step = jax.vmap(swarm.step, in_axes=(0, 0, 0, None))
    net_step = jax.vmap(ctrnn_step)

    def flat_inputs(obs):
        return jnp.concatenate([obs.ir, obs.light], axis=-1).reshape(-1, N_INPUTS)

    def rollout(keys, nets, params):
        n_arenas = keys.shape[0]
        split = jax.vmap(lambda kk: jax.random.split(kk, 3))(keys)
        state = reset(split[:, 0], params)
        obs = observe(split[:, 1], state, params)

        def body(carry, kk):
            s, y, inputs, dist = carry
            y, command = net_step(nets, y, inputs)
            s, obs, info = step(kk, s, command.reshape(n_arenas, k, 2), params)
            return (s, y, flat_inputs(obs), dist + info.displacement), None

        init = (
            state,
            jnp.zeros((n_arenas * k, N_NEURONS)),
            flat_inputs(obs),
            jnp.zeros((n_arenas, k)),
        )
        run_keys = jax.vmap(lambda kk: jax.random.split(kk, n_steps))(split[:, 2])
        (_, _, _, dist), _ = jax.lax.scan(body, init, jnp.swapaxes(run_keys, 0, 1))
        return dist

    return rollout


def swarm_rows(report: Report, params, total: int, repeats: int, on_gpu: bool):
    """Robot-steps/s at K = 1, 4, 16, 32 robots per arena, ``total`` robots in all."""
    base = None
    for k in SWARM_KS:
        n_arenas = total // k
        swarm = w2.Swarm(w2.SwarmConfig(world=CONFIG, n_robots=k))
        sparams = w2.swarm_params(params, k)
        rollout = jax.jit(make_swarm_rollout(swarm))
        nets = ctrnn_params(jax.random.key(k), total)
        keys = jax.random.split(jax.random.key(k + 1), n_arenas)
        _, seconds = time_call(
            lambda r=rollout, kk=keys, n=nets, p=sparams: r(kk, n, p), repeats=repeats
        )
        rate = total * N_STEPS / seconds
        base = rate if base is None else base
        note = (
            f"{n_arenas} arenas x {k} robots, {N_STEPS} steps; {rate / base:.2f}x K=1"
        )
        if not on_gpu:
            cpu_s = cpu_seconds_per_call(
                lambda r=rollout, kk=keys, n=nets, p=sparams: r(kk, n, p)
            )
            note += (
                f"; {_cpu_count() * total * N_STEPS / cpu_s:.3g}/s from process CPU "
                f"time x {_cpu_count()} cores ({cpu_load_note()})"
            )
        _add(
            report,
            Row(
                f"swarm robot-steps/s K={k} robots per arena, {total} robots",
                rate,
                unit="robot-steps/s",
                note=note,
            ),
        )


def _roofline_note(rate: float) -> str:
    """Achieved flop and byte rates and, on a known GPU, their fraction of its peaks."""
    dev = jax.devices()[0]
    kind = getattr(dev, "device_kind", "")
    flops, nbytes = rate * flops_per_step(), rate * bytes_per_step()
    peak = next((v for k, v in PEAKS.items() if k in kind), None)
    if dev.platform == "cpu" or peak is None:
        return f"{flops / 1e9:.1f} GFLOP/s, {nbytes / 1e9:.1f} GB/s; roofline n/a"
    return (
        f"{flops / 1e12:.2f} TFLOP/s = {100 * flops / peak[0]:.1f}% of fp32 peak, "
        f"{nbytes / 1e12:.2f} TB/s = {100 * nbytes / peak[1]:.1f}% of memory BW"
    )


def _add(report: Report, row: Row) -> None:
    report.add(row)
    if row.note:
        print(f"    {row.note}", flush=True)


def main(argv=None) -> Report:
    """Run the benchmark; returns the report (rows printed as they come)."""
    parser = arg_parser(__doc__.splitlines()[0])
    parser.add_argument("--pops", type=int, nargs="+", help="override populations")
    parser.add_argument(
        "--swarm-only", action="store_true", help="only the K-robots-per-arena rows"
    )
    args = parser.parse_args(argv)
    pops = tuple(args.pops) if args.pops else (QUICK_POPS if args.quick else FULL_POPS)
    repeats = 2 if args.quick else 3
    report = Report("world2d")
    on_gpu = jax.devices()[0].platform != "cpu"
    target, target_rate = (
        (">=1e9 (H100, pop>=65536)", 1e9) if on_gpu else (">=2e6 (2 CPU cores)", 2e6)
    )

    world = w2.World(CONFIG)
    params = w2.make_params(bench_arena(), w2.khepera())
    if args.swarm_only:
        total = SWARM_TOTAL[bool(args.quick)]
        rollout = jax.jit(jax.vmap(make_rollout(world), in_axes=(0, 0, None)))
        nets = ctrnn_params(jax.random.key(total), total)
        keys = jax.random.split(jax.random.key(total + 1), total)
        _, seconds = time_call(lambda: rollout(keys, nets, params), repeats=repeats)
        _add(
            report,
            Row(
                f"robot-steps/s pop={total} (World, the K=1 peer)",
                total * N_STEPS / seconds,
                unit="robot-steps/s",
            ),
        )
        swarm_rows(report, params, total, repeats, on_gpu)
        finish(report, args.json)
        return report
    one = make_rollout(world)
    rollout = jax.jit(jax.vmap(one, in_axes=(0, 0, None)))

    # Peer: NumPy loop on a few robots (its rate does not depend on the population).
    n_np, steps_np = (8, 25) if args.quick else (16, 50)
    nets = ctrnn_params(jax.random.key(1), n_np)
    keys = jax.random.split(jax.random.key(2), n_np)
    starts = jax.vmap(lambda k: world.reset(jax.random.split(k, 3)[0], params))(keys)
    poses = np.asarray(starts.pose, np.float64)
    world_np = NumpyWorld(params)
    t0 = time.perf_counter()
    dist_np = numpy_rollouts(world_np, nets, poses, steps_np)
    peer_rate = n_np * steps_np / (time.perf_counter() - t0)
    dist_jax = np.asarray(
        jax.jit(jax.vmap(make_rollout(world, steps_np), in_axes=(0, 0, None)))(
            keys, nets, params
        )
    )
    parity = float(np.max(np.abs(dist_jax - dist_np)))

    _add(
        report,
        Row("flops per robot-step (analytic)", float(flops_per_step()), unit="flop"),
    )
    _add(
        report,
        Row("bytes per robot-step (analytic)", float(bytes_per_step()), unit="B"),
    )
    for pop in pops:
        nets = ctrnn_params(jax.random.key(pop), pop)
        keys = jax.random.split(jax.random.key(pop + 1), pop)
        _, seconds = time_call(
            lambda k=keys, n=nets: rollout(k, n, params), repeats=repeats
        )
        rate = pop * N_STEPS / seconds
        note = _roofline_note(rate)
        if not on_gpu:
            cpu_s = cpu_seconds_per_call(lambda k=keys, n=nets: rollout(k, n, params))
            note += (
                f"; {_cpu_count() * pop * N_STEPS / cpu_s:.3g}/s from process CPU "
                f"time x {_cpu_count()} cores ({cpu_load_note()})"
            )
        gated = pop >= 65536 if on_gpu else True
        _add(
            report,
            Row(
                f"robot-steps/s pop={pop}",
                rate,
                peer_rate,
                "numpy per-robot loop",
                "robot-steps/s",
                target,
                (rate >= target_rate) if gated else None,
                f"{N_STEPS} steps/rollout; {note}",
            ),
        )

    # The same shared-arena rollout in the (rays, elements) layout, for comparison.
    pop = pops[min(2, len(pops) - 1)]
    one_vec = make_rollout(w2.World(dataclasses.replace(CONFIG, unroll_max=0)))
    rollout_vec = jax.jit(jax.vmap(one_vec, in_axes=(0, 0, None)))
    nets = ctrnn_params(jax.random.key(pop), pop)
    keys = jax.random.split(jax.random.key(pop + 1), pop)
    _, seconds = time_call(lambda: rollout_vec(keys, nets, params), repeats=repeats)
    rate = pop * N_STEPS / seconds
    _add(
        report,
        Row(
            f"robot-steps/s pop={pop}, (rays, elements) layout (unroll_max=0)",
            rate,
            peer_rate,
            "numpy per-robot loop",
            "robot-steps/s",
            note=_roofline_note(rate) + "; the default unrolls over the 28 elements",
        ),
    )

    # Each robot in its own arena (arena batched along the population).
    pop = pops[min(1, len(pops) - 1)]
    arenas = jax.vmap(
        lambda k: w2.random_arena(
            k, max_walls=N_WALLS, max_cylinders=N_CYL, max_lights=N_LIGHTS
        )
    )(jax.random.split(jax.random.key(7), pop))
    # Per-robot arenas run faster in the (rays, elements) layout (WorldConfig docs).
    one_vec = make_rollout(w2.World(dataclasses.replace(CONFIG, unroll_max=0)))
    per_arena = jax.jit(
        jax.vmap(lambda k, n, a: one_vec(k, n, params.replace(arena=a)))
    )
    nets = ctrnn_params(jax.random.key(pop), pop)
    keys = jax.random.split(jax.random.key(pop + 1), pop)
    _, seconds = time_call(lambda: per_arena(keys, nets, arenas), repeats=repeats)
    rate = pop * N_STEPS / seconds
    _add(
        report,
        Row(
            f"robot-steps/s pop={pop}, one arena per robot",
            rate,
            peer_rate,
            "numpy per-robot loop",
            "robot-steps/s",
            note=_roofline_note(rate) + " (random arenas up to 20 walls / 8 cylinders; "
            "arena bytes not counted)",
        ),
    )
    _add(
        report,
        Row(
            "numpy peer parity: max |distance jax - numpy|",
            parity,
            unit="m",
            note=f"{n_np} robots x {steps_np} steps, float32 vs float64",
        ),
    )
    swarm_rows(report, params, SWARM_TOTAL[bool(args.quick)], repeats, on_gpu)
    finish(report, args.json)
    return report


if __name__ == "__main__":
    main()
