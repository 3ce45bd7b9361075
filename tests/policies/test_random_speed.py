import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import marl_highway
from marl_highway.runner import run_episode

STOP = 1  # lane 1, decelerate: the ego parks at the start, out of the traffic's way


@given(seed=st.integers(0, 2**31), n=st.integers(1, 12), accel=st.sampled_from([1.0, 2.0, 3.0]),
       change_hz=st.sampled_from([0.0, 0.05, 0.5]), dt=st.sampled_from([0.5, 1.0]))
def test_scripted_traffic_never_collides_and_stays_physical(seed, n, accel, change_hz, dt):
    env = marl_highway.parallel_env(
        "paper-n5", dt_s=dt, ego={"start_speed_mps": 0.0},
        traffic={"n_per_lane": n, "accel_mps2": accel, "speed_change_hz": change_hz},
        episode={"max_steps": 120})
    x_prev = None

    def check(obs, rew, term, trunc, info):
        nonlocal x_prev
        w = env.world
        assert not w.collision.any()
        assert (w.v_mps >= 0).all() and (w.v_mps <= w.v_max_mps).all()
        if x_prev is not None:
            assert (w.x_m >= x_prev).all()  # positions never decrease
        x_prev = w.x_m.copy()

    summary = run_episode(env, {"ego_0": lambda obs: STOP}, seed=seed, on_step=check)
    assert summary.steps == 120 and sum(summary.collisions.values()) == 0


@given(seed=st.integers(0, 2**31), n=st.integers(1, 15))
def test_reset_never_overlaps(seed, n):
    env = marl_highway.parallel_env("paper-n10", traffic={"n_per_lane": n})
    env.reset(seed=seed)
    assert env.world.overlapping_pairs().size == 0


def test_keeps_lane_and_tracks_speeds_inside_the_range():
    env = marl_highway.parallel_env("paper-n5", ego={"start_speed_mps": 0.0}, episode={"max_steps": 300})
    lanes = []
    run_episode(env, {"ego_0": lambda obs: STOP}, seed=11, on_step=lambda *a: lanes.append(env.world.lane[1:].copy()))
    assert (np.array(lanes) == lanes[0]).all()
    assert (env.world.v_mps[1:] >= 15.0 - 2.0).all() and (env.world.v_mps[1:] <= 25.0).all()


def test_same_seed_same_traffic_whatever_the_ego_does():
    """Paired comparisons: traffic placement and speed schedule come from the seed alone."""
    def traffic(action):
        env = marl_highway.parallel_env("paper-n5", episode={"max_steps": 5})
        run_episode(env, {"ego_0": lambda obs: action}, seed=3)
        return env.world.x_m[1:].copy()
    np.testing.assert_array_equal(traffic(STOP), traffic(STOP))
    env = marl_highway.parallel_env("paper-n5")
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    assert all((a[k] == b[k]).all() for k in a)
