"""B highways stepped in one compiled call, episodes reset inside it.

State is the per-highway packed arrays with a leading batch axis. Finished agents keep
their slot: ``alive`` says who is still on the road. An episode that ends is reset in
the same call (its last observations kept in ``final_obs``), from the counter-based
stream of (seed, env, episode), so results do not depend on how the batch is split.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.streams import stream_key, uniform
from comms.window import delivery_scratch

from ..policies.random_speed import _choose
from ..world.placement import place_lanes
from ..world.world import COLLISION, X
from .fields import HighwayParam as P
from .highway import communicate, leave, move_and_score, observe, observe_scratch, reset_highway


class Flag(IntEnum):
    """Rows of the per-vehicle flags (B, len(Flag), N)."""

    ALIVE = 0
    GONE = 1
    TERMINATED = 2  # in the last step
    TRUNCATED = 3
    COLLIDED = 4


class Role(IntEnum):
    """Rows of the per-vehicle roles (len(Role), N), the same in every highway."""

    SCRIPTED = 0  # driven by the scenario's random-speed policy inside the call
    OBSERVER = 1  # its observation (and so its neighbour table) is made


class Out(IntEnum):
    """Rows of the per-vehicle float outcome (B, len(Out), N)."""

    REWARD = 0
    X_M = 1
    V_MPS = 2
    LANE = 3  # 1-based
    TARGET_MPS = 4  # the scripted driver's wanted speed


class Clock(IntEnum):
    """Columns of the per-highway counters (B, len(Clock))."""

    EPISODE = 0
    STEPS = 1


BAD_NONE = -1


@njit(cache=True)
def call_scratch(p, n, obs):
    """The buffers one call of ``reset_batch`` or ``step_batch`` reuses for every highway:
    (uniforms, x0, v0, lane0, traffic x, traffic v, slots, (rows, observe's, delivery's))."""
    lanes, n_per_lane = int(p[P.LANES]), int(p[P.N_PER_LANE])
    return (np.empty((2, lanes, n_per_lane)), np.empty(n), np.empty(n), np.empty(n, np.int64),
            np.empty((lanes, n_per_lane)), np.empty((lanes, n_per_lane)), np.empty(n, np.int64),
            (np.empty(obs.shape[1:], np.int64), observe_scratch(n, obs.shape[2] // 2), delivery_scratch(n)))


@njit(cache=True)
def start_episode(b, f, ints, sorted_, data, counts, flags, out, clock, t_s, roles, p, placement, egos, seed,
                  env0, buffers, obs):
    """Place highway ``b``'s vehicles from its episode's stream, deliver, observe."""
    u, x0, v0, lane0, traffic_x, traffic_v, slots, scratch = buffers
    key = stream_key(seed, env0 + b, clock[b, Clock.EPISODE])
    lanes, n_per_lane = traffic_x.shape
    for c in range(u.size):
        u.flat[c] = uniform(key, c)
    place_lanes(u, placement, traffic_x, traffic_v)
    k = egos.shape[1]
    x0[:k], v0[:k], lane0[:k] = egos[0], egos[1], egos[2].astype(np.int64)
    for lane in range(lanes):
        for j in range(n_per_lane):
            m = k + lane * n_per_lane + j
            x0[m], v0[m], lane0[m] = traffic_x[lane, j], traffic_v[lane, j], lane
    reset_highway(f[b], ints[b], sorted_[b], flags[b, Flag.ALIVE], out[b, Out.TARGET_MPS], data[b], counts[b, 0],
                  counts[b, 1], flags[b, Flag.GONE], roles[Role.OBSERVER], p, x0, v0, lane0, scratch[2])
    t_s[b] = 0.0
    clock[b, Clock.STEPS] = 0
    observe_slots(f[b], ints[b], sorted_[b], _observers(roles, flags[b, Flag.ALIVE], slots), data[b], counts[b, 0], p,
                  0.0, scratch[0], scratch[1], obs[b])


@njit(cache=True)
def observe_slots(f, ints, sorted_, who, data, count, p, now_s, rows, buffers, obs):
    """Observations of the slots ``who`` into their rows of ``obs`` (N, 4L) (``rows``,
    ``buffers``: its scratch; handed on alone, not in the tuple with the delivery's, whose
    every array a call would pass along)."""
    if who.size == obs.shape[0]:  # everyone observes, in slot order: straight into place
        observe(f, ints, sorted_, who, data, count, p, now_s, obs, buffers)
        return
    observe(f, ints, sorted_, who, data, count, p, now_s, rows[:who.size], buffers)
    for r in range(who.size):
        obs[who[r]] = rows[r]


@njit(cache=True)
def _observers(roles, alive, out):
    """The slots of the alive observers: a prefix of ``out``."""
    k = 0
    for i in range(alive.size):
        if alive[i] and roles[Role.OBSERVER, i]:
            out[k] = i
            k += 1
    return out[:k]


@njit(cache=True, nogil=True)
def reset_batch(f, ints, sorted_, data, counts, flags, out, clock, ended, t_s, roles, p, placement, egos, seed, env0,
                obs):
    buffers = call_scratch(p, f.shape[2], obs)
    x0, v0, lane0 = buffers[1], buffers[2], buffers[3]
    for b in range(f.shape[0]):
        clock[b, Clock.EPISODE] = 0
        ended[b] = False
        flags[b, Flag.TERMINATED:] = False
        start_episode(b, f, ints, sorted_, data, counts, flags, out, clock, t_s, roles, p, placement, egos, seed,
                      env0, buffers, obs)
        out[b, Out.X_M], out[b, Out.V_MPS], out[b, Out.LANE] = x0, v0, lane0 + 1
        out[b, Out.REWARD] = 0.0


@njit(cache=True, nogil=True)
def step_batch(f, ints, sorted_, data, counts, flags, out, clock, ended, t_s, roles, p, placement, egos, seed, env0,
               actions, focus, obs, final_obs):
    """One step of every highway. Returns -1, or b * N + k of the first action of an alive
    agent outside 0 .. 3L - 1 (then nothing was stepped). ``focus`` >= 0: that agent's
    end ends the episode (a single-agent view)."""
    n_b, n = actions.shape
    n_actions = 3 * int(p[P.LANES])
    for b in range(n_b):
        for k in range(n):
            if flags[b, Flag.ALIVE, k] and not roles[Role.SCRIPTED, k] and not 0 <= actions[b, k] < n_actions:
                return b * n + k
    buffers = call_scratch(p, n, obs)
    u, slots, scratch = buffers[0], buffers[6], buffers[7]
    rows, observing, deliveries = scratch  # (the observation's buffers, the delivery's)
    act, scripted_act, done = np.empty(n, np.int64), np.empty(n, np.int64), np.zeros(n, np.bool_)
    v_out, lane_out, was_alive = np.empty(n), np.empty(n, np.int64), np.empty(n, np.bool_)
    leaving = np.empty(n, np.int64)
    scripted = np.flatnonzero(roles[Role.SCRIPTED])
    dt, max_steps, min_gap = p[P.DT_S], p[P.MAX_STEPS], p[P.MIN_GAP_M]
    p_change = p[P.P_SPEED_CHANGE]
    for b in range(n_b):
        fb, ib, sb, alive = f[b], ints[b], sorted_[b], flags[b, Flag.ALIVE]
        was_alive[:] = alive
        if p_change > 0:  # the scripted drivers' new wanted speeds (TargetSpeeds), from this step's draws
            key = stream_key(seed, env0 + b, clock[b, Clock.EPISODE])
            base = u.size + 2 * n * clock[b, Clock.STEPS]
            for i in scripted:
                if uniform(key, base + 2 * i) < p_change:
                    out[b, Out.TARGET_MPS, i] = p[P.SPEED_MIN_MPS] + (p[P.SPEED_MAX_MPS] - p[P.SPEED_MIN_MPS]) * \
                        uniform(key, base + 2 * i + 1)
        _choose(scripted, out[b, Out.TARGET_MPS], fb, ib, dt, min_gap, scripted_act)
        for k in range(n):
            act[k] = actions[b, k]
        for r in range(scripted.size):
            act[scripted[r]] = scripted_act[r]
        t_s[b] += dt
        clock[b, Clock.STEPS] += 1
        rew = out[b, Out.REWARD]
        rew[:] = 0.0
        egos_left, n_done = move_and_score(fb, ib, sb, alive, act, p, rew, done, v_out, lane_out)
        for k in range(n):
            flags[b, Flag.TERMINATED, k] = was_alive[k] and done[k]
            flags[b, Flag.COLLIDED, k] = was_alive[k] and ib[COLLISION, k] != 0
            if was_alive[k]:
                out[b, Out.X_M, k], out[b, Out.V_MPS, k], out[b, Out.LANE, k] = fb[X, k], v_out[k], lane_out[k] + 1
        if n_done:  # the finishers' last look at the road, before they leave it
            m = 0
            for k in range(n):
                if was_alive[k] and done[k] and roles[Role.OBSERVER, k]:
                    leaving[m] = k
                    m += 1
            observe_slots(fb, ib, sb, leaving[:m], data[b], counts[b, 0], p, t_s[b], rows, observing, obs[b])
            leave(fb, ib, sb, alive, flags[b, Flag.GONE], done)
        communicate(fb, ib, data[b], counts[b, 0], counts[b, 1], flags[b, Flag.GONE], roles[Role.OBSERVER], p,
                    t_s[b], deliveries)
        observe_slots(fb, ib, sb, _observers(roles, alive, slots), data[b], counts[b, 0], p, t_s[b], rows, observing,
                      obs[b])
        focus_done = focus >= 0 and flags[b, Flag.TERMINATED, focus]
        ended_for_all = clock[b, Clock.STEPS] >= max_steps or egos_left == 0
        over = ended_for_all or focus_done  # (a single-agent view starts anew when its agent is done)
        for k in range(n):
            # The step that ends the episode truncates everyone in it, finishers too (as the env).
            flags[b, Flag.TRUNCATED, k] = ended_for_all and was_alive[k]
        ended[b] = over
        if over:
            final_obs[b] = obs[b]
            clock[b, Clock.EPISODE] += 1
            start_episode(b, f, ints, sorted_, data, counts, flags, out, clock, t_s, roles, p, placement, egos,
                          seed, env0, buffers, obs)
    return BAD_NONE
