"""MJX organism environment: reset / step / undock of a docked modular robot.

Paper: the SNN-CPG organisms thesis, sections 3.3.2 (Algorithm 3.5, the locomotion
controller: commands decoded every 10 ticks, sent to the docked neighbours) and 4.3
(snake, quadruped, random and disrupted organisms), experiment D3.

One ``step`` is one control frame: the commands (one per module, -1..1 = -90..+90
degrees) are held for ``n_substeps`` physics steps of ``timestep`` (defaults 10 x 0.01 s:
a 10 Hz control rate, the paper's "decoded every 10 ticks" with one tick per physics
step). Each module observes its own hinge angle (in command units, angle / 90 degrees),
the commands its docked neighbours sent in the previous frame per face (0 where the face
is free or the dock is open: messages pass only between docked neighbours, one control
frame late, as in the paper) and the organism's centre of mass (x, y) for fitness.

Undocking: a breakable edge is a weld equality constraint between two free parts;
``undock`` switches it off through ``data.eq_active`` so that shapes stay static and the
step stays vmappable. The centre of mass reported after a frame is the one MJX computed
at the start of the frame's last physics step (one substep, 0.01 s, behind ``qpos``).

Never call MJX outside ``jit`` (an eager ``mjx.forward`` takes tens of seconds on CPU):
the initial state is built with C MuJoCo (``mj_forward`` + ``mjx.put_data``), and
``reset``, ``step``, ``rollout``, ``observe`` and ``undock`` are jitted methods (the
environment is hashed by identity). On CPU, vmap at most a few hundred organisms per
call (a probe saw a vmapped ``mjx.step`` deadlock from ~512): chunk larger batches with
``jax.lax.map(..., batch_size=128)``. Compile once per morphology and batch over
controllers: an MJX compile takes 10-30 s on CPU.

MJX's physics is traced inside ``jaxevo.numerics.full_precision()``, so its matrix
products are full float32 on a GPU too (JAX's default there is TF32, which moves contact
solutions and positions by about 1e-3 relative per step).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from jaxevo.envs.organism.mjcf import BodyConfig, segment_body_name, segments, to_mjcf
from jaxevo.envs.organism.morphology import (
    N_FACES,
    Morphology,
    disrupted,
    quadruped,
    random_organism,
    random_tree,
    snake,
)
from jaxevo.numerics import full_precision, matmul
from jaxevo.types import PRNGKey

HALF_PI = math.pi / 2


@struct.dataclass
class OrganismParams:
    """Numbers a sweep may vary (vmappable); defaults come from the ``BodyConfig``.

    Attributes:
      friction: sliding friction of every module-floor contact (keep it near 1 with
        the default 4 solver iterations; see ``jaxevo.envs.organism.mjcf``).
      servo_kp: position servo gain (N m / rad).
      servo_kv: position servo damping (N m s / rad).
      hinge_noise: std of the initial hinge angles at reset (command units).
      yaw_noise: std of the organism's initial heading at reset (radians).
      command_noise: std of Gaussian noise added to the actuated commands.
    """

    friction: jax.Array
    servo_kp: jax.Array
    servo_kv: jax.Array
    hinge_noise: jax.Array
    yaw_noise: jax.Array
    command_noise: jax.Array


@struct.dataclass
class OrganismState:
    """Environment state: the MJX data, the last frame's commands, the frame count."""

    data: mjx.Data
    commands: jax.Array  # (n_modules,) commands of the last frame, sent to neighbours
    frame: jax.Array  # int32 control frames since reset


@struct.dataclass
class OrganismObs:
    """What the modules sense after a frame.

    Attributes:
      hinge: (n_modules,) own hinge angle / (pi / 2).
      neighbours: (n_modules, 4) last commands of the docked neighbour at each face
        (front, back, left, right), 0 where free or undocked.
      docked: (n_modules, 4) 1.0 where a neighbour is docked at the face, else 0.0.
      com_xy: (2,) the organism's centre of mass in the plane (for fitness).
    """

    hinge: jax.Array
    neighbours: jax.Array
    docked: jax.Array
    com_xy: jax.Array


def _yaw_quat(yaw: jax.Array) -> jax.Array:
    return jnp.stack(
        [jnp.cos(yaw / 2), jnp.zeros_like(yaw), jnp.zeros_like(yaw), jnp.sin(yaw / 2)]
    )


def _quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return jnp.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


@dataclasses.dataclass(frozen=True, eq=False)
class OrganismEnv:
    """A compiled organism: morphology, C and MJX models, initial data, index tables.

    Build with ``OrganismEnv.build(morphology, config)`` or ``make(name)``. Hashed by
    identity, so its jitted methods treat it as static.
    """

    morphology: Morphology
    config: BodyConfig
    xml: str
    mj_model: Any  # mujoco.MjModel, for C MuJoCo peers and rendering
    model: mjx.Model
    data0: mjx.Data
    hinge_qpos: np.ndarray  # (n_modules,) qpos address of each hinge
    hinge_dof: np.ndarray  # (n_modules,) dof address of each hinge
    free_qpos: np.ndarray  # (n_parts,) qpos address of each part's free joint
    body_weight: np.ndarray  # (n_bodies,) mass fraction of the organism per body
    part_weight: np.ndarray  # (n_parts, n_bodies) mass fraction within each part
    module_weight: np.ndarray  # (n_modules, n_geoms) mean over each module's halves
    neighbour_index: np.ndarray  # (n_modules, 4) neighbour per face, n_modules if free
    neighbour_weld: np.ndarray  # (n_modules, 4) weld index across the face, -1 if rigid
    geom_module: np.ndarray  # (n_geoms,) module index of each geom, -1 for the floor

    @classmethod
    def build(
        cls, morphology: Morphology, config: BodyConfig | None = None
    ) -> OrganismEnv:
        """Write the MJCF, compile it with MuJoCo and put it on the default device."""
        config = BodyConfig() if config is None else config
        xml = to_mjcf(morphology, config)
        mj_model = mujoco.MjModel.from_xml_string(xml)
        mj_data = mujoco.MjData(mj_model)
        mujoco.mj_forward(mj_model, mj_data)
        model = mjx.put_model(mj_model)
        data0 = mjx.put_data(mj_model, mj_data)

        def jid(name: str) -> int:
            return mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)

        def bid(name: str) -> int:
            return mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, name)

        n = morphology.n_modules
        hinges = [jid(f"h{i}") for i in range(n)]
        hinge_qpos = np.asarray(mj_model.jnt_qposadr[hinges], dtype=np.int32)
        hinge_dof = np.asarray(mj_model.jnt_dofadr[hinges], dtype=np.int32)
        seg = segments(morphology)
        free_qpos = np.asarray(
            [mj_model.jnt_qposadr[jid(f"free{p}")] for p in range(len(seg.roots))],
            dtype=np.int32,
        )
        mass = np.asarray(mj_model.body_mass, dtype=np.float64)
        body_part = np.full(mj_model.nbody, -1, dtype=np.int32)
        for k in range(seg.n_segments):
            body_part[bid(segment_body_name(k))] = seg.part[k]
        body_weight = mass * (body_part >= 0)
        body_weight = body_weight / body_weight.sum()
        part_weight = np.stack(
            [
                mass * (body_part == p) / (mass * (body_part == p)).sum()
                for p in range(len(seg.roots))
            ]
        )
        table = morphology.neighbours
        weld_of = {c: k for k, c in enumerate(morphology.breakable_edges)}
        neighbour_weld = np.full((n, N_FACES), -1, dtype=np.int32)
        for i in range(n):
            for f in range(N_FACES):
                j = table[i, f]
                if j >= 0:
                    child = i if morphology.parent[i] == j else j
                    neighbour_weld[i, f] = weld_of.get(child, -1)
        neighbour_index = np.where(table >= 0, table, n).astype(np.int32)
        geom_module = np.full(mj_model.ngeom, -1, dtype=np.int32)
        module_weight = np.zeros((n, mj_model.ngeom), dtype=np.float32)
        for g in range(mj_model.ngeom):
            name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, g)
            if name and name.startswith("m"):
                geom_module[g] = int(name[1:].split("_")[0].rstrip("ab"))
                if name.endswith("_box"):  # the two halves; their mean is the hinge
                    module_weight[geom_module[g], g] = 0.5
        return cls(
            morphology=morphology,
            config=config,
            xml=xml,
            mj_model=mj_model,
            model=model,
            data0=data0,
            hinge_qpos=hinge_qpos,
            hinge_dof=hinge_dof,
            free_qpos=free_qpos,
            body_weight=body_weight.astype(np.float32),
            part_weight=part_weight.astype(np.float32),
            module_weight=module_weight,
            neighbour_index=neighbour_index,
            neighbour_weld=neighbour_weld,
            geom_module=geom_module,
        )

    @property
    def n_modules(self) -> int:
        """Number of modules (= commands per step)."""
        return self.morphology.n_modules

    @property
    def n_parts(self) -> int:
        """Number of parts the organism falls into when undocked (1 if unbreakable)."""
        return len(self.morphology.part_roots)

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per control frame."""
        return self.config.timestep * self.config.n_substeps

    def default_params(self) -> OrganismParams:
        """Params with the ``BodyConfig`` values and no noise."""
        c = self.config
        f32 = functools.partial(jnp.asarray, dtype=jnp.float32)
        return OrganismParams(
            friction=f32(c.friction),
            servo_kp=f32(c.servo_kp),
            servo_kv=f32(c.servo_kv),
            hinge_noise=f32(0.0),
            yaw_noise=f32(0.0),
            command_noise=f32(0.0),
        )

    def physics_model(self, params: OrganismParams) -> mjx.Model:
        """The MJX model with the params' friction and servo gains written in."""
        m = self.model
        friction = m.geom_friction.at[:, 0].set(params.friction)
        gain = m.actuator_gainprm.at[:, 0].set(params.servo_kp)
        bias = m.actuator_biasprm.at[:, 1].set(-params.servo_kp)
        bias = bias.at[:, 2].set(-params.servo_kv)
        return m.replace(
            geom_friction=friction, actuator_gainprm=gain, actuator_biasprm=bias
        )

    @functools.partial(jax.jit, static_argnums=0)
    def reset(self, key: PRNGKey, params: OrganismParams) -> OrganismState:
        """The organism lying flat, centred at the origin, hinges near 0, docked.

        ``params.hinge_noise`` perturbs the hinge angles, ``params.yaw_noise`` turns the
        whole organism about the vertical through the origin.
        """
        k_hinge, k_yaw = jax.random.split(key)
        d0 = self.data0
        qpos = d0.qpos
        noise = params.hinge_noise * jax.random.normal(k_hinge, (self.n_modules,))
        qpos = qpos.at[self.hinge_qpos].add(jnp.clip(noise, -1.0, 1.0) * HALF_PI)
        yaw = params.yaw_noise * jax.random.normal(k_yaw, ())
        c, s = jnp.cos(yaw), jnp.sin(yaw)
        q_yaw = _yaw_quat(yaw)
        for adr in self.free_qpos:
            x, y = qpos[adr], qpos[adr + 1]
            qpos = qpos.at[adr].set(c * x - s * y).at[adr + 1].set(s * x + c * y)
            qpos = qpos.at[adr + 3 : adr + 7].set(
                _quat_mul(q_yaw, qpos[adr + 3 : adr + 7])
            )
        data = d0.replace(
            qpos=qpos,
            qvel=jnp.zeros_like(d0.qvel),
            ctrl=jnp.zeros_like(d0.ctrl),
            qacc_warmstart=jnp.zeros_like(d0.qacc_warmstart),
        )
        with full_precision():
            data = mjx.kinematics(self.model, data)
        return OrganismState(
            data=data,
            commands=jnp.zeros(self.n_modules, jnp.float32),
            frame=jnp.zeros((), jnp.int32),
        )

    @functools.partial(jax.jit, static_argnums=0)
    def step(
        self,
        key: PRNGKey,
        state: OrganismState,
        commands: jax.Array,
        params: OrganismParams,
    ) -> tuple[OrganismState, OrganismObs, dict[str, jax.Array]]:
        """One control frame: hold ``commands`` (n_modules,) for ``n_substeps`` steps.

        Non-finite commands count as 0; commands are clipped to [-1, 1] before the
        actuation noise (``params.command_noise``) and clipped again after it. The
        neighbours receive the clean commands.

        Returns:
          (state, obs, info) with info ``com_xy`` (2,), ``part_com_xy`` (n_parts, 2),
          ``undocked`` (bool: some dock is open) and ``finite`` (bool: qpos and qvel
          are finite).
        """
        if commands.shape != (self.n_modules,):
            raise ValueError(
                f"commands must have shape ({self.n_modules},), got {commands.shape}."
            )
        commands = jnp.asarray(commands, jnp.float32)
        clean = jnp.clip(jnp.where(jnp.isfinite(commands), commands, 0.0), -1.0, 1.0)
        noise = params.command_noise * jax.random.normal(key, clean.shape)
        actuated = jnp.clip(clean + noise, -1.0, 1.0)
        model = self.physics_model(params)
        data = state.data.replace(ctrl=actuated * HALF_PI)

        def substep(d: mjx.Data, _: None) -> tuple[mjx.Data, None]:
            with full_precision():
                return mjx.step(model, d), None

        data, _ = jax.lax.scan(substep, data, None, length=self.config.n_substeps)
        state = OrganismState(data=data, commands=clean, frame=state.frame + 1)
        return state, self.observe(state), self.info(state)

    @functools.partial(jax.jit, static_argnums=0)
    def observe(self, state: OrganismState) -> OrganismObs:
        """The modules' observation of ``state`` (see ``OrganismObs``)."""
        data = state.data
        padded = jnp.concatenate([state.commands, jnp.zeros((1,), jnp.float32)])
        docked = jnp.asarray(self.neighbour_index < self.n_modules, jnp.float32)
        if self.morphology.breakable_edges:
            active = jnp.concatenate(
                [data.eq_active.astype(bool), jnp.ones((1,), bool)]
            )
            docked = docked * active[self.neighbour_weld]
        return OrganismObs(
            hinge=data.qpos[self.hinge_qpos] / HALF_PI,
            neighbours=padded[self.neighbour_index] * docked,
            docked=docked,
            com_xy=self.com_xy(state),
        )

    def com_xy(self, state: OrganismState) -> jax.Array:
        """(2,) centre of mass of the whole organism in the plane."""
        return matmul(jnp.asarray(self.body_weight), state.data.xipos[:, :2])

    def part_com_xy(self, state: OrganismState) -> jax.Array:
        """(n_parts, 2) centre of mass of each part (parts as listed in part_roots)."""
        return matmul(jnp.asarray(self.part_weight), state.data.xipos[:, :2])

    def module_xy(self, state: OrganismState) -> jax.Array:
        """(n_modules, 2) position of each module in the plane (its hinge: the mean
        of its two halves' centres)."""
        return matmul(jnp.asarray(self.module_weight), state.data.geom_xpos[:, :2])

    def info(self, state: OrganismState) -> dict[str, jax.Array]:
        """Logged quantities: com_xy, part_com_xy, module_xy, undocked, finite."""
        data = state.data
        if self.morphology.breakable_edges:
            undocked = ~jnp.all(data.eq_active.astype(bool))
        else:
            undocked = jnp.zeros((), bool)
        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        return {
            "com_xy": self.com_xy(state),
            "part_com_xy": self.part_com_xy(state),
            "module_xy": self.module_xy(state),
            "undocked": undocked,
            "finite": finite,
        }

    @functools.partial(jax.jit, static_argnums=(0, 5))
    def rollout(
        self,
        key: PRNGKey,
        state: OrganismState,
        commands: jax.Array,
        params: OrganismParams,
        record: Callable[[OrganismState, OrganismObs, dict], Any] | None = None,
    ) -> tuple[OrganismState, Any]:
        """Open-loop rollout: ``lax.scan`` of ``step`` over ``commands`` (T, n_modules).

        Args:
          key: split into one key per frame.
          state: start state (e.g. from ``reset``).
          commands: (T, n_modules) command per frame.
          params: environment params.
          record: static ``f(state, obs, info) -> pytree`` stored per frame; default
            ``(obs, info)``.

        Returns:
          (final state, records stacked over the T frames).
        """
        if commands.ndim != 2 or commands.shape[1] != self.n_modules:
            raise ValueError(
                f"commands must have shape (T, {self.n_modules}), got {commands.shape}."
            )
        record = _record_obs_info if record is None else record
        keys = jax.random.split(key, commands.shape[0])

        def frame(s: OrganismState, xs: tuple[jax.Array, jax.Array]) -> tuple:
            k, c = xs
            s, obs, info = self.step(k, s, c, params)
            return s, record(s, obs, info)

        return jax.lax.scan(frame, state, (keys, commands))

    @functools.partial(jax.jit, static_argnums=0)
    def undock(self, state: OrganismState) -> OrganismState:
        """Open every breakable dock (weld off): the parts move on independently."""
        if not self.morphology.breakable_edges:
            raise ValueError(
                f"organism {self.morphology.name!r} has no breakable edge to undock; "
                "use make('disrupted') or a Morphology with breakable=True."
            )
        data = state.data
        return state.replace(
            data=data.replace(eq_active=jnp.zeros_like(data.eq_active))
        )


def _record_obs_info(
    state: OrganismState, obs: OrganismObs, info: dict[str, jax.Array]
) -> tuple[OrganismObs, dict[str, jax.Array]]:
    del state
    return obs, info


def preset_morphology(name: str, seed: int = 0) -> Morphology:
    """The morphology of a preset of ``ORGANISMS`` (``seed``: the random tree's)."""
    if name == "snake":
        return snake()
    if name == "quadruped":
        return quadruped()
    if name == "random":
        return random_organism()
    if name == "random-tree":
        with jax.ensure_compile_time_eval():  # concrete key even inside a trace
            return random_tree(jax.random.key(seed))
    if name == "disrupted":
        return disrupted()
    raise ValueError(f"unknown organism {name!r}; choose from {list(ORGANISMS)}.")


ORGANISMS = ("snake", "quadruped", "random", "random-tree", "disrupted")


def make(
    name: str, *, seed: int = 0, **overrides: Any
) -> tuple[OrganismEnv, OrganismParams]:
    """A preset organism and its default params.

    Args:
      name: one of ``ORGANISMS``: snake (5), quadruped (7), random (7, the thesis'
        table 4.9), random-tree (7, a random tree from ``seed``), disrupted (5,
        undocks into 3 + 2).
      seed: seed of the random tree (ignored by the other presets).
      **overrides: ``BodyConfig`` fields (e.g. ``n_substeps=5``, ``friction=0.8``).
    """
    if name not in ORGANISMS:
        raise ValueError(f"unknown organism {name!r}; choose from {list(ORGANISMS)}.")
    fields = {f.name for f in dataclasses.fields(BodyConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(
            f"unknown BodyConfig field(s) {unknown}; valid: {sorted(fields)}."
        )
    env = OrganismEnv.build(preset_morphology(name, seed), BodyConfig(**overrides))
    return env, env.default_params()
