"""Delivery without latency, straight into the tables: a window per receiver, no messages.

When what is sent now is what lands now, a receiver's senders are the window
[x - range, x + range] of the road order, and its row is rewritten as the entries it
keeps (of senders not heard now that have not expired) followed by the senders it hears,
in road order: no queue, no lookups, no list of links. The work is O(N log N + links).

A step is ``plan`` (the road order, the windows, where each receiver's links start), with
channel load ``sense`` (each vehicle's busy ratio and the counts behind hidden
terminals), then ``write`` (the rows), which decides each link as it goes: one uniform per
link for a constant reception probability below 1 (links numbered as ``links_in_range``
lists them, grouped by receiver in road order: the uniforms of the general path's
``rng.random(links)``), and one more against the hidden terminals' survival
(``comms.load``), the link's own in a counter-based stream; none for a channel that
receives all. The general path draws the same: the same receptions, bit for bit.
"""

from __future__ import annotations

import types
from enum import IntEnum

import numba
import numpy as np
from numba import njit

from .flight import TABLE_FULL
from .links import windows_into
from .order import road_order, sort_order
from .streams import uniform
from .table import SENDER, SOURCE, T_SENT, A, LANE, V, X, _expire_row

PARALLEL_MIN_VEHICLES = 2000  # starting threads costs microseconds, more than a whole small road takes


FLOAT_ROWS, INT_ROWS, BOOL_ROWS = 3, 9, 2  # the rows of ``delivery_views``' buffers


class Header(IntEnum):
    """Cells of a windowed delivery's ``header`` (``delivery_views``: the floats' last column)."""

    SENT_S = 0  # when its window was sent
    SORTED = 1  # 1: in road order, as ``plan`` leaves it; 0: a whole road's, in index order (``_whole_window``)
    BARE = 2  # (a whole road's) 1: every reader's row is the window alone


# Up to this many vehicles a delivery without a range limit keeps its window in index order
# (``_whole_window``), unsorted until it is read in road order (``in_road_order``: a sort from
# scratch, where ``plan`` sorts on from the last step's order).
WHOLE_MAX_VEHICLES = 32


@njit(cache=True, inline="always")
def _whole_road(range_m, n_vehicles):
    """Whether a delivery keeps a whole road's window (``_whole_window``)."""
    return range_m == np.inf and n_vehicles <= WHOLE_MAX_VEHICLES


@njit(cache=True)
def delivery_scratch(n_vehicles: int):
    """Buffers for a road of ``n_vehicles`` (``delivery_views`` of buffers of their own):
    make them once, pass them to every call."""
    n = n_vehicles
    ints = np.empty((INT_ROWS, n + 1), np.int64)
    ints[0, n] = 0  # no road order kept yet
    return delivery_views(np.empty((FLOAT_ROWS, n + 1)), ints, np.empty((BOOL_ROWS, n + 1), np.bool_), n)


@njit(cache=True, inline="always")
def delivery_views(floats, ints, bools, n):
    """The delivery's buffers for a road of ``n`` vehicles as views of ``floats``, ``ints``
    and ``bools`` (``FLOAT_ROWS``, ``INT_ROWS``, ``BOOL_ROWS`` rows of n + 1), so that a
    caller that owns its memory (a batch of roads) allocates nothing:
    (order, rank, xs, vs, lanes, accs, on_air, lo, hi, on_air_before, overflow, first_link,
    upto, before, header, hear_all). ``order`` keeps the last road order from call to call
    (its length in ``order[n]``: set it to 0 for a new buffer); the rest carry over only
    from ``plan`` to the calls of the same step (but for a windowed delivery's, whose
    floats and ints a caller keeps for its road from step to step: ``deliver_windowed_into``).
    ``upto`` and ``before`` are ``sense``'s, ``header`` (``Header``) a windowed delivery's
    window's, ``hear_all`` the decisions of a channel that receives all."""
    xs = floats[0, :n]
    hear_all = (xs[:0], 1.0, np.uint64(0), xs[:0], bools[1, :0])
    return (ints[0], ints[1, :n], xs, floats[1, :n], ints[2, :n], floats[2, :n], bools[0, :n], ints[3, :n],
            ints[4, :n], ints[5], bools[1, :n], ints[6], ints[7, :n], ints[8, :n], floats[:, n], hear_all)


@njit(cache=True, inline="always")
def plan(x, v, lane, a, senders, on, range_m, scratch, numbered=True):
    """The vehicles ``on`` in road order with what ``senders`` among them send, each one's
    window and, if ``numbered``, where its links start (which decisions need). Returns
    (vehicles on, links; -1 unless numbered)."""
    order, rank, xs, vs, lanes, accs, on_air, lo, hi, on_air_before, _, first_link, _, _, _, _ = scratch
    # From the last call's road order, of ``order[x.size]`` vehicles (rank lends the sort its
    # memory). The buffers are used up to n, not sliced: slices compile slower.
    n = road_order(order, order[x.size], on, x, rank)
    order[x.size] = n
    rank[:] = -1  # each vehicle's place in the road order
    on_air_before[0] = 0  # senders among the first k in road order
    for k in range(n):
        # What the senders send, in road order: the window loops then read memory in sequence.
        j = order[k]
        rank[j] = k
        xs[k], vs[k], lanes[k], accs[k], on_air[k] = x[j], v[j], lane[j], a[j], senders[j]
        on_air_before[k + 1] = on_air_before[k] + on_air[k]
    windows_into(xs, n, range_m, lo, hi)
    if not numbered:
        return n, -1
    first_link[0] = 0
    for k in range(n):
        first_link[k + 1] = first_link[k] + on_air_before[hi[k] + 1] - on_air_before[lo[k]] - on_air[k]
    return n, first_link[n]


@njit(cache=True)
def sense(scratch, n, sense_range_m, airtime_per_step, cbr):
    """Each planned vehicle's senders within ``sense_range_m`` R: C(<= x + R) and C(< x - R),
    C(<= y) the senders at or before y (two pointers walked once along the road), kept for
    the hidden terminals; and its channel busy ratio into ``cbr`` (``comms.load.busy_ratio``:
    the senders it senses but itself, times a packet's airtime over the step, at most 1)."""
    order, rank, xs, vs, lanes, accs, on_air, lo, hi, on_air_before, _, first_link, upto, before, _, _ = scratch
    a = b = 0
    for k in range(n):
        while a < n and xs[a] <= xs[k] + sense_range_m:
            a += 1
        while b < n and xs[b] < xs[k] - sense_range_m:
            b += 1
        upto[k], before[k] = on_air_before[a], on_air_before[b]
        cbr[order[k]] = min((upto[k] - before[k] - on_air[k]) * airtime_per_step, 1.0)


@njit(cache=True, _nrt=False)
def _decide_row(k, order, lo, hi, on_air, first_link, upto, before, u_channel, p_receive, hidden_key, survival, ok,
                n_vehicles):
    """Which of receiver k's links are received, into ``ok``; returns how many. With
    ``u_channel`` (one per link) a link needs u < ``p_receive``; with ``survival`` also
    u < ``survival[H]``, u the link's uniform of stream ``hidden_key`` (its counter:
    sender * ``n_vehicles`` + receiver; ``comms.streams``), H the hidden terminals from
    ``sense``'s counts by ``comms.load.hidden_terminals``'s formula (senders behind come
    first in the window: j < k)."""
    channel, hidden = u_channel.size > 0, survival.size > 0
    r = order[k]
    c, received = first_link[k], 0
    for j in range(lo[k], hi[k] + 1):
        if j == k or not on_air[j]:
            continue
        got = not channel or u_channel[c] < p_receive
        if hidden:
            h = upto[k] - max(before[k], upto[j]) if j < k else min(upto[k], before[j]) - before[k]
            got &= uniform(hidden_key, order[j] * n_vehicles + r) < survival[h]
        ok[c] = got
        received += got
        c += 1
    return received


def _write(data, count, cursor, senders, n, now, max_age, gone, readers, scratch, decisions):
    """Every planned receiver's row (only those of ``readers``, a mask): its entries of
    senders not heard now that are still fresh, then the senders it hears with their
    state as sent now: all in its window, or those ``decisions`` (see ``_decide_row``;
    ``ok`` filled for every link) let through. Rows of receivers off the road age too.
    Returns the links received, or TABLE_FULL if some row would not fit (that row then
    holds only the entries it keeps, which the next call keeps again): grow the table and
    call again. Rows are independent: the loop over receivers runs in parallel where
    compiled so."""
    (order, rank, xs, vs, lanes, accs, on_air, lo, hi, on_air_before, overflow, first_link, upto, before, _,
     _) = scratch
    u_channel, p_receive, hidden_key, survival, ok = decisions  # (unpacked: a parallel loop takes no tuples)
    cap, with_sources, decided = data.shape[1], data.shape[2] > SOURCE, ok.size > 0
    overflow[:n] = False
    links = 0
    for k in numba.prange(n):
        r = order[k]
        first = first_link[k] if decided else 0
        heard = _decide_row(k, order, lo, hi, on_air, first_link, upto, before, u_channel, p_receive, hidden_key,
                            survival, ok, count.size) if decided else \
            on_air_before[hi[k] + 1] - on_air_before[lo[k]] - on_air[k]
        if not readers[r]:
            links += heard
            continue
        # Entries of senders not heard now that are still fresh enough, compacted to the front...
        n_kept = 0
        for e in range(count[r]):
            sender = int(data[r, e, SENDER])
            p = rank[sender]
            if lo[k] <= p <= hi[k] and senders[sender] and p != k and (not decided or ok[
                    first + on_air_before[p] - on_air_before[lo[k]] - int(on_air[k] and k < p)]):
                continue  # overwritten below
            if now - data[r, e, T_SENT] <= max_age and not gone[sender]:
                if n_kept != e:
                    for f in range(data.shape[2]):
                        data[r, n_kept, f] = data[r, e, f]
                n_kept += 1
        if heard + n_kept > cap:
            count[r] = n_kept  # what is left is a valid row; the caller grows the table and calls again
            overflow[k] = True
            continue
        # ...then the heard entries behind them.
        e, c = n_kept, first
        for j in range(lo[k], hi[k] + 1):
            if j == k or not on_air[j]:
                continue
            c += 1
            if decided and not ok[c - 1]:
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
        count[r] = e
        cursor[r] = 0
        links += heard
    for r in range(count.size):  # receivers off the road (not in ``rank``): their rows age too
        if rank[r] < 0 and readers[r]:
            _expire_row(data, count, cursor, r, now, max_age, gone)
    return TABLE_FULL if overflow[:n].any() else links


def _renamed(fn, name: str):
    """The same code as another function object: numba names its on-disk cache after the
    function, and two compilations of one function would overwrite each other's."""
    twin = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = name
    return twin


# One body, compiled twice: threads pay off only for many receivers. Inlined into the
# direct delivery, as ``plan`` is: a road of a few vehicles takes less time than the calls.
write = njit(cache=True, inline="always")(_write)
write_parallel = njit(cache=True, parallel=True)(_renamed(_write, "_write_parallel"))


# -- windowed rows: what a delivery without loss or latency heard, kept once a road ---------
#
# Every vehicle on the road sends, and every receiver hears all senders in its window. So
# the entries it heard now need not be copied into its row: they are this delivery's road
# order, positions and speeds (``scratch``), its window [lo, hi] of them. A row keeps only
# the entries of senders it no longer hears (still fresh), and the whole row, as
# ``deliver_in_range_into`` writes it, is those followed by the window (``window_row``).
# Copying each link's record was most of the direct channel's step. Without a range limit
# every window is the whole road: then it is kept in index order, and put in road order
# only for a reader of its entries one by one (``in_road_order``), which is seldom.


@njit(cache=True, inline="always")
def hears(x, on, range_m, r, s):
    """Whether receiver r hears sender s now: both on the road, within ``range_m`` (the
    window of ``windows_into``: |x_s - x_r|, as its differences of the sorted positions)."""
    return on[r] and on[s] and s != r and abs(x[s] - x[r]) <= range_m


@njit(cache=True, inline="always")
def _kept(data, count, r, x, on, range_m, now, max_age, gone, last, window, inner, write):
    """Row r's entries once this delivery lands, as a windowed row holds them: its entries,
    then those of its last window (of ``last`` vehicles; ``window``: the last delivery's
    scratch), of senders it does not hear now that are fresh and not gone; written in
    place if ``write``. Their number either way. With ``inner``, the senders of the inner
    window (``window``'s ``upto``, ``before``: ``_inner_windows``) are heard still, and
    only the window's ends are looked at."""
    order, rank, xs, vs, lanes, accs, _, lo, hi, _, _, _, lo_in, hi_in, header, _ = window
    sent_s = header[Header.SENT_S]
    kept = 0
    for e in range(count[r]):
        s = int(data[r, e, SENDER])
        if not hears(x, on, range_m, r, s) and now - data[r, e, T_SENT] <= max_age and not gone[s]:
            if write and kept != e:
                for c in range(data.shape[2]):
                    data[r, kept, c] = data[r, e, c]
            kept += 1
    k = rank[r] if last else -1
    if k < 0 or now - sent_s > max_age:
        return kept
    for j in range(lo[k], hi[k] + 1):
        if inner and lo_in[k] <= j <= hi_in[k]:
            continue
        s = order[j]
        if j == k or hears(x, on, range_m, r, s) or gone[s]:
            continue
        if write:
            data[r, kept, SENDER], data[r, kept, X], data[r, kept, V] = s, xs[j], vs[j]
            data[r, kept, LANE], data[r, kept, A], data[r, kept, T_SENT] = lanes[j], accs[j], sent_s
            if data.shape[2] > SOURCE:
                data[r, kept, SOURCE] = s
        kept += 1
    return kept


@njit(cache=True, inline="always")
def _inner_windows(x, on, range_m, last, window):
    """Where the last window's senders are all heard still, when none has left the road
    unforgotten: of sender and receiver both on the road, each moved at most D since
    (the most any did), so those within range - 2 D then (less a margin far above
    rounding) are within range now. Their windows into ``window``'s ``upto``, ``before``
    (``sense``'s rows, free in a windowed delivery). Returns whether there are any."""
    order, rank, xs, _, _, _, _, _, _, _, _, _, lo_in, hi_in, _, _ = window
    moved = 0.0
    for s in range(x.size):
        if on[s] and rank[s] >= 0:
            moved = max(moved, abs(x[s] - xs[rank[s]]))
    inner_m = range_m - 2.0 * moved - 1e-9 * range_m
    if not inner_m >= 0.0:
        return False
    windows_into(xs, last, inner_m, lo_in, hi_in)
    return True


@njit(cache=True, inline="always")
def _whole_window(x, v, lane, a, on, scratch, bare_rows):
    """The window of a delivery without a range limit, where every vehicle ``on`` hears
    every other: theirs in index order, as ``plan`` would leave them but for the order
    (``in_road_order`` sorts it), and whether it is ``Header.BARE`` (``bare_rows``: no
    reader's row holds entries of its own). Returns the vehicles on."""
    order, rank, xs, vs, lanes, accs, _, _, _, _, _, _, _, _, header, _ = scratch
    n = x.size
    m = 0
    for j in range(n):
        rank[j] = m if on[j] else -1
        order[m] = j  # (the next one on overwrites it unless j is on)
        xs[m], vs[m], lanes[m], accs[m] = x[j], v[j], lane[j], a[j]
        m += on[j]
    order[n] = m
    header[Header.SORTED], header[Header.BARE] = 0.0, 1.0 if bare_rows else 0.0
    return m


@njit(cache=True, _nrt=False)
def in_road_order(window, n):
    """A window kept in index order (``_whole_window``) in road order, as ``plan`` leaves a
    whole road's: by (x, vehicle), each receiver's window all of it. ``n``: the road's
    vehicles. Nothing to do for a window in road order already, or none."""
    order, rank, xs, vs, lanes, accs, _, lo, hi, _, _, first_link, _, _, header, _ = window
    m = order[n]
    if header[Header.SORTED] != 0.0 or m == 0:
        return
    # The places in road order into hi (vehicles go by index: ties of x by place alike),
    # then each row permuted along its cycles (lo marks the places done).
    for k in range(m):
        hi[k], lo[k] = k, 0
    sort_order(hi, m, xs, first_link, 4 * m + 64)
    for start in range(m):
        if lo[start]:
            continue
        held = (order[start], xs[start], vs[start], lanes[start], accs[start])
        k = start
        while True:
            lo[k] = 1
            j = hi[k]
            if j == start:
                order[k], xs[k], vs[k], lanes[k], accs[k] = held
                break
            order[k], xs[k], vs[k], lanes[k], accs[k] = order[j], xs[j], vs[j], lanes[j], accs[j]
            k = j
    for k in range(m):
        rank[order[k]] = k
        lo[k], hi[k] = 0, m - 1
    header[Header.SORTED] = 1.0


@njit(cache=True, inline="always")
def _changes(count, on, gone, readers, last, rank):
    """(Whether a vehicle of the last window left the road unforgotten, whether a reader's
    row may change: it has entries or left the road.)"""
    quiet, rows = False, False
    for r in range(count.size):  # (tests made without a branch: their outcome is seldom but unforeseeable)
        left = (last > 0) & (rank[r] >= 0) & (on[r] == 0)
        quiet |= left & (gone[r] == 0)
        rows |= readers[r] & ((count[r] > 0) | left)
    return quiet, rows


@njit(cache=True, inline="always")
def deliver_windowed(data, count, cursor, x, v, lane, a, on, range_m, now, max_age, gone, readers, buffers):
    """``deliver_windowed_into`` on the delivery's ``buffers`` (the floats, ints and bools
    of ``delivery_views``), its common case inlined: without a range limit, on a small
    road, where no row changes. (The buffers, not their views, are what the inlined code
    takes and the call out of line is handed: every view live across a call that
    seldom comes costs registers and stores on every pass that does not make it.)"""
    scratch = delivery_views(buffers[0], buffers[1], buffers[2], x.size)
    order, rank, _, _, _, _, _, _, _, _, _, _, _, _, header, _ = scratch
    if _whole_road(range_m, x.size):
        quiet, rows = _changes(count, on, gone, readers, order[x.size], rank)
        if not (quiet or rows):
            header[Header.SENT_S] = now
            n = _whole_window(x, v, lane, a, on, scratch, True)
            return n * (n - 1)
    return deliver_windowed_buffers(data, count, cursor, x, v, lane, a, on, range_m, now, max_age, gone, readers,
                                    buffers)


@njit(cache=True, _nrt=False)
def deliver_windowed_buffers(data, count, cursor, x, v, lane, a, on, range_m, now, max_age, gone, readers, buffers):
    """``deliver_windowed_into`` on the delivery's ``buffers`` (``deliver_windowed``)."""
    return deliver_windowed_into(data, count, cursor, x, v, lane, a, on, range_m, now, max_age, gone, readers,
                                 delivery_views(buffers[0], buffers[1], buffers[2], x.size))


@njit(cache=True, _nrt=False)
def deliver_windowed_into(data, count, cursor, x, v, lane, a, on, range_m, now, max_age, gone, readers, scratch):
    """``deliver_in_range_into`` (every vehicle ``on`` the road sends) into windowed rows: the
    rows of ``readers`` keep the entries of senders they no longer hear, and the rest of
    each row is this delivery's window, kept in ``scratch`` (its floats and ints, the
    road's own from step to step: the last window is read before this one replaces it).
    Returns the links, or TABLE_FULL (nothing delivered: grow the table and call again)."""
    order, rank, _, _, _, _, _, lo, hi, _, _, _, _, _, header, _ = scratch
    last = order[x.size]  # (vehicles in the last window; 0 for a new road)
    # With no limit to the range, a receiver still on the road hears all it heard but the
    # senders gone (forgotten) or, seldom, off the road and not forgotten: if none is, its
    # last window leaves it nothing, and if no reader has entries nor has left the road,
    # no row changes (the common case: nothing to look at).
    quiet, rows = _changes(count, on, gone, readers, last, rank)
    unheard = quiet or range_m < np.inf
    if unheard or rows:
        in_road_order(scratch, x.size)
        inner = last > 0 and not quiet and range_m < np.inf and _inner_windows(x, on, range_m, last, scratch)
        for r in range(count.size):  # rows that would not fit are refused before any is written
            k = rank[r] if last else -1
            if readers[r] and count[r] + (hi[k] - lo[k] if k >= 0 else 0) > data.shape[1] and \
                    _kept(data, count, r, x, on, range_m, now, max_age, gone, last, scratch, inner,
                          False) > data.shape[1]:
                return TABLE_FULL
        for r in range(count.size):
            if readers[r]:
                count[r] = _kept(data, count, r, x, on, range_m, now, max_age, gone,
                                 last if unheard or not on[r] else 0, scratch, inner and on[r], True)
                cursor[r] = 0
    header[Header.SENT_S] = now
    if _whole_road(range_m, x.size):
        bare_rows = True
        for r in range(count.size):
            bare_rows &= (count[r] == 0) | (readers[r] == 0)
        n = _whole_window(x, v, lane, a, on, scratch, bare_rows)
        return n * (n - 1)
    n, _ = plan(x, v, lane, a, on, on, range_m, scratch, False)
    header[Header.SORTED] = 1.0
    links = 0
    for k in range(n):
        links += hi[k] - lo[k]
    return links


def window_row(data, count, scratch, r) -> np.ndarray:
    """Row r of a windowed table whole, as ``deliver_in_range_into`` would hold it: its
    entries, then its window in road order (none if r was off the road)."""
    in_road_order(scratch, count.size)
    order, rank, xs, vs, lanes, accs, _, lo, hi, _, _, _, _, _, header, _ = scratch
    k = int(rank[r])
    window = [j for j in range(lo[k], hi[k] + 1) if j != k] if k >= 0 and order[count.size] else []
    out = np.zeros((int(count[r]) + len(window), data.shape[2]))
    out[:count[r]] = data[r, :count[r]]
    for e, j in enumerate(window, start=int(count[r])):
        out[e, :SOURCE] = order[j], xs[j], vs[j], lanes[j], accs[j], header[Header.SENT_S]
        if data.shape[2] > SOURCE:
            out[e, SOURCE] = order[j]
    return out


@njit(cache=True, _nrt=False)
def deliver_in_range_into(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, readers,
                          scratch):
    """The deterministic channel without latency in one call: every sender's current state
    into the table of every receiver ``on`` the road within ``range_m`` (rows of
    ``readers`` only; links count every receiver), older entries expired. Returns the
    links, or TABLE_FULL (see ``write``). ``scratch``: ``delivery_scratch(x.size)``, from a caller
    that delivers again and again."""
    n, _ = plan(x, v, lane, a, senders, on, range_m, scratch, False)
    return write(data, count, cursor, senders, n, now, max_age, gone, readers, scratch, scratch[-1])


@njit(cache=True, _nrt=False)
def deliver_in_range_buffers(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, readers,
                             buffers):
    """``deliver_in_range_into`` on the delivery's ``buffers`` (the floats, ints and bools of
    ``delivery_views``), which the call is handed rather than their views (see
    ``deliver_windowed``)."""
    return deliver_in_range_into(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                                 readers, delivery_views(buffers[0], buffers[1], buffers[2], x.size))


@njit(cache=True)
def deliver_in_range(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone, readers):
    """``deliver_in_range_into`` with buffers of its own."""
    return deliver_in_range_into(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                                 readers, delivery_scratch(x.size))


@njit(cache=True)
def deliver_in_range_parallel(data, count, cursor, x, v, lane, a, senders, on, range_m, now, max_age, gone,
                              readers, scratch):
    """``deliver_in_range_into``, its receivers shared out over threads (a large road:
    ``scratch`` kept from step to step, so its road order is sorted by a few moves)."""
    n, _ = plan(x, v, lane, a, senders, on, range_m, scratch, False)
    return write_parallel(data, count, cursor, senders, n, now, max_age, gone, readers, scratch, scratch[-1])
