"""The paper's tabular learners in compiled code: the same arithmetic, in the same order,
on the same exploration stream as ``marl_highway.learners`` (whose classes are the
reference: ``tests/engine`` holds the two to the same bits).

A learner's state is a ``Table``: the keys of the states met (an observation packed into
one int64) mapping to rows of ``q``, and Dyna-Q's model of the last transition seen from
each (state, action) pair, with the pairs in the order first seen. Rows are created as
the reference creates them, at ``q_init``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.typed import Dict

from .fields import Algorithm
from .fields import LearnerParam as L

@njit(cache=True)
def new_keys():
    return Dict.empty(key_type=types.int64, value_type=types.int64)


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
    if key in keys:
        return keys[key]
    r = n_rows[0]
    n_rows[0] = r + 1
    keys[key] = r
    q[r, :] = q_init
    return r


@njit(cache=True)
def grown(a, rows):
    """``a`` with room for ``rows`` rows (its first axis), contents kept."""
    out = np.empty((rows,) + a.shape[1:], a.dtype)
    out[:a.shape[0]] = a
    return out


@njit(cache=True)
def grown_flags(a, size):
    """Dyna-Q's per-pair flags (-1: never seen) with room for ``size`` pairs."""
    out = np.full(size, -1, a.dtype)
    out[:a.size] = a
    return out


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
        if key not in keys:
            return 0  # every action at q_init: the first
        r = keys[key]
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
    pair = keys[key] * n_actions + action
    if model_done[pair] < 0:  # first seen
        seen[n_seen[0]] = pair
        n_seen[0] += 1
    model_r[pair], model_done[pair] = reward, terminated
    model_next[pair] = next_key
    for _ in range(int(lp[L.PLANNING_STEPS])):
        k = seen[int(gen.random() * n_seen[0])]
        r_row, a = k // n_actions, k % n_actions
        update_row(keys, q, n_rows, lp, r_row, a, model_r[k], model_next[k], -1, model_done[k] != 0)
