"""The paper's random predefined speeds: what each scripted vehicle wants to drive at."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from scenarios import Scenario

from ..world import World


# A policy's randomness: a Generator, or a function that makes one when first needed.
RngSource = np.random.Generator | Callable[[], np.random.Generator]


class TargetSpeeds:
    """Each vehicle's wanted speed [m/s]: its initial speed, redrawn from
    U[speed_min, speed_max] by a Poisson process of rate ``traffic.speed_change_hz``.
    A vehicle that starts outside that range (an ego from standstill, driven by the traffic
    policy) wants the nearest speed within it. The traffic starts inside the range, so only
    such vehicles change, and no draw is made for them.

    The draws per step do not depend on the traffic state, so a seed gives every
    algorithm the same speed schedule.
    """

    def __init__(self, scenario: Scenario):
        t = scenario.traffic
        self.speed_min_mps, self.speed_max_mps = t.speed_min_mps, t.speed_max_mps
        self.p_change = -np.expm1(-t.speed_change_hz * scenario.dt_s)
        self.mps = np.zeros(0)
        self._make_rng: RngSource | None = None
        self._rng: np.random.Generator | None = None

    def reset(self, world: World, rng: RngSource) -> None:
        """``rng``: a Generator, or a function that makes one, called on the first draw."""
        self._make_rng, self._rng = rng, rng if isinstance(rng, np.random.Generator) else None
        self.mps = np.clip(world.v_mps, self.speed_min_mps, self.speed_max_mps)

    def update(self, vehicles: np.ndarray) -> np.ndarray:
        """Redraw some of ``vehicles``' targets for this step; the targets of all vehicles."""
        if self._make_rng is None:
            raise RuntimeError(f"{type(self).__name__}: act() called before reset()")
        if self.p_change == 0.0:
            return self.mps  # never redrawn: the draws would change nothing (the stream is this policy's own)
        if self._rng is None:
            self._rng = self._make_rng()
        n = vehicles.size
        redraw = self._rng.random(n) < self.p_change
        drawn = self._rng.uniform(self.speed_min_mps, self.speed_max_mps, n)
        self.mps[vehicles[redraw]] = drawn[redraw]
        return self.mps
