"""The traffic policies' protocol and registry (see the package's docstring)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from scenarios import Scenario
from scenarios.config import TRAFFIC_POLICIES

from ..registry import Registry


class TrafficPolicy(Protocol):
    """What a traffic policy may do, and when it is called.

    - ``__init__(scenario)``: read what it needs from the scenario (and files it names).
    - ``reset(world, vehicles, rng)``: called after ``HighwayEnv.reset`` (``ScriptedDriver.reset``
      does), once the episode's world exists; ``vehicles`` are the world indices it drives, and
      every random draw comes from ``rng`` (the env's ``traffic_stream``), so episodes repeat.
    - ``act(world, vehicles)``: one Table I action per vehicle, in order, for the vehicles still
      on the road, from the world as it stands before the step. It may write one thing into the
      world: ``world.f[ACCEL]`` of its own vehicles, the magnitude the step applies to their
      accelerate and decelerate actions (IDM does; the others leave the scenario's). It never
      moves a vehicle: the env's step does, for everyone at once.
    """

    def __init__(self, scenario: Scenario) -> None: ...

    def reset(self, world, vehicles: np.ndarray, rng) -> None: ...

    def act(self, world, vehicles: np.ndarray) -> np.ndarray: ...


POLICIES = Registry("traffic.policy", TRAFFIC_POLICIES)
register = POLICIES.register  # @register("name") on a class that keeps the protocol


def traffic_policy(scenario: Scenario) -> TrafficPolicy:
    """The scripted driver that ``traffic.policy`` names."""
    return POLICIES.build(scenario.traffic.policy, scenario)
