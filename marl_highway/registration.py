"""Gymnasium ids for every built-in scenario: ``gymnasium.make("marl_highway/paper-n5-v0")``
is its single-agent view (``agent="ego_0"`` unless given), and
``gymnasium.make_vec("marl_highway/paper-n5-v0", num_envs, vectorization_mode="vector_entry_point")``
its batched ``vector_env``."""

from __future__ import annotations

import gymnasium

import scenarios

NAMESPACE, VERSION = "marl_highway", 0


def env_id(scenario: str) -> str:
    return f"{NAMESPACE}/{scenario}-v{VERSION}"


def register_all() -> list[str]:
    """Register (once) and return the ids."""
    ids = []
    for name in scenarios.names():
        ids.append(env_id(name))
        if ids[-1] not in gymnasium.registry:
            gymnasium.register(ids[-1], entry_point="marl_highway.single_agent:SingleAgentEnv",
                               vector_entry_point="marl_highway.vector:HighwayVectorEnv", kwargs={"scenario": name})
    return ids
