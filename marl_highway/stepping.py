"""The env's step as one compiled call: actions checked, world stepped, every live agent
scored (eq. (6)) and, in the common cases, beacons delivered and observations made.

Handing arrays to compiled code costs time per argument, so the env's constants travel
packed in one float array (rows ``StepParam``) and the outcome comes back in two small arrays.
The call runs without numba's reference counting (atomic counts on every array view cost it
about half its time), so it allocates nothing: its buffers are the env's ``step_workspace``.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.flight import ROOM_LOW, beacon_step, room_low
from comms.window import BOOL_ROWS, FLOAT_ROWS, INT_ROWS, deliver_in_range_into, delivery_views

from .observations.paper import observe_paper, observe_views
from .rewards import reward
from .world.world import ACTION, COLLISION, IS_EGO, LANE, OFF_ROAD, A, V, V_MAX, X, step_world



class FloatOut(IntEnum):
    """Rows of the per-step float outcome of the live agents."""

    R = 0  # eq. (6)
    OUT_X = 1  # [m]
    OUT_V = 2  # [m/s]


class IntOut(IntEnum):
    """Rows of the per-step int outcome of the live agents."""

    TERMINATED = 0
    COLLIDED = 1
    OUT_LANE = 2  # 1-based


class StepParam(IntEnum):
    """The packed constants of ``step_kernel`` (``pack(StepParam, ...)``); NOW, the time
    after the step, is set before each call, MODE and the beacon ones with each network."""

    DT = 0
    FINISH = 1
    TERMINATE_ON_COLLISION = 2
    COLLISION_REWARD = 3
    SPEED_WEIGHT = 4
    NORMALISED = 5
    N_ACTIONS = 6
    N_D = 7
    N_V = 8
    X_MAX = 9
    SIGNED = 10
    MODE = 11
    NOW = 12
    RANGE = 13
    MAX_AGE = 14
    SENSOR_RANGE = 15
    DEAD_RECKONING = 16
    RECEIVE = 17
    DRAWS = 18
    LATENCY = 19


# What the call does after scoring, when no agent is done (else the env takes over):
# nothing more; observe the truth; deliver beacons directly (``comms.window.deliver_in_range``)
# or through the air (``comms.flight.beacon_step``), then observe the tables.
MODE_SCORE, MODE_TRUTH, MODE_DIRECT, MODE_BEACONS = 0, 1, 2, 3
S = StepParam  # (short, as the engine's ``HighwayParam as P``)


class FloatWork(IntEnum):
    """Rows of the step's float workspace (then the delivery's ``FLOAT_ROWS``), N + 1 long."""

    OWN_X = 0  # the observers' own state, for the observation
    OWN_V = 1


class IntWork(IntEnum):
    OWN_LANE = 0
    ROW_OF = 1  # the observation's: each vehicle's row


class BoolWork(IntEnum):
    ON = 0  # on the road and not forgotten
    READERS = 1  # every table is read: all True


FLOAT_DELIVERY, INT_DELIVERY, BOOL_DELIVERY = len(FloatWork), len(IntWork), len(BoolWork)


def step_workspace(n: int, slots: int) -> tuple[np.ndarray, ...]:
    """The buffers ``step_kernel`` reuses for a road of ``n`` vehicles and observations of
    ``slots`` slots: float, int and bool rows, and the observers' slots (3, n, slots)."""
    ints = np.zeros((INT_DELIVERY + INT_ROWS, n + 1), np.int64)
    bools = np.zeros((BOOL_DELIVERY + BOOL_ROWS, n + 1), np.bool_)
    bools[BoolWork.READERS] = True
    return np.zeros((FLOAT_DELIVERY + FLOAT_ROWS, n + 1)), ints, bools, np.zeros((3, n, slots))


@njit(cache=True, _nrt=False)
def step_kernel(f, ints, sorted_, live, live_action, p, fout, iout, obs, data, count, cursor, gone, flight, state,
                uniforms, wf, wi, wb, slots):
    """One env step. ``fout`` (3, live) receives reward, x, v; ``iout`` (3, live)
    terminated, collided and 1-based lane. Returns (egos still on the road, agents
    terminated, agents collided, bad, links): ``bad`` is the live position of the first
    action outside 0 .. n_actions - 1 (nothing was stepped) or -1; ``links`` what the
    delivery returned (MODE_DIRECT, MODE_BEACONS: < 0 if it could not finish, and the
    observations are not made; MODE_BEACONS: ``comms.flight.ROOM_LOW`` after a finished
    step that left too little room for the next), else -1. ``wf`` .. ``slots``:
    ``step_workspace``.
    """
    n_actions = p[S.N_ACTIONS]
    for k in range(live.size):
        if live_action[k] < 0 or live_action[k] >= n_actions:
            return 0, 0, 0, k, -1
    action = ints[ACTION]
    for k in range(live.size):
        action[live[k]] = live_action[k]
    step_world(f, ints, sorted_, action, p[S.DT])
    finish_m, terminate_on_collision = p[S.FINISH], p[S.TERMINATE_ON_COLLISION] != 0
    egos_left = terminated = collided = 0
    for k in range(live.size):
        i = live[k]
        hit = ints[COLLISION, i] != 0
        ego = ints[IS_EGO, i] != 0
        # Every vehicle that crashes is done under on_collision = "terminate" (a learning
        # traffic vehicle as much as an ego); only egos finish.
        done = (ego and f[X, i] >= finish_m) or (terminate_on_collision and hit)
        fout[FloatOut.R, k] = reward(f[V, i], f[V_MAX, i], hit, p[S.COLLISION_REWARD], p[S.SPEED_WEIGHT],
                                     p[S.NORMALISED] != 0)
        fout[FloatOut.OUT_X, k], fout[FloatOut.OUT_V, k] = f[X, i], f[V, i]
        iout[IntOut.TERMINATED, k], iout[IntOut.COLLIDED, k] = done, hit
        iout[IntOut.OUT_LANE, k] = ints[LANE, i] + 1
        egos_left += ego and not done
        terminated += done
        collided += hit
    links = -1
    mode = p[S.MODE]
    if terminated == 0 and mode != MODE_SCORE:
        n = f.shape[1]
        observing = observe_views(wf[FloatWork.OWN_X:FloatWork.OWN_V + 1],
                                  wi[IntWork.OWN_LANE:IntWork.ROW_OF + 1], slots, n)
        n_d, n_v, x_max, signed = int(p[S.N_D]), int(p[S.N_V]), p[S.X_MAX], p[S.SIGNED] != 0
        if mode == MODE_TRUTH:
            observe_paper(sorted_, f, ints, live, data, count, 0.0, True, 0.0, False, n_d, n_v, x_max, signed, obs,
                          observing)
            return egos_left, terminated, collided, -1, links
        on = wb[BoolWork.ON, :n]  # on the road and not forgotten: one array, not three
        for i in range(n):
            on[i] = ints[LANE, i] != OFF_ROAD and not gone[i]
        if mode == MODE_DIRECT:
            links = deliver_in_range_into(data, count, cursor, f[X], f[V], ints[LANE], f[A], on, on, p[S.RANGE],
                                          p[S.NOW], p[S.MAX_AGE], gone, wb[BoolWork.READERS, :n],
                                          delivery_views(wf[FLOAT_DELIVERY:], wi[INT_DELIVERY:], wb[BOOL_DELIVERY:], n))
        else:
            links = beacon_step(flight, state, uniforms, f[X], f[V], ints[LANE], f[A], on, p[S.RANGE],
                                p[S.RECEIVE], p[S.DRAWS] != 0, p[S.LATENCY], p[S.NOW], p[S.MAX_AGE], gone, data,
                                count, cursor)
        if links >= 0:
            observe_paper(sorted_, f, ints, live, data, count, p[S.NOW], False, p[S.SENSOR_RANGE],
                          p[S.DEAD_RECKONING] != 0, n_d, n_v, x_max, signed, obs, observing)
            if mode == MODE_BEACONS and room_low(flight, state, uniforms, p[S.DRAWS] != 0):
                links = ROOM_LOW  # observed, but make room before the next step
    return egos_left, terminated, collided, -1, links
