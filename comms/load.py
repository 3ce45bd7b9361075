"""Channel load: each vehicle's channel busy ratio (CBR), collisions with hidden terminals,
and ETSI's reactive decentralised congestion control (DCC).

The more vehicles beacon within carrier-sense range, the busier the channel: a vehicle's
CBR is the share of a step's airtime that the transmissions it senses take,

    CBR_i = T * #{j != i sending, |x_j - x_i| <= R_cs} / dt,    T = overhead + 8 bytes / rate,

capped at 1. With carrier sensing, a sender's neighbours within R_cs defer to it; the
transmitters that can still destroy its packet at a receiver are the hidden terminals,
those within R_cs of the receiver but not of the sender. Each sends once in the step at a
uniform time, so it overlaps a packet of airtime T with probability 2T / dt (the vulnerable
period of unslotted ALOHA: Abramson 1970; the hidden-terminal case of CSMA: Tobagi &
Kleinrock, IEEE Trans. Communications 1975), and a packet survives H of them with

    P_survive = (1 - 2T / dt)^H.

Reactive DCC (ETSI TS 102 687 V1.2.1, Annex A, with the thresholds and intervals that
Vanetza implements): seven levels, Relaxed, Active 1-5 and Restrictive, entered at CBR
0, 0.19, 0.27, 0.35, 0.43, 0.51 and 0.59, each with its shortest beacon interval, 60,
100, 180, 260, 340, 420 and 460 ms. A vehicle moves up a level once its CBR has stayed
at or above that level's threshold for 1 s (the minimum of the last 1 s), and down once
it has stayed below for 5 s (the maximum of the last 5 s).

Distances are along the road, as the links'. Everything is one sort, a binary search per
vehicle and arithmetic per link: O(N log N + links).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DCC_THRESHOLDS = np.array([0.19, 0.27, 0.35, 0.43, 0.51, 0.59])  # CBR that enters levels 1 .. 6
DCC_INTERVALS_S = np.array([0.06, 0.10, 0.18, 0.26, 0.34, 0.42, 0.46])  # shortest beacon interval per level
DCC_LEVELS = ("relaxed", "active_1", "active_2", "active_3", "active_4", "active_5", "restrictive")
DCC_UP_S, DCC_DOWN_S = 1.0, 5.0  # how long the CBR must stay above (below) a threshold to move


@dataclass(frozen=True)
class ChannelLoad:
    """What the channel's load does: ``interference`` (hidden terminals destroy packets) and
    ``dcc`` (reactive congestion control sets each vehicle's beacon interval); the CBR is
    measured either way. ``airtime_s`` is one packet's, ``sense_range_m`` the carrier-sense
    (and interference) range."""

    airtime_s: float
    sense_range_m: float = math.inf
    interference: bool = False
    dcc: bool = False

    def __post_init__(self) -> None:
        if not self.airtime_s > 0:
            raise ValueError(f"airtime_s = {self.airtime_s!r}: must be > 0")
        if not self.sense_range_m > 0:
            raise ValueError(f"sense_range_m = {self.sense_range_m!r}: must be > 0")


def airtime_s(packet_bytes: int, data_rate_mbps: float, overhead_us: float) -> float:
    """One packet's airtime: the PHY preamble and header, then the payload at the data rate."""
    return overhead_us * 1e-6 + 8.0 * packet_bytes / (data_rate_mbps * 1e6)


def _within(sorted_x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """How many of ``sorted_x`` lie in [lo, hi], per pair of bounds."""
    return np.searchsorted(sorted_x, hi, side="right") - np.searchsorted(sorted_x, lo, side="left")


def busy_ratio(x_m: np.ndarray, sending: np.ndarray, sense_range_m: float, airtime_s: float,
               dt_s: float) -> np.ndarray:
    """Every vehicle's CBR in a step whose transmitters are ``sending`` (its own excluded)."""
    sensed = _within(np.sort(x_m[sending]), x_m - sense_range_m, x_m + sense_range_m) - sending
    return np.minimum(sensed * (airtime_s / dt_s), 1.0)


def hidden_terminals(x_m: np.ndarray, sending: np.ndarray, sender: np.ndarray, receiver: np.ndarray,
                     sense_range_m: float) -> np.ndarray:
    """Per link: the transmitters within ``sense_range_m`` R of the receiver but not of the
    sender. Those within R of both lie in [max(x_r, x_s) - R, min(x_r, x_s) + R], so with
    C(<= y) the transmitters at or before y,
    H = C(<= x_r + R) - max(C(< x_r - R), C(<= x_s + R)) for a sender behind (x_s <= x_r) and
    min(C(<= x_r + R), C(< x_s - R)) - C(< x_r - R) for one ahead: two counts per vehicle,
    then array arithmetic per link (``comms.window`` counts the same way as it writes)."""
    xs = np.sort(x_m[sending])
    upto = np.searchsorted(xs, x_m + sense_range_m, side="right")  # C(<= x + R) of every vehicle
    before = np.searchsorted(xs, x_m - sense_range_m, side="left")  # C(< x - R)
    up_r, bef_r, up_s, bef_s = upto[receiver], before[receiver], upto[sender], before[sender]
    behind = x_m[sender] <= x_m[receiver]
    return np.where(behind, up_r - np.maximum(bef_r, up_s), np.minimum(up_r, bef_s) - bef_r).astype(np.int64)


def survival(hidden: np.ndarray, airtime_s: float, dt_s: float) -> np.ndarray:
    """P(no hidden terminal overlaps the packet) = (1 - 2T / dt)^H."""
    return (1.0 - min(2.0 * airtime_s / dt_s, 1.0)) ** hidden


def loaded_reception(channel, load: ChannelLoad, senders_per_m: float, dt_s: float, d_m) -> np.ndarray:
    """The load-aware reception curve: the channel's P(d) times the hidden terminals'
    survival, (1 - 2T/dt)^H, with H the expected senders within carrier-sense range of the
    receiver and not of the sender, rho min(d, 2 R), on a road of rho senders per metre."""
    d = np.asarray(d_m, dtype=float)
    hidden = senders_per_m * np.minimum(d, 2.0 * load.sense_range_m)
    return channel.reception_probability(d) * survival(hidden, load.airtime_s, dt_s)


class ReactiveDcc:
    """Every vehicle's DCC level, from the CBR it measures each step."""

    def __init__(self, n_vehicles: int, dt_s: float):
        self.up_steps = max(1, math.ceil(DCC_UP_S / dt_s - 1e-9))
        self.down_steps = max(1, math.ceil(DCC_DOWN_S / dt_s - 1e-9))
        self.history = np.zeros((self.down_steps, n_vehicles))  # the last CBR samples, newest at ``head``
        self.samples, self.head = 0, -1
        self.level = np.zeros(n_vehicles, dtype=np.int64)

    def update(self, cbr: np.ndarray) -> np.ndarray:
        """Take a step's CBR; returns every vehicle's shortest beacon interval [s]."""
        self.head = (self.head + 1) % self.down_steps
        self.history[self.head] = cbr
        self.samples += 1
        up_rows = (self.head - np.arange(min(self.samples, self.up_steps))) % self.down_steps
        held_up = self.history[up_rows].min(axis=0)  # stayed at least this high for 1 s
        held_down = self.history[:min(self.samples, self.down_steps)].max(axis=0)  # at most this high for 5 s
        rise = np.searchsorted(DCC_THRESHOLDS, held_up, side="right")  # the level the last 1 s supports
        fall = np.searchsorted(DCC_THRESHOLDS, held_down, side="right")  # the level the last 5 s needs
        self.level = np.clip(self.level, rise, fall) if self.samples >= self.up_steps else np.minimum(self.level, fall)
        return DCC_INTERVALS_S[self.level]

    def shares(self, vehicles: np.ndarray) -> dict[str, float]:
        """The share of ``vehicles`` (a mask) in each level."""
        counts = np.bincount(self.level[vehicles], minlength=len(DCC_LEVELS))
        total = max(int(counts.sum()), 1)
        return {f"dcc_{name}_share": float(c / total) for name, c in zip(DCC_LEVELS, counts)}
