"""Scripted drivers for the vehicles that do not learn.

A policy has ``reset(world, vehicles, rng)`` (a Generator, or a function that makes one,
called when it first draws) and ``act(world, vehicles) -> actions`` (Table I, one per
vehicle, in one call for all of them). ``TrafficPolicy`` writes the rules down;
``@register("name")`` makes ``traffic.policy = "name"`` a scenario's choice. Every module
of this package is imported with it, so a new policy is a new file here.
"""

import importlib
import pkgutil

from .base import POLICIES, TrafficPolicy, register, traffic_policy

for _module in pkgutil.iter_modules(__path__):  # every policy of this package registers itself
    if _module.name != "base":
        importlib.import_module(f"{__name__}.{_module.name}")

from .fcd import FcdPolicy  # noqa: E402  (each registered above; named here for imports)
from .idm_mobil import IdmMobilPolicy  # noqa: E402
from .random_speed import RandomSpeedPolicy  # noqa: E402

__all__ = ["POLICIES", "FcdPolicy", "IdmMobilPolicy", "RandomSpeedPolicy", "TrafficPolicy", "register",
           "traffic_policy"]
