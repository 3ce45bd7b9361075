"""Expected Sarsa: bootstrap from the expectation of Q(s', .) under the epsilon-greedy policy."""

from .base import TabularLearner


class ExpectedSarsa(TabularLearner):
    name = "expected_sarsa"

    def target(self, next_key, next_action):
        row = self._row(next_key)
        eps = self.epsilon
        # every action with probability eps / |A|, and the greedy value with 1 - eps
        return eps * sum(row) / len(row) + (1.0 - eps) * max(row)
