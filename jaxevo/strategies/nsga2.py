"""NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002) on device, and the hypervolume.

Every objective is maximised (``EvalResult.objectives``, jaxevo's convention). One
generation: the told offspring and the current parents (2P individuals) are ranked by
fast non-dominated sorting (``non_dominated_ranks``: front 0 is non-dominated; a front
is peeled per step of a ``lax.while_loop``, O(n^2) work per front) and, within each
front, by crowding distance (``crowding_distance``, pymoo's normalisation: for each
objective the gap between a point's two neighbours in its front divided by the front's
range, summed and divided by the number of objectives; neighbours in the order of the
negated objective, ties by index; the two extremes of each
objective get +inf, a front of 1 or 2 points is all +inf; an objective with a zero range
in the front contributes 0, extremes included).
The P best by (rank ascending, crowding descending, index ascending) survive as
parents; binary tournaments on (rank, crowding) pick mating parents and the variation
makes the next offspring:

- real genomes (``variation="sbx"``, default when every gene has finite bounds): SBX
  crossover (``crossover_prob``, ``eta_crossover``) and polynomial mutation
  (``mutation_rate`` per gene, ``eta_mutation``), as pymoo's NSGA-II;
- ``variation="gaussian"``: uniform crossover with ``crossover_prob`` then Gaussian
  mutation (``mutation_rate``, ``mutation_sigma``), the default for unbounded genes;
  on bit strings uniform crossover then bit flips (``mutation_rate``);
- ``variation="graph"``: the ENS3 / EANT structure mutation (``emitter_options``).

Invalid individuals (non-finite fitness, gene or objective) rank behind every valid
one. ``objectives=None`` uses the fitness as a single objective.

Hypervolume (``hypervolume``; metric ``hypervolume`` when ``hv_reference`` is given,
plus ``front_size``): the volume dominated by the valid points of front 0 and bounded
by the reference point (a point every objective must exceed to count). Exact for two
objectives (a sweep over the points sorted by the first objective); for three or more,
Monte Carlo with ``hv_samples`` points drawn uniformly in the box [reference, per
objective maximum] from the fixed key ``hv_seed`` (standard error about
``box * sqrt(q (1 - q) / hv_samples)`` for a dominated share q). Importing this module
registers ``"nsga2"``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxevo.strategies import operators as ops
from jaxevo.strategies import variation as var
from jaxevo.strategies.base import GENOME_KINDS, StrategyState
from jaxevo.strategies.map_elites import DescriptorTell, hashable_options

VARIATIONS = ("auto", "sbx", "gaussian", "graph")


# -------------------------------------------------------------- sorting and metrics
def dominates(objectives: jax.Array) -> jax.Array:
    """(n, n) bool: row i dominates column j (>= everywhere, > somewhere; maximised)."""
    a = objectives[:, None, :]
    b = objectives[None, :, :]
    return jnp.all(a >= b, axis=-1) & jnp.any(a > b, axis=-1)


def non_dominated_ranks(objectives: jax.Array, valid: jax.Array) -> jax.Array:
    """(n,) int32 front of each point (0 = non-dominated); invalid points get n."""
    n = objectives.shape[0]
    dom = dominates(objectives) & valid[:, None] & valid[None, :]
    rank = jnp.where(valid, -1, n).astype(jnp.int32)

    def cond(carry):
        rank, front = carry
        return jnp.any(rank < 0) & (front < n)

    def body(carry):
        rank, front = carry
        remaining = rank < 0
        dominated = jnp.any(dom & remaining[:, None], axis=0)
        current = remaining & ~dominated
        return jnp.where(current, front, rank), front + 1

    rank, _ = jax.lax.while_loop(cond, body, (rank, jnp.int32(0)))
    return rank


def crowding_distance(objectives: jax.Array, rank: jax.Array) -> jax.Array:
    """(n,) crowding distance of each point within its front (see the docstring)."""
    n, m = objectives.shape
    index = jnp.arange(n, dtype=jnp.int32)
    total = jnp.zeros((n,), jnp.float32)
    inf = jnp.float32(jnp.inf)
    for k in range(m):
        f = -objectives[:, k].astype(jnp.float32)  # minimised, as pymoo sorts
        order = jnp.lexsort((index, f, rank))  # by front, then objective, then index
        fs, rs = f[order], rank[order]
        prev_same = jnp.concatenate([jnp.array([False]), rs[1:] == rs[:-1]])
        next_same = jnp.concatenate([rs[:-1] == rs[1:], jnp.array([False])])
        f_prev = jnp.concatenate([fs[:1], fs[:-1]])
        f_next = jnp.concatenate([fs[1:], fs[-1:]])
        lo = jax.ops.segment_min(fs, rs, num_segments=n + 1)[rs]
        hi = jax.ops.segment_max(fs, rs, num_segments=n + 1)[rs]
        span = hi - lo
        ok = span > 0
        gap = jnp.where(ok, (f_next - f_prev) / jnp.where(ok, span, 1.0), 0.0)
        gap = jnp.where(prev_same & next_same, gap, jnp.where(ok, inf, 0.0))
        total = total.at[order].add(gap)
    size = jax.ops.segment_sum(jnp.ones((n,), jnp.int32), rank, num_segments=n + 1)
    return jnp.where(size[rank] <= 2, inf, total / m)


def survival_order(rank: jax.Array, crowding: jax.Array) -> jax.Array:
    """Indices best first: rank ascending, crowding descending, index ascending."""
    index = jnp.arange(rank.shape[0], dtype=jnp.int32)
    return jnp.lexsort((index, -crowding, rank)).astype(jnp.int32)


def hypervolume(
    objectives: jax.Array,
    valid: jax.Array,
    reference: jax.Array,
    *,
    key: jax.Array | None = None,
    n_samples: int = 10_000,
) -> jax.Array:
    """Volume dominated by the valid points and bounded below by ``reference``.

    Exact for two objectives; Monte Carlo with ``n_samples`` uniform points from
    ``key`` (required) for three or more (see the module docstring).
    """
    ref = jnp.asarray(reference, jnp.float32)
    f = jnp.where(valid[:, None], objectives.astype(jnp.float32), ref[None, :])
    f = jnp.maximum(f, ref[None, :])  # a point below the reference adds nothing
    m = f.shape[1]
    if m == 1:
        return jnp.max(f[:, 0]) - ref[0]
    if m == 2:
        order = jnp.lexsort((-f[:, 1], -f[:, 0]))  # first objective descending
        a, b = f[order, 0], f[order, 1]
        a_next = jnp.concatenate([a[1:], ref[:1]])
        height = jax.lax.cummax(b) - ref[1]
        return jnp.sum((a - a_next) * height)
    if key is None:
        raise ValueError("hypervolume of 3+ objectives needs key= (Monte Carlo)")
    top = jnp.max(f, axis=0)
    u = jax.random.uniform(key, (n_samples, m))
    samples = ref + u * (top - ref)
    covered = jnp.zeros((n_samples,), bool)
    for i in range(f.shape[0]):  # static loop keeps memory at (n_samples, m)
        covered = covered | jnp.all(samples <= f[i][None, :], axis=1)
    return jnp.mean(covered.astype(jnp.float32)) * jnp.prod(top - ref)


# ------------------------------------------------------------------------ strategy
@struct.dataclass
class NSGA2Params:
    crossover_prob: jax.Array  # per pair (SBX) / per child (uniform crossover)
    eta_crossover: jax.Array  # SBX distribution index
    eta_mutation: jax.Array  # polynomial-mutation distribution index
    mutation_rate: jax.Array  # per gene / per bit
    mutation_sigma: jax.Array  # Gaussian mutation (variation="gaussian")
    graph: Any  # structure-mutation params (variation="graph"), else ()


@struct.dataclass
class NSGA2State(StrategyState):
    parents: jax.Array  # (P, D) survivors
    parent_objectives: jax.Array  # (P, M) float32 (0 where invalid)
    parent_valid: jax.Array  # (P,) bool
    parent_rank: jax.Array  # (P,) int32 front
    parent_crowding: jax.Array  # (P,) float32
    offspring: jax.Array  # (P, D) to be asked next
    rng: jax.Array  # key of the next tell's variation (set by ask)


@dataclasses.dataclass(frozen=True)
class NSGA2(DescriptorTell):
    """NSGA-II (see the module docstring).

    Static options: n_objectives, genome_kind, variation, emitter_options (graph
    layout for variation="graph"), hv_reference (None: no hypervolume metric),
    hv_samples, hv_seed.
    """

    n_objectives: int = 2
    genome_kind: str = "real"
    variation: str = "auto"
    emitter_options: Any = ()
    hv_reference: Any = None
    hv_samples: int = 10_000
    hv_seed: int = 0

    accepts_objectives = True

    def __post_init__(self) -> None:
        if self.genome_kind not in GENOME_KINDS:
            raise ValueError(
                f"unknown genome_kind {self.genome_kind!r}; valid: "
                f"{', '.join(GENOME_KINDS)}"
            )
        object.__setattr__(
            self,
            "emitter_options",
            hashable_options(self.emitter_options, "emitter_options"),
        )
        super().__post_init__()

    def _validate(self) -> None:
        n = self.n_objectives
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n_objectives must be an int >= 1, got {n!r}")
        if self.variation not in VARIATIONS:
            raise ValueError(
                f"unknown variation {self.variation!r}; valid: {', '.join(VARIATIONS)}"
            )
        if self.pop_size % 2:
            raise ValueError(f"nsga2 needs an even pop_size, got {self.pop_size}")
        if self.hv_reference is not None:
            ref = np.atleast_1d(np.asarray(self.hv_reference, np.float64))
            if ref.shape != (n,) or not np.all(np.isfinite(ref)):
                raise ValueError(
                    f"hv_reference must be {n} finite numbers (one per objective), got "
                    f"{self.hv_reference!r}"
                )
            object.__setattr__(self, "hv_reference", tuple(float(v) for v in ref))
        kind = self.variation_kind
        if kind == "sbx" and (self.genome_kind != "real" or not self._all_bounded()):
            raise ValueError(
                "variation 'sbx' needs real genes with finite low/high bounds; use "
                "variation='gaussian'"
            )
        graph = None
        if kind == "graph":
            if self.genome_kind != "real":
                raise ValueError("variation 'graph' evolves real graph vectors")
            graph = var.GraphOps(self.pop_size, self.genome_size, self.emitter_options)
        elif self.emitter_options:
            raise ValueError("emitter_options apply to variation='graph' only")
        object.__setattr__(self, "_graph", graph)

    def _all_bounded(self) -> bool:
        low, high = np.asarray(self.low), np.asarray(self.high)
        return bool(np.all(np.isfinite(low)) and np.all(np.isfinite(high)))

    @property
    def variation_kind(self) -> str:
        """The variation actually used ("auto" resolved)."""
        if self.variation != "auto":
            return self.variation
        if self.genome_kind == "real" and self._all_bounded():
            return "sbx"
        return "gaussian"

    @classmethod
    def default_pop_size(cls, genome_size: int) -> int:
        return 100

    def default_params(self) -> NSGA2Params:
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        graph = self._graph.default_params() if self._graph is not None else ()
        return NSGA2Params(
            crossover_prob=f(0.9),
            eta_crossover=f(15.0),
            eta_mutation=f(20.0),
            mutation_rate=f(1.0 / self.genome_size),
            mutation_sigma=f(0.1),
            graph=graph,
        )

    def _param_ranges(self):
        inf = float("inf")
        return {
            "crossover_prob": (0.0, 1.0),
            "eta_crossover": (0.0, inf),
            "eta_mutation": (0.0, inf),
            "mutation_rate": (0.0, 1.0),
            "mutation_sigma": (0.0, inf),
        }

    def check_params(self, params: Any) -> None:
        super().check_params(params)
        if self._graph is not None:
            self._graph.strategy.check_params(params.graph)

    def export_archive(self, states: Any) -> dict[str, np.ndarray]:
        """The parent populations of (batched) states for ``archive.npz``: genomes,
        objectives, valid, rank (front) and the hypervolume reference if any."""
        s = jax.device_get(states)
        out = {
            "kind": np.asarray("pareto"),
            "genomes": np.asarray(s.parents),
            "objectives": np.asarray(s.parent_objectives),
            "valid": np.asarray(s.parent_valid),
            "rank": np.asarray(s.parent_rank),
        }
        if self.hv_reference is not None:
            out["hv_reference"] = np.asarray(self.hv_reference, np.float32)
        return out

    # ---------------------------------------------------------------- contract
    def _init(self, key, params, init_genome, init_population):
        k_pop, k_rng = jax.random.split(key)
        shape = (self.pop_size, self.genome_size)
        if init_population is not None:
            offspring = init_population
        elif self._graph is not None:
            offspring = self._graph.random(k_pop, params.graph, self.pop_size)
        else:
            low, high = self.bounds()
            offspring = var.random_genomes(
                k_pop, self.pop_size, self.genome_size, self.genome_kind, low, high
            )
        if init_genome is not None:
            offspring = offspring.at[0].set(init_genome)
        offspring = offspring.astype(self.dtype)
        p, m = self.pop_size, self.n_objectives
        return NSGA2State(
            **self._base_state(params, offspring[0]),
            parents=jnp.zeros(shape, self.dtype),
            parent_objectives=jnp.zeros((p, m), jnp.float32),
            parent_valid=jnp.zeros((p,), bool),
            parent_rank=jnp.full((p,), 2 * p, jnp.int32),
            parent_crowding=jnp.zeros((p,), jnp.float32),
            offspring=offspring,
            rng=k_rng,
        )

    def _ask(self, key, state):
        return state.offspring, state.replace(rng=key)

    def _tournament(self, key, rank, crowding) -> jax.Array:
        """(P,) binary-tournament winners on (rank, crowding), ties to the first."""
        a, b = jax.random.randint(key, (2, self.pop_size), 0, self.pop_size)
        better = (rank[b] < rank[a]) | (
            (rank[b] == rank[a]) & (crowding[b] > crowding[a])
        )
        return jnp.where(better, b, a)

    def _offspring(self, key, parents, rank, crowding, p) -> jax.Array:
        k_t, k_x, k_m, k_mate = jax.random.split(key, 4)
        chosen = parents[self._tournament(k_t, rank, crowding)]
        half = self.pop_size // 2
        kind = self.variation_kind
        if kind == "graph":
            return self._graph.mutate(k_m, chosen, p.graph)
        if kind == "sbx":
            low, high = self.bounds()
            c1, c2 = var.sbx(
                k_x, chosen[:half], chosen[half:], p.eta_crossover, p.crossover_prob,
                0.5, low, high,
            )  # fmt: skip
            children = jnp.concatenate([c1, c2], axis=0)
            return var.polynomial(
                k_m, children, p.eta_mutation, p.mutation_rate, low, high
            )
        mates = jnp.roll(chosen, half, axis=0)
        k_do, k_mask = jax.random.split(k_mate)
        do = jax.random.uniform(k_do, (self.pop_size, 1)) < p.crossover_prob
        mask = ops.crossover_mask(
            k_mask, "uniform", self.pop_size, self.genome_size, jnp.float32(0.5)
        )
        children = jnp.where(do & mask, mates, chosen)
        if self.genome_kind == "bits":
            return ops.bitflip_mutation(k_m, children, p.mutation_rate)
        low, high = self.bounds() if self.bounded else (None, None)
        return ops.gaussian_mutation(
            k_m, children, p.mutation_rate, p.mutation_sigma, low, high
        )

    def _tell_aux(self, state, genomes, clean, valid, descriptors, objectives):
        del descriptors
        m = self.n_objectives
        if objectives.shape[1] != m:
            raise ValueError(
                f"objectives must have shape ({self.pop_size}, {m}), got "
                f"{objectives.shape}: set n_objectives={objectives.shape[1]}"
            )
        p = state.params
        pool = jnp.concatenate([state.parents, genomes.astype(self.dtype)], axis=0)
        pool_obj = jnp.concatenate([state.parent_objectives, objectives], axis=0)
        pool_valid = jnp.concatenate([state.parent_valid, valid])
        rank = non_dominated_ranks(pool_obj, pool_valid)
        crowding = crowding_distance(pool_obj, rank)
        keep = survival_order(rank, crowding)[: self.pop_size]
        parents, rank_k, crowd_k = pool[keep], rank[keep], crowding[keep]
        obj_k, valid_k = pool_obj[keep], pool_valid[keep]
        offspring = self._offspring(state.rng, parents, rank_k, crowd_k, p)
        offspring = self.clip(offspring.astype(self.dtype))
        front = valid_k & (rank_k == 0)
        metrics = {"front_size": jnp.sum(front).astype(jnp.float32)}
        if self.hv_reference is not None:
            metrics["hypervolume"] = hypervolume(
                obj_k,
                front,
                jnp.asarray(self.hv_reference, jnp.float32),
                key=jax.random.key(self.hv_seed),
                n_samples=self.hv_samples,
            )
        new = state.replace(
            parents=parents,
            parent_objectives=obj_k,
            parent_valid=valid_k,
            parent_rank=rank_k,
            parent_crowding=jnp.where(jnp.isfinite(crowd_k), crowd_k, 1e30),
            offspring=offspring,
        )
        return new, metrics


def _register() -> None:
    from jaxevo import strategies

    if "nsga2" not in strategies.REGISTRY:
        strategies.register(
            "nsga2",
            NSGA2,
            pop_size=100,
            summary="NSGA-II (Deb et al. 2002): non-dominated sorting + crowding",
            example=dict(pop_size=8, genome_size=6, n_objectives=1),
        )


_register()

__all__ = [
    "NSGA2",
    "VARIATIONS",
    "NSGA2Params",
    "NSGA2State",
    "crowding_distance",
    "dominates",
    "hypervolume",
    "non_dominated_ranks",
    "survival_order",
]
