"""Collective perception: beacons carry what their senders' sensors see; tables keep the freshest per object."""

import numpy as np
import pytest

import marl_highway
from comms import Bernoulli, Channel, Network


def test_a_vehicle_without_v2x_becomes_known_through_one_that_senses_it():
    x, v, lane = np.array([0.0, 200.0, 215.0]), np.array([20.0, 21.0, 22.0]), np.array([0, 1, 0])
    seen = {}
    for cpm_range_m in (0.0, 30.0):
        net = Network(3, Channel(), 1.0, np.random.default_rng(0), equipped=np.array([True, True, False]),
                      cpm_range_m=cpm_range_m)
        net.step(1.0, x, v, lane, np.zeros(3), np.ones(3, bool))
        seen[cpm_range_m] = net.table.entries(0)
    assert set(seen[0.0]) == {1} and seen[0.0][1]["source"] == 1  # only what beacons itself is heard
    assert seen[30.0][2] == {"x": 215.0, "v": 22.0, "lane": 1, "a": 0.0, "t_sent": 1.0, "source": 1}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_entry_is_the_freshest_the_receiver_got_by_any_path(seed):
    """Replay each step's delivered beacons by brute force: receiver r learns of j at t from
    j's own beacon, or from the beacon of any k that sensed j (within range) at t. The table
    holds the latest such t per (r, j), j's true state then, and whom it came from (j itself
    when its own beacon arrived in that step)."""
    rng = np.random.default_rng(seed)
    n, dt, sense = 30, 0.1, 40.0
    equipped = rng.random(n) < 0.6
    net = Network(n, Bernoulli(range_m=150.0, loss=0.4), dt, np.random.default_rng(seed + 10), equipped=equipped,
                  max_age_s=1e9, beacon_hz=5.0, cpm_range_m=sense)
    x = rng.uniform(0, 600, n)
    v = rng.uniform(10, 30, n)
    lane, on = rng.integers(0, 2, n), np.ones(n, bool)
    latest = {}  # (r, j) -> (t, x, source)
    for k in range(60):
        t = (k + 1) * dt
        x = x + v * dt
        net.step(t, x, v, lane, np.zeros(n), on)
        s, r, _, _ = net.last_links
        for sender, receiver in zip(s.tolist(), r.tolist()):  # first the beacons themselves...
            latest[receiver, sender] = (t, x[sender], sender)
        for sender, receiver in zip(s.tolist(), r.tolist()):  # ...then what they carried
            for j in np.flatnonzero(np.abs(x - x[sender]) <= sense).tolist():
                if j not in (sender, receiver) and latest.get((receiver, j), (-1,))[0] < t:
                    latest[receiver, j] = (t, x[j], sender)
    for r in range(n):
        got = {j: (e["t_sent"], e["x"], e["source"]) for j, e in net.table.entries(r).items()}
        want = {j: val for (rr, j), val in latest.items() if rr == r}
        assert got.keys() == want.keys()
        for j in got:
            assert got[j][0] == pytest.approx(want[j][0]) and got[j][1] == pytest.approx(want[j][1])
            assert got[j][2] == want[j][2]
    assert net.cpm_objects > 0 and any(e["source"] != j for r in range(n) for j, e in net.table.entries(r).items())


def test_the_env_shows_each_entrys_source_and_the_ego_observes_what_others_sensed():
    far = {f"veh_{k}": {"x": 5000.0 + 50 * k} for k in range(10)}
    state = {**far, "ego_0": {"x": 100.0, "lane": 1}, "veh_0": {"x": 160.0, "lane": 1},
             "veh_5": {"x": 150.0, "lane": 2}}
    comms = {"model": "ideal", "sensor_range_m": 20.0, "penetration": 0.5, "range_m": 300.0}
    for cpm in (False, True):
        env = marl_highway.parallel_env("paper-n5", comms={**comms, "cpm": cpm})
        for seed in range(200):  # a draw in which veh_5 has V2X and veh_0 has not
            env.reset(seed=seed, options={"initial_state": state})
            if env.equipped[env.agent_index["veh_5"]] and not env.equipped[env.agent_index["veh_0"]]:
                break
        keep_lanes = {a: 5 if a == "veh_5" else 2 for a in env.agents}  # Table I: maintain, in lane 2 or 1
        obs, *_ = env.step(keep_lanes)
        table = env.neighbour_table("ego_0")
        assert table["veh_5"]["source"] == "veh_5" and table["veh_5"]["age"] == 0.0
        gap_m = env.world.x_m[env.agent_index["veh_0"]] - env.world.x_m[0]
        assert 20.0 < gap_m < 100.0  # beyond the ego's sensors, within x_max
        if cpm:  # veh_0 is silent, but veh_5 saw it
            assert table["veh_0"]["source"] == "veh_5" and table["veh_0"]["x"] == env.world.x_m[1]
            assert obs["ego_0"][0] == min(10, np.floor(gap_m * 10 / 100 + 0.5))  # eq. (4)
            assert env.comm_stats()["cpm_objects"] > 0
        else:
            assert "veh_0" not in table and obs["ego_0"][0] == 10  # nobody in lane 1 ahead
            assert "cpm_objects" not in env.comm_stats()


@pytest.mark.parametrize("comms, message", [
    ({"model": "ideal", "cpm": True}, r"comms\.cpm = True: collective perception shares what the sensors see"),
    ({"model": "ideal", "cpm": True, "sensor_range_m": 30.0, "latency_s": 0.5},
     r"comms\.cpm = True: perceived objects travel with beacons that land in the step they are sent"),
    ({"model": "ground_truth", "cpm": True, "sensor_range_m": 30.0}, r"comms\.cpm = True: comms\.model = "
                                                                      r"'ground_truth' sends nothing"),
])
def test_bad_cpm_config_is_named(comms, message):
    with pytest.raises(ValueError, match=message):
        marl_highway.parallel_env("paper-n5", comms=comms)
