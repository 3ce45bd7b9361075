"""Dyna-Q (Sutton 1990): Q-learning from real steps plus k planning updates from a learnt model."""

from dataclasses import dataclass

import numpy as np

from .options import Options, option
from .q_learning import QLearning


@dataclass(frozen=True)
class DynaOptions(Options):
    planning_steps: int = option(5, "Dyna-Q planning updates per real step", 0)


class DynaQ(QLearning):
    """The model remembers the last (reward, next state, terminated) seen for each (s, a);
    after every real update, ``planning_steps`` remembered pairs drawn uniformly are
    replayed through the same eq. (11) update."""

    name = "dyna_q"
    Options = DynaOptions

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.planning_steps = self.options.planning_steps
        self.model: dict[tuple[bytes, int], tuple[float, bytes, bool]] = {}
        self._seen: list[tuple[bytes, int]] = []

    def update(self, key, action, reward, next_key, next_action, terminated):
        super().update(key, action, reward, next_key, next_action, terminated)
        pair = (key, action)
        if pair not in self.model:
            self._seen.append(pair)
        self.model[pair] = (reward, next_key, terminated)
        for _ in range(self.planning_steps):
            k, a = self._seen[int(self._uniform() * len(self._seen))]
            r, nk, done = self.model[k, a]
            super().update(k, a, r, nk, None, done)

    ARRAYS = QLearning.ARRAYS + ("model_states", "model_next", "model_action", "model_reward", "model_terminated")

    def _meta(self):
        return {**super()._meta(), "planning_steps": self.planning_steps}

    def _arrays(self):
        arrays = super()._arrays()
        pairs = self._seen
        if pairs:
            arrays["model_states"] = np.frombuffer(b"".join(k for k, _ in pairs),
                                                   dtype=np.int64).reshape(len(pairs), -1)
            arrays["model_next"] = np.frombuffer(b"".join(self.model[p][1] for p in pairs),
                                                 dtype=np.int64).reshape(len(pairs), -1)
            arrays["model_action"] = np.array([a for _, a in pairs])
            arrays["model_reward"] = np.array([self.model[p][0] for p in pairs])
            arrays["model_terminated"] = np.array([self.model[p][2] for p in pairs])
        return arrays

    def _restore(self, arrays):
        super()._restore(arrays)
        self.model, self._seen = {}, []
        if "model_states" in arrays:
            names = ("model_states", "model_action", "model_reward", "model_next", "model_terminated")
            lengths = {len(arrays[k]) if k in arrays else None for k in names}
            if len(lengths) != 1:
                raise ValueError("Dyna-Q's model arrays are missing or of different lengths")
            for s, a, r, n, d in zip(arrays["model_states"], arrays["model_action"], arrays["model_reward"],
                                     arrays["model_next"], arrays["model_terminated"]):
                pair = (s.astype(np.int64).tobytes(), int(a))
                self._seen.append(pair)
                self.model[pair] = (float(r), n.astype(np.int64).tobytes(), bool(d))
