"""The statistics against closed forms and independent computations."""

import itertools

import numpy as np
import pytest
from scipy import stats as sps

from marl_highway import stats as S


def test_t_interval_is_mean_plus_minus_t_quantile_standard_errors():
    v = np.array([1.0, 2.0, 4.0, 7.0, np.nan])
    mean, lo, hi = S.t_interval(v)
    half = sps.t.ppf(0.975, 3) * np.std(v[:4], ddof=1) / 2.0
    assert mean == pytest.approx(3.5) and (lo, hi) == (pytest.approx(3.5 - half), pytest.approx(3.5 + half))
    assert S.t_half_width(np.array([[1.0, 5.0], [2.0, 5.0], [4.0, 5.0], [7.0, 5.0]]))[0] == pytest.approx(half)


def test_paired_permutation_p_is_exact_for_few_pairs():
    a, b = np.array([3.0, 1.0, 4.0, 1.5, 5.0, 9.0]), np.array([2.0, 1.5, 2.0, 1.0, 3.0, 5.0])
    d = a - b
    flips = np.array(list(itertools.product([1, -1], repeat=d.size)))
    exact = np.mean(np.abs((flips * d).mean(axis=1)) >= abs(d.mean()) - 1e-12)
    c = S.compare_paired(a, b)
    assert c.p == pytest.approx(exact) and c.difference == pytest.approx(d.mean()) and c.n == 6
    assert c.effect == pytest.approx(d.mean() / d.std(ddof=1))
    assert c.difference_lo <= c.difference <= c.difference_hi
    assert S.compare_paired(np.ones(5), np.ones(5)).p == 1.0


def test_independent_test_finds_a_clear_difference_and_hedges_g():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 40), rng.normal(0.0, 1.0, 40)
    c = S.compare_independent(a, b)
    pooled = np.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2)
    assert c.p < 0.01 and c.effect == pytest.approx((1 - 3 / (4 * 80 - 9)) * (a.mean() - b.mean()) / pooled)
    assert c.effect_lo < c.effect < c.effect_hi


def test_power_matches_the_noncentral_t_and_the_seed_rule():
    # n = 34 pairs, d_z = 0.5: the textbook ~0.80 (G*Power gives 0.8078)
    assert S.power(34) == pytest.approx(0.8078, abs=2e-3)
    assert S.seeds_for(0.5) == 34 and S.power(33) < 0.8 <= S.power(34)
    assert S.power(64, paired=False) == pytest.approx(0.8015, abs=2e-3)
    assert S.power(S.seeds_for(0.5), S.detectable_effect(S.seeds_for(0.5))) == pytest.approx(0.8)


def test_interval_coverage_is_near_its_level():
    """Over many normal samples the t interval covers the true mean about 95 % of the time."""
    rng = np.random.default_rng(1)
    hits = [lo <= 0.0 <= hi for lo, hi in (S.t_interval(rng.normal(0, 1, 10))[1:] for _ in range(2000))]
    assert 0.93 < np.mean(hits) < 0.97
