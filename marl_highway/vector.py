"""
# marl_highway_vector_v0: one agent of B highways as a Gymnasium ``VectorEnv``

| | |
|---|---|
| Observations | (B, 4L) int64: ``agent``'s paper observation (``single_observation_space``) |
| Actions | (B,) Table I codes (``single_action_space = Discrete(3L)``) |
| Rewards, terminations, truncations | (B,): ``agent``'s, as ``single_agent_env`` gives them |
| Autoreset | same step (``metadata["autoreset_mode"]``): ``infos["final_obs"]`` (B, 4L) with ``infos["_final_obs"]`` |
| Version | v0: initial release |

Every other vehicle is driven inside the compiled call by the scenario's random-speed
policy (other egos too), and an episode ends when ``agent`` is done or the episode is
truncated, as in ``single_agent_env``. Only ``agent``'s neighbour table is kept.
The arrays returned are the env's own buffers, overwritten by the next step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import scenarios

from .batched import BatchedEnv
from .env import HighwayEnv


class HighwayVectorEnv(VectorEnv):
    """See the module docstring (env card)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, scenario: Any = "paper-n5", num_envs: int = 1, agent: str = "ego_0", threads: int = 1,
                 **overrides: Any):
        sc = scenarios.load(scenario, **overrides)
        names = HighwayEnv.agent_names(sc)
        if agent not in names:
            raise ValueError(f"agent = {agent!r}: allowed values are {names[0]} .. {names[-1]}")
        self.batch = BatchedEnv(sc, num_envs, scripted=[a for a in names if a != agent], observers=[agent],
                                focus=agent, threads=threads)
        self.agent, self._k = agent, names.index(agent)
        self.num_envs = self.batch.num_envs
        self.single_observation_space = self.batch.single_observation_space
        self.single_action_space = self.batch.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._actions = np.zeros((self.num_envs, len(names)), np.int64)
        self._action = self._actions[:, self._k]  # (a view made once: writing into it is a step's one copy)
        self.render_mode = None
        # Views of the batch's buffers, made once: a step returns them as they are.
        b, k = self.batch, self._k
        self._obs, self._reward = b._obs[:, k], b._reward[:, k]
        self._terminated, self._truncated = b._terminated[:, k], b._truncated[:, k]
        self._info = {name: (a if name == "_final_obs" else a[:, k]) for name, a in b._info.items()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.batch.reset(seed=seed, options=options)
        return self._obs, self._info

    def step(self, actions):
        a = np.asarray(actions)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions: shape {a.shape}; this env takes ({self.num_envs},), one per highway")
        self._action[...] = a
        self.batch.step(self._actions)
        return self._obs, self._reward, self._terminated, self._truncated, self._info

    def close_extras(self, **kwargs) -> None:
        self.batch.close()
