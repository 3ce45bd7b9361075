"""Neighbour tables: per receiver, the newest state heard from each sender.

Row r of the (N, capacity) arrays holds receiver r's entries; ``count[r]`` of them are
in use. Rows grow (capacity doubles) when a receiver hears more senders than fit, so
nothing is ever dropped for lack of room.
"""

from __future__ import annotations

import numpy as np
from numba import njit


FIELDS = {"sender": (np.int64, -1), "x_m": (np.float64, 0.0), "v_mps": (np.float64, 0.0),
          "lane": (np.int64, 0), "a_mps2": (np.float64, 0.0), "t_sent_s": (np.float64, 0.0)}


class NeighbourTable:
    def __init__(self, n_vehicles: int, capacity: int = 16):
        self.n, self.capacity = n_vehicles, 0
        self.count = np.zeros(n_vehicles, dtype=np.int64)
        self._resize(max(1, min(capacity, n_vehicles)))

    def _resize(self, capacity: int) -> None:
        for name, (dtype, fill) in FIELDS.items():
            arr = np.full((self.n, capacity), fill, dtype=dtype)
            if self.capacity:
                arr[:, :self.capacity] = getattr(self, name)
            setattr(self, name, arr)
        self.capacity = capacity

    def deliver(self, receiver, sender, x_m, v_mps, lane, a_mps2, t_sent_s) -> None:
        """Store messages; a message older than what the table holds for that pair is ignored."""
        start = 0
        while True:
            start = _deliver(self.sender, self.x_m, self.v_mps, self.lane, self.a_mps2, self.t_sent_s, self.count,
                             receiver, sender, x_m, v_mps, lane, a_mps2, t_sent_s, start)
            if start == receiver.size:
                return
            self._resize(2 * self.capacity)

    def expire(self, now_s: float, max_age_s: float, gone: np.ndarray) -> None:
        """Drop entries older than ``max_age_s`` and entries from senders marked ``gone``."""
        _expire(self.sender, self.x_m, self.v_mps, self.lane, self.a_mps2, self.t_sent_s, self.count,
                now_s, max_age_s, gone)

    def entries(self, receiver: int) -> dict[int, dict[str, float]]:
        k = self.count[receiver]
        return {int(s): {"x": float(x), "v": float(v), "lane": int(ln) + 1, "a": float(a), "t_sent": float(t)}
                for s, x, v, ln, a, t in zip(self.sender[receiver, :k], self.x_m[receiver, :k],
                                             self.v_mps[receiver, :k], self.lane[receiver, :k],
                                             self.a_mps2[receiver, :k], self.t_sent_s[receiver, :k])}


@njit(cache=True)
def _deliver(t_sender, t_x, t_v, t_lane, t_a, t_time, count, receiver, sender, x, v, lane, a, t_sent, start):
    """Write messages from index ``start``; returns where it stopped (a row was full) or the end."""
    cap = t_sender.shape[1]
    for m in range(start, receiver.size):
        r, s = receiver[m], sender[m]
        slot = -1
        for e in range(count[r]):
            if t_sender[r, e] == s:
                slot = e
                break
        if slot >= 0:
            if t_sent[m] <= t_time[r, slot]:
                continue  # out of order: never overwrite newer information
        else:
            if count[r] == cap:
                return m
            slot = count[r]
            count[r] += 1
            t_sender[r, slot] = s
        t_x[r, slot], t_v[r, slot], t_lane[r, slot] = x[m], v[m], lane[m]
        t_a[r, slot], t_time[r, slot] = a[m], t_sent[m]
    return receiver.size


@njit(cache=True)
def _expire(t_sender, t_x, t_v, t_lane, t_a, t_time, count, now, max_age, gone):
    for r in range(count.size):
        keep = 0
        for e in range(count[r]):
            if now - t_time[r, e] <= max_age and not gone[t_sender[r, e]]:
                if keep != e:
                    t_sender[r, keep], t_x[r, keep], t_v[r, keep] = t_sender[r, e], t_x[r, e], t_v[r, e]
                    t_lane[r, keep], t_a[r, keep], t_time[r, keep] = t_lane[r, e], t_a[r, e], t_time[r, e]
                keep += 1
        for e in range(keep, count[r]):
            t_sender[r, e] = -1
        count[r] = keep
