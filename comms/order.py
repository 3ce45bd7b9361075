"""Vehicles in road order: index arrays sorted in place by (key, index), with no buffer of
their own, so that a compiled step can run without allocating (and without numba's
reference counting). Ties by index: what a stable argsort of the keys gives.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def _before(key, i, j):
    """Vehicle i goes before j: a smaller key, or the same key and a smaller index."""
    return key[i] < key[j] or (key[i] == key[j] and i < j)


@njit(cache=True, inline="always")
def _before_flag(key, i, j):
    """``_before`` with both tests made, without a branch: for loops that sum it (in an
    insertion sort the short cut is faster)."""
    return (key[i] < key[j]) | ((key[i] == key[j]) & (i < j))


@njit(cache=True, inline="always")
def insertion_sort(order, m, key, max_moves):
    """``order[:m]`` by (key, index), by insertion: O(m + moves), for an order that is
    nearly sorted already (vehicles rarely pass one another in a step). Returns False,
    leaving a permutation unfinished, once more than ``max_moves`` were needed."""
    moves = 0
    for k in range(1, m):
        i = order[k]
        j = k - 1
        while j >= 0 and _before(key, i, order[j]):
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = i
        moves += k - 1 - j
        if moves > max_moves:
            return False
    return True


RUN = 32  # merge_sort insertion-sorts runs of this many first: fewer passes over the array


@njit(cache=True)
def merge_sort(order, m, key, buffer):
    """``order[:m]`` by (key, index) in O(m log m): runs of ``RUN`` by insertion, then
    bottom-up merges through ``buffer`` (at least m long, overwritten), whatever order it
    starts from. Two runs already in order are copied, not merged."""
    for lo in range(0, m, RUN):
        hi = min(lo + RUN, m)
        for k in range(lo + 1, hi):
            i, j = order[k], k - 1
            while j >= lo and _before(key, i, order[j]):
                order[j + 1] = order[j]
                j -= 1
            order[j + 1] = i
    src, dst = order, buffer
    in_buffer = False  # where the last pass wrote
    width = RUN
    while width < m:
        for lo in range(0, m, 2 * width):
            mid, hi = min(lo + width, m), min(lo + 2 * width, m)
            a, b = lo, mid
            if mid == hi or _before(key, src[mid - 1], src[mid]):  # in order already
                for k in range(lo, hi):
                    dst[k] = src[k]
                continue
            for k in range(lo, hi):
                if a < mid and (b >= hi or not _before(key, src[b], src[a])):
                    dst[k] = src[a]
                    a += 1
                else:
                    dst[k] = src[b]
                    b += 1
        src, dst = dst, src
        in_buffer = not in_buffer
        width *= 2
    if in_buffer:
        for k in range(m):
            order[k] = src[k]


@njit(cache=True, inline="always")
def sort_order(order, m, key, buffer, max_moves):
    """``order[:m]`` by (key, index): by insertion from where it is, or, past ``max_moves``,
    afresh by ``merge_sort``."""
    if not insertion_sort(order, m, key, max_moves):
        merge_sort(order, m, key, buffer)


COUNT_MAX = 64  # sort_all counts places up to this many keys


@njit(cache=True, inline="always")
def count_places(order, key):
    """``order`` as the permutation that sorts ``key`` by (key, index), each index's place
    counted: the indices that go before it. O(n^2) comparisons, but over the keys in
    memory order and without a branch on them, which the CPU does several at a time.
    Keys must not be NaN (road coordinates never are)."""
    n = key.size
    for i in range(n):
        place = 0
        for j in range(n):
            place += _before_flag(key, j, i)
        order[place] = i


@njit(cache=True, inline="always")
def sort_all(order, key, buffer, max_moves):
    """``order``, a permutation of every index of ``key`` (the last one), by (key, index).
    First the neighbours out of order are counted (no branch): none, and it is sorted
    already; one, and insertion (``sort_order``) takes a few moves; more, as when
    vehicles change lanes at random, and an insertion would mispredict its every move:
    up to ``COUNT_MAX`` keys the places are counted (``count_places``)."""
    n = key.size
    descents = 0
    for k in range(n - 1):
        descents += _before_flag(key, order[k + 1], order[k])
    if descents == 0:
        return
    if descents > 1 and n <= COUNT_MAX:
        count_places(order, key)
    else:
        sort_order(order, n, key, buffer, max_moves)


@njit(cache=True, _nrt=False)
def road_order(order, kept, on, key, buffer):
    """The vehicles ``on`` by (key, index) into the front of ``order``; their number. From
    the first ``kept`` of ``order`` (the last call's order, which a step changes little),
    those still on; afresh, from index order, when a vehicle came on. ``buffer``: at least
    as long as ``key``, overwritten."""
    m = 0
    for k in range(kept):  # those still on, in the order they were
        if on[order[k]]:
            order[m] = order[k]
            m += 1
    n_on = 0
    for i in range(key.size):
        n_on += on[i]
    if m != n_on:
        m = 0
        for i in range(key.size):
            if on[i]:
                order[m] = i
                m += 1
    sort_order(order, m, key, buffer, 4 * m + 64)
    return m
