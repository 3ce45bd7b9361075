"""Kinematic features, as highway-env's: float32 [dx, dv, present] per slot, then own speed
[m/s] and 1-based lane; with ``observation.normalised`` each divided by its bound, into [-1, 1]."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from numba import njit

from .base import ObservationKind, register
from .slots import Slots


@register("kinematic")
class Kinematic(ObservationKind):
    def __init__(self, scenario):
        super().__init__(scenario)
        cfg, k, v_cap_mps = self.cfg, self.n_slots, scenario.v_cap_mps
        lo = np.array([-cfg.x_max_m, -v_cap_mps, 0.0] * k + [0.0, 1.0], dtype=np.float32)
        hi = np.array([cfg.x_max_m, v_cap_mps, 1.0] * k + [v_cap_mps, k / 2], dtype=np.float32)
        # normalised: each feature over its bound (dx / x_max, dv / v_cap, v / v_cap, lane / L)
        self.scale = (1.0 / hi).astype(np.float32) if cfg.normalised else None
        if self.scale is not None:
            lo, hi = lo * self.scale, hi * self.scale
        self.space = spaces.Box(lo, hi, dtype=np.float32)

    @property
    def feature_names(self):
        per_slot = [f"{name}{s + 1}" for s in range(self.n_slots) for name in ("dx", "dv", "present")]
        return [*per_slot, "v", "lane"]

    def encode(self, own_v_mps, own_lane, s: Slots):
        out = np.empty((own_v_mps.size, self.width), dtype=np.float32)
        _encode_kinematic(s.dx_m, s.v_mps, own_v_mps, own_lane, self.cfg.x_max_m, out)
        if self.scale is not None:
            out *= self.scale
        return out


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
