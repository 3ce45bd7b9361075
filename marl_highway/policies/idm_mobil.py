"""Reactive traffic: IDM car-following with MOBIL lane changes, for all scripted vehicles in one call.

A Table I action picks a lane and the sign of the acceleration; its magnitude is the
vehicle's ``accel_mps2`` in the world. Learners keep theirs (``ego.accel_mps2``); this
policy sets its vehicles' magnitude every step to the IDM acceleration, so IDM's
continuous acceleration is realised exactly through the same discrete actions and the
same eq. (2)-(3) update as everyone else's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from scenarios import Scenario

from ..world import LANE_STRIDE_M, OFF_ROAD, World
from ..world.world import ACCEL, LANE, LEADER, LENGTH, ORDER, S_LANE, S_U, V, X
from .targets import RngSource, TargetSpeeds
from .base import register

ACCELERATE, DECELERATE, MAINTAIN = 0, 1, 2


@njit(cache=True, inline="always")
def idm_accel_mps2(v, v0, gap_m, dv, a_max, b, headway_s, s0, delta):
    """IDM: a_max [1 - (v / v0)^delta - (s* / s)^2], s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b))).

    ``dv`` is the approaching rate v - v_leader; ``gap_m`` is +inf with no leader and
    -inf (no physical gap) when the bodies already overlap.
    """
    free = 1.0 - (v / v0) ** delta if v0 > 0.0 else -1.0
    if gap_m == np.inf:
        return a_max * free
    if gap_m <= 0.0:
        return -np.inf
    s_star = s0 + max(0.0, v * headway_s + v * dv / (2.0 * math.sqrt(a_max * b)))
    return a_max * (free - (s_star / gap_m) ** 2)


@register("idm_mobil")
class IdmMobilPolicy:
    """IDM longitudinal control and MOBIL lane changes ([idm], [mobil] of the scenario).

    Desired speeds are the paper's random predefined speeds (``TargetSpeeds``); vehicles
    this policy does not drive (learners) enter MOBIL's sums as IDM drivers wanting their
    v_max. Neighbours in the other lanes are found by bisecting the step's sorted road
    coordinate, so a call is O(N log N).
    """

    def __init__(self, scenario: Scenario):
        i, m = scenario.idm, scenario.mobil
        self.idm = np.array([i.max_accel_mps2, i.comfort_brake_mps2, i.time_headway_s, i.min_gap_m, i.delta,
                             i.max_brake_mps2])
        self.mobil = np.array([m.politeness, m.safe_brake_mps2, m.threshold_mps2])
        self.n_lanes = scenario.road.lanes
        self.targets = TargetSpeeds(scenario)

    def reset(self, world: World, vehicles: np.ndarray, rng: RngSource) -> None:
        self.targets.reset(world, rng)
        others = np.ones(world.n, dtype=bool)
        others[vehicles] = False
        self.targets.mps[others] = world.v_max_mps[others]

    def act(self, world: World, vehicles: np.ndarray) -> np.ndarray:
        """Table I actions for ``vehicles``; sets their acceleration magnitude in the world."""
        v0 = self.targets.update(vehicles)
        out = np.empty(vehicles.size, dtype=np.int64)
        _drive(vehicles, v0, world.f, world.i, world.sorted, self.n_lanes, self.idm, self.mobil, out)
        return out


@njit(cache=True, inline="always")
def _follow(f, v0, i, j, idm):
    """IDM acceleration of vehicle ``i`` behind ``j`` (``j`` = -1: a free road)."""
    if j < 0:
        gap, dv = np.inf, 0.0
    else:
        gap, dv = f[X, j] - f[LENGTH, j] - f[X, i], f[V, i] - f[V, j]
        if gap <= 0.0:
            gap = -np.inf
    return idm_accel_mps2(f[V, i], v0[i], gap, dv, idm[0], idm[1], idm[2], idm[3], idm[4])


@njit(cache=True)
def _leaders(f, lane, off):
    """Each vehicle's leader if every vehicle were in ``lane`` (``off``: not on the road)."""
    n = lane.size
    u = np.empty(n)
    for k in range(n):
        u[k] = -np.inf if off[k] else lane[k] * LANE_STRIDE_M + f[X, k]
    order = np.argsort(u, kind="mergesort")
    lead = np.full(n, -1, dtype=np.int64)
    for k in range(n - 1):
        i, j = order[k], order[k + 1]
        if not off[i] and lane[j] == lane[i]:
            lead[i] = j
    return order, lead


@njit(cache=True)
def _drive(vehicles, v0, f, ints, sorted_, n_lanes, idm, mobil, out):
    """MOBIL lane choices, then conflicts resolved, then IDM against the leader each
    vehicle will have after the step (so a driver reacts to a cut-in in the same step)."""
    lane, leader, order = ints[LANE], ints[LEADER], ints[ORDER]
    n = lane.size
    off = lane == OFF_ROAD
    sorted_u, sorted_lane = sorted_[S_U, :n], sorted_[S_LANE]
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    politeness, safe_brake, threshold = mobil[0], mobil[1], mobil[2]
    target = lane.copy()  # vehicles not driven here are assumed to keep their lane
    changes = 0
    for r in range(vehicles.size):
        i = vehicles[r]
        if off[i] or n_lanes == 1:
            continue
        acc = _follow(f, v0, i, leader[i], idm)
        # MOBIL: the old follower o would follow i's leader instead of i.
        k = rank[i]
        o = order[k - 1] if k > 0 and lane[order[k - 1]] == lane[i] else -1
        o_gain = 0.0 if o < 0 else _follow(f, v0, o, leader[i], idm) - _follow(f, v0, o, i, idm)
        best = threshold
        for new_lane in (lane[i] - 1, lane[i] + 1):
            if new_lane < 0 or new_lane >= n_lanes:
                continue
            p = np.searchsorted(sorted_u, new_lane * LANE_STRIDE_M + f[X, i])
            ahead = order[p] if p < n and sorted_lane[p] == new_lane else -1
            behind = order[p - 1] if p > 0 and sorted_lane[p - 1] == new_lane else -1
            acc_new = _follow(f, v0, i, ahead, idm)
            if acc_new == -np.inf:
                continue  # no room beside the leader there
            b_gain = 0.0
            if behind >= 0:
                b_new = _follow(f, v0, behind, i, idm)
                if b_new < -safe_brake:
                    continue  # safety criterion: the new follower would brake too hard
                b_gain = b_new - _follow(f, v0, behind, ahead, idm)
            gain = acc_new - acc + politeness * (b_gain + o_gain)
            if gain > best:
                best, target[i] = gain, new_lane
        changes += target[i] != lane[i]
    lead = leader
    if changes:
        # Two vehicles that would meet in a lane they both move into: only the front one moves.
        new_order, _ = _leaders(f, target, off)
        cancel = np.zeros(n, dtype=np.bool_)
        for k in range(n - 1):
            i, j = new_order[k], new_order[k + 1]
            if (not off[i] and target[i] != lane[i] and target[j] == target[i] and target[j] != lane[j]):
                cancel[i] = True
        for i in range(n):
            if cancel[i]:
                target[i] = lane[i]
        _, lead = _leaders(f, target, off)
    for r in range(vehicles.size):
        i = vehicles[r]
        if off[i]:
            out[r] = MAINTAIN
            continue
        acc = min(max(_follow(f, v0, i, lead[i], idm), -idm[5]), idm[0])
        f[ACCEL, i] = abs(acc)
        out[r] = 3 * target[i] + (ACCELERATE if acc > 0.0 else (DECELERATE if acc < 0.0 else MAINTAIN))
