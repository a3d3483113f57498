"""Two-sample statistics of the reproduction reports, in NumPy.

Mann-Whitney U (Mann & Whitney 1947) with the p-value of ``scipy.stats.mannwhitneyu``'s
default (``method="auto"``, ``use_continuity=True``): the exact distribution of U when
there are no ties and one sample has at most 8 values, else the normal
approximation with the tie-corrected variance
``n1 n2 / 12 * ((n + 1) - sum(t^3 - t) / (n (n - 1)))`` and a continuity correction
of 0.5. Effect sizes: the common-language effect size ``U1 / (n1 n2)`` (the
probability that a value of the first sample beats one of the second, ties counting
half) and the rank-biserial correlation ``2 U1 / (n1 n2) - 1``.

Fisher's exact test (Fisher 1922) of two success counts, two-sided as
``scipy.stats.fisher_exact``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

ALTERNATIVES = ("two-sided", "greater", "less")
EXACT_MAX = 8  # scipy's "auto": exact when no ties and a sample has <= 8 values


@dataclasses.dataclass(frozen=True)
class MannWhitney:
    """Result of ``mann_whitney``.

    Attributes:
        u1: U of the first sample (pairs it wins, ties half).
        p: p-value for ``alternative``.
        method: ``"exact"`` or ``"normal"``.
        alternative: ``"two-sided"``, ``"greater"`` (first sample larger) or ``"less"``.
        n1, n2: sample sizes.
        cles: common-language effect size ``u1 / (n1 n2)``.
        rank_biserial: ``2 cles - 1`` in [-1, 1].
    """

    u1: float
    p: float
    method: str
    alternative: str
    n1: int
    n2: int
    cles: float
    rank_biserial: float


def rank_data(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Average ranks (1-based) of ``values`` and the sizes of its tie groups."""
    values = np.asarray(values, np.float64)
    order = np.argsort(values, kind="mergesort")
    sorted_values = values[order]
    starts = np.flatnonzero(np.r_[True, sorted_values[1:] != sorted_values[:-1]])
    sizes = np.diff(np.r_[starts, values.size])
    mean_rank = starts + (sizes + 1) / 2.0  # 1-based average rank of each group
    ranks = np.empty(values.size, np.float64)
    ranks[order] = np.repeat(mean_rank, sizes)
    return ranks, sizes


def _exact_counts(n1: int, n2: int) -> np.ndarray:
    """Number of arrangements of n1 + n2 untied values giving each U of the first
    sample (0..n1 n2): the recursion c(m, n, u) = c(m - 1, n, u - n) + c(m, n - 1, u)."""
    table = {}

    def counts(m: int, n: int) -> np.ndarray:
        if m == 0 or n == 0:
            out = np.zeros(m * n + 1, np.float64)
            out[0] = 1.0
            return out
        if (m, n) not in table:
            out = np.zeros(m * n + 1, np.float64)
            a = counts(m - 1, n)  # the largest value is x's: it beats all n of y
            out[n : n + a.size] += a
            b = counts(m, n - 1)  # the largest value is y's
            out[: b.size] += b
            table[(m, n)] = out
        return table[(m, n)]

    return counts(n1, n2)


def mann_whitney(
    x: Sequence[float], y: Sequence[float], alternative: str = "two-sided"
) -> MannWhitney:
    """Mann-Whitney U test of ``x`` against ``y`` (finite values only).

    Args:
        x, y: the two samples (at least one value each).
        alternative: ``"two-sided"``, ``"greater"`` (x tends to be larger) or
            ``"less"``.
    Returns:
        the ``MannWhitney`` result.
    """
    if alternative not in ALTERNATIVES:
        raise ValueError(
            f"alternative must be one of {', '.join(ALTERNATIVES)}, got {alternative!r}"
        )
    x = np.asarray(x, np.float64).ravel()
    y = np.asarray(y, np.float64).ravel()
    if x.size == 0 or y.size == 0:
        raise ValueError("mann_whitney needs at least one value in each sample")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("mann_whitney needs finite values; drop NaN / Inf first")
    n1, n2 = x.size, y.size
    ranks, ties = rank_data(np.concatenate([x, y]))
    u1 = float(ranks[:n1].sum() - n1 * (n1 + 1) / 2.0)
    u2 = n1 * n2 - u1
    tied = bool(np.any(ties > 1))
    if min(n1, n2) <= EXACT_MAX and not tied:
        method = "exact"
        counts = _exact_counts(n1, n2)
        total = counts.sum()

        def sf(u: float) -> float:  # P(U >= u)
            return float(counts[int(math.ceil(u)) :].sum() / total)

        if alternative == "greater":
            p = sf(u1)
        elif alternative == "less":
            p = sf(u2)
        else:
            p = 2.0 * sf(max(u1, u2))
    else:
        method = "normal"
        n = n1 + n2
        mu = n1 * n2 / 2.0
        tie_term = float(np.sum(ties.astype(np.float64) ** 3 - ties)) / (n * (n - 1))
        sigma = math.sqrt(n1 * n2 / 12.0 * ((n + 1) - tie_term))
        u = {"greater": u1, "less": u2}.get(alternative, max(u1, u2))
        if sigma == 0.0:
            p = 1.0
        else:
            z = (u - mu - 0.5) / sigma
            p = 0.5 * math.erfc(z / math.sqrt(2.0))
            if alternative == "two-sided":
                p *= 2.0
    cles = u1 / (n1 * n2)
    return MannWhitney(
        u1=u1,
        p=min(max(p, 0.0), 1.0),
        method=method,
        alternative=alternative,
        n1=n1,
        n2=n2,
        cles=cles,
        rank_biserial=2.0 * cles - 1.0,
    )


@dataclasses.dataclass(frozen=True)
class Fisher:
    """Result of ``fisher_exact``.

    Attributes:
        p: two-sided p-value (the tables as likely as the observed one or less).
        odds_ratio: ``(a d) / (b c)`` of the table (inf where ``b c = 0 < a d``, NaN
            where both are 0).
    """

    p: float
    odds_ratio: float


def fisher_exact(successes_1: int, n_1: int, successes_2: int, n_2: int) -> Fisher:
    """Fisher's exact test of two success counts (``successes_i`` of ``n_i``).

    The 2 x 2 table ``[[s1, n1 - s1], [s2, n2 - s2]]`` with its margins fixed; the
    two-sided p-value sums the hypergeometric probabilities of every table no more
    likely than the observed one (relative tolerance 1e-7, as
    ``scipy.stats.fisher_exact``).
    """
    for name, value in (("n_1", n_1), ("n_2", n_2)):
        if value < 1:
            raise ValueError(f"fisher_exact needs {name} >= 1, got {value}")
    if not (0 <= successes_1 <= n_1 and 0 <= successes_2 <= n_2):
        raise ValueError("fisher_exact needs 0 <= successes <= n in each sample")
    total_success = successes_1 + successes_2
    low = max(0, total_success - n_2)
    high = min(n_1, total_success)
    probs = np.array(
        [
            math.comb(n_1, k) * math.comb(n_2, total_success - k)
            for k in range(low, high + 1)
        ],
        np.float64,
    )
    probs /= probs.sum()
    observed = probs[successes_1 - low]
    p = float(probs[probs <= observed * (1.0 + 1e-7)].sum())
    a, b = successes_1, n_1 - successes_1
    c, d = successes_2, n_2 - successes_2
    num, den = a * d, b * c
    odds = float("nan") if num == den == 0 else (math.inf if den == 0 else num / den)
    return Fisher(p=min(p, 1.0), odds_ratio=odds)
