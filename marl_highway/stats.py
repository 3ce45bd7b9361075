"""Statistics over seeds, on scipy.stats: permutation tests, bootstrap and t intervals,
effect sizes with intervals, and the power a number of seeds gives.

A seed is one independent replicate (its own traffic and exploration), so every test
and interval here is over per-seed values. Paired comparisons are those where the same
seed gives both sides the same traffic.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, stats

ALPHA = 0.05          # significance level of every test
LEVEL = 0.95          # level of every interval
RESAMPLES = 9_999     # permutation and bootstrap resamples (exact permutations where there are fewer)
MEDIUM = 0.5          # Cohen's medium standardised effect, the power statements' yardstick


def t_interval(values: np.ndarray, level: float = LEVEL) -> tuple[float, float, float]:
    """Mean and the t interval of the mean over the finite values: mean +- t_{n-1} s / sqrt(n)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(v.mean())
    if v.size < 2:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return mean, mean - half, mean + half


def t_half_width(values: np.ndarray, axis: int = 0, level: float = LEVEL) -> np.ndarray:
    """Half-width of the t interval of the mean along ``axis``, ignoring NaN (NaN below 2 values)."""
    v = np.asarray(values, dtype=float)
    n = np.sum(np.isfinite(v), axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.nanstd(v, axis=axis, ddof=1) if v.shape[axis] > 1 else np.full(n.shape, np.nan)
        q = stats.t.ppf(0.5 + level / 2, np.maximum(n - 1, 1))
        return np.where(n > 1, q * sd / np.sqrt(np.maximum(n, 1)), np.nan)


@dataclass(frozen=True)
class Comparison:
    """A two-sided test of equal means, with the difference and a standardised effect, each with
    its bootstrap interval. Paired: ``effect`` is d_z = mean(d) / sd(d); independent: Hedges' g."""

    test: str
    n: int
    left_mean: float
    right_mean: float
    difference: float
    difference_lo: float
    difference_hi: float
    effect: float
    effect_lo: float
    effect_hi: float
    p: float

    def as_dict(self) -> dict:
        return asdict(self)


def _rng() -> np.random.Generator:
    return np.random.default_rng(0)  # the same data give the same p and intervals


def _mean_diff(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def _d_z(d, axis=-1):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.mean(d, axis=axis) / np.std(d, axis=axis, ddof=1)


def _hedges_g(x, y, axis=-1):
    nx, ny = x.shape[axis], y.shape[axis]
    pooled = np.sqrt(((nx - 1) * np.var(x, axis=axis, ddof=1) + (ny - 1) * np.var(y, axis=axis, ddof=1))
                     / (nx + ny - 2))
    correction = 1.0 - 3.0 / (4.0 * (nx + ny) - 9.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return correction * _mean_diff(x, y, axis) / pooled


def _interval(data: tuple, statistic, paired: bool) -> tuple[float, float]:
    """Percentile bootstrap interval (resampling seeds; pairs together when paired); NaN
    where the statistic is undefined on the data (e.g. no spread at all)."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore")
        if not np.isfinite(statistic(*data)):
            return math.nan, math.nan
        res = stats.bootstrap(data, statistic, paired=paired, vectorized=True, n_resamples=RESAMPLES,
                              confidence_level=LEVEL, method="percentile", rng=_rng())
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return lo, hi


def _permutation_p(data: tuple, statistic, permutation_type: str) -> float:
    if np.all(np.concatenate(data) == data[0][0]):
        return 1.0  # nothing differs: every permutation gives the observed statistic
    res = stats.permutation_test(data, statistic, permutation_type=permutation_type, vectorized=True,
                                 n_resamples=RESAMPLES, alternative="two-sided", rng=_rng())
    return float(res.pvalue)


def compare_paired(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Paired over seeds present (finite) in both: sign-flip permutation test of mean(a - b) = 0."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    name = "paired sign-flip permutation test"
    if a.size < 2:
        return _empty(name, a, b)
    d = a - b
    p = _permutation_p((a, b), _mean_diff, "samples")
    lo, hi = _interval((d,), np.mean, paired=False)
    elo, ehi = _interval((d,), _d_z, paired=False)
    return Comparison(name, int(a.size), float(a.mean()), float(b.mean()), float(d.mean()), lo, hi,
                      float(_d_z(d)), elo, ehi, p)


def compare_independent(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Independent samples (finite values of each): permutation test of mean(a) = mean(b)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    name = "two-sample permutation test"
    if a.size < 2 or b.size < 2:
        return _empty(name, a, b)
    p = _permutation_p((a, b), _mean_diff, "independent")
    lo, hi = _interval((a, b), _mean_diff, paired=False)
    elo, ehi = _interval((a, b), _hedges_g, paired=False)
    return Comparison(name, int(min(a.size, b.size)), float(a.mean()), float(b.mean()),
                      float(a.mean() - b.mean()), lo, hi, float(_hedges_g(a, b)), elo, ehi, p)


def _empty(name: str, a: np.ndarray, b: np.ndarray) -> Comparison:
    nan = math.nan
    left, right = (float(v.mean()) if v.size else nan for v in (a, b))
    return Comparison(name, int(min(a.size, b.size)), left, right, nan, nan, nan, nan, nan, nan, nan)


def power(n: int, effect: float = MEDIUM, paired: bool = True, alpha: float = ALPHA) -> float:
    """Power of the two-sided t test at ``alpha`` to detect a standardised ``effect`` with ``n``
    seeds (paired: n pairs, d_z; independent: n per group, Cohen's d), from the noncentral t.
    The permutation tests used here have about the power of the t test they stand in for."""
    if n < 2:
        return math.nan
    df, ncp = (n - 1, effect * math.sqrt(n)) if paired else (2 * n - 2, effect * math.sqrt(n / 2))
    crit = stats.t.ppf(1 - alpha / 2, df)
    p = float(stats.nct.sf(crit, df, ncp) + stats.nct.cdf(-crit, df, ncp))
    return p if math.isfinite(p) else 1.0  # scipy's tail is NaN only far past the critical value, where power is 1


def detectable_effect(n: int, paired: bool = True, target: float = 0.8, alpha: float = ALPHA) -> float:
    """The smallest standardised effect found with probability ``target`` by ``n`` seeds."""
    if n < 2:
        return math.nan
    return float(optimize.brentq(lambda d: power(n, d, paired, alpha) - target, 1e-6, 50.0))


def seeds_for(effect: float = MEDIUM, paired: bool = True, target: float = 0.8, alpha: float = ALPHA) -> int:
    """The fewest seeds whose power to detect ``effect`` reaches ``target``."""
    n = 2
    while power(n, effect, paired, alpha) < target:
        n += 1
    return n
