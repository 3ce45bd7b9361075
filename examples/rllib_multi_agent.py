"""Three egos learn one shared PPO policy with Ray RLlib; the traffic stays scripted (IDM/MOBIL).

Needs the optional extra:  pip install -e '.[rllib]'      (Ray RLlib and torch)

    python examples/rllib_multi_agent.py            # a few training iterations on one machine

Policy mapping: every ego -> "ego" (parameter sharing). To let traffic learn too, wrap
the raw env (not ``scripted_others``) and map ``veh_*`` to a "traffic" policy.
"""

import marl_highway
from marl_highway.wrappers import scripted_others
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.tune.registry import register_env

SCENARIO = "multi-ego-3-idm"
EGOS = ["ego_0", "ego_1", "ego_2"]


def make_env(config):
    raw = marl_highway.parallel_env(SCENARIO, observation={"kind": "kinematic"}, episode={"max_steps": 200})
    return ParallelPettingZooEnv(scripted_others(raw, EGOS))


register_env("marl_highway", make_env)
config = (
    PPOConfig()
    .environment("marl_highway")
    .multi_agent(policies={"ego"}, policy_mapping_fn=lambda agent_id, episode, **kw: "ego")
    .env_runners(num_env_runners=0)
    .training(train_batch_size_per_learner=1000, minibatch_size=250, num_epochs=4, lr=3e-4)
    .debugging(seed=0)
)
algo = config.build_algo()
for i in range(3):
    result = algo.train()
    ret = result["env_runners"].get("episode_return_mean", float("nan"))
    print(f"iteration {i + 1}: mean episode return (all egos) {ret:.1f}, "
          f"{result['env_runners']['num_env_steps_sampled_lifetime']} env steps so far")
algo.stop()
