"""The paper's claims as computed comparisons over seeds, each with a test and a verdict."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..stats import ALPHA, compare_independent, compare_paired

WINDOW = 10      # collision-free episodes in a row that count as "learnt to avoid collisions"
EARLY = 20       # "at first": the first episodes
LATE = 50        # the last episodes, where a learnt policy is judged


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
        c = (compare_paired if self.paired else compare_independent)(self.left_values, self.right_values)
        if c.n < 2 or np.isnan(c.p):
            verdict = "inconclusive (no data)"
        elif c.difference == 0 or c.p >= ALPHA:
            verdict = "inconclusive"
        elif np.sign(c.difference) == self.direction:
            verdict = "holds"
        else:
            verdict = "does not hold"
        return {"claim": self.text, "measure": self.measure, "left": self.left, "right": self.right,
                **c.as_dict(), "paired": self.paired, "verdict": verdict}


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
    """Per configuration: collision rate of the first vs last LATE training episodes, the
    greedy evaluations' late collision rate, the share of seeds that converge, and the
    learnt travel time."""
    rows = []
    for lab in _labels(results):
        coll = results.matrix("collision", lab)
        first, last = coll[:, :LATE].mean(axis=1), coll[:, -LATE:].mean(axis=1)
        c = compare_paired(last, first)
        tt = late_mean(results.matrix("travel_time_s", lab), results.matrix("reached", lab))
        greedy = results.matrix("collision", lab, phase="eval")
        late_eval = greedy[:, -max(1, greedy.shape[1] // 4):].mean(axis=1) if greedy.size else np.full(1, np.nan)
        rows.append({"label": lab, "collision_first": float(first.mean()), "collision_last": float(last.mean()),
                     "difference": c.difference, "difference_lo": c.difference_lo, "difference_hi": c.difference_hi,
                     "effect": c.effect, "p": c.p, "improved": bool(c.difference < 0 and c.p < ALPHA),
                     "converged": float(np.mean(convergence_episode(coll) <= coll.shape[1])),
                     "eval_collision_last": float(np.nanmean(late_eval)) if np.isfinite(late_eval).any()
                     else float("nan"),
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
