"""The batched engine steps each highway as the ParallelEnv does, whatever the batch size
or thread count; episodes reset inside it from counter-based streams."""

import importlib

import numba
import numpy as np
import pytest

import marl_highway
import marl_highway.batched as mb
from comms.flight import DELIVERED, LINKS, SENT
from marl_highway.batched import BatchedEnv
from marl_highway.env import HighwayEnv
from marl_highway.engine.batch import Stage
from marl_highway.engine.highway import Windowed
from marl_highway.runner import ScriptedDriver
from marl_highway.world.world import ACTION


LOSSY = {"comms.model": "bernoulli", "comms.channel.loss": 0.3, "comms.latency_s": 0.1}


class _Load:
    """A machine whose load the batch is told: ``free(step)`` cores, or None (the window
    not over), at the batch's step ``step``; ``known=False``: nothing is told."""

    def __init__(self, free=lambda step: None, known=True, lost_at=None):
        self.free, self.known, self.step, self.lost_at = free, known, 0, lost_at

    def free_cores(self, now):
        self.step += 1
        if self.step == self.lost_at:  # (the kernel stops telling, as a failed read of /proc/stat)
            self.known = False
        return None if not self.known else self.free(self.step)


@pytest.fixture(autouse=True)
def _timing_alone(monkeypatch):
    """The threads' tests here time both modes, whatever else runs on the machine: the
    batches are told nothing of its load (those of the load are told it themselves)."""
    monkeypatch.setattr(mb, "OtherLoad", lambda: _Load(known=False))


def _start(batch, b=0):
    """Highway b's current vehicles as ``HighwayEnv.reset(options={"initial_state": ...})`` takes them."""
    info = batch._info
    return {a: {"x": float(info["x_m"][b, k]), "v": float(info["v_mps"][b, k]), "lane": int(info["lane"][b, k])}
            for k, a in enumerate(batch.agents)}


def _twins(scenario, scripted=(), **overrides):
    batch = BatchedEnv(scenario, 1, scripted=scripted, **overrides)
    batch.reset(seed=11)
    env = marl_highway.parallel_env(scenario, **overrides)
    obs, _ = env.reset(seed=0, options={"initial_state": _start(batch)})
    return batch, env, obs


@pytest.mark.parametrize("scenario, overrides", [
    ("paper-n5", {}),
    ("paper-n10", {}),
    ("paper-n5", {"comms.model": "ground_truth", "observation.relative_speed": "signed"}),
    ("paper-n5", {"episode.on_collision": "continue", "ego.start_speed_mps": 25.0}),
    ("paper-n5", {"ego.count": 3, "comms.range_m": 70.0, "comms.max_age_s": 2.0}),
    # Entries kept after their sender left the range, believed where it would have driven to.
    ("paper-n5", {"ego.count": 3, "comms.range_m": 60.0, "comms.max_age_s": 3.0, "comms.dead_reckoning": True,
                  "comms.sensor_range_m": 15.0, "traffic.speed_change_hz": 0.3}),
    ("paper-n5", {"comms.latency_s": 0.25, "comms.max_age_s": 0.5}),  # through the air, nothing drawn
    # Some vehicles without V2X (the env handed the batch's draw of who has it).
    ("paper-n10", {"comms.penetration": 0.5, "comms.sensor_range_m": 30.0}),
    ("paper-n5", {"comms.penetration": 0.5}),  # (the silent are on the road, and in no table)
    ("paper-n5", {"comms.penetration": 0.3, "comms.egos_equipped": False, "comms.latency_s": 0.25}),
])
def test_one_highway_steps_as_the_parallel_env_does(scenario, overrides, monkeypatch):
    """One highway of the batch steps as the ParallelEnv does: observations, rewards, flags
    and infos, and every neighbour table holds what the env's network's does, entry for
    entry (the batch's windowed rows whole: ``table_row``)."""
    if "comms.penetration" in overrides:
        probe = BatchedEnv(scenario, 1, **overrides)
        probe.reset(seed=11)
        equipped = probe.equipped[0].copy()
        assert 0 < equipped.sum() < equipped.size
        monkeypatch.setattr(HighwayEnv, "_draw_equipped", lambda self, stream: equipped.copy())
    batch, env, obs = _twins(scenario, **overrides)
    np.testing.assert_array_equal(batch._state["obs"][0], np.stack([obs[a] for a in batch.agents]))
    rng = np.random.default_rng(1)
    steps = 0
    while env.agents:
        live = list(env.agents)
        acts = rng.integers(0, env.n_actions, len(batch.agents))
        o, r, te, tr, info = env.step({a: int(acts[k]) for k, a in enumerate(batch.agents) if a in live})
        bo, br, bte, btr, binfo = batch.step(acts[None])
        bo = binfo["final_obs"] if binfo["_final_obs"][0] else bo  # the next episode has begun
        steps += 1
        for a in live:
            k = batch.agents.index(a)
            assert (bo[0, k] == o[a]).all() and br[0, k] == r[a] and bte[0, k] == te[a] and btr[0, k] == tr[a], a
            assert (binfo["x_m"][0, k], binfo["v_mps"][0, k], binfo["lane"][0, k], binfo["collision"][0, k]) == \
                (info[a]["x"], info[a]["v"], info[a]["lane"], info[a]["collision"]), a
        assert set(np.array(batch.agents)[batch.alive[0]]) == set(env.agents) or not env.agents
        table = env.unwrapped.network.table if env.unwrapped.network else None
        if table is not None and not binfo["_final_obs"][0]:
            for k, a in enumerate(batch.agents):
                np.testing.assert_array_equal(batch.table_row(0, a), table.data[k, :table.count[k], :6], a)
    assert batch.episodes[0] == 1 and binfo["_final_obs"][0]  # it ended with the env, and began the next
    assert steps > 1


@pytest.mark.parametrize("scenario, learners", [("paper-n5", ["ego_0"]), ("multi-ego-3", ["ego_0", "veh_4"])])
def test_scripted_vehicles_inside_the_call_drive_as_the_scripted_driver(scenario, learners):
    names = marl_highway.parallel_env(scenario).possible_agents
    scripted = [a for a in names if a not in learners]  # (in multi-ego-3 two egos among them)
    batch, env, _ = _twins(scenario, scripted=scripted, **{"ego.start_speed_mps": 20.0})
    driver = ScriptedDriver(env, set(learners))
    driver.reset()
    rng = np.random.default_rng(3)
    slots = [names.index(a) for a in learners]
    while env.agents:
        chosen = rng.integers(0, 6, len(learners))
        acts = driver.actions()
        acts.update((a, int(c)) for a, c in zip(learners, chosen) if a in env.agents)
        o, r, *_ = env.step(acts)
        full = np.zeros((1, len(names)), np.int64)
        full[0, slots] = chosen
        bo, br, _, _, binfo = batch.step(full)
        bo = binfo["final_obs"] if binfo["_final_obs"][0] else bo
        for a, k in zip(learners, slots):
            if a in o:
                assert (bo[0, k] == o[a]).all() and br[0, k] == r[a], a
        assert np.array_equal(binfo["x_m"][0], env.world.x_m) or not env.agents


class _Draws:
    """A Generator's ``random(k)`` that hands out a given sequence, in order."""

    def __init__(self, values):
        self.values, self.used = np.concatenate(values), 0

    def random(self, k):
        out = np.full(k, 0.5)
        got = self.values[self.used:self.used + k]
        out[:got.size] = got
        self.used += k
        return out


ENDLESS = {"episode.on_collision": "continue", "road.finish_m": 1e6, "road.length_m": 1e6}


@pytest.mark.parametrize("overrides", [{}, {"comms.latency_s": 0.0, "comms.max_age_s": 0.3}])
def test_a_lossy_highway_steps_as_the_parallel_env_does_given_the_same_draws(monkeypatch, overrides):
    """The batch draws each step's losses from its counter-based stream; handed the same
    uniforms, the env's network receives the same links, and every agent sees the same
    (one episode that does not end: a reset in the call would overwrite the last draws)."""
    scenario, overrides = "paper-n5-lossy", {**overrides, **ENDLESS}
    assert marl_highway.parallel_env(scenario, **overrides).comms_path == "beacons"
    acts = np.random.default_rng(1).integers(0, 6, (150, 1, 11))
    batch = BatchedEnv(scenario, 1, **overrides)
    batch.reset(seed=11)
    queue = batch._state["queue"]
    draws = [batch._state["uniforms"][0, :queue[0, LINKS]].copy()]  # (the reset's delivery, at time 0)
    for a in acts:
        batch.step(a)
        draws.append(batch._state["uniforms"][0, :queue[0, LINKS]].copy())
    assert sum(d.size for d in draws) > 5000 and not batch._info["_final_obs"].any()
    monkeypatch.setattr(importlib.import_module("marl_highway.env"), "_stream", lambda *args: _Draws(draws))
    batch, env, obs = _twins(scenario, **overrides)
    queue = batch._state["queue"]
    np.testing.assert_array_equal(batch._state["obs"][0], np.stack([obs[a] for a in batch.agents]))
    for a in acts:
        o, r, *_ = env.step({x: int(a[0, k]) for k, x in enumerate(batch.agents)})
        bo, br, *_ = batch.step(a)
        np.testing.assert_array_equal(bo[0], np.stack([o[x] for x in batch.agents]))
        np.testing.assert_array_equal(br[0], [r[x] for x in batch.agents])
        assert queue[0, SENT] == env.comm_stats()["sent"] and queue[0, DELIVERED] == env.comm_stats()["delivered"]
    assert 0.6 < queue[0, DELIVERED] / queue[0, SENT] < 0.8 and len(env.agents) == 11


@pytest.mark.parametrize("overrides", [{}, LOSSY, {"comms.penetration": 0.5}])
def test_what_an_observer_sees_does_not_depend_on_who_else_reads(overrides):
    """Only the observers' tables are written, and every link draws its loss all the same:
    one vehicle observing alone (one in the middle of the road, whose links come after
    others') sees what it sees among everyone observing, and vector_env, its single-agent
    view, too."""
    names = marl_highway.parallel_env("paper-n5").possible_agents
    me, k = "veh_4", names.index("veh_4")
    scripted = [a for a in names if a != me]
    # (It never ends its episode before the others, which would start vector_env's anew.)
    overrides = {**overrides, "episode.max_steps": 40, "episode.on_collision": "continue"}
    alone = BatchedEnv("paper-n5", 3, scripted=scripted, observers=[me], **overrides)
    among = BatchedEnv("paper-n5", 3, scripted=scripted, **overrides)
    vec = marl_highway.vector_env("paper-n5", 3, agent=me, **overrides)
    first = [alone.reset(seed=4)[0][:, k].copy(), among.reset(seed=4)[0][:, k].copy(), vec.reset(seed=4)[0].copy()]
    assert all(np.array_equal(first[0], x) for x in first)
    rng = np.random.default_rng(5)
    for _ in range(120):
        a = rng.integers(0, 6, (3, 11))
        one, everyone, v = alone.step(a)[0][:, k], among.step(a)[0][:, k], vec.step(a[:, k])[0]
        np.testing.assert_array_equal(one, everyone)
        np.testing.assert_array_equal(one, v)
        for b in range(3):  # its table itself (an observation is coarse, and older entries stand in)
            rows = [env.table_row(b, me) for env in (alone, among, vec.batch)]
            assert all(np.array_equal(rows[0], r) for r in rows)
    assert (among.episodes >= 2).all()  # (through resets inside the call too)
    if "comms.model" in overrides:  # fewer messages in the air: only its own
        assert 0 < alone._state["queue"][:, DELIVERED].sum() < among._state["queue"][:, DELIVERED].sum() / 5


def test_the_batchs_channel_receives_each_link_with_its_probability():
    """Over many highways and steps the share of links received is 1 - loss, within the
    binomial's spread (4 sigma), and every highway draws its own."""
    batch = BatchedEnv("paper-n5", 64, **{**LOSSY, "road.finish_m": 1e6, "road.length_m": 1e6})
    batch.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        batch.step(rng.integers(0, 6, (64, 11)))
    queue = batch._state["queue"]
    sent, delivered = queue[:, SENT].sum(), queue[:, DELIVERED].sum()
    assert sent > 50_000
    assert abs(delivered / sent - 0.7) < 4 * np.sqrt(0.7 * 0.3 / sent)
    assert len(set(queue[:, DELIVERED].tolist())) > 32


@pytest.mark.parametrize("egos_equipped", [True, False])
def test_the_batch_draws_who_has_v2x_per_episode_and_the_others_are_never_heard(egos_equipped):
    """Each vehicle has V2X with probability comms.penetration (within 4 sigma over many
    highways), egos always unless egos_equipped is false, drawn anew each episode; no table
    holds an entry about a vehicle without, and the tables of those are empty."""
    share = 0.4
    batch = BatchedEnv("paper-n5", 256, **{"comms.penetration": share, "comms.egos_equipped": egos_equipped,
                                           "episode.max_steps": 30})
    batch.reset(seed=2)
    first = batch.equipped.copy()
    ego = batch.agents.index("ego_0")
    others = np.delete(first, ego, axis=1) if egos_equipped else first
    assert abs(others.mean() - share) < 4 * np.sqrt(share * (1 - share) / others.size)
    assert first[:, ego].all() if egos_equipped else not first[:, ego].all()
    rng = np.random.default_rng(0)
    for _ in range(60):
        batch.step(rng.integers(0, 6, (256, 11)))
        for b in range(0, 256, 17):
            rows = [batch.table_row(b, a) for a in batch.agents]
            heard = {int(s) for row in rows for s in row[:, 0]}
            assert not heard & set(np.flatnonzero(~batch.equipped[b]).tolist())
            assert all(len(row) == 0 for row, equipped in zip(rows, batch.equipped[b]) if not equipped)
    started = batch.episodes > 0
    assert started.all() and (batch.equipped != first).any()  # a new draw each episode


def _rollout(threads, steps=300, modes=None, batches=None, windowed=True, **kw):
    batch = BatchedEnv("paper-n5", 7, threads=threads, scripted=[f"veh_{k}" for k in range(10)], **kw)
    batch._windowed = Windowed(True) if windowed else None  # (None: every entry copied into its row, as the env's)
    if batches is not None:
        batches.append(batch)
    batch.reset(seed=5)
    rng = np.random.default_rng(0)
    trail = []
    for _ in range(steps):
        obs, rew, term, trunc, info = batch.step(rng.integers(0, 6, (7, 11)))
        trail.append((obs.copy(), rew.copy(), term.copy(), trunc.copy(), info["final_obs"].copy()))
        if modes is not None:
            modes.add(batch._last)  # (stepped on the threads, or on the calling one)
    return trail, batch.episodes.copy()


@pytest.mark.parametrize("threads", [2, 3])
@pytest.mark.parametrize("overrides", [{}, {**LOSSY, "comms.penetration": 0.6}])
def test_results_do_not_depend_on_the_thread_count(overrides, threads):
    one, ep1 = _rollout(1, **{"traffic.speed_change_hz": 0.2}, **overrides)
    modes = set()
    two, ep2 = _rollout(threads, modes=modes, **{"traffic.speed_change_hz": 0.2}, **overrides)
    assert (ep1 == ep2).all() and ep1.sum() >= 3  # several episodes reset inside the call
    assert modes == {True, False}  # the two-thread batch took both ways, timing each, with the same bits
    for a, b in zip(one, two):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_an_episode_reset_inside_the_call_keeps_its_last_observation_and_starts_afresh():
    batch = BatchedEnv("paper-n5", 3)
    obs, _ = batch.reset(seed=2)
    first = obs.copy()
    ended = False
    rng = np.random.default_rng(4)
    while not ended:
        before = batch.alive.copy()
        obs, _, term, trunc, info = batch.step(rng.integers(0, 6, (3, 11)))
        ended = info["_final_obs"].any()
    b = int(np.flatnonzero(info["_final_obs"])[0])
    assert trunc[b][before[b]].all() and batch.alive[b].all() and batch.episodes[b] == 1
    assert not np.array_equal(info["final_obs"][b], obs[b])
    # Episode 0 of highway b is the same from the same seed, and another than episode 1.
    again = BatchedEnv("paper-n5", 3)
    assert np.array_equal(again.reset(seed=2)[0], first) and not np.array_equal(again.reset(seed=3)[0], first)


def test_bad_input_is_named():
    batch = BatchedEnv("paper-n5", 2)
    with pytest.raises(RuntimeError, match="before reset"):
        batch.step(np.zeros((2, 11), int))
    batch.reset(seed=0)
    acts = np.zeros((2, 11), int)
    acts[1, 3] = 6
    with pytest.raises(ValueError, match=r"actions\[1, 3\] \(agent 'veh_2'\) = 6: allowed values are integers 0 .. 5"):
        batch.step(acts)
    with pytest.raises(ValueError, match=r"shape \(11,\); this batch takes \(num_envs, agents\) = \(2, 11\)"):
        batch.step(np.zeros(11, int))
    with pytest.raises(ValueError, match="dtype float64"):
        batch.step(np.zeros((2, 11)))
    with pytest.raises(ValueError, match="scripted: unknown agent 'car_1'"):
        BatchedEnv("paper-n5", 2, scripted=["car_1"])
    with pytest.raises(ValueError, match="num_envs = 0"):
        BatchedEnv("paper-n5", 0)
    with pytest.raises(ValueError, match="does not cover traffic other than random speeds; use parallel_env"):
        BatchedEnv("paper-n5", 2, **{"traffic.policy": "idm_mobil"})
    with pytest.raises(ValueError, match="does not cover comms bernoulli as configured"):
        BatchedEnv("paper-n5", 2, **{"comms.model": "bernoulli", "comms.channel.loss": 0.2, "comms.jitter_s": 0.05})
    with pytest.raises(ValueError, match="seed = -1"):
        batch.reset(seed=-1)


def test_a_batch_too_big_for_the_memory_is_refused_before_it_is_made(monkeypatch):
    monkeypatch.setattr(mb, "memory_limit_bytes", lambda: 2**20)  # 1 MiB
    with pytest.raises(ValueError, match=r"num_envs = 1024: the batch's arrays would take about 0\.\d GiB, more "
                                         r"than half this machine's memory \(0\.0 GiB\); use fewer highways"):
        BatchedEnv("paper-n5-lossy", 1024)
    small = BatchedEnv("paper-n5", 8)  # (about 100 KiB)
    assert sum(a.nbytes for a in small._state.values()) < 2**20
    # Rows that would grow past it (rows of one entry, and senders that leave the range
    # remembered): refused with the size, the batch's tables as they were.
    monkeypatch.setattr(mb, "initial_capacity", lambda n: 1)
    dense = BatchedEnv("paper-n5", 2, **{"comms.range_m": 40.0, "comms.max_age_s": 100.0,
                                         "traffic.speed_change_hz": 0.5})
    dense.reset(seed=0)
    before, rng = dense._state["data"], np.random.default_rng(0)
    monkeypatch.setattr(mb, "memory_limit_bytes", lambda: before.nbytes)
    with pytest.raises(RuntimeError, match=r"the neighbour tables would take 0\.0 GiB, more than half this "
                                           r"machine's memory; use fewer highways \(num_envs = 2\)"):
        for _ in range(100):
            dense.step(rng.integers(0, 6, (2, 11)))
    assert dense._state["data"] is before and before.shape == (2, 11, 1, 6)


@pytest.mark.parametrize("scenario, agent", [("paper-n5", "ego_0"), ("multi-ego-3", "veh_3")])
def test_vector_env_is_the_single_agent_view_of_the_batch(scenario, agent):
    vec = marl_highway.vector_env(scenario, 4, agent=agent, **{"ego.start_speed_mps": 20.0})
    assert vec.metadata["autoreset_mode"].value == "SameStep"
    obs, info = vec.reset(seed=1)
    assert obs.shape == (4, 8) and vec.observation_space.contains(obs) and vec.action_space.shape == (4,)
    single = marl_highway.single_agent_env(scenario, agent=agent, **{"ego.start_speed_mps": 20.0})
    o, _ = single.reset(seed=0, options={"initial_state": _start(vec.batch, 2)})
    assert (o == obs[2]).all()
    rng = np.random.default_rng(2)
    done = False
    while not done:
        a = rng.integers(0, 6, 4)
        obs, rew, term, trunc, info = vec.step(a)
        o, r, te, tr, _ = single.step(int(a[2]))
        done = te or tr
        assert rew[2] == r and term[2] == te and trunc[2] == tr
        assert (info["final_obs"][2] if done else obs[2]).tolist() == o.tolist()
    assert info["_final_obs"][2]
    with pytest.raises(ValueError, match=r"actions: shape \(3,\); this env takes \(4,\)"):
        vec.step(np.zeros(3, int))


def test_a_bad_action_steps_no_highway_whichever_way_the_steps_go():
    """Actions are checked before any highway steps, on the threads or on this one; those of
    scripted agents and of agents that have left the road are ignored."""
    batch = BatchedEnv("paper-n5", 4, threads=2, scripted=["veh_9"])
    batch.reset(seed=1)
    modes = set()
    rng = np.random.default_rng(0)
    for step in range(60):
        bad = rng.integers(0, 6, (4, 11))
        bad[3 if step % 2 else 0, 0] = 9 if step % 3 else -1
        before = {k: a.copy() for k, a in batch._state.items()}
        times = [list(t) for t in batch._times]
        with pytest.raises(ValueError, match=rf"actions\[{3 if step % 2 else 0}, 0\] \(agent 'ego_0'\) = "):
            batch.step(bad)
        for k, a in batch._state.items():
            np.testing.assert_array_equal(a, before[k], err_msg=k)
        assert [list(t) for t in batch._times] == times  # (a step refused is not timed: it ran nothing)
        good = rng.integers(0, 6, (4, 11))
        good[:, 10] = 99  # veh_9: scripted
        good[~batch.alive] = -5
        batch.step(good)
        modes.add(batch._last)
    assert modes == {True, False}  # (the good steps went both ways)


def _ticking_batch(monkeypatch, crew_ticks, serial_ticks=lambda: 1.0):
    """A batch of two highways on two threads whose clock ticks ``serial_ticks()`` a call on
    one thread and ``crew_ticks(k)`` for the crew's k-th step."""
    import types

    from marl_highway.engine.crew import Crew

    clock, crew_steps = [0.0], [0]
    compiled_for, crew_run = mb.compiled_for, Crew.run

    def ticking(kernel, args):
        step = compiled_for(kernel, args)

        def tick(*a):
            clock[0] += serial_ticks()
            return step(*a)
        return tick

    def ticking_crew(self, job):
        clock[0] += crew_ticks(crew_steps[0])
        crew_steps[0] += 1
        return crew_run(self, job)

    monkeypatch.setattr(mb, "compiled_for", ticking)
    monkeypatch.setattr(Crew, "run", ticking_crew)
    monkeypatch.setattr(mb, "time", types.SimpleNamespace(perf_counter=lambda: clock[0]))
    batch = BatchedEnv("paper-n5", 2, threads=2)
    batch.reset(seed=0)
    return batch


def test_threads_that_keep_losing_are_tried_ever_more_seldom(monkeypatch):
    batch = _ticking_batch(monkeypatch, lambda k: 2.0)  # the crew's step costs two ticks
    pooled = 0
    for _ in range(2000):
        batch.step(np.zeros((2, 11), int))
        pooled += batch._last
    # The start: one thread's samples, then the threads' (their first step not timed) until
    # their sum passes the bar of 32 steps, 0.9 x 32 = 28.8 ticks: at the 15th, 30 ticks;
    # then trials at steps 128, 256, 512 and 1024, 4 steps each.
    assert mb.PREFER_ONE == 0.9 and mb.SAMPLES == 32
    assert batch._every == 2048 and pooled == 1 + 15 + 4 * mb.TRIAL


def test_a_mode_whose_own_times_say_it_lost_brings_a_trial_at_once(monkeypatch):
    """Between trials the steps go to the mode ahead until its own times say it lost
    against the other's, which are old: then the other is timed afresh, at once."""
    now = [0]
    batch = _ticking_batch(monkeypatch, lambda k: 10.0 if now[0] >= 150 else 2.0,
                           lambda: 5.0 if now[0] >= 60 else 1.0)
    runs = []  # [threads?, first step, last step] of each run of steps in one mode
    for now[0] in range(1, 257):
        batch.step(np.zeros((2, 11), int))
        if runs and runs[-1][0] == batch._last:
            runs[-1][2] = now[0]
        else:
            runs.append([batch._last, now[0], now[0]])
    assert mb.PREFER_ONE == 0.9 and mb.SAMPLES == 32 and mb.TRIAL == 4
    # (The first step of a mode after the other is never timed.)
    assert runs == [
        [False, 1, 33],  # one thread timed 32 times
        [True, 34, 49],  # the threads at 2 ticks: the 15th passes the bar of 32 steps, 0.9 x 32
        [False, 50, 75],  # one thread, 5 ticks from step 60: its median of 32 passes 2 / 0.9 at the 16th (3)
        [True, 76, 152],  # the threads' trial (76-79) finds them ahead, 2 against 0.9 x 3; from step 150 they
        # take 10 ticks: their mean passes 2.7 at the third (152)
        [False, 153, 156],  # one thread's trial: 5 ticks now
        [True, 157, 165],  # the threads lead still (mean 2.75 against 4.5), until the 11th step at 10 ticks
        [False, 166, 256],  # one thread's trial finds it ahead; the next trial comes 128 steps later
    ]


@pytest.mark.parametrize("stall_every, stall_ticks, threads_win", [(4, 6.0, False), (16, 3.0, True)])
def test_the_threads_are_judged_by_what_their_stalls_cost_on_average(monkeypatch, stall_every, stall_ticks,
                                                                     threads_win):
    """With a core taken, most of the crew's steps are fast and some stall: half a tick,
    and six ticks every 4th costs 1.875 ticks a step on average, more than one thread's one
    though most are faster (and any three in a row cost 2.33); three ticks every 16th
    cost 0.66 on average. The threads' first timing stops once their sum passes the bar of
    32 steps, 0.9 x 32 = 28.8 ticks: for the first at the 14th step timed (the crew's 15th,
    the reset its 0th: 29 ticks); never for the second (21 ticks in 32)."""
    batch = _ticking_batch(monkeypatch, lambda k: stall_ticks if k % stall_every == stall_every - 1 else 0.5)
    pooled = 0
    for _ in range(1000):
        batch.step(np.zeros((2, 11), int))
        pooled += batch._last
    # The start times both (one thread first); trials of the mode behind at steps 128, 256
    # and 512, 4 steps each.
    assert mb.PREFER_ONE == 0.9 and mb.SAMPLES == 32
    start, trials = (mb.SAMPLES + 1 if threads_win else 1 + 14), 3 * mb.TRIAL
    assert pooled == (1000 - start - trials if threads_win else start + trials)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_kernel_is_called_only_with_the_types_it_was_compiled_for(threads):
    """The step calls its compiled kernel without the dispatcher's checks: every argument
    (every thread's too, with a slice's bounds) keeps its type through steps, resets inside
    the call, new seeds and actions of another integer dtype."""

    batch = BatchedEnv("paper-n5", 3, threads=threads, scripted=["veh_0"])
    batch.reset(seed=1)
    compiled = tuple(numba.typeof(a) for a in batch._whole_step)
    rng = np.random.default_rng(0)
    for step in range(400):
        batch.step(rng.integers(0, 6, (3, 11)).astype(np.int32 if step % 2 else np.int64))
    batch.reset(seed=2**64 - 1)
    assert batch.episodes.sum() == 0 and compiled == tuple(numba.typeof(a) for a in batch._whole_step)
    bounds = batch._crew.bounds if batch._crew else np.array([0, 3])
    assert len(batch._args) == threads
    for _, steps, serial in batch._args:
        for call in (steps, serial):
            assert tuple(numba.typeof(a) for a in call + (bounds[0], bounds[1])) == compiled



def _laid_out(actions: np.ndarray, how: int) -> np.ndarray:
    """``actions`` as an array of another layout: as they are (int64, C order), a strided
    view, Fortran order, read-only, int32."""
    if how == 1:
        wide = np.zeros((actions.shape[0], 2 * actions.shape[1]), np.int64)
        wide[:, ::2] = actions
        return wide[:, ::2]
    if how == 2:
        return np.asfortranarray(actions)
    if how == 3:
        actions = actions.copy()
        actions.flags.writeable = False
    return actions.astype(np.int32) if how == 4 else actions


@pytest.mark.parametrize("threads", [1, 2])
def test_actions_of_any_layout_step_as_their_contiguous_copy(threads):
    """The step reads an int64 C-contiguous aligned array of actions as it is (on one thread
    it is not even copied) and copies any other: each layout steps as its copy in C order
    does, the actions are left as they were, and the kernel sees only the types it was
    compiled for."""
    batch, twin = (BatchedEnv("paper-n5", 3, threads=threads, **{"episode.max_steps": 25}) for _ in range(2))
    batch.reset(seed=4)
    twin.reset(seed=4)
    compiled = tuple(numba.typeof(a) for a in batch._whole_step)
    rng = np.random.default_rng(1)
    for step in range(60):
        actions = _laid_out(rng.integers(0, 6, (3, 11)), step % 5)
        kept = actions.copy()
        got, want = batch.step(actions), twin.step(np.array(actions, np.int64, order="C"))
        np.testing.assert_array_equal(actions, kept)
        for a, b in zip(got[:4], want[:4]):
            np.testing.assert_array_equal(a, b)
        for k in got[4]:
            np.testing.assert_array_equal(got[4][k], want[4][k], err_msg=k)
    assert batch.episodes.sum() > 0  # (episodes ended and reset inside the call)
    assert compiled == tuple(numba.typeof(a) for a in batch._whole_step)


def _rows(batch):
    """Every highway's table rows whole."""
    return [batch.table_row(b, a) for b in range(batch.num_envs) for a in batch.agents]


@pytest.mark.parametrize("windowed", [True, False])
@pytest.mark.parametrize("threads", [1, 2, 3])
def test_a_call_that_finds_a_table_row_full_grows_the_tables_and_goes_on_where_it_stopped(monkeypatch, threads,
                                                                                          windowed):
    """Tables that start with room for one entry a row and grow by one stop the call at
    every delivery that needs more room than ever before. Rows that copy every entry (the
    env's network's) fill in the reset, in a step, or in the first look of an episode
    begun inside one; windowed rows (the batch's) only in a step, with entries of senders
    that left the range. The batch then steps as one whose rows never fill (short
    episodes: more first looks; longer ones: more to hear in a step)."""
    real, stopped_at = mb.BatchedEnv._grow_tables, set()

    def grow(self):  # (where the highways that stopped stand, and whether in a step: after episode 0 began)
        st = self._state
        stopped_at.update((Stage(s).name, bool(e or t)) for s, e, t in zip(st["stage"], st["clock"][:, 0], st["t_s"])
                          if s in (Stage.TO_DELIVER, Stage.TO_FIRST_LOOK))
        real(self)

    def by_one(records):
        out = np.zeros((*records.shape[:-2], records.shape[-2] + 1, records.shape[-1]))
        out[..., :records.shape[-2], :] = records
        return out
    for max_steps in (25, 40):
        kw = {"comms.range_m": 70.0, "comms.max_age_s": 2.0, "traffic.speed_change_hz": 0.2,
              "episode.max_steps": max_steps}
        roomy, tight = [], []
        want, episodes = _rollout(threads, batches=roomy, windowed=windowed, **kw)
        with monkeypatch.context() as m:
            m.setattr(mb, "initial_capacity", lambda n: 1)
            m.setattr(mb, "grown", by_one)
            m.setattr(mb.BatchedEnv, "_grow_tables", grow)
            got, episodes_got = _rollout(threads, batches=tight, windowed=windowed, **kw)
        assert 1 < tight[0]._state["data"].shape[2] < roomy[0]._state["data"].shape[2] == 11
        # The grown tables keep the compiled types, and every thread's calls are handed them.
        compiled = tuple(numba.typeof(a) for a in roomy[0]._whole_step)
        for resets, steps, serial in tight[0]._args:
            assert tuple(numba.typeof(a) for a in steps + (0, 1)) == compiled
            for call in (resets, steps, serial):
                assert sum(a is tight[0]._state["data"] for a in call) == 1
        assert (episodes == episodes_got).all()
        for a, b in zip(want, got):
            for x, y in zip(a, b):
                np.testing.assert_array_equal(x, y)
        for x, y in zip(_rows(roomy[0]), _rows(tight[0])):
            np.testing.assert_array_equal(x, y)
    assert stopped_at == ({("TO_DELIVER", True)} if windowed else
                          {("TO_FIRST_LOOK", False), ("TO_DELIVER", True), ("TO_FIRST_LOOK", True)})


def test_a_road_the_env_delivers_with_threads_steps_highway_by_highway_as_the_env_does():
    """2,001 vehicles: the env delivers through its network's threaded call, the batch
    straight into tables that start small and grow; every agent sees the same."""
    from comms.window import PARALLEL_MIN_VEHICLES

    kw = {"traffic.n_per_lane": PARALLEL_MIN_VEHICLES // 4, "episode.on_collision": "continue"}
    batch, env, obs = _twins("scale-1k", scripted=[f"veh_{k}" for k in range(PARALLEL_MIN_VEHICLES)], **kw)
    assert env.unwrapped.comms_path == "network"
    rng, table = np.random.default_rng(3), env.unwrapped.network.table
    for _ in range(20):
        np.testing.assert_array_equal(batch._obs[0], np.stack([obs[a] for a in batch.agents]))
        for k in range(0, len(batch.agents), 97):  # (the windowed rows whole: the rows of the env's threaded call)
            np.testing.assert_array_equal(batch.table_row(0, batch.agents[k]), table.data[k, :table.count[k], :6])
        batch.step(rng.integers(0, env.n_actions, (1, len(batch.agents))))
        taken = batch._state["ints"][0, ACTION]  # (the ego's, and what the scripted drivers chose inside the call)
        obs, *_ = env.step(dict(zip(batch.agents, taken.tolist())))
    np.testing.assert_array_equal(batch._obs[0], np.stack([obs[a] for a in batch.agents]))


def test_while_other_processes_keep_a_core_busy_every_step_goes_to_one_thread_untimed(monkeypatch):
    """The load is told each window; until it is known, and while the others leave no
    second core free (within half a core), the steps go to one thread and time nothing;
    once the cores are free (again), both modes are timed afresh."""
    windows = {6: 2.0, 100: 1.0, 150: 1.4, 200: 1.9}  # free cores told at these steps; between them, None
    monkeypatch.setattr(mb, "OtherLoad", lambda: _Load(windows.get))
    batch = _ticking_batch(monkeypatch, lambda k: 0.5)  # the crew's step: half a tick, one thread's one
    runs, now, times = [], [0], [[], []]
    for now[0] in range(1, 301):
        batch.step(np.zeros((2, 11), int))
        if now[0] < 6 or 100 <= now[0] < 200:
            assert [list(t) for t in batch._times] == times  # (none taken)
        times = [list(t) for t in batch._times]
        if runs and runs[-1][0] == batch._last:
            runs[-1][2] = now[0]
        else:
            runs.append([batch._last, now[0], now[0]])
        if now[0] == 99:
            assert len(batch._times[1]) == mb.SAMPLES and batch._ahead
    assert mb.SAMPLES == 32
    assert runs == [
        [False, 1, 37],  # not known until step 6; then one thread timed 32 times (6-37)
        [True, 38, 99],  # the threads, their first not timed: ahead at step 70, and on
        [False, 100, 231],  # a core short from step 100 (still at 150); free at 200: one thread timed afresh
        [True, 232, 300],  # the threads again
    ]


def test_a_batch_on_one_thread_is_told_nothing_of_the_load(monkeypatch):
    told = []
    monkeypatch.setattr(mb, "OtherLoad", lambda: told.append(1) or _Load())
    BatchedEnv("paper-n5", 2, threads=1).reset(seed=0)
    assert told == []
    BatchedEnv("paper-n5", 2, threads=2).reset(seed=0)
    assert told == [1]


def test_a_count_that_stops_leaves_the_timing_to_decide_alone(monkeypatch):
    """Crowded from the first window (step 6); at step 50 the count fails: the steps are
    no longer held on one thread, and both modes are timed afresh."""
    monkeypatch.setattr(mb, "OtherLoad", lambda: _Load({6: 1.0}.get, lost_at=50))
    batch = _ticking_batch(monkeypatch, lambda k: 0.5)
    pooled = []
    for _ in range(150):
        batch.step(np.zeros((2, 11), int))
        pooled.append(batch._last)
    assert mb.SAMPLES == 32 and batch._load is None
    # One thread to step 81 (timed from 50: 32 steps), then the threads.
    assert not any(pooled[:81]) and all(pooled[81:])
