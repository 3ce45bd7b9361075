"""Env cards: what an env is (agents, spaces, reward, termination, comms), written from its
scenario alone, never typed by hand. ``env.py``'s module docstring is the card of the default
scenario; the docs site (``mkdocs build``) renders one page per built-in scenario, and
``marl-highway scenarios --card NAME`` prints one."""

from __future__ import annotations

from pathlib import Path

import scenarios
from scenarios import Scenario

from .observations import observation_factory

MEANINGS = ("accelerate", "decelerate", "maintain speed")  # Table I, within a lane


def agent_names(scenario: Scenario) -> list[str]:
    """``ego_0`` .. ``ego_{k-1}``, then ``veh_0`` .. ``veh_{nL-1}``."""
    n_traffic = scenario.traffic.n_per_lane * scenario.road.lanes
    return [f"ego_{k}" for k in range(scenario.ego.count)] + [f"veh_{k}" for k in range(n_traffic)]


def action_meanings(scenario: Scenario) -> list[str]:
    """Table I: three actions per lane, ``3 (lane - 1) + {accelerate, decelerate, maintain}``."""
    return [f"lane {k // 3 + 1}: {MEANINGS[k % 3]}" for k in range(3 * scenario.road.lanes)]


def card_rows(sc: Scenario) -> list[tuple[str, str]]:
    """The card's table: what the env of ``sc`` is, row by row."""
    e, t, r, ep, c, o = sc.ego, sc.traffic, sc.reward, sc.episode, sc.comms, sc.observation
    names = agent_names(sc)
    egos, n_traffic = names[:e.count], len(names) - e.count
    meanings = ", ".join(f"{k} {m}" for k, m in enumerate(action_meanings(sc)))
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
    return [
        ("Agents", f"{len(names)}: {', '.join(f'`{a}`' for a in egos)} (learning egos) and "
                   f"`veh_0` .. `veh_{n_traffic - 1}` (traffic, {t.n_per_lane} per lane, `{t.policy}`)"
                   if n_traffic else f"{len(egos)}: {', '.join(f'`{a}`' for a in egos)}"),
        ("Road", f"{sc.road.lanes} lanes, {sc.road.length_m:g} m, finish line at {sc.road.finish_m:g} m; "
                 f"dt {sc.dt_s:g} s"),
        ("Actions", f"`Discrete({3 * sc.road.lanes})`: {meanings}"),
        ("Observations", f"`{o.kind}`: `{observation_factory(sc).space}`"),
        ("Reward", f"eq. (6): {r.collision_reward:g} on a collision, else -{r.speed_weight:g} (v - v_max)^2 "
                   f"(speeds in `{r.speed_units}`; egos' v_max {e.v_max_mps:g} m/s)"),
        ("Termination", f"an ego at the finish line; a collision: `{ep.on_collision}`"),
        ("Truncation", f"after {ep.max_steps} steps, or once every ego is done"),
        ("Communication", link),
        ("Traffic", f"speeds U[{t.speed_min_mps:g}, {t.speed_max_mps:g}] m/s, placement `{t.placement}` "
                    f"from {t.spawn_start_m:g} m"),
    ]


def _table(rows: list[tuple[str, str]]) -> str:
    return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


def env_card(name: str) -> str:
    """The card of built-in scenario ``name`` as Markdown."""
    sc = scenarios.load(name)
    source = Path(scenarios.__file__).parent / "data" / f"{name}.toml"
    return f"""# {name}

{sc.description}

{_table(card_rows(sc))}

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


def module_doc(name: str = "paper-n5") -> str:
    """The env module's docstring: the card of scenario ``name`` (the default) and what
    every scenario shares."""
    sc = scenarios.load(name)
    every = [
        ("Infos", "`x` [m], `v` [m/s], `lane` (1-based), `collision`; with a collision, `collided_with` (names)"),
        ("Action masks", "`action_masks=True` adds `action_mask` to the infos: int8, all ones (every action is "
                         "legal)"),
        ("Version", "v0: initial release"),
    ]
    return f"""
# marl_highway_v0: the two-lane highway overtaking task of Liu et al. as a PettingZoo ParallelEnv

The env of the default scenario, `{name}` ({sc.description}), written from its scenario file;
every other scenario sets its own values (`marl-highway scenarios --card NAME`).

{_table(card_rows(sc) + every)}

A lane action names the lane to drive in; a vehicle moves one lane per step towards it
(on two lanes, a direct switch). Vehicles that are done leave the road. Each agent
observes the others through its own neighbour table (`comms`, the scenario's `[comms]`
table) plus its own exact state; `comms.model = "ground_truth"` observes the truth
directly. Collisions and rewards always use the truth.
"""
