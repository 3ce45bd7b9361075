"""Neighbour tables: per receiver, the newest state heard from each sender.

Entry e of receiver r is the record ``data[r, e]`` = (sender, x, v, lane, a, t_sent, source),
all float64 (ids and lanes are exact), so writing one message touches one cache line. The
sender is the vehicle the entry is about; ``source`` the one it was heard from: the sender
itself, or with collective perception another vehicle whose sensors saw it. Only a table
made ``with_sources`` keeps that field (it costs every write 8 more bytes); without it, the
source of every entry is its sender.
``count[r]`` entries of row r are in use. Rows grow (capacity doubles) when a receiver
hears more senders than fit, so nothing is ever dropped for lack of room.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit


class Record(IntEnum):
    """Fields of a neighbour-table entry (all float64: ids and lanes are exact)."""

    SENDER = 0
    X = 1  # what the sender sent [m, m/s, 0-based lane, m/s^2, s]
    V = 2
    LANE = 3
    A = 4
    T_SENT = 5  # when it was sent (or sensed, for an object of a collective perception message)
    SOURCE = 6  # who it was heard from


SENDER, X, V, LANE, A, T_SENT, SOURCE = Record
WIDTH = SOURCE  # a record without its source; ``len(Record)`` with it
SMALL_ROAD = 64  # vehicles


def initial_capacity(n_vehicles: int) -> int:
    """Entries per row of a new table: room for everyone at once on a small road; on a
    larger one a few, grown as needed."""
    return n_vehicles if n_vehicles <= SMALL_ROAD else 16


def grown(records: np.ndarray) -> np.ndarray:
    """``records`` (..., capacity, fields) with twice the capacity, the new entries empty."""
    out = np.zeros((*records.shape[:-2], 2 * records.shape[-2], records.shape[-1]))
    out[..., :records.shape[-2], :] = records
    return out


class NeighbourTable:
    def __init__(self, n_vehicles: int, capacity: int | None = None, with_sources: bool = False):
        self.n = n_vehicles
        self.count = np.zeros(n_vehicles, dtype=np.int64)
        self._cursor = np.zeros(n_vehicles, dtype=np.int64)  # where each row's last lookup matched
        self._all_read = np.ones(n_vehicles, dtype=bool)  # every row is kept up to date
        if capacity is None:
            capacity = initial_capacity(n_vehicles)
        # The records, (receivers, capacity, fields): replaced when they grow, so fetch them anew
        # rather than keep them (``Network.step_arrays`` does).
        self.data = np.zeros((n_vehicles, max(1, min(capacity, n_vehicles)), len(Record) if with_sources else WIDTH))

    @property
    def capacity(self) -> int:
        return self.data.shape[1]

    # Named views of the records that the metrics read.
    sender = property(lambda self: self.data[:, :, SENDER].astype(np.int64))
    x_m = property(lambda self: self.data[:, :, X])
    t_sent_s = property(lambda self: self.data[:, :, T_SENT])

    def deliver(self, receiver, sender, source, x_m, v_mps, lane, a_mps2, t_sent_s, via=None) -> None:
        """Store messages: message m, about ``sender[m]`` to ``receiver[m]``, carries entry
        ``source[m]`` of the state arrays (the sender's own index when it is read straight
        from the vehicles' state), heard from ``via[m]`` (default: the sender). A message
        no newer than what the table holds is ignored."""
        via = sender if via is None else via
        start = 0
        while True:
            start = _deliver(self.data, self.count, self._cursor, receiver, sender, source, x_m, v_mps, lane,
                             a_mps2, t_sent_s, via, start)
            if start == receiver.size:
                return
            self.grow()

    def grow(self) -> None:
        """Double every row's capacity (a receiver heard more senders than fit)."""
        self.data = grown(self.data)

    def expire(self, now_s: float, max_age_s: float, gone: np.ndarray) -> None:
        """Drop entries older than ``max_age_s`` and entries from senders marked ``gone``."""
        _expire(self.data, self.count, self._cursor, now_s, max_age_s, gone)

    def entries(self, receiver: int) -> dict[int, dict[str, float]]:
        rows = self.data[receiver, :self.count[receiver]]
        return {int(e[SENDER]): {"x": float(e[X]), "v": float(e[V]), "lane": int(e[LANE]) + 1, "a": float(e[A]),
                                 "t_sent": float(e[T_SENT]), "source": int(e[SOURCE] if e.size > SOURCE else e[SENDER])}
                for e in rows}


@njit(cache=True, inline="always")  # a call would cost more than the lookup
def _find(data, count, cursor, r, s):
    """Row r's entry for sender ``s`` (a float, as stored), or -1.

    The scan starts just after the row's previous match: messages reach a receiver in
    nearly the same sender order every step, so a lookup usually takes one comparison.
    Callers append on a miss (``_append``). Inline this only into a function that is
    not inlined itself: nested inside another inlined function it runs several times slower.
    """
    c = count[r]
    e = cursor[r]
    for _ in range(c):
        if e >= c:
            e = 0
        if data[r, e, SENDER] == s:
            cursor[r] = e + 1
            return e
        e += 1
    return -1


@njit(cache=True)  # not inlined: inlined, the rare append slows every lookup several times over
def _append(data, count, cursor, r, s):
    """Append an entry for sender ``s`` to row r (t_sent -inf); -1 if the row is full."""
    c = count[r]
    if c == data.shape[1]:
        return -1
    count[r] = c + 1
    data[r, c, SENDER] = s
    data[r, c, T_SENT] = -np.inf
    cursor[r] = c + 1
    return c


@njit(cache=True)
def _deliver(data, count, cursor, receiver, sender, source, x, v, lane, a, t_sent, via, start):
    """Write messages from index ``start``; returns where it stopped (a row was full) or the end."""
    for m in range(start, receiver.size):
        r, i = receiver[m], source[m]
        s = float(sender[m])
        slot = _find(data, count, cursor, r, s)
        if slot < 0:
            slot = _append(data, count, cursor, r, s)
        if slot < 0:
            return m
        if t_sent[i] <= data[r, slot, T_SENT]:
            continue  # out of order: never overwrite newer information
        data[r, slot, X] = x[i]
        data[r, slot, V] = v[i]
        data[r, slot, LANE] = lane[i]
        data[r, slot, A] = a[i]
        data[r, slot, T_SENT] = t_sent[i]
        if data.shape[2] > SOURCE:
            data[r, slot, SOURCE] = via[m]
    return receiver.size


@njit(cache=True, _nrt=False)
def _expire(data, count, cursor, now, max_age, gone):
    for r in range(count.size):
        _expire_row(data, count, cursor, r, now, max_age, gone)


@njit(cache=True, inline="always")
def _expire_row(data, count, cursor, r, now, max_age, gone):
    keep = 0
    for e in range(count[r]):
        if now - data[r, e, T_SENT] <= max_age and not gone[int(data[r, e, SENDER])]:
            if keep != e:
                for c in range(data.shape[2]):
                    data[r, keep, c] = data[r, e, c]
            keep += 1
    count[r] = keep
    cursor[r] = 0
