"""The paper's observation, eq. (1), (4), (5): D_i = round(dx N_D / x_max), V_i = round(dv N_V / v_i,max).

MultiDiscrete [D_1..D_2L, V_1..V_2L]. D in 0..N_D (N_D: empty or at least x_max away); V
in 0..N_V, or with ``observation.relative_speed = "signed"`` -N_V..N_V shifted by +N_V.
The env's compiled step makes it itself (``in_step``), slots and encoding in one call.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

from .base import ObservationKind, register
from .slots import Slots, _table_slots, _truth_slots
from ..world.world import LANE, V, X


@register("paper")
class Paper(ObservationKind):
    in_step = True

    def __init__(self, scenario):
        super().__init__(scenario)
        cfg, k = self.cfg, self.n_slots
        self.signed = cfg.relative_speed == "signed"
        n_speed = 2 * cfg.n_v + 1 if self.signed else cfg.n_v + 1
        self.space = spaces.MultiDiscrete([cfg.n_d + 1] * k + [n_speed] * k)

    @property
    def feature_names(self):
        k = self.n_slots
        return [f"D{i + 1}" for i in range(k)] + [f"V{i + 1}" for i in range(k)]

    def encode(self, own_v_mps, own_lane, s: Slots):
        cfg, out = self.cfg, np.empty((own_v_mps.size, self.width), dtype=np.int64)
        _encode_paper(s.dx_m, s.v_mps, s.inv_v_max, own_v_mps, cfg.n_d, cfg.n_v, cfg.x_max_m, self.signed, out)
        return out

    def observe_truth(self, world, observers):
        cfg, out = self.cfg, np.empty((observers.size, self.width), dtype=np.int64)
        observe_truth_paper(world.sorted, world.f, world.i, observers, cfg.n_d, cfg.n_v, cfg.x_max_m, self.signed, out)
        return out

    def observe_table(self, world, observers, table, now_s, sensor_range_m, dead_reckoning):
        cfg, out = self.cfg, np.empty((observers.size, self.width), dtype=np.int64)
        _observe_table_paper(world.sorted, world.f, world.i, observers, table.data, table.count, now_s,
                             sensor_range_m, dead_reckoning, cfg.n_d, cfg.n_v, cfg.x_max_m, self.signed, out)
        return out


@njit(cache=True)
def observe_truth_paper(sorted_, f, ints, observers, n_d, n_v, x_max, signed, out):
    n_obs, k = observers.size, out.shape[1] // 2
    dx, vs, inv = np.empty((n_obs, k)), np.empty((n_obs, k)), np.empty((n_obs, k))
    _truth_slots(sorted_, f[X][observers], ints[LANE][observers], dx, vs, inv)
    _encode_paper(dx, vs, inv, f[V][observers], n_d, n_v, x_max, signed, out)


@njit(cache=True)
def _observe_table_paper(sorted_, f, ints, observers, data, count, now, sensor_range, dead_reckoning, n_d, n_v,
                         x_max, signed, out):
    n_obs, k = observers.size, out.shape[1] // 2
    dx, vs, inv = np.empty((n_obs, k)), np.empty((n_obs, k)), np.empty((n_obs, k))
    if sensor_range > 0:  # else no sensors, and the table fills every slot
        _truth_slots(sorted_, f[X][observers], ints[LANE][observers], dx, vs, inv)
    _table_slots(data, count, now, observers, f, ints, sensor_range, dead_reckoning, dx, vs, inv)
    _encode_paper(dx, vs, inv, f[V][observers], n_d, n_v, x_max, signed, out)


@njit(cache=True, inline="always")
def _round(x):
    """round() half away from zero, as the paper's Matlab does."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


@njit(cache=True)
def _encode_paper(dx, v, inv_v_max, own_v, n_d, n_v, x_max, signed, out):
    k = dx.shape[1]
    for r in range(dx.shape[0]):
        for s in range(k):
            dist = abs(dx[r, s])  # eq. (1): dx = |x_i - x_e|
            if dist > x_max:  # beyond the detection distance x_max, or no vehicle: empty
                out[r, s] = n_d
                out[r, k + s] = n_v if signed else 0
                continue
            out[r, s] = min(_round(dist * n_d / x_max), n_d)  # eq. (4)
            scaled = (v[r, s] - own_v[r]) * n_v * inv_v_max[r, s]  # eq. (5), before round
            if signed:
                out[r, k + s] = min(max(_round(scaled), -n_v), n_v) + n_v
            else:
                out[r, k + s] = min(_round(abs(scaled)), n_v)  # eq. (1): dv = |v_i - v_e|
