"""The V2V network: beacons, channel draws, latency, and every receiver's neighbour table.

Arrays in (positions, speeds, lanes, accelerations, who is on the road, the time),
tables and counters out. All randomness comes from the one Generator passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from .channel import Channel
from .links import links_in_range
from .metrics import Metrics
from .table import A as A_TABLE
from .table import LANE as LANE_TABLE
from .table import T_SENT as T_SENT_TABLE
from .table import V as V_TABLE
from .table import X as X_TABLE
from .table import NeighbourTable, _expire, _slot

EPS_S = 1e-9  # float slack when comparing times that are sums of steps


class Network:
    """Beacons every ``1 / beacon_hz`` s with a random phase per vehicle (at most one per
    step, so ``beacon_hz = inf`` means every step); each is received by each vehicle in
    range with the channel's probability, after ``latency_s`` plus U(0, ``jitter_s``).
    Table entries older than ``max_age_s`` expire; a message never overwrites a newer
    entry. ``rng`` is a Generator, or a function that makes one, called on the first draw
    (a deterministic channel without jitter or beacon phases never draws)."""

    def __init__(self, n_vehicles: int, channel, dt_s: float,
                 rng: np.random.Generator | Callable[[], np.random.Generator], *,
                 latency_s: float = 0.0, jitter_s: float = 0.0, beacon_hz: float = math.inf,
                 max_age_s: float = math.inf, track_metrics: bool = False):
        if latency_s < 0 or jitter_s < 0:
            raise ValueError(f"latency_s = {latency_s!r}, jitter_s = {jitter_s!r}: must be >= 0")
        if not beacon_hz > 0:
            raise ValueError(f"beacon_hz = {beacon_hz!r}: must be > 0")
        self.n, self.channel, self.dt_s = n_vehicles, channel, dt_s
        self._make_rng, self._rng = rng, rng if isinstance(rng, np.random.Generator) else None
        self.latency_s, self.jitter_s, self.max_age_s = latency_s, jitter_s, max_age_s
        self.period_s = max(1.0 / beacon_hz, dt_s)
        self.next_send_s = self.rng.uniform(0.0, self.period_s, n_vehicles) if self.period_s > dt_s \
            else np.zeros(n_vehicles)
        self.table = NeighbourTable(n_vehicles)
        self.metrics = Metrics(track=track_metrics)
        self._flight = np.zeros((64, N_FIELDS))  # messages in the air, in the order sent
        self._landed = np.zeros((64, N_FIELDS))  # what arrived in the last step
        self._in_flight = 0
        self._gone = np.zeros(n_vehicles, dtype=bool)
        # The deterministic channel with no latency writes tables straight from the state.
        self._direct = type(channel) is Channel and latency_s == 0 and jitter_s == 0 and not track_metrics
        self._last = None  # the last step's links, or a function that works them out

    @property
    def rng(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = self._make_rng()
        return self._rng

    @property
    def last_links(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(sender, receiver, distance [m], latency [s]) of the messages delivered in the last step."""
        if self._last is None:
            return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        if callable(self._last):  # worked out only when asked, from what the step left
            self._last = self._last()
        return self._last

    def _links_heard(self, x_m, senders, on) -> tuple[np.ndarray, ...]:
        """A direct step's links: everyone in range heard every sender, at once."""
        s, r, d = links_in_range(x_m, senders, on, self.channel.range_m)
        return s, r, d, np.zeros(s.size)

    @property
    def every_step_direct(self) -> bool:
        """Deterministic channel, no latency, every vehicle beaconing every step, no metrics:
        then a step is one call of ``comms.table.deliver_in_range`` (senders = on the road,
        not forgotten), which a caller's compiled code may make itself, then ``record_direct``."""
        return self._direct and self.period_s <= self.dt_s

    @property
    def direct_arrays(self) -> tuple[np.ndarray, ...]:
        """(table data, count, cursor, forgotten): the arrays a fused ``deliver_in_range`` call takes."""
        t = self.table
        return t.data, t.count, t._cursor, self._gone

    def record_direct(self, links: int, x_m: np.ndarray, on_road) -> None:
        """Book a step delivered by the caller (see ``every_step_direct``): ``links`` written,
        ``x_m`` the positions it used and ``on_road()`` who was on the road, evaluated only
        if ``last_links`` is asked for before the next step."""
        self.metrics.sent += links
        self.metrics.delivered += links

        def heard():
            on = on_road() & ~self._gone
            return self._links_heard(x_m, on, on)
        self._last = heard

    def _send(self, sender, receiver, distance_m, ok, jitter_s, x_m, v_mps, lane, a_mps2, now_s) -> None:
        """Put the received messages in the air, hand every receiver what has arrived,
        oldest first, then expire old entries."""
        n = self._in_flight
        if n + sender.size > self._flight.shape[0]:
            size = max(n + sender.size, 2 * self._flight.shape[0])
            grown, self._landed = np.zeros((size, N_FIELDS)), np.zeros((size, N_FIELDS))
            grown[:n] = self._flight[:n]
            self._flight = grown
        t = self.table
        while True:
            left, arrived = _fly(self._flight, n, sender, receiver, distance_m, ok, self.latency_s, jitter_s,
                                 x_m, v_mps, lane, a_mps2, now_s, now_s + EPS_S, self.max_age_s, self._gone, t.data,
                                 t.count, t._cursor, self._landed)
            if left >= 0:
                break
            # A row filled: the new messages are in the air already (``arrived`` of them
            # now); grow the table and deliver again, adding nothing.
            t.grow()
            n, sender = arrived, sender[:0]
        self._in_flight = left
        landed = self._landed[:arrived]
        self._last = lambda: (landed[:, SENDER].astype(np.int64), landed[:, RECEIVER].astype(np.int64),
                              landed[:, DISTANCE].copy(), now_s - landed[:, T_SENT])

    def forget(self, vehicles: np.ndarray) -> None:
        """Vehicles that left the road: they fall silent and others drop what they heard of them."""
        self._gone[vehicles] = True

    def step(self, now_s: float, x_m, v_mps, lane, a_mps2, on_road) -> None:
        """Send the beacons due at ``now_s``, deliver what has arrived, expire old entries."""
        on = on_road & ~self._gone
        if self.period_s > self.dt_s:
            senders = on & (self.next_send_s <= now_s + EPS_S)
            self.next_send_s[senders] += self.period_s
        else:
            senders = on  # a beacon every step
        if self._direct:
            links = self.table.deliver_in_range(x_m, v_mps, lane, a_mps2, senders, on, self.channel.range_m, now_s,
                                                self.max_age_s, self._gone)
            # References, not copies: the state changes only in the caller's next step,
            # which calls this again first.
            self._last = lambda: self._links_heard(x_m, senders, on)
            self.metrics.sent += links
            self.metrics.delivered += links
            return
        s, r, d = links_in_range(x_m, senders, on, self.channel.range_m)
        ok = self.channel.receive(d, s * self.n + r, self.rng)
        if self.latency_s == 0 and self.jitter_s == 0:
            # Nothing is ever in flight: tables read the senders' state directly.
            s_ok, r_ok, d_ok = s[ok], r[ok], d[ok]
            self.table.deliver(r_ok, s_ok, s_ok, x_m, v_mps, lane, a_mps2, np.full(self.n, now_s))
            self._last = (s_ok, r_ok, d_ok, np.zeros(s_ok.size))
            self.table.expire(now_s, self.max_age_s, self._gone)
        else:
            # One delay per message received: latency plus U(0, jitter), drawn in link order.
            jitter = self.rng.uniform(0.0, self.jitter_s, np.count_nonzero(ok)) if self.jitter_s else _NO_JITTER
            self._send(s, r, d, ok, jitter, x_m, v_mps, lane, a_mps2, now_s)
        self.metrics.record(d, ok, self.table, now_s, x_m, on)


# Fields of a message in the air (one row of the in-flight queue).
SENDER, RECEIVER, X, V, LANE, A, T_SENT, T_ARRIVE, DISTANCE = range(9)
N_FIELDS = 9
_NO_JITTER = np.zeros(0)


@njit(cache=True)
def _fly(flight, n, sender, receiver, distance, ok, latency, jitter, x, v, lane, a, now, due_s, max_age, gone, data,
         count, cursor, landed):
    """Append the received links (``ok``) behind the ``n`` messages in the air (there is
    room), arriving ``latency`` plus their ``jitter`` after ``now`` (one jitter per received
    link, or none);
    deliver those due by ``due_s`` in the order sent (into ``landed`` too), keep the rest
    in order at the front of ``flight``, and expire old table entries. Returns (in the
    air, arrived); or (-1, in the air) if a table row filled, with the new messages
    appended and some perhaps delivered: grow the table and call again with no new
    messages (a message never overwrites an equally new entry: none lands twice)."""
    total = n
    for m in range(sender.size):
        if not ok[m]:
            continue
        i = sender[m]
        flight[total, SENDER], flight[total, RECEIVER], flight[total, DISTANCE] = i, receiver[m], distance[m]
        flight[total, X], flight[total, V], flight[total, LANE], flight[total, A] = x[i], v[i], lane[i], a[i]
        flight[total, T_SENT] = now
        flight[total, T_ARRIVE] = now + (latency + (jitter[total - n] if jitter.size else 0.0))
        total += 1
    for q in range(total):  # deliver first: the queue is only rearranged once all are in
        if flight[q, T_ARRIVE] <= due_s:
            r = int(flight[q, RECEIVER])
            e = _slot(data, count, cursor, r, int(flight[q, SENDER]))
            if e < 0:
                return -1, total
            if flight[q, T_SENT] > data[r, e, T_SENT_TABLE]:  # never overwrite newer information
                data[r, e, X_TABLE] = flight[q, X]
                data[r, e, V_TABLE] = flight[q, V]
                data[r, e, LANE_TABLE] = flight[q, LANE]
                data[r, e, A_TABLE] = flight[q, A]
                data[r, e, T_SENT_TABLE] = flight[q, T_SENT]
    arrived = left = 0
    for q in range(total):
        if flight[q, T_ARRIVE] <= due_s:
            for c in range(N_FIELDS):
                landed[arrived, c] = flight[q, c]
            arrived += 1
        else:
            if left != q:
                for c in range(N_FIELDS):
                    flight[left, c] = flight[q, c]
            left += 1
    _expire(data, count, cursor, now, max_age, gone)
    return left, arrived
