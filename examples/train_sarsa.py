"""Train the paper's Sarsa agent on paper-n5, one episode at a time.

    python examples/train_sarsa.py      # the table goes to results/examples/sarsa-paper-n5.npz

``run_episode`` is the project's one episode loop (``marl_highway/runner.py``, read it top to
bottom): the learner acts, the env steps, the learner learns by eq. (12), and the scenario's
random predefined speeds drive everyone else. The replication and multi-learner training
run the same loop.

On the default reading the ego starts from standstill behind traffic spread along the road;
in some seeds' scenarios (7 of the replication's 34 at n = 5) the traffic drives away and the
ego never comes within x_max of anyone. Seed 0's scenario has traffic to overtake.
"""

import marl_highway
from marl_highway.learners import Sarsa
from marl_highway.runner import ScriptedDriver, run_episode

env = marl_highway.parallel_env("paper-n5")
agent = Sarsa(env.n_actions, alpha=0.9, discount=0.2, epsilon="0.1*0.99^t", seed=0)
traffic = ScriptedDriver(env, learners={"ego_0"})  # everyone else: random predefined speeds

for episode in range(100):
    summary = run_episode(env, {"ego_0": agent}, seed=0, driver=traffic)  # the same predefined scenario each time
    if episode % 20 == 19:
        me = summary.last_info["ego_0"]
        print(f"episode {episode + 1}: x = {me['x']:.0f} m, collision = {me['collision']}, "
              f"epsilon = {agent.epsilon:.3f}, states seen = {len(agent.table)}")
agent.save("results/examples/sarsa-paper-n5.npz")
