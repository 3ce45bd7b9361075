"""Learner steps/s of whole training runs, through the PettingZoo env and through the compiled
engine side by side, and the full replication's wall time (on demand, not in CI).

    python benchmarks/bench_learners.py [--skip-replication]

``env``: the learner classes stepping ``parallel_env`` (the dict API, one process);
``compiled``: the same run in one compiled call (``engine.training``, the same rows),
for the learners it covers.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from marl_highway.engine import training
from marl_highway.experiments.replicate import DEFAULT_SEEDS, replicate, warm_up
from marl_highway.experiments.train import RunSpec, run
from marl_highway.learners import LEARNERS


def learner_steps_per_s(algorithm: str, engine: str, seeds: int = 3) -> float:
    steps, wall = 0, 0.0
    for seed in range(seeds):
        t0 = time.perf_counter()
        rows = run(RunSpec("bench", algorithm, seed=seed), engine=engine)["episodes"]
        wall += time.perf_counter() - t0
        steps += sum(r[12] for r in rows)
    return steps / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-replication", action="store_true", help="only the per-learner rates")
    args = parser.parse_args()
    warm_up()
    for name in LEARNERS:
        env_rate = learner_steps_per_s(name, "env")
        line = f"{name:<15} env {env_rate:>10,.0f} steps/s"
        if training.unsupported(RunSpec("bench", name)) is None:
            compiled = learner_steps_per_s(name, "compiled")
            line += f"   compiled {compiled:>12,.0f} steps/s ({compiled / env_rate:,.0f}x)"
        print(line + "   (one process, paper-n5, 200 episodes)")
    if not args.skip_replication:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = replicate(Path(tmp), progress=False)
            total = time.perf_counter() - t0
        steps = sum(r[12] for r in res.episodes)
        print(f"full replication: 6 configurations x {DEFAULT_SEEDS} seeds x 200 episodes (and evaluations) = "
              f"{steps:,} steps; training {res.meta['wall_s']} s, with figures and report {total:.1f} s "
              f"({res.meta['workers']} workers)")


if __name__ == "__main__":
    main()
