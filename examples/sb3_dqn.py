"""Stable-Baselines3's DQN drives ego_0 through the Gymnasium single-agent view, against baselines.

Needs the optional extra:  pip install -e '.[sb3]'      (Stable-Baselines3 and torch)

    python examples/sb3_dqn.py

The other vehicles follow their scripted policy; DQN sees the road as a float vector
(kinematic observation) and picks one of the six Table I actions. Rewards are eq. (6) with
the speed deficit relative to v_max (``reward.speed_units = "normalised"``): in m/s a
standing ego earns -9,000 a step, a scale DQN's targets do not take well. The trained
policy and three fixed ones are scored on the same 20 held-out seeds, which training
never saw.
"""

import numpy as np
from stable_baselines3 import DQN

import marl_highway

SETTINGS = {"observation.kind": "kinematic", "reward.speed_units": "normalised"}
HELD_OUT = range(1000, 1020)
ACCELERATE_LANE_1, MAINTAIN_LANE_1 = 0, 2  # Table I


def evaluate(policy, env) -> tuple[float, int, int]:
    """Mean return, crashes and finishes of ``policy(obs) -> action`` over the held-out seeds."""
    returns, crashes, finishes = [], 0, 0
    for seed in HELD_OUT:
        obs, info = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total, done = total + reward, terminated or truncated
        returns.append(total)
        crashes += info["collision"]
        finishes += info["is_success"]
    return float(np.mean(returns)), crashes, finishes


env = marl_highway.single_agent_env("paper-n5", agent="ego_0", **SETTINGS)
model = DQN("MlpPolicy", env, learning_starts=1_000, buffer_size=50_000, exploration_fraction=0.3,
            target_update_interval=500, seed=0, verbose=0)
model.learn(total_timesteps=20_000)

rng = np.random.default_rng(0)
policies = {"DQN (20,000 steps)": lambda obs: int(model.predict(obs, deterministic=True)[0]),
            "random actions": lambda obs: int(rng.integers(6)),
            "keep lane 1, keep speed": lambda obs: MAINTAIN_LANE_1,
            "accelerate in lane 1": lambda obs: ACCELERATE_LANE_1}
print(f"{'policy':<26} {'mean return':>12} {'crashes':>8} {'finishes':>9}   ({len(HELD_OUT)} held-out seeds)")
for name, policy in policies.items():
    mean, crashes, finishes = evaluate(policy, env)
    print(f"{name:<26} {mean:>12.1f} {crashes:>8} {finishes:>9}")
