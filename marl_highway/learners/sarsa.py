"""Sarsa, eq. (12): Q(s,a) <- Q(s,a) + alpha [r + beta Q(s',a') - Q(s,a)], a' epsilon-greedy."""

from .base import TabularLearner


class Sarsa(TabularLearner):
    name = "sarsa"

    def target(self, next_key, next_action):
        if next_action is None:
            raise ValueError("Sarsa needs next_action for a non-terminal transition")
        return self._row(next_key)[next_action]  # eq. (12): on-policy, the action taken next
