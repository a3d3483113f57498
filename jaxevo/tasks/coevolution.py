"""Competitive co-evolution of two populations: the ``CoevolutionTask`` contract.

Two populations (e.g. predators and prey, Floreano & Nolfi 1997, "God save the red
queen! Competition in co-evolutionary robotics") evolve at once, each individual scored
against opponents of the other population. A task defines one match::

    a, b = task.evaluate_match(key, genome_a, genome_b, params)  # two EvalResults

with scalar results for the first population's individual (``a``) and the second's
(``b``). The runner (``jaxevo.runner``) runs both strategies in one compiled
generation: every individual of each population meets ``n_opponents`` opponents of the
other, drawn (from the generation key) as

- ``"current"``: uniformly from the other population's current generation;
- ``"hall_of_fame"``: uniformly from the other population's hall of fame, the best
  individual of each of its last ``hall_of_fame`` generations (Rosin & Belew 1997,
  "New methods for competitive coevolution"), or from its current generation while
  the hall is still empty (generation 0);
- ``"both"``: the first ``n_opponents // 2`` as ``"current"``, the rest from the hall.

An individual's fitness is its mean over its matches (non-finite if any match's is).
A co-evolution run's ``best_genomes.npz`` holds each replication's best-so-far of the
first population and of the second, concatenated (``genome_size = sum of
genome_sizes``), which ``rollout`` splits to replay the match; every generation's best
individual of both populations is kept in ``generation_best.npz`` for the master
tournament and CIAO plots (``jaxevo.analysis.coevolution``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax

from jaxevo.tasks.base import EvalResult, Task
from jaxevo.types import Genome, PRNGKey, PyTree

OPPONENTS = ("current", "hall_of_fame", "both")


def is_coevolution(task: Any) -> bool:
    """True for a task of two co-evolving populations."""
    return isinstance(task, CoevolutionTask)


@dataclasses.dataclass(frozen=True)
class CoevolutionTask(Task):
    """Base of two-population tasks: subclasses define ``genome_sizes``,
    ``default_params``, ``evaluate_match`` (and ``rollout_match`` to replay).

    Attributes:
        n_opponents: matches per individual and generation (>= 1).
        opponents: where opponents come from, one of ``OPPONENTS``.
        hall_of_fame: generations of best opponents kept per population (>= 1).

    Class attributes:
        populations: the two populations' names (metrics columns of the second are
            prefixed ``<name>_``; the standard columns are the first's).
    """

    n_opponents: int = 4
    opponents: str = "current"
    hall_of_fame: int = 10

    populations = ("a", "b")

    def __post_init__(self) -> None:
        for name in ("n_opponents", "hall_of_fame"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(
                    f"{self.name}: {name} must be an int >= 1, got {value!r}"
                )
        if self.opponents not in OPPONENTS:
            raise ValueError(
                f"{self.name}: opponents={self.opponents!r}; choose one of {OPPONENTS}"
            )
        if self.opponents == "both" and self.n_opponents < 2:
            raise ValueError(
                f"{self.name}: opponents='both' needs n_opponents >= 2 (one current, "
                f"one from the hall of fame), got {self.n_opponents}"
            )
        names = self.populations
        if (
            len(names) != 2
            or names[0] == names[1]
            or not all(isinstance(n, str) and n.isidentifier() for n in names)
        ):
            raise ValueError(
                f"{self.name}: populations must be two different identifiers, got "
                f"{names!r}"
            )

    @property
    def genome_sizes(self) -> tuple[int, int]:
        """Genome length of the first and of the second population."""
        raise NotImplementedError(f"{type(self).__name__} must define genome_sizes")

    @property
    def genome_size(self) -> int:
        """Both genomes concatenated (what a run's best_genomes.npz holds)."""
        return int(sum(self.genome_sizes))

    def evaluate_match(
        self, key: PRNGKey, genome_a: Genome, genome_b: Genome, params: PyTree
    ) -> tuple[EvalResult, EvalResult]:
        """One match: scalar results of the first and of the second individual."""
        raise NotImplementedError(f"{type(self).__name__} must define evaluate_match")

    def rollout_match(
        self, key: PRNGKey, genome_a: Genome, genome_b: Genome, params: PyTree
    ) -> dict[str, Any]:
        """One replayable match (per-step arrays, leading axis = time)."""
        raise NotImplementedError(f"{type(self).__name__} defines no rollout_match")

    def split(self, genome: Genome) -> tuple[jax.Array, jax.Array]:
        """A concatenated genome -> (first population's, second's)."""
        size_a = self.genome_sizes[0]
        return genome[..., :size_a], genome[..., size_a:]

    def evaluate(self, key: PRNGKey, genome: Genome, params: PyTree) -> EvalResult:
        """The first population's result of the match of a concatenated genome."""
        return self.evaluate_match(key, *self.split(genome), params)[0]

    def rollout(self, key: PRNGKey, genome: Genome, params: PyTree) -> dict[str, Any]:
        """The match of a concatenated genome (a best_genomes.npz row)."""
        return self.rollout_match(key, *self.split(genome), params)
