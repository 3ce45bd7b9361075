"""Collision detection in O(N log N): the step's one sort, then a linear pass."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def collided(order, u_prev, u, length_m, hit):
    """Mark in ``hit`` the vehicles that collided in this step.

    ``u = lane * LANE_STRIDE_M + x`` is each vehicle's road coordinate after the step
    (``u_prev`` the same lane with the previous x; -inf off the road), and ``order``
    sorts ``u``: vehicles of one lane are contiguous, in order, and lanes are so far
    apart that no comparison below crosses one. ``x`` is the front bumper; a vehicle
    spans [x - length, x]. Two vehicles of one lane collide when
    - their bodies overlap after the step: with sorted fronts, some adjacent pair
      overlaps whenever any pair does (exact for equal lengths), or
    - they swapped order within the step (one drove through the other; this also
      catches a lane change into a gap that was occupied): an inversion of ``u_prev``
      in the new order, found with a running max from the back and min from the front.
    """
    n = order.size
    hit[:] = False
    for k in range(1, n):
        i, j = order[k - 1], order[k]
        if u[j] - length_m[j] < u[i]:
            hit[i] = hit[j] = True
    best = -np.inf  # max of u_prev over vehicles now behind
    for k in range(n):
        j = order[k]
        if best > u_prev[j]:
            hit[j] = True
        best = max(best, u_prev[j])
    best = np.inf  # min of u_prev over vehicles now ahead
    for k in range(n - 1, -1, -1):
        j = order[k]
        if best < u_prev[j]:
            hit[j] = True
        best = min(best, u_prev[j])


def collision_partners(lane: np.ndarray, x_prev_m: np.ndarray, x_m: np.ndarray, length_m: np.ndarray,
                       hit: np.ndarray) -> list[np.ndarray]:
    """For each vehicle in ``hit`` (indices of vehicles that collided this step), the
    indices of the vehicles it collided with: same lane, and overlapping bodies or
    swapped order, the two rules of ``collided``. Pairs are only sought among the few
    vehicles that collided, so this is cheap next to the step."""
    pair = _partner_matrix(lane, x_prev_m, x_m, length_m, hit)
    return [hit[row] for row in pair]


@njit(cache=True)
def _partner_matrix(lane, x_prev, x, length, hit):
    k = hit.size
    pair = np.zeros((k, k), np.bool_)
    for p in range(k):
        i = hit[p]
        for q in range(k):
            j = hit[q]
            if p == q or lane[i] != lane[j]:
                continue
            overlap = x[j] - length[j] < x[i] and x[i] - length[i] < x[j]
            swapped = (x_prev[i] - x_prev[j]) * (x[i] - x[j]) < 0
            pair[p, q] = overlap or swapped
    return pair
