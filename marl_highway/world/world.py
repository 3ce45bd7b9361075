"""The road and every vehicle on it as a struct of arrays, stepped all at once."""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.order import sort_all
from scenarios import MAX_LANES, Scenario

from .collisions import collided
from .kinematics import displacement_m, speed_update
from .placement import place_egos, place_traffic

OFF_ROAD = -1  # lane index of a vehicle that left the road (finished or crashed)
# Lanes sit this far apart in the road coordinate u = lane * stride + x, so one sort of u
# orders vehicles by lane then position, and |du| <= x_max can only hold within a lane.
# At this stride float64 resolves positions to about 1e-7 m (2^-23 m in the top lane).
LANE_STRIDE_M = 1e9
ACCEL_SIGN = np.array([1.0, -1.0, 0.0])  # Table I: accelerate, decelerate, maintain speed
# Table I by action (3 * lane + kind), for as many lanes as a road may have: the lane
# chosen and the sign of the acceleration, looked up (Python's // and % of a signed int
# cost a vehicle's move more than a third of its time).
TARGET_LANE = np.arange(3 * MAX_LANES) // 3
SIGN_OF_ACTION = np.tile(ACCEL_SIGN, MAX_LANES)



# Rows of the packed state. Compiled code takes these few 2D arrays rather than a dozen
# 1D ones: every array argument costs a fraction of a microsecond to pass in.
class FloatRow(IntEnum):
    """Rows of ``World.f`` (10, n)."""

    X = 0  # front bumper [m]
    X_PREV = 1  # before the step [m]
    V = 2  # [m/s]
    A = 3  # realised in the step [m/s^2]
    LENGTH = 4  # [m]
    V_MAX = 5  # [m/s]
    INV_V_MAX = 6  # 1 / v_max [s/m]
    ACCEL = 7  # the magnitude of a Table I acceleration [m/s^2]
    U = 8  # road coordinate lane * LANE_STRIDE_M + x (-inf off the road)
    U_PREV = 9  # the same with x before the step


class IntRow(IntEnum):
    """Rows of ``World.i`` (6, n)."""

    LANE = 0  # 0-based; OFF_ROAD when gone
    ORDER = 1  # the sort of u
    LEADER = 2  # the vehicle ahead in the lane, or -1
    COLLISION = 3  # collided in the last step (0/1)
    IS_EGO = 4
    ACTION = 5  # the last Table I action


class SortedRow(IntEnum):
    """Rows of ``World.sorted`` (5, n + 1): copies in road order, with a sentinel."""

    S_U = 0
    S_X = 1
    S_LANE = 2
    S_V = 3
    S_INV_V_MAX = 4


X, X_PREV, V, A, LENGTH, V_MAX, INV_V_MAX, ACCEL, U, U_PREV = FloatRow
LANE, ORDER, LEADER, COLLISION, IS_EGO, ACTION = IntRow
S_U, S_X, S_LANE, S_V, S_INV_V_MAX = SortedRow


class World:
    """Vehicle state (0-based lanes inside; user-facing lanes are 1-based as in the paper).

    ``x_m`` is the front bumper; a vehicle spans [x - length, x]. ``order`` sorts the
    road coordinate ``u``: the one sort each step that collisions, observations and
    car-following all read. Row ``S_*`` of ``sorted`` holds the sorted u, x, lane, v and
    1/v_max with a sentinel at the end (u = x = +inf, in no lane), which index -1 and n
    both reach. The named attributes are views of the packed rows.
    """

    def __init__(self, scenario: Scenario, x_m, v_mps, lane, length_m, v_max_mps, accel_mps2, is_ego):
        self.dt_s = scenario.dt_s
        self.n_lanes = scenario.road.lanes
        n = len(x_m)
        self.f = np.zeros((len(FloatRow), n))
        self.i = np.zeros((len(IntRow), n), dtype=np.int64)
        self.sorted = np.zeros((len(SortedRow), n + 1))
        self.sorted[S_U, n] = self.sorted[S_X, n] = np.inf
        self.sorted[S_LANE, n] = -2  # the sentinel is in no lane
        self.sorted[S_INV_V_MAX, n] = 1.0
        i = self.i
        self._bind_views()
        self.x_m[:], self.v_mps[:], self.lane[:] = x_m, v_mps, lane
        self.length_m[:], self.v_max_mps[:], self.accel_mps2[:] = length_m, v_max_mps, accel_mps2
        self.inv_v_max[:] = 1.0 / self.v_max_mps
        self.is_ego = np.array(is_ego, dtype=bool)
        i[IS_EGO] = self.is_ego
        i[ACTION] = 2  # Table I "maintain" in lane 1, until a first action; vehicles off the road keep theirs
        i[ORDER] = np.arange(n)  # a permutation, which each sort starts from
        self.t_s = 0.0
        self.sort()

    def _bind_views(self) -> None:
        f, i = self.f, self.i
        self.x_m, self.v_mps, self.a_mps2, self.length_m = f[X], f[V], f[A], f[LENGTH]
        self.v_max_mps, self.inv_v_max, self.accel_mps2, self.u = f[V_MAX], f[INV_V_MAX], f[ACCEL], f[U]
        self.lane, self.order, self.leader, self.collision = i[LANE], i[ORDER], i[LEADER], i[COLLISION]
        self.sorted_u, self.sorted_x_m, self.sorted_v_mps = self.sorted[S_U], self.sorted[S_X], self.sorted[S_V]
        self.sorted_lane, self.sorted_inv_v_max = self.sorted[S_LANE], self.sorted[S_INV_V_MAX]

    # Pickled, the named views would come back as copies: keep the packed rows, bind anew.
    _STATE = ("dt_s", "n_lanes", "f", "i", "sorted", "is_ego", "t_s")

    def __getstate__(self) -> dict:
        return {k: self.__dict__[k] for k in self._STATE}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    @classmethod
    def from_scenario(cls, scenario: Scenario, rng: np.random.Generator) -> World:
        tx, tv, tl = place_traffic(scenario, rng)
        ex, ev, el, length, v_max, accel, is_ego = fixed_rows(scenario)
        return cls(scenario, x_m=np.concatenate([ex, tx]), v_mps=np.concatenate([ev, tv]),
                   lane=np.concatenate([el, tl]), length_m=length, v_max_mps=v_max, accel_mps2=accel, is_ego=is_ego)

    @property
    def n(self) -> int:
        return self.x_m.size

    def sort(self) -> None:
        self.f[X_PREV] = self.f[X]
        _sort(self.f, self.i, self.sorted)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply one Table I action per vehicle for ``dt_s``; return who collided (0/1)."""
        step_world(self.f, self.i, self.sorted, action, self.dt_s)
        self.t_s += self.dt_s
        return self.collision

    def remove(self, vehicles: np.ndarray) -> None:
        """Take vehicles off the road: they no longer block, see or get seen."""
        if vehicles.size:
            self.lane[vehicles] = OFF_ROAD
            self.v_mps[vehicles] = 0.0
            self.sort()

    def overlapping_pairs(self) -> np.ndarray:
        """(behind, ahead) index pairs of neighbours in a lane whose bodies overlap."""
        o = self.order
        ahead, behind = o[1:], o[:-1]
        bad = self.u[ahead] - self.length_m[ahead] < self.u[behind]
        return np.stack([behind[bad], ahead[bad]], axis=1)


_FIXED_ROWS: dict[int, tuple[Scenario, tuple[np.ndarray, ...]]] = {}


def fixed_rows(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """What every episode of a scenario starts with alike: the egos' x, v and lane, and
    every vehicle's length, v_max, acceleration and whether it is an ego (read only).
    Cached by identity: hashing a scenario would cost more than building the rows."""
    hit = _FIXED_ROWS.get(id(scenario))
    if hit is not None and hit[0] is scenario:
        return hit[1]
    if len(_FIXED_ROWS) >= 16:
        _FIXED_ROWS.clear()
    ex, ev, el = place_egos(scenario)
    e, t, k = scenario.ego, scenario.traffic, scenario.ego.count
    m = t.n_per_lane * scenario.road.lanes
    rows = (ex, ev, el, np.concatenate([np.full(k, e.length_m), np.full(m, t.length_m)]),
            np.concatenate([np.full(k, e.v_max_mps), np.full(m, t.speed_max_mps)]),
            np.concatenate([np.full(k, e.accel_mps2), np.full(m, t.accel_mps2)]), np.arange(k + m) < k)
    for r in rows:
        r.flags.writeable = False
    _FIXED_ROWS[id(scenario)] = (scenario, rows)
    return rows


@njit(cache=True, inline="always")
def step_world(f, i, sorted_, action, dt):
    """The whole physical step in one compiled call: move, sort, detect collisions."""
    _advance(f, i, action, dt)
    _sort(f, i, sorted_)
    collided(i[ORDER], f[U_PREV], f[U], f[LENGTH], i[COLLISION])


@njit(cache=True, inline="always")
def _advance(f, i, action, dt):
    """One step of every vehicle on the road under its Table I action (x before it kept
    in X_PREV)."""
    x, v, a_out, lane = f[X], f[V], f[A], i[LANE]
    for k in range(x.size):
        f[X_PREV, k] = x[k]  # (element by element: numba copies a row onto its own array via a temporary)
        if lane[k] == OFF_ROAD:
            a_out[k] = 0.0
            continue
        a = min(max(action[k], 0), TARGET_LANE.size - 1)  # (checked by the callers: clipped, a read stays inside)
        # One lane per step towards the chosen lane, without a branch (random choices mispredict).
        target = TARGET_LANE[a]
        lane[k] += (target > lane[k]) - (target < lane[k])
        v_prev = v[k]
        v[k] = speed_update(v_prev, SIGN_OF_ACTION[a] * f[ACCEL, k], dt, f[V_MAX, k])  # eq. (3)
        a_out[k] = (v[k] - v_prev) / dt  # eq. (2): the acceleration realised
        x[k] += displacement_m(v_prev, v[k], dt)  # eq. (2)


@njit(cache=True, inline="always")
def _sort(f, i, sorted_):
    """Road coordinates (with the lane after the step and the previous x), the sort of
    u, the sorted copies, and each vehicle's leader."""
    lane, order, leader = i[LANE], i[ORDER], i[LEADER]
    n = lane.size
    for k in range(n):
        if lane[k] == OFF_ROAD:
            f[U, k] = f[U_PREV, k] = -np.inf
        else:
            f[U, k] = lane[k] * LANE_STRIDE_M + f[X, k]
            f[U_PREV, k] = lane[k] * LANE_STRIDE_M + f[X_PREV, k]
    # From last step's order, which a step changes little but for lane changes (the
    # leaders' row, rewritten below, lends its memory to a fresh sort).
    sort_all(order, f[U], leader, 8 * n)
    for k in range(n):
        j = order[k]
        sorted_[S_U, k], sorted_[S_X, k], sorted_[S_LANE, k] = f[U, j], f[X, j], lane[j]
        sorted_[S_V, k], sorted_[S_INV_V_MAX, k] = f[V, j], f[INV_V_MAX, j]
        ahead = order[min(k + 1, n - 1)]  # (chosen, not branched on: where a lane ends is as good as random)
        leader[j] = ahead if (k + 1 < n) & (lane[j] != OFF_ROAD) & (lane[ahead] == lane[j]) else -1
