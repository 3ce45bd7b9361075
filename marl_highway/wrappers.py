"""Views of the env that other libraries need.

``scripted_others(env, learners)``: a ParallelEnv of just the ``learners``; every other
vehicle is driven by the scenario's traffic policy inside it. For RLlib (map only the
learning vehicles to policies) and any library that should not see scripted traffic.

``black_death(env)``: agents that finished stay in the dicts with a zero observation (clipped into the space),
reward 0 and no done flag until the episode ends, when every agent is done (the step
an agent finished in still carries its last real observation, reward and info). This is
what SuperSuit's ``pettingzoo_env_to_vec_env_v1`` needs (one vector slot per possible
agent). SuperSuit's own ``black_death_v3`` is not usable here: it accepts Box spaces
only, and in SuperSuit 3.11 it never reports the end of an episode whose agents are
truncated rather than terminated and truncated (fixed upstream in SuperSuit PR #265,
after that release).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils.wrappers import BaseParallelWrapper

from .env import HighwayEnv
from .runner import ScriptedDriver


class scripted_others(ParallelEnv):  # noqa: N801 (PettingZoo's wrapper naming)
    """``env`` seen by ``learners`` only; the other vehicles drive themselves (see module doc).

    Its episode ends when no learner is left on the road.
    """

    def __init__(self, env: HighwayEnv, learners: Iterable[str]):
        learners = set(learners)
        unknown = sorted(learners - set(env.possible_agents))
        if unknown or not learners:
            raise ValueError(f"learners = {sorted(learners)!r}: expected names among {env.possible_agents[0]} .. "
                             f"{env.possible_agents[-1]}" + (f"; unknown: {unknown}" if unknown else ""))
        self.env = env
        self.possible_agents = [a for a in env.possible_agents if a in learners]
        self.observation_spaces = {a: env.observation_space(a) for a in self.possible_agents}
        self.action_spaces = {a: env.action_space(a) for a in self.possible_agents}
        self.metadata, self.render_mode = env.metadata, env.render_mode
        self.driver = ScriptedDriver(env, learners)
        self.agents: list[str] = []

    @property
    def unwrapped(self) -> HighwayEnv:
        return self.env

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.driver.reset()
        self.agents = self.possible_agents[:]
        return {a: obs[a] for a in self.agents}, {a: infos[a] for a in self.agents}

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended: call reset() first")
        mine = set(self.possible_agents)
        for a in actions:
            if a not in mine:
                what = "which is scripted here" if a in self.env.agent_index else "an unknown agent"
                raise ValueError(f"action given for {a!r}, {what}; learners: {self.agents}")
        acts = self.driver.actions()
        acts.update(actions)
        out = self.env.step(acts)
        here = self.agents
        self.agents = [a for a in here if a in self.env.agents]
        return tuple({a: d[a] for a in here} for d in out)

    def render(self):
        return self.env.render()

    def close(self):
        self.env.close()

    def state(self):
        return self.env.state()


class black_death(BaseParallelWrapper):  # noqa: N801 (PettingZoo's wrapper naming)
    """``env`` with all ``possible_agents`` live until the episode ends (see module doc)."""

    def __init__(self, env):
        super().__init__(env)
        self._zeros = {a: _dead_observation(env.observation_space(a)) for a in env.possible_agents}
        self.agents: list[str] = []

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = self.env.possible_agents[:]
        return {a: obs.get(a, self._zeros[a]) for a in self.agents}, infos

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended: call reset() first")
        live = self.env.agents
        obs, rew, term, trunc, info = self.env.step({a: actions[a] for a in live})
        over = not self.env.agents
        agents = self.agents
        out = ({a: obs[a] if a in obs else self._zeros[a].copy() for a in agents},
               {a: rew.get(a, 0.0) for a in agents},
               {a: over and term.get(a, True) for a in agents},  # the dead stay in, undone, till the end
               {a: over for a in agents},
               {a: info.get(a, {}) for a in agents})
        if over:
            self.agents = []
        return out


def _dead_observation(space) -> np.ndarray:
    """Zeros, clipped into the space (a Box whose lane field starts at 1 does not hold 0)."""
    zeros = np.zeros(space.shape, space.dtype)
    return np.clip(zeros, space.low, space.high).astype(space.dtype) if hasattr(space, "low") else zeros
