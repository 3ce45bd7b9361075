"""The paper's Figures 2-6, recomputed: mean over seeds with a 95 % t band (the paper shows single runs)."""

from __future__ import annotations

import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..files import save_figure
from ..stats import t_half_width

SMOOTH = 5  # episodes in the moving average drawn
COLOURS = {"qlearning-n5": "tab:blue", "sarsa-n5": "tab:orange", "sarsa-n10": "tab:red",
           "sarsa-n5-eps0.9": "tab:green", "sarsa-n5-eps-fixed": "tab:purple", "dyna_q-n5": "tab:gray"}
NAMES = {"qlearning-n5": "Q-learning, n = 5", "sarsa-n5": "Sarsa, n = 5", "sarsa-n10": "Sarsa, n = 10",
         "sarsa-n5-eps0.9": "Sarsa, eps = 0.1*0.9^t", "sarsa-n5-eps-fixed": "Sarsa, eps = 0.1",
         "dyna_q-n5": "Dyna-Q, n = 5"}


def smooth(x: np.ndarray) -> np.ndarray:
    """Centred moving mean over SMOOTH episodes; at the ends, over the episodes there are."""
    kernel = np.ones(min(SMOOTH, x.shape[-1]))  # "same" convolution keeps the length only if the kernel fits
    out = []
    for row in x:
        ok = np.isfinite(row)
        total = np.convolve(np.where(ok, row, 0.0), kernel, mode="same")
        count = np.convolve(ok.astype(float), kernel, mode="same")
        out.append(np.divide(total, count, out=np.full_like(total, np.nan), where=count > 0))
    return np.array(out)


def _band(ax, values: np.ndarray, label: str, bounds: tuple[float, float] | None = None) -> None:
    """Mean over seeds of the smoothed per-episode values, with the t interval of the mean (95 %)."""
    v = smooth(values)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an episode no seed has a value for
        mean = np.nanmean(v, axis=0)
    half = np.nan_to_num(t_half_width(v, axis=0))
    lo, hi = mean - half, mean + half
    if bounds:
        lo, hi = np.clip(lo, *bounds), np.clip(hi, *bounds)
    ep = np.arange(1, mean.size + 1)
    ax.plot(ep, mean, color=COLOURS.get(label), label=NAMES.get(label, label), lw=1.6)
    ax.fill_between(ep, lo, hi, color=COLOURS.get(label), alpha=0.2, lw=0)


def _panel(results, labels, column, ylabel, title, bounds=None):
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for lab in labels:
        _band(ax, results.matrix(column, lab), lab, bounds)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
    return fig


def fig2_collisions(results):
    return _panel(results, ["qlearning-n5", "sarsa-n5", "dyna_q-n5"], "collision",
                  f"collision rate ({SMOOTH}-episode mean)", "Fig. 2: collisions, Q-learning vs Sarsa (n = 5)", (0, 1))


def fig3_distance_time(results):
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, column, ylabel in [(axes[0], "distance_m", "travel distance [m]"),
                               (axes[1], "travel_time_s", "consumed time [s]")]:
        for lab in ["qlearning-n5", "sarsa-n5", "dyna_q-n5"]:
            _band(ax, results.matrix(column, lab), lab)
        ax.set_xlabel("episode")
        ax.set_ylabel(f"{ylabel} ({SMOOTH}-episode mean)")
        ax.grid(alpha=0.3)
    axes[0].legend(frameon=False)
    fig.suptitle("Fig. 3: travel distance and consumed time, Q-learning vs Sarsa (n = 5)")
    return fig


def fig4_collisions_n(results):
    return _panel(results, ["sarsa-n5", "sarsa-n10"], "collision", f"collision rate ({SMOOTH}-episode mean)",
                  "Fig. 4: Sarsa collisions, n = 5 vs n = 10", (0, 1))


def fig5_acceleration(results):
    """The realised acceleration (eq. (2)) along the traced episode, every seed (thin) and seed 0 (bold)."""
    from ..experiments.rows import TRACE_COLUMNS

    col = {c: i for i, c in enumerate(TRACE_COLUMNS)}
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for ax, lab in zip(axes, ["sarsa-n5", "sarsa-n10"]):
        rows = [r for r in results.traces if r[col["label"]] == lab]
        for seed in sorted({r[col["seed"]] for r in rows}):
            tr = [r for r in rows if r[col["seed"]] == seed]
            t = [r[col["t_s"]] for r in tr]
            a = [r[col["a_mps2"]] for r in tr]
            ax.step(t, a, where="post", color=COLOURS[lab], lw=2.0 if seed == 0 else 0.6,
                    alpha=1.0 if seed == 0 else 0.35)
        episode = rows[0][col["episode"]] if rows else "-"
        ax.set_ylabel("acceleration [m/s^2]")
        ax.set_title(f"{NAMES[lab]}: episode {episode} (bold: seed 0)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Fig. 5: acceleration in Sarsa, n = 5 vs n = 10")
    fig.tight_layout()
    return fig


def fig6_epsilon(results):
    return _panel(results, ["sarsa-n5-eps0.9", "sarsa-n5-eps-fixed", "sarsa-n5"], "collision",
                  f"collision rate ({SMOOTH}-episode mean)", "Fig. 6: Sarsa collisions for different epsilon", (0, 1))


FIGURES = {"fig2_collisions.png": fig2_collisions, "fig3_distance_time.png": fig3_distance_time,
           "fig4_collisions_n.png": fig4_collisions_n, "fig5_acceleration.png": fig5_acceleration,
           "fig6_epsilon.png": fig6_epsilon}


def all_figures(results, out_dir: Path) -> None:
    for name, make in FIGURES.items():
        fig = make(results)
        save_figure(fig, out_dir / name)
        plt.close(fig)
