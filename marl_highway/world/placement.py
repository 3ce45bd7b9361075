"""Initial positions and speeds: random but reproducible from the seed, never overlapping."""

from __future__ import annotations

import numpy as np
from numba import njit

from scenarios import Scenario

from comms.order import merge_sort

from .fcd import fcd_start
from .kinematics import stopping_distance_m


@njit(cache=True)
def safe_gap_m(v_follow_mps: float, v_lead_mps: float, brake_mps2: float, dt_s: float, lead_length_m: float,
               min_gap_m: float) -> float:
    """Front-to-front distance at which a follower can always stop behind its leader.

    Both brake fully from now on: the follower's stopping point must stay ``min_gap_m``
    behind the leader's tail, D(v_f) + length + min_gap <= gap + D(v_l).
    """
    stop_f = stopping_distance_m(v_follow_mps, brake_mps2, dt_s)
    stop_l = stopping_distance_m(v_lead_mps, brake_mps2, dt_s)
    return lead_length_m + min_gap_m + max(0.0, stop_f - stop_l)


def place_traffic(scenario: Scenario, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Positions, speeds and 0-based lanes of the 2n scripted vehicles, n per lane.

    Speeds are U[speed_min, speed_max]. Every vehicle stands at least the safe gap ahead
    of the one behind it, so the scripted traffic starts in a state from which it can
    never collide by itself. ``traffic.placement``:

    - ``spread``: each lane's fronts uniformly at random over [spawn_start_m, finish_m],
      conditioned on the safe gaps: n sorted U(0, free) draws, with free the span less
      the gaps, and the gaps added back in order (points with hard-core spacing).
    - ``platoon``: from ``spawn_start_m`` forwards, each vehicle the safe gap plus
      U(0, gap_extra_max_m) ahead of the one behind it.

    The draws are 2 x lanes x n uniforms from ``rng``: the speeds, then the positions.
    ``traffic.policy = "fcd"`` draws nothing: the traffic starts as its file does (``fcd_start``).
    """
    t, lanes = scenario.traffic, scenario.road.lanes
    if t.policy == "fcd":  # the traffic SUMO produced starts where its file starts
        return fcd_start(scenario)
    u = rng.random((2, lanes, t.n_per_lane))
    x, v = np.empty((lanes, t.n_per_lane)), np.empty((lanes, t.n_per_lane))
    place_lanes(u, placement_params(scenario), x, v, *place_scratch(t.n_per_lane))
    return x.ravel(), v.ravel(), np.repeat(np.arange(lanes), t.n_per_lane)


def placement_params(scenario: Scenario) -> np.ndarray:
    """What ``place_lanes`` takes: (speed_min, speed_max, spread, gap_extra_max, brake, dt,
    length, min_gap, spawn_start, finish)."""
    t = scenario.traffic
    return np.array([t.speed_min_mps, t.speed_max_mps, t.placement == "spread", t.gap_extra_max_m, t.accel_mps2,
                     scenario.dt_s, t.length_m, t.min_gap_m, t.spawn_start_m, scenario.road.finish_m])


def place_scratch(n_per_lane: int) -> tuple[np.ndarray, np.ndarray]:
    """``place_lanes``' buffers (floats, ints) for lanes of ``n_per_lane`` vehicles."""
    return np.empty((2, n_per_lane)), np.empty((2, n_per_lane), np.int64)


@njit(cache=True)
def place_lanes(u, params, x, v, floats, ints):
    """``place_traffic`` from its uniforms ``u`` (2, lanes, n) into ``x``, ``v`` (lanes, n);
    ``floats``, ``ints``: ``place_scratch(n)``, overwritten (so that a compiled caller
    allocates nothing)."""
    v_min, v_max, spread, extra_max, brake, dt, length, min_gap, start, finish = params
    lanes, n = v.shape
    extra, gaps, order, buffer = floats[0], floats[1], ints[0], ints[1]
    for lane in range(lanes):
        for j in range(n):
            v[lane, j] = v_min + (v_max - v_min) * u[0, lane, j]  # U[speed_min, speed_max]
        if spread:
            for j in range(n - 1):
                gaps[j] = length + min_gap + max(0.0, stopping_distance_m(v[lane, j], brake, dt)
                                                 - stopping_distance_m(v[lane, j + 1], brake, dt))
            free = finish - start - pairwise_sum(gaps[:n - 1])
            for j in range(n):
                order[j] = j
            merge_sort(order, n, u[1, lane], buffer)  # the draws in ascending order (np.sort)
            prev = 0.0
            for j in range(n):
                at = u[1, lane, order[j]] * free  # validated: free >= 0
                extra[j], prev = at - prev, at
        else:
            for j in range(n):
                extra[j] = extra_max * u[1, lane, j]  # U(0, gap_extra_max)
        _lane_positions(v[lane], extra, brake, dt, length, min_gap, start, x[lane])


@njit(cache=True)
def pairwise_sum(a):
    """sum(a) added up as numpy's ``sum`` does (pairwise over blocks of 8), so a placement
    is the same to the last bit whichever language computed it."""
    n = a.size
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
        i = 8
        while i < n - n % 8:
            r0, r1, r2, r3 = r0 + a[i], r1 + a[i + 1], r2 + a[i + 2], r3 + a[i + 3]
            r4, r5, r6, r7 = r4 + a[i + 4], r5 + a[i + 5], r6 + a[i + 6], r7 + a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return pairwise_sum(a[:half]) + pairwise_sum(a[half:])


@njit(cache=True)
def _lane_positions(v, extra, brake_mps2, dt_s, length_m, min_gap_m, start_m, x):
    """x[j] = start + sum of extra[:j+1] + sum of the safe gaps behind j, each sum taken in order."""
    extra_sum = gap_sum = 0.0
    for j in range(v.size):
        extra_sum += extra[j]
        x[j] = start_m + extra_sum
        if j > 0:
            gap_sum += safe_gap_m(v[j - 1], v[j], brake_mps2, dt_s, length_m, min_gap_m)
            x[j] += gap_sum


def place_egos(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """Egos in the start lane, ``ego_k`` ``k * spacing_m`` behind ``ego_0``."""
    e = scenario.ego
    x = e.start_x_m - e.spacing_m * np.arange(e.count, dtype=np.float64)
    return x, np.full(e.count, e.start_speed_mps), np.full(e.count, e.start_lane - 1)
