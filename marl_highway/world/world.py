"""The road and every vehicle on it as a struct of arrays, stepped all at once."""

from __future__ import annotations

import numpy as np
from numba import njit

from scenarios import Scenario

from .collisions import collided
from .kinematics import displacement_m, speed_update
from .placement import place_egos, place_traffic

OFF_ROAD = -1  # lane index of a vehicle that left the road (finished or crashed)
# Lanes sit this far apart in the road coordinate u = lane * stride + x, so one sort of u
# orders vehicles by lane then position, and |du| <= x_max can only hold within a lane.
# At this stride float64 resolves positions to about 1e-7 m (2^-23 m in the top lane).
LANE_STRIDE_M = 1e9
ACCEL_SIGN = np.array([1.0, -1.0, 0.0])  # Table I: accelerate, decelerate, maintain speed


class World:
    """Vehicle state (0-based lanes inside; user-facing lanes are 1-based as in the paper).

    ``x_m`` is the front bumper; a vehicle spans [x - length, x]. ``order`` sorts the
    road coordinate ``u``: the one sort each step that collisions, observations and
    car-following all read. ``sorted_*`` hold the sorted u, x, lane, v and 1/v_max with a
    sentinel at the end (u = x = +inf, in no lane), which index -1 and n both reach.
    """

    def __init__(self, scenario: Scenario, x_m, v_mps, lane, length_m, v_max_mps, accel_mps2, is_ego):
        self.dt_s = scenario.dt_s
        self.n_lanes = scenario.road.lanes
        self.x_m = np.array(x_m, dtype=np.float64)
        self.v_mps = np.array(v_mps, dtype=np.float64)
        self.lane = np.array(lane, dtype=np.int64)
        self.length_m = np.array(length_m, dtype=np.float64)
        self.v_max_mps = np.array(v_max_mps, dtype=np.float64)
        self.accel_mps2 = np.array(accel_mps2, dtype=np.float64)
        self.is_ego = np.array(is_ego, dtype=bool)
        n = self.n
        self.inv_v_max = 1.0 / self.v_max_mps
        self.a_mps2 = np.zeros(n)
        self.t_s = 0.0
        self.lane_offset_m = np.arange(self.n_lanes) * LANE_STRIDE_M
        self.u = np.zeros(n)
        self._u_prev = np.zeros(n)
        self._x_prev = np.zeros(n)
        self.order = np.arange(n)
        self.leader = np.full(n, -1)
        self.collision = np.zeros(n, dtype=bool)
        self.sorted_u = np.full(n + 1, np.inf)
        self.sorted_x_m = np.full(n + 1, np.inf)
        self.sorted_lane = np.full(n + 1, -2)  # the sentinel is in no lane
        self.sorted_v_mps = np.zeros(n + 1)
        self.sorted_inv_v_max = np.ones(n + 1)
        self.sort()

    @classmethod
    def from_scenario(cls, scenario: Scenario, rng: np.random.Generator) -> World:
        ex, ev, el = place_egos(scenario)
        tx, tv, tl = place_traffic(scenario, rng)
        e, t, k, m = scenario.ego, scenario.traffic, scenario.ego.count, tx.size
        return cls(scenario,
                   x_m=np.concatenate([ex, tx]), v_mps=np.concatenate([ev, tv]),
                   lane=np.concatenate([el, tl]),
                   length_m=np.concatenate([np.full(k, e.length_m), np.full(m, t.length_m)]),
                   v_max_mps=np.concatenate([np.full(k, e.v_max_mps), np.full(m, t.speed_max_mps)]),
                   accel_mps2=np.concatenate([np.full(k, e.accel_mps2), np.full(m, t.accel_mps2)]),
                   is_ego=np.arange(k + m) < k)

    @property
    def n(self) -> int:
        return self.x_m.size

    @property
    def on_road(self) -> np.ndarray:
        return self.lane != OFF_ROAD

    def sort(self) -> None:
        _sort(self.x_m, self.x_m, self.lane, self.v_mps, self.inv_v_max, self.u, self._u_prev, self.order,
              self.leader, self.sorted_u, self.sorted_x_m, self.sorted_lane, self.sorted_v_mps, self.sorted_inv_v_max)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply one Table I action per vehicle for ``dt_s``; return who collided."""
        _step(self.x_m, self._x_prev, self.v_mps, self.a_mps2, self.lane, self.accel_mps2, self.v_max_mps,
              self.inv_v_max, self.length_m, action, self.dt_s, self.u, self._u_prev, self.order, self.leader,
              self.sorted_u, self.sorted_x_m, self.sorted_lane, self.sorted_v_mps, self.sorted_inv_v_max,
              self.collision)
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


@njit(cache=True)
def _step(x, x_prev, v, a_out, lane, accel, v_max, inv_v_max, length, action, dt, u, u_prev, order,
          leader, sorted_u, sorted_x, sorted_lane, sorted_v, sorted_inv, collision):
    """The whole physical step in one compiled call: move, sort, detect collisions."""
    x_prev[:] = x
    _advance(x, v, a_out, lane, accel, v_max, action, dt)
    _sort(x_prev, x, lane, v, inv_v_max, u, u_prev, order, leader, sorted_u, sorted_x, sorted_lane, sorted_v,
          sorted_inv)
    collided(order, u_prev, u, length, collision)


@njit(cache=True)
def _advance(x, v, a_out, lane, accel, v_max, action, dt):
    """One step of every vehicle on the road under its Table I action."""
    for i in range(x.size):
        if lane[i] == OFF_ROAD:
            a_out[i] = 0.0
            continue
        target = action[i] // 3  # one lane per step towards the chosen lane
        if target > lane[i]:
            lane[i] += 1
        elif target < lane[i]:
            lane[i] -= 1
        v_prev = v[i]
        v[i] = speed_update(v_prev, ACCEL_SIGN[action[i] % 3] * accel[i], dt, v_max[i])  # eq. (3)
        a_out[i] = (v[i] - v_prev) / dt  # eq. (2): the acceleration realised
        x[i] += displacement_m(v_prev, v[i], dt)  # eq. (2)


@njit(cache=True)
def _sort(x_prev, x, lane, v, inv_v_max, u, u_prev, order, leader, sorted_u, sorted_x, sorted_lane, sorted_v,
          sorted_inv):
    """Road coordinates, the sort of u, sorted copies, and each vehicle's leader."""
    n = x.size
    for i in range(n):
        if lane[i] == OFF_ROAD:
            u[i] = u_prev[i] = -np.inf
        else:
            u[i] = lane[i] * LANE_STRIDE_M + x[i]
            u_prev[i] = lane[i] * LANE_STRIDE_M + x_prev[i]
    order[:] = np.argsort(u, kind="mergesort")
    for k in range(n):
        j = order[k]
        sorted_u[k], sorted_x[k], sorted_lane[k] = u[j], x[j], lane[j]
        sorted_v[k], sorted_inv[k] = v[j], inv_v_max[j]
        leader[j] = -1
        if k + 1 < n and lane[j] != OFF_ROAD and lane[order[k + 1]] == lane[j]:
            leader[j] = order[k + 1]
