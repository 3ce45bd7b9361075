"""The one interface of every tabular learner, and the sparse Q-table they share."""

from __future__ import annotations

import copy
import io
import json
import math
import zipfile
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from ..files import write_atomic
from .options import Options, build

_BLOCK = 4096  # uniforms drawn from the Generator at a time; the stream stays seeded


class TabularLearner(ABC):
    """Epsilon-greedy over a sparse Q-table keyed by the discretised state.

    The paper's state space (11^4 * 6^4 states) is far too large for a dense table, so
    a row of ``n_actions`` values is created the first time a state is met, at ``q_init``
    (0, as the MDP toolbox the paper used; with every reward <= 0 that is optimistic: an
    untried action looks better than any tried one). Subclasses define the bootstrap
    ``target`` of their update rule.

    Interface: ``act(obs, greedy=False)``, ``learn(obs, action, reward, next_obs,
    next_action, terminated)``, ``q(obs)``, ``end_episode()``, ``save(path)``, ``load(path)``.
    """

    name = "tabular"
    Options = Options  # its hyper-parameters (``learners.options``); subclasses may extend them

    def __init__(self, n_actions: int, options: Options | None = None, seed: int | None = None, **values):
        """``options``, or the option ``values`` by name (``alpha=0.5``), the rest the defaults."""
        if n_actions < 1:
            raise ValueError(f"n_actions = {n_actions!r}: must be at least 1")
        if options is None:
            options = build(self.Options, values)
        elif values:
            raise ValueError(f"{next(iter(values))}: give options or option values, not both")
        elif not isinstance(options, self.Options):
            raise ValueError(f"options = {options!r}: {self.name} takes {self.Options.__name__}")
        self.options = options
        self.n_actions, self.alpha, self.discount, self.q_init = n_actions, options.alpha, options.discount, \
            options.q_init
        self.schedule = options.epsilon
        self.rng = np.random.default_rng(seed)
        self.table: dict[bytes, list[float]] = {}
        self.state_size: int | None = None  # observation length, when known: checked on load
        self.episode = 0  # t of an episode-counted schedule
        self.steps = 0    # t of a step-counted schedule
        self._uniforms: list[float] = []

    # -- acting ------------------------------------------------------------------------
    @property
    def epsilon(self) -> float:
        return self.schedule(self.episode, self.steps)

    def _uniform(self) -> float:
        if not self._uniforms:
            self._uniforms = self.rng.random(_BLOCK).tolist()[::-1]
        return self._uniforms.pop()

    def _row(self, key: bytes) -> list[float]:
        row = self.table.get(key)
        if row is None:
            row = self.table[key] = [self.q_init] * self.n_actions
        return row

    def peek(self, key: bytes) -> list[float]:
        """Action values for acting, without creating a row (Double Q: QA + QB)."""
        return self.table.get(key) or [self.q_init] * self.n_actions

    def values(self, key: bytes) -> list[float]:
        """Action values used for acting (Double Q-learning overrides: QA + QB)."""
        return self._row(key)

    def act(self, obs: np.ndarray, greedy: bool = False) -> int:
        """Epsilon-greedy: a random action with probability epsilon, else a greedy one,
        ties broken at random. ``greedy``: evaluation, the first best action, touching
        neither the table nor the exploration stream (so training goes on unchanged)."""
        if greedy:
            row = self.peek(obs.tobytes())
            return row.index(max(row))
        if self._uniform() < self.epsilon:
            return int(self._uniform() * self.n_actions)
        return self._greedy(self.values(obs.tobytes()))

    def _greedy(self, row: list[float]) -> int:
        best = max(row)
        if row.count(best) == 1:  # the common case, without building the list of ties
            return row.index(best)
        ties = [a for a, v in enumerate(row) if v == best]
        return ties[int(self._uniform() * len(ties))]

    def q(self, obs: np.ndarray) -> np.ndarray:
        return np.array(self.values(obs.tobytes()))

    # -- learning ----------------------------------------------------------------------
    def learn(self, obs, action: int, reward: float, next_obs, next_action: int | None,
              terminated: bool) -> None:
        """One update of Q(s, a) towards r + beta * target(s', a'); no bootstrap past a
        terminal state."""
        self._check_action("action", action)
        if next_action is not None:
            self._check_action("next_action", next_action)
        if not math.isfinite(reward):
            raise ValueError(f"reward = {reward!r}: must be a finite number")
        self.steps += 1
        self.update(obs.tobytes(), action, reward, next_obs.tobytes(), next_action, terminated)

    def _check_action(self, name: str, action) -> None:
        if isinstance(action, bool) or not isinstance(action, (int, np.integer)) or not 0 <= action < self.n_actions:
            raise ValueError(f"{name} = {action!r}: allowed values are integers 0 .. {self.n_actions - 1}")

    def update(self, key: bytes, action: int, reward: float, next_key: bytes, next_action: int | None,
               terminated: bool) -> None:
        row = self._row(key)
        future = 0.0 if terminated else self.discount * self.target(next_key, next_action)
        row[action] += self.alpha * (reward + future - row[action])

    @abstractmethod
    def target(self, next_key: bytes, next_action: int | None) -> float:
        """The value of the next state that the update bootstraps from."""

    def end_episode(self) -> None:
        self.episode += 1

    # -- persistence (NPZ, never pickle) ----------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        keys = list(self.table)
        states = np.frombuffer(b"".join(keys), dtype=np.int64).reshape(len(keys), -1) if keys else \
            np.zeros((0, 0), dtype=np.int64)
        return {"states": states, "q": np.array([self.table[k] for k in keys]).reshape(len(keys), self.n_actions)}

    def _meta(self) -> dict:
        return {"algorithm": self.name, "n_actions": self.n_actions, "alpha": self.alpha,
                "discount": self.discount, "q_init": self.q_init, "episode": self.episode, "steps": self.steps,
                "epsilon": [self.schedule.start, self.schedule.decay, self.schedule.per],
                "rng": self.rng.bit_generator.state}

    def save(self, path: str | Path) -> None:
        """Write the table as NPZ (atomically: a temporary file, then a rename)."""
        path = Path(path)
        arrays = self._arrays()
        arrays["meta"] = np.array(json.dumps(self._meta()))
        arrays["uniforms"] = np.array(self._uniforms, dtype=np.float64)  # drawn but not yet used
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        write_atomic(path, buf.getvalue())

    # The arrays a saved table may hold, and the most any one may take to read.
    ARRAYS: tuple[str, ...] = ("states", "q", "uniforms")
    MAX_ARRAY_BYTES = 1 << 30

    def load(self, path: str | Path) -> None:
        """Read a table written by ``save``. A corrupt, foreign or mismatched file is a
        ValueError that names it, and leaves the learner as it was."""
        where = f"{path}: not a learner table saved by marl-highway"
        try:
            meta, arrays = self._read(path)
        except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError, zipfile.BadZipFile, EOFError) as err:
            raise ValueError(f"{where} ({err})") from None
        if not isinstance(meta, dict):
            raise ValueError(f"{where} (its meta is a {type(meta).__name__}, not a mapping)")
        if meta.get("algorithm") != self.name or meta.get("n_actions") != self.n_actions:
            raise ValueError(f"{path}: holds a {meta.get('algorithm')} table with "
                             f"{meta.get('n_actions')} actions; this learner is {self.name} with "
                             f"{self.n_actions} actions")
        q_init = meta.get("q_init", 0.0)
        if isinstance(q_init, bool) or not isinstance(q_init, (int, float)) or float(q_init) != self.q_init:
            raise ValueError(f"{path}: holds a table initialised at q_init = {q_init!r}; "
                             f"this learner has q_init = {self.q_init}")
        counts = [meta.get("episode"), meta.get("steps")]
        if not all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in counts):
            raise ValueError(f"{where} (episode, steps = {counts}: expected counts >= 0)")
        for name in ("states", "q"):
            if name not in arrays:
                raise ValueError(f"{where} (no {name!r} array)")
        states, q = arrays["states"], arrays["q"]
        if states.ndim != 2 or states.dtype.kind not in "iu" or q.ndim != 2 or q.dtype.kind != "f" \
                or not np.isfinite(q).all():
            raise ValueError(f"{where} (states {states.dtype}{list(states.shape)}, q {q.dtype}{list(q.shape)}: "
                             "expected 2-D integer states and 2-D finite float values)")
        uniforms = arrays.get("uniforms")
        if uniforms is not None and (uniforms.ndim != 1 or not ((uniforms >= 0) & (uniforms < 1)).all()):
            raise ValueError(f"{where} (its pending uniforms are not a list of numbers in [0, 1))")
        # Everything is read into a twin first: a file that fails half-way changes nothing.
        twin = copy.copy(self)
        try:
            twin._restore(arrays)
            rng = copy.deepcopy(self.rng)
            if "rng" in meta and uniforms is not None:
                # The exploration stream too, so that training resumed from a checkpoint is
                # the run that was never interrupted.
                rng.bit_generator.state = meta["rng"]
        except (ValueError, KeyError, TypeError, IndexError) as err:
            raise ValueError(f"{path}: {err}") from None
        self.__dict__.update(twin.__dict__)
        self.episode, self.steps, self.rng = counts[0], counts[1], rng
        if uniforms is not None and "rng" in meta:
            self._uniforms = uniforms.tolist()

    def _read(self, path: str | Path) -> tuple[object, dict[str, np.ndarray]]:
        """The meta and the known arrays of an NPZ, each checked for size before it is read."""
        with np.load(path, allow_pickle=False) as data:
            for name in data.files:
                size = data.zip.getinfo(f"{name}.npy").file_size
                if size > self.MAX_ARRAY_BYTES:
                    raise ValueError(f"array {name!r} takes {size:,} bytes, more than {self.MAX_ARRAY_BYTES:,}")
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in self.ARRAYS if k in data.files}
        return meta, arrays

    def _restore(self, arrays: dict[str, np.ndarray]) -> None:
        states, q = arrays["states"], arrays["q"]
        if states.size and self.state_size is not None and states.shape[1] != self.state_size:
            raise ValueError(f"table states have {states.shape[1]} features; this learner's observations "
                             f"have {self.state_size}")
        if q.shape != (len(states), self.n_actions):
            raise ValueError(f"table shape {q.shape} does not match {len(states)} states x {self.n_actions} actions")
        self.table = {s.astype(np.int64).tobytes(): row.tolist() for s, row in zip(states, q)}
