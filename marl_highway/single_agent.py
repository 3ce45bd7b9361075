"""A Gymnasium view of one vehicle: the others drive by their scripted policy.

Any single-agent library (Stable-Baselines3 and friends) can train this as it is:
``single_agent_env("paper-n5", agent="ego_0")`` passes ``gymnasium.utils.env_checker``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from .env import HighwayEnv
from .runner import ScriptedDriver


class SingleAgentEnv(gym.Env):
    """``agent``'s observation, action space, reward and episode end; everyone else is
    driven by ``RandomSpeedPolicy`` (other egos too). The episode ends when ``agent``
    is terminated or truncated."""

    def __init__(self, scenario: Any = "paper-n5", agent: str = "ego_0", render_mode: str | None = None,
                 **overrides: Any):
        self.env = HighwayEnv(scenario, render_mode=render_mode, **overrides)
        if agent not in self.env.possible_agents:
            raise ValueError(f"agent = {agent!r}: allowed values are {self.env.possible_agents[0]} .. "
                             f"{self.env.possible_agents[-1]}")
        self.agent, self.render_mode = agent, render_mode
        self.metadata = HighwayEnv.metadata
        self.observation_space = self.env.observation_space(agent)
        self.action_space = self.env.action_space(agent)
        self._driver = ScriptedDriver(self.env, {agent})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.env.reset(seed=seed, options=options)
        self._driver.reset()
        return obs[self.agent], infos[self.agent]

    def step(self, action):
        actions = self._driver.actions()
        actions[self.agent] = int(action)
        obs, rew, term, trunc, info = self.env.step(actions)
        a = self.agent
        return obs[a], rew[a], term[a], trunc[a], info[a]

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()
