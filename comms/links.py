"""Who is within range of whom: one sort along the road, then a window per sender."""

from __future__ import annotations

import numpy as np
from numba import njit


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
    n = order.size
    count = 0
    lo = 0
    for k in range(n):  # first pass: how many links
        while xs[k] - xs[lo] > range_m:
            lo += 1
        hi = k
        while hi + 1 < n and xs[hi + 1] - xs[k] <= range_m:
            hi += 1
        for j in range(lo, hi + 1):
            if j != k and senders[order[j]]:
                count += 1
    s_out = np.empty(count, dtype=np.int64)
    r_out = np.empty(count, dtype=np.int64)
    d_out = np.empty(count)
    c = 0
    lo = 0
    hi = 0
    for k in range(n):
        while xs[k] - xs[lo] > range_m:
            lo += 1
        if hi < k:
            hi = k
        while hi + 1 < n and xs[hi + 1] - xs[k] <= range_m:
            hi += 1
        for j in range(lo, hi + 1):
            if j != k and senders[order[j]]:
                s_out[c] = order[j]
                r_out[c] = order[k]
                d_out[c] = abs(xs[j] - xs[k])
                c += 1
    return s_out, r_out, d_out
