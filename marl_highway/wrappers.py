"""Fixed-population view of the env, for libraries that need every agent in every step.

``black_death(env)``: agents that finished stay in the dicts with a zero observation,
reward 0 and no done flag until the episode ends, when every agent is done (the step
an agent finished in still carries its last real observation, reward and info). This is
what SuperSuit's ``pettingzoo_env_to_vec_env_v1`` needs (one vector slot per possible
agent). SuperSuit's own ``black_death_v3`` is not usable here: it accepts Box spaces
only, and in SuperSuit 3.11 it never reports the end of an episode whose agents are
truncated rather than terminated and truncated (fixed upstream in SuperSuit PR #265,
after that release).
"""

from __future__ import annotations

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper


class black_death(BaseParallelWrapper):  # noqa: N801 (PettingZoo's wrapper naming)
    """``env`` with all ``possible_agents`` live until the episode ends (see module doc)."""

    def __init__(self, env):
        super().__init__(env)
        self._zeros = {a: np.zeros(env.observation_space(a).shape, env.observation_space(a).dtype)
                       for a in env.possible_agents}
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
