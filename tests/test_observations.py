"""Closed-form checks of eq. (1), (4), (5) on hand-placed vehicles."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import marl_highway
import scenarios
from marl_highway.observations.slots import COUNT_MAX_VEHICLES, _road_slots, _search, _truth_slots
from marl_highway.world import World

# paper-n5: N_D = 10, N_V = 5, x_max = 100 m, traffic v_max 25 m/s, ego v_max 30 m/s
FAR = {f"veh_{k}": {"x": 5000.0 + 50 * k} for k in range(10)}


def place(state, **overrides):
    env = marl_highway.parallel_env("paper-n5", **overrides)
    obs, _ = env.reset(seed=0, options={"initial_state": {**FAR, **state}})
    return obs


def paper_round(x):
    return math.floor(x + 0.5)


def test_eq1_eq4_eq5_for_all_four_slots():
    obs = place({
        "ego_0": {"x": 200.0, "v": 20.0, "lane": 1},
        "veh_0": {"x": 236.0, "v": 12.0, "lane": 1},   # lane 1 front: dx 36, dv 8
        "veh_1": {"x": 187.0, "v": 24.0, "lane": 1},   # lane 1 rear:  dx 13, dv 4
        "veh_5": {"x": 255.0, "v": 25.0, "lane": 2},   # lane 2 front: dx 55, dv 5
        "veh_6": {"x": 110.0, "v": 15.0, "lane": 2},   # lane 2 rear:  dx 90, dv 5
    })
    d = [paper_round(dx * 10 / 100) for dx in (36, 13, 55, 90)]
    v = [paper_round(dv * 5 / 25) for dv in (8, 4, 5, 5)]
    assert obs["ego_0"].tolist() == d + v == [4, 1, 6, 9, 2, 1, 1, 1]


def test_eq5_uses_the_slot_vehicles_own_v_max():
    # the ego as somebody's slot vehicle: dv divided by the ego's v_max, 30 m/s
    obs = place({"ego_0": {"x": 300.0, "v": 30.0, "lane": 1}, "veh_0": {"x": 280.0, "v": 12.0, "lane": 1}})
    assert obs["veh_0"][0] == 2 and obs["veh_0"][4] == paper_round(18 * 5 / 30) == 3


def test_rounding_is_half_away_from_zero_and_capped():
    obs = place({"ego_0": {"x": 100.0, "v": 0.0, "lane": 1}, "veh_0": {"x": 125.0, "v": 25.0, "lane": 1}})
    assert obs["ego_0"][0] == 3  # 2.5 rounds up (numpy's round would give 2)
    assert obs["ego_0"][4] == 5  # dv 25 / 25 * 5


def test_empty_and_out_of_range_slots():
    obs = place({"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_0": {"x": 201.0, "v": 10.0, "lane": 1}})
    # nobody within x_max = 100 m: every slot reads (N_D, 0)
    assert obs["ego_0"].tolist() == [10, 10, 10, 10, 0, 0, 0, 0]


def test_level_vehicle_in_other_lane_counts_as_front():
    obs = place({"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_5": {"x": 100.0, "v": 20.0, "lane": 2}})
    assert obs["ego_0"][2] == 0 and obs["ego_0"][3] == 10


def test_signed_relative_speed():
    obs = place({"ego_0": {"x": 100.0, "v": 20.0, "lane": 1}, "veh_0": {"x": 120.0, "v": 10.0, "lane": 1},
                 "veh_1": {"x": 90.0, "v": 25.0, "lane": 1}}, observation={"relative_speed": "signed"})
    # V in -5..5 shifted by +5; slower front -> 5 - 2 = 3, faster rear -> 5 + 1 = 6, empty -> 5
    assert obs["ego_0"][4:].tolist() == [3, 6, 5, 5]


def test_kinematic_observation():
    obs = place({"ego_0": {"x": 100.0, "v": 20.0, "lane": 2}, "veh_5": {"x": 130.0, "v": 18.0, "lane": 2}},
                observation={"kind": "kinematic"})
    o = obs["ego_0"]
    assert o.dtype == np.float32 and o.shape == (14,)
    np.testing.assert_allclose(o[6:9], [30.0, -2.0, 1.0])   # lane 2 front
    np.testing.assert_allclose(o[[2, 5, 11]], 0.0)          # empty slots
    assert o[12] == pytest.approx(20.0) and o[13] == 2.0


def test_the_normalised_kinematic_observation_is_the_raw_one_over_its_bounds():
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    raw, norm = (marl_highway.parallel_env("paper-n5", observation={"kind": "kinematic", "normalised": n})
                 for n in (False, True))
    a, b = raw.reset(seed=4)[0], norm.reset(seed=4)[0]
    hi = raw.observation_space("ego_0").high
    for agent in a:
        np.testing.assert_allclose(b[agent], a[agent] / hi, rtol=1e-6)
        assert norm.observation_space(agent).contains(b[agent]) and np.abs(b[agent]).max() <= 1.0
    check_env(gymnasium.make("marl_highway/paper-n5-v0", observation={"kind": "kinematic", "normalised": True},
                             render_mode="rgb_array").unwrapped)
    with pytest.raises(ValueError, match="observation.normalised = True: applies to observation.kind"):
        marl_highway.parallel_env("paper-n5", observation={"normalised": True})


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 2 * COUNT_MAX_VEHICLES), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_the_walk_along_the_road_finds_the_searches_slots(n, lanes, seed):
    """``_road_slots`` (one walk, every observer) against ``_truth_slots`` (a search per
    observer and lane: counted on short roads, binary on longer ones), to the bit: ties of
    position within and across lanes, vehicles off the road, any subset of observers in
    any order."""
    rng = np.random.default_rng(seed)
    sc = scenarios.load("paper-n5").with_overrides(**{"road.lanes": lanes})
    x = rng.integers(0, 8, n).astype(float) * 5.0  # few positions: many ties
    lane = rng.integers(-1, lanes, n)  # -1: off the road
    w = World(sc, x, rng.random(n) * 20, lane, np.full(n, 5.0), np.full(n, 30.0), np.ones(n), np.arange(n) == 0)
    observers = rng.permutation(n)[:rng.integers(0, n + 1)]
    slots = 2 * lanes
    want = [np.full((observers.size, slots), 7.0) for _ in range(3)]
    got = [np.full((observers.size, slots), 7.0) for _ in range(3)]
    _truth_slots(w.sorted, w.x_m[observers], w.lane[observers], *want)
    _road_slots(w.sorted, w.order, observers, np.empty(n, np.int64), *got)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2 * COUNT_MAX_VEHICLES), st.integers(0, 2**32 - 1))
def test_a_search_finds_what_numpys_finds(n, seed):
    """``_search`` (counted up to COUNT_MAX_VEHICLES, binary beyond) gives
    ``np.searchsorted``'s index for keys below, among (ties too), between and above the
    road coordinates, with vehicles off the road (-inf) and the sentinel (+inf)."""
    rng = np.random.default_rng(seed)
    u = np.sort(np.where(rng.random(n) < 0.1, -np.inf, rng.integers(0, 6, n) * 1e9 + rng.integers(0, 10, n)))
    sorted_u = np.append(u, np.inf)
    for key in [-np.inf, -1.0, *u[np.isfinite(u)], *(u[np.isfinite(u)] + 0.5), 6e9, np.inf]:
        assert _search(sorted_u, key) == np.searchsorted(sorted_u, key), key
