import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from marl_highway.world.kinematics import displacement_m, speed_update, stopping_distance_m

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

