"""Initial positions and speeds: random but reproducible from the seed, never overlapping."""

from __future__ import annotations

import numpy as np
from numba import njit

from scenarios import Scenario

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
    """
    t, lanes = scenario.traffic, scenario.road.lanes
    v = rng.uniform(t.speed_min_mps, t.speed_max_mps, size=(lanes, t.n_per_lane))
    if t.placement == "spread":
        gaps = t.length_m + t.min_gap_m + np.maximum(
            0.0, stopping_distance_m(v[:, :-1], t.accel_mps2, scenario.dt_s)
            - stopping_distance_m(v[:, 1:], t.accel_mps2, scenario.dt_s))
        free = scenario.road.finish_m - t.spawn_start_m - gaps.sum(axis=1, keepdims=True)
        at = np.sort(rng.random((lanes, t.n_per_lane)), axis=1) * free  # validated: free >= 0
        extra = np.diff(at, axis=1, prepend=0.0)
    else:
        extra = rng.uniform(0.0, t.gap_extra_max_m, size=(lanes, t.n_per_lane))
    x = _lane_positions(v, extra, t.accel_mps2, scenario.dt_s, t.length_m, t.min_gap_m, t.spawn_start_m)
    lane = np.repeat(np.arange(lanes), t.n_per_lane)
    return x.ravel(), v.ravel(), lane


@njit(cache=True)
def _lane_positions(v, extra, brake_mps2, dt_s, length_m, min_gap_m, start_m):
    """x[l, j] = start + sum of extra[l, :j+1] + sum of the safe gaps behind j, each sum
    taken in order (as numpy's cumsum does)."""
    x = np.empty_like(v)
    for lane in range(v.shape[0]):
        extra_sum = gap_sum = 0.0
        for j in range(v.shape[1]):
            extra_sum += extra[lane, j]
            x[lane, j] = start_m + extra_sum
            if j > 0:
                gap_sum += safe_gap_m(v[lane, j - 1], v[lane, j], brake_mps2, dt_s, length_m, min_gap_m)
                x[lane, j] += gap_sum
    return x


def place_egos(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """Egos in the start lane, ``ego_k`` ``k * spacing_m`` behind ``ego_0``."""
    e = scenario.ego
    x = e.start_x_m - e.spacing_m * np.arange(e.count, dtype=np.float64)
    return x, np.full(e.count, e.start_speed_mps), np.full(e.count, e.start_lane - 1)
