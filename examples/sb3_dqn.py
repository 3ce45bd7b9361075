"""Stable-Baselines3's DQN drives ego_0 through the Gymnasium single-agent view.

Needs the optional extra:  pip install -e '.[sb3]'      (Stable-Baselines3 and torch)

    python examples/sb3_dqn.py

The other vehicles follow their scripted policy; DQN sees the paper's state as a
float vector (kinematic observation) and picks one of the six Table I actions.
"""

import numpy as np
from stable_baselines3 import DQN

import marl_highway

env = marl_highway.single_agent_env("paper-n5", agent="ego_0", observation={"kind": "kinematic"})
model = DQN("MlpPolicy", env, learning_starts=500, buffer_size=20_000, exploration_fraction=0.3,
            target_update_interval=500, seed=0, verbose=0)
model.learn(total_timesteps=5_000)

returns, crashes = [], 0
for episode in range(10):
    obs, info = env.reset(seed=1000 + episode)
    total, done = 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total, done = total + reward, terminated or truncated
    returns.append(total)
    crashes += info["collision"]
print(f"DQN after 5,000 steps: mean return {np.mean(returns):.1f} over 10 test episodes, {crashes} ended in a crash")
