"""The compiled placement against numpy: the same sums and sorts, to the bit."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from marl_highway.world.kinematics import stopping_distance_m
from marl_highway.world.placement import pairwise_sum, place_lanes, place_scratch


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 300), st.integers(0, 2**32 - 1))
def test_pairwise_sum_is_numpys_sum_to_the_bit(n, seed):
    a = np.random.default_rng(seed).normal(1e3, 1e3, n)
    assert pairwise_sum(a) == np.sum(a)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 80), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_spread_placement_is_its_numpy_formula(n, lanes, seed):
    """Sorted U(0, free) draws, free = span - sum of the safe gaps, gaps added back in order."""
    v_min, v_max, brake, dt, length, min_gap, start, finish = 10.0, 30.0, 2.0, 1.0, 5.0, 2.0, 0.0, 1e5
    params = np.array([v_min, v_max, True, 0.0, brake, dt, length, min_gap, start, finish])
    u = np.random.default_rng(seed).random((2, lanes, n))
    x, v = np.empty((lanes, n)), np.empty((lanes, n))
    place_lanes(u, params, x, v, *place_scratch(n))
    for lane in range(lanes):
        vv = v_min + (v_max - v_min) * u[0, lane]
        safe = length + min_gap + np.maximum(0.0, stopping_distance_m(vv[:-1], brake, dt)
                                             - stopping_distance_m(vv[1:], brake, dt))
        at = np.sort(u[1, lane]) * (finish - start - np.sum(safe))
        extra = np.diff(at, prepend=0.0)
        want = (start + np.cumsum(extra)) + np.concatenate([[0.0], np.cumsum(safe)])
        np.testing.assert_array_equal(v[lane], vv)
        np.testing.assert_array_equal(x[lane], want)
