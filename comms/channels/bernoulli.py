"""i.i.d. loss: every message lost with the same probability."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Channel, model, param


@model("bernoulli")
@dataclass(frozen=True)
class Bernoulli(Channel):
    """i.i.d. loss with probability ``loss`` per message."""

    loss: float = param(0.0, 0.0, 1.0)

    @property
    def constant_reception(self) -> float | None:
        return 1.0 - self.loss

    def success(self, d_m):
        return np.full_like(d_m, 1.0 - self.loss, dtype=float)

    def receive(self, d_m, link_keys, rng):
        # The base class's draws and decisions, without building the probability array.
        return (rng.random(d_m.size) < 1.0 - self.loss) & (d_m <= self.range_m)
