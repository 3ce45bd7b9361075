"""Burst loss: Gilbert-Elliott, a two-state Markov chain per link (Blazek & Mecklenbrauker,
IEEE T-ITS 2019, fitted to 802.11p traces)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import _check_ranges, model, param


@model("gilbert_elliott")
@dataclass(eq=False)  # it keeps each link's state: one instance per network
class GilbertElliott:
    """Burst loss: a two-state Markov chain per link, everything lost in the bad state.

    From mean loss pi and mean burst length b (in messages): P(bad -> good) r = 1 / b,
    P(good -> bad) p = pi r / (1 - pi), so the stationary loss is p / (p + r) = pi. A
    link met for the first time (or unused for ``forget_after`` calls) starts in its
    stationary state; each message on a link is one step of its chain.
    """

    loss: float = param(0.0, 0.0, 1.0)
    burst_length: float = param(1.0, 1.0, 1e6)  # [messages]
    range_m: float = param(math.inf, 0.0, math.inf)

    forget_after = 1000  # calls without a message after which a link's state is dropped
    constant_reception = None  # each link's chance depends on its history

    def __post_init__(self) -> None:
        _check_ranges(self)
        if self.loss >= 1.0:
            raise ValueError(f"loss = {self.loss!r}: Gilbert-Elliott needs a mean loss below 1")
        self.r = 1.0 / self.burst_length
        self.p = self.loss * self.r / (1.0 - self.loss)
        self._keys = np.zeros(0, dtype=np.int64)  # sorted keys of links with a state
        self._bad = np.zeros(0, dtype=bool)
        self._used = np.zeros(0, dtype=np.int64)
        self._calls = 0

    def reception_probability(self, d_m):
        d = np.asarray(d_m, dtype=float)
        return np.where(d <= self.range_m, 1.0 - self.loss, 0.0)

    def receive(self, d_m, link_keys, rng):
        self._calls += 1
        n = link_keys.size
        start_bad = rng.random(n) < self.loss
        u = rng.random(n)
        known = np.zeros(n, dtype=bool)
        pos = np.zeros(n, dtype=np.int64)
        if self._keys.size:
            pos = np.minimum(np.searchsorted(self._keys, link_keys), self._keys.size - 1)
            known = self._keys[pos] == link_keys
        was_bad = np.where(known, self._bad[pos] if self._keys.size else False, start_bad)
        bad = np.where(was_bad, u >= self.r, u < self.p)
        self._bad[pos[known]], self._used[pos[known]] = bad[known], self._calls
        keep = self._calls - self._used < self.forget_after
        new = ~known
        keys = np.concatenate([self._keys[keep], link_keys[new]])
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._bad = np.concatenate([self._bad[keep], bad[new]])[order]
        self._used = np.concatenate([self._used[keep], np.full(int(new.sum()), self._calls)])[order]
        return ~bad & (np.asarray(d_m) <= self.range_m)
