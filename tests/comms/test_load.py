"""Channel load against its formulas: the busy ratio and the hidden terminals against brute
force, packet survival against (1 - 2T/dt)^H, reactive DCC's levels and intervals."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import marl_highway
import scenarios
from comms import Channel, ChannelLoad, Network, ReactiveDcc
from comms.load import DCC_INTERVALS_S, airtime_s, busy_ratio, hidden_terminals, survival

positions = st.lists(st.floats(0, 2000, allow_nan=False), min_size=2, max_size=40)


def test_airtime_of_a_cam_at_6_mbits():
    assert airtime_s(300, 6.0, 40.0) == pytest.approx(40e-6 + 2400 / 6e6)  # 440 us


def test_busy_ratio_of_evenly_spaced_senders_in_closed_form():
    x = np.arange(100) * 10.0  # every 10 m; 55 m of sensing: 5 senders each side inside the road
    cbr = busy_ratio(x, np.ones(100, bool), 55.0, 1e-3, 0.1)
    assert cbr[50] == pytest.approx(10 * 1e-3 / 0.1) and cbr[0] == pytest.approx(5 * 1e-3 / 0.1)
    assert busy_ratio(x, np.ones(100, bool), 1e9, 1.0, 0.1).max() == 1.0  # capped: the channel is full


@given(x=positions, seed=st.integers(0, 2**31), sense=st.floats(1, 500))
def test_busy_ratio_and_hidden_terminals_equal_brute_force(x, seed, sense):
    x = np.array(x)
    rng = np.random.default_rng(seed)
    sending = rng.random(x.size) < 0.6
    near = np.abs(x[:, None] - x[None, :]) <= sense
    want = (near & sending[None, :] & ~np.eye(x.size, dtype=bool)).sum(axis=1) * 0.002 / 0.5
    assert np.allclose(busy_ratio(x, sending, sense, 0.002, 0.5), np.minimum(want, 1.0))
    s, r = rng.integers(0, x.size, 30), rng.integers(0, x.size, 30)
    hidden = [int(np.sum(sending & near[b] & ~near[a])) for a, b in zip(s, r)]
    assert hidden_terminals(x, sending, s, r, sense).tolist() == hidden


def test_packets_survive_hidden_terminals_with_the_aloha_probability():
    """s at 0 m, r at 90 m, h at 180 m, sensing 100 m: s and h are hidden from each other
    at r. T = 0.1 s in 1 s steps: a packet to r survives with 1 - 2T/dt = 0.8; r's to s
    has no hidden terminal."""
    x, steps = np.array([0.0, 90.0, 180.0]), 20_000
    load = ChannelLoad(airtime_s=0.1, sense_range_m=100.0, interference=True)
    net = Network(3, Channel(range_m=150.0), 1.0, np.random.default_rng(7), load=load)
    got = np.zeros((3, 3))
    on, zero = np.ones(3, bool), np.zeros(3)
    for k in range(steps):
        net.step(float(k), x, zero, np.zeros(3, np.int64), zero, on)
        s, r, _, _ = net.last_links
        np.add.at(got, (s, r), 1)
    assert survival(np.array([1]), 0.1, 1.0)[0] == pytest.approx(0.8)
    sd = 4 * np.sqrt(0.8 * 0.2 / steps)
    assert abs(got[0, 1] / steps - 0.8) < sd and abs(got[2, 1] / steps - 0.8) < sd
    assert got[1, 0] == got[1, 2] == steps  # nobody hidden from r's receivers
    assert net.load_summary(on)["cbr_last_max"] == pytest.approx(2 * 0.1)  # r senses both others


def test_reactive_dcc_rises_after_1_s_and_falls_after_5_s_of_the_standard_thresholds():
    dcc = ReactiveDcc(3, 0.1)
    cbr = np.array([0.10, 0.30, 0.70])  # relaxed, active 2 (0.27 <= 0.30 < 0.35), restrictive
    for k in range(10):
        intervals = dcc.update(cbr)
        assert (intervals == DCC_INTERVALS_S[0]).all() or k == 9  # 1 s of samples before any rise
    assert intervals.tolist() == [0.06, 0.18, 0.46] and dcc.level.tolist() == [0, 2, 6]
    for k in range(50):  # the load vanishes: 5 s at the old levels, then all relaxed
        intervals = dcc.update(np.zeros(3))
        assert intervals.tolist() == ([0.06, 0.18, 0.46] if k < 49 else [0.06] * 3)
    assert dcc.shares(np.ones(3, bool))["dcc_relaxed_share"] == 1.0


def test_dcc_sets_the_beacon_rate_and_comm_stats_report_the_load():
    """A channel kept full (1500-byte packets at 3 Mbit/s, everyone in sensing range): every
    vehicle goes restrictive and beacons every 0.46 s on average, whatever its 10 Hz setting."""
    env = marl_highway.parallel_env("scale-100", comms={"channel_load": True, "dcc": "reactive",
                                                        "packet_bytes": 1500, "data_rate_mbps": 3.0})
    _, infos = env.reset(seed=0)

    def keep_lanes(steps):  # everyone holds speed in its lane: nobody leaves the road
        nonlocal infos
        for _ in range(steps):
            *_, infos = env.step({a: 3 * (infos[a]["lane"] - 1) + 2 for a in env.agents})
    keep_lanes(30)
    before = env.comm_stats()["beacons"]
    keep_lanes(92)  # 9.2 s: 20 intervals of 0.46 s
    stats = env.comm_stats()
    # (Everyone senses everyone, so all switch together and then beacon in the same steps:
    # a step's CBR is 0 or full, and the 5 s maximum holds them restrictive.)
    assert stats["dcc_restrictive_share"] == 1.0 and 0 < stats["cbr_mean"] < 1
    # The mean level over the steps: restrictive (6) for all but the first seconds' climb.
    assert 4.0 < stats["dcc_level_mean"] < 6.0
    assert (stats["beacons"] - before) / len(env.possible_agents) == pytest.approx(9.2 / 0.46, rel=0.06)


def test_load_options_are_checked_together():
    with pytest.raises(ValueError, match="comms.channel_load = False: interference and dcc act on"):
        scenarios.load("paper-n5", **{"comms.dcc": "reactive"})
    with pytest.raises(ValueError, match="'ground_truth' sends nothing"):
        scenarios.load("paper-n5", **{"comms.model": "ground_truth", "comms.channel_load": True})
    env = marl_highway.parallel_env("paper-n5", comms={"channel_load": True})
    env.reset(seed=0)
    assert env.comm_stats()["beacons"] == 11 and env.comm_stats()["cbr_mean"] > 0  # at reset, one each


def test_training_rows_carry_the_channel_busy_ratio():
    from marl_highway.experiments.train import EPISODE_COLUMNS, RunSpec, run

    rows = run(RunSpec("x", "sarsa", "paper-n5", overrides={"comms.channel_load": True}, episodes=2))["episodes"]
    at = EPISODE_COLUMNS.index("cbr_mean")
    # 10 others in a step of 1 s, 440 us each, while all are on the road: at most 0.44 %.
    assert all(0 < r[at] <= 10 * airtime_s(300, 6.0, 40.0) for r in rows)
    plain = run(RunSpec("x", "sarsa", "paper-n5", episodes=2))["episodes"]
    assert all(r[at] is None for r in plain)


def test_the_load_aware_curve_is_the_radio_times_the_hidden_terminals_survival():
    from comms import Bernoulli, ChannelLoad
    from comms.load import loaded_reception

    load = ChannelLoad(airtime_s=0.001, sense_range_m=100.0, interference=True)
    d = np.array([0.0, 50.0, 200.0, 400.0])
    # rho = 0.1 senders/m: H = 0.1 min(d, 200) = 0, 5, 20, 20; each overlaps with 2T/dt = 0.02
    want = 0.7 * 0.98 ** np.array([0.0, 5.0, 20.0, 20.0])
    np.testing.assert_allclose(loaded_reception(Bernoulli(loss=0.3), load, 0.1, 0.1, d), want)


def test_training_rows_carry_the_dcc_level():
    from marl_highway.experiments.train import RunSpec, run

    dcc = {"comms.channel_load": True, "comms.dcc": "reactive"}
    rows = run(RunSpec("x", "sarsa", "paper-n5", overrides=dcc, episodes=2))["episodes"]
    assert all(r.dcc_level_mean == 0.0 for r in rows)  # paper-n5's load (0.4 % at most) stays relaxed
    assert all(r.dcc_level_mean is None for r in run(RunSpec("x", "sarsa", "paper-n5", episodes=2))["episodes"])
