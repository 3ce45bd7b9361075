"""A training run's network in compiled code: beacons through the air (``comms.flight``),
every link decided as the env's network decides it, from each episode's network stream.

``deliver`` is ``highway.communicate`` with the channel's draws made first. A channel
that receives every link with one probability, every vehicle beaconing every step, hands
``flight.beacon_step`` one uniform per link (``Kind.PLAIN``). Otherwise the links are
decided here, in ``comms.links.links_in_range``'s order, and handed over as uniforms of 0
(received) or 1 (not) against a reception probability of 1/2 (``Kind.DECIDED``): vehicles
that beacon every period from a random phase (``comms.Network``'s send times: an
episode's first draws), through a constant reception probability (one draw per link sent,
none at 1) or a Gilbert-Elliott chain per link (``comms.channels.GilbertElliott``: per
step the stationary starts, then the chains' steps, one each per link sent; a link unused
for ``forget_after`` steps starts afresh); and with collective perception each message that
lands brings its receiver what its sender's sensors see (``comms.Network._perceive``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.channels.gilbert_elliott import GilbertElliott
from comms.flight import (ARRIVED, EPS_S, LANDED_FROM, N_FIELDS, NEXT_UNIFORM, RECEIVER, SENDER, beacon_step,
                          clear_queue, new_state)
from comms.flight import _window as window
from comms.order import road_order
from comms.table import SOURCE, T_SENT, _append, _find
from comms.table import A as ENTRY_A
from comms.table import LANE as ENTRY_LANE
from comms.table import V as ENTRY_V
from comms.table import X as ENTRY_X
from comms.streams import pcg64_random
from comms.window import PARALLEL_MIN_VEHICLES

from ..world.world import A, LANE, OFF_ROAD, V, X
from .fields import Comms
from .fields import HighwayParam as P
from .highway import communicate, uncovered_comms


class Kind(IntEnum):
    PLAIN = 0  # every vehicle every step, one reception probability: beacon_step draws
    DECIDED = 1  # links decided here


class ChannelParam(IntEnum):
    """A run's channel constants (floats)."""

    KIND = 0
    PERIOD_S = 1  # between a vehicle's beacons (<= dt: every step)
    RECEIVE = 2  # a constant reception probability (not Gilbert-Elliott)
    BURSTS = 3  # Gilbert-Elliott: 1, with its mean loss, P(bad -> good), P(good -> bad), forget_after
    LOSS = 4
    TO_GOOD = 5
    TO_BAD = 6
    FORGET_AFTER = 7
    CPM_RANGE_M = 8  # collective perception: what the senders' sensors see within it (0: none)


def decided(env) -> np.ndarray | None:
    """The ``ChannelParam`` of an env whose network the step's compiled call does not
    take (``highway.uncovered_comms``) but a run's links decided here do; None if not."""
    env.comms_stage  # (the first reset makes the network)
    sc, net = env.scenario, env.network
    c = sc.comms
    if net is None or c.jitter_s or c.channel_load or c.metrics or net.n >= PARALLEL_MIN_VEHICLES:
        return None
    channel, bursts = net.channel, isinstance(net.channel, GilbertElliott)
    if channel.constant_reception is None and not bursts:
        return None
    cp = np.zeros(len(ChannelParam))
    cp[ChannelParam.KIND], cp[ChannelParam.PERIOD_S] = Kind.DECIDED, net.period_s
    if bursts:
        cp[ChannelParam.BURSTS], cp[ChannelParam.LOSS] = 1, channel.loss
        cp[ChannelParam.TO_GOOD], cp[ChannelParam.TO_BAD] = channel.r, channel.p
        cp[ChannelParam.FORGET_AFTER] = channel.forget_after
    else:
        cp[ChannelParam.RECEIVE] = channel.constant_reception
    cp[ChannelParam.CPM_RANGE_M] = net.cpm_range_m
    return cp


def channel_params(env) -> tuple[np.ndarray, np.ndarray]:
    """A run's (``HighwayParam``, ``ChannelParam``): the env's, and its links decided here
    where the step's call takes no channel (then through the air, against 1/2)."""
    p, cp = env.step_params, decided(env) if uncovered_comms(env) else None
    if cp is None:
        return p, np.zeros(len(ChannelParam))
    p[P.COMMS], p[P.RANGE_M], p[P.RECEIVE], p[P.DRAWS], p[P.LATENCY_S] = (Comms.BEACONS, env.network.channel.range_m,
                                                                          0.5, 1, env.scenario.comms.latency_s)
    return p, cp


def draws_from_stream(p, cp) -> bool:
    """Whether a run draws from its episodes' network streams."""
    if int(cp[ChannelParam.KIND]) == Kind.DECIDED:
        return cp[ChannelParam.PERIOD_S] > p[P.DT_S] or cp[ChannelParam.BURSTS] != 0 or cp[ChannelParam.RECEIVE] < 1
    return int(p[P.COMMS]) == Comms.BEACONS and p[P.DRAWS] != 0


def air(n: int, p: np.ndarray) -> tuple[np.ndarray, ...]:
    """The buffers of beacons through the air (``Comms.BEACONS``; empty otherwise): the
    queue (room for a step's n (n - 1) links and the messages of every step they fly, as
    ``BatchedEnv`` sizes it), its state, the uniforms (two steps' draws), the episode's
    stream (``comms.streams.pcg64_words``), the draws of a step (2, links), the next send
    times, the chains' states and when each link was last used, the road order and its
    sort's scratch (2, n), who sends, whose entries expire and who is on the road, the steps
    so far, and the perception's road order, sort scratch and windows (4, n)."""
    if p[P.COMMS] != Comms.BEACONS:
        n = 0
    links = n * (n - 1)
    in_air_steps = int(np.ceil(p[P.LATENCY_S] / p[P.DT_S] - 1e-9)) + 2 if n else 0
    return (np.zeros((links * in_air_steps, N_FIELDS)), new_state(n), np.zeros(2 * links), np.zeros(4, np.uint64),
            np.zeros((2, links)), np.zeros(n), np.zeros((n, n), np.bool_), np.zeros((n, n), np.int64),
            np.zeros((2, n), np.int64), np.zeros((3, n), np.bool_), np.zeros(1, np.int64), np.zeros((4, n), np.int64))


@njit(cache=True, inline="always")
def start_air(buffers, stream, cp, dt_s):
    """A new episode's network: an empty queue, the episode's stream ``stream`` (4 words;
    none if it draws nothing), every link's chain unknown, and the first send times drawn
    (``rng.uniform(0, period, n)``) if the vehicles beacon less often than every step."""
    flight, queue, uniforms, words, _, next_send, _, used, _, _, steps, _ = buffers
    n = next_send.size
    clear_queue(queue, n)
    queue[NEXT_UNIFORM] = uniforms.size  # (the first step draws them)
    for w in range(stream.size):
        words[w] = stream[w]
    steps[0] = 0
    for r in range(n):
        for s in range(n):
            used[r, s] = -1
    period = cp[ChannelParam.PERIOD_S]
    for k in range(n):
        next_send[k] = 0.0 + (period - 0.0) * pcg64_random(words) if period > dt_s else 0.0


@njit(cache=True, inline="always")
def _top_up(uniforms, state, words, need):
    """At least ``need`` uniforms left from ``state[NEXT_UNIFORM]`` on: those left moved to
    the front, the rest drawn on from the stream ``words`` (the draws as one stream)."""
    u = state[NEXT_UNIFORM]
    if u + need <= uniforms.size:
        return
    left = uniforms.size - u
    for k in range(left):
        uniforms[k] = uniforms[u + k]
    for k in range(left, uniforms.size):
        uniforms[k] = pcg64_random(words)
    state[NEXT_UNIFORM] = 0


@njit(cache=True, inline="always")
def _decide(f, ints, gone, p, cp, now_s, on, buffers):
    """This step's links decided (``Kind.DECIDED``) into the uniforms, in the order
    ``beacon_step`` reads them. Returns (links sent, links received)."""
    flight, queue, uniforms, words, draws, next_send, bad, used, orders, masks, steps, _ = buffers
    n, x, sending, order = on.size, f[X], masks[0], orders[0]
    period, bursts = cp[ChannelParam.PERIOD_S], cp[ChannelParam.BURSTS] != 0
    every = period <= p[P.DT_S]
    for k in range(n):
        on[k] = ints[LANE, k] != OFF_ROAD and not gone[k]
        sending[k] = on[k] and (every or next_send[k] <= now_s + EPS_S)
        if sending[k] and not every:
            next_send[k] += period
    m, range_m = road_order(order, 0, on, x, orders[1]), p[P.RANGE_M]  # (afresh: by x, ties by index)
    sent = left = right = 0
    for k in range(m):
        left, right = window(x, order, m, k, left, right, range_m)
        for j in range(left, right + 1):
            sent += j != k and sending[order[j]]
    steps[0] += 1  # (the channel's calls, links or none)
    receive = cp[ChannelParam.RECEIVE]
    rounds = 2 if bursts else (1 if receive < 1 else 0)
    for b in range(rounds):  # a Gilbert-Elliott channel: the starts' draws, then the steps'
        for i in range(sent):
            draws[b, i] = pcg64_random(words)
    c = i = received = left = right = 0
    for k in range(m):
        r = order[k]
        left, right = window(x, order, m, k, left, right, range_m)
        for j in range(left, right + 1):
            if j == k:
                continue
            s, ok = order[j], False
            if sending[s]:
                if bursts:
                    known = used[r, s] >= 0 and steps[0] - used[r, s] <= cp[ChannelParam.FORGET_AFTER]
                    was_bad = bad[r, s] if known else draws[0, i] < cp[ChannelParam.LOSS]
                    bad[r, s] = draws[1, i] >= cp[ChannelParam.TO_GOOD] if was_bad else \
                        draws[1, i] < cp[ChannelParam.TO_BAD]
                    used[r, s], ok = steps[0], not bad[r, s]
                else:
                    ok = receive >= 1 or draws[0, i] < receive
                i += 1
            uniforms[c] = 0.0 if ok else 1.0
            received += ok
            c += 1
    queue[NEXT_UNIFORM] = 0
    return sent, received


@njit(cache=True, _nrt=False)  # (as the run that calls it: it allocates nothing)
def _perceive(f, ints, data, count, cursor, on, present, cpm_range_m, now_s, flight, queue, scratch):
    """Collective perception (``comms.Network._perceive``): every message that landed now
    brings its receiver the state now of each vehicle on the road that the sender's sensors
    see within ``cpm_range_m`` (in road order, the receiver itself aside), heard from the
    sender, unless its entry is as new; ``on``: who has sensors that share (the senders)."""
    order, spare, lo, hi = scratch
    x = f[X]
    for k in range(present.size):
        present[k] = ints[LANE, k] != OFF_ROAD
    m = road_order(order, 0, present, x, spare)
    left = right = 0
    for k in range(m):
        left, right = window(x, order, m, k, left, right, cpm_range_m)
        lo[order[k]], hi[order[k]] = left, right
    for q in range(queue[LANDED_FROM], queue[LANDED_FROM] + queue[ARRIVED]):
        r, s = int(flight[q, RECEIVER]), int(flight[q, SENDER])
        if not on[s] or not present[s]:
            continue
        for j in range(lo[s], hi[s] + 1):
            o = order[j]
            if o == s or o == r:
                continue
            e = _find(data, count, cursor, r, float(o))
            if e < 0:
                e = _append(data, count, cursor, r, float(o))
            if now_s <= data[r, e, T_SENT]:
                continue  # never overwrite information as new
            data[r, e, ENTRY_X], data[r, e, ENTRY_V], data[r, e, ENTRY_LANE] = x[o], f[V, o], ints[LANE, o]
            data[r, e, ENTRY_A], data[r, e, T_SENT], data[r, e, SOURCE] = f[A, o], now_s, s


# A call, compiled once: inlined into both of a run's call sites it made its first compile
# seconds longer, for every run, the paper's too.
@njit(cache=True, _nrt=False)
def _deliver_decided(f, ints, data, count, cursor, gone, readers, p, cp, now_s, on, buffers, received):
    """``deliver`` of links decided here (``Kind.DECIDED``)."""
    flight, queue, uniforms = buffers[:3]
    sent, heard = _decide(f, ints, gone, p, cp, now_s, on, buffers)
    # With collective perception entries about vehicles without V2X exist: only those
    # that left the road expire (``Network._forgotten``).
    cpm_range_m, left = cp[ChannelParam.CPM_RANGE_M], buffers[9][1]
    for k in range(on.size):
        left[k] = gone[k] if cpm_range_m == 0 else ints[LANE, k] == OFF_ROAD
    links = beacon_step(flight, queue, uniforms, f[X], f[V], ints[LANE], f[A], on, p[P.RANGE_M], 0.5, True,
                        p[P.LATENCY_S], now_s, p[P.MAX_AGE_S], left, data, count, cursor, readers)
    if links < 0:
        return links
    if cpm_range_m > 0:
        _perceive(f, ints, data, count, cursor, on, buffers[9][2], cpm_range_m, now_s, flight, queue, buffers[11])
    received[0] += heard
    return sent


@njit(cache=True, inline="always")
def deliver(f, ints, data, count, cursor, gone, readers, p, cp, now_s, on, deliveries, buffers, received, windowed):
    """``highway.communicate`` (its rows ``windowed`` or copied), the channel's draws made
    first. Returns the links sent (or
    a ``comms.flight.Status``), and adds to ``received[0]`` the receptions of every link,
    whoever reads (the env's network writes every table: its delivery ratio counts them
    all)."""
    flight, queue, uniforms, words = buffers[:4]
    beacons = (flight, queue, uniforms)
    if int(cp[ChannelParam.KIND]) == Kind.DECIDED:
        return _deliver_decided(f, ints, data, count, cursor, gone, readers, p, cp, now_s, on, buffers, received)
    draws = int(p[P.COMMS]) == Comms.BEACONS and p[P.DRAWS] != 0
    u = 0
    if draws:
        _top_up(uniforms, queue, words, count.size * (count.size - 1))
        u = queue[NEXT_UNIFORM]
    links = communicate(f, ints, data, count, cursor, gone, readers, p, now_s, on, deliveries, beacons, windowed)
    if draws and links > 0:
        for k in range(u, queue[NEXT_UNIFORM]):
            received[0] += uniforms[k] < p[P.RECEIVE]
    elif links > 0:
        received[0] += links
    return links
