"""MJCF generator: a ``Morphology`` and a ``BodyConfig`` -> a MuJoCo XML model string.

Paper: the SNN-CPG organisms thesis, section 4.3 (modules of ~0.1 m with one hinge each,
position -1..1 = -90..+90 degrees, docked rigidly into organisms), experiment D3.

Each module is two box halves (back ``a``, front ``b``) of ``module_mass / 2`` each,
joined by the hinge ``h{i}`` through the module centre and driven by the position servo
``s{i}`` (ctrl in radians, range +-pi/2). Halves that are docked together are rigid, so
they are merged into one MuJoCo body (a *segment*): the bodies of the model are the
segments, its joints the hinges between them. The segment tree of each part is rooted at
its centre (smallest depth): MJX's kinematics scans the tree level by level and XLA's
CPU code for deep chains grows much faster than linearly (a probe here: a vmapped step of
a 10-deep chain took ~300x a 3-deep one), so the generator keeps the tree shallow. A hinge
whose joint lies in the segment of half ``a`` has its axis negated, so ``qpos`` is always
the angle of half ``b`` relative to half ``a`` about the module's axis.

A breakable dock makes the child's side a separate part (its own free joint) held by
a weld equality ``dock{i}`` that ``eq_active`` switches off.

Collisions: box halves touch only the floor (4 contacts each); modules push each other
through one massless sphere per module, centred on the hinge axis (so it does not move
with the hinge), radius ``sphere_ratio * module_size`` (less than half the module
spacing), ``condim=1``, listed as explicit contact pairs (``bumper_pairs``): every pair
of modules except rigidly docked neighbours and modules held rigid in one segment. Docked
neighbours therefore never collide.

Solver settings (a probe on the
development machine): timestep 0.01, Newton with 4 iterations and 6 line-search iterations,
pyramidal cones, dense Jacobian, implicitfast integrator, joint damping 0.05 and armature
0.01. With so few iterations keep the floor friction near 1: at friction 0.3 a 1 Hz wave
already made C MuJoCo inject energy (a module thrown 0.5 m up), at 0.05 it diverged,
while 50 iterations stayed calm; raise ``solver_iterations`` for slippery floors.
"""

from __future__ import annotations

import dataclasses
import math

from jaxevo.envs.organism.morphology import AXES, FRONT, Morphology


@dataclasses.dataclass(frozen=True)
class BodyConfig:
    """Static physics of the modules and the solver (lengths in m, mass in kg, s)."""

    module_size: float = 0.1
    module_mass: float = 0.2
    timestep: float = 0.01
    n_substeps: int = 10
    servo_kp: float = 6.0
    servo_kv: float = 0.3
    max_torque: float = 1.0
    joint_damping: float = 0.05
    armature: float = 0.01
    friction: float = 1.0
    solver_iterations: int = 4
    ls_iterations: int = 6
    integrator: str = "implicitfast"
    self_collision: bool = True
    sphere_ratio: float = 0.45
    weld_timeconst: float = 0.02

    def __post_init__(self) -> None:
        positive = (
            "module_size",
            "module_mass",
            "timestep",
            "servo_kp",
            "max_torque",
            "friction",
            "weld_timeconst",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"BodyConfig.{name} must be > 0.")
        for name in ("n_substeps", "solver_iterations", "ls_iterations"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"BodyConfig.{name} must be an integer >= 1.")
        for name in ("servo_kv", "joint_damping", "armature"):
            if getattr(self, name) < 0:
                raise ValueError(f"BodyConfig.{name} must be >= 0.")
        if self.integrator not in ("implicitfast", "Euler"):
            raise ValueError(
                f"BodyConfig.integrator {self.integrator!r}: choose 'implicitfast' "
                "or 'Euler'."
            )
        if not 0 < self.sphere_ratio < 0.5:
            raise ValueError("BodyConfig.sphere_ratio must be in (0, 0.5).")
        if self.weld_timeconst < 2 * self.timestep:
            raise ValueError(
                "BodyConfig.weld_timeconst must be >= 2 * timestep for a stable weld."
            )


@dataclasses.dataclass(frozen=True)
class Segments:
    """Rigid segments (MuJoCo bodies) of a morphology and the hinges between them.

    Attributes:
      of_half: per module, (segment of half a, segment of half b).
      parent: per segment, its parent segment (-1 for the root of a part).
      hinge: per segment, the module whose hinge joins it to its parent (-1 at a root).
      flipped: per segment, True if its entry hinge lies on the module's half a side.
      part: per segment, the part (index into ``Morphology.part_roots``) it belongs to.
      roots: per part, its root segment.
      depth: per segment, its depth in its part's tree (roots have depth 1).
    """

    of_half: tuple[tuple[int, int], ...]
    parent: tuple[int, ...]
    hinge: tuple[int, ...]
    flipped: tuple[bool, ...]
    part: tuple[int, ...]
    roots: tuple[int, ...]
    depth: tuple[int, ...]

    @property
    def n_segments(self) -> int:
        """Number of segments (MuJoCo bodies besides the world)."""
        return len(self.parent)


def segments(morph: Morphology) -> Segments:
    """Merge docked halves into rigid segments and root each part's tree at its centre."""
    n = morph.n_modules
    # union-find over halves: index 2 * i + side (0 = a, 1 = b)
    link = list(range(2 * n))

    def find(h: int) -> int:
        while link[h] != h:
            link[h] = link[link[h]]
            h = link[h]
        return h

    for i in range(n):
        p = morph.parent[i]
        if p != -1 and not morph.breakable[i]:
            face_half = 2 * p + (1 if morph.face[i] == FRONT else 0)
            link[find(2 * i)] = find(face_half)
    labels: dict[int, int] = {}
    for h in range(2 * n):  # number segments in order of first half
        labels.setdefault(find(h), len(labels))
    of_half = tuple((labels[find(2 * i)], labels[find(2 * i + 1)]) for i in range(n))
    n_seg = len(labels)
    adjacency: list[list[tuple[int, int, bool]]] = [[] for _ in range(n_seg)]
    for i, (sa, sb) in enumerate(of_half):
        adjacency[sa].append((sb, i, False))  # entering b from a: normal sign
        adjacency[sb].append((sa, i, True))  # entering a from b: flipped
    part_of_module = morph.part_of
    seg_part = [-1] * n_seg
    for i, (sa, sb) in enumerate(of_half):
        seg_part[sa] = seg_part[sb] = part_of_module[i]

    def bfs(root: int) -> dict[int, tuple[int, int, bool, int]]:
        tree = {root: (-1, -1, False, 1)}
        frontier = [root]
        while frontier:
            nxt = []
            for s in frontier:
                for t, module, flipped in adjacency[s]:
                    if t not in tree:
                        tree[t] = (s, module, flipped, tree[s][3] + 1)
                        nxt.append(t)
            frontier = nxt
        return tree

    parent, hinge, flipped, depth = (
        [-1] * n_seg,
        [-1] * n_seg,
        [False] * n_seg,
        [0] * n_seg,
    )
    roots = []
    for part in range(len(morph.part_roots)):
        members = [s for s in range(n_seg) if seg_part[s] == part]
        best = min(members, key=lambda s: (max(d for *_, d in bfs(s).values()), s))
        roots.append(best)
        for s, (ps, module, flip, dep) in bfs(best).items():
            parent[s], hinge[s], flipped[s], depth[s] = ps, module, flip, dep
    return Segments(
        of_half=of_half,
        parent=tuple(parent),
        hinge=tuple(hinge),
        flipped=tuple(flipped),
        part=tuple(seg_part),
        roots=tuple(roots),
        depth=tuple(depth),
    )


def rest_positions(morph: Morphology, config: BodyConfig) -> list[tuple[float, float]]:
    """Per module, the (x, y) of its centre at rest; the organism's centre is at 0."""
    cells = morph.grid_cells
    cx = sum(c[0] for c in cells) / len(cells)
    cy = sum(c[1] for c in cells) / len(cells)
    s = config.module_size
    return [((x - cx) * s, (y - cy) * s) for x, y in cells]


def _fmt(*xs: float) -> str:
    return " ".join(f"{0.0 if abs(x) < 1e-12 else x:.10g}" for x in xs)


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _to_frame(
    point: tuple[float, float], origin: tuple[float, float], yaw: float
) -> tuple[float, float]:
    dx, dy = point[0] - origin[0], point[1] - origin[1]
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * dx + s * dy, -s * dx + c * dy)


def bumper_pairs(morph: Morphology) -> list[tuple[int, int]]:
    """Module pairs whose bumper spheres may collide: not rigidly docked, not rigid.

    Rigidly docked neighbours are left out, and so are two modules whose spheres sit in
    one segment (they can never move relative to each other). Neighbours across a
    breakable dock are kept: the weld holds their spheres apart, and once undocked the
    two parts can push each other.
    """
    seg = segments(morph)
    pairs = []
    for i in range(morph.n_modules):
        for j in range(i + 1, morph.n_modules):
            rigid_dock = any(
                morph.parent[a] == b and not morph.breakable[a]
                for a, b in ((i, j), (j, i))
            )
            if not rigid_dock and seg.of_half[i][0] != seg.of_half[j][0]:
                pairs.append((i, j))
    return pairs


def segment_body_name(k: int) -> str:
    """Name of segment ``k``'s MuJoCo body."""
    return f"seg{k}"


def to_mjcf(morph: Morphology, config: BodyConfig | None = None) -> str:
    """The MJCF XML of ``morph`` lying flat on the floor, its centre at the origin."""
    config = BodyConfig() if config is None else config
    seg = segments(morph)
    s = config.module_size
    z = s / 2 + 1e-3
    centre = rest_positions(morph, config)
    yaw = [math.pi / 2 * turns for _, turns in morph.grid_pose]
    half_centre = {}
    for i in range(morph.n_modules):
        for side, sign in ((0, -1.0), (1, 1.0)):
            off = sign * s / 4
            half_centre[(i, side)] = (
                centre[i][0] + off * math.cos(yaw[i]),
                centre[i][1] + off * math.sin(yaw[i]),
            )
    # frame of each segment: the centre of its entry hinge's module, or of the first
    # module with a half in it for a root
    frame = {}
    for k in range(seg.n_segments):
        if seg.hinge[k] >= 0:
            m = seg.hinge[k]
        else:
            m = min(i for i, halves in enumerate(seg.of_half) if k in halves)
        frame[k] = (centre[m], yaw[m])
    children: list[list[int]] = [[] for _ in range(seg.n_segments)]
    for k, p in enumerate(seg.parent):
        if p >= 0:
            children[p].append(k)
    rad = math.pi / 2
    gap = 0.01 * s
    hx, hy = s / 4 - gap / 2, s / 2

    def body(k: int) -> list[str]:
        origin, body_yaw = frame[k]
        p = seg.parent[k]
        if p < 0:
            pos, quat = (*origin, z), _yaw_quat(body_yaw)
        else:
            porigin, pyaw = frame[p]
            pos, quat = (
                (*_to_frame(origin, porigin, pyaw), 0.0),
                _yaw_quat(body_yaw - pyaw),
            )
        lines = [
            f'<body name="{segment_body_name(k)}" pos="{_fmt(*pos)}" quat="{_fmt(*quat)}">'
        ]
        if p < 0:
            lines.append(f'<freejoint name="free{seg.part[k]}"/>')
        else:
            m = seg.hinge[k]
            axis = [(-a if seg.flipped[k] else a) for a in AXES[morph.axis[m]]]
            lines.append(f'<joint name="h{m}" class="hinge" axis="{_fmt(*axis)}"/>')
        for i, halves in enumerate(seg.of_half):
            for side in (0, 1):
                if halves[side] != k:
                    continue
                gx, gy = _to_frame(half_centre[(i, side)], origin, body_yaw)
                gq = _yaw_quat(yaw[i] - body_yaw)
                lines.append(
                    f'<geom name="m{i}{"ab"[side]}_box" class="half" '
                    f'pos="{_fmt(gx, gy, 0.0)}" quat="{_fmt(*gq)}" '
                    f'size="{_fmt(hx, hy, hy)}" mass="{config.module_mass / 2:.6g}"/>'
                )
            if config.self_collision and halves[0] == k:
                gx, gy = _to_frame(centre[i], origin, body_yaw)
                lines.append(
                    f'<geom name="m{i}_sphere" class="bumper" pos="{_fmt(gx, gy, 0.0)}" '
                    f'size="{config.sphere_ratio * s:.6g}"/>'
                )
        for c in children[k]:
            lines += body(c)
        lines.append("</body>")
        return lines

    lines = [
        f'<mujoco model="organism-{morph.name}">',
        '<compiler angle="radian" autolimits="true"/>',
        f'<option timestep="{config.timestep:.6g}" solver="Newton" '
        f'iterations="{config.solver_iterations}" '
        f'ls_iterations="{config.ls_iterations}" cone="pyramidal" jacobian="dense" '
        f'integrator="{config.integrator}"/>',
        "<default>",
        f'<joint damping="{config.joint_damping:.6g}" '
        f'armature="{config.armature:.6g}" range="{_fmt(-rad, rad)}"/>',
        f'<geom friction="{config.friction:.6g} 0.005 0.0001"/>',
        '<default class="half"><geom type="box" contype="0" conaffinity="1" '
        'condim="3"/></default>',
        '<default class="bumper"><geom type="sphere" contype="0" conaffinity="0" '
        'condim="1" mass="0" group="3"/></default>',
        '<default class="hinge"><joint type="hinge"/></default>',
        f'<position kp="{config.servo_kp:.6g}" kv="{config.servo_kv:.6g}" '
        f'ctrlrange="{_fmt(-rad, rad)}" '
        f'forcerange="{_fmt(-config.max_torque, config.max_torque)}"/>',
        "</default>",
        "<worldbody>",
        '<light pos="0 0 3" dir="0 0 -1" directional="true"/>',
        '<geom name="floor" type="plane" size="0 0 0.05" contype="1" '
        'conaffinity="0" condim="3"/>',
    ]
    for r in seg.roots:
        lines += body(r)
    lines.append("</worldbody>")
    pairs = bumper_pairs(morph) if config.self_collision else []
    if pairs:
        lines.append("<contact>")
        for i, j in pairs:
            lines.append(f'<pair geom1="m{i}_sphere" geom2="m{j}_sphere" condim="1"/>')
        lines.append("</contact>")
    if morph.breakable_edges:
        lines.append("<equality>")
        for c in morph.breakable_edges:
            p = morph.parent[c]
            face_seg = seg.of_half[p][1 if morph.face[c] == FRONT else 0]
            lines.append(
                f'<weld name="dock{c}" body1="{segment_body_name(face_seg)}" '
                f'body2="{segment_body_name(seg.of_half[c][0])}" '
                f'solref="{config.weld_timeconst:.6g} 1"/>'
            )
        lines.append("</equality>")
    lines.append("<actuator>")
    for i in range(morph.n_modules):
        lines.append(f'<position name="s{i}" joint="h{i}"/>')
    lines += ["</actuator>", "</mujoco>"]
    return "\n".join(lines)
