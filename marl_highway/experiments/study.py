"""Studies defined by data files (scenarios/data/studies/*.toml): sweeps, brackets, a report."""

from __future__ import annotations

import itertools
import time
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..files import check_writable
from .claims import convergence_episode
from ..stats import ALPHA, MEDIUM, compare_paired, detectable_effect, power, t_interval
from .io import write_atomic, write_json
from .store import Store, column_name
from .sweep import Sweep, execute

STUDY_KEYS = {"description", "scenarios", "algorithms", "seeds", "episodes", "brackets", "sweeps", "quick"}
# Per-seed measures: (column, how it is summarised over a run's late episodes, label)
MEASURES = [
    ("collision", "mean", "collision rate"),
    ("min_ttc_s", "median", "min time-to-collision [s]"),
    ("share_ttc_below_3s", "mean", "share of steps with TTC < 3 s"),
    ("travel_time_s", "finished", "travel time of finishing episodes [s]"),
    ("convergence", "", "episodes to convergence"),
    ("delivery_ratio", "mean", "packet delivery ratio"),
    ("aoi_mean_s", "mean", "age of information [s]"),
    ("position_error_m", "mean", "table position error [m]"),
    ("cbr_mean", "mean", "channel busy ratio"),
    ("dcc_level_mean", "mean", "DCC level (0 relaxed .. 6 restrictive)"),
]


def names() -> list[str]:
    folder = resources.files("scenarios") / "data" / "studies"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def load(name: str, quick: bool = False) -> dict[str, Any]:
    if name not in names():
        raise ValueError(f"study {name!r}: allowed values are {', '.join(names())}")
    data = tomllib.loads((resources.files("scenarios") / "data" / "studies" / f"{name}.toml").read_text())
    unknown = set(data) - STUDY_KEYS
    if unknown:
        raise ValueError(f"study {name!r}: unknown keys {sorted(unknown)}; allowed: {', '.join(sorted(STUDY_KEYS))}")
    if quick:
        data.update(data.get("quick", {}))
    return data


def _grids(study: dict) -> dict[str, dict[str, list]]:
    grids = {f"bracket_{k}": {f: [v] for f, v in b.items()} for k, b in study.get("brackets", {}).items()}
    grids.update(study["sweeps"])
    return grids


def run(name: str, out: Path, quick: bool = False, workers: int | None = None, backend: str = "local",
        progress: bool = True, command: str = "") -> Path:
    study = load(name, quick)
    check_writable(out)
    grids = _grids(study)
    # Every sweep is validated before any of them runs.
    sweeps = {(sc, g): Sweep(sc, {"comms.metrics": [True], **grid}, seeds=study["seeds"], episodes=study["episodes"],
                             algorithms=tuple(study["algorithms"]))
              for sc in study["scenarios"] for g, grid in grids.items()}
    t0 = time.perf_counter()
    data = {}
    for (sc, g), sweep in sweeps.items():
        db = out / sc / f"{g}.sqlite"
        execute(sweep, db, backend=backend, workers=workers, progress=progress)
        store = Store(db)
        columns, rows = store.episodes()
        store.close()
        data[sc, g] = (columns, rows)
    wall = time.perf_counter() - t0
    summary = summarise(data, grids, study)
    from ..plots.comm import all_figures
    from .channels import DENSITIES_VEH_PER_KM, measure_aoi, measure_channels, measure_density

    densities = measure_density(30, DENSITIES_VEH_PER_KM[::2]) if quick else measure_density()
    per_km = {sc: _per_km(sc) for sc in study["scenarios"]}
    all_figures(summary, data, grids, study, MEASURES, measure_channels(), measure_aoi(), densities, per_km, out)
    meta = {"study": name, "quick": quick, "command": command, "package_version": __version__, "wall_s": round(wall, 1),
            "scenarios": study["scenarios"], "algorithms": study["algorithms"], "seeds": study["seeds"],
            "episodes": study["episodes"], "grids": grids,
            "density_road": {"cbr": {d: r["cbr"] for d, r in densities.items()},
                             "cbr_dcc": {d: r["cbr_dcc"] for d, r in densities.items()},
                             "pdr_model_max_gap": {d: _model_gap(r) for d, r in densities.items()}}}
    write_json(out / "study.json", meta)
    write_atomic(out / "report.md", report(summary, grids, study, meta, per_km))
    return out / "report.md"


def _per_km(scenario: str) -> float:
    """Vehicles per km of a scenario's spread traffic for each vehicle per lane."""
    import scenarios

    sc = scenarios.load(scenario)
    return sc.road.lanes / ((sc.road.finish_m - sc.traffic.spawn_start_m) / 1000.0)


def _model_gap(row: dict) -> float:
    """The largest gap between the simulated delivery ratio and the load-aware model's, over
    the distance bins with at least 50 attempts."""
    from comms.load import loaded_reception

    ok = row["attempts"] >= 50
    model = loaded_reception(row["channel"], row["load"], row["senders_per_m"], row["dt_s"], row["centres"][ok])
    return float(np.max(np.abs(row["ratio"][ok] - model), initial=0.0))


def _late(episodes: int) -> int:
    return max(1, min(50, episodes // 4))


def per_seed(columns: list[str], rows: list[tuple], params: dict, algorithm: str,
             episodes: int) -> dict[str, np.ndarray]:
    """Each measure per seed for one level of one sweep and one algorithm."""
    col = {c: i for i, c in enumerate(columns)}
    pick = [r for r in rows if r[col["algorithm"]] == algorithm and
            all(r[col[column_name(k)]] == v for k, v in params.items())]
    seeds = sorted({r[col["seed"]] for r in pick})
    late = _late(episodes)
    out = {m: np.full(len(seeds), np.nan) for m, _, _ in MEASURES}
    for k, seed in enumerate(seeds):
        mine = sorted((r for r in pick if r[col["seed"]] == seed), key=lambda r: r[col["episode"]])
        last = mine[-late:]
        for m, how, _ in MEASURES:
            if m == "convergence":
                out[m][k] = convergence_episode(np.array([[r[col["collision"]] for r in mine]]))[0]
                continue
            vals = np.array([np.nan if r[col[m]] is None else r[col[m]] for r in last], dtype=float)
            if how == "finished":
                vals = vals[np.array([r[col["reached"]] for r in last]) == 1]
            if how == "median":
                vals = np.minimum(vals, 60.0)  # "never closing" (inf) counts as 60 s
            vals = vals[np.isfinite(vals)]
            if vals.size:
                out[m][k] = np.median(vals) if how == "median" else vals.mean()
    return out


def summarise(data, grids, study) -> dict:
    """(scenario, sweep, algorithm) -> list of (level params, per-seed measures)."""
    out = {}
    for (sc, g), (columns, rows) in data.items():
        grid = grids[g]
        keys = [k for k, v in grid.items() if len(v) > 1] or list(grid)
        for algorithm in study["algorithms"]:
            levels = []
            for combo in itertools.product(*(grid[k] for k in keys)):
                values = dict(zip(keys, combo))
                levels.append((values, per_seed(columns, rows, values, algorithm, study["episodes"])))
            out[sc, g, algorithm] = levels
    return out


def _ci(values: np.ndarray) -> tuple[float, float]:
    """Mean over seeds and the half-width of its t interval (95 %)."""
    mean, lo, hi = t_interval(values)
    return mean, (hi - mean if np.isfinite(hi) else float("nan"))


def _fmt(mean: float, half: float) -> str:
    if not np.isfinite(mean):
        return "n/a"
    return f"{mean:.2f}" + (f" +- {half:.2f}" if np.isfinite(half) else "")


def _diff(c) -> str:
    """A paired comparison in words: the difference with its interval, the effect, p."""
    return (f"difference {c.difference:+.2f} [{c.difference_lo:+.2f}, {c.difference_hi:+.2f}], "
            f"d_z = {c.effect:.2f}, p = {c.p:.3f}, {c.n} paired seeds")


def _breakdown(levels, perfect, key: str, cpm: bool) -> str:
    """The highest level of ``key`` whose late collision rate is above perfect communication
    (paired, p < ALPHA), in words."""
    mine = sorted(((p[key], m) for p, m in levels if p.get("comms.cpm") == cpm), key=lambda t: -t[0])
    for value, m in mine:
        c = compare_paired(m["collision"], perfect)
        if c.difference > 0 and c.p < ALPHA:
            return f"from {key} = {value:g} down ({_diff(c)})"
    return "at no swept level"


def _cpm_effects(levels, key: str, scale: float = 1.0, unit: str = "") -> str:
    """CPM on against off at each level of ``key``: the paired difference of the late collision rate."""
    off = {p[key]: m for p, m in levels if not p.get("comms.cpm")}
    parts = []
    for p, m in sorted(((p, m) for p, m in levels if p.get("comms.cpm")), key=lambda t: t[0][key]):
        if p[key] in off:
            c = compare_paired(m["collision"], off[p[key]]["collision"])
            parts.append(f"{p[key] * scale:.3g}{unit}: {c.difference:+.2f} (p = {c.p:.3f})")
    return "; ".join(parts)


def report(summary, grids, study, meta, per_km: dict | None = None) -> str:
    lines = [f"# Study: {meta['study']}{' (quick)' if meta['quick'] else ''}", "",
             f"- command: `{meta['command']}`", f"- package version: {meta['package_version']}",
             f"- scenarios {meta['scenarios']}, algorithms {meta['algorithms']}, {meta['seeds']} seeds x "
             f"{meta['episodes']} episodes per cell; wall time {meta['wall_s']} s",
             f"- every measure is per seed over the last {_late(study['episodes'])} episodes, then mean +- 95 % "
             "interval over seeds (1.96 standard errors); TTC is to the vehicle ahead in the ego's lane; age of "
             "information is over every neighbour in range (heard or not, expired or not), position error over "
             "the table entries present, delivery ratio over all links in range",
             f"- comparisons are paired over seeds (seed s gives every cell the same traffic and exploration "
             f"stream): sign-flip permutation tests with bootstrap intervals; with {meta['seeds']} seeds a paired "
             f"test finds a medium effect (d_z = {MEDIUM}) with power {power(meta['seeds']):.2f} at "
             f"alpha = {ALPHA}, and an effect of d_z = {detectable_effect(meta['seeds']):.2f} with power 0.8", ""]
    lines += ["## Findings", ""]
    for sc in study["scenarios"]:
        for algorithm in study["algorithms"]:
            perfect = summary.get((sc, "bracket_perfect", algorithm))
            sensors = summary.get((sc, "bracket_sensors_only", algorithm))
            loss = summary.get((sc, "loss", algorithm))
            if perfect and sensors:
                c = compare_paired(sensors[0][1]["collision"], perfect[0][1]["collision"])
                lines.append(f"- **{sc}, {algorithm}**: late collision rate with sensors only "
                             f"{_fmt(*_ci(sensors[0][1]['collision']))} vs perfect communication "
                             f"{_fmt(*_ci(perfect[0][1]['collision']))} ({_diff(c)}).")
            if perfect and loss:
                broken = None
                for params, seeds in loss:
                    c = compare_paired(seeds["collision"], perfect[0][1]["collision"])
                    if c.difference > 0 and c.p < ALPHA:
                        broken = (params, c)
                        break
                lines.append("  - decisions break down (late collision rate above perfect communication, "
                             f"p < {ALPHA}) " + (f"from {broken[0]} on ({_diff(broken[1])})" if broken else
                                                 "nowhere within the swept loss range"))
            pen, dens = summary.get((sc, "penetration_cpm", algorithm)), summary.get((sc, "density_cpm", algorithm))
            if perfect and pen:
                for cpm in (False, True):
                    lines.append(f"  - penetration (sensors 60 m), CPM {'on' if cpm else 'off'}: decisions break down "
                                 f"{_breakdown(pen, perfect[0][1]['collision'], 'comms.penetration', cpm)}")
                lines.append("  - CPM on against off, late collision rate by penetration: "
                             + _cpm_effects(pen, "comms.penetration"))
            if dens:
                lines.append("  - CPM on against off, late collision rate by density (half equipped): "
                             + _cpm_effects(dens, "traffic.n_per_lane", (per_km or {}).get(sc, 1.0), " veh/km"))
            spreads = []
            for g in grids:
                if g.startswith("bracket_") or (sc, g, algorithm) not in summary:
                    continue
                means = [_ci(s["collision"])[0] for _, s in summary[sc, g, algorithm]]
                means = [m for m in means if np.isfinite(m)]
                if means:
                    spreads.append((max(means) - min(means), g))
            if spreads:
                spreads.sort(reverse=True)
                ranked = ", ".join(f"{g} ({s:.2f})" for s, g in spreads)
                lines.append("  - spread of the late collision rate across each sweep's levels, largest first: "
                             + ranked)
    for g, grid in grids.items():
        lines += ["", f"## {g}", "", f"Grid: `{grid}`", ""]
        header = "| scenario | algorithm | level | " + " | ".join(label for _, _, label in MEASURES) + " |"
        lines += [header, "|" + "---|" * (3 + len(MEASURES))]
        for sc in study["scenarios"]:
            for algorithm in study["algorithms"]:
                for params, seeds in summary.get((sc, g, algorithm), []):
                    cells = " | ".join(_fmt(*_ci(seeds[m])) for m, _, _ in MEASURES)
                    lines.append(f"| {sc} | {algorithm} | {params} | {cells} |")
    road = meta.get("density_road")
    if road:
        lines += ["", "## Channel load by density", "",
                  "A four-lane road, traffic spread over 2.96 km at 20 m/s, 10 Hz beacons of 300 bytes at 6 Mbit/s, "
                  "WINNER+ B1 cut off at 500 m, carrier sense 300 m (`experiments/channels.py`).", "",
                  "| vehicles / km | mean CBR, DCC off | mean CBR, reactive DCC | largest gap, simulated delivery "
                  "ratio against the load-aware model |", "|---|---|---|---|"]
        for d in road["cbr"]:
            lines.append(f"| {d:g} | {road['cbr'][d]:.3f} | {road['cbr_dcc'][d]:.3f} | "
                         f"{road['pdr_model_max_gap'][d]:.3f} |")
    lines += ["", "## Figures", "", "![metrics against loss](metrics_vs_loss.png)",
              "![loss x latency](heatmap_loss_latency.png)", "![delivery vs distance](pdr_vs_distance.png)",
              "![age of information](aoi_cdf.png)", "![learning curves](learning_curves_loss.png)",
              "![delivery by density](pdr_by_density.png)", "![channel load by density](cbr_vs_density.png)",
              "![collisions against penetration and density](collisions_vs_penetration.png)", ""]
    return "\n".join(lines)
