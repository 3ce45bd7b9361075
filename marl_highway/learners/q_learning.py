"""Q-learning, eq. (11): Q(s,a) <- Q(s,a) + alpha [r + beta max_a' Q(s',a') - Q(s,a)]."""

from .base import TabularLearner


class QLearning(TabularLearner):
    name = "qlearning"

    def target(self, next_key, next_action):
        return max(self.values(next_key))  # eq. (11): off-policy, the greedy next action
