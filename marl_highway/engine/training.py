"""A whole tabular learning run (``experiments.train.RunSpec``) in one compiled call.

``run`` gives what ``experiments.train.run`` gets through the PettingZoo env, bit for
bit, wherever ``unsupported(spec)`` finds nothing in the way: one learning ego among
scripted random-speed traffic with fixed target speeds, paper observations of the truth,
of the direct channel or of beacons through the air (a constant reception probability, a
fixed latency), any share of vehicles with V2X, with the network's measures or without
(``engine.measures``), and the learners of the paper. Initial states are placed by the
env's own placement from its own stream, who has V2X is drawn as the env draws it, a
lossy channel draws from each episode's network stream (``env._stream``, stepped on in
compiled code: ``comms.streams.pcg64_random``), and exploration from the learner's
Generator, so the two paths draw the same numbers in the same order.
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum
from functools import partial

import numpy as np
from gymnasium.utils import seeding
from numba import njit

from comms.streams import pcg64_words
from comms.table import NeighbourTable
from comms.window import BOOL_ROWS, FLOAT_ROWS, INT_ROWS

from ..env import HighwayEnv, _stream
from ..learners import Epsilon
from ..observations.paper import observe_views
from ..policies.random_speed import _choose
from ..world.placement import place_egos, place_traffic
from ..world.world import A, COLLISION, X, World, fixed_rows
from .fields import Algorithm, Comms, HighwayParam, LearnerParam, Outcome, pack
from .batch import EQUIPMENT
from .air import ChannelParam, air, channel_params, decided, deliver, draws_from_stream, start_air
from .highway import (leave, move_and_score, observe, observe_windowed, start_highway, time_to_collision_s,
                      uncovered_comms, uncovered_road, windowed_rows)
from .measures import Sum, measure_buffers, record_step, start_measures
from .tabular import act, epsilon, new_keys, pack_key, plan, update

ALGORITHMS = {"qlearning": Algorithm.QLEARNING, "sarsa": Algorithm.SARSA, "dyna_q": Algorithm.DYNA_Q}
COMPILED_OPTIONS = {"alpha", "discount", "epsilon", "q_init", "planning_steps"}  # what learner_params packs
EGO = 0  # ego_0: the first vehicle
TTC_THRESHOLD_S = 3.0
TRAIN, EVAL = 0, 1
PLAN_PHASE, PLAN_START, PLAN_TRACE, PLAN_NETWORK = range(4)  # columns of a run's plan of episodes
COMMS_FAILED = -2  # a beacon step found no room (the run's buffers are sized so that none can)
TRACE_X, TRACE_V, TRACE_A, TRACE_LANE = range(4)


def unsupported(spec, env: HighwayEnv | None = None) -> str | None:
    """Why ``spec`` needs the PettingZoo path, or None when the compiled run gives its bits."""
    if spec.algorithm not in ALGORITHMS:
        return f"algorithm {spec.algorithm}"
    other = [f.name for f in dataclasses.fields(spec.options)
             if f.name not in COMPILED_OPTIONS and getattr(spec.options, f.name) != f.default]
    if other:  # an option added to a learner runs through the env at other values until the compiled run packs it
        return f"learner option {other[0]}"
    env = _unmeasured(env or HighwayEnv(spec.scenario, **spec.overrides))
    sc = env.scenario
    if sc.ego.count != 1:
        return "more than one ego"
    if sc.traffic.speed_change_hz != 0:
        return "traffic other than random speeds held fixed"
    why = uncovered_road(env) or (uncovered_comms(env) if decided(env) is None else None)
    if why is None and _key_bits(env) * 4 * sc.road.lanes > 63:
        return "observations too fine to pack in 64 bits"
    return why


def _unmeasured(env: HighwayEnv) -> HighwayEnv:
    """``env``, or with ``comms.metrics`` on its twin without: the measures take the env's
    network the slow way, and the compiled run takes them itself, of the deliveries the
    twin's network makes (the same: measuring changes none)."""
    return HighwayEnv(env.scenario, **{"comms.metrics": False}) if env.scenario.comms.metrics else env


def measured(env: HighwayEnv) -> bool:
    """Whether a run of ``env`` takes the network's measures (``comms.metrics``)."""
    return env.scenario.comms.metrics and env.scenario.comms.model != "ground_truth"


def _key_bits(env: HighwayEnv) -> int:
    return int(np.max(env.observation_kind.space.nvec) - 1).bit_length()


def learner_params(spec, n_actions: int) -> np.ndarray:
    o = spec.options
    e: Epsilon = o.epsilon
    return pack(LearnerParam, algorithm=ALGORITHMS[spec.algorithm], alpha=o.alpha, discount=o.discount,
                epsilon_start=e.start, epsilon_decay=e.decay, epsilon_per_step=e.per == "step", q_init=o.q_init,
                planning_steps=getattr(o, "planning_steps", 0), n_actions=n_actions)


def _starts(env: HighwayEnv, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 3, N): x, v, lane of ``count`` episodes placed one after another from ``rng``
    (``World.from_scenario``, as ``HighwayEnv.reset`` calls it)."""
    sc = env.scenario
    ex, ev, el = place_egos(sc)
    out = np.empty((count, 3, sc.n_vehicles))
    for k in range(count):
        tx, tv, tl = place_traffic(sc, rng)
        out[k] = np.concatenate([ex, tx]), np.concatenate([ev, tv]), np.concatenate([el, tl])
    return out


def _networks(env: HighwayEnv, seed: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The networks of ``count`` episodes of an env reset with ``seed`` and then without
    one (``HighwayEnv.reset``'s): their streams as PCG64 words (count, 4) uint64, and who
    has V2X (count, N)."""
    seq = seeding.np_random(seed)[0].bit_generator.seed_seq
    words = [pcg64_words(_stream(seq, 2 * k)) for k in range(count)]
    equipped = [env._draw_equipped(partial(_stream, seq, 2 * k, EQUIPMENT)) for k in range(count)]
    n = env.scenario.n_vehicles
    return np.array(words, np.uint64).reshape(count, 4), np.array(equipped, bool).reshape(count, n)


def plan_episodes(spec, env: HighwayEnv, traffic_seed: int, eval_seed: int, draws: bool) -> tuple[np.ndarray, ...]:
    """The run's episodes in order: (phase, start, trace slot, network) rows, the starts,
    the networks' streams (one of zeros unless the network ``draws``:
    ``air.draws_from_stream``) and who has V2X in them (none unless not all have it:
    ``_networks``), and (phase, number) of each row. All follow ``train.run``'s seeding:
    fixed traffic resets every episode with the traffic seed (evaluations too); redrawn
    traffic seeds the first training and the first evaluation episode and continues their
    streams."""
    fixed = spec.traffic == "fixed"
    n_eval = spec.episodes // spec.eval_every if spec.eval_every else 0
    networks = int(draws or (env.scenario.comms.model != "ground_truth" and env.scenario.comms.penetration < 1))
    if fixed:
        starts = _starts(env, seeding.np_random(traffic_seed)[0], 1)
        words, equipped = _networks(env, traffic_seed, networks)
        train_start, eval_start = np.zeros(spec.episodes, np.int64), np.zeros(n_eval, np.int64)
    else:
        starts = np.concatenate([_starts(env, seeding.np_random(traffic_seed)[0], spec.episodes),
                                 _starts(env, seeding.np_random(eval_seed)[0], n_eval)])
        (w0, e0), (w1, e1) = _networks(env, traffic_seed, spec.episodes * networks), _networks(env, eval_seed,
                                                                                                n_eval * networks)
        words, equipped = np.concatenate([w0, w1]), np.concatenate([e0, e1])
        train_start, eval_start = np.arange(spec.episodes), spec.episodes + np.arange(n_eval)
    if not draws:  # (one stream of zeros, never drawn from)
        words = np.zeros((1, 4), np.uint64)
    rows, labels = [], []
    traced = {e: k for k, e in enumerate(sorted(set(spec.trace_episodes)))}
    for episode in range(spec.episodes):  # (an episode's network stream is numbered as its start)
        rows.append((TRAIN, train_start[episode], traced.get(episode, -1), train_start[episode] * networks))
        labels.append(("train", episode + 1))
        if spec.eval_every and (episode + 1) % spec.eval_every == 0:
            start = eval_start[(episode + 1) // spec.eval_every - 1]
            rows.append((EVAL, start, -1, start * networks))
            labels.append(("eval", episode + 1))
    return np.array(rows, np.int64), starts, words, equipped, labels


def run(spec, env: HighwayEnv, learner_seed: np.random.SeedSequence, traffic_seed: int,
        eval_seed: int) -> tuple[np.ndarray, np.ndarray, list]:
    """(outcomes, traces, labels): one ``Outcome`` row per episode of the plan, the traced
    episodes' (step, ``TRACE_*``) arrays, and each row's (phase, number). ``env``: the
    run's env (read, not stepped)."""
    why = unsupported(spec, env)
    if why:
        raise ValueError(f"run {spec.label!r}: the compiled engine does not cover {why}")
    measuring, env = measured(env), _unmeasured(env)
    (p, cp), sc, n_actions = channel_params(env), env.scenario, env.n_actions
    plan_rows, starts, streams, equipped, labels = plan_episodes(spec, env, traffic_seed, eval_seed,
                                                                 draws_from_stream(p, cp))
    start_lanes = starts[:, 2].astype(np.int64)
    windowed = windowed_rows(p, every_entry_read=measuring)  # (the measures read every entry)
    rows = _rows_needed[0]
    while True:  # (the same run from the start with a bigger table, if it needed one: the same bits)
        world = World(sc, *starts[0, :2], start_lanes[0], *_fixed(env))
        n = world.n
        # (Room for an entry about every vehicle: a row never fills.)
        table = NeighbourTable(n, capacity=n, with_sources=cp[ChannelParam.CPM_RANGE_M] > 0)
        outcomes = np.zeros((len(plan_rows), len(Outcome)))
        traces = np.zeros((len(set(spec.trace_episodes)), sc.episode.max_steps, 4))
        pairs = rows * n_actions
        used = _train(world.f, world.i, world.sorted, table.data, table.count, np.zeros(n, np.int64),
                      np.zeros(n, bool), p, learner_params(spec, n_actions), plan_rows, starts,
                      start_lanes, streams, equipped, _key_bits(env), np.random.default_rng(learner_seed),
                      np.empty((1, 4 * sc.road.lanes), np.int64), outcomes, traces, new_keys(rows),
                      np.empty((rows, n_actions)), np.empty(pairs), np.empty(pairs, np.int64),
                      np.full(pairs, -1, np.int8), np.empty(pairs, np.int64), np.zeros(3, np.int64),
                      *workspace(n, 4 * sc.road.lanes), cp, air(n, p), measuring, measure_buffers(n), windowed)
        if used == COMMS_FAILED:
            raise RuntimeError(f"run {spec.label!r}: a beacon step found no room in the run's buffers")
        if used != NEED_ROOM:
            return outcomes, traces, labels
        rows *= 2
        _rows_needed[0] = max(_rows_needed[0], rows)


def _fixed(env: HighwayEnv):
    """Every vehicle's length, v_max, acceleration and whether it is an ego."""
    return fixed_rows(env.scenario)[3:]


class FloatWork(IntEnum):
    """Rows of the run's float workspace (len(FloatWork) + FLOAT_ROWS, N + 1)."""

    TARGET = 0  # the scripted drivers' wanted speeds
    REWARD = 1
    V_OUT = 2
    OWN_X = 3  # the observer's, for the observation
    OWN_V = 4


class IntWork(IntEnum):
    """Rows of the run's int workspace (len(IntWork) + INT_ROWS, N + 1)."""

    ACTIONS = 0
    SCRIPTED_ACT = 1
    SCRIPTED = 2
    LANE_OUT = 3
    EGO = 4
    OWN_LANE = 5
    ROW_OF = 6


class BoolWork(IntEnum):
    """Rows of the run's bool workspace (len(BoolWork) + BOOL_ROWS, N + 1)."""

    ALIVE = 0
    DONE = 1
    ON = 2
    READERS = 3


FLOAT_DELIVERY, INT_DELIVERY, BOOL_DELIVERY = len(FloatWork), len(IntWork), len(BoolWork)
NEED_ROOM = -1  # _train ran out of rows for the states met: run it again with more
FIRST_ROWS = 4096  # rows of a first run's table; later runs start from the most one needed
_rows_needed = [FIRST_ROWS]  # (that most, in this process)


def workspace(n: int, width: int) -> tuple[np.ndarray, ...]:
    """The buffers ``_train`` reuses (rows, then the delivery's) and the observer's slots."""
    return (np.zeros((FLOAT_DELIVERY + FLOAT_ROWS, n + 1)), np.zeros((INT_DELIVERY + INT_ROWS, n + 1), np.int64),
            np.zeros((BOOL_DELIVERY + BOOL_ROWS, n + 1), np.bool_), np.zeros((3, 1, width // 2)))


# Without numba's reference counting (atomic counts on every array view cost the run a
# third of its time): the run allocates nothing, its table comes sized, and a run that
# meets more states than fit returns NEED_ROOM, to be run again with more (the same bits).
@njit(cache=True, nogil=True, _nrt=False)
def _train(f, ints, sorted_, data, count, cursor, gone, p, lp, plan_rows, starts, start_lanes, streams, equipped, bits,
           gen, obs, outcomes, traces, keys, q, model_r, model_next, model_done, seen, counters, wf, wi, wb, slots,
           cp, buffers, measuring, measures, windowed):
    """Every episode of the plan: ``train.run``'s loop (``train._episode``), step for step,
    and if ``measuring`` the network's measures (``engine.measures``: every table is then
    written). The tables' rows are ``windowed`` (``engine.highway``) or, with None, copied.
    Returns the rows of ``q`` used, NEED_ROOM or COMMS_FAILED."""
    n = f.shape[1]
    dyna = int(lp[LearnerParam.ALGORITHM]) == Algorithm.DYNA_Q
    cap = q.shape[0]
    n_rows, n_seen, received = counters[0:1], counters[1:2], counters[2:3]  # (received: the episode's receptions)
    episode = steps = 0  # the learner's counters: epsilon's t
    alive, target = wb[BoolWork.ALIVE, :n], wf[FloatWork.TARGET, :n]
    actions, scripted_act = wi[IntWork.ACTIONS, :n], wi[IntWork.SCRIPTED_ACT, :n - 1]
    scripted, ego = wi[IntWork.SCRIPTED, :n - 1], wi[IntWork.EGO, :1]
    for k in range(n - 1):
        scripted[k] = k + 1
    ego[0] = EGO
    reward_out, done_out = wf[FloatWork.REWARD, :n], wb[BoolWork.DONE, :n]
    v_out, lane_out = wf[FloatWork.V_OUT, :n], wi[IntWork.LANE_OUT, :n]
    scratch = observe_views(wf[FloatWork.OWN_X:FloatWork.OWN_V + 1], wi[IntWork.OWN_LANE:IntWork.ROW_OF + 1],
                            slots, 1)  # (one observer: the ego)
    deliveries = wf[FLOAT_DELIVERY:], wi[INT_DELIVERY:], wb[BOOL_DELIVERY:]  # (of ``delivery_views``)
    on, readers = wb[BoolWork.ON, :n], wb[BoolWork.READERS, :n]
    through_air = int(p[HighwayParam.COMMS]) == Comms.BEACONS
    flight, queue = buffers[:2]
    for k in range(n):
        readers[k] = measuring or k == EGO  # only the ego reads its table: the others' need not be written
    direct_range_m = p[HighwayParam.RANGE_M] if int(p[HighwayParam.COMMS]) == Comms.DIRECT else -1.0
    aoi_range_m = p[HighwayParam.X_MAX_M]  # (the env's: whom observations may use)
    dt, min_gap = p[HighwayParam.DT_S], p[HighwayParam.MIN_GAP_M]
    max_steps, finish_m = p[HighwayParam.MAX_STEPS], p[HighwayParam.FINISH_M]
    for row in range(plan_rows.shape[0]):
        greedy, trace = plan_rows[row, PLAN_PHASE] == EVAL, plan_rows[row, PLAN_TRACE]
        s = plan_rows[row, PLAN_START]
        start_highway(f, ints, sorted_, alive, target, count, cursor, gone, starts[s, 0], starts[s, 1], start_lanes[s],
                      p)
        received[0] = 0
        if equipped.shape[0]:  # the vehicles without V2X: silent and deaf, as if forgotten
            for k in range(n):
                gone[k] = not equipped[plan_rows[row, PLAN_NETWORK], k]
        if through_air:  # a new episode's network: an empty queue, and its own stream
            start_air(buffers, streams[plan_rows[row, PLAN_NETWORK]], cp, dt)
        deliveries[1][0, n] = 0  # (no road order, nor window, of this episode yet)
        links = deliver(f, ints, data, count, cursor, gone, readers, p, cp, 0.0, on, deliveries, buffers, received,
                        windowed)
        if links < 0:
            return COMMS_FAILED
        if measuring:
            start_measures(measures, 0.0)
            record_step(measures, f[X], on, 0.0, direct_range_m, flight, queue, aoi_range_m, data, count)
        t_s = 0.0
        if windowed is None:  # (the kernel's own body chooses: see engine.highway)
            observe(f, ints, sorted_, ego, data, count, p, t_s, obs, scratch)
        else:
            observe_windowed(f, ints, sorted_, ego, data, count, p, t_s, obs, scratch, deliveries, windowed)
        key = pack_key(obs[0], bits)
        eps_start = 0.0 if greedy else epsilon(lp, episode, steps)
        x_start = x_m = f[X, EGO]
        total = speed_sum = 0.0
        n_steps = below = 0
        collided = stalled = False
        min_ttc = np.inf
        action = -1
        while True:
            if n_rows[0] + 4 > cap:  # no room for the rows a step can create
                return NEED_ROOM
            if action < 0:
                action = act(keys, q, n_rows, lp, episode, steps, key, greedy, gen)
            _choose(scripted, target, f, ints, dt, min_gap, scripted_act)  # the traffic acts first
            for k in range(n - 1):
                actions[k + 1] = scripted_act[k]
            actions[EGO] = action
            t_s += dt
            egos_left, n_done = move_and_score(f, ints, sorted_, alive, actions, p, reward_out, done_out, v_out,
                                               lane_out)
            if n_done:
                leave(f, ints, sorted_, alive, gone, done_out)
            made = deliver(f, ints, data, count, cursor, gone, readers, p, cp, t_s, on, deliveries, buffers,
                           received, windowed)
            if made < 0:
                return COMMS_FAILED
            links += made
            if measuring:
                record_step(measures, f[X], on, t_s, direct_range_m, flight, queue, aoi_range_m, data, count)
            n_steps += 1
            ttc = time_to_collision_s(f, ints, EGO)
            min_ttc = min(min_ttc, ttc)
            below += ttc < TTC_THRESHOLD_S
            r, done, x_m = reward_out[EGO], done_out[EGO], f[X, EGO]
            next_key, next_action = key, -1
            if not done:
                if windowed is None:
                    observe(f, ints, sorted_, ego, data, count, p, t_s, obs, scratch)
                else:
                    observe_windowed(f, ints, sorted_, ego, data, count, p, t_s, obs, scratch, deliveries, windowed)
                next_key = pack_key(obs[0], bits)
                next_action = act(keys, q, n_rows, lp, episode, steps, next_key, greedy, gen)
            if not greedy:
                steps += 1
                update(keys, q, n_rows, lp, key, action, r, next_key, next_action, done)
                if dyna:
                    plan(keys, q, n_rows, lp, key, action, r, next_key, done, model_r, model_next, model_done,
                         seen, n_seen, gen)
            total += r
            speed_sum += v_out[EGO]
            collided |= ints[COLLISION, EGO] != 0
            if trace >= 0:
                tr = traces[trace, n_steps - 1]
                tr[TRACE_X], tr[TRACE_V], tr[TRACE_A], tr[TRACE_LANE] = x_m, v_out[EGO], f[A, EGO], lane_out[EGO] + 1
            if done or n_steps >= max_steps or egos_left == 0:
                stalled = not done
                break
            key, action = next_key, next_action
        if not greedy:
            episode += 1
        o = outcomes[row]
        o[Outcome.COLLIDED], o[Outcome.REACHED] = collided, x_m >= finish_m and not collided
        o[Outcome.STALLED], o[Outcome.DISTANCE_M], o[Outcome.STEPS] = stalled, x_m - x_start, n_steps
        o[Outcome.RETURN], o[Outcome.EPSILON], o[Outcome.MEAN_SPEED_MPS] = total, eps_start, speed_sum / n_steps
        o[Outcome.MIN_TTC_S], o[Outcome.SHARE_TTC_BELOW], o[Outcome.LINKS] = min_ttc, below / n_steps, links
        o[Outcome.RECEIVED] = received[0]
        if measuring:
            sums = measures[-1]
            o[Outcome.AGE_SUM_S], o[Outcome.AGES] = sums[Sum.AGE_S], sums[Sum.AGES]
            o[Outcome.ERROR_SUM_M], o[Outcome.ERRORS] = sums[Sum.ERROR_M], sums[Sum.ERRORS]
    return n_rows[0]
