"""Traffic that SUMO produced: a floating car data file (``fcd-export``) as arrays.

Each ``vehicle`` of a ``timestep`` gives its position along the road (``pos``, else ``x``),
its ``speed`` and its lane (the number after the last ``_`` of SUMO's lane id, 0 the
rightmost). Vehicles are taken in the order they appear in the first timestep, but for
those of type ``ego`` (the learners of a trace that marl-highway exported).
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class FcdTraffic:
    """(T,) times [s]; (T, M) position [m], speed [m/s] and 0-based lane of the M vehicles of
    the first timestep (NaN, NaN, -1 where a vehicle is absent)."""

    t_s: np.ndarray
    ids: tuple[str, ...]
    x_m: np.ndarray
    v_mps: np.ndarray
    lane: np.ndarray


def _lane_index(lane_id: str | None) -> int:
    if not lane_id:
        return 0
    tail = lane_id.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else 0


@functools.lru_cache(maxsize=8)
def read_fcd(path: str) -> FcdTraffic:
    """The vehicles of an FCD file (parsed once per path); ValueError naming the file if it
    is missing, not XML, or has no vehicle in its first timestep."""
    where = f"traffic.fcd_file {path!r}"
    steps: list[tuple[float, dict[str, tuple[float, float, int]]]] = []
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            if el.tag == "timestep":
                cars = {}
                for v in el.iter("vehicle"):
                    if v.get("type") == "ego":  # (marl-highway's own egos: the learners drive those)
                        continue
                    pos, speed = float(v.get("pos", v.get("x"))), float(v.get("speed", "0"))
                    if not (math.isfinite(pos) and math.isfinite(speed)):  # (float() takes "nan" and "inf")
                        raise ValueError(f"vehicle {v.get('id')!r} at time {el.get('time')}: position {pos!r} "
                                         f"and speed {speed!r} must be finite numbers")
                    cars[v.get("id")] = (pos, speed, _lane_index(v.get("lane")))
                steps.append((float(el.get("time")), cars))
                el.clear()
    except FileNotFoundError:
        raise ValueError(f"{where}: no such file") from None
    except (ET.ParseError, TypeError, ValueError) as err:
        raise ValueError(f"{where}: not SUMO floating car data ({err})") from None
    if not steps or not steps[0][1]:
        raise ValueError(f"{where}: its first timestep has no vehicle")
    ids = tuple(steps[0][1])
    x = np.full((len(steps), len(ids)), np.nan)
    v, lane = x.copy(), np.full((len(steps), len(ids)), -1, dtype=np.int64)
    for k, (_, cars) in enumerate(steps):
        for j, name in enumerate(ids):
            if name in cars:
                x[k, j], v[k, j], lane[k, j] = cars[name]
    return FcdTraffic(np.array([t for t, _ in steps]), ids, x, v, lane)


def fcd_start(scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The traffic's start from ``traffic.fcd_file``: its first timestep, shifted so that the
    rearmost vehicle stands at ``traffic.spawn_start_m`` (ahead of the egos), for the first
    ``n_per_lane x lanes`` vehicles of the file."""
    fcd = read_fcd(str(Path(scenario.traffic.fcd_file)))
    n = scenario.traffic.n_per_lane * scenario.road.lanes
    if len(fcd.ids) < n:
        raise ValueError(f"traffic.fcd_file {scenario.traffic.fcd_file!r}: {len(fcd.ids)} vehicles in its first "
                         f"timestep, fewer than the scenario's {n} (traffic.n_per_lane x road.lanes)")
    x, v, lane = fcd.x_m[0, :n], fcd.v_mps[0, :n], fcd.lane[0, :n]
    if lane.max() >= scenario.road.lanes:
        raise ValueError(f"traffic.fcd_file {scenario.traffic.fcd_file!r}: uses lane {int(lane.max())}; the road has "
                         f"{scenario.road.lanes} (road.lanes)")
    return x - x.min() + scenario.traffic.spawn_start_m, v.copy(), lane.copy()
