"""Typed, frozen scenario configuration: what is simulated, with units in every name.

Every section is a frozen dataclass whose fields carry their allowed values in
``metadata`` (``between(lo, hi)`` or ``one_of(...)``); one generic check in
``_Section.__post_init__`` turns a wrong value into a ``ValueError`` that names the
field, the value and what is allowed. TOML files map onto these classes one to one.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

import comms

INF = math.inf


def between(default: Any, lo: float, hi: float) -> Any:
    """A numeric field with an inclusive allowed range."""
    return field(default=default, metadata={"range": (lo, hi)})


def one_of(default: str, *choices: str) -> Any:
    """A string field with a fixed set of allowed values."""
    return field(default=default, metadata={"choices": (default, *choices)})


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """A section's field types, resolved once (resolving string annotations compiles them)."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


class _Section:
    """Validates its fields from their type hints and metadata at construction."""

    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            where = f"{self.section}.{f.name}" if self.section else f.name
            kind = hints[f.name]
            if isinstance(value, np.generic):  # numpy's scalars are the plain values they hold
                value = value.item()
                object.__setattr__(self, f.name, value)
            if kind is float and isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))
                value = float(value)
            if kind in (int, float, str, bool) and (
                not isinstance(value, kind) or (kind is not bool and isinstance(value, bool))
            ):
                raise ValueError(f"{where} = {value!r}: expected {kind.__name__}")
            if "range" in f.metadata:
                lo, hi = f.metadata["range"]
                if not (lo <= value <= hi):
                    raise ValueError(f"{where} = {value!r}: allowed range is [{lo}, {hi}]")
            choices = f.metadata.get("choices")
            if callable(choices):  # a registry's names, read when checked
                choices = choices()
            if choices is not None and value not in choices:
                allowed = ", ".join(choices)
                raise ValueError(f"{where} = {value!r}: allowed values are {allowed}")
        self._check()

    def _check(self) -> None:
        """Cross-field checks of one section."""

    def _fail(self, name: str, value: Any, allowed: str) -> None:
        raise ValueError(f"{self.section}.{name} = {value!r}: {allowed}")


# What a scenario may name that the env's layer defines (the config cannot import that
# layer): the built-in observation kinds and traffic policies, so that scenarios load on
# their own; a kind or policy added in marl_highway.observations or marl_highway.policies
# registers its name here as its module is imported. A test holds these to the registries.
OBSERVATION_KINDS: list[str] = ["paper", "kinematic"]
TRAFFIC_POLICIES: list[str] = ["random_speed", "idm_mobil", "fcd"]


MAX_LANES = 16  # the most lanes a road may have


@dataclass(frozen=True)
class Road(_Section):
    section: ClassVar[str] = "road"
    lanes: int = between(2, 1, MAX_LANES)
    length_m: float = between(1500.0, 1.0, 1e8)
    finish_m: float = between(1000.0, 1.0, 1e8)

    def _check(self) -> None:
        if self.finish_m > self.length_m:
            self._fail("finish_m", self.finish_m, f"must not exceed road.length_m = {self.length_m}")


@dataclass(frozen=True)
class Traffic(_Section):
    """The 2n surrounding vehicles (n per lane) and their random predefined speeds."""

    section: ClassVar[str] = "traffic"
    n_per_lane: int = between(5, 0, 1_000_000)
    speed_min_mps: float = between(15.0, 0.0, 100.0)
    speed_max_mps: float = between(25.0, 0.0, 100.0)
    accel_mps2: float = between(2.0, 0.01, 20.0)
    length_m: float = between(5.0, 0.1, 50.0)
    spawn_start_m: float = between(40.0, 0.0, 1e8)
    # Where traffic starts: "spread" uniformly over [spawn_start_m, road.finish_m] (safe gaps
    # kept), or a "platoon" from spawn_start_m, each gap the safe gap plus U(0, gap_extra_max_m).
    placement: str = one_of("platoon", "spread")
    gap_extra_max_m: float = between(80.0, 0.0, 1e6)
    min_gap_m: float = between(2.0, 0.0, 100.0)
    # Rate of redrawing a vehicle's target speed (a Poisson process per vehicle).
    speed_change_hz: float = between(0.0, 0.0, 100.0)
    # Who drives the vehicles that do not learn: the paper's random predefined speeds in
    # their lane, IDM car-following with MOBIL lane changes ([idm], [mobil]), or traffic
    # that SUMO drove, replayed from a floating car data file ("fcd", fcd_file).
    policy: str = field(default="random_speed", metadata={"choices": TRAFFIC_POLICIES})
    fcd_file: str = ""

    def _check(self) -> None:
        if not isinstance(self.fcd_file, str):
            self._fail("fcd_file", self.fcd_file, "expected the path of a SUMO FCD file (a string)")
        if (self.policy == "fcd") != bool(self.fcd_file):
            self._fail("fcd_file", self.fcd_file, "traffic.policy = \"fcd\" needs a traffic.fcd_file, and only it "
                       "takes one")
        if self.speed_min_mps > self.speed_max_mps:
            self._fail("speed_min_mps", self.speed_min_mps,
                       f"must not exceed traffic.speed_max_mps = {self.speed_max_mps}")

    def lane_need_m(self, dt_s: float) -> float:
        """The most road that the gaps of one lane of ``n_per_lane`` vehicles can take: from
        spawn_start_m to the frontmost vehicle for a platoon, between the outermost for spread.

        A safe gap is length + min_gap + max(0, D(v_behind) - D(v_ahead)), D the braking
        distance of eq. (2)-(3); a platoon adds up to gap_extra_max to each vehicle's place,
        the first's included. The positive parts
        of the differences along a lane sum to at most one D(speed_max) - D(speed_min) per
        descent, and descents alternate with ascents: at most ceil((n - 1) / 2) of them.
        """
        def stop_m(v: float) -> float:  # as world.kinematics.stopping_distance_m
            k = math.floor(v / (self.accel_mps2 * dt_s))
            return dt_s * (k * v - 0.5 * self.accel_mps2 * dt_s * k * k + 0.5 * (v - k * self.accel_mps2 * dt_s))
        pairs = max(self.n_per_lane - 1, 0)
        extra_m = self.n_per_lane * self.gap_extra_max_m if self.placement == "platoon" else 0.0
        return extra_m + pairs * (self.length_m + self.min_gap_m) + (pairs + 1) // 2 * (
            stop_m(self.speed_max_mps) - stop_m(self.speed_min_mps))


@dataclass(frozen=True)
class Ego(_Section):
    """The learning vehicles: ``ego_0`` starts at ``start_x_m``, ``ego_k`` ``k * spacing_m`` behind."""

    section: ClassVar[str] = "ego"
    count: int = between(1, 1, 10_000)
    start_x_m: float = between(0.0, 0.0, 1e8)
    start_lane: int = between(1, 1, 16)
    start_speed_mps: float = between(20.0, 0.0, 100.0)
    v_max_mps: float = between(30.0, 0.1, 100.0)
    accel_mps2: float = between(1.0, 0.01, 20.0)
    length_m: float = between(5.0, 0.1, 50.0)
    spacing_m: float = between(30.0, 0.0, 1e6)

    def _check(self) -> None:
        if self.start_speed_mps > self.v_max_mps:
            self._fail("start_speed_mps", self.start_speed_mps,
                       f"must not exceed ego.v_max_mps = {self.v_max_mps}")
        if self.count > 1 and self.spacing_m < self.length_m:
            self._fail("spacing_m", self.spacing_m, f"must be at least ego.length_m = {self.length_m} with "
                       f"ego.count = {self.count}: the egos would start inside one another")


@dataclass(frozen=True)
class Observation(_Section):
    """Eq. (1), (4), (5): D_i = round(dx N_D / x_max), V_i = round(dv N_V / v_i,max).

    ``kind`` names a registered observation kind (``marl_highway.observations``); the other
    fields are the parameters of the built-in kinds."""

    section: ClassVar[str] = "observation"
    kind: str = field(default="paper", metadata={"choices": OBSERVATION_KINDS})
    n_d: int = between(10, 1, 10_000)
    n_v: int = between(5, 1, 10_000)
    x_max_m: float = between(100.0, 0.1, 1e6)
    # "absolute" is eq. (1) as printed; "signed" keeps whether the other is faster or slower.
    relative_speed: str = one_of("absolute", "signed")
    # kinematic only: every feature divided by its bound, into [-1, 1] (as highway-env's "normalize")
    normalised: bool = False

    def _check(self) -> None:
        if self.normalised and self.kind != "kinematic":
            self._fail("normalised", self.normalised, "applies to observation.kind = \"kinematic\" (the paper's "
                       "observation is discrete)")


@dataclass(frozen=True)
class Reward(_Section):
    """Eq. (6): r = collision_reward on collision, else -speed_weight (v - v_max)^2."""

    section: ClassVar[str] = "reward"
    collision_reward: float = between(-100.0, -1e9, 1e9)
    speed_weight: float = between(10.0, 0.0, 1e9)
    # "normalised": (v - v_max) / v_max, so a crash costs more than any speed deficit;
    # "mps": eq. (6) literally in m/s, where 10 m/s too slow costs -1000, ten crashes.
    speed_units: str = one_of("normalised", "mps")


@dataclass(frozen=True)
class Episode(_Section):
    section: ClassVar[str] = "episode"
    max_steps: int = between(1000, 1, 100_000_000)
    on_collision: str = one_of("terminate", "continue")


@dataclass(frozen=True)
class Comms(_Section):
    """The V2V communication layer each agent observes the road through.

    ``ground_truth``: no messages, every vehicle known exactly (the comms-off baseline).
    Other models send beacons through a channel; ``range_m`` cuts off any model. The
    ``channel`` table holds the model's own parameters, passed through to
    ``comms.make_channel`` (its dataclass fields: e.g. ``loss`` of bernoulli,
    ``tx_power_dbm`` of winner_b1); a parameter the model lacks is refused.
    """

    section: ClassVar[str] = "comms"
    model: str = field(default="ground_truth", metadata={"choices": lambda: ("ground_truth", *comms.MODELS)})
    channel: dict = field(default_factory=dict)
    range_m: float = between(INF, 0.0, INF)
    latency_s: float = between(0.0, 0.0, 60.0)
    jitter_s: float = between(0.0, 0.0, 60.0)        # extra delay ~ U(0, jitter_s)
    beacon_hz: float = between(INF, 1e-6, INF)       # inf: every step (at most one beacon per step)
    max_age_s: float = between(2.0, 0.0, INF)
    sensor_range_m: float = between(0.0, 0.0, 1e5)   # vehicles this close are known exactly; 0: no sensors
    dead_reckoning: bool = False                     # extrapolate heard positions by v * age
    metrics: bool = False                            # track AoI, position error, delivery by distance
    # Market penetration: the share of vehicles with V2X, drawn per episode; the others
    # neither send nor receive (sensors still see them). Egos are equipped unless egos_equipped = false.
    penetration: float = between(1.0, 0.0, 1.0)
    egos_equipped: bool = True
    # Collective perception (CPM-like): each equipped vehicle's beacon also carries what its
    # sensors see (every vehicle within sensor_range_m, equipped or not, as sensed now), so
    # vehicles without V2X become known through those with it.
    cpm: bool = False
    # Channel load (comms.load): every vehicle's channel busy ratio from the transmitters
    # within sense_range_m; with interference, hidden terminals destroy packets; with
    # dcc = "reactive", ETSI's reactive congestion control sets each one's beacon interval.
    channel_load: bool = False
    interference: bool = False
    dcc: str = one_of("off", "reactive")
    sense_range_m: float = between(INF, 1.0, INF)    # carrier sense and interference range
    packet_bytes: int = between(300, 1, 100_000)     # a CAM-sized beacon
    data_rate_mbps: float = between(6.0, 0.1, 1000.0)  # ITS-G5's default rate on a 10 MHz channel
    phy_overhead_us: float = between(40.0, 0.0, 10_000.0)  # 802.11p preamble + SIGNAL at 10 MHz

    def _check(self) -> None:
        if not isinstance(self.channel, dict):
            self._fail("channel", self.channel, "expected a table of the channel model's parameters")
        if self.model == "ground_truth":
            if self.channel:
                self._fail("channel", self.channel, "comms.model = 'ground_truth' has no channel; set comms.model too")
        else:
            if "range_m" in self.channel:
                self._fail("channel.range_m", self.channel["range_m"], "the range cuts off every model: set "
                           "comms.range_m")
            try:
                self.make_channel()
            except ValueError as err:  # the model's own check, named as the scenario's field
                where = "comms.range_m" if str(err).startswith("range_m") else "comms.channel."
                raise ValueError(f"{where}{str(err).removeprefix('range_m')}") from None
        if self.cpm and self.model == "ground_truth":
            self._fail("cpm", self.cpm, "comms.model = 'ground_truth' sends nothing to carry perceived objects")
        if self.cpm and self.sensor_range_m == 0:
            self._fail("cpm", self.cpm, "collective perception shares what the sensors see: set comms.sensor_range_m "
                       "> 0 too")
        if self.cpm and (self.latency_s or self.jitter_s):
            self._fail("cpm", self.cpm, f"perceived objects travel with beacons that land in the step they are sent: "
                       f"comms.latency_s = {self.latency_s} and comms.jitter_s = {self.jitter_s} must be 0")
        if (self.interference or self.dcc != "off") and not self.channel_load:
            self._fail("channel_load", self.channel_load, "interference and dcc act on the channel's load: "
                       "set comms.channel_load = true too")
        if self.channel_load and self.model == "ground_truth":
            self._fail("channel_load", self.channel_load, "comms.model = 'ground_truth' sends nothing to load a "
                       "channel with")

    def make_channel(self):
        """The channel this section describes (None for ground truth); one per network, as
        a channel may keep per-link state."""
        if self.model == "ground_truth":
            return None
        return comms.make_channel(self.model, range_m=self.range_m, **self.channel)


@dataclass(frozen=True)
class Idm(_Section):
    """Intelligent Driver Model (Treiber, Hennecke & Helbing 2000), for ``traffic.policy = "idm_mobil"``:
    a = a_max [1 - (v / v0)^delta - (s* / s)^2], s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b))).

    The desired speed v0 of each vehicle is its random predefined speed. Defaults are
    Treiber & Kesting's highway values (Traffic Flow Dynamics, 2013); ``max_brake_mps2``
    caps the emergency braking IDM may ask for (about 0.9 g).
    """

    section: ClassVar[str] = "idm"
    max_accel_mps2: float = between(1.0, 0.01, 20.0)
    comfort_brake_mps2: float = between(1.5, 0.01, 20.0)
    time_headway_s: float = between(1.5, 0.0, 10.0)
    min_gap_m: float = between(2.0, 0.0, 100.0)
    delta: float = between(4.0, 0.1, 20.0)
    max_brake_mps2: float = between(9.0, 0.01, 30.0)


@dataclass(frozen=True)
class Mobil(_Section):
    """MOBIL lane changes (Kesting, Treiber & Helbing 2007), symmetric rule: change to an
    adjacent lane when the new follower need not brake harder than ``safe_brake_mps2`` and
    own gain + politeness * (followers' gains) exceeds ``threshold_mps2``."""

    section: ClassVar[str] = "mobil"
    politeness: float = between(0.5, 0.0, 10.0)
    safe_brake_mps2: float = between(4.0, 0.0, 30.0)
    threshold_mps2: float = between(0.1, 0.0, 20.0)


SECTIONS: dict[str, type[_Section]] = {
    "road": Road,
    "traffic": Traffic,
    "ego": Ego,
    "observation": Observation,
    "reward": Reward,
    "episode": Episode,
    "comms": Comms,
    "idm": Idm,
    "mobil": Mobil,
}


@dataclass(frozen=True)
class Scenario(_Section):
    """A whole scenario; ``dt_s`` is the sampling time step of eq. (2)-(3)."""

    name: str = "custom"
    description: str = ""
    dt_s: float = between(1.0, 1e-4, 60.0)
    road: Road = field(default_factory=Road)
    traffic: Traffic = field(default_factory=Traffic)
    ego: Ego = field(default_factory=Ego)
    observation: Observation = field(default_factory=Observation)
    reward: Reward = field(default_factory=Reward)
    episode: Episode = field(default_factory=Episode)
    comms: Comms = field(default_factory=Comms)
    idm: Idm = field(default_factory=Idm)
    mobil: Mobil = field(default_factory=Mobil)

    def _check(self) -> None:
        for key, cls in SECTIONS.items():
            if not isinstance(getattr(self, key), cls):
                raise ValueError(f"{key} = {getattr(self, key)!r}: expected a {cls.__name__} section")
        if self.ego.start_x_m >= self.road.finish_m:
            raise ValueError(f"ego.start_x_m = {self.ego.start_x_m}: must be below road.finish_m = "
                             f"{self.road.finish_m}, or the episode is over before it starts")
        if self.ego.start_lane > self.road.lanes:
            raise ValueError(f"ego.start_lane = {self.ego.start_lane}: allowed range is [1, {self.road.lanes}]"
                             f" (road.lanes = {self.road.lanes})")
        ego_front_m = self.ego.start_x_m + self.traffic.length_m + self.traffic.min_gap_m
        if self.traffic.n_per_lane and self.traffic.spawn_start_m < ego_front_m:
            raise ValueError(f"traffic.spawn_start_m = {self.traffic.spawn_start_m}: must be at least "
                             f"{ego_front_m} (ego.start_x_m + traffic.length_m + traffic.min_gap_m), "
                             "so that traffic starts ahead of the egos")
        t = self.traffic
        if t.n_per_lane and t.spawn_start_m >= self.road.length_m:
            raise ValueError(f"traffic.spawn_start_m = {t.spawn_start_m}: must be below road.length_m = "
                             f"{self.road.length_m}, or the traffic starts off the road")
        if t.placement == "platoon" and t.n_per_lane:
            end_m = t.spawn_start_m + t.lane_need_m(self.dt_s)
            if end_m > self.road.length_m:
                raise ValueError(f"traffic.n_per_lane = {t.n_per_lane}: a platoon of them from traffic.spawn_start_m"
                                 f" = {t.spawn_start_m} may reach {end_m:.0f} m, past road.length_m = "
                                 f"{self.road.length_m}; use a longer road, a smaller traffic.gap_extra_max_m"
                                 " or fewer vehicles")
        if t.placement == "spread" and t.n_per_lane:
            span_m, need_m = self.road.finish_m - t.spawn_start_m, t.lane_need_m(self.dt_s)
            if span_m < need_m:
                raise ValueError(f"traffic.n_per_lane = {t.n_per_lane}: too many to spread over "
                                 f"[traffic.spawn_start_m, road.finish_m] = [{t.spawn_start_m}, {self.road.finish_m}]"
                                 f" ({span_m:g} m): their safe gaps may need {need_m:.0f} m; use "
                                 "traffic.placement = \"platoon\" or fewer vehicles")

    @property
    def n_vehicles(self) -> int:
        return self.ego.count + self.traffic.n_per_lane * self.road.lanes

    @property
    def v_cap_mps(self) -> float:
        """The fastest any vehicle may drive: the bound of speeds in observations and state."""
        return max(self.ego.v_max_mps, self.traffic.speed_max_mps)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (TOML/JSON-ready) that ``from_dict`` turns back into an equal Scenario."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        data = dict(data)
        top = {f.name for f in dataclasses.fields(cls)} - set(SECTIONS)
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in SECTIONS:
                if not isinstance(value, dict):
                    raise ValueError(f"{key} = {value!r}: expected a table of fields")
                kwargs[key] = _build_section(SECTIONS[key], key, value)
            elif key in top:
                kwargs[key] = value
            else:
                allowed = ", ".join(sorted(top | set(SECTIONS)))
                raise ValueError(f"unknown key {key!r} in scenario: allowed keys are {allowed}")
        return cls(**kwargs)

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with ``section={field: value}`` or ``"section.field"=value`` overrides applied."""
        return Scenario.from_dict(merge_overrides(self.to_dict(), overrides))


def _build_section(cls: type[_Section], key: str, values: dict[str, Any]) -> _Section:
    names = {f.name for f in dataclasses.fields(cls)}
    for name in values:
        if name not in names:
            raise ValueError(f"unknown key {key}.{name!s}: allowed keys are {', '.join(sorted(names))}")
    return cls(**values)


def merge_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge overrides into raw scenario data: nested tables merge, dotted keys address a
    field (``"comms.latency_s"``) or a field of a table in a section (``"comms.channel.loss"``)."""
    merged = _merged(data, {})
    for key, value in overrides.items():
        *path, name = key.split(".")
        table = merged
        for depth, part in enumerate(path):
            inner = table.setdefault(part, {})
            if not isinstance(inner, dict):
                raise ValueError(f"unknown key {key!r}: {'.'.join(path[:depth + 1])!r} is not a table")
            table = inner
        if isinstance(value, dict) and isinstance(table.get(name), dict):
            table[name] = _merged(table[name], value)
        else:
            table[name] = value
    return merged


def _merged(under: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``under`` with ``over`` on top, tables merged at every depth; neither is changed."""
    out = {k: _merged(v, {}) if isinstance(v, dict) else v for k, v in under.items()}
    for k, v in over.items():
        out[k] = _merged(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
