"""Messages in the air: one compiled queue, in the order sent, and the beacon step that
fills it without building a list of links.

A row of the queue is a message (``SENDER`` .. ``DISTANCE``; ``T_ARRIVE`` is when it is
due and, once landed, when it was delivered). ``state`` (int64, from ``new_state``) holds
where the queue ends, the next unused pre-drawn uniform, what the last call delivered,
and the beacon step's scratch: the vehicles in road order, kept from step to step, and
each sender's entry in the row being written. The general queue
(``fly``, any arrival times) starts at row 0; the beacon step's (arrival times in the
order sent) at row ``HEAD``, and what lands stays where it is.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from .order import road_order
from .table import Record, _append, _expire, _find



class Message(IntEnum):
    """Fields of a message in the air (a row of the queue)."""

    SENDER = 0
    RECEIVER = 1
    X = 2  # the sender's state when it sent [m, m/s, lane, m/s^2]
    V = 3
    LANE = 4
    A = 5
    T_SENT = 6  # [s]
    T_ARRIVE = 7  # [s]
    DISTANCE = 8  # sender-receiver distance when sent [m]


class Queue(IntEnum):
    """Rows of ``state``. SENT and DELIVERED count the beacon step's links and receptions so
    far; ON_ROAD vehicles are in road order from row N_STATE, the entries follow the n
    of those, and then n of room for a fresh sort."""

    IN_FLIGHT = 0
    NEXT_UNIFORM = 1
    ARRIVED = 2
    RECEIVED = 3
    LINKS = 4
    HEAD = 5
    LANDED_FROM = 6
    SENT = 7
    DELIVERED = 8
    ON_ROAD = 9


class Status(IntEnum):
    """What a compiled delivery returns instead of its number of links (>= 0)."""

    TABLE_FULL = -1  # a table row filled: grow the table and land again
    NEED_ROOM = -2  # the queue or the uniforms ran short: nothing was done
    ROOM_LOW = -3  # (a caller's code) a finished step after which ``room_low``: make room first


SENDER, RECEIVER, X, V, LANE, A, T_SENT, T_ARRIVE, DISTANCE = Message
N_FIELDS = len(Message)
IN_FLIGHT, NEXT_UNIFORM, ARRIVED, RECEIVED, LINKS, HEAD, LANDED_FROM, SENT, DELIVERED, ON_ROAD = Queue
N_STATE = len(Queue)
EPS_S = 1e-9  # float slack when comparing times that are sums of steps
TABLE_FULL, NEED_ROOM, ROOM_LOW = Status


def new_state(n_vehicles: int) -> np.ndarray:
    """An empty queue's ``state`` for ``n_vehicles``: no one in road order, no entry found
    (then n of room for a fresh sort of the road order)."""
    state = np.zeros(N_STATE + 3 * n_vehicles, dtype=np.int64)
    clear_queue(state, n_vehicles)
    return state


@njit(cache=True)
def clear_queue(state, n_vehicles):
    """``state`` as ``new_state`` makes it, in place: an empty queue, no road order kept."""
    for k in range(N_STATE):
        state[k] = 0
    for k in range(n_vehicles):
        state[N_STATE + n_vehicles + k] = -1


@njit(cache=True, inline="always")
def _put(flight, q, sender, receiver, distance, x, v, lane, a, now, arrive):
    flight[q, SENDER], flight[q, RECEIVER], flight[q, DISTANCE] = sender, receiver, distance
    flight[q, X], flight[q, V], flight[q, LANE], flight[q, A] = x[sender], v[sender], lane[sender], a[sender]
    flight[q, T_SENT], flight[q, T_ARRIVE] = now, arrive


@njit(cache=True)
def fly(flight, state, sender, receiver, distance, ok, latency, jitter, x, v, lane, a, now, max_age, gone, data,
        count, cursor, landed):
    """Put the received links (``ok``) in the air behind the queue (there is room),
    arriving ``latency`` plus their ``jitter`` after ``now`` (one jitter per received link,
    or none), then ``land``. Returns False if a table row filled (see ``land``)."""
    total = n = state[IN_FLIGHT]
    for m in range(sender.size):
        if ok[m]:
            _put(flight, total, sender[m], receiver[m], distance[m], x, v, lane, a, now,
                 now + (latency + (jitter[total - n] if jitter.size else 0.0)))
            total += 1
    state[IN_FLIGHT] = total
    state[RECEIVED] = total - n
    return land(flight, state, now, max_age, gone, data, count, cursor, landed)


@njit(cache=True, inline="always")
def _road_order(state, x, on):
    """The vehicles ``on`` by position, ties by index (what a stable sort of them by ``x``
    gives), sorted in place from the last step's order: vehicles move little in a step,
    so insertion sort does O(n + overtakes); past a few moves per vehicle, or when a
    vehicle came on (a new road), a fresh O(n log n) sort. Returns the view and its length."""
    order = state[N_STATE:N_STATE + x.size]
    m = road_order(order, state[ON_ROAD], on, x, state[N_STATE + 2 * x.size:])
    state[ON_ROAD] = m
    return order, m


@njit(cache=True, inline="always")
def _window(x, order, m, k, left, right, range_m):
    """Receiver k's senders, ``order[left:right + 1]`` within ``range_m`` of it (itself
    included), from the last receiver's: the two pointers of ``links.windows``, without
    its arrays."""
    xk = x[order[k]]
    while xk - x[order[left]] > range_m:
        left += 1
    right = max(right, k)
    while right + 1 < m and x[order[right + 1]] - xk <= range_m:
        right += 1
    return left, right


@njit(cache=True, _nrt=False)
def links_in_range(state, x, on, range_m):
    """The links the next ``beacon_step`` of these vehicles makes: pairs of vehicles ``on``
    within ``range_m`` of each other, counted both ways (the road order sorted into
    ``state`` as that step finds it: a caller that draws its own uniforms knows how many)."""
    order, m = _road_order(state, x, on)
    links = left = right = 0
    for k in range(m):
        left, right = _window(x, order, m, k, left, right, range_m)
        links += right - left  # the window less the receiver itself
    return links


@njit(cache=True, _nrt=False)
def beacon_step(flight, state, uniforms, x, v, lane, a, on, range_m, p_receive, draws, latency, now,
                max_age, gone, data, count, cursor, readers):
    """Every vehicle ``on`` beacons; each other vehicle on within ``range_m`` receives it
    with probability ``p_receive`` (one pre-drawn uniform per link, in the order of
    ``links_in_range``, if ``draws``; else always), ``latency`` later; then ``land_in_order``.
    Only what ``readers`` (a mask) receive is put in the air (every link draws its uniform
    all the same, so the others' receptions do not change with who reads).
    Returns the links in range (also in ``state[LINKS]``); TABLE_FULL if a table row
    filled (see ``land``); or NEED_ROOM, having done nothing, if the queue or the
    uniforms left are too short for the ``state[LINKS]`` links there are: make room and
    call again. Allocates nothing."""
    links = links_in_range(state, x, on, range_m)
    order, m = state[N_STATE:N_STATE + x.size], state[ON_ROAD]
    head, total = state[HEAD], state[IN_FLIGHT]
    if head == total:  # an empty queue starts again at the top
        head = total = state[HEAD] = state[IN_FLIGHT] = 0
    u = state[NEXT_UNIFORM]
    state[LINKS] = links
    if total + links > flight.shape[0] and head > 0:  # move the queue up to make room
        for q in range(head, total):
            for c in range(N_FIELDS):
                flight[q - head, c] = flight[q, c]
        total -= head
        head = state[HEAD] = 0
        state[IN_FLIGHT] = total
    if total + links > flight.shape[0] or (draws and u + links > uniforms.size):
        return NEED_ROOM
    n = total
    arrive = now + (latency + 0.0)  # as ``fly`` computes it without jitter
    left = right = 0
    for k in range(m):
        r = order[k]
        xk = x[r]
        left, right = _window(x, order, m, k, left, right, range_m)
        if not readers[r]:
            u += (right - left) if draws else 0
            continue
        for j in range(left, right + 1):
            if j == k:
                continue
            s = order[j]
            # Written either way, kept if received: no branch to mispredict on a coin flip.
            _put(flight, total, s, r, abs(x[s] - xk), x, v, lane, a, now, arrive)
            if draws:
                total += uniforms[u] < p_receive
                u += 1
            else:
                total += 1
    state[IN_FLIGHT], state[NEXT_UNIFORM], state[RECEIVED] = total, u, total - n
    state[LANDED_FROM] = head
    state[SENT] += links
    state[DELIVERED] += total - n  # (to readers)
    return links if land_in_order(flight, state, now, max_age, gone, data, count, cursor) else TABLE_FULL


@njit(cache=True, inline="always")
def room_low(flight, state, uniforms, draws):
    """After a beacon step: whether the next one, as big, might find the queue or the
    uniforms too short (``NEED_ROOM``, then a slow step): make room before it."""
    links = state[LINKS]
    return state[IN_FLIGHT] - state[HEAD] + 2 * links > flight.shape[0] or (
        draws and state[NEXT_UNIFORM] + 2 * links > uniforms.size)


@njit(cache=True, inline="always")  # holds no inlined call (see ``comms.table._find``)
def _deliver(flight, q, data, r, e):
    """Message q into entry e of row r, unless that holds newer information."""
    if flight[q, T_SENT] > data[r, e, Record.T_SENT]:  # never overwrite newer information
        data[r, e, Record.X] = flight[q, X]
        data[r, e, Record.V] = flight[q, V]
        data[r, e, Record.LANE] = flight[q, LANE]
        data[r, e, Record.A] = flight[q, A]
        data[r, e, Record.T_SENT] = flight[q, T_SENT]
        if data.shape[2] > Record.SOURCE:  # (a table that keeps sources)
            data[r, e, Record.SOURCE] = flight[q, SENDER]


@njit(cache=True, inline="always")
def land_in_order(flight, state, now, max_age, gone, data, count, cursor):
    """``land`` for a queue whose arrival times never decrease: the messages due are those
    from ``HEAD`` on; they stay in place (rows ``LANDED_FROM`` .. + ``ARRIVED``) and the
    head moves past them. Returns False if a table row filled (``HEAD`` is then the first
    message not delivered): grow the table and call again.

    A step's messages reach each receiver together, so its row is indexed by sender once
    per run of messages and each lookup is one read (the entries are those the lookup of
    ``fly``'s ``land`` finds)."""
    q, end, due_s = state[HEAD], state[HEAD], now + EPS_S
    while end < state[IN_FLIGHT] and flight[end, T_ARRIVE] <= due_s:  # the messages due: q .. end - 1
        flight[end, T_ARRIVE] = now  # from now on: when it was delivered
        end += 1
    # Each sender's entry in the current receiver's row, else -1.
    entry = state[N_STATE + count.size:N_STATE + 2 * count.size]
    while q < end:
        receiver = flight[q, RECEIVER]
        r = int(receiver)
        for e in range(count[r]):
            entry[int(data[r, e, SENDER])] = e
        full = False
        while q < end and flight[q, RECEIVER] == receiver:
            s = int(flight[q, SENDER])
            e = entry[s]
            if e < 0:  # a sender new to this row: append it (as ``comms.table._append``, without the call)
                e = count[r]
                if e == data.shape[1]:
                    full = True
                    break
                count[r], cursor[r] = e + 1, e + 1
                data[r, e, Record.SENDER], data[r, e, Record.T_SENT] = flight[q, SENDER], -np.inf
                entry[s] = e
            _deliver(flight, q, data, r, e)
            q += 1
        for e in range(count[r]):
            entry[int(data[r, e, SENDER])] = -1
        if full:
            state[HEAD] = q
            return False
    state[HEAD], state[ARRIVED] = q, q - state[LANDED_FROM]
    _expire(data, count, cursor, now, max_age, gone)
    return True


@njit(cache=True)
def land(flight, state, now, max_age, gone, data, count, cursor, landed):
    """Deliver the messages due by ``now`` in the order sent (into ``landed`` too), keep the
    rest in order at the front of the queue, and expire old table entries. Returns False
    if a table row filled, with some perhaps delivered: grow the table and call again (a
    message never overwrites an equally new entry: none lands twice)."""
    total, due_s = state[IN_FLIGHT], now + EPS_S
    for q in range(total):  # deliver first: the queue is only rearranged once all are in
        if flight[q, T_ARRIVE] <= due_s:
            r, s = int(flight[q, RECEIVER]), flight[q, SENDER]
            e = _find(data, count, cursor, r, s)
            if e < 0:
                e = _append(data, count, cursor, r, s)
                if e < 0:
                    return False
            _deliver(flight, q, data, r, e)
    arrived = left = 0
    for q in range(total):
        if flight[q, T_ARRIVE] <= due_s:
            for c in range(N_FIELDS):
                landed[arrived, c] = flight[q, c]
            landed[arrived, T_ARRIVE] = now  # when it was delivered
            arrived += 1
        else:
            if left != q:
                for c in range(N_FIELDS):
                    flight[left, c] = flight[q, c]
            left += 1
    state[IN_FLIGHT], state[ARRIVED] = left, arrived
    _expire(data, count, cursor, now, max_age, gone)
    return True
