"""Teams of K robots evaluated together: the ``TeamTask`` contract.

A team task evaluates K genomes in one episode (K bodies in one arena) and returns one
fitness per member::

    result = task.evaluate_team(key, genomes, params)  # genomes (K, genome_size)
    result.fitness          # (K,) each member's own (individual) fitness
    result.terms[name]      # (K,) each member's terms
    result.network_size     # (K,)
    result.team_fitness     # () the team's fitness, or None: the members' mean

Two compositions (Waibel, Keller & Floreano 2009, "Genetic team composition and level
of selection in the evolution of cooperation"):

- homogeneous (``homogeneous=True``): one genome cloned into the K bodies (``clone``).
  The task is then an ordinary ``Task``: ``evaluate`` clones the genome and returns the
  team fitness, so any strategy and the runner use it unchanged;
- heterogeneous (default): K different genomes. The runner (``jaxevo.runner``) groups
  each generation's population into ``pop_size / team_size`` teams of K (individuals
  ``[0..K-1]``, ``[K..2K-1]``, ..., or, with ``regroup=True``, a random permutation drawn
  from the generation key) and credits every individual either its team's fitness
  (``credit="team"``, team-level selection) or its own fitness in the team
  (``credit="individual"``, individual-level selection).

Non-finite member fitness marks that member invalid; with team credit, a team with an
invalid member (or a member genome holding a NaN gene) is invalid as a whole.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from jaxevo.tasks.base import EvalResult, Task
from jaxevo.types import Genome, PRNGKey, PyTree

CREDITS = ("team", "individual")


def clone(genome: Genome, k: int) -> jax.Array:
    """One genome cloned into ``k`` bodies: shape (k, genome_size)."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"team size k must be an int >= 1, got {k!r}")
    genome = jnp.asarray(genome)
    return jnp.broadcast_to(genome, (k, *genome.shape))


def team_fitness(result: EvalResult) -> jax.Array:
    """The team's fitness of an ``evaluate_team`` result: its ``team_fitness`` if the
    task gives one, else the mean of the member fitness (non-finite if any member's
    is)."""
    if result.team_fitness is not None:
        return jnp.asarray(result.team_fitness, jnp.float32)
    return jnp.mean(jnp.asarray(result.fitness, jnp.float32), axis=-1)


def is_heterogeneous_team(task: Any) -> bool:
    """True for a team task whose K members carry K different genomes."""
    return isinstance(task, TeamTask) and not task.homogeneous


@dataclasses.dataclass(frozen=True)
class TeamTask(Task):
    """Base of team tasks: subclasses define ``genome_size``, ``default_params`` and
    ``evaluate_team`` (and ``rollout_team`` to replay).

    Attributes:
        team_size: K, bodies per team (>= 1).
        homogeneous: clone one genome into the K bodies (``evaluate``) instead of
            evaluating K genomes together.
        regroup: heterogeneous teams are re-drawn at random every generation (from
            the generation key) instead of the fixed grouping by index.
        credit: ``"team"`` (every member gets its team's fitness) or
            ``"individual"`` (its own fitness in the team).
    """

    team_size: int = 2
    homogeneous: bool = False
    regroup: bool = False
    credit: str = "team"

    def __post_init__(self) -> None:
        k = self.team_size
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"{self.name}: team_size must be an int >= 1, got {k!r}")
        if self.credit not in CREDITS:
            raise ValueError(
                f"{self.name}: credit={self.credit!r}; choose one of {CREDITS}"
            )

    def evaluate_team(
        self, key: PRNGKey, genomes: jax.Array, params: PyTree
    ) -> EvalResult:
        """Evaluate K genomes (K, genome_size) together; per-member (K,) results."""
        raise NotImplementedError(f"{type(self).__name__} must define evaluate_team")

    def rollout_team(
        self, key: PRNGKey, genomes: jax.Array, params: PyTree
    ) -> dict[str, Any]:
        """One replayable team episode (per-step arrays, leading axis = time)."""
        raise NotImplementedError(f"{type(self).__name__} defines no rollout_team")

    def evaluate(self, key: PRNGKey, genome: Genome, params: PyTree) -> EvalResult:
        """A homogeneous team of ``genome``: team fitness, member-mean terms."""
        result = self.evaluate_team(key, clone(genome, self.team_size), params)
        return EvalResult(
            fitness=team_fitness(result),
            terms={k: jnp.mean(v) for k, v in result.terms.items()},
            network_size=jnp.asarray(result.network_size)[0],
        )

    def rollout(self, key: PRNGKey, genome: Genome, params: PyTree) -> dict[str, Any]:
        """The team episode of ``genome`` cloned into K bodies (also how a
        heterogeneous run's best individual is replayed)."""
        return self.rollout_team(key, clone(genome, self.team_size), params)


def check_team_pop(task: TeamTask, pop_size: int) -> None:
    """Raise ValueError (one line) unless ``pop_size`` splits into teams of K."""
    k = task.team_size
    if pop_size % k == 0:
        return
    lower = max(k, pop_size - pop_size % k)
    higher = pop_size - pop_size % k + k
    sizes = sorted({lower, higher, 2 * k} - {pop_size})
    raise ValueError(
        f"pop {pop_size} does not split into teams of team_size={k} for "
        f"{task.name!r}; use a multiple of {k}, e.g. --pop "
        + " or ".join(str(s) for s in sizes)
    )
