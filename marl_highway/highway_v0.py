"""PettingZoo-style versioned module: ``from marl_highway import highway_v0``, then
``highway_v0.parallel_env("paper-n5")``, ``highway_v0.env(...)`` (AEC) or ``highway_v0.raw_env``."""

from . import env, parallel_env, raw_env

__all__ = ["env", "parallel_env", "raw_env"]
