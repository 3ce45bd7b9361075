"""Learner steps/s of whole training runs, through the PettingZoo env and through the compiled
engine side by side (on the default channel, and Sarsa on two of the degraded channels the
communication-degradation study measures, its measures on), and the full replication's
wall time (on demand, not in CI).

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
from marl_highway.experiments.replicate import replicate, warm_up
from marl_highway.experiments.train import RunSpec, run
from marl_highway.learners import LEARNERS

from bench_env import show


# The study's settings: its measures on, i.i.d. loss with latency; bursts and collective
# perception at half penetration with 60 m sensors.
DEGRADED = {"30 % loss, 1 s latency": {"comms.model": "bernoulli", "comms.channel.loss": 0.3, "comms.latency_s": 1.0},
            "Gilbert-Elliott 30 % bursts, CPM, half with V2X": {
                "comms.model": "gilbert_elliott", "comms.channel.loss": 0.3, "comms.channel.burst_length": 5.0,
                "comms.cpm": True, "comms.sensor_range_m": 60.0, "comms.penetration": 0.5}}


def learner_steps_per_s(algorithm: str, engine: str, seeds: int = 3, overrides: dict | None = None) -> float:
    steps, wall = 0, 0.0
    for seed in range(seeds):
        t0 = time.perf_counter()
        rows = run(RunSpec("bench", algorithm, seed=seed, overrides=overrides or {}), engine=engine)["episodes"]
        wall += time.perf_counter() - t0
        steps += sum(r.steps for r in rows)
    return steps / wall


def measure(replication: bool = True) -> list[tuple[str, float, str]]:
    """Every figure of this benchmark as (what, value, unit), measured in this order."""
    warm_up()
    rows = []
    for name in LEARNERS:
        env_rate = learner_steps_per_s(name, "env")
        rows.append((f"{name} training through parallel_env, paper-n5, one process", env_rate, "steps/s"))
        if training.unsupported(RunSpec("bench", name)) is None:
            compiled = learner_steps_per_s(name, "compiled")
            rows += [(f"{name} training, compiled engine, one process", compiled, "steps/s"),
                     (f"{name} training, compiled against parallel_env", compiled / env_rate, "x")]
    for label, channel in DEGRADED.items():
        overrides = {**channel, "comms.metrics": True}
        env_rate, compiled = (learner_steps_per_s("sarsa", e, overrides=overrides) for e in ("env", "compiled"))
        rows += [(f"sarsa training, {label}, measures on, through parallel_env", env_rate, "steps/s"),
                 (f"sarsa training, {label}, measures on, compiled against parallel_env", compiled / env_rate, "x")]
    if replication:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = replicate(Path(tmp), progress=False)
            total = time.perf_counter() - t0
        steps = sum(r.steps for r in res.episodes)
        rows += [(f"marl-highway replicate, {steps:,} steps: training", res.meta["wall_s"], "s"),
                 ("marl-highway replicate: training, figures and report", total, "s")]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-replication", action="store_true", help="only the per-learner rates")
    args = parser.parse_args()
    show(measure(not args.skip_replication))


if __name__ == "__main__":
    main()
