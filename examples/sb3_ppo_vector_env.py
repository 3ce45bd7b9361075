"""Stable-Baselines3's PPO on ``vector_env``, through a small VecEnv adapter.

Needs the optional extra:  pip install -e '.[sb3]'      (Stable-Baselines3 and torch)

    python examples/sb3_ppo_vector_env.py

SB3 keeps the observations it is handed, so the adapter copies them (the vector env
returns its own buffers), and it hands SB3 each ended episode's last observation as
``terminal_observation``, which the vector env keeps in ``final_obs`` (same-step autoreset).
"""

import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

import marl_highway


class HighwayVecEnv(VecEnv):
    """A ``marl_highway.vector_env`` as SB3's VecEnv."""

    def __init__(self, envs):
        self.envs = envs
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
        self._actions = np.zeros(envs.num_envs, np.int64)

    def reset(self):
        obs, _ = self.envs.reset(seed=self._seeds[0] if self._seeds else None)
        self._reset_seeds()
        return obs.copy()

    def step_async(self, actions):
        self._actions[:] = actions

    def step_wait(self):
        obs, reward, term, trunc, info = self.envs.step(self._actions)
        done = term | trunc
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            infos[i] = {"terminal_observation": info["final_obs"][i].copy(),
                        "TimeLimit.truncated": bool(trunc[i] and not term[i]), "collision": bool(info["collision"][i])}
        return obs.copy(), reward.astype(np.float32), done, infos

    def close(self):
        self.envs.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.envs, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.envs, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self.envs, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        return range(self.num_envs) if indices is None else ([indices] if isinstance(indices, int) else indices)


env = HighwayVecEnv(marl_highway.vector_env("paper-n5", 64, **{"reward.speed_units": "normalised"}))
env.seed(0)
model = PPO("MlpPolicy", env, n_steps=128, batch_size=1024, seed=0, verbose=0)
start = time.perf_counter()
model.learn(total_timesteps=64 * 128 * 8)
learnt_s = time.perf_counter() - start

obs, returns, crashes, total = env.reset(), [], 0, np.zeros(env.num_envs)
while len(returns) < 200:
    action, _ = model.predict(obs, deterministic=True)
    obs, reward, done, infos = env.step(action)
    total += reward
    for i in np.flatnonzero(done):
        returns.append(total[i])
        crashes += infos[i]["collision"]
        total[i] = 0.0
print(f"PPO after {64 * 128 * 8:,} steps ({learnt_s:.1f} s): mean return {np.mean(returns):.1f} over "
      f"{len(returns)} greedy episodes, {crashes} ended in a crash")
