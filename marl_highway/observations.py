"""What each agent observes: eq. (1), (4), (5) over the front and rear vehicle of each lane.

Observations are built from a per-agent *view* of the others (``Slots``): for every
observer, the believed offset, speed and 1/v_max of the nearest vehicle ahead of and
behind it in each lane, with ``dx = +-inf`` for an empty slot. The ground-truth view is
``truth_slots``; the communication layer fills the same arrays from each agent's
neighbour table. Slot order: lane 1 front, lane 1 rear, lane 2 front, lane 2 rear, ...
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from gymnasium import spaces
from numba import njit

from scenarios import Scenario

from .world import LANE_STRIDE_M, World
from .world.world import INV_V_MAX, LANE, S_INV_V_MAX, S_LANE, S_U, S_V, S_X, V, X


class Slots(NamedTuple):
    """An observer's view of its 2L slot vehicles, each array of shape (observers, 2L)."""

    dx_m: np.ndarray  # the slot vehicle's x minus the observer's; +-inf if there is none
    v_mps: np.ndarray
    inv_v_max: np.ndarray  # 1 / v_i,max of the slot vehicle


def truth_slots(world: World, observers: np.ndarray) -> Slots:
    """The ground-truth view: every vehicle on the road is known exactly."""
    shape = (observers.size, 2 * world.n_lanes)
    s = Slots(np.empty(shape), np.empty(shape), np.empty(shape))
    _truth_slots(world.sorted, world.x_m[observers], world.lane[observers], s.dx_m, s.v_mps, s.inv_v_max)
    return s


@njit(cache=True)
def _truth_slots(sorted_, obs_x, obs_lane, dx, v, inv):
    """Slot vehicles are the sorted neighbours of the observer's x shifted into each lane.

    In the observer's own lane the key equal to its own is itself and is skipped; a
    vehicle level with it in another lane counts as in front. A neighbour in the sorted
    order that is in another lane (or the sentinel, reached by index -1 and n) means
    the slot is empty: +inf ahead, -inf behind. Offsets are taken from x, not u, so they
    are exact.
    """
    sorted_u, sorted_x, sorted_lane = sorted_[S_U], sorted_[S_X], sorted_[S_LANE]
    sorted_v, sorted_inv = sorted_[S_V], sorted_[S_INV_V_MAX]
    for r in range(obs_x.size):
        for lane in range(dx.shape[1] // 2):
            left = np.searchsorted(sorted_u, lane * LANE_STRIDE_M + obs_x[r])
            front = left + 1 if obs_lane[r] == lane else left
            for s, p, empty in ((2 * lane, front, np.inf), (2 * lane + 1, left - 1, -np.inf)):
                if sorted_lane[p] == lane:
                    dx[r, s] = sorted_x[p] - obs_x[r]
                else:
                    dx[r, s] = empty
                v[r, s] = sorted_v[p]
                inv[r, s] = sorted_inv[p]


def table_slots(world: World, table, now_s: float, observers: np.ndarray, sensor_range_m: float,
                dead_reckoning: bool) -> Slots:
    """The view through communication: each observer's neighbour table, plus the vehicles
    its on-board sensors see exactly (within ``sensor_range_m``; 0: no sensors), whatever
    the channel did.
    A slot holds the nearest believed vehicle of that lane, ahead or behind; a vehicle
    the observer never heard of (and cannot sense) is not there."""
    if sensor_range_m > 0:
        s = truth_slots(world, observers)
    else:  # no sensors: nothing to look up, the table fills every slot
        shape = (observers.size, 2 * world.n_lanes)
        s = Slots(np.empty(shape), np.empty(shape), np.empty(shape))
    _table_slots(table.data, table.count, now_s, observers, world.f, world.i, sensor_range_m, dead_reckoning,
                 s.dx_m, s.v_mps, s.inv_v_max)
    return s


@njit(cache=True)
def _table_slots(data, count, now, observers, f, ints, sensor_range, dead_reckoning, dx, v, inv):
    """On entry the slots hold the ground truth (or anything, with no sensors: range 0);
    keep what the sensors see, then let the table's entries for vehicles beyond sensor
    range compete for each slot."""
    x, lane, inv_v_max = f[X], ints[LANE], f[INV_V_MAX]
    sensing = sensor_range > 0
    for r in range(observers.size):
        i = observers[r]
        for s in range(dx.shape[1]):
            if not sensing or abs(dx[r, s]) > sensor_range:
                dx[r, s] = np.inf if s % 2 == 0 else -np.inf  # not sensed: empty until heard
                v[r, s] = inv[r, s] = 0.0
        for e in range(count[i]):
            # (sender, x, v, lane, a, t_sent): comms.table's record layout, read element by
            # element (a view of the record would cost more than the work on it).
            j, ln = int(data[i, e, 0]), int(data[i, e, 3])
            if sensing and abs(x[j] - x[i]) <= sensor_range and lane[j] >= 0:
                continue  # sensed exactly, already in the slots
            v_heard = data[i, e, 2]
            believed = data[i, e, 1] + (v_heard * (now - data[i, e, 5]) if dead_reckoning else 0.0)
            d = believed - x[i]
            if d > 0 or (d == 0 and ln != lane[i]):
                slot = 2 * ln
                if d < dx[r, slot]:
                    dx[r, slot], v[r, slot], inv[r, slot] = d, v_heard, inv_v_max[j]
            elif d < 0:
                slot = 2 * ln + 1
                if d > dx[r, slot]:
                    dx[r, slot], v[r, slot], inv[r, slot] = d, v_heard, inv_v_max[j]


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


@njit(cache=True)
def _encode_kinematic(dx, v, own_v, own_lane, x_max, out):
    k = dx.shape[1]
    for r in range(dx.shape[0]):
        for s in range(k):
            if abs(dx[r, s]) <= x_max:
                out[r, 3 * s] = dx[r, s]
                out[r, 3 * s + 1] = v[r, s] - own_v[r]
                out[r, 3 * s + 2] = 1.0
            else:
                out[r, 3 * s] = out[r, 3 * s + 1] = out[r, 3 * s + 2] = 0.0
        out[r, 3 * k] = own_v[r]
        out[r, 3 * k + 1] = own_lane[r] + 1


class ObservationModel:
    """Encodes slots into the scenario's observation kind; owns the observation space.

    ``paper``: MultiDiscrete [D_1..D_2L, V_1..V_2L]. D in 0..N_D (N_D: empty or at least
    x_max away); V in 0..N_V, or with signed relative speed -N_V..N_V shifted by +N_V.
    ``kinematic``: float32 [dx, dv, present] per slot, then own speed [m/s] and lane; with
    ``observation.normalised`` each divided by its bound, into [-1, 1].
    """

    def __init__(self, scenario: Scenario, v_cap_mps: float):
        self.cfg = cfg = scenario.observation
        self.n_slots = k = 2 * scenario.road.lanes
        self.signed = cfg.relative_speed == "signed"
        self.scale = None
        if cfg.kind == "paper":
            n_speed = 2 * cfg.n_v + 1 if self.signed else cfg.n_v + 1
            self.space = spaces.MultiDiscrete([cfg.n_d + 1] * k + [n_speed] * k)
        else:
            lo = np.array([-cfg.x_max_m, -v_cap_mps, 0.0] * k + [0.0, 1.0], dtype=np.float32)
            hi = np.array([cfg.x_max_m, v_cap_mps, 1.0] * k + [v_cap_mps, k / 2], dtype=np.float32)
            # normalised: each feature over its bound (dx / x_max, dv / v_cap, v / v_cap, lane / L)
            self.scale = (1.0 / hi).astype(np.float32) if cfg.normalised else None
            if self.scale is not None:
                lo, hi = lo * self.scale, hi * self.scale
            self.space = spaces.Box(lo, hi, dtype=np.float32)

    def observe_table(self, world: World, observers: np.ndarray, table, now_s: float, sensor_range_m: float,
                      dead_reckoning: bool) -> np.ndarray:
        """Observations from each observer's neighbour table and sensors."""
        cfg = self.cfg
        if cfg.kind == "kinematic":
            slots = table_slots(world, table, now_s, observers, sensor_range_m, dead_reckoning)
            return self.encode(world.v_mps[observers], world.lane[observers], slots)
        out = np.empty((observers.size, 2 * self.n_slots), dtype=np.int64)
        _observe_table_paper(world.sorted, world.f, world.i, observers, table.data, table.count, now_s,
                             sensor_range_m, dead_reckoning, cfg.n_d, cfg.n_v, cfg.x_max_m, self.signed, out)
        return out

    def observe_truth(self, world: World, observers: np.ndarray) -> np.ndarray:
        """Observations from the ground-truth view, slots and encoding in one compiled call."""
        cfg = self.cfg
        if cfg.kind == "kinematic":
            return self.encode(world.v_mps[observers], world.lane[observers], truth_slots(world, observers))
        out = np.empty((observers.size, 2 * self.n_slots), dtype=np.int64)
        observe_truth_paper(world.sorted, world.f, world.i, observers, cfg.n_d, cfg.n_v, cfg.x_max_m, self.signed, out)
        return out

    def encode(self, own_v_mps: np.ndarray, own_lane: np.ndarray, s: Slots) -> np.ndarray:
        cfg, n = self.cfg, own_v_mps.size
        if cfg.kind == "kinematic":
            out = np.empty((n, 3 * self.n_slots + 2), dtype=np.float32)
            _encode_kinematic(s.dx_m, s.v_mps, own_v_mps, own_lane, cfg.x_max_m, out)
            if self.scale is not None:
                out *= self.scale
        else:
            out = np.empty((n, 2 * self.n_slots), dtype=np.int64)
            _encode_paper(s.dx_m, s.v_mps, s.inv_v_max, own_v_mps, cfg.n_d, cfg.n_v, cfg.x_max_m,
                          self.signed, out)
        return out
