"""Double Q-learning (van Hasselt 2010): two tables, one picks the next action, the other values it."""

import numpy as np

from .base import TabularLearner


class DoubleQLearning(TabularLearner):
    name = "double_q"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.table_b: dict[bytes, list[float]] = {}

    def _row_b(self, key):
        row = self.table_b.get(key)
        if row is None:
            row = self.table_b[key] = [self.q_init] * self.n_actions
        return row

    def peek(self, key):
        a, b = self.table.get(key), self.table_b.get(key)
        if a is None and b is None:
            return [2.0 * self.q_init] * self.n_actions
        return [x + y for x, y in zip(a or [self.q_init] * self.n_actions, b or [self.q_init] * self.n_actions)]

    def values(self, key):
        return [a + b for a, b in zip(self._row(key), self._row_b(key))]

    def update(self, key, action, reward, next_key, next_action, terminated):
        # A fair coin picks the table to update; the other one values its greedy action.
        first, second = (self._row, self._row_b) if self._uniform() < 0.5 else (self._row_b, self._row)
        row = first(key)
        future = 0.0 if terminated else self.discount * self._cross(first, second, next_key)
        row[action] += self.alpha * (reward + future - row[action])

    def _cross(self, pick, value, key):
        return value(key)[self._greedy(pick(key))]

    def target(self, next_key, next_action):
        """The bootstrap value expected over the coin: the mean of both cross estimates."""
        return 0.5 * (self._cross(self._row, self._row_b, next_key) + self._cross(self._row_b, self._row, next_key))

    ARRAYS = TabularLearner.ARRAYS + ("q_b",)

    def _arrays(self):
        keys = sorted(set(self.table) | set(self.table_b))
        states = np.frombuffer(b"".join(keys), dtype=np.int64).reshape(len(keys), -1) if keys else \
            np.zeros((0, 0), dtype=np.int64)
        q = np.array([self._row(k) for k in keys]).reshape(len(keys), self.n_actions)
        q_b = np.array([self._row_b(k) for k in keys]).reshape(len(keys), self.n_actions)
        return {"states": states, "q": q, "q_b": q_b}

    def _restore(self, arrays):
        super()._restore(arrays)
        states, q_b = arrays["states"], arrays.get("q_b")
        if q_b is None or q_b.shape != (len(states), self.n_actions):
            raise ValueError("Double Q-learning table file lacks a matching second table q_b")
        self.table_b = {s.astype(np.int64).tobytes(): row.tolist() for s, row in zip(states, q_b)}
