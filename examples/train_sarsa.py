"""Train the paper's Sarsa agent on paper-n5 through the plain PettingZoo loop.

    python examples/train_sarsa.py      # the table goes to results/examples/sarsa-paper-n5.npz

On the default reading the ego starts from standstill behind traffic spread along the road;
in some seeds' scenarios (7 of the replication's 34 at n = 5) the traffic drives away and the
ego never comes within x_max of anyone. Seed 0's scenario has traffic to overtake.
"""

import marl_highway
from marl_highway.learners import Sarsa
from marl_highway.runner import ScriptedDriver

env = marl_highway.parallel_env("paper-n5")
agent = Sarsa(env.n_actions, alpha=0.9, discount=0.2, epsilon="0.1*0.99^t", seed=0)
traffic = ScriptedDriver(env, learners={"ego_0"})  # everyone else: random predefined speeds

for episode in range(100):
    obs, infos = env.reset(seed=0)  # the same predefined scenario every episode
    traffic.reset()
    state, action = obs["ego_0"], agent.act(obs["ego_0"])
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({**traffic.actions(), "ego_0": action})
        done = terms["ego_0"]
        next_action = None if done else agent.act(obs["ego_0"])
        agent.learn(state, action, rewards["ego_0"], obs["ego_0"], next_action, done)  # eq. (12)
        state, action = obs["ego_0"], next_action
    agent.end_episode()
    if episode % 20 == 19:
        me = infos["ego_0"]
        print(f"episode {episode + 1}: x = {me['x']:.0f} m, collision = {me['collision']}, "
              f"epsilon = {agent.epsilon:.3f}, states seen = {len(agent.table)}")
agent.save("results/examples/sarsa-paper-n5.npz")
