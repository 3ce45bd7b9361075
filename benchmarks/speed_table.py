"""The README's speed table in one command: every benchmark, run several times, as ranges.

    pip install -e '.[bench]'   # highway-env, for the row against it (left out without it)
    python benchmarks/speed_table.py [--repeat 3] [--seconds 2] [--out results/benchmarks/speed.json]

Runs bench_env, bench_engine and bench_learners ``--repeat`` times in turn and prints one
Markdown table: each figure's range (lowest-highest) over the runs, and, where the project
sets itself a target, the target and in how many runs it was met. Ratios are taken within
one run, so that the machine's drift hits both sides alike. Writes every run's figures with
the arguments, the machine and the package version as JSON.
"""

from __future__ import annotations

import argparse
import json
import operator
import os
import platform
import sys
import time

import bench_engine
import bench_env
import bench_learners

import marl_highway
from marl_highway.files import write_atomic

# The project's speed targets: (comparison, bound) per figure.
TARGETS = {
    "paper-n5 ParallelEnv.step, comms off (ground_truth)": (">=", 40_000),
    "paper-n5 ideal channel against comms off": (">=", 0.75),
    "paper-n5-lossy (30 % loss, 100 ms latency) against comms off": (">=", 0.75),
    "paper-n5 ideal channel, recording a trace: step time against not": ("<=", 2.0),
    "paper-n5-lossy, recording a trace: step time against not": ("<=", 2.0),
    "per-vehicle cost at 10k against at 100, world": ("<=", 2.0),
    "per-vehicle cost at 10k against at 100, world + comms": ("<=", 2.0),
    "scale-10k: world + comms": (">=", 1_000_000),
    "scale-10k: world + comms, one thread": (">=", 3_000_000),
    "scale-10k: world + comms, with channel load and hidden terminals": (">=", 1_000_000),
    "scale-10k: world + comms, Bernoulli 10 % loss with channel load and hidden terminals": (">=", 1_000_000),
    "batched_env B = 1024, comms off, one thread": (">=", 15_000_000),
    "batched_env B = 1024, comms off, 2 threads, both cores free": (">=", 25_000_000),
    "batched_env B = 1024 against ParallelEnv.step, comms off": (">=", 20.0),
    "batched_env B = 1 against ParallelEnv.step, comms off": (">=", 4.0),
    "batched_env B = 1024, ideal channel against comms off": (">=", 0.75),
    "batched_env B = 1024, ideal, 2 threads against 1, the other core busy": (">=", 1.0),
    "vector_env B = 1024 against SyncVectorEnv x 8": (">=", 50.0),
    "scale-10k through batched_env B = 1, world + comms + every observation, one thread": (">=", 2_000_000),
    "scale-10k through the batched engine, world + comms (windowed rows, no observation), one thread":
        (">=", 3_000_000),
    "marl-highway replicate: training, figures and report": ("<=", 15.0),
    "replication training, 34 seeds x 6 configurations x 200 episodes, warm": ("<=", 3.0),
}
COMPARE = {">=": operator.ge, "<=": operator.le}


def shown(value: float, unit: str) -> str:
    if unit == "%":
        return f"{value:.0%}"
    return f"{value:,.2f}" if unit in ("x", "s") else f"{value:,.0f}"


def table(runs: list[list[tuple[str, float, str]]]) -> str:
    """The figures of ``runs`` (each a list of (what, value, unit)) as a Markdown table of ranges."""
    values: dict[str, list[float]] = {}
    units: dict[str, str] = {}
    for rows in runs:
        for what, value, unit in rows:
            values.setdefault(what, []).append(value)
            units[what] = unit
    lines = [f"| what | {len(runs)} run{'s' if len(runs) > 1 else ''} | unit | target |", "|---|---|---|---|"]
    for what, vals in values.items():
        unit = units[what]
        lo, hi = shown(min(vals), unit), shown(max(vals), unit)
        target = ""
        if what in TARGETS:
            op, bound = TARGETS[what]
            met = sum(COMPARE[op](v, bound) for v in vals)
            target = f"{op} {shown(bound, unit)}: met in {met} of {len(vals)}"
        lines.append(f"| {what} | {lo if lo == hi else f'{lo} - {hi}'} | {'' if unit == '%' else unit} | {target} |")
    for what in TARGETS.keys() - values.keys():  # (a row renamed would otherwise drop its target unseen)
        print(f"target {what!r}: no row of that name was measured", file=sys.stderr)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of every benchmark (default 3)")
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement (default 2)")
    parser.add_argument("--out", default="results/benchmarks/speed.json", help="where the runs' figures go")
    args = parser.parse_args()
    if args.repeat < 1 or args.seconds <= 0:
        parser.error(f"--repeat {args.repeat}, --seconds {args.seconds}: both must be positive")
    if bench_env.highway_env_steps_per_s(0.0) is None:
        print("highway-env not installed (pip install -e '.[bench]'): its rows are left out", file=sys.stderr)
    runs = []
    for k in range(args.repeat):
        start = time.perf_counter()
        rows = bench_env.measure(args.seconds) + bench_engine.measure(args.seconds, [1, 64, 1024])
        runs.append(rows + bench_learners.measure())
        print(f"run {k + 1} of {args.repeat}: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    print(table(runs))
    write_atomic(args.out, json.dumps({
        "package_version": marl_highway.__version__, "args": vars(args), "cpus": os.cpu_count(),
        "machine": platform.platform(), "python": platform.python_version(),
        "runs": [[{"what": w, "value": v, "unit": u} for w, v, u in rows] for rows in runs]}, indent=1))


if __name__ == "__main__":
    main()
