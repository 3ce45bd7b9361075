import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import scenarios
from marl_highway.world import World
from marl_highway.world.kinematics import displacement_m, speed_update, stopping_distance_m
from scenarios import MAX_LANES

speeds = st.floats(0.0, 40.0)
accels = st.sampled_from([-2.0, -1.0, 0.0, 1.0, 2.0])
dts = st.sampled_from([0.1, 0.5, 1.0])


@given(v=speeds, a=accels, dt=dts)
def test_eq3_unclipped_matches_closed_form(v, a, dt):
    v_max = 100.0
    v_new = speed_update(v, a, dt, v_max)
    if 0.0 <= v + a * dt <= v_max:
        assert v_new == pytest.approx(v + a * dt)  # eq. (3) v_e = v_e' + a dt
        # eq. (3) x_e = v_e' dt + a dt^2 / 2, and eq. (2) x = (v^2 - v'^2) / 2a agree
        assert displacement_m(v, v_new, dt) == pytest.approx(v * dt + 0.5 * a * dt * dt)
        if a != 0:
            assert displacement_m(v, v_new, dt) == pytest.approx((v_new**2 - v**2) / (2 * a))


def test_eq2_limit_at_zero_acceleration_is_v_dt():
    assert displacement_m(17.0, 17.0, 0.5) == pytest.approx(8.5)


def test_speed_is_clipped_to_physical_bounds():
    assert speed_update(0.5, -1.0, 1.0, 30.0) == 0.0
    assert speed_update(29.5, 1.0, 1.0, 30.0) == 30.0
    out = speed_update(np.array([0.0, 10.0, 30.0]), np.array([-1.0, 1.0, 1.0]), 1.0, np.array([30.0] * 3))
    np.testing.assert_array_equal(out, [0.0, 11.0, 30.0])


@given(v=speeds, b=st.sampled_from([0.5, 1.0, 2.0, 3.0]), dt=dts)
def test_stopping_distance_equals_stepping_the_kinematics(v, b, dt):
    travelled, speed = 0.0, v
    while speed > 0.0:
        nxt = speed_update(speed, -b, dt, 100.0)
        travelled += displacement_m(speed, nxt, dt)
        speed = nxt
    assert stopping_distance_m(v, b, dt) == pytest.approx(travelled, abs=1e-9)
    # continuous braking v^2 / 2b is a lower bound of the stepped distance
    assert stopping_distance_m(v, b, dt) >= v * v / (2 * b) - 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(1, MAX_LANES), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_a_table_i_action_on_any_road_moves_one_lane_towards_its_lane_and_accelerates_by_its_kind(lanes, n, seed):
    """World.step against Table I worked out in numpy, to the bit, on roads of 1 to
    MAX_LANES lanes: action a asks for lane a // 3 (reached one lane per step) and
    accelerates (a % 3 = 0), decelerates (1) or keeps its speed (2), eq. (2)-(3)."""
    rng = np.random.default_rng(seed)
    sc = scenarios.load("paper-n5").with_overrides(**{"road.lanes": lanes})
    x, v, lane = rng.uniform(0, 5000, n), rng.uniform(0, 30, n), rng.integers(0, lanes, n)
    v_max, accel = rng.choice([25.0, 30.0], n), rng.uniform(0.5, 3.0, n)
    w = World(sc, x, v, lane, np.full(n, 5.0), v_max, accel, np.arange(n) == 0)
    action = rng.integers(0, 3 * lanes, n)
    w.step(action)
    v_new = np.minimum(np.maximum(v + np.array([1.0, -1.0, 0.0])[action % 3] * accel * sc.dt_s, 0.0), v_max)
    np.testing.assert_array_equal(w.lane, lane + np.sign(action // 3 - lane))
    np.testing.assert_array_equal(w.v_mps, v_new)
    np.testing.assert_array_equal(w.x_m, x + (v + v_new) * (0.5 * sc.dt_s))
