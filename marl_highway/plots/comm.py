"""Figures of a communication-degradation study; each takes data and returns a figure."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import comms

from ..files import save_figure
from ..stats import t_interval
from .paper import smooth

LINESTYLES = ["-", "--", "-.", ":"]


def _mean_ci(v):
    """Mean and the t interval's half-width over seeds."""
    mean, lo, hi = t_interval(v)
    return mean, (hi - mean if np.isfinite(hi) else 0.0)


def metrics_vs_loss(summary, study, measures):
    """``measures``: (column, how summarised, label) per panel, as ``study.MEASURES``."""
    fig, axes = plt.subplots(2, 4, figsize=(16, 7))
    k = 0
    for sc in study["scenarios"]:
        for algorithm in study["algorithms"]:
            levels = summary.get((sc, "loss", algorithm))
            if not levels:
                continue
            x = np.array([p["comms.channel.loss"] for p, _ in levels])
            colour = f"C{k}"
            for ax, (m, _, label) in zip(axes.flat, measures):
                stats = np.array([_mean_ci(s[m]) for _, s in levels])
                ax.plot(x, stats[:, 0], color=colour, label=f"{sc}, {algorithm}")
                ax.fill_between(x, stats[:, 0] - stats[:, 1], stats[:, 0] + stats[:, 1], color=colour, alpha=0.2)
                for bracket, style in (("bracket_perfect", ":"), ("bracket_sensors_only", "--")):
                    b = summary.get((sc, bracket, algorithm))
                    if b:
                        mean, _ = _mean_ci(b[0][1][m])
                        if np.isfinite(mean):
                            ax.axhline(mean, color=colour, ls=style, lw=0.9)
                ax.set_title(label, fontsize=9)
                ax.set_xlabel("i.i.d. loss")
                ax.grid(alpha=0.3)
            k += 1
    axes.flat[0].legend(fontsize=7, frameon=False, title="dotted: perfect; dashed: sensors only", title_fontsize=7)
    fig.suptitle("Measures against packet loss (mean and 95 % band over seeds)")
    fig.tight_layout()
    return fig


def heatmap_loss_latency(summary, study):
    scs, algs = study["scenarios"], study["algorithms"]
    fig, axes = plt.subplots(len(scs), len(algs), figsize=(4.5 * len(algs), 3.6 * len(scs)), squeeze=False)
    for i, sc in enumerate(scs):
        for j, algorithm in enumerate(algs):
            ax = axes[i, j]
            levels = summary.get((sc, "loss_x_latency", algorithm), [])
            losses = sorted({p["comms.channel.loss"] for p, _ in levels})
            lats = sorted({p["comms.latency_s"] for p, _ in levels})
            grid = np.full((len(lats), len(losses)), np.nan)
            for p, s in levels:
                cell = lats.index(p["comms.latency_s"]), losses.index(p["comms.channel.loss"])
                grid[cell] = _mean_ci(s["collision"])[0]
            im = ax.imshow(grid, origin="lower", cmap="magma_r", vmin=0, vmax=1, aspect="auto")
            ax.set_xticks(range(len(losses)), [f"{v:g}" for v in losses])
            ax.set_yticks(range(len(lats)), [f"{v:g}" for v in lats])
            ax.set_xlabel("loss")
            ax.set_ylabel("latency [s]")
            ax.set_title(f"{sc}, {algorithm}", fontsize=9)
            for (r, c), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=8,
                            color="white" if v > 0.5 else "black")
            fig.colorbar(im, ax=ax, label="late collision rate")
    fig.suptitle("Collision rate over loss x latency")
    fig.tight_layout()
    return fig


def pdr_vs_distance(measured: dict):
    """Delivery ratio by distance from simulation (points) over each model's analytic curve."""
    fig, ax = plt.subplots(figsize=(7, 4))
    d = np.linspace(1, 5000, 2500)
    reach = 800.0  # metres: at least this, and on to where every curve has fallen below 0.1 %
    for k, (name, (channel, centres, attempts, ratio)) in enumerate(measured.items()):
        ok = attempts >= 50
        p = channel.reception_probability(d)
        reach = max(reach, float(d[p > 1e-3].max(initial=0.0)))
        ax.plot(d, p, color=f"C{k}", lw=1.2, label=f"{name}: analytic")
        ax.plot(centres[ok], ratio[ok], "o", ms=2.5, color=f"C{k}", label=f"{name}: simulated")
    ax.set_xlim(0, min(1.1 * reach, 5000.0))
    ax.set_xlabel("sender-receiver distance [m]")
    ax.set_ylabel("packet delivery ratio")
    ax.legend(fontsize=7, frameon=False, ncol=2)
    ax.grid(alpha=0.3)
    ax.set_title("Delivery ratio against distance")
    return fig


def aoi_cdf(hists: dict):
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, hist in hists.items():
        cdf = np.cumsum(hist) / max(hist.sum(), 1)
        ax.step(np.arange(hist.size) * comms.metrics.AGE_BIN_S, cdf, where="post", label=label)
    ax.set_xlim(0, 12)
    ax.set_xlabel("age of information [s]")
    ax.set_ylabel("CDF over table entries and steps")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    ax.set_title("Age of information")
    return fig


def learning_curves(data, study, grids):
    sc, algorithm = study["scenarios"][0], study["algorithms"][0]
    columns, rows = data[sc, "loss"]
    col = {c: i for i, c in enumerate(columns)}
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, loss in enumerate(grids["loss"]["comms.channel.loss"]):
        pick = [r for r in rows if r[col["algorithm"]] == algorithm and r[col["comms_channel_loss"]] == loss]
        seeds = sorted({r[col["seed"]] for r in pick})
        curve = np.full((len(seeds), study["episodes"]), np.nan)
        for r in pick:
            curve[seeds.index(r[col["seed"]]), r[col["episode"]] - 1] = r[col["collision"]]
        ax.plot(np.arange(1, study["episodes"] + 1), np.nanmean(smooth(curve), axis=0), color=f"C{k}",
                label=f"loss {loss:g}")
    ax.set_xlabel("episode")
    ax.set_ylabel("collision rate (5-episode mean)")
    ax.set_title(f"Learning curves per loss level: {sc}, {algorithm}")
    ax.legend(frameon=False, fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def pdr_by_density(measured: dict):
    """Delivery ratio by distance with hidden terminals, per density (points), over the
    load-aware model's curve (lines) and the radio's alone (dashed)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    d = np.linspace(1, 600, 600)
    for k, (density, row) in enumerate(measured.items()):
        ok = row["attempts"] >= 50
        model = comms.load.loaded_reception(row["channel"], row["load"], row["senders_per_m"], row["dt_s"], d)
        ax.plot(d, model, color=f"C{k}", lw=1.2, label=f"{density:g} veh/km: model")
        ax.plot(row["centres"][ok], row["ratio"][ok], "o", ms=2.5, color=f"C{k}",
                label=f"{density:g} veh/km: simulated")
    if measured:
        ax.plot(d, next(iter(measured.values()))["channel"].reception_probability(d), "k--", lw=0.8,
                label="radio alone (no load)")
    ax.set_xlabel("sender-receiver distance [m]")
    ax.set_ylabel("packet delivery ratio")
    ax.set_title("WINNER+ B1 with hidden terminals, 10 Hz beacons")
    ax.legend(fontsize=7, frameon=False, ncol=2)
    ax.grid(alpha=0.3)
    return fig


def cbr_vs_density(measured: dict):
    """Mean channel busy ratio against density, without and with reactive DCC, over DCC's thresholds."""
    fig, ax = plt.subplots(figsize=(6, 4))
    dens = np.array(list(measured), dtype=float)
    for key, label, style in (("cbr", "DCC off", "o-"), ("cbr_dcc", "reactive DCC", "s-")):
        ax.plot(dens, [row[key] for row in measured.values()], style, label=label)
    for threshold in comms.load.DCC_THRESHOLDS:
        ax.axhline(threshold, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel("density [vehicles / km]")
    ax.set_ylabel("mean channel busy ratio")
    ax.set_title("Channel load, 10 Hz beacons (grey: DCC thresholds)")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    return fig


def collisions_vs_penetration(summary, study, per_km: dict):
    """Late collision rate against penetration and against density, without and with CPM;
    ``per_km[scenario]``: vehicles per km for each vehicle per lane."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for ax, grid, key, xlabel in ((axes[0], "penetration_cpm", "comms.penetration", "market penetration"),
                                  (axes[1], "density_cpm", "traffic.n_per_lane", "density [vehicles / km]")):
        k = 0
        for sc in study["scenarios"]:
            for algorithm in study["algorithms"]:
                levels = summary.get((sc, grid, algorithm))
                if not levels:
                    continue
                for cpm, style in ((False, "o-"), (True, "s--")):
                    mine = sorted((p[key], _mean_ci(m["collision"])) for p, m in levels if p.get("comms.cpm") == cpm)
                    if not mine:
                        continue
                    x = np.array([v for v, _ in mine], dtype=float)
                    if key == "traffic.n_per_lane":
                        x = x * per_km[sc]
                    mean = np.array([c[0] for _, c in mine])
                    half = np.array([c[1] for _, c in mine])
                    ax.errorbar(x, mean, yerr=half, fmt=style, color=f"C{k}", capsize=2, ms=4,
                                label=f"{sc}, {algorithm}, CPM {'on' if cpm else 'off'}")
                k += 1
        ax.set_xlabel(xlabel)
        ax.set_ylabel("late collision rate (95 % t interval)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, frameon=False)
    axes[0].set_title("Against penetration (sensors 60 m)")
    axes[1].set_title("Against density (half equipped, sensors 60 m)")
    fig.tight_layout()
    return fig


def all_figures(summary, data, grids, study, measures, channels: dict, ages: dict, densities: dict,
                per_km: dict, out: Path) -> None:
    """The study's figures; ``channels``, ``ages`` and ``densities`` as ``experiments.channels``
    measures them."""
    figures = {"metrics_vs_loss.png": lambda: metrics_vs_loss(summary, study, measures),
               "heatmap_loss_latency.png": lambda: heatmap_loss_latency(summary, study),
               "pdr_vs_distance.png": lambda: pdr_vs_distance(channels),
               "aoi_cdf.png": lambda: aoi_cdf(ages),
               "learning_curves_loss.png": lambda: learning_curves(data, study, grids),
               "pdr_by_density.png": lambda: pdr_by_density(densities),
               "cbr_vs_density.png": lambda: cbr_vs_density(densities),
               "collisions_vs_penetration.png": lambda: collisions_vs_penetration(summary, study, per_km)}
    for name, make in figures.items():
        fig = make()
        save_figure(fig, out / name)
        plt.close(fig)
