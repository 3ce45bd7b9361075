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

import types
from collections.abc import Callable
from enum import IntEnum

import numba
import numpy as np
from numba import njit

from .links import windows_into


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


class NeighbourTable:
    def __init__(self, n_vehicles: int, capacity: int | None = None, with_sources: bool = False):
        self.n = n_vehicles
        self.count = np.zeros(n_vehicles, dtype=np.int64)
        self._cursor = np.zeros(n_vehicles, dtype=np.int64)  # where each row's last lookup matched
        self._all_read = np.ones(n_vehicles, dtype=bool)  # every row is kept up to date
        if capacity is None:  # a small road's rows have room for everyone at once; others grow as needed
            capacity = n_vehicles if n_vehicles <= SMALL_ROAD else 16
        self.data = np.zeros((n_vehicles, max(1, min(capacity, n_vehicles)), len(Record) if with_sources else WIDTH))
        self.on_grow: Callable[[], None] | None = None  # told when ``grow`` replaced ``data``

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

    def deliver_in_range(self, x_m, v_mps, lane, a_mps2, senders, on, range_m, now_s, max_age_s, gone) -> int:
        """The deterministic channel without latency, fused: see ``deliver_in_range`` below."""
        deliver = deliver_in_range_parallel if x_m.size >= PARALLEL_MIN_VEHICLES else deliver_in_range
        while True:
            links = deliver(self.data, self.count, self._cursor, x_m, v_mps, lane, a_mps2, senders, on, range_m,
                            now_s, max_age_s, gone, self._all_read)
            if links >= 0:
                return links
            self.grow()

    def grow(self) -> None:
        """Double every row's capacity (a receiver heard more senders than fit)."""
        grown = np.zeros((self.n, 2 * self.capacity, self.data.shape[2]))
        grown[:, :self.capacity] = self.data
        self.data = grown
        if self.on_grow is not None:
            self.on_grow()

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


@njit(cache=True)
def delivery_scratch(n_vehicles: int):
    """Buffers for ``deliver_in_range_into`` on a road of ``n_vehicles``: make them once,
    pass them to every call (their contents do not carry over)."""
    n = n_vehicles
    return (np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n), np.empty(n, np.int64),
            np.empty(n), np.empty(n, np.bool_), np.empty(n, np.int64), np.empty(n, np.int64),
            np.empty(n + 1, np.int64), np.empty(n, np.bool_))


SMALL_SORT = 64  # vehicles on the road up to which an insertion sort beats numpy's


@njit(cache=True)
def _road_order(x, on, order):
    """The vehicles ``on`` in ascending x, ties by index (a stable argsort), into the
    front of ``order``; their number."""
    n = 0
    for i in range(x.size):
        if on[i]:
            order[n] = i
            n += 1
    if n > SMALL_SORT:
        idx = order[:n].copy()
        order[:n] = idx[np.argsort(x[idx], kind="mergesort")]
        return n
    for k in range(1, n):
        j = order[k]
        m = k - 1
        while m >= 0 and x[order[m]] > x[j]:
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = j
    return n


def _deliver_window(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, readers,
                    scratch):
    """The deterministic channel without latency, in one compiled pass: every sender's
    current state into the table of every receiver on the road within ``range_m``, and
    each receiver's older entries expired. Returns the number of links, or -1 if some row
    would not fit (that row then holds only its unexpired entries of senders not heard
    now, which the next call delivers): grow the table and call again.

    Only the rows of ``readers`` (a mask) are written: a caller that reads some tables
    (a learner's, say) spares the writes nobody reads; links count every receiver.

    Positions are sorted once; a receiver's senders are the window [x - range, x + range],
    so the work is O(N log N + links) and no list of links is ever built. Every sender in
    the window is heard now, so a row is rewritten as the window in road order followed
    by the entries of senders out of range that have not expired yet: no lookups. Rows
    are independent, so the loop over receivers runs in parallel where compiled so.
    ``scratch``: ``delivery_scratch(x.size)``.
    """
    order, rank, xs, vs, lanes, accs, on_air, lo, hi, on_air_before, overflow = scratch
    n = _road_order(x, on, order)  # (the buffers are used up to n, not sliced: slices compile slower)
    rank[:] = -1  # each vehicle's place in the road order
    on_air_before[0] = 0  # senders among the first k in road order
    for k in range(n):
        # What the senders send, in road order: the window loop then reads memory in sequence.
        j = order[k]
        rank[j] = k
        xs[k], vs[k], lanes[k], accs[k], on_air[k] = x[j], v[j], lane[j], a[j], senders[j]
        on_air_before[k + 1] = on_air_before[k] + on_air[k]
    windows_into(xs, n, range_m, lo, hi)
    cap, with_sources = data.shape[1], data.shape[2] > SOURCE
    overflow[:n] = False
    links = 0
    for k in numba.prange(n):
        r = order[k]
        heard = on_air_before[hi[k] + 1] - on_air_before[lo[k]] - on_air[k]
        if not readers[r]:
            links += heard
            continue
        # Entries of senders not heard now that are still fresh enough, compacted to the front...
        n_kept = 0
        for e in range(count[r]):
            sender = int(data[r, e, SENDER])
            p = rank[sender]
            if lo[k] <= p <= hi[k] and senders[sender] and p != k:
                continue  # overwritten below
            if now - data[r, e, T_SENT] <= max_age and not gone[sender]:
                if n_kept != e:
                    for c in range(data.shape[2]):
                        data[r, n_kept, c] = data[r, e, c]
                n_kept += 1
        if heard + n_kept > cap:
            count[r] = n_kept  # what is left is a valid row; the caller grows the table and calls again
            overflow[k] = True
            continue
        # ...then moved behind the window's entries (from the back: the ranges may overlap).
        for q in range(n_kept - 1, -1, -1):
            for c in range(data.shape[2]):
                data[r, heard + q, c] = data[r, q, c]
        e = 0
        for j in range(lo[k], hi[k] + 1):
            if j == k or not on_air[j]:
                continue
            data[r, e, SENDER] = order[j]
            data[r, e, X] = xs[j]
            data[r, e, V] = vs[j]
            data[r, e, LANE] = lanes[j]
            data[r, e, A] = accs[j]
            data[r, e, T_SENT] = now
            if with_sources:
                data[r, e, SOURCE] = order[j]
            e += 1
        e += n_kept
        count[r] = e
        cursor[r] = 0
        links += heard
    for r in range(count.size):  # receivers off the road: their rows age too
        if not on[r] and readers[r]:
            _expire_row(data, count, cursor, r, now, max_age, gone)
    return -1 if overflow[:n].any() else links


def _renamed(fn, name: str):
    """The same code as another function object: numba names its on-disk cache after the
    function, and two compilations of one function would overwrite each other's."""
    twin = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = name
    return twin


# One body, compiled twice: threads pay off only for many receivers (starting them costs
# microseconds, more than a whole small road takes). ``deliver_in_range_into`` takes its
# buffers (``delivery_scratch``) from a caller that delivers again and again.
deliver_in_range_into = njit(cache=True)(_deliver_window)
_deliver_parallel_into = njit(cache=True, parallel=True)(_renamed(_deliver_window, "_deliver_window_parallel"))


@njit(cache=True)
def deliver_in_range(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, readers):
    """``_deliver_window`` with buffers of its own."""
    return deliver_in_range_into(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                                 readers, delivery_scratch(x.size))


@njit(cache=True)
def deliver_in_range_parallel(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                              readers):
    """``deliver_in_range``, its receivers shared out over threads."""
    return _deliver_parallel_into(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                                  readers, delivery_scratch(x.size))
PARALLEL_MIN_VEHICLES = 2000


@njit(cache=True)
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
