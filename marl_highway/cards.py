"""Env cards: one Markdown page per built-in scenario, made from its scenario file and the env
it builds (agents, spaces, reward, termination, comms), never typed by hand. The docs site
(``mkdocs build``) renders them; ``marl-highway scenarios --card NAME`` prints one."""

from __future__ import annotations

from pathlib import Path

import scenarios

from .env import HighwayEnv


def env_card(name: str) -> str:
    """The card of built-in scenario ``name`` as Markdown."""
    env = HighwayEnv(name)
    sc = env.scenario
    e, t, r, ep, c, o = sc.ego, sc.traffic, sc.reward, sc.episode, sc.comms, sc.observation
    egos = [a for a in env.possible_agents if a.startswith("ego_")]
    n_traffic = len(env.possible_agents) - len(egos)
    meanings = ", ".join(f"{k} {m}" for k, m in enumerate(env.action_meanings))
    if c.model == "ground_truth":
        link = "none: every agent observes the true road"
    else:
        beacons = "every step" if c.beacon_hz == float("inf") else f"at {c.beacon_hz:g} Hz"
        link = (f"`{c.model}` channel, range {c.range_m:g} m, beacons {beacons}, latency {c.latency_s:g} s, "
                f"entries kept {c.max_age_s:g} s, penetration {c.penetration:g}")
        if c.channel:
            link += "; channel " + ", ".join(f"{k} {v:g}" for k, v in c.channel.items())
    if c.sensor_range_m > 0:
        link += f"; on-board sensors see {c.sensor_range_m:g} m"
    rows = [
        ("Agents", f"{len(env.possible_agents)}: {', '.join(f'`{a}`' for a in egos)} (learning egos) and "
                   f"`veh_0` .. `veh_{n_traffic - 1}` (traffic, {t.n_per_lane} per lane, `{t.policy}`)"
                   if n_traffic else f"{len(egos)}: {', '.join(f'`{a}`' for a in egos)}"),
        ("Road", f"{sc.road.lanes} lanes, {sc.road.length_m:g} m, finish line at {sc.road.finish_m:g} m; "
                 f"dt {sc.dt_s:g} s"),
        ("Actions", f"`{env.action_space(egos[0])}`: {meanings}"),
        ("Observations", f"`{o.kind}`: `{env.observation_space(egos[0])}`"),
        ("Reward", f"eq. (6): {r.collision_reward:g} on a collision, else -{r.speed_weight:g} (v - v_max)^2 "
                   f"(speeds in `{r.speed_units}`; egos' v_max {e.v_max_mps:g} m/s)"),
        ("Termination", f"an ego at the finish line; a collision: `{ep.on_collision}`"),
        ("Truncation", f"after {ep.max_steps} steps, or once every ego is done"),
        ("Communication", link),
        ("Traffic", f"speeds U[{t.speed_min_mps:g}, {t.speed_max_mps:g}] m/s, placement `{t.placement}` "
                    f"from {t.spawn_start_m:g} m"),
    ]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    source = Path(scenarios.__file__).parent / "data" / f"{name}.toml"
    return f"""# {name}

{sc.description}

| | |
|---|---|
{table}

```python
import gymnasium, marl_highway

env = marl_highway.parallel_env("{name}")           # every vehicle an agent
single = gymnasium.make("marl_highway/{name}-v0")  # ego_0 alone, the others scripted
```

The scenario file, `scenarios/data/{name}.toml`:

```toml
{source.read_text().strip()}
```
"""
