"""Env speed, measured side by side with highway-env in one run (on demand, not in CI).

    pip install -e '.[bench]'
    python benchmarks/bench_env.py [--seconds 3]

Prints ParallelEnv steps/s and AEC turns/s on paper-n5 (actions pre-drawn, converted to
dicts), highway-env's highway-fast-v0 (2 lanes, 10 vehicles, one simulation sub-step
per step) and the ratio; paper-n5 with comms off, ideal and lossy; then, on the
scale-100 / scale-1k / scale-10k scenarios, vehicle-steps/s of the world alone
(physics, sort, collisions, scripted traffic), with the communication layer (which from
2,000 vehicles delivers on numba's threads; scale-10k on one thread too), and through the
PettingZoo dict API, with the links per step.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

import marl_highway
from marl_highway.policies import RandomSpeedPolicy
from marl_highway.traces import recorded

# Keep an episode going: the benchmark times stepping, not resets.
ENDLESS = {"road": {"finish_m": 1e8, "length_m": 1e8},
           "episode": {"max_steps": 10**8, "on_collision": "continue"}}


def timed(fn, seconds: float) -> float:
    """Calls of ``fn`` per second over at least ``seconds`` (after one warm-up call)."""
    fn()
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        fn()
        calls += 1
    return calls / elapsed


def interleaved(fns: dict, seconds: float, chunk_s: float = 0.2) -> dict:
    """Calls per second of each function, measured in alternating chunks, so that the
    machine's drift hits all of them alike and their ratios hold. Each round starts one
    further along the functions, so that none always runs first."""
    for fn in fns.values():
        fn()
    calls, spent = dict.fromkeys(fns, 0), dict.fromkeys(fns, 0.0)
    names, turn = list(fns), 0
    while min(spent.values()) < seconds:
        for name in names[turn:] + names[:turn]:
            fn = fns[name]
            start = time.perf_counter()
            while (elapsed := time.perf_counter() - start) < chunk_s:
                fn()
                calls[name] += 1
            spent[name] += elapsed
        turn = (turn + 1) % len(names)
    return {name: calls[name] / spent[name] for name in fns}


def parallel_stepper(scenario: str = "paper-n5", comms: dict | None = None, traced: bool | None = None):
    """One step of an endless episode of ``scenario``. ``traced`` (True or False): a new
    episode every 1000 steps (the paper's longest), recorded by ``traces.recorded`` if True,
    as a recording user meets them (an endless recording would only time its memory growing)."""
    env = marl_highway.parallel_env(scenario, **ENDLESS, **({"comms": comms} if comms else {}))
    if traced:
        env = recorded(env)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [dict(zip(env.possible_agents, a)) for a in rng.integers(0, 6, (4096, 11)).tolist()]
    k = iter(range(10**12))
    if traced is None:
        return lambda: env.step(actions[next(k) % 4096])

    def step():
        i = next(k)
        if i % 1000 == 999:
            env.reset(seed=0)
        env.step(actions[i % 4096])
    return step


def parallel_steps_per_s(seconds: float, scenario: str = "paper-n5", comms: dict | None = None) -> float:
    return timed(parallel_stepper(scenario, comms), seconds)


def aec_turns_per_s(seconds: float) -> float:
    env = marl_highway.env("paper-n5", **ENDLESS)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    draws = rng.integers(0, 6, 1 << 16).tolist()
    k = iter(range(10**12))
    return timed(lambda: env.step(draws[next(k) % len(draws)]), seconds)


def highway_env_steps_per_s(seconds: float) -> float | None:
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401  (registers the envs)
    except ImportError:
        return None
    env = gym.make("highway-fast-v0", config={"lanes_count": 2, "vehicles_count": 10,
                                              "simulation_frequency": 5, "policy_frequency": 5,
                                              "duration": 10**6})
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step():
        _, _, term, trunc, _ = env.step(int(rng.integers(5)))
        if term or trunc:
            env.reset()
    return timed(step, seconds)


def scale_vehicle_steps_per_s(scenario: str, seconds: float) -> tuple[float, float, float, float]:
    """vehicle-steps/s of the world alone (physics + scripted traffic), world + comms, and
    through ParallelEnv.step; and links per step. The scale-* scenarios: 4 lanes at one
    density, 300 m range, 10 Hz beacons."""
    env = marl_highway.parallel_env(scenario, episode={"on_collision": "continue"})
    env.reset(seed=0)
    w, n = env.world, env.world.n
    policy = RandomSpeedPolicy(env.scenario)
    everyone = np.arange(n)
    policy.reset(w, everyone, np.random.default_rng(1))
    world_rate = timed(lambda: w.step(policy.act(w, everyone)), seconds) * n
    sent = env.network.metrics.sent
    calls = [0]

    def with_comms():
        w.step(policy.act(w, everyone))
        env._communicate()
        calls[0] += 1
    comms_rate = timed(with_comms, seconds) * n
    links = (env.network.metrics.sent - sent) / calls[0]

    env.reset(seed=0)
    policy.reset(env.world, everyone, np.random.default_rng(1))
    agents = env.possible_agents
    env_rate = timed(lambda: env.step(dict(zip(agents, policy.act(env.world, everyone).tolist()))),
                     seconds) * n
    return world_rate, comms_rate, env_rate, links


LOSSY = {"model": "bernoulli", "channel": {"loss": 0.1}}
LOAD = {"channel_load": True, "interference": True, "sense_range_m": 500.0}  # on the scenario's 300 m unit disk


def world_comms_stepper(scenario: str, comms: dict, warm_up_steps: int = 10):
    """One step of the world, its scripted traffic and the network (with ``comms`` on top
    of the scenario's), after ``warm_up_steps``: by then the tables have grown to hold
    what a lossy channel leaves in them (a one-off cost, not a step's)."""
    env = marl_highway.parallel_env(scenario, episode={"on_collision": "continue"}, comms=comms)
    env.reset(seed=0)
    w = env.world
    policy, everyone = RandomSpeedPolicy(env.scenario), np.arange(w.n)
    policy.reset(w, everyone, np.random.default_rng(1))

    def step():
        w.step(policy.act(w, everyone))
        env._communicate()
    for _ in range(warm_up_steps):
        step()
    return step


def measure(seconds: float) -> list[tuple[str, float, str]]:
    """Every figure of this benchmark as (what, value, unit), measured in this order."""
    s = seconds
    par, aec, hw = parallel_steps_per_s(s), aec_turns_per_s(s), highway_env_steps_per_s(s)
    rows = [("paper-n5 ParallelEnv.step, ideal channel, 11 agents", par, "steps/s"),
            ("paper-n5 AEC env.step", aec, "turns/s")]
    if hw is not None:
        rows += [("highway-env highway-fast-v0, 2 lanes, 10 vehicles, 1 sub-step", hw, "steps/s"),
                 ("ParallelEnv.step against highway-env, same run", par / hw, "x")]
    rate = interleaved({"off": parallel_stepper(comms={"model": "ground_truth"}),
                        "ideal": parallel_stepper(comms={"model": "ideal"}),
                        "lossy": parallel_stepper("paper-n5-lossy")}, s)
    rows += [("paper-n5 ParallelEnv.step, comms off (ground_truth)", rate["off"], "steps/s"),
             ("paper-n5 ideal channel against comms off", rate["ideal"] / rate["off"], "%"),
             ("paper-n5-lossy (30 % loss, 100 ms latency) against comms off", rate["lossy"] / rate["off"], "%")]
    rec = interleaved({"ideal": parallel_stepper(comms={"model": "ideal"}, traced=False),
                       "ideal_rec": parallel_stepper(comms={"model": "ideal"}, traced=True),
                       "lossy": parallel_stepper("paper-n5-lossy", traced=False),
                       "lossy_rec": parallel_stepper("paper-n5-lossy", traced=True)}, s)
    rows += [("paper-n5 ideal channel, recording a trace: step time against not", rec["ideal"] / rec["ideal_rec"], "x"),
             ("paper-n5-lossy, recording a trace: step time against not", rec["lossy"] / rec["lossy_rec"], "x")]
    scale = {}
    for name in ("scale-100", "scale-1k", "scale-10k"):
        scale[name] = world, comms, env_rate, links = scale_vehicle_steps_per_s(name, s)
        rows += [(f"{name}: world + scripted traffic", world, "vehicle-steps/s"),
                 (f"{name}: world + comms", comms, "vehicle-steps/s"),
                 (f"{name}: through ParallelEnv.step", env_rate, "vehicle-steps/s"),
                 (f"{name}: links per step", links, "links")]
    # The env delivers a road of 2,000 vehicles or more on numba's threads (both cores): the same on one.
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        rows.append(("scale-10k: world + comms, one thread", scale_vehicle_steps_per_s("scale-10k", s)[1],
                     "vehicle-steps/s"))
    finally:
        numba.set_num_threads(threads)
    load = interleaved({"bernoulli": world_comms_stepper("scale-10k", LOSSY),
                        "load": world_comms_stepper("scale-10k", LOAD),
                        "both": world_comms_stepper("scale-10k", {**LOSSY, **LOAD})}, s)
    rows += [("scale-10k: world + comms, Bernoulli 10 % loss", load["bernoulli"] * 10_001, "vehicle-steps/s"),
             ("scale-10k: world + comms, with channel load and hidden terminals", load["load"] * 10_001,
              "vehicle-steps/s"),
             ("channel load and hidden terminals against Bernoulli, scale-10k", load["load"] / load["bernoulli"], "x"),
             ("scale-10k: world + comms, Bernoulli 10 % loss with channel load and hidden terminals",
              load["both"] * 10_001, "vehicle-steps/s")]
    for i, what in ((0, "world"), (1, "world + comms")):
        rows.append((f"per-vehicle cost at 10k against at 100, {what}", scale["scale-100"][i] / scale["scale-10k"][i],
                     "x"))
    return rows


def show(rows: list[tuple[str, float, str]]) -> None:
    """The rows as aligned text."""
    width = max(len(what) for what, _, _ in rows)
    for what, value, unit in rows:
        shown = f"{value:.0%}" if unit == "%" else f"{value:,.2f}" if unit in ("x", "s") else f"{value:,.0f}"
        print(f"{what:<{width}}  {shown:>14} {'' if unit == '%' else unit}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement (default 3)")
    args = parser.parse_args()
    if highway_env_steps_per_s(0.0) is None:
        print("highway-env not installed (pip install -e '.[bench]'): no ratio against it")
    show(measure(args.seconds))


if __name__ == "__main__":
    main()
