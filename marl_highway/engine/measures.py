"""The network's measures in a compiled run, as ``comms.metrics.Metrics`` (``track``) takes
them: each step's age of information over every pair of listening vehicles within reach,
and the position error of every table entry of a listening receiver, each step's numbers
added up as numpy adds that step's array (pairwise), in the same order.

A run's buffers (``measure_buffers``): who heard whom last, when (N, N); the road order
and its sort's scratch (2, N); the step's numbers; a row's errors by sender, and which
senders it holds; and the episode's sums (``Sum``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.flight import ARRIVED, LANDED_FROM, RECEIVER, SENDER, T_ARRIVE, T_SENT
from comms.flight import _window as window
from comms.order import road_order
from comms.table import SENDER as ENTRY_SENDER
from comms.table import X as ENTRY_X

from ..world.placement import pairwise_sum


class Sum(IntEnum):
    """An episode's sums of the measures (floats)."""

    AGE_S = 0
    AGES = 1  # (receiver, sender) pairs in reach, over the steps
    ERROR_M = 2
    ERRORS = 3  # table entries, over the steps


def measure_buffers(n: int) -> tuple[np.ndarray, ...]:
    """(heard, order, numbers, errors, held, sums) for a road of ``n`` vehicles."""
    return (np.zeros((n, n)), np.zeros((2, n), np.int64), np.zeros(max(n * n, 1)), np.zeros(n), np.zeros(n, np.bool_),
            np.zeros(len(Sum)))


@njit(cache=True, inline="always")
def start_measures(buffers, t0_s):
    """A new episode's: nobody heard yet (the age of the episode, from ``t0_s``), no sums."""
    heard, _, _, _, _, sums = buffers
    for r in range(heard.shape[0]):
        for s in range(heard.shape[1]):
            heard[r, s] = t0_s
    for k in range(sums.size):
        sums[k] = 0.0


@njit(cache=True, _nrt=False)  # (as the run that calls it: it allocates nothing)
def record_step(buffers, x, on, now_s, direct_range_m, flight, queue, aoi_range_m, data, count):
    """One step's measures, after its delivery: first who heard whom now (straight into
    the tables, everyone within ``direct_range_m``, if that is >= 0; else the messages that
    landed in the queue ``flight``, heard as sent latency before now), then the ages of the
    pairs within ``aoi_range_m`` and the errors of the tables' entries, of the vehicles
    ``on`` the network."""
    heard, orders, numbers, errors, held, sums = buffers
    order = orders[0]
    m = road_order(order, 0, on, x, orders[1])  # (afresh: by x, ties by index)
    if direct_range_m >= 0:
        left = right = 0
        for k in range(m):
            left, right = window(x, order, m, k, left, right, direct_range_m)
            for j in range(left, right + 1):
                if j != k:
                    heard[order[k], order[j]] = now_s - 0.0
    else:
        for q in range(queue[LANDED_FROM], queue[LANDED_FROM] + queue[ARRIVED]):
            r, s = int(flight[q, RECEIVER]), int(flight[q, SENDER])
            heard[r, s] = max(heard[r, s], now_s - (flight[q, T_ARRIVE] - flight[q, T_SENT]))
    c = left = right = 0
    for k in range(m):  # receiver by receiver in road order, each one's senders in road order
        left, right = window(x, order, m, k, left, right, aoi_range_m)
        for j in range(left, right + 1):
            if j != k:
                numbers[c] = now_s - heard[order[k], order[j]]
                c += 1
    sums[Sum.AGE_S] += pairwise_sum(numbers[:c])
    sums[Sum.AGES] += c
    c = 0
    for r in range(count.size):  # receiver by receiver, each one's entries by sender
        if not on[r]:
            continue
        for s in range(count.size):
            held[s] = False
        for e in range(count[r]):
            s = int(data[r, e, ENTRY_SENDER])
            held[s], errors[s] = True, abs(data[r, e, ENTRY_X] - x[s])
        for s in range(count.size):
            if held[s]:
                numbers[c] = errors[s]
                c += 1
    sums[Sum.ERROR_M] += pairwise_sum(numbers[:c])
    sums[Sum.ERRORS] += c
