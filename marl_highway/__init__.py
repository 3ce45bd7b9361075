"""marl-highway: a PettingZoo multi-agent highway of connected vehicles.

>>> import marl_highway
>>> env = marl_highway.parallel_env("paper-n5")       # ParallelEnv, every vehicle an agent
>>> aec = marl_highway.env("paper-n5")                # the AEC form
>>> batch = marl_highway.batched_env("paper-n5", 1024)  # 1024 highways as arrays, one compiled call a step
>>> vec = marl_highway.vector_env("paper-n5", 1024)     # ego_0 of each as a gymnasium VectorEnv
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from pettingzoo.utils import wrappers as pz_wrappers
from pettingzoo.utils.conversions import parallel_to_aec

import comms
from comms._cache import drop_stale

# Compiled code here inlines comms': its caches are stale when either package's sources changed.
drop_stale(Path(__file__).parent, [Path(__file__).parent, Path(comms.__file__).parent])

from .env import HighwayEnv  # noqa: E402  (after the caches are checked)
from . import policies  # noqa: E402,F401  (the traffic policies register as scenario choices)

try:
    __version__ = version("marl-highway")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0+unknown"

raw_env = HighwayEnv


def parallel_env(scenario: Any = "paper-n5", render_mode: str | None = None, **overrides: Any) -> HighwayEnv:
    """The PettingZoo ``ParallelEnv`` of a scenario (name, TOML path or Scenario) with overrides."""
    return HighwayEnv(scenario, render_mode=render_mode, **overrides)


def single_agent_env(scenario: Any = "paper-n5", agent: str = "ego_0", render_mode: str | None = None,
                     **overrides: Any):
    """A Gymnasium ``Env`` of one vehicle, the others scripted (for single-agent libraries)."""
    from .single_agent import SingleAgentEnv

    return SingleAgentEnv(scenario, agent=agent, render_mode=render_mode, **overrides)


def batched_env(scenario: Any = "paper-n5", num_envs: int = 1, **overrides: Any):
    """B highways as arrays (B, N, ...), stepped in one compiled call (``marl_highway.batched``)."""
    from .batched import BatchedEnv

    return BatchedEnv(scenario, num_envs, **overrides)


def vector_env(scenario: Any = "paper-n5", num_envs: int = 1, agent: str = "ego_0", **overrides: Any):
    """``agent`` of B highways as a ``gymnasium.vector.VectorEnv``, the others scripted (``marl_highway.vector``)."""
    from .vector import HighwayVectorEnv

    return HighwayVectorEnv(scenario, num_envs, agent=agent, **overrides)


def env(scenario: Any = "paper-n5", render_mode: str | None = None, **overrides: Any):
    """The AEC form: ``parallel_to_aec`` with PettingZoo's usual bound and order checks."""
    aec = parallel_to_aec(parallel_env(scenario, render_mode=render_mode, **overrides))
    return pz_wrappers.OrderEnforcingWrapper(pz_wrappers.AssertOutOfBoundsWrapper(aec))


from .registration import register_all  # noqa: E402

register_all()

__all__ = ["HighwayEnv", "__version__", "batched_env", "env", "parallel_env", "raw_env", "single_agent_env",
           "vector_env"]
