"""Stepping an env with a policy per agent; scripted traffic acts for all its agents at once."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .env import HighwayEnv
from .policies import traffic_policy


class ScriptedDriver:
    """Drives every agent not in ``learners`` with one call per step of the scenario's traffic policy."""

    def __init__(self, env: HighwayEnv, learners: set[str]):
        unknown = set(learners) - set(env.possible_agents)
        if unknown:
            raise ValueError(f"policies given for unknown agents {sorted(unknown)}; "
                             f"agents are {env.possible_agents[0]} .. {env.possible_agents[-1]}")
        self.env, self.policy = env, traffic_policy(env.scenario)
        self.agents = [a for a in env.possible_agents if a not in learners]
        self.index = np.array([env.agent_index[a] for a in self.agents], dtype=np.int64)

    def reset(self) -> None:
        """Call after ``env.reset``: the policy draws from the episode's ``env.traffic_stream``."""
        self.policy.reset(self.env.world, self.index, self.env.traffic_stream)

    def actions(self) -> dict[str, int]:
        """Actions of the scripted agents still live (another ego may have finished)."""
        acts = dict(zip(self.agents, self.policy.act(self.env.world, self.index).tolist()))
        if len(self.env.agents) < len(self.env.possible_agents):
            live = set(self.env.agents)
            acts = {a: v for a, v in acts.items() if a in live}
        return acts


@dataclass
class EpisodeSummary:
    steps: int = 0
    collisions: dict[str, int] = field(default_factory=dict)
    returns: dict[str, float] = field(default_factory=dict)
    distance_m: dict[str, float] = field(default_factory=dict)


def run_episode(env: HighwayEnv, policies: Mapping[str, Callable] | None = None, seed: int | None = None,
                on_step: Callable[[dict, dict, dict, dict, dict], None] | None = None) -> EpisodeSummary:
    """Run one episode; ``policies[agent]`` is a callable ``obs -> action``, every other
    agent is driven by the scripted ``RandomSpeedPolicy``."""
    policies = dict(policies or {})
    driver = ScriptedDriver(env, set(policies))
    obs, _ = env.reset(seed=seed)
    driver.reset()
    summary = EpisodeSummary(collisions=dict.fromkeys(env.possible_agents, 0),
                             returns=dict.fromkeys(env.possible_agents, 0.0))
    while env.agents:
        actions = driver.actions()
        live = set(env.agents)
        actions.update((a, p(obs[a])) for a, p in policies.items() if a in live)
        obs, rew, term, trunc, info = env.step(actions)
        summary.steps += 1
        for a, r in rew.items():
            summary.returns[a] += r
            summary.collisions[a] += info[a]["collision"]
        if on_step is not None:
            on_step(obs, rew, term, trunc, info)
    summary.distance_m = dict(zip(env.possible_agents, (env.world.x_m - env.start_x_m).tolist()))
    return summary
