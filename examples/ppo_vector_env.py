"""CleanRL-style PPO on ``vector_env``: 256 highways stepped in one compiled call, ego_0 learning.

Needs the optional extra:  pip install torch

    python examples/ppo_vector_env.py

The traffic is scripted inside the call; the ego sees the paper's 8 discretised features
(one-hot encoded here) and picks one of the six Table I actions. Rewards use eq. (6) with
the speed deficit relative to v_max (``reward.speed_units = "normalised"``): in m/s a
standing ego earns -9,000 a step, a scale PPO's value loss does not take well.
The env autoresets in the same step; a truncated episode is bootstrapped from its
``final_obs``.
"""

import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

import marl_highway


@dataclass(frozen=True)
class Args:
    scenario: str = "paper-n5"   # or "paper-n5-lossy": the ego learns through a lossy channel
    num_envs: int = 256          # highways in the batch
    num_steps: int = 64          # rollout length per highway
    iterations: int = 12
    gamma: float = 0.99
    gae_lambda: float = 0.95
    epochs: int = 4
    minibatches: int = 8
    clip: float = 0.2
    lr: float = 3e-4
    seed: int = 0


class Agent(nn.Module):
    def __init__(self, nvec: np.ndarray, n_actions: int):
        super().__init__()
        self.offsets = torch.tensor(np.concatenate([[0], np.cumsum(nvec)[:-1]]))
        self.width = int(nvec.sum())
        self.body = nn.Sequential(nn.Linear(self.width, 128), nn.Tanh(), nn.Linear(128, 128), nn.Tanh())
        self.pi, self.v = nn.Linear(128, n_actions), nn.Linear(128, 1)

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        hot = torch.zeros(obs.shape[0], self.width)
        return hot.scatter_(1, obs.long() + self.offsets, 1.0)

    def value(self, obs):
        return self.v(self.body(self.encode(obs))).squeeze(-1)

    def act(self, obs, action=None):
        h = self.body(self.encode(obs))
        dist = torch.distributions.Categorical(logits=self.pi(h))
        action = dist.sample() if action is None else action
        return action, dist.log_prob(action), dist.entropy(), self.v(h).squeeze(-1)


args = Args()
torch.manual_seed(args.seed)
envs = marl_highway.vector_env(args.scenario, args.num_envs, **{"reward.speed_units": "normalised"})
agent = Agent(envs.single_observation_space.nvec, int(envs.single_action_space.n))
optimizer = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
T, B = args.num_steps, args.num_envs
obs_buf, act_buf = torch.zeros((T, B, 8), dtype=torch.long), torch.zeros((T, B), dtype=torch.long)
logp_buf, rew_buf, done_buf, val_buf = (torch.zeros((T, B)) for _ in range(4))

next_obs = torch.tensor(envs.reset(seed=args.seed)[0])
next_done = torch.zeros(B)
finished, crashes, start = [], 0, time.perf_counter()
episode_return = np.zeros(B)
for iteration in range(args.iterations):
    for t in range(T):
        obs_buf[t], done_buf[t] = next_obs, next_done
        with torch.no_grad():
            action, logp, _, value = agent.act(next_obs)
        act_buf[t], logp_buf[t], val_buf[t] = action, logp, value
        obs, raw, term, trunc, info = envs.step(action.numpy())
        episode_return += raw
        reward = torch.tensor(raw, dtype=torch.float32)
        cut = trunc & ~term  # cut short, not ended: bootstrap from where it stood
        if cut.any():
            with torch.no_grad():
                reward[cut] += args.gamma * agent.value(torch.tensor(info["final_obs"][cut]))
        rew_buf[t] = reward
        ended = term | trunc
        finished += episode_return[ended].tolist()
        crashes += int((info["collision"] & ended).sum())
        episode_return[ended] = 0.0
        next_obs, next_done = torch.tensor(obs), torch.tensor(ended, dtype=torch.float32)
    with torch.no_grad():  # generalised advantage estimation
        advantages, last = torch.zeros((T, B)), torch.zeros(B)
        next_value = agent.value(next_obs)
        for t in reversed(range(T)):
            not_done = 1.0 - (next_done if t == T - 1 else done_buf[t + 1])
            following = next_value if t == T - 1 else val_buf[t + 1]
            delta = rew_buf[t] + args.gamma * following * not_done - val_buf[t]
            advantages[t] = last = delta + args.gamma * args.gae_lambda * not_done * last
        returns = advantages + val_buf
    b_obs, b_act, b_logp = obs_buf.reshape(-1, 8), act_buf.reshape(-1), logp_buf.reshape(-1)
    b_adv, b_ret = advantages.reshape(-1), returns.reshape(-1)
    size = T * B
    for _ in range(args.epochs):
        for mb in torch.randperm(size).split(size // args.minibatches):
            _, logp, entropy, value = agent.act(b_obs[mb], b_act[mb])
            ratio = (logp - b_logp[mb]).exp()
            adv = (b_adv[mb] - b_adv[mb].mean()) / (b_adv[mb].std() + 1e-8)
            pg = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
            loss = pg + 0.5 * ((value - b_ret[mb]) ** 2).mean() - 0.01 * entropy.mean()
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
            optimizer.step()
    recent = finished[-200:]
    mean = f"{np.mean(recent):8.1f}" if recent else "       -"  # (no episode has ended yet)
    print(f"iteration {iteration + 1:>2}: {len(finished):>5} episodes, mean return of the last {len(recent)}: {mean}")
steps = args.iterations * T * B
print(f"{steps:,} env steps in {time.perf_counter() - start:.1f} s; {crashes} of {len(finished)} episodes "
      "ended in a crash")
