"""Channel models: who receives a beacon, as a probability of the sender-receiver distance.

Every model is a dataclass whose fields are its parameters, each with its allowed range
(``param``); ``@model("name")`` registers it, and ``make_channel(name, **params)`` builds
it, so a model and its parameters are declared once, here. A scenario's
``[comms.channel]`` table is passed through as ``params``.

One small interface: ``reception_probability(d_m)`` (the analytic curve, numpy in and
out) and ``receive(d_m, link_keys, rng)`` (one Bernoulli draw per link, from the
model's curve, or from its per-link state for Gilbert-Elliott). A range cut-off
(``range_m``) multiplies every model: beyond it, nothing is received.

Reference parameter values are the public ones of ns-3 and Veins, Sepulcre et al. (IEEE
TVT 2021: WINNER+ B1), Killat & Hartenstein (2009: Nakagami-m) and Blazek & Mecklenbrauker
(IEEE T-ITS 2019: Gilbert-Elliott fitted to 802.11p traces).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import vectorize
from scipy.special import gammaincc

SPEED_OF_LIGHT_MPS = 299_792_458.0


@vectorize(["float64(float64)"], cache=True)
def _erf(x):
    return math.erf(x)


def _sensed(margin_db: np.ndarray, shadowing_db: float) -> np.ndarray:
    """P(received power - sensitivity + shadowing > 0), shadowing ~ N(0, sigma^2):
    1/2 [1 + erf(margin / (sigma sqrt 2))]; a step function when sigma = 0."""
    if shadowing_db == 0:
        return (margin_db >= 0).astype(float)
    return 0.5 * (1.0 + _erf(margin_db / (shadowing_db * math.sqrt(2.0))))


CHANNELS: dict[str, type] = {}


def model(name: str):
    """Class decorator: the channel ``make_channel(name)`` builds."""
    def add(cls: type) -> type:
        CHANNELS[name] = cls
        return cls
    return add


def param(default: float, lo: float, hi: float) -> Any:
    """A channel parameter with its inclusive allowed range."""
    return field(default=default, metadata={"range": (lo, hi)})


def _check_ranges(channel) -> None:
    for f in dataclasses.fields(channel):
        value = getattr(channel, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{f.name} = {value!r}: expected a number")
        lo, hi = f.metadata["range"]
        if not lo <= value <= hi:
            raise ValueError(f"{f.name} = {value!r}: allowed range is [{lo}, {hi}]")


@model("ideal")
@dataclass(frozen=True)
class Channel:
    """Base: every message within ``range_m`` arrives (the ideal channel, or a unit disk)."""

    range_m: float = param(math.inf, 0.0, math.inf)

    def __post_init__(self) -> None:
        _check_ranges(self)

    @property
    def constant_reception(self) -> float | None:
        """The reception probability within range if it is one number for every message,
        whatever the distance and the history (then the compiled paths take the channel:
        one uniform per link, or none at 1); None otherwise. Every model declares it."""
        return 1.0

    def success(self, d_m: np.ndarray) -> np.ndarray:
        """Reception probability before the range cut-off."""
        return np.ones_like(d_m, dtype=float)

    def reception_probability(self, d_m) -> np.ndarray:
        d = np.asarray(d_m, dtype=float)
        return np.where(d <= self.range_m, self.success(d), 0.0)

    def receive(self, d_m: np.ndarray, link_keys: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One draw per link (``link_keys`` identify sender-receiver pairs); a channel that
        receives everything in range decides without drawing."""
        if self.constant_reception == 1.0:
            return d_m <= self.range_m
        return rng.random(d_m.size) < self.reception_probability(d_m)


@model("unit_disk")
@dataclass(frozen=True)
class UnitDisk(Channel):
    """Everything within a finite ``range_m`` arrives, nothing beyond (ns-3's default range: 250 m)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not math.isfinite(self.range_m):
            raise ValueError("range_m = inf: the unit_disk model needs a finite range (ns-3's default is 250 m)")


@model("bernoulli")
@dataclass(frozen=True)
class Bernoulli(Channel):
    """i.i.d. loss with probability ``loss`` per message."""

    loss: float = param(0.0, 0.0, 1.0)

    @property
    def constant_reception(self) -> float | None:
        return 1.0 - self.loss

    def success(self, d_m):
        return np.full_like(d_m, 1.0 - self.loss, dtype=float)

    def receive(self, d_m, link_keys, rng):
        # The base class's draws and decisions, without building the probability array.
        return (rng.random(d_m.size) < 1.0 - self.loss) & (d_m <= self.range_m)


@model("log_distance")
@dataclass(frozen=True)
class LogDistance(Channel):
    """Log-distance path loss PL(d) = PL0 + 10 n log10(d / 1 m) with log-normal shadowing
    (ns-3 defaults: n = 3, PL0 = 46.68 dB at 1 m)."""

    tx_power_dbm: float = param(23.0, -50.0, 60.0)
    sensitivity_dbm: float = param(-85.0, -150.0, 0.0)
    shadowing_db: float = param(3.0, 0.0, 30.0)
    exponent: float = param(3.0, 1.0, 8.0)
    reference_loss_db: float = param(46.68, 0.0, 200.0)

    constant_reception = None  # it falls with distance

    def path_loss_db(self, d_m):
        return self.reference_loss_db + 10.0 * self.exponent * np.log10(np.maximum(d_m, 1.0))

    def success(self, d_m):
        return _sensed(self.tx_power_dbm - self.path_loss_db(d_m) - self.sensitivity_dbm, self.shadowing_db)


@model("winner_b1")
@dataclass(frozen=True)
class WinnerB1(Channel):
    """WINNER+ B1 line-of-sight path loss (Sepulcre et al., IEEE TVT 2021), with the
    breakpoint d_bp = 4 (h - h_e)^2 f_c / c; P(d) = 1/2 [1 + erf((P_t - PL(d) - P_sens) / (sigma sqrt 2))]."""

    tx_power_dbm: float = param(23.0, -50.0, 60.0)
    sensitivity_dbm: float = param(-85.0, -150.0, 0.0)
    shadowing_db: float = param(3.0, 0.0, 30.0)
    frequency_ghz: float = param(5.9, 0.1, 100.0)
    antenna_height_m: float = param(1.5, 0.0, 100.0)
    effective_height_m: float = param(0.5, 0.0, 100.0)

    constant_reception = None  # it falls with distance

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.effective_height_m >= self.antenna_height_m:
            raise ValueError(f"effective_height_m = {self.effective_height_m!r}: must be below antenna_height_m "
                             f"= {self.antenna_height_m!r}")

    @property
    def breakpoint_m(self) -> float:
        h = self.antenna_height_m - self.effective_height_m
        return 4.0 * h * h * self.frequency_ghz * 1e9 / SPEED_OF_LIGHT_MPS

    def path_loss_db(self, d_m):
        d = np.maximum(d_m, 1.0)
        f, h = self.frequency_ghz, self.antenna_height_m - self.effective_height_m
        near = 22.7 * np.log10(d) + 27.0 + 20.0 * np.log10(f)
        far = 40.0 * np.log10(d) + 7.56 - 17.3 * np.log10(h * h) + 2.7 * np.log10(f)
        return np.where(d < self.breakpoint_m, near, far)

    success = LogDistance.success


@model("nakagami")
@dataclass(frozen=True)
class Nakagami(Channel):
    """Nakagami-m fading on top of log-distance mean power, no shadowing (ns-3/Veins:
    m = 1.5 below 80 m, 0.75 beyond). Received power ~ Gamma(m, mean / m); a message
    arrives when it reaches the sensitivity: P = Q(m, m * P_sens / mean)."""

    tx_power_dbm: float = param(23.0, -50.0, 60.0)
    sensitivity_dbm: float = param(-85.0, -150.0, 0.0)
    exponent: float = param(3.0, 1.0, 8.0)
    reference_loss_db: float = param(46.68, 0.0, 200.0)
    m_near: float = param(1.5, 0.5, 20.0)
    m_far: float = param(0.75, 0.5, 20.0)
    breakpoint_m: float = param(80.0, 0.0, 1e5)

    constant_reception = None  # it falls with distance
    path_loss_db = LogDistance.path_loss_db

    def _mean_over_threshold(self, d_m):
        return 10.0 ** ((self.tx_power_dbm - self.path_loss_db(d_m) - self.sensitivity_dbm) / 10.0)

    def success(self, d_m):
        d = np.asarray(d_m, dtype=float)
        ratio = self._mean_over_threshold(d)
        out = np.empty_like(d)
        near = d < self.breakpoint_m
        for mask, m in ((near, self.m_near), (~near, self.m_far)):
            out[mask] = gammaincc(m, m / ratio[mask])  # Q(m, m P_sens / mean)
        return out

    def receive(self, d_m, link_keys, rng):
        d = np.asarray(d_m, dtype=float)
        m = np.where(d < self.breakpoint_m, self.m_near, self.m_far)
        power = rng.gamma(m, 1.0 / m) * self._mean_over_threshold(d)  # in units of the sensitivity
        return (power >= 1.0) & (d <= self.range_m)


@model("gilbert_elliott")
@dataclass(eq=False)  # it keeps each link's state: one instance per network
class GilbertElliott:
    """Burst loss: a two-state Markov chain per link, everything lost in the bad state.

    From mean loss pi and mean burst length b (in messages): P(bad -> good) r = 1 / b,
    P(good -> bad) p = pi r / (1 - pi), so the stationary loss is p / (p + r) = pi. A
    link met for the first time (or unused for ``forget_after`` calls) starts in its
    stationary state; each message on a link is one step of its chain.
    """

    loss: float = param(0.0, 0.0, 1.0)
    burst_length: float = param(1.0, 1.0, 1e6)  # [messages]
    range_m: float = param(math.inf, 0.0, math.inf)

    forget_after = 1000  # calls without a message after which a link's state is dropped
    constant_reception = None  # each link's chance depends on its history

    def __post_init__(self) -> None:
        _check_ranges(self)
        if self.loss >= 1.0:
            raise ValueError(f"loss = {self.loss!r}: Gilbert-Elliott needs a mean loss below 1")
        self.r = 1.0 / self.burst_length
        self.p = self.loss * self.r / (1.0 - self.loss)
        self._keys = np.zeros(0, dtype=np.int64)  # sorted keys of links with a state
        self._bad = np.zeros(0, dtype=bool)
        self._used = np.zeros(0, dtype=np.int64)
        self._calls = 0

    def reception_probability(self, d_m):
        d = np.asarray(d_m, dtype=float)
        return np.where(d <= self.range_m, 1.0 - self.loss, 0.0)

    def receive(self, d_m, link_keys, rng):
        self._calls += 1
        n = link_keys.size
        start_bad = rng.random(n) < self.loss
        u = rng.random(n)
        known = np.zeros(n, dtype=bool)
        pos = np.zeros(n, dtype=np.int64)
        if self._keys.size:
            pos = np.minimum(np.searchsorted(self._keys, link_keys), self._keys.size - 1)
            known = self._keys[pos] == link_keys
        was_bad = np.where(known, self._bad[pos] if self._keys.size else False, start_bad)
        bad = np.where(was_bad, u >= self.r, u < self.p)
        self._bad[pos[known]], self._used[pos[known]] = bad[known], self._calls
        keep = self._calls - self._used < self.forget_after
        new = ~known
        keys = np.concatenate([self._keys[keep], link_keys[new]])
        order = np.argsort(keys, kind="stable")
        self._keys = keys[order]
        self._bad = np.concatenate([self._bad[keep], bad[new]])[order]
        self._used = np.concatenate([self._used[keep], np.full(int(new.sum()), self._calls)])[order]
        return ~bad & (np.asarray(d_m) <= self.range_m)


MODELS = tuple(CHANNELS)  # the names make_channel knows


def make_channel(name: str, range_m: float = math.inf, **params: Any):
    """The channel ``name`` with its ``params`` (its dataclass fields) and the range cut-off
    on top. A parameter the model does not have is refused, naming the ones it has."""
    if name not in CHANNELS:
        raise ValueError(f"model = {name!r}: allowed values are {', '.join(MODELS)}")
    cls = CHANNELS[name]
    allowed = [f.name for f in dataclasses.fields(cls) if f.name != "range_m"]
    for key, value in params.items():
        if key not in allowed:
            has = f"its parameters are {', '.join(allowed)}" if allowed else "it has no parameters"
            raise ValueError(f"{key} = {value!r}: model {name!r} has no parameter {key!r}; {has}")
    return cls(range_m=range_m, **params)
