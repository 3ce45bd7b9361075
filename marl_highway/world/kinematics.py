"""Longitudinal motion: the paper's eq. (2)-(3), as scalar functions that numba compiles.

Each is a numpy ufunc (works on scalars and arrays from Python) and is called
element by element inside the world's compiled step.
"""

from __future__ import annotations

import math

from numba import vectorize

_SIG = ["float64(float64, float64, float64, float64)"]


@vectorize(_SIG, cache=True)
def speed_update(v_prev_mps, a_mps2, dt_s, v_max_mps):
    """Eq. (3), first line, clipped to the physical bounds: v = clip(v' + a dt, 0, v_max)."""
    return min(max(v_prev_mps + a_mps2 * dt_s, 0.0), v_max_mps)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def displacement_m(v_prev_mps, v_mps, dt_s):
    """Eq. (2): x = (v^2 - v'^2) / 2a with a = (v - v') / dt.

    The quotient is 0/0 when a = 0; its limit is v dt. Cancelling (v - v') gives the
    form used here, (v + v') dt / 2, which is that limit at a = 0, and equals eq. (3)'s
    v' dt + a dt^2 / 2 whenever the speed was not clipped within the step.
    """
    return (v_prev_mps + v_mps) * (0.5 * dt_s)


@vectorize(["float64(float64, float64, float64)"], cache=True)
def stopping_distance_m(v_mps, brake_mps2, dt_s):
    """Distance covered while braking at ``brake_mps2`` from ``v_mps`` to 0 under eq. (2)-(3).

    k full braking steps each cover dt (v_j + v_{j+1}) / 2, then one clipped step covers
    dt r / 2 with r = v - k b dt the speed left: D = dt (k v - b dt k^2 / 2 + r / 2).
    """
    k = math.floor(v_mps / (brake_mps2 * dt_s))
    rest = v_mps - k * brake_mps2 * dt_s
    return dt_s * (k * v_mps - 0.5 * brake_mps2 * dt_s * k * k + 0.5 * rest)
