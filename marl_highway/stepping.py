"""The env's step as one compiled call: the engine's highway step (``engine.highway``:
the world stepped, eq. (6), the direct delivery, the paper observations) for the env's
live agents, delivering through the air too (``comms.flight.beacon_step``) in the common
cases.

Handing arrays to compiled code costs time per argument, so the env's constants travel
packed in one float array (rows ``HighwayParam``, the engine's) and the outcome comes back
in two small arrays. The call runs without numba's reference counting (atomic counts on
every array view cost it about half its time), so it allocates nothing: its buffers are
the env's ``step_workspace``.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from comms.flight import ROOM_LOW, room_low
from comms.window import BOOL_ROWS, FLOAT_ROWS, INT_ROWS, delivery_views

from .engine.fields import Comms
from .engine.fields import HighwayParam as P
from .engine.highway import communicate, move_and_score, observe
from .observations.paper import observe_views
from .world.world import ACTION, COLLISION, X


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


class FloatWork(IntEnum):
    """Rows of the step's float workspace (then the delivery's ``FLOAT_ROWS``), N + 1 long."""

    OWN_X = 0  # the observers' own state, for the observation
    OWN_V = 1
    REWARD = 2  # every vehicle's, as the engine's step writes them
    V_OUT = 3


class IntWork(IntEnum):
    OWN_LANE = 0
    ROW_OF = 1  # the observation's: each vehicle's row
    LANE_OUT = 2


class BoolWork(IntEnum):
    ON = 0  # on the road and not forgotten
    READERS = 1  # every table is read: all True
    ALIVE = 2  # the live agents
    DONE = 3


FLOAT_DELIVERY, INT_DELIVERY, BOOL_DELIVERY = len(FloatWork), len(IntWork), len(BoolWork)


def step_workspace(n: int, slots: int) -> tuple[np.ndarray, ...]:
    """The buffers ``step_kernel`` reuses for a road of ``n`` vehicles and observations of
    ``slots`` slots: float, int and bool rows, and the observers' slots (3, n, slots)."""
    ints = np.zeros((INT_DELIVERY + INT_ROWS, n + 1), np.int64)
    bools = np.zeros((BOOL_DELIVERY + BOOL_ROWS, n + 1), np.bool_)
    bools[BoolWork.READERS] = True
    return np.zeros((FLOAT_DELIVERY + FLOAT_ROWS, n + 1)), ints, bools, np.zeros((3, n, slots))


@njit(cache=True, _nrt=False)
def step_kernel(f, ints, sorted_, live, live_action, p, now_s, fout, iout, obs, data, count, cursor, gone, flight,
                state, uniforms, wf, wi, wb, slots):
    """One env step to the time ``now_s`` after it. ``fout`` (3, live) receives reward, x,
    v; ``iout`` (3, live) terminated, collided and 1-based lane. Returns (egos still on the
    road, agents terminated, agents collided, bad, links): ``bad`` is the live position of
    the first action outside 0 .. 3L - 1 (nothing was stepped) or -1; ``links`` what the
    delivery returned (``Comms.DIRECT``, ``Comms.BEACONS``: < 0 if it could not finish,
    and the observations are not made; BEACONS: ``comms.flight.ROOM_LOW`` after a finished
    step that left too little room for the next), else -1. When an agent is done, or with
    ``Comms.OUTSIDE``, the env delivers and observes. ``wf`` .. ``slots``: ``step_workspace``.
    """
    n = f.shape[1]
    n_actions = 3 * p[P.LANES]
    for k in range(live.size):
        if live_action[k] < 0 or live_action[k] >= n_actions:
            return 0, 0, 0, k, -1
    alive, done = wb[BoolWork.ALIVE, :n], wb[BoolWork.DONE, :n]
    action = ints[ACTION]
    for i in range(n):
        alive[i] = False
    for k in range(live.size):
        alive[live[k]] = True
        action[live[k]] = live_action[k]
    reward_out, v_out, lane_out = wf[FloatWork.REWARD, :n], wf[FloatWork.V_OUT, :n], wi[IntWork.LANE_OUT, :n]
    egos_left, terminated = move_and_score(f, ints, sorted_, alive, action, p, reward_out, done, v_out, lane_out)
    collided = 0
    for k in range(live.size):
        i = live[k]
        hit = ints[COLLISION, i]
        fout[FloatOut.R, k], fout[FloatOut.OUT_X, k], fout[FloatOut.OUT_V, k] = reward_out[i], f[X, i], v_out[i]
        iout[IntOut.TERMINATED, k], iout[IntOut.COLLIDED, k], iout[IntOut.OUT_LANE, k] = done[i], hit, lane_out[i] + 1
        collided += hit != 0
    stage = int(p[P.COMMS])
    if terminated or stage == Comms.OUTSIDE:
        return egos_left, terminated, collided, -1, -1
    observing = observe_views(wf[FloatWork.OWN_X:FloatWork.OWN_V + 1], wi[IntWork.OWN_LANE:IntWork.ROW_OF + 1],
                              slots, n)
    links = communicate(f, ints, data, count, cursor, gone, wb[BoolWork.READERS, :n], p, now_s, wb[BoolWork.ON, :n],
                        delivery_views(wf[FLOAT_DELIVERY:], wi[INT_DELIVERY:], wb[BOOL_DELIVERY:], n),
                        (flight, state, uniforms))  # (the truth: nothing delivered, 0 links)
    if links >= 0:
        observe(f, ints, sorted_, live, data, count, p, now_s, obs, observing)
        if stage == Comms.BEACONS and room_low(flight, state, uniforms, p[P.DRAWS] != 0):
            links = ROOM_LOW  # observed, but make room before the next step
    return egos_left, terminated, collided, -1, links
