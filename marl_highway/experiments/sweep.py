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
import multiprocessing
import os
import socket
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

import scenarios

from .. import __version__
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
            raise ValueError(f"--set {pair!r}: expected section.field=v1,v2,..., e.g. comms.loss=0,0.3")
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
    submit = _ray_backend(ray_address, workers) if backend == "ray" else None  # fails before any work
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
            _local(todo, record, workers)
        bar.close()
        return counts
    finally:
        store.close()


def _die_with_parent() -> None:
    """Pool initializer: on Linux, end this worker when the driver dies (even by kill -9)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG


def _local(todo: list[dict], record, workers: int | None) -> None:
    workers = workers or min(os.cpu_count() or 1, max(len(todo), 1))
    if workers == 1:
        for cell in todo:
            record(cell, _run_cell(cell["spec"]))
        return
    warm_up()
    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)
    queue = list(todo)
    while queue:
        # A worker that dies outright (killed, out of memory) breaks the pool: the cells it
        # was running fail with a note, and a new pool takes the rest of the queue.
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_die_with_parent) as pool:
            running: dict = {}
            broken = False
            while (queue or running) and not broken:
                while queue and len(running) < 2 * workers and not broken:
                    try:
                        running[pool.submit(_run_cell, queue[0]["spec"])] = queue[0]
                        queue.pop(0)
                    except BrokenProcessPool:  # a worker died before its future said so
                        broken = True
                if not running:
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    cell = running.pop(fut)
                    try:
                        outcome = fut.result()
                    except BrokenProcessPool:
                        outcome, broken = ("failed", "worker process died (BrokenProcessPool)", 0.0), True
                    record(cell, outcome)
            for cell in running.values():
                record(cell, ("failed", "worker process died (BrokenProcessPool)", 0.0))


def _check_reachable(address: str) -> None:
    """A quick TCP check of ``host:port`` (or ``ray://host:port``): Ray itself retries for minutes."""
    host, _, port = address.split("://")[-1].rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--ray-address {address!r}: expected host:port or ray://host:port")
    try:
        socket.create_connection((host, int(port)), timeout=3.0).close()
    except OSError as err:
        raise ValueError(f"--ray-address {address!r}: cannot connect to a Ray cluster ({err})") from None


def _ray_backend(address: str | None, workers: int | None):
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[ray]'") from None
    if address:
        _check_reachable(address)
    try:
        if not ray.is_initialized():
            if address:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:  # a local cluster on this machine only
                ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                         _node_ip_address="127.0.0.1")
    except Exception as err:  # noqa: BLE001  (Ray raises several types for an unreachable cluster)
        raise ValueError(f"--ray-address {address!r}: cannot connect to a Ray cluster ({err})") from None
    remote = ray.remote(_run_cell)

    def submit(todo: list[dict], record) -> None:
        pending = {remote.remote(cell["spec"]): cell for cell in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                cell = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except Exception:  # noqa: BLE001  (the task's worker itself died)
                    outcome = ("failed", traceback.format_exc(), 0.0)
                record(cell, outcome)
    return submit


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
