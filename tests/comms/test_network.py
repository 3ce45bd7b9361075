"""Delivery semantics of beacons, latency and tables, on arrays alone (no env)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from comms import Bernoulli, Channel, ChannelLoad, Network, flight, links_in_range, make_channel
from comms.table import NeighbourTable


def moving(n, dt, steps, seed=0):
    """Positions of n vehicles at constant random speeds, one row per step."""
    rng = np.random.default_rng(seed)
    x0, v = rng.uniform(0, 2000, n), rng.uniform(10, 30, n)
    t = np.arange(steps) * dt
    return t, x0 + v * t[:, None], v


def run(net, t, x, v, on=None):
    n = x.shape[1]
    on = np.ones(n, dtype=bool) if on is None else on
    for k, now in enumerate(t):
        net.step(float(now), x[k], v, np.zeros(n, dtype=np.int64), np.zeros(n), on)
        yield k


def test_links_are_exactly_the_pairs_in_range():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 3000, 300)
    senders = rng.random(300) < 0.7
    s, r, d = links_in_range(x, senders, np.ones(300, dtype=bool), 250.0)
    got = set(zip(s.tolist(), r.tolist()))
    want = {(i, j) for i in range(300) for j in range(300)
            if i != j and senders[i] and abs(x[i] - x[j]) <= 250.0}
    assert got == want
    np.testing.assert_allclose(d, np.abs(x[s] - x[r]))


def test_loss_one_delivers_nothing():
    t, x, v = moving(30, 0.1, 50)
    net = Network(30, make_channel("bernoulli", loss=1.0), 0.1, np.random.default_rng(0))
    for _ in run(net, t, x, v):
        assert net.table.count.sum() == 0
    assert net.metrics.delivered == 0 and net.metrics.sent > 0


def test_range_r_means_no_entry_from_beyond_r_at_send_time():
    t, x, v = moving(60, 0.1, 40)
    net = Network(60, make_channel("unit_disk", range_m=200.0), 0.1, np.random.default_rng(0), max_age_s=0.0)
    for k in run(net, t, x, v):
        tab = net.table
        for r in range(60):
            for s, e in tab.entries(r).items():
                sent_step = int(round(e["t_sent"] / 0.1))
                assert abs(x[sent_step, s] - x[sent_step, r]) <= 200.0


@pytest.mark.parametrize("latency_steps", [1, 3])
def test_latency_ages_and_positions(latency_steps):
    dt = 0.1
    latency = latency_steps * dt
    t, x, v = moving(25, dt, 40)
    net = Network(25, Channel(), dt, np.random.default_rng(0), latency_s=latency)
    for k in run(net, t, x, v):
        for r in range(25):
            for s, e in net.table.entries(r).items():
                age = t[k] - e["t_sent"]
                assert age >= latency - 1e-9
                # what was heard is the sender's true position `age` ago
                assert e["x"] == pytest.approx(x[k - int(round(age / dt)), s])
        if k < latency_steps:
            assert net.table.count.sum() == 0  # nothing has arrived yet


def test_out_of_order_arrivals_keep_the_newest():
    table = NeighbourTable(3)
    ids = np.array([0])
    newer = dict(x_m=np.array([50.0]), v_mps=np.array([1.0]), lane=np.array([0]), a_mps2=np.zeros(1))
    table.deliver(np.array([1]), ids, ids, **newer, t_sent_s=np.array([2.0]))
    older = dict(x_m=np.array([10.0]), v_mps=np.array([9.0]), lane=np.array([1]), a_mps2=np.zeros(1))
    table.deliver(np.array([1]), ids, ids, **older, t_sent_s=np.array([1.0]))
    assert table.entries(1) == {0: {"x": 50.0, "v": 1.0, "lane": 1, "a": 0.0, "t_sent": 2.0, "source": 0}}


def test_jitter_can_reorder_messages_and_the_table_keeps_the_newest():
    dt = 0.1
    t, x, v = moving(10, dt, 80, seed=5)
    net = Network(10, Channel(), dt, np.random.default_rng(2), latency_s=0.1, jitter_s=0.5)
    newest_seen = {}
    for k in run(net, t, x, v):
        for r in range(10):
            for s, e in net.table.entries(r).items():
                assert e["t_sent"] >= newest_seen.get((r, s), -1.0)
                newest_seen[(r, s)] = e["t_sent"]


def test_tables_grow_instead_of_dropping():
    t, x, v = moving(80, 0.1, 2)
    x[:] = np.linspace(0, 100, 80)  # everyone within range of everyone
    net = Network(80, Channel(), 0.1, np.random.default_rng(0))
    list(run(net, t, x, v))
    assert (net.table.count == 79).all() and net.table.capacity >= 79


def test_mean_age_of_information_matches_kaul():
    """Periodic beacons of period T, i.i.d. loss p, latency L: time-average AoI
    L + T (1 + p) / (2 (1 - p)) (Kaul et al. 2011). Sampling the age at steps of dt
    right after deliveries reads dt/2 less than the continuous average."""
    dt, beacon_hz, latency = 0.1, 1.0, 0.2
    for p in (0.0, 0.5):
        t = np.arange(3000) * dt
        x = np.tile([0.0, 10.0], (t.size, 1))
        net = Network(2, make_channel("bernoulli", loss=p), dt, np.random.default_rng(1), latency_s=latency,
                      beacon_hz=beacon_hz, track_metrics=True)
        list(run(net, t, x, np.zeros(2)))
        period = 1.0 / beacon_hz
        expected = latency + period * (1 + p) / (2 * (1 - p)) - dt / 2
        assert net.metrics.summary()["aoi_mean_s"] == pytest.approx(expected, rel=0.06)


@given(seed=st.integers(0, 2**31), model=st.sampled_from(["bernoulli", "log_distance", "winner_b1", "nakagami",
                                                            "gilbert_elliott"]))
def test_same_seed_same_deliveries(seed, model):
    def deliveries():
        t, x, v = moving(20, 0.1, 15, seed=7)
        params = {"bernoulli": {"loss": 0.3}, "gilbert_elliott": {"loss": 0.3, "burst_length": 3.0}}.get(model, {})
        channel = make_channel(model, range_m=600.0, **params)
        net = Network(20, channel, 0.1, np.random.default_rng(seed), beacon_hz=5.0)
        out = []
        for _ in run(net, t, x, v):
            out.append((net.last_links[0].tolist(), net.last_links[1].tolist()))
        return out
    assert deliveries() == deliveries()


def test_bad_network_parameters():
    with pytest.raises(ValueError, match="beacon_hz = 0"):
        Network(3, Channel(), 0.1, np.random.default_rng(0), beacon_hz=0)
    with pytest.raises(ValueError, match="latency_s = -1"):
        Network(3, Channel(), 0.1, np.random.default_rng(0), latency_s=-1)


def test_parallel_and_serial_direct_delivery_write_the_same_tables():
    from comms.window import deliver_in_range, deliver_in_range_parallel, delivery_scratch

    rng = np.random.default_rng(5)
    n = 3000
    x, v, a = rng.uniform(0, 20_000, n), rng.uniform(0, 30, n), rng.normal(size=n)
    lane, on = rng.integers(0, 4, n), rng.random(n) < 0.95
    gone = ~on & (rng.random(n) < 0.5)
    tables = []
    kept = delivery_scratch(n)  # the threaded call's buffers, its road order kept from step to step
    for deliver in (deliver_in_range, lambda *args: deliver_in_range_parallel(*args, kept)):
        t = NeighbourTable(n, capacity=4)
        for step in range(3):  # vehicles move: rows keep unexpired entries of senders now out of range
            while deliver(t.data, t.count, t._cursor, x + 5.0 * v * step, v, lane, a, on, on, 300.0, 0.1 * step,
                          0.15, gone, np.ones(n, bool)) < 0:
                t.grow()
        tables.append(t)
    s, p = tables
    assert s.capacity == p.capacity and (s.count == p.count).all() and s.count.max() > 4
    np.testing.assert_array_equal(s.data, p.data)


@pytest.mark.parametrize("jitter_s", [0.2, 0.0])  # the general queue; the beacon step's
def test_messages_in_the_air_survive_table_growth_unchanged(jitter_s):
    """The in-flight queue delivers the same messages, in the same steps, whether tables
    have room or must grow mid-delivery."""
    rng = np.random.default_rng(2)
    n = 120
    x, v, a = rng.uniform(0, 3000, n), rng.uniform(10, 30, n), rng.normal(size=n)
    lane, on = rng.integers(0, 3, n), np.ones(n, bool)
    runs = []
    for capacity in (1, 256):
        net = Network(n, make_channel("bernoulli", loss=0.3, range_m=400.0), 0.1, np.random.default_rng(9),
                      latency_s=0.25, jitter_s=jitter_s, max_age_s=1.0)
        assert net.every_step_beacons == (jitter_s == 0)
        net.table = NeighbourTable(n, capacity=capacity)
        steps = []
        for k in range(12):
            net.step(0.1 * k, x + v * 0.1 * k, v, lane, a, on)
            s, r, d, lat = net.last_links
            steps.append((s.tolist(), r.tolist(), d.tolist(), lat.tolist(), net.table.count.tolist()))
        runs.append(steps)
    small, big = runs
    assert small == big
    latencies = np.concatenate([np.array(step[3]) for step in big])
    assert latencies.size > 1000 and latencies.min() >= 0.25 - 1e-9 and latencies.max() <= 0.25 + jitter_s + 0.1 + 1e-9


class _Undeclared(Bernoulli):
    """The same i.i.d. loss, declaring no constant reception probability: the network takes its general path."""

    constant_reception = None


@pytest.mark.parametrize("latency_s", [0.0, 0.1, 0.35])
@pytest.mark.parametrize("loss", [0.0, 0.4])
def test_the_beacon_step_is_the_general_path_step_for_step(latency_s, loss):
    """One compiled beacon step (links, draws, queue, tables) gives what links_in_range,
    the channel's draws and the general queue give: the same links, tables and counts,
    vehicles leaving included, and the pre-drawn uniforms continue the same stream."""
    t, x, v = moving(60, 0.1, 40, seed=5)
    lane = np.random.default_rng(1).integers(0, 3, 60)
    runs = []
    for channel in (Bernoulli(250.0, loss), _Undeclared(250.0, loss)):
        net = Network(60, channel, 0.1, np.random.default_rng(4), latency_s=latency_s, max_age_s=0.5)
        # (a loss of 0 without latency is the direct channel's compiled path)
        fast = net.every_step_direct if loss == latency_s == 0 else net.every_step_beacons
        assert fast == (type(channel) is Bernoulli)
        on, out = np.ones(60, bool), []
        for k in range(t.size):
            if k == 20:
                on[:10] = False
                net.forget(np.arange(10))
            net.step(t[k], x[k], v, lane, np.zeros(60), on)
            s, r, d, lat = net.last_links
            links = sorted(zip(s.tolist(), r.tolist(), d.tolist(), lat.tolist()))
            if loss == latency_s == 0:  # the direct path writes rows in road order: compare them as sets
                data = [sorted(map(tuple, net.table.data[i, :c].tolist())) for i, c in enumerate(net.table.count)]
            else:
                links, data = (s.tolist(), r.tolist(), d.tolist(), lat.tolist()), net.table.data.tolist()
            out.append((links, net.table.count.tolist(), data, net.metrics.summary(), s.size))
        runs.append(out)
        entries = net._state[flight.N_STATE + 60:flight.N_STATE + 120]
        assert (entries == -1).all()  # landing leaves its entry scratch as it found it
    fast, general = runs
    assert fast == general and sum(step[-1] for step in fast) > 1000


class _UndeclaredIdeal(Channel):
    """The ideal channel, declaring no constant reception probability (and drawing nothing)."""

    constant_reception = None

    def receive(self, d_m, link_keys, rng):
        return d_m <= self.range_m


def _rows_as_sets(table):
    """Every row's entries in use, ordered by (receiver, sender): rows compared as sets."""
    t = table
    used = np.arange(t.capacity) < t.count[:, None]
    receiver, entries = np.repeat(np.arange(t.n), t.count), t.data[used]
    return entries[np.lexsort((entries[:, 0], receiver))]


@pytest.mark.parametrize("n, loss, beacon_hz, load", [
    (60, 0.3, 4.0, None),  # (a small road with i.i.d. loss every step takes the in-step beacon call)
    (60, 0.0, math.inf, ChannelLoad(airtime_s=2e-3, sense_range_m=400.0, interference=True)),
    (60, 0.3, math.inf, ChannelLoad(airtime_s=2e-3, sense_range_m=400.0, interference=True, dcc=True)),
    (2100, 0.3, math.inf, ChannelLoad(airtime_s=4e-4, sense_range_m=500.0, interference=True)),  # (threads)
    (2100, 0.2, math.inf, None),
])
def test_the_window_path_is_the_general_path_step_for_step(n, loss, beacon_hz, load):
    """Without latency, a constant reception probability goes the window path (plan,
    decide, write: no queue). It draws as the general path does (the channel's uniform per
    link, then one against hidden terminals) and delivers the same links in the same
    order, the same tables (as sets), counts, CBR and DCC levels, vehicles leaving included."""
    steps = 25 if n < 1000 else 3
    t, x, v = moving(n, 0.1, steps, seed=3)
    x = x * (n / 60 if n > 60 else 1.0)  # the same density on a longer road
    lane = np.random.default_rng(1).integers(0, 3, n)
    runs = []
    for declared in (True, False):
        if loss == 0:
            channel = Channel(250.0) if declared else _UndeclaredIdeal(250.0)
        else:
            channel = Bernoulli(250.0, loss) if declared else _Undeclared(250.0, loss)
        net = Network(n, channel, 0.1, np.random.default_rng(4), beacon_hz=beacon_hz, max_age_s=0.5, load=load)
        assert net._window == declared and not net._beacons
        on, out = np.ones(n, bool), []
        for k in range(t.size):
            if k == steps // 2:
                on[:10] = False
                net.forget(np.arange(10))
            net.step(t[k], x[k], v, lane, np.zeros(n), on)
            s, r, d, lat = net.last_links
            out.append(((s, r, d, lat), _rows_as_sets(net.table), net.metrics.summary(), net.cbr.copy(),
                        None if net.dcc is None else net.dcc.level.copy(), net.landed_records()))
        runs.append(out)
    window, general = runs
    np.testing.assert_equal(window, general)  # (nan delivery ratios of steps without links equal too)
    assert 0 < sum(len(step[0][0]) for step in window) < sum(step[2]["sent"] for step in window[-1:])


@given(seed=st.integers(0, 2**31), n=st.integers(0, 30), ties=st.booleans())
def test_the_beacon_steps_road_order_is_a_stable_sort_step_after_step(seed, n, ties):
    """Kept from step to step and sorted in place (or afresh past its budget of moves),
    the road order equals a fresh stable sort of the vehicles on, whoever leaves or comes
    on and however far they move."""
    rng = np.random.default_rng(seed)
    state = flight.new_state(n)
    x = rng.integers(0, 5, n).astype(float) if ties else rng.uniform(0, 100, n)
    on = np.ones(n, bool)
    for _ in range(20):
        x = x + (rng.integers(-3, 4, n) if ties else rng.normal(0, 5 * rng.random(), n))
        if rng.random() < 0.2:  # a shuffled road: too many moves for insertion sort
            x = rng.permutation(x)
        on = on & (rng.random(n) > 0.1) if rng.random() > 0.2 else rng.random(n) > 0.3
        order, m = flight._road_order(state, x, on)
        idx = np.flatnonzero(on)
        assert order[:m].tolist() == idx[np.argsort(x[idx], kind="stable")].tolist()


def test_age_of_information_counts_neighbours_never_heard():
    """Nothing arrives (loss 1): every neighbour's age is the episode's, so the mean over K
    steps at dt is (K - 1) dt / 2, and an out-of-range neighbour is not counted."""
    dt, k = 0.5, 41
    t = np.arange(k) * dt
    x = np.tile([0.0, 10.0, 500.0], (k, 1))
    net = Network(3, make_channel("bernoulli", loss=1.0), dt, np.random.default_rng(0), track_metrics=True,
                  aoi_range_m=100.0)
    list(run(net, t, x, np.zeros(3)))
    assert net.metrics.summary()["aoi_mean_s"] == pytest.approx((k - 1) * dt / 2)
    assert net.metrics.entries == 2 * k  # the pair 0 <-> 1, both ways, every step


def test_age_of_information_rises_with_burst_length():
    """At the same mean loss, longer bursts leave longer silences: AoI must rise with the burst
    length, even though stale entries expire and leave the tables (max_age 2 s)."""
    dt = 0.1
    t = np.arange(4000) * dt
    x = np.tile([0.0, 10.0], (t.size, 1))
    aoi = []
    for burst in (1.0, 5.0, 20.0):
        net = Network(2, make_channel("gilbert_elliott", loss=0.3, burst_length=burst), dt,
                      np.random.default_rng(2), max_age_s=2.0, track_metrics=True)
        list(run(net, t, x, np.zeros(2)))
        aoi.append(net.metrics.summary()["aoi_mean_s"])
    assert aoi[0] < aoi[1] < aoi[2]
