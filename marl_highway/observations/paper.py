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

from comms.window import delivery_views

from .base import ObservationKind, register
from .slots import (COUNT_MAX_VEHICLES, Slots, _road_slots, _table_slots, _truth_slots, _window_slots,
                    window_is_truth)
from ..world.world import LANE, ORDER, V, X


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
def observe_scratch(n, slots):
    """Buffers for ``observe_paper`` of up to ``n`` observers of ``slots`` slots each, made
    once (with n the road's vehicles, the walk along the road is open to it)."""
    return observe_views(np.empty((2, n)), np.empty((2, n), np.int64), np.empty((3, n, slots)), n)


@njit(cache=True, inline="always")
def observe_views(floats, ints, slots, n):
    """``observe_paper``'s buffers for up to ``n`` observers as views of what a caller owns
    (so that it allocates nothing): (dx, v, 1/v_max: ``slots`` (3, n, 2L); own x, own v:
    ``floats``' two rows; own lane, each vehicle's row: ``ints``' two rows)."""
    return slots[0], slots[1], slots[2], floats[0, :n], floats[1, :n], ints[0, :n], ints[1, :n]


@njit(cache=True, inline="always")  # (its scratch's arrays are passed along by a call, then sliced)
def observe_paper(sorted_, f, ints, observers, data, count, now, truth, sensor_range, dead_reckoning, n_d, n_v,
                  x_max, signed, out, scratch):
    """Paper observations of ``observers`` into ``out``: the slots of the truth (``truth``),
    or of each observer's table and sensors, then the encoding. ``scratch``:
    ``observe_scratch``; nothing is allocated."""
    dx, vs, inv, own_v, _ = _paper_slots(sorted_, f, ints, observers, data, count, now, truth, sensor_range,
                                         dead_reckoning, scratch)
    _encode_paper(dx, vs, inv, own_v, n_d, n_v, x_max, signed, out)


@njit(cache=True, inline="always")
def observe_paper_windowed(sorted_, f, ints, observers, data, count, now, truth, sensor_range, dead_reckoning, n_d,
                           n_v, x_max, signed, out, scratch, window, windowed):
    """``observe_paper`` of a table whose rows are windowed if ``windowed`` (``window``: the
    buffers of its last delivery, ``comms.window.deliver_windowed``: their floats, ints and
    bools, which the call out of line is handed rather than their views). A function of its
    own: a kernel that calls only ``observe_paper`` compiles none of the windowed rows (an
    inlined function is expanded wherever it is called, even in a branch pruned later).
    Rows that hold the ground truth (``slots.window_is_truth``) are observed as the truth is."""
    seen = truth or (windowed and window_is_truth(delivery_views(window[0], window[1], window[2], ints.shape[1]),
                                                  observers, count, sorted_, now))
    dx, vs, inv, own_v, row_of = _paper_slots(sorted_, f, ints, observers, data, count, now, seen, sensor_range,
                                              dead_reckoning, scratch)
    if windowed and not seen:
        _window_slots(window, observers, f, ints, now, sensor_range, dead_reckoning, dx, vs, inv, row_of)
    _encode_paper(dx, vs, inv, own_v, n_d, n_v, x_max, signed, out)


@njit(cache=True, inline="always")
def _paper_slots(sorted_, f, ints, observers, data, count, now, truth, sensor_range, dead_reckoning, scratch):
    """The slots of ``observe_paper``, in ``scratch``: its views of the observers' (dx, v,
    1/v_max, own v, row of each vehicle)."""
    dx, vs, inv, own_x, own_v, own_lane, row_of = scratch
    m = observers.size
    dx, vs, inv, own_x, own_v, own_lane = dx[:m], vs[:m], inv[:m], own_x[:m], own_v[:m], own_lane[:m]
    for r in range(m):
        i = observers[r]
        own_x[r], own_v[r], own_lane[r] = f[X, i], f[V, i], ints[LANE, i]
    if truth or sensor_range > 0:  # (without sensors the table fills every slot)
        n = ints.shape[1]
        if 4 * m >= n and n > COUNT_MAX_VEHICLES and row_of.size >= n:  # most of a long road: one walk along it
            _road_slots(sorted_, ints[ORDER], observers, row_of, dx, vs, inv)
        else:
            _truth_slots(sorted_, own_x, own_lane, dx, vs, inv)
    if not truth:
        _table_slots(data, count, now, observers, f, ints, sensor_range, dead_reckoning, dx, vs, inv)
    return dx, vs, inv, own_v, row_of


@njit(cache=True)
def observe_truth_paper(sorted_, f, ints, observers, n_d, n_v, x_max, signed, out):
    empty = np.zeros((0, 1, 6))
    observe_paper(sorted_, f, ints, observers, empty, np.zeros(0, np.int64), 0.0, True, 0.0, False, n_d, n_v, x_max,
                  signed, out, observe_scratch(f.shape[1], out.shape[1] // 2))


@njit(cache=True)
def _observe_table_paper(sorted_, f, ints, observers, data, count, now, sensor_range, dead_reckoning, n_d, n_v,
                         x_max, signed, out):
    observe_paper(sorted_, f, ints, observers, data, count, now, False, sensor_range, dead_reckoning, n_d, n_v,
                  x_max, signed, out, observe_scratch(f.shape[1], out.shape[1] // 2))


@njit(cache=True, inline="always")
def _round(x):
    """round() half away from zero, as the paper's Matlab does."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


@njit(cache=True, inline="always")
def _encode_paper(dx, v, inv_v_max, own_v, n_d, n_v, x_max, signed, out):
    # Both codes of a slot are worked out and the empty ones chosen over them, not branched
    # to: whether a slot is beyond x_max is as good as random. (An empty slot's dx is
    # +-inf, so its D is n_d either way; its V is worked out from a finite stand-in.)
    k = dx.shape[1]
    for r in range(dx.shape[0]):
        for s in range(k):
            dist = abs(dx[r, s])  # eq. (1): dx = |x_i - x_e|
            empty = dist > x_max  # beyond the detection distance x_max, or no vehicle
            d_code = min(_round(dist * n_d / x_max), n_d)  # eq. (4)
            scaled = (v[r, s] - own_v[r]) * n_v * inv_v_max[r, s]  # eq. (5), before round
            if signed:
                v_code = min(max(_round(scaled), -n_v), n_v) + n_v
            else:
                v_code = min(_round(abs(scaled)), n_v)  # eq. (1): dv = |v_i - v_e|
            out[r, s] = n_d if empty else int(d_code)
            out[r, k + s] = (n_v if signed else 0) if empty else int(v_code)
