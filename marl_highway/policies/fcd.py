"""Traffic replayed from SUMO floating car data (``traffic.policy = "fcd"``).

Each traffic vehicle follows one vehicle of ``traffic.fcd_file`` (``world.fcd``): every
step it takes the Table I action towards that vehicle's next lane and speed (accelerate
below it, decelerate above it, else keep it), so with the same acceleration and time step
it drives the recorded trajectory again; a vehicle that has left the file keeps its speed
in its lane. It does not look at the egos: the traffic is what SUMO drove.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenarios import Scenario

from ..world import World
from ..world.fcd import read_fcd
from ..world.world import LANE, V
from .base import register

SPEED_TOLERANCE_MPS = 0.01  # FCD speeds carry two decimals


@register("fcd")
class FcdPolicy:
    def __init__(self, scenario: Scenario):
        self.fcd = read_fcd(str(Path(scenario.traffic.fcd_file)))
        self.n_traffic = scenario.traffic.n_per_lane * scenario.road.lanes
        self.first_traffic = scenario.ego.count  # traffic rows follow the egos in the world

    def reset(self, world: World, vehicles: np.ndarray, rng) -> None:
        """Nothing to draw: the file says everything."""

    def act(self, world: World, vehicles: np.ndarray) -> np.ndarray:
        """Table I actions for ``vehicles`` (world indices): towards the file's next step."""
        fcd = self.fcd
        k = min(int(np.searchsorted(fcd.t_s, world.t_s + world.dt_s - 1e-9)), len(fcd.t_s) - 1)
        column = vehicles - self.first_traffic  # the file's vehicle each one follows
        v, lane = world.f[V, vehicles], world.i[LANE, vehicles]
        known = (column >= 0) & (column < self.n_traffic)
        target_v = np.where(known, fcd.v_mps[k, np.clip(column, 0, len(fcd.ids) - 1)], v)
        target_lane = np.where(known, fcd.lane[k, np.clip(column, 0, len(fcd.ids) - 1)], lane)
        gone = np.isnan(target_v) | (target_lane < 0)
        target_v, target_lane = np.where(gone, v, target_v), np.where(gone, lane, target_lane)
        sign = np.where(target_v > v + SPEED_TOLERANCE_MPS, 0, np.where(target_v < v - SPEED_TOLERANCE_MPS, 1, 2))
        return (3 * target_lane + sign).astype(np.int64)
