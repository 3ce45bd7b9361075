"""Stepping an env with a policy per agent; scripted traffic acts for all its agents at once."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .env import HighwayEnv
from .policies import traffic_policy


class ScriptedDriver:
    """Drives every agent not in ``learners`` with one call per step of the scenario's traffic policy."""

    def __init__(self, env: HighwayEnv, learners: set[str]):
        unknown = set(learners) - set(env.possible_agents)
        if unknown:
            raise ValueError(f"policies given for unknown agents {sorted(unknown)}; "
                             f"agents are {env.possible_agents[0]} .. {env.possible_agents[-1]}")
        self.env, self.policy = env, traffic_policy(env.scenario)
        self.agents = [a for a in env.possible_agents if a not in learners]
        self.index = np.array([env.agent_index[a] for a in self.agents], dtype=np.int64)

    def reset(self) -> None:
        """Call after ``env.reset``: the policy draws from the episode's ``env.traffic_stream``."""
        self.policy.reset(self.env.world, self.index, self.env.traffic_stream)

    def actions(self) -> dict[str, int]:
        """Actions of the scripted agents still live (another ego may have finished)."""
        acts = dict(zip(self.agents, self.policy.act(self.env.world, self.index).tolist()))
        if len(self.env.agents) < len(self.env.possible_agents):
            live = set(self.env.agents)
            acts = {a: v for a, v in acts.items() if a in live}
        return acts


@dataclass
class EpisodeSummary:
    """What one episode did: for every agent its return and collisions (steps it collided
    in) and distance; for the agents that were driven by ``agents`` also their live
    steps, speed sum, whom they collided with, their last info and how they ended."""

    steps: int = 0
    collisions: dict[str, int] = field(default_factory=dict)
    returns: dict[str, float] = field(default_factory=dict)
    distance_m: dict[str, float] = field(default_factory=dict)
    epsilon: dict[str, float] = field(default_factory=dict)       # a learner's exploration in this episode
    live_steps: dict[str, int] = field(default_factory=dict)
    speed_sum_mps: dict[str, float] = field(default_factory=dict)
    partners: dict[str, set[str]] = field(default_factory=dict)
    last_info: dict[str, dict] = field(default_factory=dict)
    terminated: dict[str, bool] = field(default_factory=dict)
    truncated: dict[str, bool] = field(default_factory=dict)


def run_episode(env: HighwayEnv, agents: Mapping[str, Any] | None = None, seed: int | None = None, *,
                driver: ScriptedDriver | None = None, greedy: bool = False, everyone: bool = True,
                on_step: Callable[[dict, dict, dict, dict, dict], None] | None = None) -> EpisodeSummary:
    """Run one episode to its end: the one loop of the replication, multi-learner training and
    the examples.

    ``agents[a]`` is a learner (``act(obs, greedy)`` and ``learn(...)``, as
    ``learners.TabularLearner``), which learns from each of its steps unless ``greedy``, or a
    callable ``obs -> action``; the scenario's traffic policy drives every other agent
    (``driver``: a ``ScriptedDriver`` of this env for them, kept across episodes).
    ``on_step(obs, rewards, terminations, truncations, infos)`` sees every step. With
    ``everyone`` the summary tallies the return and collisions of every agent, else of ours
    alone (a training loop's choice: it spares a pass over the road each step).
    """
    agents = dict(agents or {})
    learners = {a: x for a, x in agents.items() if hasattr(x, "learn")}
    policies = {a: x for a, x in agents.items() if a not in learners}
    driver = driver or ScriptedDriver(env, set(agents))
    obs, _ = env.reset(seed=seed)
    driver.reset()
    tallied = env.possible_agents if everyone else list(agents)
    s = EpisodeSummary(collisions=dict.fromkeys(tallied, 0), returns=dict.fromkeys(tallied, 0.0),
                       live_steps=dict.fromkeys(agents, 0), speed_sum_mps=dict.fromkeys(agents, 0.0),
                       partners={a: set() for a in agents})
    s.epsilon = {a: 0.0 if greedy else ln.epsilon for a, ln in learners.items()}
    returns, collisions, live_steps, speed_sum, partners = s.returns, s.collisions, s.live_steps, s.speed_sum_mps, \
        s.partners
    last_info, terminated, truncated = s.last_info, s.terminated, s.truncated
    ordered = [a for a in env.possible_agents if a in agents]  # ours, in the env's order (live agents keep it)
    # On-policy order (eq. (12)): a learner picks its first action before the first step,
    # and each next one from what it sees before it learns from the step.
    state = {a: obs[a] for a in learners}
    action = {a: ln.act(obs[a], greedy) for a, ln in learners.items()}
    steps = 0
    while env.agents:
        actions = driver.actions()
        for a in ordered:
            if a in action:
                actions[a] = action[a]
            elif a in policies and not (terminated.get(a) or truncated.get(a)):  # (still on the road)
                actions[a] = policies[a](obs[a])
        obs, rew, term, trunc, info = env.step(actions)
        steps += 1
        if everyone:
            for a, r in rew.items():
                returns[a] += r
                collisions[a] += info[a]["collision"]
        for a in ordered:
            me = info.get(a)
            if me is None:  # (done before this step)
                continue
            if not everyone:
                returns[a] += rew[a]
                collisions[a] += me["collision"]
            live_steps[a] += 1
            speed_sum[a] += me["v"]
            if me["collision"]:
                partners[a].update(me["collided_with"])
            last_info[a], terminated[a], truncated[a] = me, term[a], trunc[a]
            if a in action:
                ln, done = learners[a], term[a]
                next_action = None if done else ln.act(obs[a], greedy)
                if not greedy:
                    ln.learn(state[a], action[a], rew[a], obs[a], next_action, done)
                if done or trunc[a]:
                    del action[a]
                else:
                    state[a], action[a] = obs[a], next_action
        if on_step is not None:
            on_step(obs, rew, term, trunc, info)
    s.steps = steps
    if not greedy:
        for ln in {id(ln): ln for ln in learners.values()}.values():  # a shared table ends its episode once
            ln.end_episode()
    s.distance_m = dict(zip(env.possible_agents, (env.world.x_m - env.start_x_m).tolist()))
    return s
