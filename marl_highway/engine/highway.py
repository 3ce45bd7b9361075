"""One highway's reset and step on its packed arrays, as compiled functions.

The step of every path is made of these: the batch's (``engine.batch.step_batch``, of
which the ParallelEnv's step is the B = 1 view) and the training runs'. Every agent is
scored by eq. (6), finished and crashed vehicles leave the road, then one delivery,
straight into the tables (``Comms.DIRECT``), through the air (``Comms.BEACONS``) or none
(``Comms.TRUTH``; with ``Comms.OUTSIDE`` the env's network delivers after the call), and
the paper observations.

``windowed``, which the delivery and ``observe_windowed`` take: whether a direct
delivery's tables hold windowed rows (``comms.window.deliver_windowed``: the batch's,
which only its observations and ``BatchedEnv.table_row`` read), or every entry copied into
its row (the env's network's, which anyone may read; ``observe`` reads those). None:
always copied, as in the env's and the training runs' kernels and a batch's that does not
deliver straight into its tables, which then compile none of the windowed code (which
would double the env's compiling); a batch's that does, ``Windowed(True)``, compiles none
of the copied rows' observation. (Numba prunes a branch on ``windowed is None`` by the
argument's type, but inlines first: so the kernel's own body must choose between
``observe`` and ``observe_windowed``, as ``engine.batch`` does.)
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import typeof_impl

from comms.flight import beacon_step
from comms.window import PARALLEL_MIN_VEHICLES, deliver_in_range_buffers, deliver_windowed

from ..observations.paper import observe_paper, observe_paper_windowed
from ..rewards import reward
from ..world.world import (A, ACTION, COLLISION, IS_EGO, LANE, LEADER, LENGTH, OFF_ROAD, V, V_MAX, X, X_PREV,
                           _sort, step_world)
from .fields import Comms, HighwayParam, pack
from .fields import HighwayParam as P

MAINTAIN_LANE_1 = 2  # Table I "maintain" in lane 1: every vehicle's action before its first


class Windowed:
    """A batch's ``windowed`` (above): a bool that numba types as a literal, so that its
    kernels compile only the observation of the rows they hold. Numba prunes a kernel's
    ``windowed is None`` branch by the argument's type only when that is None or a literal:
    a plain bool would compile the copied rows' observation into the batch's kernels too."""

    __slots__ = ("value",)

    def __init__(self, value: bool):
        self.value = bool(value)

    def __bool__(self) -> bool:
        return self.value

    def __repr__(self) -> str:
        return f"Windowed({self.value})"


@typeof_impl.register(Windowed)
def _typeof_windowed(val, c):
    return types.BooleanLiteral(val.value)


def windowed_rows(p: np.ndarray, every_entry_read: bool = False) -> Windowed | None:
    """A kernel's ``windowed`` for its ``HighwayParam`` ``p``: rows delivered straight into
    the tables are windowed (only the observations read them, and see the truth where they
    hold it), unless something reads every entry; otherwise None, copied rows."""
    return Windowed(True) if int(p[P.COMMS]) == Comms.DIRECT and not every_entry_read else None


def uncovered(env) -> str | None:
    """What of a ``HighwayEnv``'s scenario the compiled highway does not cover, or None."""
    return uncovered_road(env) or uncovered_comms(env)


def uncovered_road(env) -> str | None:
    """What of a ``HighwayEnv``'s traffic and observations the compiled highway does not cover."""
    sc = env.scenario
    if sc.traffic.policy != "random_speed":
        return "traffic other than random speeds"
    if not env.observation_kind.in_step:
        return "observations other than the paper's"
    return None


def uncovered_comms(env) -> str | None:
    """What of a ``HighwayEnv``'s network the step's compiled call does not take."""
    sc = env.scenario
    if env.comms_path == "network" and not env.network.every_step_direct:
        return (f"comms {sc.comms.model} as configured (it covers the truth, and every vehicle beaconing every "
                "step, without jitter, metrics, channel load or CPM: on a deterministic channel without latency, "
                f"and on roads of under {PARALLEL_MIN_VEHICLES:,} vehicles with any constant reception probability "
                "and latency)")
    return None


def scenario_params(sc) -> np.ndarray:
    """A scenario's constants (``HighwayParam``) as the env steps them (its network's queue,
    no autoreset), the comms stage OUTSIDE and the beacon channel's unset (each reset sets
    them: they depend on the network it made)."""
    o, c = sc.observation, sc.comms
    return pack(HighwayParam, dt_s=sc.dt_s, finish_m=sc.road.finish_m,
                terminate_on_collision=sc.episode.on_collision == "terminate",
                collision_reward=sc.reward.collision_reward, speed_weight=sc.reward.speed_weight,
                normalised=sc.reward.speed_units == "normalised", n_d=o.n_d, n_v=o.n_v, x_max_m=o.x_max_m,
                signed=o.relative_speed == "signed", comms=Comms.OUTSIDE, range_m=c.range_m,
                max_age_s=c.max_age_s, sensor_range_m=c.sensor_range_m, dead_reckoning=c.dead_reckoning,
                min_gap_m=sc.traffic.min_gap_m, max_steps=sc.episode.max_steps,
                p_speed_change=-np.expm1(-sc.traffic.speed_change_hz * sc.dt_s),
                speed_min_mps=sc.traffic.speed_min_mps, speed_max_mps=sc.traffic.speed_max_mps, lanes=sc.road.lanes,
                n_per_lane=sc.traffic.n_per_lane, receive=1.0, draws=False, latency_s=0.0,
                penetration=c.penetration, egos_equipped=c.egos_equipped, network_queue=True, autoreset=False)


@njit(cache=True, inline="always")  # (a call would pass every buffer along, even to return 0)
def communicate(f, ints, data, count, cursor, gone, readers, p, now_s, on, buffers, beacons, windowed):
    """Every vehicle on the road (and not forgotten) beacons to all in range: straight into
    the tables (``Comms.DIRECT``), their rows copied or windowed
    (``windowed``, above); or through the air (``Comms.BEACONS``:
    ``comms.flight.beacon_step`` on ``beacons``, its (flight, state, uniforms)); nothing
    else. Only the tables of ``readers`` (a mask) are written. Returns the links made, or a
    ``comms.flight.Status``. ``on`` (a mask, overwritten) and ``buffers`` (the floats, ints
    and bools of ``comms.window.delivery_views``): buffers for the road's vehicles."""
    stage = int(p[P.COMMS])
    if stage != Comms.DIRECT and stage != Comms.BEACONS:
        return 0
    for k in range(on.size):
        on[k] = ints[LANE, k] != OFF_ROAD and not gone[k]
    if stage == Comms.BEACONS:
        flight, state, uniforms = beacons
        return beacon_step(flight, state, uniforms, f[X], f[V], ints[LANE], f[A], on, p[P.RANGE_M], p[P.RECEIVE],
                           p[P.DRAWS] != 0, p[P.LATENCY_S], now_s, p[P.MAX_AGE_S], gone, data, count, cursor,
                           readers)
    if windowed is not None and windowed:
        return deliver_windowed(data, count, cursor, f[X], f[V], ints[LANE], f[A], on, p[P.RANGE_M], now_s,
                                p[P.MAX_AGE_S], gone, readers, buffers)
    return deliver_in_range_buffers(data, count, cursor, f[X], f[V], ints[LANE], f[A], on, on, p[P.RANGE_M], now_s,
                                    p[P.MAX_AGE_S], gone, readers, buffers)


@njit(cache=True)
def start_highway(f, ints, sorted_, alive, target_mps, count, cursor, gone, x0_m, v0_mps, lane0, p):
    """Start an episode from the given vehicles (``World.__init__``, and tables emptied);
    the scripted targets are the initial speeds within the traffic's range
    (``TargetSpeeds``). The env's first delivery follows: ``communicate`` at time 0."""
    for k in range(x0_m.size):
        f[X, k], f[V, k], f[A, k] = x0_m[k], v0_mps[k], 0.0
        ints[LANE, k], ints[ACTION, k], ints[COLLISION, k] = lane0[k], MAINTAIN_LANE_1, 0
        target_mps[k] = min(max(v0_mps[k], p[P.SPEED_MIN_MPS]), p[P.SPEED_MAX_MPS])
        alive[k], gone[k] = True, False
        count[k] = cursor[k] = 0
        f[X_PREV, k] = x0_m[k]
    _sort(f, ints, sorted_)


@njit(cache=True, inline="always")
def move_and_score(f, ints, sorted_, alive, action, p, reward_out, done_out, v_out, lane_out):
    """One physical step of the alive vehicles under ``action`` (Table I, one per vehicle;
    checked by the caller), then eq. (6) into ``reward_out``, who is done into
    ``done_out`` and the speed and 0-based lane reached into ``v_out``, ``lane_out``, for
    the alive vehicles. Returns (egos still on the road, vehicles done)."""
    act = ints[ACTION]
    for k in range(alive.size):
        if alive[k]:
            act[k] = action[k]
    step_world(f, ints, sorted_, act, p[P.DT_S])
    finish_m, terminate_on_collision = p[P.FINISH_M], p[P.TERMINATE_ON_COLLISION] != 0
    egos_left = n_done = 0
    for k in range(alive.size):
        if not alive[k]:
            continue
        hit = ints[COLLISION, k] != 0
        ego = ints[IS_EGO, k] != 0
        # Every vehicle that crashes is done under on_collision = "terminate" (a learning
        # traffic vehicle as much as an ego); only egos finish.
        done = (ego and f[X, k] >= finish_m) or (terminate_on_collision and hit)
        reward_out[k] = reward(f[V, k], f[V_MAX, k], hit, p[P.COLLISION_REWARD], p[P.SPEED_WEIGHT],
                               p[P.NORMALISED] != 0)
        done_out[k], v_out[k], lane_out[k] = done, f[V, k], ints[LANE, k]
        egos_left += ego and not done
        n_done += done
    return egos_left, n_done


@njit(cache=True, inline="always")
def leave(f, ints, sorted_, alive, gone, done_out):
    """The alive vehicles that are done leave the road (``World.remove``) and fall silent
    (``Network.forget``)."""
    for k in range(alive.size):
        if alive[k] and done_out[k]:
            ints[LANE, k], f[V, k] = OFF_ROAD, 0.0
            alive[k], gone[k] = False, True
        f[X_PREV, k] = f[X, k]
    _sort(f, ints, sorted_)


@njit(cache=True, inline="always")  # (its scratch's arrays are passed along by a call, then sliced)
def observe(f, ints, sorted_, observers, data, count, p, now_s, out, scratch):
    """Paper observations (eq. (1), (4), (5)) of ``observers`` into ``out``
    (``observations.paper.observe_paper`` with this highway's constants), of tables whose
    rows are copied."""
    observe_paper(sorted_, f, ints, observers, data, count, now_s, int(p[P.COMMS]) == Comms.TRUTH,
                  p[P.SENSOR_RANGE_M], p[P.DEAD_RECKONING] != 0, int(p[P.N_D]), int(p[P.N_V]), p[P.X_MAX_M],
                  p[P.SIGNED] != 0, out, scratch)


@njit(cache=True, inline="always")
def observe_windowed(f, ints, sorted_, observers, data, count, p, now_s, out, scratch, window, windowed):
    """``observe`` of tables whose rows may be ``windowed`` (``window``: the delivery's
    buffers, whose last window they read)."""
    observe_paper_windowed(sorted_, f, ints, observers, data, count, now_s, int(p[P.COMMS]) == Comms.TRUTH,
                           p[P.SENSOR_RANGE_M], p[P.DEAD_RECKONING] != 0, int(p[P.N_D]), int(p[P.N_V]),
                           p[P.X_MAX_M], p[P.SIGNED] != 0, out, scratch, window, windowed)


@njit(cache=True)
def time_to_collision_s(f, ints, i: int) -> float:
    """Gap to the vehicle ahead in the lane over the closing speed; inf when not closing
    (``f``, ``ints``: a world's packed rows)."""
    j = ints[LEADER, i]
    if j < 0:
        return np.inf
    closing = f[V, i] - f[V, j]
    gap = f[X, j] - f[LENGTH, j] - f[X, i]
    return max(gap, 0.0) / closing if closing > 0 else np.inf
