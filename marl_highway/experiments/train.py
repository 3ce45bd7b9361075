"""One learning run: a tabular learner drives ``ego_0`` through the PettingZoo env for many episodes."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from gymnasium import spaces

from .. import parallel_env
from ..engine import training
from ..engine.fields import Outcome as O
from ..engine.highway import time_to_collision_s
from ..learners import Options, make, options_for
from ..observations import observation_factory
from ..runner import ScriptedDriver, run_episode
from ..traces import recorded
from ..world.kinematics import displacement_m, speed_update
from .rows import EPISODE_COLUMNS, TRACE_COLUMNS, Episode, Trace  # noqa: F401  (the columns: re-exported)

EGO = "ego_0"


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines a run; the same spec gives bit-identical results.

    ``traffic = "fixed"`` replays the seed's one predefined scenario every episode (the
    paper's "predefined driving scenario"); ``"redraw"`` draws a new one each episode.
    Either way the traffic of episode k depends on the seed alone, so algorithms
    compared on a seed meet the same traffic. Every ``eval_every`` training episodes
    the learner drives one greedy episode (epsilon 0, no updates) on an env of its own:
    the seed's scenario under fixed traffic, held-out traffic under redraw.
    """

    label: str
    algorithm: str = "sarsa"
    scenario: str = "paper-n5"
    overrides: dict[str, Any] = field(default_factory=dict)
    # The learner's hyper-parameters (its ``Options``), or option values by name; None: the defaults.
    options: Options | dict[str, Any] | None = None
    seed: int = 0
    episodes: int = 200
    traffic: str = "fixed"
    eval_every: int = 0
    trace_episodes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.traffic not in ("fixed", "redraw"):
            raise ValueError(f"traffic = {self.traffic!r}: allowed values are fixed, redraw")
        if self.episodes < 1:
            raise ValueError(f"episodes = {self.episodes!r}: must be at least 1")
        if self.eval_every < 0:
            raise ValueError(f"eval_every = {self.eval_every!r}: must be at least 0 (0: no evaluation)")
        object.__setattr__(self, "options", options_for(self.algorithm, self.options))

    def with_options(self, **values: Any) -> RunSpec:
        """A copy with these option values changed."""
        return replace(self, options={**self.options.values(), **values})


def seed_streams(seed: int) -> tuple[np.random.SeedSequence, int]:
    """Independent streams from one seed: the learner's exploration, and the traffic's reset seed."""
    learner_seed, traffic_seed = np.random.SeedSequence(seed).spawn(2)
    return learner_seed, int(traffic_seed.generate_state(1)[0])


def eval_seed(seed: int) -> int:
    """The reset seed of held-out evaluation traffic (``traffic = "redraw"``), apart from the training streams."""
    return int(np.random.SeedSequence(seed, spawn_key=(0x4556,)).generate_state(1)[0])  # "EV"


TTC_THRESHOLD_S = 3.0
ENGINES = ("auto", "compiled", "env")


def check_tabular(scenario) -> None:
    """A tabular learner needs the discrete observation: refuse any other before work starts."""
    if not isinstance(observation_factory(scenario).space, spaces.MultiDiscrete):
        raise ValueError(f"observation.kind = {scenario.observation.kind!r}: tabular learners need the discrete "
                         "'paper' observation")


def run(spec: RunSpec, engine: str = "auto", record: tuple[int, ...] = ()) -> dict[str, list]:
    """Train for ``spec.episodes`` episodes; rows of ``EPISODE_COLUMNS`` and ``TRACE_COLUMNS``.

    ``engine``: ``env`` steps the PettingZoo env and the learner classes; ``compiled`` runs
    the whole run in one compiled call (``engine.training``), which gives the same bits and
    refuses what it does not cover; ``auto`` takes the compiled run wherever it applies.
    Communication measures not taken (no network, or ``comms.metrics`` off) are None.
    ``record``: training episodes (1-based) to record whole (``traces.recorded``): they come
    back under ``"recordings"`` as ``traces.Trace``, and the run goes through the env.
    """
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r}: allowed values are {', '.join(ENGINES)}")
    bad = [e for e in record if not (isinstance(e, int) and 1 <= e <= spec.episodes)]
    if bad:
        raise ValueError(f"record = {bad!r}: episodes to record must be among 1 .. {spec.episodes}")
    if record and engine == "compiled":
        raise ValueError("record: the compiled engine keeps no per-step state to record; use engine 'env' or 'auto'")
    env = parallel_env(spec.scenario, **spec.overrides)
    check_tabular(env.scenario)
    learner_seed, traffic_seed = seed_streams(spec.seed)
    if not record and (engine == "compiled" or (engine == "auto" and training.unsupported(spec, env) is None)):
        return _run_compiled(spec, env, learner_seed, traffic_seed)
    learner = make(spec.algorithm, env.n_actions, seed=learner_seed, options=spec.options)
    driver = ScriptedDriver(env, {EGO})
    judge = None  # the evaluation env and its driver, made at the first evaluation
    episodes, traces, recordings = [], [], {}
    for episode in range(spec.episodes):
        fresh = spec.traffic == "fixed" or episode == 0
        trace = [] if episode in spec.trace_episodes else None
        watched = recorded(env) if episode + 1 in record else env  # (the driver steers the same env)
        episodes.append(_episode(spec, watched, driver, learner, traffic_seed if fresh else None, episode + 1,
                                 "train", trace))
        if watched is not env:
            recordings[episode + 1] = watched.trace
        if trace:
            traces += [Trace(spec.label, spec.algorithm, env.scenario.traffic.n_per_lane, spec.seed, *t) for t in trace]
        if spec.eval_every and (episode + 1) % spec.eval_every == 0:
            if judge is None:
                judge_env = parallel_env(env.scenario)
                judge, first = (judge_env, ScriptedDriver(judge_env, {EGO})), True
            # Fixed traffic: the seed's scenario; redrawn: held-out traffic, a stream of its own.
            seed = traffic_seed if spec.traffic == "fixed" else (eval_seed(spec.seed) if first else None)
            episodes.append(_episode(spec, *judge, learner, seed, episode + 1, "eval", None))
            first = False
    return {"episodes": episodes, "traces": traces, **({"recordings": recordings} if record else {})}


def _run_compiled(spec: RunSpec, env, learner_seed, traffic_seed: int) -> dict[str, list[tuple]]:
    """``run`` through ``engine.training``: its outcome arrays as the rows ``_episode`` makes
    (made a column at a time: a row of named fields at a time took four times as long,
    2 ms of a run of 220 episodes)."""
    sc = env.scenario
    outcomes, traces, labels = training.run(spec, env, learner_seed, traffic_seed, eval_seed(spec.seed))
    n, dt = sc.traffic.n_per_lane, sc.dt_s
    o = dict(zip(O, outcomes.T.tolist()))  # (each column as Python floats)
    steps = [int(k) for k in o[O.STEPS]]
    nan = float("nan")
    if sc.comms.model == "ground_truth":
        ratio = [None] * len(steps)
    else:
        ratio = [got / sent if sent else nan for got, sent in zip(o[O.RECEIVED], o[O.LINKS])]
    measured = training.measured(env)  # (the means as comm_stats() gives them)
    aoi = [total / k if measured and k else None for total, k in zip(o[O.AGE_SUM_S], o[O.AGES])]
    error = [total / k if measured and k else None for total, k in zip(o[O.ERROR_SUM_M], o[O.ERRORS])]
    run_of = (spec.label, spec.algorithm, sc.name, n, spec.options.epsilon.label, spec.seed)
    episodes = [Episode._make((*run_of, number, int(hit), int(got_there), int(stalled), distance, k * dt, k, ret, eps,
                               speed, ttc, share, r, a, e, None, None, phase))
                for (phase, number), hit, got_there, stalled, distance, k, ret, eps, speed, ttc, share, r, a, e
                in zip(labels, o[O.COLLIDED], o[O.REACHED], o[O.STALLED], o[O.DISTANCE_M], steps, o[O.RETURN],
                       o[O.EPSILON], o[O.MEAN_SPEED_MPS], o[O.MIN_TTC_S], o[O.SHARE_TTC_BELOW], ratio, aoi, error)]
    rows = []
    train_steps = {number: k for (phase, number), k in zip(labels, steps) if phase == "train"}
    for slot, episode in enumerate(sorted(set(spec.trace_episodes))):
        if episode >= spec.episodes:
            continue
        for k, (x, v, a, lane) in enumerate(traces[slot, :train_steps[episode + 1]].tolist()):
            rows.append(Trace(spec.label, spec.algorithm, n, spec.seed, episode + 1, k + 1, (k + 1) * dt, x, v, a,
                              int(lane)))
    return {"episodes": episodes, "traces": rows}


def _episode(spec: RunSpec, env, driver: ScriptedDriver, learner, seed: int | None, number: int, phase: str,
             trace: list | None) -> Episode:
    """One episode of ``EGO`` driven by ``learner`` (``runner.run_episode``): learning
    (``phase = "train"``) or greedy without updates (``"eval"``); appends (episode, step,
    t, x, v, a, lane) to ``trace``."""
    sc, ego = env.scenario, env.agent_index[EGO]
    ttc = [float("inf"), 0]  # the least time to collision, and the steps below the threshold

    def watch(obs, rew, term, trunc, info) -> None:
        if EGO not in info:  # (the ego is done; the others drive on)
            return
        world, me = env.world, info[EGO]
        t = time_to_collision_s(world.f, world.i, ego)
        ttc[0], ttc[1] = min(ttc[0], t), ttc[1] + (t < TTC_THRESHOLD_S)
        if trace is not None:  # (the ego drives from the first step: its step is the env's)
            k = env.steps
            trace.append((number, k, k * sc.dt_s, me["x"], me["v"], float(world.a_mps2[ego]), me["lane"]))

    s = run_episode(env, {EGO: learner}, seed, driver=driver, greedy=phase == "eval", everyone=False,
                    on_step=watch)
    me, steps, collided = s.last_info[EGO], s.live_steps[EGO], s.collisions[EGO] > 0
    comm = env.comm_stats()
    return Episode(
        label=spec.label, algorithm=spec.algorithm, scenario=sc.name, n=sc.traffic.n_per_lane,
        epsilon_schedule=learner.schedule.label, seed=spec.seed, episode=number, collision=int(collided),
        reached=int(me["x"] >= sc.road.finish_m and not collided),
        stalled=int(s.truncated[EGO] and not s.terminated[EGO]), distance_m=float(me["x"] - env.start_x_m[ego]),
        travel_time_s=steps * sc.dt_s, steps=steps, return_=s.returns[EGO], epsilon=s.epsilon[EGO],
        mean_speed_mps=s.speed_sum_mps[EGO] / steps, min_ttc_s=ttc[0], share_ttc_below_3s=ttc[1] / steps,
        delivery_ratio=comm.get("delivery_ratio"), aoi_mean_s=comm.get("aoi_mean_s"),
        position_error_m=comm.get("position_error_mean_m"), cbr_mean=comm.get("cbr_mean"),
        dcc_level_mean=comm.get("dcc_level_mean"), phase=phase)


def kinematic_minimum_s(scenario) -> float:
    """Time to the finish line accelerating whenever possible on an empty road (eq. (2)-(3))."""
    e, dt = scenario.ego, scenario.dt_s
    x, v, t = e.start_x_m, e.start_speed_mps, 0.0
    while x < scenario.road.finish_m:
        v_next = speed_update(v, e.accel_mps2, dt, e.v_max_mps)
        x, v, t = x + displacement_m(v, v_next, dt), v_next, t + dt
    return t
