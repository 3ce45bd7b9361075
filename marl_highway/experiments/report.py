"""report.md: what the run measured, claim by claim; every number is computed from the results."""

from __future__ import annotations

import json
import math
from pathlib import Path

import scenarios

from .claims import LATE, WINDOW, learning_checks, paper_claims, per_seed
from ..stats import ALPHA, MEDIUM, detectable_effect, power
from .io import write_atomic
from .train import kinematic_minimum_s


def fmt(x: float, digits: int = 2) -> str:
    """A number for a report table; "n/a" for None or NaN."""
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def render(results) -> str:
    meta = results.meta
    first = meta["runs"][0]["scenario"]
    kin_min = kinematic_minimum_s(scenarios.Scenario.from_dict(first))
    claims = paper_claims(results)
    checks = learning_checks(results, kin_min)
    lines = [
        "# Replication of Liu et al., RL decision-making for a V-CPS", "",
        f"- command: `{meta['command']}`",
        f"- package version: {meta['package_version']}",
        f"- seeds: {meta['seeds']}; episodes per run: {meta['episodes']}; variants: {meta['variants'] or 'none'}",
        f"- wall time: {meta['wall_s']} s on {meta['workers']} workers; engine: "
        f"{', '.join(sorted({r.get('engine', 'env') for r in meta['runs']}))}",
        f"- power: with {len(meta['seeds'])} seeds a paired comparison finds a medium effect (d_z = {MEDIUM}) with "
        f"probability {fmt(power(len(meta['seeds'])))} at alpha = {ALPHA} (an effect of "
        f"{fmt(detectable_effect(len(meta['seeds'])))} with 0.8); an unpaired one (n = 5 vs 10) with "
        f"{fmt(power(len(meta['seeds']), paired=False))}",
        "- configurations (scenario configs in full in `run.json`):", "",
        "| run | algorithm | epsilon | alpha | discount | traffic | scenario |", "|---|---|---|---|---|---|---|",
    ]
    for r in meta["runs"]:
        lines.append(f"| {r['label']} | {r['algorithm']} | {r['epsilon']} | {r['alpha']} | {r['discount']} | "
                     f"{r['traffic']} | {r['scenario']['name']} (n = {r['scenario']['traffic']['n_per_lane']}) |")
    holds = sum(c["verdict"] == "holds" for c in claims)
    lines += [
        "", "## The paper's claims", "",
        f"{holds} of {len(claims)} claims hold in this run. Verdicts: *holds* when the difference has the "
        f"paper's sign and p < {ALPHA}; *does not hold* when it has the opposite sign and p < {ALPHA}; "
        "*inconclusive* otherwise. Means are over seeds; the same seed gives every algorithm the same "
        "traffic, so algorithm comparisons are paired (n = 5 against n = 10 is not). Intervals are 95 % "
        "percentile bootstraps over seeds; the effect is d_z (paired) or Hedges' g (unpaired).", "",
        "| claim | measure | left | right | left mean | right mean | difference [95 % CI] | effect [95 % CI] | p | n "
        "| test | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c['claim']} | {c['measure']} | {c['left']} | {c['right']} | {fmt(c['left_mean'])} | "
                     f"{fmt(c['right_mean'])} | {fmt(c['difference'])} [{fmt(c['difference_lo'])}, "
                     f"{fmt(c['difference_hi'])}] | {fmt(c['effect'])} [{fmt(c['effect_lo'])}, "
                     f"{fmt(c['effect_hi'])}] | "
                     f"{fmt(c['p'], 3)} | {c['n']} | {c['test']} | **{c['verdict']}** |")
    lines += [
        "", "## Does learning happen?", "",
        f"Collision rate in the first vs the last {LATE} training episodes (paired over seeds), the share of "
        f"seeds that converge ({WINDOW} collision-free episodes in a row), the collision rate of the last quarter "
        "of the greedy evaluation episodes (epsilon 0, no updates, one every 10 training episodes), and the "
        f"mean travel time of finishing episodes among the last {LATE} against the kinematic minimum "
        f"({fmt(kin_min, 1)} s: accelerating whenever possible on an empty road).", "",
        "| run | collisions, first 50 | collisions, last 50 | last - first [95 % CI] | p | fewer collisions? | "
        "seeds converged | greedy collisions, late | travel time [s] | / minimum |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        lines.append(f"| {c['label']} | {fmt(c['collision_first'])} | {fmt(c['collision_last'])} | "
                     f"{fmt(c['difference'])} [{fmt(c['difference_lo'])}, {fmt(c['difference_hi'])}] | "
                     f"{fmt(c['p'], 3)} | "
                     f"{'yes' if c['improved'] else 'no'} | {fmt(c['converged'])} | {fmt(c['eval_collision_last'])} | "
                     f"{fmt(c['travel_time_s'], 1)} | {fmt(c['vs_minimum'])} |")
    lines += ["", "## Convergence per seed", "",
              f"Convergence episode: the first of {WINDOW} collision-free episodes in a row.", ""]
    for lab in dict.fromkeys(r.label for r in results.episodes):
        rows = per_seed(results, lab)
        never = [r for r in rows if r["convergence_episode"] is None]
        conv = ", ".join(f"{r['seed']}: {r['convergence_episode'] or 'never'}" for r in rows)
        lines.append(f"- **{lab}**: {conv}")
        for r in never:
            lines.append(f"  - seed {r['seed']} never converges: {r['reason']}")
    lines += ["", "## Figures", "", "![Fig. 2](fig2_collisions.png)", "![Fig. 3](fig3_distance_time.png)",
              "![Fig. 4](fig4_collisions_n.png)", "![Fig. 5](fig5_acceleration.png)", "![Fig. 6](fig6_epsilon.png)"]
    replays = results.meta.get("replays") or {}
    if replays:
        lines += ["", "## Replays", "", f"The last training episode of seed {results.meta['seeds'][0]} in each "
                  "configuration, recorded through the env (the same episode as the run's): an interactive page "
                  "that opens offline, and its trace (NPZ + JSON).", ""]
        lines += [f"- **{lab}**: [{page}]({page})" for lab, page in replays.items()]
    lines += ["", "## Claims as data", "", "```json", json.dumps(claims, indent=1), "```", ""]
    return "\n".join(lines)


def write_report(results, path: Path) -> None:
    write_atomic(path, render(results))
