"""Who is within range of whom: one sort along the road, then a window per sender."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def windows(xs, range_m):
    """For positions ``xs`` sorted ascending, the first and last index within ``range_m``
    of each (itself included), by two pointers that only move forwards: O(N)."""
    lo, hi = np.empty(xs.size, np.int64), np.empty(xs.size, np.int64)
    windows_into(xs, xs.size, range_m, lo, hi)
    return lo, hi


@njit(cache=True)
def windows_into(xs, n, range_m, lo, hi):
    """``windows`` of the first ``n`` of ``xs`` into ``lo``, ``hi``."""
    left = right = 0
    for k in range(n):
        while xs[k] - xs[left] > range_m:
            left += 1
        if right < k:
            right = k
        while right + 1 < n and xs[right + 1] - xs[k] <= range_m:
            right += 1
        lo[k], hi[k] = left, right


@njit(cache=True)
def links_in_range(x_m, senders, receivers, range_m):
    """(sender, receiver, distance) of every ordered pair within ``range_m`` along the road.

    ``senders``/``receivers`` are boolean masks. Distance is longitudinal (lanes are a few
    metres apart). Positions are sorted once; each receiver's senders are the window
    [x - range, x + range], so the work is O(N log N + links). Links come grouped by
    receiver, the order in which tables are written.
    """
    idx = np.flatnonzero(receivers)
    order = idx[np.argsort(x_m[idx], kind="mergesort")]
    xs = x_m[order]
    lo, hi = windows(xs, range_m)
    count = 0
    for k in range(order.size):  # first pass: how many links
        for j in range(lo[k], hi[k] + 1):
            count += j != k and senders[order[j]]
    s_out = np.empty(count, dtype=np.int64)
    r_out = np.empty(count, dtype=np.int64)
    d_out = np.empty(count)
    c = 0
    for k in range(order.size):
        for j in range(lo[k], hi[k] + 1):
            if j != k and senders[order[j]]:
                s_out[c] = order[j]
                r_out[c] = order[k]
                d_out[c] = abs(xs[j] - xs[k])
                c += 1
    return s_out, r_out, d_out
