"""Each observer's view of the others (``Slots``): the ground truth, or its neighbour table.

For every observer, the believed offset, speed and 1/v_max of the nearest vehicle ahead of
and behind it in each lane, with ``dx = +-inf`` for an empty slot. The ground-truth view is
``truth_slots``; the communication layer fills the same arrays from each agent's neighbour
table. Slot order: lane 1 front, lane 1 rear, lane 2 front, lane 2 rear, ...
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from comms.window import Header, delivery_views, in_road_order

from ..world import LANE_STRIDE_M, World
from ..world.world import INV_V_MAX, LANE, S_INV_V_MAX, S_LANE, S_U, S_V, S_X, X


class Slots(NamedTuple):
    """An observer's view of its 2L slot vehicles, each array of shape (observers, 2L)."""

    dx_m: np.ndarray  # the slot vehicle's x minus the observer's; +-inf if there is none
    v_mps: np.ndarray
    inv_v_max: np.ndarray  # 1 / v_i,max of the slot vehicle


def truth_slots(world: World, observers: np.ndarray) -> Slots:
    """The ground-truth view: every vehicle on the road is known exactly."""
    shape = (observers.size, 2 * world.n_lanes)
    s = Slots(np.empty(shape), np.empty(shape), np.empty(shape))
    _truth_slots(world.sorted, world.x_m[observers], world.lane[observers], s.dx_m, s.v_mps, s.inv_v_max)
    return s


# Up to this many vehicles a search counts the keys below its own: as far as it was not
# slower than the walk (the batch on paper-n5, everyone observing, 11 to 41 vehicles) with
# lanes kept (even or faster to 31 vehicles, 7 % slower at 41) nor changed at random
# (16 % faster at 21 and 31, 7 % at 41).
COUNT_MAX_VEHICLES = 32


@njit(cache=True, inline="always")
def _search(sorted_u, key):
    """``np.searchsorted(sorted_u, key)``: the index of the first road coordinate >= key.
    On a short road it is counted, without a branch: the searches of every observer and
    lane then overlap in the CPU, where a binary search's guesses mispredict and a walk's
    steps wait on one another."""
    if sorted_u.size > COUNT_MAX_VEHICLES + 1:  # (+ 1: the sentinel)
        return np.searchsorted(sorted_u, key)
    left = 0
    for j in range(sorted_u.size):
        left += sorted_u[j] < key
    return left


@njit(cache=True, inline="always")
def _truth_slots(sorted_, obs_x, obs_lane, dx, v, inv):
    """Slot vehicles are the sorted neighbours of the observer's x shifted into each lane.

    In the observer's own lane the key equal to its own is itself and is skipped; a
    vehicle level with it in another lane counts as in front. A neighbour in the sorted
    order that is in another lane (or the sentinel, reached by index -1 and n) means
    the slot is empty: +inf ahead, -inf behind. Offsets are taken from x, not u, so they
    are exact.
    """
    sorted_u = sorted_[S_U]
    for r in range(obs_x.size):
        for lane in range(dx.shape[1] // 2):
            left = _search(sorted_u, lane * LANE_STRIDE_M + obs_x[r])
            front = left + 1 if obs_lane[r] == lane else left
            _fill(sorted_, r, lane, front, left - 1, obs_x[r], dx, v, inv)


@njit(cache=True, inline="always")
def _fill(sorted_, r, lane, front, rear, own_x, dx, v, inv):
    """Row r's two slots of ``lane`` from the sorted neighbours at ``front`` and ``rear``."""
    _slot(sorted_, r, 2 * lane, lane, front, own_x, np.inf, dx, v, inv)
    _slot(sorted_, r, 2 * lane + 1, lane, rear, own_x, -np.inf, dx, v, inv)


@njit(cache=True, inline="always")
def _slot(sorted_, r, s, lane, p, own_x, empty, dx, v, inv):
    """Slot s of row r from the sorted neighbour at p: ``empty`` if it is in another lane
    (chosen, not branched on: whether a slot is empty is as good as random)."""
    offset = sorted_[S_X, p] - own_x
    dx[r, s] = offset if sorted_[S_LANE, p] == lane else empty
    v[r, s] = sorted_[S_V, p]
    inv[r, s] = sorted_[S_INV_V_MAX, p]


@njit(cache=True, inline="always")
def _road_slots(sorted_, order, observers, row_of, dx, v, inv):
    """``_truth_slots`` of ``observers`` (rows in their order) in one walk along the road:
    O(N L) however many observe, rather than a binary search per observer and lane. Walking
    the road order, the observer's key in each lane only grows (but where a lane's
    block begins, when it restarts), so the index a search would find is reached by
    stepping on from the last: the same index, so the same slots to the bit. ``order``:
    the road order (``World.order``); ``row_of``: a buffer of N, overwritten."""
    sorted_u, sorted_x, sorted_lane = sorted_[S_U], sorted_[S_X], sorted_[S_LANE]
    n = order.size
    for j in range(n):
        row_of[j] = -1
    for r in range(observers.size):
        row_of[observers[r]] = r
    for lane in range(dx.shape[1] // 2):
        left, last = 0, -np.inf
        for k in range(n):
            r = row_of[order[k]]
            if r < 0:
                continue
            key = lane * LANE_STRIDE_M + sorted_x[k]
            if key < last:
                left = 0
            last = key
            while sorted_u[left] < key:  # (the sentinel, +inf, stops it)
                left += 1
            front = left + 1 if sorted_lane[k] == lane else left
            rear = left - 1 if left > 0 else n  # (index -1 of the search: the sentinel)
            _fill(sorted_, r, lane, front, rear, sorted_x[k], dx, v, inv)


def table_slots(world: World, table, now_s: float, observers: np.ndarray, sensor_range_m: float,
                dead_reckoning: bool) -> Slots:
    """The view through communication: each observer's neighbour table, plus the vehicles
    its on-board sensors see exactly (within ``sensor_range_m``; 0: no sensors), whatever
    the channel did.
    A slot holds the nearest believed vehicle of that lane, ahead or behind; a vehicle
    the observer never heard of (and cannot sense) is not there."""
    if sensor_range_m > 0:
        s = truth_slots(world, observers)
    else:  # no sensors: nothing to look up, the table fills every slot
        shape = (observers.size, 2 * world.n_lanes)
        s = Slots(np.empty(shape), np.empty(shape), np.empty(shape))
    _table_slots(table.data, table.count, now_s, observers, world.f, world.i, sensor_range_m, dead_reckoning,
                 s.dx_m, s.v_mps, s.inv_v_max)
    return s


@njit(cache=True, inline="always")
def _table_slots(data, count, now, observers, f, ints, sensor_range, dead_reckoning, dx, v, inv):
    """On entry the slots hold the ground truth (or anything, with no sensors: range 0);
    keep what the sensors see, then let the table's entries for vehicles beyond sensor
    range compete for each slot."""
    x, lane, inv_v_max = f[X], ints[LANE], f[INV_V_MAX]
    sensing = sensor_range > 0
    for r in range(observers.size):
        i = observers[r]
        for s in range(dx.shape[1]):
            if not sensing or abs(dx[r, s]) > sensor_range:
                dx[r, s] = np.inf if s % 2 == 0 else -np.inf  # not sensed: empty until heard
                v[r, s] = inv[r, s] = 0.0
        for e in range(count[i]):
            # (sender, x, v, lane, a, t_sent): comms.table's record layout, read element by
            # element (a view of the record would cost more than the work on it).
            j = int(data[i, e, 0])
            if _sensed(x, lane, sensing, sensor_range, i, j):
                continue  # sensed exactly, already in the slots
            v_heard = data[i, e, 2]
            believed = _believed(data[i, e, 1], v_heard, now - data[i, e, 5], dead_reckoning)
            _compete(r, i, j, int(data[i, e, 3]), believed, v_heard, x, lane, inv_v_max, dx, v, inv)


@njit(cache=True, inline="always")
def _sensed(x, lane, sensing, sensor_range, i, j):
    """Whether observer i's sensors see vehicle j (then it is in the slots exactly)."""
    return sensing and abs(x[j] - x[i]) <= sensor_range and lane[j] >= 0


@njit(cache=True, inline="always")
def _believed(x_sent, v_sent, age, dead_reckoning):
    """Where an entry sent from ``x_sent`` ``age`` ago is believed to be (at age 0 dead
    reckoning adds v * 0: the same bits)."""
    return x_sent + (v_sent * age if dead_reckoning else 0.0)


@njit(cache=True, inline="always")
def _compete(r, i, j, ln, believed, v_heard, x, lane, inv_v_max, dx, v, inv):
    """Observer i's (row r's) entry about vehicle j, heard in lane ``ln`` at ``believed``,
    takes its slot if nearer than what holds it (a tie keeps the earlier)."""
    d = believed - x[i]
    if d > 0 or (d == 0 and ln != lane[i]):
        slot = 2 * ln
        if d < dx[r, slot]:
            dx[r, slot], v[r, slot], inv[r, slot] = d, v_heard, inv_v_max[j]
    elif d < 0:
        slot = 2 * ln + 1
        if d > dx[r, slot]:
            dx[r, slot], v[r, slot], inv[r, slot] = d, v_heard, inv_v_max[j]


@njit(cache=True, inline="always")
def _window_sweep(window, observers, row_of, f, dx, v, inv):
    """``_window_slots`` where every entry is where it was sent and no two are level: the
    nearest entry of a lane behind each observer is the last of that lane before it in
    the road order, and ahead the first after it. So one sweep forward and one back a
    lane, keeping the last index of the lane seen, take every observer's slots in O(N L),
    with no search (one that is out of the observer's window leaves the slot as it was)."""
    order, _, xs, vs, lanes, _, _, lo, hi, _, _, _, _, _, _, _ = window
    n_all = f.shape[1]
    n = order[n_all]
    x, inv_v_max = f[X], f[INV_V_MAX]
    for j in range(n_all):
        row_of[j] = -1
    for r in range(observers.size):
        row_of[observers[r]] = r
    for ln in range(dx.shape[1] // 2):
        last = -1  # behind: walking forward
        for k in range(n):
            i = order[k]
            r = row_of[i]
            if r >= 0 and last >= lo[k]:
                d = xs[last] - x[i]
                if d > dx[r, 2 * ln + 1]:
                    dx[r, 2 * ln + 1], v[r, 2 * ln + 1], inv[r, 2 * ln + 1] = d, vs[last], inv_v_max[order[last]]
            last = k if lanes[k] == ln else last
        first = n  # ahead: walking back
        for k in range(n - 1, -1, -1):
            i = order[k]
            r = row_of[i]
            if r >= 0 and first <= hi[k]:
                d = xs[first] - x[i]
                if d < dx[r, 2 * ln]:
                    dx[r, 2 * ln], v[r, 2 * ln], inv[r, 2 * ln] = d, vs[first], inv_v_max[order[first]]
            first = k if lanes[k] == ln else first


@njit(cache=True, inline="always")
def window_is_truth(window, observers, count, sorted_, now):
    """Whether the windowed rows of ``observers`` (readers of the delivery, on the road)
    hold the ground truth at ``now``: each row holds no entry of its own, its window is
    every vehicle on the road, sent at ``now``, and no two vehicles are level in one lane
    (at one road coordinate, in the world's sorted copy ``sorted_``). Then each observer's
    slots are the truth's, to the bit (an entry is the sender's x, v and lane as they are;
    the nearest of a lane is the truth's neighbour: vehicles level in different lanes take
    slots of different lanes, and one level with the observer in another lane is ahead of
    it in both), and the observation reads them off the sorted copy instead: the ideal
    channel's common case, where the sweeps cost more than the search. A whole road's
    window (``comms.window.Header``) says the most of it itself; one in road order asks
    for no two at one position at all (``_window_slots``' own precondition for its sweep)."""
    order, rank, xs, _, _, _, _, lo, hi, _, _, _, _, _, header, _ = window
    n = sorted_.shape[1] - 1  # (the road's vehicles, then the sentinel)
    m = order[n]
    if m == 0 or header[Header.SENT_S] != now:
        return False
    # The vehicles on the road, and whether two of them are level in one lane: neighbours
    # in the world's sorted copy at one road coordinate (the sentinel, in no lane, ends it).
    su, sl = sorted_[S_U], sorted_[S_LANE]
    on_road, level = 0, False
    for k in range(n):
        on_road += sl[k] >= 0
        level |= (su[k] == su[k + 1]) & (sl[k] >= 0)
    if header[Header.SORTED] == 0.0:
        return on_road == m and header[Header.BARE] != 0.0 and not level
    full = on_road == m
    for r in range(observers.size):  # (tests made without a branch, as in deliver_windowed_into)
        i = observers[r]
        k = max(rank[i], 0)
        full &= (rank[i] >= 0) & (count[i] == 0) & (lo[k] == 0) & (hi[k] == m - 1)
    return full and _apart(xs, m)


@njit(cache=True, inline="always")
def _apart(xs, m):
    """Whether no two of a window's first ``m`` positions (in road order) are alike."""
    alike = False
    for k in range(1, m):
        alike |= xs[k] == xs[k - 1]
    return not alike


@njit(cache=True, _nrt=False)  # (called seldom where the ground truth is the rule: out of line)
def _window_slots(buffers, observers, f, ints, now, sensor_range, dead_reckoning, dx, v, inv, row_of):
    """After ``_table_slots`` of a windowed table's rows (``comms.window.deliver_windowed_into``;
    ``buffers``: its delivery's floats, ints and bools, ``comms.window.delivery_views``):
    the entries of each observer's window, which follow its row's, compete for its slots
    as they would in the row. At the delivery's own time, with no sensors and no two
    positions alike, in two sweeps a lane along the road order (``_window_sweep``); else,
    where the believed positions keep the road order (no dead reckoning, or none yet),
    walked from each observer outwards, each way only as far as a nearer entry could
    still take a slot; else each looked at. ``row_of``: a buffer of N, overwritten."""
    n = ints.shape[1]
    window = delivery_views(buffers[0], buffers[1], buffers[2], n)
    order, rank, xs, vs, lanes, _, _, lo, hi, _, _, _, _, _, header, _ = window
    if order[n] == 0:  # (no window yet)
        return
    in_road_order(window, n)
    x, lane, inv_v_max = f[X], ints[LANE], f[INV_V_MAX]
    sensing, age = sensor_range > 0, now - header[Header.SENT_S]
    n_lanes = dx.shape[1] // 2
    if not sensing and age == 0 and 4 * observers.size >= n and _apart(xs, order[n]):  # (else walked from each)
        _window_sweep(window, observers, row_of, f, dx, v, inv)
        return
    for r in range(observers.size):
        i = observers[r]
        k = rank[i]
        if k < 0:
            continue
        if dead_reckoning and age != 0:
            for j in range(lo[k], hi[k] + 1):
                s = order[j]
                if j == k or _sensed(x, lane, sensing, sensor_range, i, s):
                    continue
                _compete(r, i, s, lanes[j], _believed(xs[j], vs[j], age, True), vs[j], x, lane, inv_v_max, dx, v, inv)
            continue
        start = k  # the first place of the window at or ahead of the observer
        while start > lo[k] and _believed(xs[start - 1], vs[start - 1], age, dead_reckoning) - x[i] >= 0:
            start -= 1
        while start <= hi[k] and _believed(xs[start], vs[start], age, dead_reckoning) - x[i] < 0:
            start += 1
        for j in range(start, hi[k] + 1):  # ahead: the first entry of a lane is its nearest
            believed = _believed(xs[j], vs[j], age, dead_reckoning)
            farthest = -np.inf
            for ln in range(n_lanes):
                farthest = max(farthest, dx[r, 2 * ln])
            if believed - x[i] >= farthest:
                break
            s = order[j]
            if j == k or _sensed(x, lane, sensing, sensor_range, i, s):
                continue
            _compete(r, i, s, lanes[j], believed, vs[j], x, lane, inv_v_max, dx, v, inv)
        taken = 0  # behind, walked backwards: rear slots this walk took, which an equal entry before takes again
        for j in range(start - 1, lo[k] - 1, -1):
            believed = _believed(xs[j], vs[j], age, dead_reckoning)
            d = believed - x[i]
            nearest = np.inf
            for ln in range(n_lanes):
                nearest = min(nearest, dx[r, 2 * ln + 1])
            if d < nearest:
                break
            s = order[j]
            if j == k or _sensed(x, lane, sensing, sensor_range, i, s):
                continue
            ln = lanes[j]
            slot = 2 * ln + 1
            if d > dx[r, slot] or (d == dx[r, slot] and taken >> ln & 1):
                dx[r, slot], v[r, slot], inv[r, slot] = d, vs[j], inv_v_max[s]
                taken |= 1 << ln
