"""Egos learn with Ray RLlib's PPO among IDM/MOBIL traffic; the traffic stays scripted, or learns too.

Needs the optional extra:  pip install -e '.[rllib]'      (Ray RLlib and torch)

    python examples/rllib_multi_agent.py                    # three egos share one "ego" policy
    python examples/rllib_multi_agent.py --traffic-learns   # and every veh_* shares a "traffic" policy

Policy mapping: ego_* -> "ego" (parameter sharing). Scripted traffic is driven inside
``scripted_others``, so RLlib sees only the egos; with --traffic-learns RLlib wraps the raw
env and maps veh_* to a second policy.
"""

import argparse

from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

import marl_highway
from marl_highway.wrappers import scripted_others

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--traffic-learns", action="store_true", help="traffic vehicles learn a shared policy too")
parser.add_argument("--iterations", type=int, default=3, help="training iterations (default 3)")
args = parser.parse_args()

SCENARIO = "multi-ego-3-idm"


def make_env(config):
    raw = marl_highway.parallel_env(SCENARIO, observation={"kind": "kinematic"}, episode={"max_steps": 200})
    egos = [a for a in raw.possible_agents if a.startswith("ego_")]
    return ParallelPettingZooEnv(raw if config["traffic_learns"] else scripted_others(raw, egos))


def policy_of(agent_id, episode, **kwargs):
    return "ego" if agent_id.startswith("ego_") else "traffic"


register_env("marl_highway", make_env)
config = (
    PPOConfig()
    .environment("marl_highway", env_config={"traffic_learns": args.traffic_learns})
    .multi_agent(policies={"ego", "traffic"} if args.traffic_learns else {"ego"}, policy_mapping_fn=policy_of)
    .env_runners(num_env_runners=0)
    .training(train_batch_size_per_learner=1000, minibatch_size=250, num_epochs=4, lr=3e-4)
    .debugging(seed=0)
)
algo = config.build_algo()
for i in range(args.iterations):
    result = algo.train()
    runners = result["env_runners"]
    print(f"iteration {i + 1}: mean episode return (all learning agents) "
          f"{runners.get('episode_return_mean', float('nan')):.1f}, "
          f"{runners['num_env_steps_sampled_lifetime']:.0f} env steps so far")
algo.stop()
