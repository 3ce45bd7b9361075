"""Neighbour tables: per receiver, the newest state heard from each sender.

Entry e of receiver r is the record ``data[r, e]`` = (sender, x, v, lane, a, t_sent), all
float64 (ids and lanes are exact), so writing one message touches one cache line.
``count[r]`` entries of row r are in use. Rows grow (capacity doubles) when a receiver
hears more senders than fit, so nothing is ever dropped for lack of room.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .links import links_in_range

SENDER, X, V, LANE, A, T_SENT = range(6)


class NeighbourTable:
    def __init__(self, n_vehicles: int, capacity: int = 16):
        self.n = n_vehicles
        self.count = np.zeros(n_vehicles, dtype=np.int64)
        self._cursor = np.zeros(n_vehicles, dtype=np.int64)  # where each row's last lookup matched
        self.data = np.zeros((n_vehicles, max(1, min(capacity, n_vehicles)), 6))

    @property
    def capacity(self) -> int:
        return self.data.shape[1]

    # Named views of the records that the metrics read.
    sender = property(lambda self: self.data[:, :, SENDER].astype(np.int64))
    x_m = property(lambda self: self.data[:, :, X])
    t_sent_s = property(lambda self: self.data[:, :, T_SENT])

    def deliver(self, receiver, sender, source, x_m, v_mps, lane, a_mps2, t_sent_s) -> None:
        """Store messages: message m, from ``sender[m]`` to ``receiver[m]``, carries entry
        ``source[m]`` of the state arrays (the sender's own index when it is read straight
        from the vehicles' state). A message older than what the table holds is ignored."""
        start = 0
        while True:
            start = _deliver(self.data, self.count, self._cursor, receiver, sender, source, x_m, v_mps, lane,
                             a_mps2, t_sent_s, start)
            if start == receiver.size:
                return
            grown = np.zeros((self.n, 2 * self.capacity, 6))
            grown[:, :self.capacity] = self.data
            self.data = grown

    def deliver_in_range(self, x_m, v_mps, lane, a_mps2, senders, on, range_m, now_s, max_age_s, gone) -> int:
        """The deterministic channel without latency, fused: see ``deliver_in_range`` below."""
        start = 0
        while True:
            links = deliver_in_range(self.data, self.count, self._cursor, x_m, v_mps, lane, a_mps2, senders, on,
                                     range_m, now_s, max_age_s, gone, start)
            if links >= 0:
                return links
            start = -1 - links
            grown = np.zeros((self.n, 2 * self.capacity, 6))
            grown[:, :self.capacity] = self.data
            self.data = grown

    def expire(self, now_s: float, max_age_s: float, gone: np.ndarray) -> None:
        """Drop entries older than ``max_age_s`` and entries from senders marked ``gone``."""
        _expire(self.data, self.count, self._cursor, now_s, max_age_s, gone)

    def entries(self, receiver: int) -> dict[int, dict[str, float]]:
        rows = self.data[receiver, :self.count[receiver]]
        return {int(e[SENDER]): {"x": float(e[X]), "v": float(e[V]), "lane": int(e[LANE]) + 1, "a": float(e[A]),
                                 "t_sent": float(e[T_SENT])} for e in rows}


@njit(cache=True)
def _slot(data, count, cursor, r, sender):
    """Row r's entry for ``sender``, appended (t_sent -inf) if new; -1 if the row is full.

    The scan starts just after the row's previous match: messages reach a receiver in
    nearly the same sender order every step, so a lookup usually takes one comparison.
    """
    s = float(sender)
    c = count[r]
    e = cursor[r]
    for _ in range(c):
        if e >= c:
            e = 0
        if data[r, e, SENDER] == s:
            cursor[r] = e + 1
            return e
        e += 1
    if c == data.shape[1]:
        return -1
    count[r] = c + 1
    data[r, c, SENDER] = s
    data[r, c, T_SENT] = -np.inf
    cursor[r] = c + 1
    return c


@njit(cache=True)
def _deliver(data, count, cursor, receiver, sender, source, x, v, lane, a, t_sent, start):
    """Write messages from index ``start``; returns where it stopped (a row was full) or the end."""
    for m in range(start, receiver.size):
        r, i = receiver[m], source[m]
        slot = _slot(data, count, cursor, r, sender[m])
        if slot < 0:
            return m
        if t_sent[i] <= data[r, slot, T_SENT]:
            continue  # out of order: never overwrite newer information
        data[r, slot, X] = x[i]
        data[r, slot, V] = v[i]
        data[r, slot, LANE] = lane[i]
        data[r, slot, A] = a[i]
        data[r, slot, T_SENT] = t_sent[i]
    return receiver.size


@njit(cache=True)
def deliver_in_range(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, start):
    """The deterministic channel without latency, in one compiled call: every sender's
    current state into the table of every receiver in range, then expiry. Returns the
    number of links, or -1 - m if a row filled at link m (grow the table, call again
    with ``start = m``: the links come out the same)."""
    s, r, _ = links_in_range(x, senders, on, range_m)
    stop = _deliver(data, count, cursor, r, s, s, x, v, lane, a, np.full(x.size, now), start)
    if stop < r.size:
        return -1 - stop
    _expire(data, count, cursor, now, max_age, gone)
    return r.size


@njit(cache=True)
def _expire(data, count, cursor, now, max_age, gone):
    for r in range(count.size):
        keep = 0
        for e in range(count[r]):
            if now - data[r, e, T_SENT] <= max_age and not gone[int(data[r, e, SENDER])]:
                if keep != e:
                    data[r, keep] = data[r, e]
                keep += 1
        count[r] = keep
        cursor[r] = 0
