"""The paper's experiments: six configurations x seeds x episodes, run in parallel, saved as data."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import scenarios

from .. import __version__
from ..engine import training
from ..files import check_writable
from ..learners import OPTION_CLASSES, Epsilon, options_for
from ..learners.options import fields_of
from .io import write_csv, write_json
from ..stats import MEDIUM, seeds_for
from .rows import EPISODE_COLUMNS, TRACE_COLUMNS, Episode, Trace
from .train import RunSpec, check_tabular, run



def configurations(episodes: int, epsilon_per: str = "step") -> list[RunSpec]:
    """Figures 2-6 and Dyna-Q beside them; the last episode of each run is traced (Fig. 5), and
    every EVAL_EVERY episodes the learner drives one greedy evaluation episode."""
    decay = Epsilon(0.1, 0.99, epsilon_per)
    last = (episodes - 1,)
    specs = [
        RunSpec("qlearning-n5", "qlearning", "paper-n5", options={"epsilon": decay}, episodes=episodes,
                trace_episodes=last),
        RunSpec("sarsa-n5", "sarsa", "paper-n5", options={"epsilon": decay}, episodes=episodes, trace_episodes=last),
        RunSpec("sarsa-n10", "sarsa", "paper-n10", options={"epsilon": decay}, episodes=episodes, trace_episodes=last),
        RunSpec("sarsa-n5-eps0.9", "sarsa", "paper-n5", options={"epsilon": Epsilon(0.1, 0.9, epsilon_per)},
                episodes=episodes, trace_episodes=last),
        RunSpec("sarsa-n5-eps-fixed", "sarsa", "paper-n5", options={"epsilon": Epsilon(0.1, 1.0, epsilon_per)},
                episodes=episodes, trace_episodes=last),
        RunSpec("dyna_q-n5", "dyna_q", "paper-n5", options={"epsilon": decay}, episodes=episodes,
                trace_episodes=last),
    ]
    return [replace(s, eval_every=EVAL_EVERY) for s in specs]


EVAL_EVERY = 10  # training episodes between greedy evaluation episodes
# The fewest seeds with which a paired comparison finds a medium effect (d_z = 0.5) with power 0.8.
DEFAULT_SEEDS = seeds_for(MEDIUM, paired=True)


# Readings of the paper that `--variant KEY=VALUE` selects: run options (their allowed values;
# None: what the learner's option allows), or any scenario field. Every learner option
# (``learners.options``: alpha, q_init, planning_steps, ...) is a run option by its name.
RUN_OPTIONS: dict[str, tuple[str, ...] | None] = {"epsilon_per": ("episode", "step"), "traffic": ("fixed", "redraw"),
                                                  **dict.fromkeys(fields_of(OPTION_CLASSES))}
VARIANT_SHORTHANDS = {"on_collision": "episode.on_collision", "speed_units": "reward.speed_units",
                      "relative_speed": "observation.relative_speed"}


def apply_variants(specs: list[RunSpec], variants: dict[str, Any]) -> list[RunSpec]:
    """Apply ``--variant`` settings to every run; bad keys or values fail before any work."""
    out = specs
    overrides: dict[str, Any] = {}
    for key, value in variants.items():
        if key not in RUN_OPTIONS:
            overrides[VARIANT_SHORTHANDS.get(key, key)] = value
        elif RUN_OPTIONS[key] is None:  # a learner option: each run whose learner has it takes it
            try:
                out = [replace(s, options=options_for(s.algorithm, {**s.options.values(), key: value}, strict=False))
                       for s in out]
            except ValueError as err:
                raise ValueError(f"variant {err}") from None
        elif value not in RUN_OPTIONS[key]:
            raise ValueError(f"variant {key} = {value!r}: allowed values are {', '.join(RUN_OPTIONS[key])}")
        elif key == "traffic":
            out = [replace(s, traffic=value) for s in out]
        else:
            out = [s.with_options(epsilon=replace(s.options.epsilon, per=value)) for s in out]
    if overrides:
        for name in {s.scenario for s in out}:
            check_tabular(scenarios.load(name, **overrides))  # validates: names the field, value and range
        out = [replace(s, overrides={**s.overrides, **overrides}) for s in out]
    return out


@dataclass
class Results:
    """Tidy rows of every run, and what produced them."""

    episodes: list[Episode]
    traces: list[Trace]
    meta: dict[str, Any]

    def matrix(self, name: str, label: str, phase: str = "train") -> np.ndarray:
        """(seeds, episodes) array of one column for one configuration, seeds ascending;
        ``phase = "eval"``: the greedy evaluation episodes, one column per evaluation."""
        rows = [r for r in self.episodes if r.label == label and r.phase == phase]
        if not rows:
            return np.full((0, 0), np.nan)
        seeds = sorted({r.seed for r in rows})
        numbers = sorted({r.episode for r in rows})
        out = np.full((len(seeds), len(numbers)), np.nan)
        idx = EPISODE_COLUMNS.index(name)
        pos, col = {s: k for k, s in enumerate(seeds)}, {e: k for k, e in enumerate(numbers)}
        for r in rows:
            out[pos[r.seed], col[r.episode]] = r[idx]
        return out


def warm_up() -> None:
    """Load the compiled kernels once in the parent (a short training run touches them
    all), so forked workers inherit them instead of each loading them again."""
    run(RunSpec("warm-up", "sarsa", episodes=2))


def check_size(seeds: int, episodes: int) -> None:
    """Seeds and episodes of a run, refused up front when there would be nothing to run."""
    if seeds < 1 or episodes < 1:
        raise ValueError(f"--seeds {seeds}, --episodes {episodes}: both must be at least 1")


def run_all(specs: list[RunSpec], seeds: list[int], workers: int | None = None, progress: bool = True,
            engine: str = "auto") -> tuple[list[tuple], list[tuple]]:
    """Every spec x seed; seeds are paired: seed s gives every configuration the same traffic.

    Runs the compiled engine covers go to threads (its call releases the GIL and no thread
    ever spins waiting for another, so a busy core costs no more than running serially);
    the others to processes. ``engine``: as ``train.run`` takes it."""
    jobs = [replace(s, seed=seed) for s in specs for seed in seeds]
    one = partial(run, engine=engine)
    workers = workers or min(os.cpu_count() or 1, len(jobs))
    bar = tqdm(total=len(jobs), desc="runs", unit="run", disable=not progress, file=sys.stderr)
    results = []
    if workers == 1:
        for job in jobs:
            results.append(one(job))
            bar.update()
    else:
        warm_up()
        if engine != "env" and all(training.unsupported(s) is None for s in specs):
            pool = ThreadPoolExecutor(workers)
        else:
            ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)
            pool = ProcessPoolExecutor(workers, mp_context=ctx)
        with pool:
            for res in pool.map(one, jobs):
                results.append(res)
                bar.update()
    bar.close()
    return [r for res in results for r in res["episodes"]], [r for res in results for r in res["traces"]]


def _engine_of(spec: RunSpec, engine: str) -> str:
    why = None if engine == "env" else training.unsupported(spec)
    return "env" if engine == "env" else ("compiled" if why is None else f"env ({why})")


def record_replays(specs: list[RunSpec], seed: int, out_dir: Path) -> dict[str, str]:
    """The last training episode of ``seed`` in each configuration, run again through the env
    (the same bits as the compiled run) and recorded: replays/<label>.html, .npz and .json.
    Returns label -> the page's path relative to ``out_dir``."""
    from ..traces import write_html

    pages = {}
    for spec in specs:
        trace = run(replace(spec, seed=seed), engine="env", record=(spec.episodes,))["recordings"][spec.episodes]
        trace.save(out_dir / "replays" / spec.label)
        pages[spec.label] = str(write_html(trace, out_dir / "replays" / f"{spec.label}.html").relative_to(out_dir))
    return pages


def replicate(out_dir: Path, seeds: int = DEFAULT_SEEDS, episodes: int = 200, variants: dict[str, Any] | None = None,
              workers: int | None = None, progress: bool = True, command: str = "", engine: str = "auto") -> Results:
    """Run the paper's experiments, then write episodes.csv, traces.csv, run.json, figures and report.md."""
    from ..plots.paper import all_figures
    from .report import write_report

    check_size(seeds, episodes)
    check_writable(out_dir)
    variants = variants or {}
    specs = apply_variants(configurations(episodes), variants)  # sets epsilon_per too
    seed_list = list(range(seeds))
    t0 = time.perf_counter()
    episode_rows, trace_rows = run_all(specs, seed_list, workers, progress, engine)
    wall = time.perf_counter() - t0
    meta = {
        "command": command, "package_version": __version__, "seeds": seed_list, "episodes": episodes,
        "variants": variants, "wall_s": round(wall, 2),
        "workers": workers or min(os.cpu_count() or 1, len(specs) * seeds),
        "runs": [{"label": s.label, "engine": _engine_of(s, engine), "algorithm": s.algorithm,
                  **s.options.to_json(), "epsilon": s.options.epsilon.label, "traffic": s.traffic,
                  "scenario": scenarios.load(s.scenario, **s.overrides).to_dict()} for s in specs],
    }
    meta["replays"] = record_replays(specs, seed_list[0], out_dir)
    results = Results(episode_rows, trace_rows, meta)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_csv(out_dir / "episodes.csv", EPISODE_COLUMNS, episode_rows)
    write_csv(out_dir / "traces.csv", TRACE_COLUMNS, trace_rows)
    write_json(out_dir / "run.json", meta)
    all_figures(results, out_dir)
    write_report(results, out_dir / "report.md")
    return results
