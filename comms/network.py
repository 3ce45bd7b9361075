"""The V2V network: beacons, channel draws, latency, and every receiver's neighbour table.

Arrays in (positions, speeds, lanes, accelerations, who is on the road, the time),
tables and counters out. All randomness comes from the one Generator passed in.
"""

from __future__ import annotations

import math

import numpy as np

from .channel import Channel
from .links import links_in_range
from .metrics import Metrics
from .table import NeighbourTable

EPS_S = 1e-9  # float slack when comparing times that are sums of steps


class Network:
    """Beacons every ``1 / beacon_hz`` s with a random phase per vehicle (at most one per
    step, so ``beacon_hz = inf`` means every step); each is received by each vehicle in
    range with the channel's probability, after ``latency_s`` plus U(0, ``jitter_s``).
    Table entries older than ``max_age_s`` expire; a message never overwrites a newer
    entry."""

    def __init__(self, n_vehicles: int, channel, dt_s: float, rng: np.random.Generator, *,
                 latency_s: float = 0.0, jitter_s: float = 0.0, beacon_hz: float = math.inf,
                 max_age_s: float = math.inf, track_metrics: bool = False):
        if latency_s < 0 or jitter_s < 0:
            raise ValueError(f"latency_s = {latency_s!r}, jitter_s = {jitter_s!r}: must be >= 0")
        if not beacon_hz > 0:
            raise ValueError(f"beacon_hz = {beacon_hz!r}: must be > 0")
        self.n, self.channel, self.dt_s, self.rng = n_vehicles, channel, dt_s, rng
        self.latency_s, self.jitter_s, self.max_age_s = latency_s, jitter_s, max_age_s
        self.period_s = max(1.0 / beacon_hz, dt_s)
        self.next_send_s = rng.uniform(0.0, self.period_s, n_vehicles) if self.period_s > dt_s \
            else np.zeros(n_vehicles)
        self.table = NeighbourTable(n_vehicles)
        self.metrics = Metrics(track=track_metrics)
        self._flight = {k: np.zeros(0, dtype=d) for k, d in _MESSAGE.items()}
        self._gone = np.zeros(n_vehicles, dtype=bool)
        # The deterministic channel with no latency writes tables straight from the state.
        self._direct = type(channel) is Channel and latency_s == 0 and jitter_s == 0 and not track_metrics
        self._last: tuple | None = None  # the last step's links, or what recomputes them

    @property
    def last_links(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(sender, receiver, distance [m], latency [s]) of the messages delivered in the last step."""
        if self._last is None:
            return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        if len(self._last) == 3:  # direct step: recompute the links it wrote, only when asked
            x, senders, on = self._last
            on = on() & ~self._gone if callable(on) else on
            s, r, d = links_in_range(x, on if senders is None else senders, on, self.channel.range_m)
            self._last = (s, r, d, np.zeros(s.size))
        return self._last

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
        self._last = (x_m, None, on_road)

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
            self._last = (x_m, senders, on)
            self.metrics.sent += links
            self.metrics.delivered += links
            return
        s, r, d = links_in_range(x_m, senders, on, self.channel.range_m)
        ok = self.channel.receive(d, s * self.n + r, self.rng)
        s_ok, r_ok, d_ok = s[ok], r[ok], d[ok]
        if self.latency_s == 0 and self.jitter_s == 0:
            # Nothing is ever in flight: tables read the senders' state directly.
            self.table.deliver(r_ok, s_ok, s_ok, x_m, v_mps, lane, a_mps2, np.full(self.n, now_s))
            self._last = (s_ok, r_ok, d_ok, np.zeros(s_ok.size))
        else:
            delay = self.latency_s + (self.rng.uniform(0.0, self.jitter_s, s_ok.size) if self.jitter_s else 0.0)
            sent = {"sender": s_ok, "receiver": r_ok, "x_m": x_m[s_ok], "v_mps": v_mps[s_ok], "lane": lane[s_ok],
                    "a_mps2": a_mps2[s_ok], "t_sent_s": np.full(s_ok.size, now_s),
                    "t_arrive_s": now_s + np.broadcast_to(delay, s_ok.shape), "distance_m": d_ok}
            flight = {k: np.concatenate([self._flight[k], sent[k]]) for k in _MESSAGE}
            due = flight["t_arrive_s"] <= now_s + EPS_S
            arrived = {k: v[due] for k, v in flight.items()}
            self._flight = {k: v[~due] for k, v in flight.items()}
            self.table.deliver(arrived["receiver"], arrived["sender"], np.arange(arrived["sender"].size),
                               arrived["x_m"], arrived["v_mps"], arrived["lane"], arrived["a_mps2"],
                               arrived["t_sent_s"])
            self._last = (arrived["sender"], arrived["receiver"], arrived["distance_m"],
                          now_s - arrived["t_sent_s"])
        self.table.expire(now_s, self.max_age_s, self._gone)
        self.metrics.record(d, ok, self.table, now_s, x_m, on)


_MESSAGE = {"sender": np.int64, "receiver": np.int64, "x_m": np.float64, "v_mps": np.float64, "lane": np.int64,
            "a_mps2": np.float64, "t_sent_s": np.float64, "t_arrive_s": np.float64, "distance_m": np.float64}
