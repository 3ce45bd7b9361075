"""Learner steps/s through the real env, and the full replication's wall time (on demand, not in CI).

    python benchmarks/bench_learners.py [--skip-replication]

The figures below go through PettingZoo's dict API (the learner classes, one process);
``experiments.train.run`` takes the compiled engine wherever it applies, which
``bench_engine.py`` measures.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from marl_highway.experiments.replicate import replicate, warm_up
from marl_highway.experiments.train import RunSpec, run
from marl_highway.learners import LEARNERS


def learner_steps_per_s(algorithm: str, seeds: int = 3) -> float:
    steps, wall = 0, 0.0
    for seed in range(seeds):
        t0 = time.perf_counter()
        rows = run(RunSpec("bench", algorithm, seed=seed))["episodes"]
        wall += time.perf_counter() - t0
        steps += sum(r[12] for r in rows)
    return steps / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-replication", action="store_true", help="only the per-learner rates")
    args = parser.parse_args()
    warm_up()
    for name in LEARNERS:
        print(f"{name:<15} {learner_steps_per_s(name):>10,.0f} env steps/s (one process, paper-n5, 200 episodes)")
    if not args.skip_replication:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = replicate(Path(tmp), progress=False)
            total = time.perf_counter() - t0
        steps = sum(r[12] for r in res.episodes)
        print(f"full replication: 6 configurations x 10 seeds x 200 episodes = {steps:,} steps; "
              f"training {res.meta['wall_s']} s, with figures and report {total:.1f} s "
              f"({res.meta['workers']} workers)")


if __name__ == "__main__":
    main()
