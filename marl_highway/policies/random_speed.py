"""The paper's surrounding vehicles: random predefined speeds, kept safely, in their lane."""

from __future__ import annotations

import numpy as np
from numba import njit

from scenarios import Scenario

from ..world import World
from ..world.kinematics import displacement_m, speed_update, stopping_distance_m
from ..world.world import ACCEL, LANE, LEADER, LENGTH, V_MAX, V, X
from .targets import RngSource, TargetSpeeds
from .base import register

# Table I offsets within a lane's three actions.
ACCELERATE, DECELERATE, MAINTAIN = 0, 1, 2


@register("random_speed")
class RandomSpeedPolicy:
    """Drives any set of vehicles at random target speeds (``TargetSpeeds``), all in one call.

    A vehicle accelerates or decelerates (Table I) towards its target, keeps its lane,
    and never runs into the vehicle ahead: it takes the fastest of its wanted action or
    slower ones whose stopping point stays ``min_gap_m`` behind the leader's stopping
    point if the leader brakes at once. That invariant survives every step (braking
    keeps one's own stopping point, a leader can only push its own forward), so scripted
    vehicles fall in behind slower ones and every collision involves a vehicle that left
    the invariant: a learner.
    """

    def __init__(self, scenario: Scenario):
        self.dt_s = scenario.dt_s
        self.min_gap_m = scenario.traffic.min_gap_m
        self.targets = TargetSpeeds(scenario)

    def reset(self, world: World, vehicles: np.ndarray, rng: RngSource) -> None:
        """Start an episode: targets are the vehicles' initial speeds (``TargetSpeeds``)."""
        self.targets.reset(world, rng)

    def act(self, world: World, vehicles: np.ndarray) -> np.ndarray:
        """Table I actions for ``vehicles`` (world indices)."""
        target = self.targets.update(vehicles)
        out = np.empty(vehicles.size, dtype=np.int64)
        _choose(vehicles, target, world.f, world.i, world.dt_s, self.min_gap_m, out)
        return out


@njit(cache=True, inline="always")
def _stop_point(x, v, a_mps2, dt, v_max, sign):
    """Where a vehicle stops if it takes ``sign`` (+1, 0, -1) now and then brakes fully."""
    v_next = speed_update(v, sign * a_mps2, dt, v_max)
    return x + displacement_m(v, v_next, dt) + stopping_distance_m(v_next, a_mps2, dt)


@njit(cache=True, inline="always")
def _choose(vehicles, target, f, ints, dt, min_gap, out):
    x, v, length, accel, v_max = f[X], f[V], f[LENGTH], f[ACCEL], f[V_MAX]
    lane, leader = ints[LANE], ints[LEADER]
    for r in range(vehicles.size):
        i = vehicles[r]
        a = accel[i]
        diff = target[i] - v[i]
        want = 1 if diff > 0.5 * a * dt else (-1 if diff < -0.5 * a * dt else 0)
        j = leader[i]
        room = np.inf
        if j >= 0:  # the leader's stopping point if it brakes at once, less its length and a gap
            room = x[j] + stopping_distance_m(v[j], accel[j], dt) - length[j] - min_gap
        choice = DECELERATE
        if want == 1 and _stop_point(x[i], v[i], a, dt, v_max[i], 1.0) <= room:
            choice = ACCELERATE
        elif want >= 0 and _stop_point(x[i], v[i], a, dt, v_max[i], 0.0) <= room:
            choice = MAINTAIN
        out[r] = 3 * max(lane[i], 0) + choice
