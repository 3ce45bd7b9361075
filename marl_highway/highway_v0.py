"""PettingZoo-style versioned module: ``from marl_highway import highway_v0``, then
``highway_v0.parallel_env("paper-n5")``, ``highway_v0.env(...)`` (AEC) or ``highway_v0.raw_env``."""

from . import cards, env, parallel_env, raw_env

__doc__ += cards.module_doc()  # the env card, as PettingZoo's env modules carry theirs

__all__ = ["env", "parallel_env", "raw_env"]
