"""The paper's tabular learners in compiled code: the same arithmetic, in the same order,
on the same exploration stream as ``marl_highway.learners`` (whose classes are the
reference: ``tests/engine`` holds the two to the same bits).

A learner's state: the keys of the states met (an observation packed into one int64)
mapping to rows of ``q`` (``keys``: an open-addressing hash table of (key, row) slots, in
arrays made before the run, so that the run allocates nothing), and Dyna-Q's model of the
last transition seen from each (state, action) pair, with the pairs in the order first
seen. Rows are created as the reference creates them, in order, at ``q_init``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .fields import Algorithm
from .fields import LearnerParam as L

EMPTY = -1  # a free slot of ``keys`` (packed observations are >= 0)
FIBONACCI = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio: multiplicative hashing


def new_keys(rows: int) -> np.ndarray:
    """A hash table for up to ``rows`` keys: (2, slots) of (key, row), slots a power of
    two at least twice ``rows`` (probes stay short at half full)."""
    slots = 1 << max(2, int(2 * rows - 1).bit_length())
    return np.full((2, slots), EMPTY, np.int64)


@njit(cache=True, inline="always")
def _slot(keys, key):
    """Where ``key`` is in ``keys``, or the free slot where it would go (linear probing)."""
    mask = keys.shape[1] - 1
    h = int((np.uint64(key) * FIBONACCI) >> np.uint64(32)) & mask
    while keys[0, h] != key and keys[0, h] != EMPTY:
        h = (h + 1) & mask
    return h


@njit(cache=True, inline="always")
def find(keys, key):
    """The row of ``key``, or -1 if it was never met."""
    h = _slot(keys, key)
    return keys[1, h] if keys[0, h] == key else -1


@njit(cache=True)
def pack_key(obs, bits):
    """An observation of small non-negative ints as one int64 (``bits`` per feature)."""
    key = 0
    for j in range(obs.size):
        key |= obs[j] << (bits * j)
    return key


@njit(cache=True)
def epsilon(lp, episode, steps):
    """start * decay^t (``learners.schedules.Epsilon``), t counting steps or episodes."""
    t = steps if lp[L.EPSILON_PER_STEP] != 0 else episode
    return lp[L.EPSILON_START] * lp[L.EPSILON_DECAY] ** np.float64(t)


@njit(cache=True)
def row_of(keys, key, q, n_rows, q_init):
    """The row of ``key``, created at ``q_init`` if new (the caller keeps room for it)."""
    h = _slot(keys, key)
    if keys[0, h] == key:
        return keys[1, h]
    r = n_rows[0]
    n_rows[0] = r + 1
    keys[0, h], keys[1, h] = key, r
    for a in range(q.shape[1]):
        q[r, a] = q_init
    return r


@njit(cache=True, inline="always")
def best_value(q, r):
    """max(row) as Python takes it: the first of equal values (0.0 and -0.0 are equal)."""
    best = q[r, 0]
    for a in range(1, q.shape[1]):
        if q[r, a] > best:
            best = q[r, a]
    return best


@njit(cache=True)
def act(keys, q, n_rows, lp, episode, steps, key, greedy, gen):
    """Epsilon-greedy (``TabularLearner.act``): one uniform against epsilon, then a uniform
    action or the best, ties broken by another uniform. ``greedy``: the first best action,
    creating no row and drawing nothing."""
    n_actions = q.shape[1]
    if greedy:
        r = find(keys, key)
        if r < 0:
            return 0  # every action at q_init: the first
        best_a = 0
        for a in range(1, n_actions):
            if q[r, a] > q[r, best_a]:
                best_a = a
        return best_a
    if gen.random() < epsilon(lp, episode, steps):
        return int(gen.random() * n_actions)
    r = row_of(keys, key, q, n_rows, lp[L.Q_INIT])
    best = best_value(q, r)
    ties = 0
    for a in range(n_actions):
        ties += q[r, a] == best
    pick = 0 if ties == 1 else int(gen.random() * ties)
    for a in range(n_actions):
        if q[r, a] == best:
            if pick == 0:
                return a
            pick -= 1
    return 0  # not reached


@njit(cache=True)
def update(keys, q, n_rows, lp, key, action, reward, next_key, next_action, terminated):
    """Q(s,a) <- Q(s,a) + alpha [r + beta target - Q(s,a)]: eq. (11) (Q-learning, Dyna-Q:
    max_a' Q(s',a')) or eq. (12) (Sarsa: Q(s',a')); no bootstrap past a terminal state."""
    update_row(keys, q, n_rows, lp, row_of(keys, key, q, n_rows, lp[L.Q_INIT]), action, reward, next_key,
               next_action, terminated)


@njit(cache=True, inline="always")  # (a call per update would cost the replication ~3 %)
def update_row(keys, q, n_rows, lp, r, action, reward, next_key, next_action, terminated):
    """``update`` of row ``r`` (of a state met before: Dyna-Q's planning replays rows)."""
    future = 0.0
    if not terminated:
        nr = row_of(keys, next_key, q, n_rows, lp[L.Q_INIT])
        target = q[nr, next_action] if int(lp[L.ALGORITHM]) == Algorithm.SARSA else best_value(q, nr)
        future = lp[L.DISCOUNT] * target
    q[r, action] += lp[L.ALPHA] * (reward + future - q[r, action])


@njit(cache=True)
def plan(keys, q, n_rows, lp, key, action, reward, next_key, terminated, model_r, model_next, model_done,
         seen, n_seen, gen):
    """Dyna-Q after a real update: remember (r, s', done) for (s, a), then replay
    ``planning_steps`` remembered pairs drawn uniformly through eq. (11)."""
    n_actions = q.shape[1]
    pair = find(keys, key) * n_actions + action
    if model_done[pair] < 0:  # first seen
        seen[n_seen[0]] = pair
        n_seen[0] += 1
    model_r[pair], model_done[pair] = reward, terminated
    model_next[pair] = next_key
    for _ in range(int(lp[L.PLANNING_STEPS])):
        k = seen[int(gen.random() * n_seen[0])]
        r_row, a = k // n_actions, k % n_actions
        update_row(keys, q, n_rows, lp, r_row, a, model_r[k], model_next[k], -1, model_done[k] != 0)
