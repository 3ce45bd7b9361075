"""Env speed, measured side by side with highway-env in one run (on demand, not in CI).

    pip install -e '.[bench]'
    python benchmarks/bench_env.py [--seconds 3]

Prints ParallelEnv steps/s and AEC turns/s on paper-n5 (actions pre-drawn, converted to
dicts), highway-env's highway-fast-v0 (2 lanes, 10 vehicles, one simulation sub-step
per step) and the ratio; then vehicle-steps/s at 100 / 1,000 / 10,000 vehicles on 4
lanes at one density, for the world alone (physics, sort, collisions, scripted
traffic) and through the PettingZoo dict API.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import marl_highway
from marl_highway.policies import RandomSpeedPolicy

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


def parallel_steps_per_s(seconds: float) -> float:
    env = marl_highway.parallel_env("paper-n5", **ENDLESS)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [dict(zip(env.possible_agents, a)) for a in rng.integers(0, 6, (4096, 11)).tolist()]
    k = iter(range(10**12))
    return timed(lambda: env.step(actions[next(k) % 4096]), seconds)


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


def scale_vehicle_steps_per_s(n_vehicles: int, seconds: float) -> tuple[float, float]:
    """World alone (physics + scripted traffic), and through ParallelEnv.step, in vehicle-steps/s."""
    lanes = 4
    per_lane = (n_vehicles - 1) // lanes
    # One density for every size: the same gap distribution in every lane.
    overrides = {"road": {"lanes": lanes, "finish_m": 1e8, "length_m": 1e8},
                 "traffic": {"n_per_lane": per_lane, "gap_extra_max_m": 40.0},
                 "episode": {"max_steps": 10**8, "on_collision": "continue"}}
    env = marl_highway.parallel_env("paper-n5", **overrides)
    env.reset(seed=0)
    w, n = env.world, env.world.n
    policy = RandomSpeedPolicy(env.scenario)
    everyone = np.arange(n)
    policy.reset(w, everyone, np.random.default_rng(1))
    world_rate = timed(lambda: w.step(policy.act(w, everyone)), seconds) * n

    env.reset(seed=0)
    policy.reset(env.world, everyone, np.random.default_rng(1))
    agents = env.possible_agents
    env_rate = timed(lambda: env.step(dict(zip(agents, policy.act(env.world, everyone).tolist()))),
                     seconds) * n
    return world_rate, env_rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement (default 3)")
    args = parser.parse_args()
    s = args.seconds
    par, aec, hw = parallel_steps_per_s(s), aec_turns_per_s(s), highway_env_steps_per_s(s)
    print(f"paper-n5 ParallelEnv.step           {par:>12,.0f} steps/s")
    print(f"paper-n5 AEC env.step               {aec:>12,.0f} turns/s ({aec / 11:,.0f} cycles/s)")
    if hw is None:
        print("highway-env not installed (pip install -e '.[bench]'): no ratio")
    else:
        print(f"highway-fast-v0, 2 lanes, 10 veh    {hw:>12,.0f} steps/s")
        print(f"ratio ParallelEnv / highway-env     {par / hw:>12,.0f} x")
    rates = {}
    for n in (100, 1_000, 10_000):
        rates[n] = scale_vehicle_steps_per_s(n, s)
        print(f"{n:>6} vehicles, 4 lanes: world {rates[n][0]:>12,.0f} vehicle-steps/s, "
              f"ParallelEnv {rates[n][1]:>12,.0f} vehicle-steps/s")
    cost = {n: 1.0 / r[0] for n, r in rates.items()}
    print(f"per-vehicle cost at 10,000 / at 100 (world): {cost[10_000] / cost[100]:.2f}")


if __name__ == "__main__":
    main()
