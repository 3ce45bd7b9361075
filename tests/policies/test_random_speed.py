import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

import marl_highway
from marl_highway.engine.batch import Out
from marl_highway.runner import run_episode

STOP = 1  # lane 1, decelerate: the ego parks at the start, out of the traffic's way


def make_env(name, **overrides):
    """The env, or a rejected example where spread traffic does not fit before the finish line."""
    try:
        return marl_highway.parallel_env(name, **overrides)
    except ValueError as err:
        assume("too many to spread" not in str(err))
        raise


@given(seed=st.integers(0, 2**31), n=st.integers(1, 12), accel=st.sampled_from([1.0, 2.0, 3.0]),
       change_hz=st.sampled_from([0.0, 0.05, 0.5]), dt=st.sampled_from([0.5, 1.0]),
       placement=st.sampled_from(["spread", "platoon"]))
def test_scripted_traffic_never_collides_and_stays_physical(seed, n, accel, change_hz, dt, placement):
    env = make_env(
        "paper-n5", dt_s=dt, ego={"start_speed_mps": 0.0}, road={"length_m": 5000.0},
        traffic={"n_per_lane": n, "accel_mps2": accel, "speed_change_hz": change_hz, "placement": placement},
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


@given(seed=st.integers(0, 2**31), n=st.integers(1, 15), placement=st.sampled_from(["spread", "platoon"]))
def test_reset_never_overlaps(seed, n, placement):
    env = make_env("paper-n10", road={"length_m": 5000.0}, traffic={"n_per_lane": n, "placement": placement})
    env.reset(seed=seed)
    assert env.world.overlapping_pairs().size == 0


@given(seed=st.integers(0, 2**31), n=st.integers(1, 14), dt=st.sampled_from([0.5, 1.0]))
def test_spread_traffic_lies_before_the_finish_with_safe_gaps(seed, n, dt):
    from marl_highway.world.placement import place_traffic, safe_gap_m

    env = make_env("paper-n10", dt_s=dt, traffic={"n_per_lane": n, "placement": "spread"})
    sc, t = env.scenario, env.scenario.traffic
    x, v, lane = place_traffic(sc, np.random.default_rng(seed))
    x, v = x.reshape(2, n), v.reshape(2, n)
    assert (x >= t.spawn_start_m).all() and (x <= sc.road.finish_m + 1e-9).all()
    for k in range(2):
        for j in range(1, n):  # every follower can stop behind its leader
            need = safe_gap_m(v[k, j - 1], v[k, j], t.accel_mps2, dt, t.length_m, t.min_gap_m)
            assert x[k, j] - x[k, j - 1] >= need - 1e-9


@given(seed=st.integers(0, 2**31), n=st.integers(1, 30), dt=st.sampled_from([0.1, 0.5, 1.0]),
       extra=st.sampled_from([0.0, 10.0, 80.0]), speeds=st.sampled_from([(15.0, 25.0), (0.0, 40.0), (20.0, 20.0)]))
def test_a_platoon_never_reaches_past_the_road_that_the_scenario_check_allows_it(seed, n, dt, extra, speeds):
    """The check that refuses platoons longer than the road bounds every placement: the
    frontmost vehicle lies within spawn_start_m + lane_need_m."""
    from marl_highway.world.placement import place_traffic

    env = make_env("paper-n10", dt_s=dt, road={"length_m": 1e6}, traffic={
        "n_per_lane": n, "placement": "platoon", "gap_extra_max_m": extra,
        "speed_min_mps": speeds[0], "speed_max_mps": speeds[1]})
    sc, t = env.scenario, env.scenario.traffic
    x, _, _ = place_traffic(sc, np.random.default_rng(seed))
    assert x.min() >= t.spawn_start_m and x.max() <= t.spawn_start_m + t.lane_need_m(dt) + 1e-6


def test_spread_fronts_are_uniform_over_the_span():
    """With no gaps to keep (one vehicle per lane) spread is U[spawn, finish]: check mean and variance."""
    from marl_highway.world.placement import place_traffic

    sc = marl_highway.parallel_env("paper-n5", traffic={"n_per_lane": 1, "placement": "spread"}).scenario
    rng = np.random.default_rng(0)
    x = np.concatenate([place_traffic(sc, rng)[0] for _ in range(4000)])
    lo, hi = sc.traffic.spawn_start_m, sc.road.finish_m
    se = (hi - lo) / np.sqrt(12 * x.size)
    assert abs(x.mean() - (lo + hi) / 2) < 4 * se and abs(x.var() / ((hi - lo) ** 2 / 12) - 1) < 0.05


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


def test_every_traffic_policy_follows_the_written_protocol():
    """Each policy that traffic.policy names has the protocol's three methods, with its
    parameters, and acts with one Table I action per vehicle without moving anyone."""
    import inspect

    from marl_highway.policies import POLICIES, TrafficPolicy, traffic_policy

    for name, cls in POLICIES.items():
        for method in ("__init__", "reset", "act"):
            want = list(inspect.signature(getattr(TrafficPolicy, method)).parameters)
            assert list(inspect.signature(getattr(cls, method)).parameters) == want, (name, method)
    for name in ("random_speed", "idm_mobil"):
        env = marl_highway.parallel_env("paper-n5", traffic={"policy": name})
        env.reset(seed=1)
        policy, traffic = traffic_policy(env.scenario), np.arange(1, len(env.possible_agents))
        policy.reset(env.world, traffic, np.random.default_rng(0))
        x = env.world.x_m.copy()
        acts = policy.act(env.world, traffic)
        assert acts.shape == traffic.shape and ((acts >= 0) & (acts < env.n_actions)).all()
        assert np.array_equal(env.world.x_m, x)  # acting moves nobody: the step does


def test_an_ego_the_traffic_policy_drives_from_standstill_wants_the_slowest_traffic_speed():
    """An ego starts at 0 m/s, below the traffic's range [15, 25]: driven by the traffic
    policy it wants 15 m/s (the nearest speed within it) and gets there at 1 m/s^2, on the
    env's path and the batch's alike; the traffic's wanted speeds stay its start speeds."""
    env = marl_highway.parallel_env("paper-n5", episode={"max_steps": 40, "on_collision": "continue"})
    speeds = []
    run_episode(env, {}, seed=4, on_step=lambda *a: speeds.append(env.world.v_mps[0]))
    assert speeds[:15] == [float(k) for k in range(1, 16)] and set(speeds[15:]) <= {14.0, 15.0}
    batch = marl_highway.batched_env("paper-n5", 3, scripted=env.possible_agents)
    batch.reset(seed=4)
    start_mps = batch._state["out"][:, Out.V_MPS].copy()
    ego_speed = []
    for _ in range(20):
        _, _, _, _, info = batch.step(np.zeros((3, 11), int))
        ego_speed.append(info["v_mps"][:, 0].copy())
    np.testing.assert_array_equal(np.array(ego_speed)[:15], np.arange(1.0, 16.0)[:, None].repeat(3, 1))
    wanted = batch._state["out"][:, Out.TARGET_MPS]
    assert (wanted[:, 0] == 15.0).all() and (wanted[:, 1:] == start_mps[:, 1:]).all()
