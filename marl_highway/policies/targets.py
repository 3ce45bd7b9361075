"""The paper's random predefined speeds: what each scripted vehicle wants to drive at."""

from __future__ import annotations

import numpy as np

from scenarios import Scenario

from ..world import World


class TargetSpeeds:
    """Each vehicle's wanted speed [m/s]: its initial speed, redrawn from
    U[speed_min, speed_max] by a Poisson process of rate ``traffic.speed_change_hz``.

    The draws per step do not depend on the traffic state, so a seed gives every
    algorithm the same speed schedule.
    """

    def __init__(self, scenario: Scenario):
        t = scenario.traffic
        self.speed_min_mps, self.speed_max_mps = t.speed_min_mps, t.speed_max_mps
        self.p_change = -np.expm1(-t.speed_change_hz * scenario.dt_s)
        self.mps = np.zeros(0)
        self.rng: np.random.Generator | None = None

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self.rng = rng
        self.mps = world.v_mps.copy()

    def update(self, vehicles: np.ndarray) -> np.ndarray:
        """Redraw some of ``vehicles``' targets for this step; the targets of all vehicles."""
        if self.rng is None:
            raise RuntimeError(f"{type(self).__name__}: act() called before reset()")
        if self.p_change == 0.0:
            return self.mps  # never redrawn: the draws would change nothing (the stream is this policy's own)
        n = vehicles.size
        redraw = self.rng.random(n) < self.p_change
        drawn = self.rng.uniform(self.speed_min_mps, self.speed_max_mps, n)
        self.mps[vehicles[redraw]] = drawn[redraw]
        return self.mps
