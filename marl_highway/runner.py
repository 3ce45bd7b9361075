"""Stepping an env with a policy per agent: scripted policies act for all their agents at once."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .env import HighwayEnv
from .policies import RandomSpeedPolicy


@dataclass
class EpisodeSummary:
    steps: int = 0
    collisions: dict[str, int] = field(default_factory=dict)
    returns: dict[str, float] = field(default_factory=dict)
    distance_m: dict[str, float] = field(default_factory=dict)


def traffic_policy(env: HighwayEnv) -> RandomSpeedPolicy:
    return RandomSpeedPolicy(env.scenario)


def run_episode(env: HighwayEnv, policies: Mapping[str, object] | None = None, seed: int | None = None,
                scripted: RandomSpeedPolicy | None = None,
                on_step: Callable[[dict, dict, dict, dict, dict], None] | None = None) -> EpisodeSummary:
    """Run one episode; ``policies[agent]`` is a callable ``obs -> action``, every other
    agent is driven by ``scripted`` (a ``RandomSpeedPolicy`` by default)."""
    policies = dict(policies or {})
    unknown = set(policies) - set(env.possible_agents)
    if unknown:
        raise ValueError(f"policies given for unknown agents {sorted(unknown)}")
    scripted = scripted or traffic_policy(env)
    obs, _ = env.reset(seed=seed)
    index = env.agent_index
    script_agents = [a for a in env.agents if a not in policies]
    script_idx = np.array([index[a] for a in script_agents], dtype=np.int64)
    scripted.reset(env.world, script_idx, env.np_random.spawn(1)[0])
    summary = EpisodeSummary(collisions=dict.fromkeys(env.possible_agents, 0),
                             returns=dict.fromkeys(env.possible_agents, 0.0))
    while env.agents:
        live = set(env.agents)
        actions = {a: p(obs[a]) for a, p in policies.items() if a in live}
        actions.update(zip(script_agents, scripted.act(env.world, script_idx).tolist()))
        obs, rew, term, trunc, info = env.step(actions)
        summary.steps += 1
        for a, r in rew.items():
            summary.returns[a] += r
            summary.collisions[a] += info[a]["collision"]
        if on_step is not None:
            on_step(obs, rew, term, trunc, info)
    summary.distance_m = dict(zip(env.possible_agents, (env.world.x_m - env.start_x_m).tolist()))
    return summary
