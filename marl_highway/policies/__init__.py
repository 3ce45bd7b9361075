"""Scripted drivers for the vehicles that do not learn."""

from .random_speed import RandomSpeedPolicy

__all__ = ["RandomSpeedPolicy"]
