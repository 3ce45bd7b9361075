import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

import scenarios
from marl_highway.world import World


def world_of(x, v, lane, length=5.0):
    n = len(x)
    sc = scenarios.load("paper-n5")
    return World(sc, x_m=x, v_mps=v, lane=lane, length_m=[length] * n, v_max_mps=[30.0] * n,
                 accel_mps2=[1.0] * n, is_ego=[True] + [False] * (n - 1))


MAINTAIN_L1, MAINTAIN_L2 = 2, 5


def test_no_collision_when_apart():
    w = world_of([0.0, 50.0], [20.0, 20.0], [0, 0])
    assert not w.step(np.array([MAINTAIN_L1, MAINTAIN_L1])).any()


def test_rear_end_overlap_after_step():
    # 20 m/s behind 10 m/s, 12 m apart front to front: after 1 s the gap is 2 m < 5 m body
    w = world_of([0.0, 12.0], [20.0, 10.0], [0, 0])
    assert w.step(np.array([MAINTAIN_L1, MAINTAIN_L1])).tolist() == [True, True]


def test_driving_through_within_one_step_is_a_collision():
    # 40 m/s closing speed from 10 m behind: no overlap after the step, but the order swapped
    w = world_of([0.0, 10.0, 300.0], [30.0, 0.0, 10.0], [0, 0, 0], length=1.0)
    hit = w.step(np.array([MAINTAIN_L1, MAINTAIN_L1, MAINTAIN_L1]))
    assert w.x_m[0] > w.x_m[1] + 1.0  # passed clean through
    assert hit.tolist() == [True, True, False]


def test_lane_change_into_an_occupied_gap():
    w = world_of([100.0, 102.0], [20.0, 20.0], [0, 1])
    assert w.step(np.array([MAINTAIN_L2, MAINTAIN_L2])).tolist() == [True, True]
    w = world_of([100.0, 130.0], [20.0, 20.0], [0, 1])
    assert w.step(np.array([MAINTAIN_L2, MAINTAIN_L2])).tolist() == [False, False]


def brute_force(x_prev, x, lane, length):
    n, hit = len(x), np.zeros(len(x), dtype=bool)
    for i in range(n):
        for j in range(n):
            if i != j and lane[i] == lane[j]:
                overlap = x[j] - length < x[i] <= x[j]
                swapped = (x_prev[i] < x_prev[j]) and (x[i] > x[j])
                hit[i] |= overlap or swapped
                hit[j] |= overlap or swapped
    return hit


# Positions at mm resolution: the road coordinate resolves ~1e-7 m (float64 at the lane stride).
# Bodies that end up exactly touching (a gap of 0 on that grid) overlap or not by the rounding of
# x here and of the road coordinate in the world: a vehicle whose verdict turns on such a tie
# (it differs for a body 1 um shorter or longer) is left out; every other must match.
@given(st.lists(st.tuples(st.integers(0, 300_000).map(lambda mm: mm / 1000), st.sampled_from([0.0, 10.0, 20.0, 30.0]),
                          st.integers(0, 1), st.sampled_from([0, 1, 2, 3, 4, 5])),
                min_size=1, max_size=25))
@example([(0.361, 0.0, 0, 3), (5.361, 0.0, 0, 3)])  # (touching after both move into lane 2)
def test_collision_iff_overlap_or_swap(vehicles):
    x, v, lane, action = (np.array(c) for c in zip(*vehicles))
    w = world_of(x, v, lane)
    x_prev = w.x_m.copy()
    hit = w.step(action.astype(np.int64))
    shorter, longer = (brute_force(x_prev, w.x_m, w.lane, 5.0 + d) for d in (-1e-6, 1e-6))
    sure = shorter == longer
    np.testing.assert_array_equal(hit[sure], brute_force(x_prev, w.x_m, w.lane, 5.0)[sure])
