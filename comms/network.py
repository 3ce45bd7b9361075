"""The V2V network: beacons, channel draws, latency, and every receiver's neighbour table.

Arrays in (positions, speeds, lanes, accelerations, who is on the road, the time),
tables and counters out. All randomness comes from the one Generator passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from . import flight
from .flight import (ARRIVED, DELIVERED, DISTANCE, EPS_S, HEAD, IN_FLIGHT, LANDED_FROM, LINKS, N_FIELDS, NEED_ROOM,
                     NEXT_UNIFORM, ROOM_LOW, SENT)
from .flight import A, LANE, RECEIVER, SENDER, T_ARRIVE, T_SENT, V, X
from . import window
from .links import links_in_range
from .load import DCC_INTERVALS_S, ChannelLoad, ReactiveDcc, busy_ratio, hidden_terminals, survival
from .metrics import Metrics
from .streams import stream_key, uniforms_of
from .table import NeighbourTable

UNIFORM_BLOCK = 4096  # uniforms drawn at a time for the channel's loss draws
HIDDEN_TERMINALS = 1  # the stream of their draws, after the network's seed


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
                 max_age_s: float = math.inf, track_metrics: bool = False, aoi_range_m: float = math.inf,
                 equipped: np.ndarray | None = None, load: ChannelLoad | None = None, keep_attempts: bool = False,
                 cpm_range_m: float = 0.0):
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
        self.table = NeighbourTable(n_vehicles, with_sources=cpm_range_m > 0)
        self._metrics = Metrics(track=track_metrics, aoi_range_m=aoi_range_m)
        self._flight = np.zeros((64, N_FIELDS))  # messages in the air, in the order sent
        self._landed = np.zeros((64, N_FIELDS))  # what arrived in the last step
        self._state = flight.new_state(n_vehicles)  # comms.flight's queue state and scratch
        self._uniforms = np.zeros(0)  # pre-drawn for the loss draws of beacon steps
        # Vehicles without V2X (``equipped`` False) are silent and deaf from the start: to every
        # path, compiled or not, they are as vehicles already forgotten.
        self.equipped = np.ones(n_vehicles, dtype=bool) if equipped is None else np.asarray(equipped, dtype=bool)
        if self.equipped.shape != (n_vehicles,):
            raise ValueError(f"equipped: shape {self.equipped.shape}; expected ({n_vehicles},), one per vehicle")
        self._gone = ~self.equipped
        # Collective perception (``cpm_range_m`` > 0): each beacon also carries the objects its
        # sender's sensors see within that range, equipped or not (``_perceive``). Entries about
        # vehicles without V2X then exist, so tables forget only vehicles that left the road.
        if cpm_range_m < 0:
            raise ValueError(f"cpm_range_m = {cpm_range_m!r}: must be >= 0 (0: no collective perception)")
        self.cpm_range_m = cpm_range_m
        self._left = np.zeros(n_vehicles, dtype=bool)
        self._forgotten = self._left if cpm_range_m > 0 else self._gone
        self.cpm_objects = 0  # object entries sent in collective perception messages
        # Channel load (comms.load): the CBR measured every step, hidden terminals, DCC. Its
        # beacon intervals vary per vehicle, so beacons go by each one's next send time.
        self.load = load
        if load is not None and load.dcc:  # random phases over the longest interval: not in lockstep
            self.next_send_s = self.rng.uniform(0.0, max(self.period_s, DCC_INTERVALS_S[-1]), n_vehicles)
        self.cbr = np.zeros(n_vehicles)
        self._cbr_sum, self._cbr_steps, self._beacons_sent, self._dcc_level_sum = 0.0, 0, 0, 0.0
        self.dcc = ReactiveDcc(n_vehicles, dt_s) if load is not None and load.dcc else None
        every_step = self.period_s <= dt_s and self.dcc is None
        # What the channel declares picks the compiled path. Receiving all in range with no
        # latency, tables are written straight from the state; with latency, or a constant
        # reception probability below 1, every step is one compiled ``flight.beacon_step``.
        p = channel.constant_reception
        # ``keep_attempts``: every step's attempted links and their fate in ``last_attempts``
        # (the general path, which draws as the compiled ones do: the same deliveries).
        self.keep_attempts = keep_attempts
        self.last_attempts: tuple[np.ndarray, ...] | None = None
        plain = load is None and not track_metrics and not keep_attempts and not cpm_range_m > 0  # (the
        # compiled paths neither measure, collide, keep attempts nor carry perceived objects)
        self._direct = p == 1.0 and latency_s == 0 and jitter_s == 0 and plain
        # Without latency, a constant reception probability needs no queue either: the
        # window path (``comms.window``) decides each link and writes the rows, for what
        # the in-step beacon call does not take (channel load, beacon periods, large roads).
        self._window = (p is not None and latency_s == 0 and jitter_s == 0 and not self._direct
                        and not (track_metrics or keep_attempts or cpm_range_m > 0)
                        and (load is not None or not every_step or n_vehicles >= window.PARALLEL_MIN_VEHICLES))
        self._beacons = p is not None and jitter_s == 0 and plain and every_step and not (self._direct or self._window)
        # Threads pay off only for many receivers. The small road's direct call makes its own
        # buffers: from Python, handing it a tuple of them costs more than making them.
        self._threaded = n_vehicles >= window.PARALLEL_MIN_VEHICLES
        self._scratch = window.delivery_scratch(n_vehicles) if self._window or (self._direct and self._threaded) \
            else None
        self._decided = np.zeros(0, dtype=bool)  # the window path's decisions, one per link
        self._window_uniforms = np.zeros(0)
        # (1 - 2T/dt)^H for every H there can be: both paths read it, so they agree to the bit.
        self._survival = survival(np.arange(n_vehicles + 1), load.airtime_s, dt_s) if load is not None \
            and load.interference else None
        # Whether hidden terminals destroy a packet is drawn from a counter-based stream keyed by
        # the step and the link (``comms.streams``): the same however the links are walked.
        self._hidden_seed = int(self.rng.integers(0, 2**63)) if self._survival is not None else 0
        self._steps = 0
        self._p_receive = 1.0 if p is None else p
        # The last step's links, worked out when first asked (``_defer_links``; a beacon step's
        # are read from the queue whenever asked).
        self._last, self._links_from = None, (Network._links_landed_in_order, ()) if self._beacons else None
        self._draws = p is not None and p < 1.0  # beacon steps draw a uniform per link
        self._arrays_moved()

    @property
    def metrics(self) -> Metrics:
        """Counters since the start (beacon steps count theirs in compiled code: folded in here)."""
        if self._beacons:
            self._metrics.sent, self._metrics.delivered = int(self._state[SENT]), int(self._state[DELIVERED])
        return self._metrics

    @property
    def rng(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = self._make_rng()
        return self._rng

    @property
    def last_links(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(sender, receiver, distance [m], latency [s]) of the messages delivered in the last step."""
        if self._last is not None:
            return self._last
        if self._links_from is None:
            return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))
        work, args = self._links_from  # worked out only when asked, from what the step left
        last = work(self, *args)
        if not self._beacons:  # (the queue changes with every step: read it again)
            self._last = last
        return last

    def _defer_links(self, work, *args) -> None:
        """The last step's links are ``work(self, *args)``, worked out if asked for before
        the next step. ``work`` is a function of the class, not a bound method, nor a
        partial of one: the network then holds no reference to itself, so it is freed as
        soon as its owner lets go of it (not at the next collection of cycles), and it pickles."""
        self._last, self._links_from = None, (work, args)

    def _links_heard_on_road(self, x_m, on_road) -> tuple[np.ndarray, ...]:
        on = on_road() & ~self._gone
        return self.links_heard(x_m, on, on)

    def _links_landed(self, landed) -> tuple[np.ndarray, ...]:
        return links_of(landed)

    def links_heard(self, x_m, senders, on) -> tuple[np.ndarray, ...]:
        """A direct step's links: everyone in range heard every sender, at once."""
        s, r, d = links_in_range(x_m, senders, on, self.channel.range_m)
        return s, r, d, np.zeros(s.size)

    @property
    def every_step_direct(self) -> bool:
        """Deterministic channel, no latency, every vehicle beaconing every step, no metrics:
        then a step is one call of ``comms.window.deliver_in_range`` (senders = on the road,
        not forgotten), which a caller's compiled code may make itself, then ``record_direct``."""
        return self._direct and self.period_s <= self.dt_s

    def record_direct(self, links: int, x_m: np.ndarray, on_road) -> None:
        """Book a step delivered by the caller (see ``every_step_direct``): ``links`` written,
        ``x_m`` the positions it used and ``on_road()`` who was on the road, evaluated only
        if ``last_links`` is asked for before the next step (a callable that holds no reference
        to whoever owns the network, which would then not be freed until a collection of cycles)."""
        self._metrics.sent += links
        self._metrics.delivered += links
        self._defer_links(Network._links_heard_on_road, x_m, on_road)

    @property
    def every_step_beacons(self) -> bool:
        """Every vehicle beacons every step through the ideal channel with latency, or i.i.d.
        loss, no jitter, no metrics: then a step is one ``flight.beacon_step`` call (senders
        and receivers = on the road, not forgotten), which a caller's compiled code may make
        itself; then ``finish_step`` if it returned < 0, or if ``flight.room_low`` (code
        ``flight.ROOM_LOW``)."""
        return self._beacons

    @property
    def beacon_arrays(self) -> tuple[np.ndarray, ...]:
        """(flight, state, uniforms): the arrays ``flight.beacon_step`` takes first
        (replaced when they grow: fetch them for every step)."""
        return self._flight, self._state, self._uniforms

    @property
    def step_arrays(self) -> tuple[np.ndarray, ...]:
        """The table's (data, count, cursor), the forgotten vehicles, then ``beacon_arrays``:
        what a fused step takes (``comms.window.deliver_in_range``, ``flight.beacon_step``).
        Read every step, so it is kept, and made again whenever one of them was replaced:
        the queue or the uniforms grown here, or the table's records, however they were
        replaced (the one array that others may replace)."""
        arrays = self._step_arrays
        if arrays[0] is not self.table.data:
            arrays = self._arrays_moved()
        return arrays

    def _arrays_moved(self) -> tuple[np.ndarray, ...]:
        t = self.table
        self._step_arrays = (t.data, t.count, t._cursor, self._gone, self._flight, self._state, self._uniforms)
        return self._step_arrays

    @property
    def beacon_constants(self) -> tuple[float, float, bool, float]:
        """(range [m], p_receive, draws, latency [s]): what ``flight.beacon_step`` takes after the vehicles."""
        return self.channel.range_m, self._p_receive, self._draws, self.latency_s

    def _room_for_next(self) -> None:
        """After a beacon step: room for the next, so that it finishes in one call."""
        if flight.room_low(self._flight, self._state, self._uniforms, self._draws):
            self._make_room(4 * int(self._state[LINKS]))

    def _make_room(self, links: int) -> None:
        """Room in the queue for ``links`` more messages, and as many uniforms left to draw on."""
        # The queue from the first message that landed in the last step: ``last_links`` reads those.
        start, head, tail = (int(self._state[k]) for k in (LANDED_FROM, HEAD, IN_FLIGHT))
        if tail - start + links > self._flight.shape[0]:
            size = max(tail - start + links, 2 * self._flight.shape[0])
            grown, self._landed = np.zeros((size, N_FIELDS)), np.zeros((size, N_FIELDS))
            grown[:tail - start] = self._flight[start:tail]
            self._flight = grown
            self._state[LANDED_FROM], self._state[HEAD], self._state[IN_FLIGHT] = 0, head - start, tail - start
        u = int(self._state[NEXT_UNIFORM])
        if self._beacons and u + links > self._uniforms.size:
            # The block continues the Generator's stream: the draws are those of one
            # rng.random(k) per step.
            self._uniforms = np.concatenate([self._uniforms[u:], self.rng.random(max(UNIFORM_BLOCK, 4 * links))])
            self._state[NEXT_UNIFORM] = 0
        self._arrays_moved()

    def landed_records(self) -> np.ndarray | None:
        """A copy of the last step's landed messages as the queue holds them (``links_of``
        reads them as ``last_links``), or None on the direct path, which keeps no messages.
        One copy: cheaper than ``last_links`` for a caller that reads them later."""
        if self._beacons:
            start, rows = int(self._state[LANDED_FROM]), int(self._state[ARRIVED])
            return self._flight[start:start + rows].copy()
        if self._direct:
            return None
        if self._window:  # no messages kept: the links heard, as the queue would hold them
            now_s, x_m, v_mps, lane, a_mps2 = self._landed_state
            s, r, d, _ = self.last_links
            rows = np.empty((s.size, N_FIELDS))
            rows[:, SENDER], rows[:, RECEIVER], rows[:, DISTANCE] = s, r, d
            rows[:, X], rows[:, V], rows[:, LANE], rows[:, A] = x_m[s], v_mps[s], lane[s], a_mps2[s]
            rows[:, T_SENT] = rows[:, T_ARRIVE] = now_s
            return rows
        return self._landed[:self._state[ARRIVED]].copy()

    def _links_landed_in_order(self) -> tuple[np.ndarray, ...]:
        start, rows = int(self._state[LANDED_FROM]), int(self._state[ARRIVED])  # landed messages stay in the queue
        return links_of(self._flight[start:start + rows])

    def _set_landed(self) -> None:
        landed = self._landed[:self._state[ARRIVED]]
        self._defer_links(Network._links_landed, landed)

    def _land_after_growing(self, now_s: float) -> None:
        """A table row filled while messages landed: grow the table and land again."""
        t = self.table
        while True:
            t.grow()
            if self._beacons:
                if flight.land_in_order(self._flight, self._state, now_s, self.max_age_s, self._gone, t.data,
                                        t.count, t._cursor):
                    return
            elif flight.land(self._flight, self._state, now_s, self.max_age_s, self._forgotten, t.data, t.count,
                             t._cursor, self._landed):
                return

    def finish_step(self, code: int, now_s: float, x_m, v_mps, lane, a_mps2, on_road) -> None:
        """Complete a step that a caller's compiled delivery left unfinished (it returned
        ``code`` < 0): a row filled, or the queue or the uniforms ran short; or make room
        after a finished one (``ROOM_LOW``)."""
        if code == ROOM_LOW:
            self._room_for_next()
        elif self._beacons and code != NEED_ROOM:
            self._land_after_growing(now_s)
            self._room_for_next()
        else:  # nothing was delivered, or delivering again changes nothing (direct)
            self.step(now_s, x_m, v_mps, lane, a_mps2, on_road)

    def _send(self, sender, receiver, distance_m, ok, jitter_s, x_m, v_mps, lane, a_mps2, now_s) -> None:
        """Put the received messages in the air, hand every receiver what has arrived,
        oldest first, then expire old entries."""
        self._make_room(sender.size)
        t = self.table
        if not flight.fly(self._flight, self._state, sender, receiver, distance_m, ok, self.latency_s, jitter_s,
                          x_m, v_mps, lane, a_mps2, now_s, self.max_age_s, self._forgotten, t.data, t.count,
                          t._cursor, self._landed):
            self._land_after_growing(now_s)
        self._set_landed()

    def _window_step(self, now_s, x_m, v_mps, lane, a_mps2, senders, on, n_on, links) -> None:
        """A planned step of the window path: the channel's uniforms drawn as the general path
        draws them (one per link, in link order), then the rows written, each link decided
        as it goes (against hidden terminals by this step's counter-based stream)."""
        t, scratch = self.table, self._scratch
        channel = links if self._draws else 0
        if self._window_uniforms.size < channel:
            self._window_uniforms = np.empty(2 * channel)
        if self._decided.size < links:
            self._decided = np.empty(2 * links, dtype=bool)
        u, ok = self._window_uniforms[:channel], self._decided[:links]
        decisions = scratch[-1]  # (none: every link in range is received)
        if channel or self._survival is not None:
            self.rng.random(out=u)
            hidden = self._survival if self._survival is not None else u[:0]
            decisions = (u, self._p_receive, self._hidden_key(), hidden, ok)
        write = window.write_parallel if self._threaded else window.write
        while (received := write(t.data, t.count, t._cursor, senders, n_on, now_s, self.max_age_s, self._gone,
                                 t._all_read, scratch, decisions)) < 0:
            t.grow()
        self._metrics.sent += links
        self._metrics.delivered += received
        # References, not copies: the state changes only in the caller's next step, which
        # calls this again first.
        self._defer_links(Network._links_decided, x_m, senders, on, ok if decisions[-1].size else None)
        self._landed_state = (now_s, x_m, v_mps, lane, a_mps2)

    def _hidden_key(self) -> np.uint64:
        """This step's stream of the hidden terminals' draws (a link's counter: sender * n + receiver)."""
        return np.uint64(stream_key(self._hidden_seed, HIDDEN_TERMINALS, self._steps))

    def _links_decided(self, x_m, senders, on, ok) -> tuple[np.ndarray, ...]:
        s, r, d, latency = self.links_heard(x_m, senders, on)
        return (s, r, d, latency) if ok is None else (s[ok], r[ok], d[ok], latency[ok])

    def load_summary(self, vehicles: np.ndarray) -> dict[str, float]:
        """The channel load: the beacons sent since the start, the mean CBR over those steps,
        the mean and highest CBR of ``vehicles`` (a mask) in the last step, and with DCC the
        share of them in each level and the mean level over the steps (0 relaxed .. 6 restrictive)."""
        if self.load is None:
            return {}
        out = {"beacons": self._beacons_sent, "cbr_mean": self._cbr_sum / max(self._cbr_steps, 1),
               "cbr_last_mean": float(self.cbr[vehicles].mean()) if vehicles.any() else 0.0,
               "cbr_last_max": float(self.cbr[vehicles].max()) if vehicles.any() else 0.0}
        if self.dcc is not None:
            out.update(self.dcc.shares(vehicles))
            out["dcc_level_mean"] = self._dcc_level_sum / max(self._cbr_steps, 1)
        return out

    def forget(self, vehicles: np.ndarray) -> None:
        """Vehicles that left the road: they fall silent and others drop what they heard of them."""
        self._gone[vehicles] = True
        self._left[vehicles] = True

    def _perceive(self, x_m, v_mps, lane, a_mps2, on_road, now_s) -> None:
        """Collective perception: every message that landed in this step (sent now: CPMs need
        no latency) also brings its receiver the objects its sender senses, every vehicle on
        the road within ``cpm_range_m`` (the receiver itself aside), as sensed now. A table
        keeps the freshest state per object: a beacon of the object's own in the same step
        stays (it came first), an older entry gives way, with the sender as its source."""
        sender, receiver, _, _ = self.last_links
        if sender.size == 0:
            return
        present = on_road & ~self._left
        sensor, obj, _ = links_in_range(x_m, present & ~self._gone, present, self.cpm_range_m)  # (who sees what)
        order = np.argsort(sensor, kind="stable")
        obj, sensor = obj[order], sensor[order]
        seen = np.bincount(sensor, minlength=self.n)  # objects each vehicle senses
        first = np.concatenate([[0], np.cumsum(seen)[:-1]])  # where its objects start in ``obj``
        per_link = seen[sender]
        link = np.repeat(np.arange(sender.size), per_link)
        nth = np.arange(link.size) - np.repeat(np.cumsum(per_link) - per_link, per_link)
        about, to, via = obj[first[sender[link]] + nth], receiver[link], sender[link]
        keep = about != to
        about, to, via = about[keep], to[keep], via[keep]
        self.cpm_objects += about.size
        self.table.deliver(to, about, about, x_m, v_mps, lane, a_mps2, np.full(self.n, now_s), via)

    def step(self, now_s: float, x_m, v_mps, lane, a_mps2, on_road) -> None:
        """Send the beacons due at ``now_s``, deliver what has arrived, expire old entries."""
        self._steps += 1
        on = on_road & ~self._gone
        if self.period_s > self.dt_s or self.dcc is not None:
            senders = on & (self.next_send_s <= now_s + EPS_S)
        else:
            senders = on  # a beacon every step
        if self._window:
            planned = window.plan(x_m, v_mps, lane, a_mps2, senders, on, self.channel.range_m, self._scratch)
        if self.load is not None:
            if self._window:  # (the CBR of vehicles off the air is 0, as the general path's)
                self.cbr[:] = 0.0
                window.sense(self._scratch, planned[0], self.load.sense_range_m, self.load.airtime_s / self.dt_s,
                             self.cbr)
            else:
                self.cbr = np.where(on, busy_ratio(x_m, senders, self.load.sense_range_m, self.load.airtime_s,
                                                   self.dt_s), 0.0)
            self._cbr_sum += float(self.cbr[on].mean()) if on.any() else 0.0
            self._cbr_steps += 1
            self._beacons_sent += int(np.count_nonzero(senders))
        if self.period_s > self.dt_s or self.dcc is not None:
            period = self.period_s if self.dcc is None else np.maximum(self.period_s, self.dcc.update(self.cbr))
            if self.dcc is not None:
                self._dcc_level_sum += float(self.dcc.level[on].mean()) if on.any() else 0.0
            self.next_send_s[senders] += period if self.dcc is None else period[senders]
        if self._direct:  # everyone in range hears every sender: one compiled call
            t = self.table
            args = (x_m, v_mps, lane, a_mps2, senders, on, self.channel.range_m, now_s, self.max_age_s, self._gone,
                    t._all_read)
            while (links := window.deliver_in_range_parallel(t.data, t.count, t._cursor, *args, self._scratch)
                   if self._threaded else window.deliver_in_range(t.data, t.count, t._cursor, *args)) < 0:
                t.grow()
            # References, not copies: the state changes only in the caller's next step,
            # which calls this again first.
            self._defer_links(Network.links_heard, x_m, senders, on)
            self._metrics.sent += links
            self._metrics.delivered += links
            return
        if self._window:
            self._window_step(now_s, x_m, v_mps, lane, a_mps2, senders, on, *planned)
            return
        if self._beacons:
            t = self.table
            while True:
                links = flight.beacon_step(*self.beacon_arrays, x_m, v_mps, lane, a_mps2, on, *self.beacon_constants,
                                           now_s, self.max_age_s, self._gone, t.data, t.count, t._cursor,
                                           t._all_read)
                if links != NEED_ROOM:
                    break
                self._make_room(4 * int(self._state[LINKS]))  # room for a few steps: stopping is slow
            if links < 0:
                self._land_after_growing(now_s)
            self._room_for_next()
            return
        s, r, d = links_in_range(x_m, senders, on, self.channel.range_m)
        ok = self.channel.receive(d, s * self.n + r, self.rng)
        if self.load is not None and self.load.interference:  # one more draw per link: hidden terminals
            hidden = hidden_terminals(x_m, senders, s, r, self.load.sense_range_m)
            ok &= uniforms_of(self._hidden_key(), s * self.n + r, np.empty(s.size)) < self._survival[hidden]
        if self.keep_attempts:
            self.last_attempts = (s, r, d, ok.copy())
        # One delay per message received: latency plus U(0, jitter), drawn in link order.
        jitter = self.rng.uniform(0.0, self.jitter_s, np.count_nonzero(ok)) if self.jitter_s else _NO_JITTER
        self._send(s, r, d, ok, jitter, x_m, v_mps, lane, a_mps2, now_s)
        if self.cpm_range_m > 0:
            self._perceive(x_m, v_mps, lane, a_mps2, on_road, now_s)
        heard = None
        if self._metrics.track:
            hs, hr, _, latency = self.last_links
            heard = (hs, hr, now_s - latency)
        self._metrics.record(d, ok, self.table, now_s, x_m, on, heard)

def links_of(landed: np.ndarray) -> tuple[np.ndarray, ...]:
    """(sender, receiver, distance, latency) of landed messages (``T_ARRIVE``: when delivered)."""
    return (landed[:, SENDER].astype(np.int64), landed[:, RECEIVER].astype(np.int64), landed[:, DISTANCE].copy(),
            landed[:, T_ARRIVE] - landed[:, T_SENT])


_NO_JITTER = np.zeros(0)
