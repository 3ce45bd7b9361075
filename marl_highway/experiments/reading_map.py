"""``marl-highway readings``: apply the rule that picks the default reading, then map how the
paper's claims move with the reading (one choice at a time from the default, and the full
cross of the choices that move the baseline most). Every cell goes to one sweep store."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import numpy as np

import scenarios

from .. import __version__
from ..files import check_writable
from . import readings as R
from .claims import WINDOW, learning_checks, paper_claims
from .io import save_figure, write_atomic, write_csv, write_json
from .report import fmt
from .replicate import Results, check_size
from ..stats import ALPHA, MEDIUM, detectable_effect, power
from .store import Store
from .sweep import run_cells
from .train import kinematic_minimum_s

QUICK = {"seeds": 3, "episodes": 40, "candidates": 4, "cross": 2}
FULL_CANDIDATES = 64   # readings the rule tries, in literal order, before it gives up
CROSS = 3              # choices in the full cross


def _collisions(rows: list[tuple]) -> np.ndarray:
    """(seeds, episodes) training collisions of the baseline rows of one reading."""
    res = Results(rows, [], {})
    return res.matrix("collision", R.BASELINE)


class Runner:
    def __init__(self, out: Path, seeds: int, episodes: int, backend: str, workers: int | None, progress: bool):
        self.out, self.seeds, self.episodes = out, seeds, episodes
        self.backend, self.workers, self.progress = backend, workers, progress
        self.choices = R.load()
        self.db = out / "readings.sqlite"
        self.fingerprint = {"kind": "readings", "seeds": seeds, "episodes": episodes, "package_version": __version__}

    def run(self, readings: list[R.Reading], only: str | None = None) -> dict[str, list[tuple]]:
        """Run (or find done) every reading's cells; their rows, by reading."""
        todo = []
        for reading in readings:
            name = R.reading_name(reading, self.choices)
            todo += R.cells(name, R.specs(reading, self.choices, self.episodes, only), self.seeds, self.episodes)
        counts = run_cells(todo, self.db, self.fingerprint, ["reading"], backend=self.backend, workers=self.workers,
                           progress=self.progress)
        if counts["failed"]:
            raise ValueError(f"{counts['failed']} cells failed; their tracebacks are in {self.db} (table cells); "
                             "run the command again to retry them")
        store = Store(self.db)
        try:
            return R.rows_by_reading(*store.episodes("reading", {c["params"]["reading"] for c in todo}))
        finally:
            store.close()

    def select(self, limit: int) -> tuple[R.Reading | None, list[dict]]:
        """The rule: the first reading in literal order whose baseline shows Fig. 2's behaviour.
        Candidates run a batch at a time (both cores busy); the tried ones are returned."""
        order, tried, batch = R.literal_order(self.choices)[:limit], [], 4
        for start in range(0, len(order), batch):
            group = order[start:start + batch]
            rows = self.run(group, only=R.BASELINE)
            for reading in group:
                name = R.reading_name(reading, self.choices)
                verdict = R.fig2_behaviour(_collisions(rows[name]))
                tried.append({"reading": name, "departure": R.departure(reading, self.choices), **verdict})
                if verdict["passes"]:
                    return reading, tried
        return None, tried

    def readings_to_map(self, cross: int, rows: dict[str, list[tuple]] | None = None) -> list[R.Reading]:
        """One at a time from the default, then (once those have run) the cross of the
        ``cross`` choices whose alternatives move the baseline's late collision rate most."""
        base = R.default_reading(self.choices)
        oat = [base] + [{**base, c.name: a.name} for c in self.choices for a in c.alternatives if not a.default]
        if rows is None:
            return oat
        w = R.windows(self.episodes)
        late = {name: float(_collisions(r)[:, -w:].mean()) for name, r in rows.items()}  # fig2_behaviour's "late"
        base_late = late[R.reading_name(base, self.choices)]
        effect = {c.name: max(abs(late[R.reading_name({**base, c.name: a.name}, self.choices)] - base_late)
                              for a in c.alternatives if not a.default) for c in self.choices}
        top = sorted(self.choices, key=lambda c: (-effect[c.name], self.choices.index(c)))[:cross]
        crossed = [{**base, **dict(zip([c.name for c in top], combo))}
                   for combo in itertools.product(*([a.name for a in c.alternatives] for c in top))]
        names = {R.reading_name(r, self.choices) for r in oat}
        return oat + [r for r in crossed if R.reading_name(r, self.choices) not in names]


def run(out: Path, seeds: int, episodes: int, quick: bool = False, backend: str = "local",
        workers: int | None = None, progress: bool = True, command: str = "") -> Path:
    if quick:
        seeds, episodes = QUICK["seeds"], QUICK["episodes"]
    check_size(seeds, episodes)
    check_writable(out)
    limit, cross = (QUICK["candidates"], QUICK["cross"]) if quick else (FULL_CANDIDATES, CROSS)
    runner = Runner(out, seeds, episodes, backend, workers, progress)
    t0 = time.perf_counter()
    selected, tried = runner.select(limit)
    oat = runner.readings_to_map(cross)
    rows = runner.run(oat)
    mapped = runner.readings_to_map(cross, rows)  # the one-at-a-time readings, then the cross's new ones
    rows.update(runner.run(mapped[len(oat):]))
    wall = time.perf_counter() - t0
    table = [_evaluate(r, rows[R.reading_name(r, runner.choices)], runner.choices) for r in mapped]
    meta = {"command": command, "package_version": __version__, "seeds": seeds, "episodes": episodes,
            "quick": quick, "wall_s": round(wall, 1), "database": runner.db.name,
            "selected": R.reading_name(selected, runner.choices) if selected else None,
            "tried": tried,
            "readings": {t["reading"]: R.variants(r, runner.choices) for t, r in zip(table, mapped)}}
    write_json(out / "readings.json", {**meta, "table": table})
    claims = [c["claim"] for c in table[0]["claims"]]
    write_csv(out / "readings.csv", ["reading", "departure", "baseline_late_collision", "baseline_converged",
                                     "fig2_behaviour"] + claims,
              [[t["reading"], t["departure"], t["baseline"]["late"], t["baseline"]["converged"],
                int(t["baseline"]["passes"])] + [c["verdict"] for c in t["claims"]] for t in table])
    save_figure(_figure(table, claims), out / "readings.png")
    write_atomic(out / "readings.md", _report(meta, table, claims, runner.choices))
    return out / "readings.md"


def _evaluate(reading: R.Reading, rows: list[tuple], choices: list[R.Choice]) -> dict[str, Any]:
    results = Results(rows, [], {})
    sc = scenarios.load("paper-n5", **R.scenario_fields(reading, choices))
    return {"reading": R.reading_name(reading, choices), "departure": R.departure(reading, choices),
            "baseline": R.fig2_behaviour(_collisions(rows)), "claims": paper_claims(results),
            "learning": learning_checks(results, kinematic_minimum_s(sc))}


VERDICT_COLOUR = {"holds": 2, "does not hold": 0, "inconclusive": 1, "inconclusive (no data)": 1}


def _figure(table: list[dict], claims: list[str]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    grid = np.array([[VERDICT_COLOUR[c["verdict"]] for c in t["claims"]] for t in table], dtype=float)
    late = np.array([t["baseline"]["late"] for t in table])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 0.38 * len(table) + 2.6), sharey=True,
                                 gridspec_kw={"width_ratios": [len(claims), 2.5]})
    ax.imshow(grid, cmap=ListedColormap(["tab:red", "lightgrey", "tab:green"]), vmin=0, vmax=2, aspect="auto")
    ax.set_xticks(range(len(claims)), [f"C{k + 1}" for k in range(len(claims))])
    ax.set_yticks(range(len(table)), [t["reading"] for t in table], fontsize=7)
    ax.set_title("claims C1..C8 (green holds, red does not, grey inconclusive)", fontsize=9)
    bx.barh(range(len(table)), late, color=["tab:blue" if t["baseline"]["passes"] else "tab:orange" for t in table])
    bx.set_xlim(0, 1)
    bx.set_xlabel("baseline late collision rate")
    bx.set_title("blue: shows Fig. 2's behaviour", fontsize=9)
    bx.grid(alpha=0.3, axis="x")
    return fig


def _report(meta: dict, table: list[dict], claims: list[str], choices: list[R.Choice]) -> str:
    s = meta["seeds"]
    lines = ["# Readings of the paper: the rule's pick and the map of the claims", "",
             f"- command: `{meta['command']}`", f"- package version: {meta['package_version']}",
             f"- {s} seeds x {meta['episodes']} episodes per configuration{' (quick)' if meta['quick'] else ''}; "
             f"wall time {meta['wall_s']} s; every cell in `{meta['database']}`",
             f"- power: with {s} seeds a paired comparison finds a medium effect (d_z = {MEDIUM}) with probability "
             f"{fmt(power(s))} at alpha = {ALPHA} (an effect of {fmt(detectable_effect(s))} with 0.8); an unpaired one "
             f"(n = 5 vs 10) with {fmt(power(s, paired=False))}", "",
             "## The rule", "",
             f"The default is the first reading in literal order whose baseline ({R.BASELINE}) shows Fig. 2's "
             f"behaviour: its collisions fall (the collision rate of the last {R.windows(meta['episodes'])} "
             f"episodes below that of the first {R.windows(meta['episodes'])}, paired permutation test over seeds, "
             f"p < {ALPHA}) and more than {R.MOST:.0%} of the seeds converge ({WINDOW} collision-free episodes in a "
             "row). Candidates in the order tried:", "",
             "| reading | departure | early | late | late - early [95 % CI] | p | converged | Fig. 2? |",
             "|---|---|---|---|---|---|---|---|"]
    for t in meta["tried"]:
        lines.append(f"| {t['reading']} | {t['departure']} | {fmt(t['early'])} | {fmt(t['late'])} | "
                     f"{fmt(t['difference'])} [{fmt(t['difference_lo'])}, {fmt(t['difference_hi'])}] | "
                     f"{fmt(t['p'], 3)} | "
                     f"{fmt(t['converged'])} | {'yes' if t['passes'] else 'no'} |")
    sel = meta["selected"]
    if sel is None:
        lines += ["", f"**No reading among the {len(meta['tried'])} tried shows Fig. 2's behaviour** in this run."]
    elif sel == "default":
        lines += ["", "**The rule picks the shipped default** in this run."]
    else:
        lines += ["", f"**The rule picks `{sel}` in this run, not the shipped default.**"]
    lines += ["", "## The map", "",
              "Rows: the default, each other alternative one at a time, then the cross of the choices that move the "
              "baseline's late collision rate most. Claims:", ""]
    lines += [f"- C{k + 1}: {c}" for k, c in enumerate(claims)]
    lines += ["", "| reading | departure | baseline late collisions | Fig. 2? | "
              + " | ".join(f"C{k + 1}" for k in range(len(claims))) + " |", "|---" * (4 + len(claims)) + "|"]
    for t in table:
        lines.append(f"| {t['reading']} | {t['departure']} | {fmt(t['baseline']['late'])} | "
                     f"{'yes' if t['baseline']['passes'] else 'no'} | "
                     + " | ".join(c["verdict"] for c in t["claims"]) + " |")
    lines += ["", "## How robust each claim is", "",
              "| claim | holds | does not hold | inconclusive | verdict on the default |", "|---|---|---|---|---|"]
    for k, c in enumerate(claims):
        verdicts = [t["claims"][k]["verdict"] for t in table]
        lines.append(f"| C{k + 1} | {verdicts.count('holds')} | {verdicts.count('does not hold')} | "
                     f"{sum(v.startswith('inconclusive') for v in verdicts)} | {verdicts[0]} |")
    lines += ["", "![readings x claims](readings.png)", "", "## The choices", ""]
    for c in choices:
        alts = "; ".join(f"`{a.name}`{' (default)' if a.default else ''}: departure {a.departure}, {a.why}"
                         for a in c.alternatives)
        lines.append(f"- **{c.name}** ({c.paper}): {alts}")
    return "\n".join(lines) + "\n"
