"""The channel interface, the registry of models, and the ideal and unit-disk channels.

A model is a dataclass whose fields are its parameters, each with its allowed range
(``param``), registered by ``@model("name")``; ``make_channel(name, **params)`` builds it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

CHANNELS: dict[str, type] = {}
MODELS: list[str] = []  # the names make_channel knows, in the order they registered


def model(name: str):
    """Class decorator: the channel ``make_channel(name)`` builds."""
    def add(cls: type) -> type:
        if name in CHANNELS and CHANNELS[name] is not cls:
            raise ValueError(f"channel model {name!r} is registered already (by {CHANNELS[name].__module__})")
        CHANNELS[name] = cls
        if name not in MODELS:
            MODELS.append(name)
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
