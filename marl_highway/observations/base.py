"""The observation kinds' interface and registry (see the package's docstring)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from gymnasium import spaces

from scenarios import Scenario
from scenarios.config import OBSERVATION_KINDS

from ..registry import Registry
from ..world import World
from .slots import Slots, table_slots, truth_slots

KINDS = Registry("observation.kind", OBSERVATION_KINDS)
register = KINDS.register  # @register("name") on an ObservationKind subclass


class ObservationKind(ABC):
    """Turns an observer's slots into its observation; owns the observation space.

    Subclasses set ``space`` in ``__init__`` and implement ``encode``. The defaults of
    ``observe_truth`` and ``observe_table`` make the slots, then encode them; a kind may
    replace them with one fused compiled call. ``in_step``: the env's compiled step
    makes this kind itself (only ``paper``); other kinds are observed after it.
    """

    name: ClassVar[str] = ""
    in_step: ClassVar[bool] = False

    def __init__(self, scenario: Scenario):
        self.cfg = scenario.observation
        self.n_slots = 2 * scenario.road.lanes
        self.space: spaces.Box | spaces.MultiDiscrete

    @property
    def width(self) -> int:
        return int(self.space.shape[0])

    @property
    def dtype(self) -> np.dtype:
        return self.space.dtype

    @property
    def feature_names(self) -> list[str]:
        """One short label per entry of an observation (replay pages show them)."""
        return [f"f{i + 1}" for i in range(self.width)]

    @abstractmethod
    def encode(self, own_v_mps: np.ndarray, own_lane: np.ndarray, s: Slots) -> np.ndarray:
        """Observations (observers, width) of observers with speed ``own_v_mps``, 0-based
        lane ``own_lane`` and view ``s``."""

    def observe_truth(self, world: World, observers: np.ndarray) -> np.ndarray:
        """Observations from the ground-truth view."""
        return self.encode(world.v_mps[observers], world.lane[observers], truth_slots(world, observers))

    def observe_table(self, world: World, observers: np.ndarray, table, now_s: float, sensor_range_m: float,
                      dead_reckoning: bool) -> np.ndarray:
        """Observations from each observer's neighbour table and sensors."""
        slots = table_slots(world, table, now_s, observers, sensor_range_m, dead_reckoning)
        return self.encode(world.v_mps[observers], world.lane[observers], slots)


def observation_factory(scenario: Scenario) -> ObservationKind:
    """The kind ``scenario.observation.kind`` names, built for the scenario."""
    return KINDS.build(scenario.observation.kind, scenario)
