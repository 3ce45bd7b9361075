"""B highways stepped in one compiled call, episodes reset inside it.

State is the per-highway packed arrays with a leading batch axis. Finished agents keep
their slot: ``alive`` says who is still on the road. An episode that ends is reset in
the same call (its last observations kept in ``final_obs``), from the counter-based
stream of (seed, env, episode), and a lossy channel draws step t's losses from that of
(seed, env, episode, t), so results do not depend on how the batch is split. A channel
through the air keeps each highway's messages in a queue of its own, sized for the most
a step can put in the air times the steps they fly (``BatchedEnv._allocate``). A
delivery straight into the tables that finds a row full stops the call (``GROW``), saying
where each highway stands (``Stage``): the caller grows the tables and calls again, and
the call goes on from there.

The ParallelEnv steps through the same call as a batch of one highway (``step_live``):
the world's arrays and its network's viewed with a leading axis, its episodes started
outside the call (``P.AUTORESET`` off) and its queue through the air the network's
(``P.NETWORK_QUEUE``), whose Generator draws the losses ahead and which grows when low,
and its tables' rows copied (``windowed`` None, which compiles the windowed rows out:
``engine.highway``).
"""

from __future__ import annotations

from enum import IntEnum

import numba
import numpy as np
from numba import njit

from comms.flight import NEXT_UNIFORM, ROOM_LOW, TABLE_FULL, clear_queue, links_in_range, room_low
from comms.streams import stream_key, uniform
from comms.window import BOOL_ROWS

from ..observations.paper import observe_views
from ..policies.random_speed import _choose
from ..world.placement import place_lanes
from ..world.world import COLLISION, IS_EGO, LANE, OFF_ROAD, X, X_PREV
from .fields import Comms
from .fields import HighwayParam as P
from .highway import communicate, leave, move_and_score, observe, observe_windowed, start_highway


class Flag(IntEnum):
    """Rows of the per-vehicle flags (B, len(Flag), N)."""

    ALIVE = 0
    TERMINATED = 1  # in the last step
    COLLIDED = 2
    TRUNCATED = 3
    EQUIPPED = 4  # has V2X this episode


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
    X_BEFORE_M = 5  # x before the step (who collided with whom: ``world.collisions.collision_partners``)


class Clock(IntEnum):
    """Columns of the per-highway counters (B, len(Clock))."""

    EPISODE = 0
    STEPS = 1
    LINKS = 2  # what the last delivery returned: its links, or a ``comms.flight.Status``


class Stage(IntEnum):
    """Where a highway stands within a call (B,): all at TO_STEP between calls."""

    TO_STEP = 0
    TO_DELIVER = 1  # its step's delivery found a table row full: deliver again
    TO_FIRST_LOOK = 2  # so did its new episode's first delivery
    STEPPED = 3


class FloatWork(IntEnum):
    """Rows of the call's float workspace (len(FloatWork) + FLOAT_ROWS, N + 1)."""

    X0 = 0  # an episode's start
    V0 = 1
    V_OUT = 2
    OWN_X = 3  # the observers' own state, for the observation
    OWN_V = 4
    EXTRA = 5  # the placement's
    GAPS = 6


class IntWork(IntEnum):
    """Rows of the call's int workspace (len(IntWork) + INT_ROWS, N + 1)."""

    LANE0 = 0
    WHO = 1  # the slots that observe
    ACT = 2
    SCRIPTED_ACT = 3
    LANE_OUT = 4
    SCRIPTED = 5  # the scripted slots (a prefix)
    OWN_LANE = 6
    ROW_OF = 7  # the observation's: each vehicle's row
    PLACE_ORDER = 8
    PLACE_BUFFER = 9


class BoolWork(IntEnum):
    """Rows of the call's bool workspace (len(BoolWork) + BOOL_ROWS, N + 1)."""

    DONE = 0
    WAS_ALIVE = 1
    ON = 2


# Where the delivery's rows start in the bool workspace (numba takes no len() of an IntEnum).
BOOL_DELIVERY = len(BoolWork)
BAD_NONE = -1
COMMS_FAILED = -2  # a delivery found no room (the batch's buffers are sized so that none can)
GROW = -3  # a table row is full: grow the tables and call again (``Stage``)
LOSSES = 0x4C4F  # the branch of an episode's stream that draws a channel's losses ("LO")
EQUIPMENT = 0x4551  # the branch of an episode's stream that draws who has V2X ("EQ"; the env's too)
# The kernels run without numba's reference counting (``_nrt=False``): atomic counts on
# every array view took half their time. So they, and all they call, allocate nothing:
# the workspace is made once, with the batch (``workspace``).
KERNEL = {"cache": True, "nogil": True, "_nrt": False}


def workspace(lanes: int, n_per_lane: int, n: int, width: int) -> tuple[np.ndarray, ...]:
    """The buffers ``reset_batch`` and ``step_batch`` reuse for every highway: float, int and
    bool rows of N + 1 (``FloatWork``, ``IntWork``, ``BoolWork``, then the delivery's bools:
    its floats and ints are each highway's, ``windows_f`` and ``windows_i``), the uniforms,
    traffic x and v of a placement (4, lanes, n_per_lane), the observation's slots (3, N,
    2L) and rows (N, width)."""
    return (np.zeros((len(FloatWork), n + 1)), np.zeros((len(IntWork), n + 1), np.int64),
            np.zeros((BOOL_DELIVERY + BOOL_ROWS, n + 1), np.bool_), np.zeros((4, lanes, n_per_lane)),
            np.zeros((3, n, width // 2)), np.zeros((n, width), np.int64))


def compiled_for(kernel, args: tuple):
    """``kernel`` compiled for the types of ``args``, to be called without the dispatcher's
    type checks (a quarter of a one-highway step): only with arrays of these very types,
    bound once and changed in place, or (the tables, when they grow) replaced by arrays
    made alike."""
    return kernel.compile(tuple(numba.typeof(a) for a in args))


@njit(cache=True, inline="always")
def _views(wf, wi, slots, n):
    """The observation's buffers, as views of the workspace."""
    return observe_views(wf[FloatWork.OWN_X:FloatWork.OWN_V + 1], wi[IntWork.OWN_LANE:IntWork.ROW_OF + 1], slots, n)


@njit(cache=True, inline="always")
def _window(windows_f, windows_i, wb, b):
    """Highway b's delivery buffers (of ``comms.window.delivery_views``): its floats and
    ints, which keep its road order and, windowed, its last window from step to step, and
    the call's bools."""
    return windows_f[b], windows_i[b], wb[BOOL_DELIVERY:]


@njit(cache=True, inline="always")  # (a call would pass every buffer of ``deliveries`` along)
def deliver(b, f, ints, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, roles, p, windowed,
            now_s, clock, seed, on, wb):
    """Highway ``b``'s delivery at ``now_s`` (``highway.communicate``), what it returned kept
    in its ``Clock.LINKS``. A lossy channel's draws through the batch's queue come first:
    one uniform per link, from the stream of (seed, env, episode) and the step. A network's
    queue (``P.NETWORK_QUEUE``) has them drawn ahead; a delivery into it that finished
    but left it short of room for the next is kept as ``ROOM_LOW``."""
    fb, ib, gb = f[b], ints[b], gone[b]
    through_air, network_queue = int(p[P.COMMS]) == Comms.BEACONS, p[P.NETWORK_QUEUE] != 0
    if through_air and p[P.DRAWS] != 0 and not network_queue:
        for k in range(on.size):
            on[k] = ib[LANE, k] != OFF_ROAD and not gb[k]
        links = links_in_range(queue[b], fb[X], on, p[P.RANGE_M])
        key = stream_key(stream_key(seed, b, clock[b, Clock.EPISODE]), LOSSES, clock[b, Clock.STEPS])
        for c in range(links):
            uniforms[b, c] = uniform(key, c)
        queue[b, NEXT_UNIFORM] = 0
    links = communicate(fb, ib, data[b], count[b], cursor[b], gb, roles[Role.OBSERVER], p, now_s, on,
                        _window(windows_f, windows_i, wb, b), (flight[b], queue[b], uniforms[b]), windowed)
    clock[b, Clock.LINKS] = links
    if links >= 0 and through_air and network_queue and room_low(flight[b], queue[b], uniforms[b], p[P.DRAWS] != 0):
        clock[b, Clock.LINKS] = ROOM_LOW
    return links


@njit(cache=True)
def place_episode(b, f, ints, sorted_, windows_i, queue, count, cursor, gone, flags, out, clock, t_s, p, placement,
                  egos, seed, wf, wi, lanes_f):
    """Highway ``b``'s vehicles placed from its episode's stream, who has V2X drawn from its
    branch (each vehicle with probability ``comms.penetration``, egos always unless
    ``comms.egos_equipped`` is false; nothing drawn at 1: those without are silent and deaf,
    as vehicles forgotten), its tables and queue emptied."""
    n = f.shape[2]
    u, x0, v0, lane0 = lanes_f[:2], wf[FloatWork.X0], wf[FloatWork.V0], wi[IntWork.LANE0]
    traffic_x, traffic_v = lanes_f[2], lanes_f[3]
    key = stream_key(seed, b, clock[b, Clock.EPISODE])
    lanes, n_per_lane = traffic_x.shape
    c = 0
    for r in range(2):
        for lane in range(lanes):
            for j in range(n_per_lane):
                u[r, lane, j] = uniform(key, c)
                c += 1
    place_lanes(u, placement, traffic_x, traffic_v, wf[FloatWork.EXTRA:FloatWork.GAPS + 1],
                wi[IntWork.PLACE_ORDER:IntWork.PLACE_BUFFER + 1])
    k = egos.shape[1]
    for m in range(k):
        x0[m], v0[m], lane0[m] = egos[0, m], egos[1, m], int(egos[2, m])
    for lane in range(lanes):
        for j in range(n_per_lane):
            m = k + lane * n_per_lane + j
            x0[m], v0[m], lane0[m] = traffic_x[lane, j], traffic_v[lane, j], lane
    start_highway(f[b], ints[b], sorted_[b], flags[b, Flag.ALIVE], out[b, Out.TARGET_MPS], count[b], cursor[b],
                  gone[b], x0[:n], v0[:n], lane0[:n], p)
    equipped, silent = flags[b, Flag.EQUIPPED], gone[b]
    share, egos_always = p[P.PENETRATION], p[P.EGOS_EQUIPPED] != 0
    equipment = stream_key(key, EQUIPMENT, 0)
    for m in range(n):
        equipped[m] = share >= 1.0 or (egos_always and ints[b, IS_EGO, m] != 0) or uniform(equipment, m) < share
        silent[m] = not equipped[m]
    t_s[b] = 0.0
    clock[b, Clock.STEPS] = 0
    windows_i[b, 0, n] = 0  # (no road order, nor window, of this episode yet)
    if queue.shape[1]:  # (a channel through the air: its queue emptied, as a new network's)
        clear_queue(queue[b], n)


@njit(cache=True)
def first_look(b, f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, flags,
               clock, roles, p, windowed, seed, obs, wf, wi, wb, slots, rows):
    """Highway ``b``'s delivery at time 0 and its observers' first observations. Returns
    the links delivered, or a ``comms.flight.Status`` (TABLE_FULL: nothing observed)."""
    n = f.shape[2]
    links = deliver(b, f, ints, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, roles, p,
                    windowed, 0.0, clock, seed, wb[BoolWork.ON, :n], wb)
    if links == TABLE_FULL:
        return links
    who = wi[IntWork.WHO]
    m = _observers(roles, flags[b, Flag.ALIVE], who)
    into = _into(who[:m], obs[b], rows)
    if windowed is None:  # (in this body, not an inlined one's: see ``engine.highway``)
        observe(f[b], ints[b], sorted_[b], who[:m], data[b], count[b], p, 0.0, into, _views(wf, wi, slots, n))
    else:
        observe_windowed(f[b], ints[b], sorted_[b], who[:m], data[b], count[b], p, 0.0, into,
                         _views(wf, wi, slots, n), _window(windows_f, windows_i, wb, b), windowed)
    _scatter(who[:m], rows, obs[b])
    return links


# Each kernel observes at as few sites as it can: each inlined copy of the observation
# costs tens of seconds of compiling.
@njit(cache=True, inline="always")
def _into(who, obs, rows):
    """Where the observations of the slots ``who`` go: straight into their place in ``obs``
    (N, 4L) when everyone observes, in slot order; else the first rows of ``rows``."""
    return obs if who.size == obs.shape[0] else rows


@njit(cache=True, inline="always")
def _scatter(who, rows, obs):
    """The observations made into ``rows`` (``_into``) into their rows of ``obs``."""
    if who.size == obs.shape[0]:
        return
    for r in range(who.size):
        for c in range(obs.shape[1]):
            obs[who[r], c] = rows[r, c]


@njit(cache=True, inline="always")
def _observers(roles, alive, out):
    """The slots of the alive observers into the front of ``out``; their number."""
    k = 0
    for i in range(alive.size):
        if alive[i] and roles[Role.OBSERVER, i]:
            out[k] = i
            k += 1
    return k


@njit(cache=True, inline="always")
def _resuming(stages, lo, hi):
    """Whether this call goes on where the last stopped (``GROW``): then it skips the
    highways stepped already and resumes the one that stopped at its stage."""
    for b in range(lo, hi):
        if stages[b] != Stage.TO_STEP:
            return True
    return False


@njit(cache=True, inline="always")
def _stopped(links, stages, lo, hi, b, stage, p):
    """What a call over highways lo .. hi - 1 returns once highway ``b``'s delivery returned
    ``links`` < 0: GROW for a full row of a table that grows, the highways before ``b``
    marked stepped and ``b`` to resume at ``stage``; COMMS_FAILED for anything else, the
    stages cleared."""
    if links == TABLE_FULL and int(p[P.COMMS]) == Comms.DIRECT:
        for done in range(lo, b):
            stages[done] = Stage.STEPPED
        stages[b] = stage
        return GROW
    stages[lo:hi] = Stage.TO_STEP
    return COMMS_FAILED


@njit(**KERNEL)
def reset_batch(f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, flags, out,
                clock, stages, ended, t_s, roles, p, windowed, placement, egos, seed, obs, wf, wi, wb, lanes_f, slots,
                rows, lo, hi):
    """Episode 0 of highways lo .. hi - 1. Returns BAD_NONE, GROW (call again once the
    tables grew) or COMMS_FAILED."""
    x0, v0, lane0 = wf[FloatWork.X0], wf[FloatWork.V0], wi[IntWork.LANE0]
    resuming = _resuming(stages, lo, hi)
    for b in range(lo, hi):
        stage = stages[b] if resuming else Stage.TO_STEP
        if stage == Stage.STEPPED:
            continue
        if stage == Stage.TO_STEP:
            clock[b, Clock.EPISODE] = 0
            ended[b] = False
            flags[b, Flag.TERMINATED:] = False
            place_episode(b, f, ints, sorted_, windows_i, queue, count, cursor, gone, flags, out, clock, t_s, p,
                          placement, egos, seed, wf, wi, lanes_f)
        links = first_look(b, f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor,
                           gone, flags, clock, roles, p, windowed, seed, obs, wf, wi, wb, slots, rows)
        if links < 0:
            return _stopped(links, stages, lo, hi, b, Stage.TO_FIRST_LOOK, p)
        for k in range(f.shape[2]):  # (the start is kept in the workspace while a call waits for room)
            out[b, Out.X_M, k], out[b, Out.V_MPS, k], out[b, Out.LANE, k] = x0[k], v0[k], lane0[k] + 1
            out[b, Out.REWARD, k] = 0.0
    if resuming:
        stages[lo:hi] = Stage.TO_STEP
    return BAD_NONE


@njit(**KERNEL)
def first_bad_action(flags, roles, p, actions, lo, hi):
    """b * N + k of the first action of highways lo .. hi - 1 outside 0 .. 3L - 1 of an alive
    agent that is not scripted (the others' actions are ignored), or BAD_NONE."""
    n, n_actions = actions.shape[1], 3 * int(p[P.LANES])
    flat, outside = actions[lo:hi].reshape(-1), False
    for i in range(flat.size):  # (actions are most often all legal: one pass that the compiler vectorises says so)
        outside |= np.uint64(flat[i]) >= np.uint64(n_actions)
    if not outside:
        return BAD_NONE
    for b in range(lo, hi):
        for k in range(n):
            if not 0 <= actions[b, k] < n_actions and flags[b, Flag.ALIVE, k] and not roles[Role.SCRIPTED, k]:
                return b * n + k
    return BAD_NONE


@njit(**KERNEL)
def step_batch(f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, flags, out,
               clock, stages, ended, t_s, roles, p, windowed, placement, egos, seed, actions, checked, focus, obs,
               final_obs, wf, wi, wb, lanes_f, slots, rows, lo, hi):
    """One step of highways lo .. hi - 1 under ``actions`` (unless ``checked``, by
    ``first_bad_action``, checked first). Returns BAD_NONE; b * N + k of the first action of an
    alive agent outside 0 .. 3L - 1 (then nothing was stepped); GROW (call again once the
    tables grew: the step goes on where it stopped); or COMMS_FAILED (its delivery's Status in
    ``Clock.LINKS``). ``focus`` >= 0: that agent's end ends the episode (a single-agent view).
    An ended episode (``ended``) starts the next inside the call with ``P.AUTORESET``; with
    ``Comms.OUTSIDE`` the step stops once scored, the caller's network to deliver, observe
    and take the finishers off the road."""
    n = actions.shape[1]
    resuming = _resuming(stages, lo, hi)
    if not (checked or resuming):  # (a call that goes on has stepped some highways already)
        bad = first_bad_action(flags, roles, p, actions, lo, hi)
        if bad != BAD_NONE:
            return bad
    observing = _views(wf, wi, slots, n)
    act, scripted_act, lane_out = wi[IntWork.ACT, :n], wi[IntWork.SCRIPTED_ACT], wi[IntWork.LANE_OUT, :n]
    done, was_alive, on = wb[BoolWork.DONE, :n], wb[BoolWork.WAS_ALIVE], wb[BoolWork.ON, :n]
    v_out, who = wf[FloatWork.V_OUT, :n], wi[IntWork.WHO]
    n_scripted = 0
    for k in range(n):
        if roles[Role.SCRIPTED, k]:
            wi[IntWork.SCRIPTED, n_scripted] = k
            n_scripted += 1
    scripted = wi[IntWork.SCRIPTED, :n_scripted]
    n_uniforms = lanes_f[:2].size  # an episode's first draws place it; the steps' come after
    dt, max_steps, min_gap = p[P.DT_S], p[P.MAX_STEPS], p[P.MIN_GAP_M]
    p_change, outside, autoreset = p[P.P_SPEED_CHANGE], int(p[P.COMMS]) == Comms.OUTSIDE, p[P.AUTORESET] != 0
    for b in range(lo, hi):
        stage = stages[b] if resuming else Stage.TO_STEP
        if stage == Stage.STEPPED:
            continue
        fb, ib, sb, alive = f[b], ints[b], sorted_[b], flags[b, Flag.ALIVE]
        if stage == Stage.TO_STEP:
            for k in range(n):
                was_alive[k], done[k], act[k] = alive[k], False, actions[b, k]
            if p_change > 0 and n_scripted:  # the scripted drivers' new wanted speeds (TargetSpeeds), this step's draws
                key = stream_key(seed, b, clock[b, Clock.EPISODE])
                base = n_uniforms + 2 * n * clock[b, Clock.STEPS]
                for i in scripted:
                    if uniform(key, base + 2 * i) < p_change:
                        out[b, Out.TARGET_MPS, i] = p[P.SPEED_MIN_MPS] + \
                            (p[P.SPEED_MAX_MPS] - p[P.SPEED_MIN_MPS]) * uniform(key, base + 2 * i + 1)
            _choose(scripted, out[b, Out.TARGET_MPS], fb, ib, dt, min_gap, scripted_act)
            for r in range(n_scripted):
                act[scripted[r]] = scripted_act[r]
            t_s[b] += dt
            clock[b, Clock.STEPS] += 1
            rew = out[b, Out.REWARD]
            rew[:] = 0.0
            egos_left, n_done = move_and_score(fb, ib, sb, alive, act, p, rew, done, v_out, lane_out)
            ended_for_all = clock[b, Clock.STEPS] >= max_steps or egos_left == 0
            for k in range(n):
                flags[b, Flag.TERMINATED, k] = was_alive[k] and done[k]
                flags[b, Flag.COLLIDED, k] = was_alive[k] and ib[COLLISION, k] != 0
                # The step that ends the episode truncates everyone in it, finishers too (as the env).
                flags[b, Flag.TRUNCATED, k] = ended_for_all and was_alive[k]
                if was_alive[k]:
                    out[b, Out.X_M, k], out[b, Out.V_MPS, k], out[b, Out.LANE, k] = fb[X, k], v_out[k], lane_out[k] + 1
                    out[b, Out.X_BEFORE_M, k] = fb[X_PREV, k]
            focus_done = focus >= 0 and flags[b, Flag.TERMINATED, focus]
            ended[b] = ended_for_all or focus_done  # (a single-agent view starts anew when its agent is done)
            if outside:
                continue
            if n_done:  # the finishers' last look at the road, before they leave it
                m = 0
                for k in range(n):
                    if was_alive[k] and done[k] and roles[Role.OBSERVER, k]:
                        who[m] = k
                        m += 1
                into = _into(who[:m], obs[b], rows)
                if windowed is None:  # (see first_look)
                    observe(fb, ib, sb, who[:m], data[b], count[b], p, t_s[b], into, observing)
                else:
                    observe_windowed(fb, ib, sb, who[:m], data[b], count[b], p, t_s[b], into, observing,
                                     _window(windows_f, windows_i, wb, b), windowed)
                _scatter(who[:m], rows, obs[b])
                leave(fb, ib, sb, alive, gone[b], done)
        if stage != Stage.TO_FIRST_LOOK:
            links = deliver(b, f, ints, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, roles,
                            p, windowed, t_s[b], clock, seed, on, wb)
            if links < 0:
                return _stopped(links, stages, lo, hi, b, Stage.TO_DELIVER, p)
            m = _observers(roles, alive, who)
            into = _into(who[:m], obs[b], rows)
            if windowed is None:  # (see first_look)
                observe(fb, ib, sb, who[:m], data[b], count[b], p, t_s[b], into, observing)
            else:
                observe_windowed(fb, ib, sb, who[:m], data[b], count[b], p, t_s[b], into, observing,
                                 _window(windows_f, windows_i, wb, b), windowed)
            _scatter(who[:m], rows, obs[b])
            if ended[b] and autoreset:
                for k in range(n):
                    for c in range(obs.shape[2]):
                        final_obs[b, k, c] = obs[b, k, c]
                clock[b, Clock.EPISODE] += 1
                place_episode(b, f, ints, sorted_, windows_i, queue, count, cursor, gone, flags, out, clock, t_s, p,
                              placement, egos, seed, wf, wi, lanes_f)
                stage = Stage.TO_FIRST_LOOK
        if stage == Stage.TO_FIRST_LOOK:
            links = first_look(b, f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor,
                               gone, flags, clock, roles, p, windowed, seed, obs, wf, wi, wb, slots, rows)
            if links < 0:
                return _stopped(links, stages, lo, hi, b, Stage.TO_FIRST_LOOK, p)
    if resuming:
        stages[lo:hi] = Stage.TO_STEP
    return BAD_NONE


class LiveFloat(IntEnum):
    """Rows of ``step_live``'s float outcome, one column per live agent."""

    REWARD = 0
    X_M = 1
    V_MPS = 2


class LiveInt(IntEnum):
    """Rows of ``step_live``'s int outcome, one column per live agent."""

    TERMINATED = 0
    COLLIDED = 1
    LANE = 2  # 1-based


@njit(**KERNEL)
def step_live(live, live_action, fout, iout, obs_live, f, ints, sorted_, data, windows_f, windows_i, flight, queue,
              uniforms, count, cursor, gone, flags, out, clock, stages, ended, t_s, roles, p, windowed, placement, egos,
              seed, actions, checked, focus, obs, final_obs, wf, wi, wb, lanes_f, slots, rows, lo, hi):
    """``step_batch`` of highway 0 as the env steps it, in the order of its ``live`` slots:
    their actions (``live_action``) scattered into ``actions`` first, their outcome gathered
    after (``LiveFloat``, ``LiveInt``) and their observations (into ``obs_live``: stale where
    the delivery did not finish). Returns what ``step_batch`` returned."""
    for k in range(live.size):
        actions[0, live[k]] = live_action[k]
    code = step_batch(f, ints, sorted_, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, flags,
                      out, clock, stages, ended, t_s, roles, p, windowed, placement, egos, seed, actions, checked,
                      focus, obs, final_obs, wf, wi, wb, lanes_f, slots, rows, lo, hi)
    if code != BAD_NONE and code != COMMS_FAILED:  # (nothing stepped, or the step goes on once the tables grew)
        return code
    for k in range(live.size):
        i = live[k]
        fout[LiveFloat.REWARD, k], fout[LiveFloat.X_M, k] = out[0, Out.REWARD, i], out[0, Out.X_M, i]
        fout[LiveFloat.V_MPS, k] = out[0, Out.V_MPS, i]
        iout[LiveInt.TERMINATED, k] = flags[0, Flag.TERMINATED, i]
        iout[LiveInt.COLLIDED, k] = flags[0, Flag.COLLIDED, i]
        iout[LiveInt.LANE, k] = int(out[0, Out.LANE, i])
        for c in range(obs_live.shape[1]):
            obs_live[k, c] = obs[0, i, c]
    return code
