"""The paper's claims as computed comparisons over seeds, each with a test and a verdict."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

WINDOW = 10      # collision-free episodes in a row that count as "learnt to avoid collisions"
EARLY = 20       # "at first": the first episodes
LATE = 50        # the last episodes, where a learnt policy is judged
ALPHA = 0.05     # significance level of every test
PERMUTATIONS = 20_000


def convergence_episode(collision: np.ndarray) -> np.ndarray:
    """Per seed, the first episode that starts WINDOW collision-free episodes in a row;
    episodes + 1 (censored) where that never happens."""
    seeds, n = collision.shape
    out = np.full(seeds, n + 1.0)
    for s in range(seeds):
        free = np.convolve(collision[s] == 0, np.ones(WINDOW, dtype=int), mode="valid") == WINDOW
        hits = np.flatnonzero(free)
        if hits.size:
            out[s] = hits[0] + 1
    return out


def first_episode(flag: np.ndarray) -> np.ndarray:
    """Per seed, the first episode where ``flag`` holds; episodes + 1 where it never does."""
    seeds, n = flag.shape
    return np.array([np.flatnonzero(f)[0] + 1.0 if f.any() else n + 1.0 for f in flag])


def late_mean(values: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Per seed, the mean over the last LATE episodes (only where ``mask``); NaN if none."""
    v = values[:, -LATE:].astype(float)
    if mask is not None:
        v = np.where(mask[:, -LATE:] == 1, v, np.nan)
    with np.errstate(invalid="ignore"):
        counts = np.sum(~np.isnan(v), axis=1)
        return np.where(counts > 0, np.nansum(v, axis=1) / np.maximum(counts, 1), np.nan)


def paired_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float, int]:
    """Sign-flip permutation test of mean(a - b) = 0 over seeds present in both (two-sided).

    Exact (every sign pattern) up to 16 pairs, else PERMUTATIONS seeded draws.
    Returns (mean difference, p, pairs used).
    """
    d = a - b
    d = d[~np.isnan(d)]
    if d.size == 0:
        return float("nan"), float("nan"), 0
    observed = abs(d.mean())
    if d.size <= 16:
        signs = np.array(list(itertools.product([1, -1], repeat=d.size)))
    else:
        signs = np.random.default_rng(0).choice([1, -1], size=(PERMUTATIONS, d.size))
    stats = np.abs((signs * d).mean(axis=1))
    return float(d.mean()), float(np.mean(stats >= observed - 1e-12)), int(d.size)


def two_sample_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float, int]:
    """Permutation test of mean(a) = mean(b) for independent samples (two-sided, seeded)."""
    a, b = a[~np.isnan(a)], b[~np.isnan(b)]
    if a.size == 0 or b.size == 0:
        return float("nan"), float("nan"), 0
    pooled = np.concatenate([a, b])
    observed = abs(a.mean() - b.mean())
    rng = np.random.default_rng(0)
    perms = np.array([rng.permutation(pooled) for _ in range(PERMUTATIONS)])
    stats = np.abs(perms[:, :a.size].mean(axis=1) - perms[:, a.size:].mean(axis=1))
    return float(a.mean() - b.mean()), float(np.mean(stats >= observed - 1e-12)), int(min(a.size, b.size))


@dataclass
class Claim:
    """One of the paper's statements, the numbers measured for it, and the verdict."""

    text: str
    measure: str
    left: str
    right: str
    left_values: np.ndarray
    right_values: np.ndarray
    direction: int  # -1: the paper says left < right; +1: left > right
    paired: bool = True

    def evaluate(self) -> dict:
        test = paired_test if self.paired else two_sample_test
        diff, p, pairs = test(self.left_values, self.right_values)
        if pairs == 0 or np.isnan(p):
            verdict = "inconclusive (no data)"
        elif diff == 0 or p >= ALPHA:
            verdict = "inconclusive"
        elif np.sign(diff) == self.direction:
            verdict = "holds"
        else:
            verdict = "does not hold"
        name = "paired sign-flip permutation test" if self.paired else "two-sample permutation test"
        return {"claim": self.text, "measure": self.measure, "left": self.left, "right": self.right,
                "left_mean": float(np.nanmean(self.left_values)) if pairs else float("nan"),
                "right_mean": float(np.nanmean(self.right_values)) if pairs else float("nan"),
                "difference": diff, "p": p, "n": pairs, "test": name, "verdict": verdict}


def paper_claims(results) -> list[dict]:
    """Every claim of Section IV, computed from the results of ``replicate``."""
    m = results.matrix
    conv = {lab: convergence_episode(m("collision", lab)) for lab in _labels(results)}
    reach = {lab: m("reached", lab) for lab in _labels(results)}
    late_tt = {lab: late_mean(m("travel_time_s", lab), reach[lab]) for lab in _labels(results)}
    early_miss = {lab: 1.0 - reach[lab][:, :EARLY].mean(axis=1) for lab in _labels(results)}
    first_reach = {lab: first_episode(reach[lab] == 1) for lab in _labels(results)}
    late_coll = {lab: late_mean(m("collision", lab)) for lab in _labels(results)}
    q, s, s10, e9, ef = "qlearning-n5", "sarsa-n5", "sarsa-n10", "sarsa-n5-eps0.9", "sarsa-n5-eps-fixed"
    conv_text = f"first episode of {WINDOW} collision-free episodes in a row (censored at episodes + 1)"
    claims = [
        Claim("Q-learning needs more episodes than Sarsa to learn to avoid collisions (Fig. 2)",
              conv_text, q, s, conv[q], conv[s], +1),
        Claim("At first Q-learning may not reach the final point (1000 m), more often than Sarsa (Fig. 3)",
              f"share of the first {EARLY} episodes that do not reach the finish line",
              q, s, early_miss[q], early_miss[s], +1),
        Claim("Sarsa needs fewer episodes than Q-learning to reach the final point (Fig. 3)",
              "first episode that reaches the finish line", s, q, first_reach[s], first_reach[q], -1),
        Claim("Sarsa takes more time than Q-learning to reach the final point (Fig. 3)",
              f"mean travel time [s] of the finishing episodes among the last {LATE}",
              s, q, late_tt[s], late_tt[q], +1),
        Claim("With n = 10 Sarsa learns to avoid collisions faster than with n = 5 (Fig. 4)",
              conv_text, s10, s, conv[s10], conv[s], -1, paired=False),
        Claim("With n = 10 the consumed time is longer than with n = 5 (Fig. 4)",
              f"mean travel time [s] of the finishing episodes among the last {LATE}",
              s10, s, late_tt[s10], late_tt[s], +1, paired=False),
        Claim("Decaying epsilon 0.1*0.9^t learns to avoid collisions faster than fixed epsilon 0.1 (Fig. 6)",
              conv_text, e9, ef, conv[e9], conv[ef], -1),
        Claim("Fixed epsilon 0.1 still collides at the end of 200 episodes, more than decaying 0.1*0.9^t (Fig. 6)",
              f"collision rate in the last {LATE} episodes", ef, e9, late_coll[ef], late_coll[e9], +1),
    ]
    return [c.evaluate() for c in claims]


def learning_checks(results, kinematic_minimum_s: float) -> list[dict]:
    """Per configuration: collision rate of the first vs last 50 episodes, and learnt travel time."""
    rows = []
    for lab in _labels(results):
        coll = results.matrix("collision", lab)
        first, last = coll[:, :LATE].mean(axis=1), coll[:, -LATE:].mean(axis=1)
        diff, p, n = paired_test(last, first)
        tt = late_mean(results.matrix("travel_time_s", lab), results.matrix("reached", lab))
        rows.append({"label": lab, "collision_first": float(first.mean()), "collision_last": float(last.mean()),
                     "p": p, "improved": bool(diff < 0 and p < ALPHA),
                     "travel_time_s": float(np.nanmean(tt)) if np.isfinite(tt).any() else float("nan"),
                     "vs_minimum": float(np.nanmean(tt) / kinematic_minimum_s) if np.isfinite(tt).any()
                     else float("nan")})
    return rows


def per_seed(results, label: str) -> list[dict]:
    """Convergence episode per seed, and for seeds that never converge what they did instead."""
    coll = results.matrix("collision", label)
    stalled = results.matrix("stalled", label)
    reached = results.matrix("reached", label)
    conv = convergence_episode(coll)
    out = []
    for k, seed in enumerate(sorted({r[5] for r in results.episodes if r[0] == label})):
        row = {"seed": seed, "convergence_episode": int(conv[k]) if conv[k] <= coll.shape[1] else None}
        if row["convergence_episode"] is None:
            row["reason"] = (f"collided in {int(coll[k, -LATE:].sum())} of the last {LATE} episodes, "
                             f"stalled (step limit) in {int(stalled[k, -LATE:].sum())}, "
                             f"finished {int(reached[k, -LATE:].sum())}")
        out.append(row)
    return out


def _labels(results) -> list[str]:
    return list(dict.fromkeys(r[0] for r in results.episodes))
