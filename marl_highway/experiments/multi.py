"""Several learners on the road at once: any vehicle driven by a tabular learner or a policy.

``train(scenario, {"ego_0": "sarsa", "veh_3": "qlearning"}, episodes=...)`` maps agents to
learners (an algorithm name, a ``TabularLearner`` instance, or a callable ``obs -> action``
that acts without learning); every other vehicle follows the scenario's traffic policy.
One learner instance mapped to several agents is parameter sharing: one table, updated
from every agent's experience. Per-agent rows per episode, who collided with whom,
learning curves and resumable checkpoints (NPZ tables plus a JSON manifest) come out.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from .. import __version__, parallel_env
from ..env import HighwayEnv
from ..learners import LEARNERS, OPTION_CLASSES, TabularLearner, make, options_for
from ..learners.options import build, fields_of
from ..runner import ScriptedDriver, run_episode
from ..traces import recorded
from .io import read_csv_rows, write_csv, write_json
from .rows import AGENT_COLUMNS, AgentEpisode
from .train import seed_streams

MANIFEST = "state.json"
RESUMABLE_CHANGES = {"episodes", "checkpoint_every"}  # what a resumed run may set anew


@dataclass
class Roster:
    """Who learns with what. ``tables`` maps a table name to its learner and agents."""

    learners: dict[str, TabularLearner] = field(default_factory=dict)   # agent -> learner
    policies: dict[str, Callable] = field(default_factory=dict)         # agent -> obs -> action
    tables: dict[str, tuple[TabularLearner, list[str]]] = field(default_factory=dict)
    table_of: dict[str, str] = field(default_factory=dict)              # agent -> table name


def parse_learners(pairs: list[str] | None, everyone: str | None, possible_agents: list[str]) -> dict[str, str]:
    """``["ego_0=sarsa", ...]`` and ``--everyone ALG`` as {agent: algorithm}, checked:
    unknown agents and unknown algorithms are errors that list what is allowed."""
    out: dict[str, str] = {}
    if everyone is not None:
        out.update(dict.fromkeys(possible_agents, everyone))
    for pair in pairs or []:
        agent, eq, algorithm = pair.partition("=")
        if not eq or not agent or not algorithm:
            raise ValueError(f"--learner {pair!r}: expected AGENT=ALGORITHM, e.g. ego_0=sarsa")
        out[agent] = algorithm
    if not out:
        out = {a: "sarsa" for a in possible_agents if a.startswith("ego_")}
    _check_names(out, possible_agents)
    return out


def _check_names(mapping: Mapping[str, Any], possible_agents: list[str]) -> None:
    unknown = [a for a in mapping if a not in possible_agents]
    if unknown:
        raise ValueError(f"learner mapped to {unknown[0]!r}, which is no vehicle of this scenario: agents are "
                         f"{possible_agents[0]} .. {possible_agents[-1]} ({len(possible_agents)} vehicles)")
    for agent, what in mapping.items():
        if isinstance(what, str) and what not in LEARNERS:
            raise ValueError(f"learner for {agent!r} = {what!r}: allowed values are {', '.join(LEARNERS)}")
        if not isinstance(what, (str, TabularLearner)) and not callable(what):
            raise ValueError(f"learner for {agent!r} = {what!r}: expected an algorithm name, a TabularLearner "
                             "or a callable obs -> action")


def build_roster(env: HighwayEnv, mapping: Mapping[str, str | TabularLearner | Callable], seed: int,
                 share: bool = False, options: Mapping[str, Any] | None = None) -> Roster:
    """Learners for ``mapping``, seeded from ``seed`` in table order. With ``share``,
    agents given the same algorithm name share one table; ``options``: option values by
    name, each learner taking those it has."""
    _check_names(mapping, env.possible_agents)
    space = env.observation_space(env.possible_agents[0])
    if not isinstance(space, spaces.MultiDiscrete) and not all(_is_policy(w) for w in mapping.values()):
        raise ValueError(f"observation.kind = {env.scenario.observation.kind!r}: tabular learners need the "
                         "discrete 'paper' observation")
    roster = Roster()
    ordered = [a for a in env.possible_agents if a in mapping]
    by_name: dict[str, TabularLearner] = {}
    seeds = iter(np.random.SeedSequence(seed).spawn(len(ordered)))
    for agent in ordered:
        what = mapping[agent]
        if _is_policy(what):
            roster.policies[agent] = what
            continue
        if isinstance(what, str):
            if share and what in by_name:
                learner = by_name[what]
            else:
                learner = make(what, env.n_actions, seed=next(seeds),
                               options=options_for(what, options, strict=False))
                by_name[what] = learner
        else:
            learner = what
            if learner.n_actions != env.n_actions:
                raise ValueError(f"learner for {agent!r} has {learner.n_actions} actions; this scenario's "
                                 f"agents have {env.n_actions}")
        learner.state_size = int(space.shape[0])
        roster.learners[agent] = learner
    users: dict[int, list[str]] = {}  # one list of agents per learner instance
    for agent, learner in roster.learners.items():
        users.setdefault(id(learner), []).append(agent)
    for agents in users.values():
        learner = roster.learners[agents[0]]
        name = agents[0] if len(agents) == 1 else f"shared-{learner.name}-{agents[0]}"
        roster.tables[name] = (learner, agents)
        roster.table_of.update(dict.fromkeys(agents, name))
    return roster


def _is_policy(what: Any) -> bool:
    return not isinstance(what, (str, TabularLearner)) and callable(what)


def episode_seed(traffic_seed: int, episode: int) -> int:
    """The traffic of episode k ("redraw"): a function of the seed and k alone, so a run
    resumed at episode k meets the traffic it would have met."""
    return int(np.random.SeedSequence([traffic_seed, episode]).generate_state(1)[0])


@dataclass(frozen=True)
class MultiRun:
    """A multi-learner run as data (what ``run.json`` and the checkpoint manifest record)."""

    scenario: str = "multi-ego-3"
    overrides: dict[str, Any] = field(default_factory=dict)
    learners: dict[str, str] = field(default_factory=dict)
    share: bool = False
    # Learner options by name (``learners.options``), each learner taking those it has; the
    # rest are the defaults, and the run records every one.
    options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    episodes: int = 200
    traffic: str = "fixed"
    checkpoint_every: int = 50

    def __post_init__(self) -> None:
        if self.traffic not in ("fixed", "redraw"):
            raise ValueError(f"traffic = {self.traffic!r}: allowed values are fixed, redraw")
        if self.episodes < 1:
            raise ValueError(f"episodes = {self.episodes!r}: must be at least 1")
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every = {self.checkpoint_every!r}: must be at least 1")
        known = fields_of(OPTION_CLASSES)
        for name in self.options:
            if name not in known:
                raise ValueError(f"option {name!r}: no learner has it; the options are {', '.join(known)}")
        resolved: dict[str, Any] = {}
        for cls in OPTION_CLASSES:  # each value checked by the options of a learner that has it
            resolved.update(build(cls, dict(self.options), strict=False).to_json())
        object.__setattr__(self, "options", resolved)  # (plain data: what run.json records)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


class Trainer:
    """Runs episodes of a ``MultiRun``; ``out`` (optional) receives rows, plots and checkpoints."""

    def __init__(self, run: MultiRun, out: str | Path | None = None,
                 mapping: Mapping[str, Any] | None = None, overwrite: bool = False):
        self.out = None if out is None else Path(out)
        self.overwrite, self._resumed = overwrite, False
        self.env = parallel_env(run.scenario, **run.overrides)
        mapping = dict(mapping or run.learners) or parse_learners(None, None, self.env.possible_agents)
        self.roster = build_roster(self.env, mapping, run.seed, run.share, run.options)
        names = {a: (w if isinstance(w, str) else w.name if isinstance(w, TabularLearner) else "policy")
                 for a, w in mapping.items()}
        self.run = replace(run, learners=names)
        self.driver = ScriptedDriver(self.env, set(mapping))
        _, self.traffic_seed = seed_streams(run.seed)
        self.rows: list[tuple] = []
        self.done = 0  # episodes finished
        self.last_trace = None  # the last episode, recorded (with ``out``)

    # -- checkpoints -------------------------------------------------------------------
    def _manifest(self) -> dict[str, Any]:
        space = self.env.observation_space(self.env.possible_agents[0])
        return {"package_version": __version__, "run": self.run.to_json(), "episodes_done": self.done,
                "scenario": self.env.scenario.to_dict(), "n_actions": self.env.n_actions,
                "observation_nvec": np.asarray(space.nvec).tolist() if hasattr(space, "nvec") else None,
                "observation_space": repr(space),
                "tables": {name: {"algorithm": ln.name, "agents": agents}
                           for name, (ln, agents) in self.roster.tables.items()}}

    def save_checkpoint(self) -> Path:
        """Every table as NPZ under a name with the episode count, the rows, then the
        manifest naming those files, then the older tables go: a run killed at any point
        resumes from the last manifest, whose files are all still there."""
        folder = self.out / "checkpoints"
        folder.mkdir(parents=True, exist_ok=True)
        files = {name: f"{name}-{self.done:06d}.npz" for name in self.roster.tables}
        for name, (learner, _) in self.roster.tables.items():
            learner.save(folder / files[name])
        write_csv(self.out / "agents.csv", AGENT_COLUMNS, self.rows)
        write_json(folder / MANIFEST, {**self._manifest(), "files": files})
        for old in folder.glob("*.npz"):
            if old.name not in files.values():
                old.unlink()
        for stale in folder.glob(".*.tmp"):  # what a write killed half-way left behind
            stale.unlink(missing_ok=True)
        return folder

    def resume(self) -> None:
        """Continue from ``out/checkpoints``: the same run, as if never interrupted."""
        path = self.out / "checkpoints" / MANIFEST
        try:
            saved = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ValueError(f"{path}: no checkpoint to resume from (run without --resume first)") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: not a marl-highway checkpoint manifest ({err})") from None
        saved = saved if isinstance(saved, dict) else {}
        done, files = saved.get("episodes_done"), saved.get("files")
        if isinstance(files, dict) and any(not isinstance(f, str) or Path(f).name != f or f in ("", ".", "..")
                                           for f in files.values()):
            raise ValueError(f"{path}: its files must be plain names inside {path.parent}, not {_short(files)}")
        if not (isinstance(done, int) and not isinstance(done, bool) and done >= 0 and isinstance(files, dict)):
            raise ValueError(f"{path}: not a marl-highway checkpoint manifest (expected a mapping with "
                             "episodes_done >= 0 and the files of the tables)")
        mine = self._manifest()
        for key, what in (("observation_nvec", "observation space"), ("observation_space", "observation space"),
                          ("n_actions", "action space"),
                          ("tables", "learners (agents and algorithms)"), ("scenario", "scenario")):
            if key == "observation_space" and key not in saved:
                continue  # (a manifest of an older version: its nvec said it)
            if saved.get(key) != mine[key]:
                raise ValueError(f"{path}: the checkpoint was made with other {what}: saved "
                                 f"{_short(saved.get(key))}, now {_short(mine[key])}")
        # The run's own settings too (a resumed run may only go on for more episodes, or
        # checkpoint at another interval): else its rows would mix two runs.
        saved_run = saved.get("run") if isinstance(saved.get("run"), dict) else {}
        for key, now in mine["run"].items():
            if key not in RESUMABLE_CHANGES and saved_run.get(key) != now:
                raise ValueError(f"{path}: the checkpoint was made with {key} = {_short(saved_run.get(key))}, "
                                 f"now {_short(now)}; resume with the same settings, or start afresh elsewhere")
        self._resumed = True
        self.done = done
        try:
            for name, (learner, _) in self.roster.tables.items():
                learner.load(path.parent / str(files[name]))
            rows = read_csv_rows(self.out / "agents.csv")
        except (KeyError, FileNotFoundError) as err:
            raise ValueError(f"{path}: the checkpoint is incomplete ({err} is missing)") from None
        if len(rows) < self._rows_for(self.done):
            raise ValueError(f"{self.out / 'agents.csv'}: holds {len(rows)} rows, the checkpoint needs "
                             f"{self._rows_for(self.done)}")
        self.rows = []
        for line, r in enumerate(rows[: self._rows_for(self.done)], start=2):  # (line 1: the header)
            try:
                if len(r) != len(AGENT_COLUMNS):
                    raise ValueError(f"{len(r)} fields, expected {len(AGENT_COLUMNS)}")
                self.rows.append(AgentEpisode(*_typed(r)))
            except ValueError as err:
                raise ValueError(f"{self.out / 'agents.csv'}, line {line}: not a row this run wrote ({err})") from None

    def _rows_for(self, episodes: int) -> int:
        return episodes * len(self.roster.learners)

    # -- training ----------------------------------------------------------------------
    def train(self, progress: bool = False) -> list[tuple]:
        from tqdm import tqdm

        if (self.out is not None and not self._resumed and not self.overwrite
                and (self.out / "checkpoints" / MANIFEST).exists()):
            raise ValueError(f"--out {str(self.out)!r} holds a checkpoint of an earlier run: --resume it, "
                             "--force to start afresh over it, or choose another --out")
        t0 = time.perf_counter()
        bar = tqdm(total=self.run.episodes, initial=self.done, desc="episodes", disable=not progress, leave=False)
        while self.done < self.run.episodes:
            self.rows.extend(self.episode(self.done))
            self.done += 1
            bar.update(1)
            if self.out is not None and (self.done % self.run.checkpoint_every == 0 or self.done == self.run.episodes):
                self.save_checkpoint()
        bar.close()
        if self.out is not None:
            self.write_outputs(time.perf_counter() - t0)
        return self.rows

    def episode(self, k: int) -> list[AgentEpisode]:
        """Episode ``k`` (0-based) of every learner (``runner.run_episode``), as its rows."""
        # The last episode of a run that writes its outputs is recorded for its replay.
        last = self.out is not None and k == self.run.episodes - 1
        env, roster = (recorded(self.env) if last else self.env), self.roster
        seed = self.traffic_seed if self.run.traffic == "fixed" else episode_seed(self.traffic_seed, k)
        s = run_episode(env, {**roster.learners, **roster.policies}, seed, driver=self.driver, everyone=False)
        finish, dt = env.scenario.road.finish_m, env.scenario.dt_s
        rows = []
        for a, learner in roster.learners.items():
            me, steps, hit = s.last_info[a], s.live_steps[a], s.collisions[a] > 0
            rows.append(AgentEpisode(
                seed=self.run.seed, episode=k + 1, agent=a, learner=roster.table_of[a], algorithm=learner.name,
                collision=int(hit), collided_with=";".join(sorted(s.partners[a])),
                reached=int(me["x"] >= finish and not hit),
                distance_m=float(me["x"] - env.start_x_m[env.agent_index[a]]),
                travel_time_s=steps * dt, steps=steps, return_=s.returns[a], epsilon=s.epsilon[a],
                mean_speed_mps=s.speed_sum_mps[a] / steps))
        if last:
            self.last_trace = env.trace
        return rows

    def write_outputs(self, wall_s: float) -> None:
        from ..plots.agents import learning_curves

        from ..traces import write_html

        # agents.csv is up to date: the last episode wrote a checkpoint.
        files = ["agents.csv", "learning_curves.png", "checkpoints/"]
        if self.last_trace is not None:  # (a resumed run that had nothing left to train has none)
            self.last_trace.save(self.out / "replay")
            write_html(self.last_trace, self.out / "replay.html")
            files += ["replay.html", "replay.npz", "replay.json"]
        meta = {**self._manifest(), "wall_s": round(wall_s, 2), "files": files}
        write_json(self.out / "run.json", meta)
        learning_curves(self.rows, AGENT_COLUMNS, self.out / "learning_curves.png")


def train(scenario: str = "multi-ego-3", learners: Mapping[str, Any] | None = None, *, episodes: int = 200,
          seed: int = 0, share: bool = False, options: Mapping[str, Any] | None = None, traffic: str = "fixed",
          out: str | Path | None = None, resume: bool = False, checkpoint_every: int = 50, progress: bool = False,
          overwrite: bool = False, **overrides: Any) -> Trainer:
    """Train the mapped learners together; returns the ``Trainer`` (its ``rows``, ``roster``).

    ``learners`` maps agent -> algorithm name | TabularLearner | callable; by default every
    ego learns Sarsa. With ``out``, rows, plots and checkpoints are written there and
    ``resume=True`` continues from its last checkpoint; a checkpoint there is otherwise
    refused, unless ``overwrite``.
    """
    run = MultiRun(scenario=scenario, overrides=overrides, share=share, options=dict(options or {}), seed=seed,
                   episodes=episodes, traffic=traffic, checkpoint_every=checkpoint_every)
    trainer = Trainer(run, out, learners, overwrite=overwrite)
    if resume:
        if out is None:
            raise ValueError("resume = True needs out, the folder holding the checkpoint")
        trainer.resume()
    trainer.train(progress=progress)
    return trainer


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, default=str)
    return text if len(text) <= 120 else text[:117] + "..."


def _typed(row: list[str]) -> list[Any]:
    """A row of ``agents.csv`` read back with the types it was written with."""
    out: list[Any] = []
    for col, v in zip(AGENT_COLUMNS, row):
        if col in ("seed", "episode", "collision", "reached", "steps"):
            out.append(int(v))
        elif col in ("distance_m", "travel_time_s", "return", "epsilon", "mean_speed_mps"):
            out.append(float(v))
        else:
            out.append(v)
    return out
