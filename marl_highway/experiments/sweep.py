"""Resumable sweeps: the cross product of scenario fields x algorithms x seeds, into SQLite.

Each cell trains like the replication does (``train.run``); the driver alone writes to
the database, one transaction per finished cell. Started again with the same
arguments, a sweep skips done cells and reruns the rest (failed ones included), and
ends with the rows an uninterrupted run would have written: a cell's numbers depend
on its spec alone.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

import scenarios

from .. import __version__
from . import backends
from ..learners import LEARNERS
from .replicate import warm_up
from .store import Store
from .train import RunSpec, check_tabular, run


@dataclass(frozen=True)
class Sweep:
    scenario: str
    grid: dict[str, list[Any]]
    seeds: int = 10
    episodes: int = 200
    algorithms: tuple[str, ...] = ("sarsa",)

    def __post_init__(self) -> None:
        if not self.grid:
            raise ValueError("empty grid: give at least one --set section.field=v1,v2,...")
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"--set {key}: no values")
            repeated = sorted({repr(v) for v in values if values.count(v) > 1})
            if repeated:
                raise ValueError(f"--set {key}: {', '.join(repeated)} given more than once (each cell would run twice)")
        if not self.algorithms or len(set(self.algorithms)) != len(self.algorithms):
            raise ValueError(f"--algorithms {','.join(self.algorithms)!r}: give one or more algorithms, each once")
        keys = list(self.grid)
        for combo in itertools.product(*self.grid.values()):  # what will run, validated before any work
            check_tabular(scenarios.load(self.scenario, **dict(zip(keys, combo))))
        for a in self.algorithms:
            if a not in LEARNERS:
                raise ValueError(f"--algorithms {a!r}: allowed values are {', '.join(LEARNERS)}")
        if self.seeds < 1 or self.episodes < 1:
            raise ValueError(f"--seeds {self.seeds}, --episodes {self.episodes}: both must be at least 1")

    @property
    def fingerprint(self) -> dict:
        return {"scenario": self.scenario, "grid": self.grid, "seeds": self.seeds, "episodes": self.episodes,
                "algorithms": list(self.algorithms)}

    def cells(self) -> list[dict]:
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            params = dict(zip(keys, values))
            for algorithm in self.algorithms:
                for seed in range(self.seeds):
                    spec = RunSpec(algorithm, algorithm, self.scenario, overrides=params,
                                   seed=seed, episodes=self.episodes)
                    key = json.dumps({"params": params, "algorithm": algorithm, "seed": seed,
                                      "scenario": self.scenario, "episodes": self.episodes}, sort_keys=True)
                    config = scenarios.load(self.scenario, **params).to_dict()
                    out.append({"cell_key": key, "algorithm": algorithm, "seed": seed, "params": params,
                                "config": json.dumps(config, default=str), "package_version": __version__,
                                "spec": spec})
        return out


def parse_grid(pairs: list[str] | None) -> dict[str, list[Any]]:
    """``section.field=v1,v2`` pairs into a grid; values read as TOML scalars."""
    grid: dict[str, list[Any]] = {}
    for pair in pairs or []:
        key, eq, raw = pair.partition("=")
        if not eq or "." not in key:
            raise ValueError(f"--set {pair!r}: expected section.field=v1,v2,..., e.g. comms.channel.loss=0,0.3")
        if key in grid:
            raise ValueError(f"--set {key}: given twice; list all its values in one --set {key}=v1,v2")
        grid[key] = [scenarios.parse_value(v) for v in raw.split(",") if v != ""]
    return grid


def _run_cell(spec: RunSpec) -> tuple[str, Any, float]:
    """Worker side: ('done', rows, wall) or ('failed', traceback, wall); never raises."""
    t0 = time.perf_counter()
    try:
        return "done", run(spec)["episodes"], time.perf_counter() - t0
    except Exception:  # noqa: BLE001  (a failing cell is reported, the sweep goes on)
        return "failed", traceback.format_exc(), time.perf_counter() - t0


def execute(sweep: Sweep, db: str | Path, backend: str = "local", workers: int | None = None,
            ray_address: str | None = None, append: bool = False, progress: bool = True) -> dict[str, int]:
    """Run every cell not yet done; returns counts of done, failed and skipped cells."""
    return run_cells(sweep.cells(), db, sweep.fingerprint, list(sweep.grid), backend=backend, workers=workers,
                     ray_address=ray_address, append=append, progress=progress)


def run_cells(cells: list[dict], db: str | Path, fingerprint: dict, params: list[str], backend: str = "local",
              workers: int | None = None, ray_address: str | None = None, append: bool = False,
              progress: bool = True) -> dict[str, int]:
    """Run the cells (dicts as ``Sweep.cells`` makes them) not yet done in ``db``, which is
    bound to ``fingerprint`` and has a column per name in ``params``; returns counts."""
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend {backend!r}: allowed values are local, ray")
    submit = backends.ray(ray_address, workers, _run_cell) if backend == "ray" else None  # fails before any work
    store = Store(db)
    try:
        store.claim(fingerprint, params, append)
        store.add_cells(cells)
        status = store.status()
        todo = [c for c in cells if status.get(c["cell_key"]) != "done"]
        counts = {"done": 0, "failed": 0, "skipped": len(cells) - len(todo)}
        bar = tqdm(total=len(todo), desc="cells", unit="cell", disable=not progress or not todo, file=sys.stderr)

        def record(cell, outcome):
            state, payload, wall = outcome
            if state == "done":
                store.finish(cell["cell_key"], cell["params"], payload, wall)
            else:
                store.fail(cell["cell_key"], payload)
            counts[state] += 1
            bar.update()

        if backend == "ray":
            submit(todo, record)
        else:
            backends.local(todo, record, workers, _run_cell, warm_up)
        bar.close()
        return counts
    finally:
        store.close()


def export_csv(db: str | Path, path: str | Path) -> int:
    """Every episode of a sweep database as tidy CSV (atomically written); returns the row count."""
    from .io import write_csv

    target, source = Path(path).resolve(), Path(db).resolve()
    if target in (source, Path(f"{source}-wal"), Path(f"{source}-shm")):
        raise ValueError(f"--csv {str(path)!r}: that is the database (or its journal); write the CSV elsewhere")
    store = Store(db, read_only=True)
    try:
        columns, rows = store.episodes()
    finally:
        store.close()
    write_csv(Path(path), columns, rows)
    return len(rows)
