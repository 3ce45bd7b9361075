"""Windowed neighbour tables (the batch's direct channel) hold and show what copied rows do.

``comms.window.deliver_windowed`` (a whole road's window inlined, else
``deliver_windowed_into``) keeps in a row only the entries of senders its
receiver no longer hears, the rest being the delivery's window of the road order; the
paper observation reads the window in place (``observations.slots._window_slots``: two
sweeps a lane, a walk from each observer, or a look at every entry). Against the rows
``deliver_in_range_into`` copies, on roads of level vehicles (positions on a 5 m grid),
senders leaving the range, leaving the road (forgotten or not), with and without dead
reckoning and sensors.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import scenarios
from comms.table import WIDTH
from comms.window import (BOOL_ROWS, FLOAT_ROWS, INT_ROWS, deliver_in_range_into, deliver_windowed,
                          delivery_scratch, delivery_views, window_row)
from marl_highway.observations.paper import observe_paper, observe_paper_windowed, observe_scratch
from marl_highway.observations.slots import window_is_truth
from marl_highway.world import World
from marl_highway.world.world import OFF_ROAD

SC = scenarios.load("paper-n5")
N_D, N_V, X_MAX = SC.observation.n_d, SC.observation.n_v, SC.observation.x_max_m


def _observe(world, observers, data, count, now, sensor_range_m, dead_reckoning, window=None, truth=False):
    """The paper observations of copied rows (``observe_paper``, the env's) or, given their
    delivery's buffers (``window``), of windowed rows; or of the ground truth."""
    out = np.zeros((observers.size, 8), np.int64)
    args = (world.sorted, world.f, world.i, observers, data, count, now, truth, sensor_range_m, dead_reckoning,
            N_D, N_V, X_MAX, False, out, observe_scratch(world.n, 4))
    if window is None:
        observe_paper(*args)
    else:
        observe_paper_windowed(*args, window, True)
    return out


def _table(n):
    """A neighbour table's rows, counts and cursors for a road of ``n``, empty."""
    return np.zeros((n, n, WIDTH)), np.zeros(n, np.int64), np.zeros(n, np.int64)


def _buffers(n):
    """A windowed delivery's floats, ints and bools (``delivery_views``) for a road of ``n``."""
    return np.zeros((FLOAT_ROWS, n + 1)), np.zeros((INT_ROWS, n + 1), np.int64), np.zeros((BOOL_ROWS, n + 1), bool)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(3, 12), seed=st.integers(0, 2**32 - 1),
       range_m=st.sampled_from([10.0, 30.0, np.inf]), max_age_s=st.sampled_from([0.5, 1.5, 5.0]),
       dead_reckoning=st.booleans(), sensor_range_m=st.sampled_from([0.0, 12.0]), all_read=st.booleans())
def test_windowed_rows_hold_and_show_what_copied_rows_do(n, seed, range_m, max_age_s, dead_reckoning, sensor_range_m,
                                                         all_read):
    rng = np.random.default_rng(seed)
    x = 5.0 * rng.integers(0, 16, n)
    v = rng.choice([0.0, 5.0, 10.0], n)
    lane = rng.integers(0, 2, n)
    world = World(SC, x, v, lane, np.full(n, 5.0), np.full(n, 30.0), np.full(n, 2.0), np.zeros(n, bool))
    readers = np.ones(n, bool) if all_read else rng.random(n) < 0.6
    readers[0] = True
    gone = np.zeros(n, bool)
    copied = (*_table(n), delivery_scratch(n))
    buffers = _buffers(n)
    window = delivery_views(*buffers, n)
    windowed = (*_table(n), buffers)
    looks = 0
    for step in range(6):
        now = float(step)
        on = (world.lane != OFF_ROAD) & ~gone
        for data, count, cursor, scratch in (copied, windowed):
            deliver = deliver_in_range_into if scratch is copied[3] else deliver_windowed
            args = (world.x_m, world.v_mps, world.lane, world.a_mps2, on) + ((on,) if scratch is copied[3] else ())
            assert deliver(data, count, cursor, *args, range_m, now, max_age_s, gone, readers, scratch) >= 0
        # What the observers see now, then the rows whole (reading a whole road's window entry
        # by entry puts it in road order: so only after), and what the observers see after
        # the vehicles moved, before the next delivery (as those who finish look once more);
        # then some leave the road.
        for moved in (False, True):
            if moved:
                for r in range(n):
                    if readers[r]:
                        np.testing.assert_array_equal(window_row(windowed[0], windowed[1], window, r),
                                                      copied[0][r, :copied[1][r]])
                world.x_m[:] += np.where(on, world.v_mps * SC.dt_s, 0.0)
                flip = on & (rng.random(n) < 0.3)
                world.lane[flip] = 1 - world.lane[flip]
                world.sort()
            observers = np.flatnonzero(on & readers)
            t = now + (SC.dt_s if moved else 0.0)
            a = _observe(world, observers, copied[0], copied[1], t, sensor_range_m, dead_reckoning)
            b = _observe(world, observers, windowed[0], windowed[1], t, sensor_range_m, dead_reckoning, buffers)
            np.testing.assert_array_equal(a, b)
            looks += observers.size
        leave = on & (rng.random(n) < 0.15)  # (some forgotten, some not: their entries then age out)
        world.lane[leave], world.v_mps[leave] = OFF_ROAD, 0.0
        gone |= leave & (rng.random(n) < 0.5)
        world.sort()
    assert looks > 0


def test_a_whole_roads_bare_rows_are_the_truth_unless_two_vehicles_are_level_in_one_lane():
    """A whole road's window, every row bare, at its own time: the truth (``window_is_truth``)
    with two vehicles level in different lanes, which take slots of different lanes there
    too; not with two level in one lane, where the truth's rear slot is the later vehicle
    and the rows' the first heard. Either way the observation is the copied rows'."""
    x, v = np.array([0.0, 10.0, 10.0, 25.0]), np.array([20.0, 0.0, 30.0, 5.0])
    n = x.size
    on, gone, readers, observers = np.ones(n, bool), np.zeros(n, bool), np.ones(n, bool), np.arange(n)
    for lane, truth in (([0, 0, 1, 1], True), ([0, 1, 1, 0], False)):
        world = World(SC, x, v, np.array(lane), np.full(n, 5.0), np.full(n, 30.0), np.full(n, 2.0), np.zeros(n, bool))
        copied, windowed, buffers = _table(n), _table(n), _buffers(n)
        road = (world.x_m, world.v_mps, world.lane, world.a_mps2, on)
        assert deliver_in_range_into(*copied, *road, on, np.inf, 0.0, 5.0, gone, readers, delivery_scratch(n)) == 12
        assert deliver_windowed(*windowed, *road, np.inf, 0.0, 5.0, gone, readers, buffers) == 12
        assert window_is_truth(delivery_views(*buffers, n), observers, windowed[1], world.sorted, 0.0) == truth
        rows = _observe(world, observers, *copied[:2], 0.0, 0.0, False)
        np.testing.assert_array_equal(_observe(world, observers, *windowed[:2], 0.0, 0.0, False, buffers), rows)
        assert np.array_equal(_observe(world, observers, *copied[:2], 0.0, 0.0, False, truth=True), rows) == truth
