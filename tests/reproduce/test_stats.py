"""Mann-Whitney U and Fisher's exact test of jaxevo.reproduce.stats against
scipy.stats.mannwhitneyu and scipy.stats.fisher_exact."""

import numpy as np
import pytest
from scipy import stats

from jaxevo.reproduce.stats import fisher_exact, mann_whitney, rank_data


def _samples(rng, tied: bool):
    n1, n2 = (int(n) for n in rng.integers(1, 16, 2))
    if tied:  # few distinct values: ties within and across the samples
        return rng.integers(0, 5, n1) * 1.0, rng.integers(0, 5, n2) + rng.integers(2)
    return rng.normal(size=n1), rng.normal(size=n2) + rng.normal()


@pytest.mark.parametrize("tied", [False, True])
def test_u_and_p_match_scipy(tied):
    """150 random pairs of sizes 1..15 (exact and normal branches), 3 alternatives:
    U and p equal scipy's default (method="auto", continuity) to 1e-12."""
    rng = np.random.default_rng(1 + tied)
    methods = set()
    for _ in range(150):
        x, y = _samples(rng, tied)
        for alternative in ("two-sided", "greater", "less"):
            ours = mann_whitney(x, y, alternative)
            ref = stats.mannwhitneyu(x, y, alternative=alternative)
            assert ours.u1 == pytest.approx(float(ref.statistic), abs=1e-12)
            assert ours.p == pytest.approx(float(ref.pvalue), abs=1e-12)
            methods.add(ours.method)
    assert "normal" in methods and (tied or "exact" in methods)


def test_effect_sizes_and_ranks():
    x, y = [3.0, 4.0, 5.0], [1.0, 2.0, 3.0]
    res = mann_whitney(x, y, "greater")
    assert res.u1 == 8.5  # 8 wins, one tie (3 vs 3)
    assert res.cles == pytest.approx(8.5 / 9)
    assert res.rank_biserial == pytest.approx(2 * 8.5 / 9 - 1)
    ranks, ties = rank_data(np.array([2.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(ranks, [2.5, 1.0, 2.5, 4.0])
    assert sorted(ties.tolist()) == [1, 1, 2]


def test_bad_input_is_one_line_value_error():
    with pytest.raises(ValueError, match="alternative must be one of"):
        mann_whitney([1.0], [2.0], "bigger")
    with pytest.raises(ValueError, match="at least one value"):
        mann_whitney([], [2.0])
    with pytest.raises(ValueError, match="finite"):
        mann_whitney([np.nan], [2.0])


def test_fisher_exact_matches_scipy():
    """300 random 2 x 2 tables (samples of 1..40, all-or-none counts included): the
    two-sided p and the odds ratio equal scipy's to 1e-12."""
    rng = np.random.default_rng(4)
    for _ in range(300):
        n1, n2 = (int(n) for n in rng.integers(1, 41, 2))
        s1, s2 = int(rng.integers(0, n1 + 1)), int(rng.integers(0, n2 + 1))
        got = fisher_exact(s1, n1, s2, n2)
        ref = stats.fisher_exact([[s1, n1 - s1], [s2, n2 - s2]])
        assert got.p == pytest.approx(ref.pvalue, rel=1e-12, abs=1e-15)
        if np.isnan(ref.statistic):
            assert np.isnan(got.odds_ratio)
        else:
            assert got.odds_ratio == pytest.approx(ref.statistic, rel=1e-12)


def test_fisher_exact_bad_counts_are_one_line_errors():
    with pytest.raises(ValueError, match="n_1 >= 1"):
        fisher_exact(0, 0, 1, 2)
    with pytest.raises(ValueError, match="0 <= successes <= n"):
        fisher_exact(3, 2, 1, 2)
