"""The batched engine's speed, side by side with the per-env APIs in one run (on demand, not in CI).

    python benchmarks/bench_engine.py [--seconds 2] [--sizes 1,64,1024]

Prints, on paper-n5 (random actions for every agent): agent-steps/s of ``batched_env`` at
each batch size with comms off, the ideal channel and the lossy one (paper-n5-lossy's), and
on two threads with comms off (and the same work as two processes of half the batch: what
the two cores give two independent streams at the time), in one endless episode as ``ParallelEnv.step`` (the dict
API) is measured in the same run, and on the scenario as it is (episodes end and reset
inside the call); the most the ideal channel could reach with rows that copy each link
(comms off plus only writing each link's entry and reading it once: the batch's windowed
rows copy none); ``vector_env`` learner
steps/s against gymnasium's ``SyncVectorEnv`` of 8 ``single_agent_env`` (on paper-n5-lossy
too), and on two threads; scale-10k through ``batched_env`` (B = 1) in vehicle-steps/s, and its
world and comms alone (the batch's step and delivery, no observation) on one thread; one thread
against two, with the other core idle and with it kept busy by another process; and the
default replication (warm).
"""

from __future__ import annotations

import argparse
import multiprocessing
import time

import gymnasium as gym
import numpy as np
from numba import njit

import marl_highway
from comms.table import A, LANE, SENDER, T_SENT, V, X
from comms.window import BOOL_ROWS
from marl_highway.engine.batch import BOOL_DELIVERY, BoolWork, deliver
from marl_highway.engine.fields import Comms
from marl_highway.engine.fields import HighwayParam as P
from marl_highway.experiments.replicate import DEFAULT_SEEDS, configurations, run_all
from marl_highway.world import world as w

from bench_env import interleaved, parallel_stepper, show, timed

OFF = {"comms.model": "ground_truth"}
LOSSY = {"comms.model": "bernoulli", "comms.channel.loss": 0.3, "comms.latency_s": 0.1}  # (paper-n5-lossy)
# Like ``bench_env.ENDLESS``: one long episode, so that the dict API is timed stepping, not resetting.
ENDLESS = {"road.finish_m": 1e8, "road.length_m": 1e8, "episode.max_steps": 10**8, "episode.on_collision": "continue"}


def batched_stepper(b: int, threads: int = 1, **overrides):
    env = marl_highway.batched_env("paper-n5", b, threads=threads, **overrides)
    env.reset(seed=0)
    pool = np.random.default_rng(0).integers(0, 6, (16, b, len(env.agents)))
    k = iter(range(10**12))
    return lambda: env.step(pool[next(k) % 16])


@njit(nogil=True)
def _write_every_link(data, f, ints, now_s):
    """The least a delivery straight into the tables and an observation through them do:
    every receiver's row rewritten with every other vehicle's record as ``comms.table``
    lays it out, then each record read once (its x, v, lane and time); nothing decided,
    expired or encoded."""
    n_b, n = data.shape[:2]
    seen = 0.0
    for b in range(n_b):
        for r in range(n):
            e = 0
            for j in range(n):
                if j != r:
                    rec = data[b, r, e]
                    rec[SENDER], rec[X], rec[V], rec[LANE] = j, f[b, w.X, j], f[b, w.V, j], ints[b, w.LANE, j]
                    rec[A], rec[T_SENT] = f[b, w.A, j], now_s
                    e += 1
        for r in range(n):
            for e in range(n - 1):
                seen += data[b, r, e, X] + data[b, r, e, V] * data[b, r, e, T_SENT] + data[b, r, e, LANE]
    return seen


def table_floor_stepper(b: int):
    """``_write_every_link`` on a copy of the arrays of a batch of the ideal channel."""
    env = marl_highway.batched_env("paper-n5", b, **ENDLESS)
    env.reset(seed=0)
    st = env._state
    data, f, ints = st["data"].copy(), st["f"], st["ints"]
    return lambda: _write_every_link(data, f, ints, 1.0)


def vector_stepper(b: int, scenario: str = "paper-n5", threads: int = 1):
    env = marl_highway.vector_env(scenario, b, threads=threads)
    env.reset(seed=0)
    pool = np.random.default_rng(0).integers(0, 6, (16, b))
    k = iter(range(10**12))
    return lambda: env.step(pool[next(k) % 16])


def sync_stepper(b: int, scenario: str = "paper-n5"):
    env = gym.vector.SyncVectorEnv([lambda: marl_highway.single_agent_env(scenario) for _ in range(b)])
    env.reset(seed=0)
    pool = np.random.default_rng(0).integers(0, 6, (16, b))
    k = iter(range(10**12))
    return lambda: env.step(pool[next(k) % 16])


def _scale_batch(scenario: str):
    """``scenario`` as a batch of one highway driven as the env's scale rows drive it: the
    traffic scripted (inside the call), collisions continuing, everyone observing; with its
    step under random actions (after 10, by when the tables have grown to what the road
    needs: a one-off cost, not a step's) and its number of vehicles."""
    names = marl_highway.parallel_env(scenario).possible_agents
    env = marl_highway.batched_env(scenario, 1, scripted=[a for a in names if a.startswith("veh_")],
                                   episode={"on_collision": "continue"})
    env.reset(seed=0)
    pool = np.random.default_rng(0).integers(0, 6, (16, 1, len(names)))
    k = iter(range(10**12))

    def step():
        env.step(pool[next(k) % 16])
    for _ in range(10):
        step()
    return env, step, len(names)


def scale_stepper(scenario: str = "scale-10k"):
    """One step of ``scenario`` through the array API (``_scale_batch``); its vehicles."""
    _, step, n = _scale_batch(scenario)
    return step, n


@njit(nogil=True)
def _deliver(f, ints, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, roles, p, windowed,
             t_s, clock, seed, wb):
    """The batch's delivery (``engine.batch.deliver``) of its one highway, at its time."""
    n = f.shape[2]
    return deliver(0, f, ints, data, windows_f, windows_i, flight, queue, uniforms, count, cursor, gone, roles, p,
                   windowed, t_s[0], clock, seed, wb[BoolWork.ON, :n], wb)


def world_comms_stepper(scenario: str = "scale-10k"):
    """``scale_stepper``'s world and comms without the observations: the batch's step
    stopped once scored (``Comms.OUTSIDE``, which leaves the delivery to the caller), then
    the batch's own delivery into its windowed tables, every vehicle's (the counterpart of
    ``bench_env``'s world + comms rows, whose delivery is the env's network's)."""
    env, batch_step, n = _scale_batch(scenario)
    s, comms = env._state, env._p.copy()
    env._p[P.COMMS] = Comms.OUTSIDE  # (the batch's parameters, bound in place)
    wb = np.zeros((BOOL_DELIVERY + BOOL_ROWS, n + 1), np.bool_)
    args = (s["f"], s["ints"], s["data"], s["windows_f"], s["windows_i"], s["flight"], s["queue"], s["uniforms"],
            s["count"], s["cursor"], s["gone"], env.roles, comms, env._windowed, s["t_s"], s["clock"],
            np.uint64(env.seed), wb)

    def step():
        batch_step()
        if _deliver(*args) < 0:  # (the tables have room: they grew in the steps above)
            raise RuntimeError("the delivery found a table full")
    step()
    return step, n


def _spin(stop) -> None:
    while not stop.is_set():
        pass


def _half(conn, b: int) -> None:
    """The other process of ``pair_against_crew``: steps a batch of ``b`` on one thread for
    as long as it is told, and answers with its steps/s, until told None."""
    step = batched_stepper(b, **OFF, **ENDLESS)
    step()
    conn.send("ready")
    while (seconds := conn.recv()) is not None:
        conn.send(timed(step, seconds))


def pair_against_crew(b: int, seconds: float, chunk_s: float = 0.2, settle_s: float = 0.3) -> tuple[float, float]:
    """Agent-steps/s of B = ``b`` with comms off on two threads, and of the same work as
    two processes of b / 2 highways on one thread each, in alternating chunks: what two
    cores give two independent streams (the most threads could reach) at that moment.
    Each chunk of the threads comes after ``settle_s`` of steps not timed: the batch's
    count of the other processes' load (``engine.load``) has just seen the other process
    keep a core busy, and sends the steps to one thread until it sees the cores free."""
    ctx = multiprocessing.get_context("spawn")  # (a fork would copy this process's crew threads' locks)
    here, there = ctx.Pipe()
    child = ctx.Process(target=_half, args=(there, b // 2), daemon=True)
    child.start()
    try:
        crew, half = batched_stepper(b, threads=2, **OFF, **ENDLESS), batched_stepper(b // 2, **OFF, **ENDLESS)
        here.recv()  # (the other is ready)
        crew_s = pair_s = spent = 0.0
        while spent < seconds:
            timed(crew, settle_s)
            crew_s += timed(crew, chunk_s) * chunk_s
            here.send(chunk_s)
            pair_s += (timed(half, chunk_s) + here.recv()) * chunk_s / 2
            spent += chunk_s
        here.send(None)
    finally:
        child.join(timeout=30)
        if child.is_alive():
            child.kill()
    return crew_s / spent * b * 11, pair_s / spent * b * 11


def measure(seconds: float, sizes: list[int]) -> list[tuple[str, float, str]]:
    """Every figure of this benchmark as (what, value, unit), measured in this order."""
    s, n = seconds, 11
    big = max(sizes)
    rate = interleaved({"dict": parallel_stepper(comms={"model": "ground_truth"}),
                        **{f"off{b}": batched_stepper(b, **OFF, **ENDLESS) for b in sizes},
                        **{f"ideal{b}": batched_stepper(b, **ENDLESS) for b in sizes},
                        **{f"lossy{b}": batched_stepper(b, **LOSSY, **ENDLESS) for b in sizes},
                        **{f"reset{b}": batched_stepper(b, **OFF) for b in sizes},
                        "two": batched_stepper(big, threads=2, **OFF, **ENDLESS),
                        "table_floor": table_floor_stepper(big)}, s)
    dict_rate = rate["dict"] * n
    rows = [("ParallelEnv.step, comms off", dict_rate, "agent-steps/s")]
    for b in sizes:
        off, ideal, lossy, reset = (rate[f"{k}{b}"] * b * n for k in ("off", "ideal", "lossy", "reset"))
        rows += [(f"batched_env B = {b}, comms off, one thread", off, "agent-steps/s"),
                 (f"batched_env B = {b} against ParallelEnv.step, comms off", off / dict_rate, "x"),
                 (f"batched_env B = {b}, ideal channel against comms off", ideal / off, "%"),
                 (f"batched_env B = {b}, lossy channel (30 % loss, 100 ms latency) against comms off", lossy / off,
                  "%"),
                 (f"batched_env B = {b}, comms off, episodes ending and resetting", reset, "agent-steps/s")]
    rows.append((f"batched_env B = {big}, comms off, 2 threads, both cores free", rate["two"] * big * n,
                 "agent-steps/s"))
    crew, pair = pair_against_crew(big, s)
    rows += [(f"batched_env B = {big}, comms off, as 2 processes of B = {big // 2} on one thread each, both cores free",
              pair, "agent-steps/s"),
             (f"batched_env B = {big}, comms off, 2 threads against 2 processes of half the batch, both cores free",
              crew / pair, "x")]
    # The ideal channel's ceiling with rows that copy each link: comms off plus each link's entry written and read.
    off_s, writes_s = 1 / rate[f"off{big}"], 1 / rate["table_floor"]
    rows.append((f"batched_env B = {big}, the most rows that copy each link could reach against comms off (each link's "
                 "table entry written and read once, nothing else)", off_s / (off_s + writes_s), "%"))
    vec = interleaved({"vector": vector_stepper(big), "vector2": vector_stepper(big, threads=2),
                       "sync": sync_stepper(8),
                       "vector_lossy": vector_stepper(big, "paper-n5-lossy"),
                       "sync_lossy": sync_stepper(8, "paper-n5-lossy")}, s)
    v, sy = vec["vector"] * big, vec["sync"] * 8
    rows += [(f"vector_env B = {big}", v, "learner steps/s"),
             (f"vector_env B = {big}, 2 threads, both cores free", vec["vector2"] * big, "learner steps/s"),
             ("SyncVectorEnv x 8 of single_agent_env", sy, "learner steps/s"),
             (f"vector_env B = {big} against SyncVectorEnv x 8", v / sy, "x"),
             (f"vector_env B = {big} against SyncVectorEnv x 8, paper-n5-lossy",
              vec["vector_lossy"] * big / (vec["sync_lossy"] * 8), "x")]
    step, n_scale = scale_stepper()
    rows.append(("scale-10k through batched_env B = 1, world + comms + every observation, one thread",
                 timed(step, s) * n_scale, "vehicle-steps/s"))
    step, n_scale = world_comms_stepper()
    rows.append(("scale-10k through the batched engine, world + comms (windowed rows, no observation), one thread",
                 timed(step, s) * n_scale, "vehicle-steps/s"))
    for busy in (False, True):
        stop = multiprocessing.Event()
        spinner = multiprocessing.Process(target=_spin, args=(stop,)) if busy else None
        if spinner:
            spinner.start()
        try:  # (slices of 20 ms: this host's speed shifts for a fraction of a second to seconds, and
            # its noise here, one thread against another, spread 0.95-1.03 over runs with slices of 0.2 s)
            t = interleaved({"one": batched_stepper(big), "two": batched_stepper(big, threads=2),
                             "control": batched_stepper(big)}, s, chunk_s=0.02)
        finally:
            if spinner:
                stop.set()
                spinner.join()
        load = "the other core busy" if busy else "both cores free"
        rows += [(f"batched_env B = {big}, ideal, 2 threads against 1, {load}", t["two"] / t["one"], "x"),
                 (f"batched_env B = {big}, ideal, 1 thread against another 1 (the noise), {load}",
                  t["control"] / t["one"], "x")]
    specs = configurations(200)
    run_all(specs[:1], [0], workers=1, progress=False)  # load the compiled code
    start = time.perf_counter()
    run_all(specs, list(range(DEFAULT_SEEDS)), progress=False)
    rows.append((f"replication training, {DEFAULT_SEEDS} seeds x {len(specs)} configurations x 200 episodes, warm",
                 time.perf_counter() - start, "s"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement (default 2)")
    parser.add_argument("--sizes", default="1,64,1024", help="batch sizes (default 1,64,1024)")
    args = parser.parse_args()
    show(measure(args.seconds, [int(x) for x in args.sizes.split(",")]))


if __name__ == "__main__":
    main()
