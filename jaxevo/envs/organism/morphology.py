"""Morphologies of modular robot organisms: a tree of docked cube modules.

Paper: the SNN-CPG organisms thesis, section 4.3 (snake, table 4.3; quadruped, table 4.6;
random organism; disrupted organism, section 4.3.6), experiment D3.

A module is a cube of edge ~0.1 m split into two halves joined by one hinge through its
centre, like the Karlsruhe robots of the paper: the *back* half (``a``) carries the back
and side docking faces, the *front* half (``b``) the front face. Faces, in the module's
own frame (x forward, y left, z up):

    0 front (+x, on half b), 1 back (-x), 2 left (+y), 3 right (-y)  (1-3 on half a)

A child module always docks with its back face (1) onto a face of its parent, so its own
x axis points away from the parent. The hinge axis is given in the module's frame:
``pitch`` (y: bends up/down when lying flat), ``yaw`` (z: bends sideways) or ``roll``
(x: twists). At rest (hinges at 0) every organism lies flat on the floor and every module
occupies one cell of a square grid; two modules may not share a cell.

An edge to the parent may be ``breakable``: that child then heads a *part* that is a
separate free body held to its parent by a weld constraint that ``undock`` switches off.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import numpy as np

FACES = ("front", "back", "left", "right")
FRONT, BACK, LEFT, RIGHT = 0, 1, 2, 3
N_FACES = len(FACES)
AXES = {"pitch": (0.0, 1.0, 0.0), "yaw": (0.0, 0.0, 1.0), "roll": (1.0, 0.0, 0.0)}

# Unit step in the parent's frame and quarter turns of the child for each face.
_FACE_STEP = {FRONT: (1, 0), BACK: (-1, 0), LEFT: (0, 1), RIGHT: (0, -1)}
_FACE_TURNS = {FRONT: 0, BACK: 2, LEFT: 1, RIGHT: 3}


def _rotate(step: tuple[int, int], quarter_turns: int) -> tuple[int, int]:
    x, y = step
    for _ in range(quarter_turns % 4):
        x, y = -y, x
    return x, y


@dataclasses.dataclass(frozen=True)
class Morphology:
    """A tree of modules; static (hashable), built on the host.

    Attributes:
      name: label used in the MJCF model name.
      parent: per module, the index of its parent module (-1 for the one root).
      face: per module, the face of the parent it docks onto (-1 for the root).
      axis: per module, the hinge axis name, one of ``AXES``.
      breakable: per module, True if the edge to its parent can undock.
    """

    name: str
    parent: tuple[int, ...]
    face: tuple[int, ...]
    axis: tuple[str, ...]
    breakable: tuple[bool, ...]

    def __post_init__(self) -> None:
        n = len(self.parent)
        for field in ("face", "axis", "breakable"):
            if len(getattr(self, field)) != n:
                raise ValueError(
                    f"Morphology.{field} has {len(getattr(self, field))} entries but "
                    f"parent has {n}: give one per module."
                )
        if n < 1:
            raise ValueError("Morphology needs at least one module.")
        roots = [i for i, p in enumerate(self.parent) if p == -1]
        if len(roots) != 1:
            raise ValueError(
                f"Morphology needs exactly one root (parent -1), got {len(roots)}."
            )
        for i, (p, f, a, b) in enumerate(
            zip(self.parent, self.face, self.axis, self.breakable, strict=True)
        ):
            if a not in AXES:
                raise ValueError(
                    f"module {i}: unknown hinge axis {a!r}; choose from {sorted(AXES)}."
                )
            if p == -1:
                if f != -1 or b:
                    raise ValueError(
                        f"module {i} is the root: its face must be -1 and breakable "
                        "False."
                    )
                continue
            if not 0 <= p < n or p == i:
                raise ValueError(
                    f"module {i}: parent {p} is not another module index in [0, {n})."
                )
            if f not in range(N_FACES):
                raise ValueError(
                    f"module {i}: face {f} is not one of 0..3 ({', '.join(FACES)})."
                )
            if f == BACK and self.parent[p] != -1:
                raise ValueError(
                    f"module {i}: face 1 (back) of module {p} is taken by its own "
                    "parent; dock onto front, left or right."
                )
        used = set()
        for i, (p, f) in enumerate(zip(self.parent, self.face, strict=True)):
            if p != -1:
                if (p, f) in used:
                    raise ValueError(
                        f"module {i}: face {FACES[f]} of module {p} already holds "
                        "another module."
                    )
                used.add((p, f))
        cells = self.grid_cells  # raises if the parents do not form a tree
        if len(set(cells)) != len(cells):
            raise ValueError(
                f"Morphology {self.name!r}: two modules occupy the same grid cell at "
                f"rest ({cells}); choose other faces."
            )

    @property
    def n_modules(self) -> int:
        """Number of modules."""
        return len(self.parent)

    @property
    def root(self) -> int:
        """Index of the root module."""
        return self.parent.index(-1)

    @property
    def order(self) -> tuple[int, ...]:
        """Module indices with every parent before its children (breadth first)."""
        children = self.children
        out, frontier = [], [self.root]
        while frontier:
            out.extend(frontier)
            frontier = [c for i in frontier for c in children[i]]
        if len(out) != self.n_modules:
            raise ValueError(
                f"Morphology {self.name!r}: parents do not form a tree (a cycle or "
                "an unreachable module)."
            )
        return tuple(out)

    @property
    def children(self) -> tuple[tuple[int, ...], ...]:
        """Per module, the indices of the modules docked onto it, by face order."""
        kids: list[list[tuple[int, int]]] = [[] for _ in range(self.n_modules)]
        for i, (p, f) in enumerate(zip(self.parent, self.face, strict=True)):
            if p != -1:
                kids[p].append((f, i))
        return tuple(tuple(i for _, i in sorted(k)) for k in kids)

    @property
    def grid_pose(self) -> tuple[tuple[tuple[int, int], int], ...]:
        """Per module at rest: ((cell x, cell y), heading in quarter turns)."""
        pose: dict[int, tuple[tuple[int, int], int]] = {self.root: ((0, 0), 0)}
        frontier = [self.root]
        seen = {self.root}
        children = self.children
        while frontier:
            nxt = []
            for p in frontier:
                (px, py), turns = pose[p]
                for c in children[p]:
                    if c in seen:
                        raise ValueError(
                            f"Morphology {self.name!r}: parents do not form a tree."
                        )
                    seen.add(c)
                    dx, dy = _rotate(_FACE_STEP[self.face[c]], turns)
                    pose[c] = (
                        (px + dx, py + dy),
                        (turns + _FACE_TURNS[self.face[c]]) % 4,
                    )
                    nxt.append(c)
            frontier = nxt
        if len(pose) != self.n_modules:
            raise ValueError(
                f"Morphology {self.name!r}: parents do not form a tree (a cycle or "
                "an unreachable module)."
            )
        return tuple(pose[i] for i in range(self.n_modules))

    @property
    def grid_cells(self) -> tuple[tuple[int, int], ...]:
        """Per module, its grid cell at rest (units of one module edge)."""
        return tuple(cell for cell, _ in self.grid_pose)

    @property
    def neighbours(self) -> np.ndarray:
        """(n_modules, 4) int array: module docked at each face, -1 where free."""
        table = np.full((self.n_modules, N_FACES), -1, dtype=np.int32)
        for i, (p, f) in enumerate(zip(self.parent, self.face, strict=True)):
            if p != -1:
                table[p, f] = i
                table[i, BACK] = p
        return table

    @property
    def part_roots(self) -> tuple[int, ...]:
        """Modules that head a part: the root and every child of a breakable edge."""
        return tuple(i for i in self.order if self.parent[i] == -1 or self.breakable[i])

    @property
    def part_of(self) -> tuple[int, ...]:
        """Per module, the index (into ``part_roots``) of the part it belongs to."""
        roots = self.part_roots
        part = [-1] * self.n_modules
        for i in self.order:
            part[i] = roots.index(i) if i in roots else part[self.parent[i]]
        return tuple(part)

    @property
    def breakable_edges(self) -> tuple[int, ...]:
        """Child modules of the breakable edges, in weld (equality) order."""
        return tuple(i for i in self.part_roots if self.parent[i] != -1)


def _morphology(
    name: str,
    parent: Sequence[int],
    face: Sequence[int],
    axis: str | Sequence[str] = "pitch",
    breakable: Sequence[bool] | None = None,
) -> Morphology:
    n = len(parent)
    axes = (axis,) * n if isinstance(axis, str) else tuple(axis)
    brk = (False,) * n if breakable is None else tuple(bool(b) for b in breakable)
    return Morphology(name, tuple(int(p) for p in parent), tuple(face), axes, brk)


def snake(n_modules: int = 5, axis: str = "pitch") -> Morphology:
    """The paper's snake (table 4.3): ``n_modules`` in a line, front to back faces."""
    if n_modules < 1:
        raise ValueError(f"snake needs n_modules >= 1, got {n_modules}.")
    parent = [-1, *range(n_modules - 1)]
    face = [-1] + [FRONT] * (n_modules - 1)
    return _morphology("snake", parent, face, axis)


def quadruped(spine_axis: str = "pitch", leg_axis: str = "pitch") -> Morphology:
    """The paper's quadruped (table 4.6): spine 1-4-5, legs 2, 3 on 1 and 6, 7 on 5.

    Module index = paper id - 1. Layout at rest (x to the right, y up)::

        2 . 6
        1 4 5
        3 . 7

    Module 4 (index 3) is the root; 1 docks on its back face (so 1 faces -x), 5 on its
    front face; legs point along +-y. With ``leg_axis="pitch"`` (the default, identical
    modules) a leg lifts its outer half; ``"yaw"`` swings it forward and back.
    """
    parent = [3, 0, 0, -1, 3, 4, 4]
    face = [BACK, RIGHT, LEFT, -1, FRONT, LEFT, RIGHT]
    legs = {1, 2, 5, 6}
    axis = [leg_axis if i in legs else spine_axis for i in range(7)]
    return _morphology("quadruped", parent, face, axis)


def disrupted(axis: str = "pitch") -> Morphology:
    """The paper's disrupted organism (section 4.3.6): 5 modules, parts {1,2,5} + {3,4}.

    The paper's layout table 4.12 is lost from the text *(reconstructed)*: a chain
    1-2-3-4 with 5 docked on the left of 2; the edge 2-3 is breakable, so undocking
    leaves the parts {1, 2, 5} (an L of three) and {3, 4} (a pair), as in the paper.
    Module index = paper id - 1.
    """
    parent = [-1, 0, 1, 2, 1]
    face = [-1, FRONT, FRONT, FRONT, LEFT]
    breakable = [False, False, True, False, False]
    return _morphology("disrupted", parent, face, axis, breakable)


def random_organism(axis: str = "pitch") -> Morphology:
    """The thesis' random organism (table 4.9), 7 modules; index = paper id - 1::

        3 . .
        1 2 4
        . 5 .
        . 6 .
        . 7 .

    Module 2 (index 1) is the root; 1 docks on its back face (so 1 faces -x), 4 on its
    front, 3 on the right of 1 (up, as 1 faces -x), 5 on the right of 2 (down) and 6,
    7 continue that line. *(reconstructed: the table's text keeps only ids 1-6 in
    place; module 7 is put below 6, the "axis with the robots two to six" of the
    thesis' discussion.)*
    """
    parent = [1, -1, 0, 1, 1, 4, 5]
    face = [BACK, -1, RIGHT, FRONT, RIGHT, FRONT, FRONT]
    return _morphology("random", parent, face, axis)


def random_tree(
    key: jax.Array, n_modules: int = 7, axes: Sequence[str] = ("pitch",)
) -> Morphology:
    """A random tree from a key: each new module docks on a random free face.

    Module i > 0 picks a parent uniformly among modules 0..i-1 with a free face whose grid
    cell is empty, then a free face of it; its hinge axis is drawn from ``axes``.
    """
    if n_modules < 1:
        raise ValueError(f"random_tree needs n_modules >= 1, got {n_modules}.")
    for a in axes:
        if a not in AXES:
            raise ValueError(f"unknown hinge axis {a!r}; choose from {sorted(AXES)}.")
    if len(axes) == 0:
        raise ValueError("random_tree needs at least one hinge axis name in axes.")
    rng = np.random.default_rng(
        np.asarray(jax.random.key_data(key)).astype(np.uint32).ravel().tolist()
    )
    parent, face = [-1], [-1]
    pose = {0: ((0, 0), 0)}
    occupied = {(0, 0)}
    used: set[tuple[int, int]] = set()
    for i in range(1, n_modules):
        options = []
        for p in range(i):
            (px, py), turns = pose[p]
            for f in range(N_FACES):
                if (p, f) in used or (f == BACK and parent[p] != -1):
                    continue
                dx, dy = _rotate(_FACE_STEP[f], turns)
                cell = (px + dx, py + dy)
                if cell not in occupied:
                    options.append((p, f, cell, (turns + _FACE_TURNS[f]) % 4))
        if not options:
            raise ValueError(f"random_tree found no free face for module {i}.")
        p, f, cell, turns = options[int(rng.integers(len(options)))]
        parent.append(p)
        face.append(f)
        pose[i] = (cell, turns)
        occupied.add(cell)
        used.add((p, f))
    axis = [axes[int(k)] for k in rng.integers(len(axes), size=n_modules)]
    return _morphology("random", parent, face, axis)
