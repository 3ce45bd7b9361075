"""The highway as a PettingZoo ParallelEnv (at import, its env card becomes this docstring: the end of the file)."""

from __future__ import annotations

import copy
import math
import os
from functools import partial
from types import MappingProxyType
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

import comms
import scenarios
from comms.flight import ROOM_LOW
from scenarios import Scenario

from . import cards
from . import render as rendering
from .observations import observation_factory
from .world.fcd import fcd_start
from .engine.batch import (BAD_NONE, COMMS_FAILED, EQUIPMENT, GROW, Clock, Flag, LiveFloat, LiveInt, Out, Role,
                           compiled_for, step_live, workspace)
from .engine.fields import Comms
from .engine.fields import HighwayParam as P
from .engine.highway import scenario_params
from .world import OFF_ROAD, World
from .world.collisions import collision_partners


PATHS = {Comms.TRUTH: "truth", Comms.DIRECT: "direct", Comms.BEACONS: "beacons", Comms.OUTSIDE: "network"}
STREAMS = 0x5354  # the spawn-key branch of the per-episode streams ("ST")


class HighwayEnv(ParallelEnv):
    """The highway as a PettingZoo ``ParallelEnv``; see the module docstring (env card)."""

    metadata = {"name": "marl_highway_v0", "render_modes": ["human", "rgb_array"],
                "is_parallelizable": True, "render_fps": 4}

    def __init__(self, scenario: str | Scenario = "paper-n5", render_mode: str | None = None,
                 action_masks: bool = False, **overrides: Any):
        if not isinstance(action_masks, bool):
            raise ValueError(f"action_masks = {action_masks!r}: expected True or False")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: allowed values are "
                             f"{', '.join(self.metadata['render_modes'])} or None")
        if "max_cycles" in overrides:  # PettingZoo's name for the episode's length in steps
            overrides["episode.max_steps"] = overrides.pop("max_cycles")
        if "config" in overrides:  # highway-env's habit: one nested dict of scenario fields
            config = overrides.pop("config")
            if not isinstance(config, dict):
                raise ValueError(f"config = {config!r}: expected a dict of sections, e.g. "
                                 "{'traffic': {'n_per_lane': 10}}")
            overrides = {**config, **overrides}
        self.scenario = scenarios.load(scenario, **overrides)
        _check_memory(self.scenario)
        if self.scenario.traffic.policy == "fcd":  # the file read and checked before anything runs
            fcd_start(self.scenario)
        self.render_mode = render_mode
        sc = self.scenario
        self.possible_agents = self.agent_names(sc)
        self.agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.observation_kind = observation_factory(sc)
        # Spaces built once; each agent gets its own objects so seeding one samples independently.
        self.observation_spaces = {a: copy.deepcopy(self.observation_kind.space) for a in self.possible_agents}
        self.n_actions = 3 * sc.road.lanes  # Table I: three actions per lane
        self.action_spaces = {a: spaces.Discrete(self.n_actions) for a in self.possible_agents}
        self.action_meanings = cards.action_meanings(sc)
        # Every action is legal in every state (a lane action moves one lane a step towards the
        # named lane; speeds clip at their limits): one read-only mask, shared by all infos.
        self._action_mask = np.ones(self.n_actions, dtype=np.int8)
        self._action_mask.flags.writeable = False
        self._masks_in_infos = action_masks  # off by default: a mask that is all ones tells nothing
        self.keep_attempts = False  # networks from the next reset keep every step's attempted links
        self._state_space: spaces.Box | None = None
        self._params = scenario_params(sc)  # (the comms stage set by each reset: it depends on the network)
        self._mode = Comms.OUTSIDE
        self._one: dict[str, np.ndarray] = {}  # the step's arrays of a batch of one highway (made at reset)
        self._kernel, self._args, self._bound_to = None, None, None
        self._scratch: tuple = (None,)
        self.world: World | None = None  # (made by the first reset, or by asking the step's constants before it)
        self.start_x_m: np.ndarray | None = None  # where each vehicle started this episode: set by reset
        self.network: comms.Network | None = None
        self.agents: list[str] = []
        self.np_random, _ = seeding.np_random(None)
        self._episodes_seeded = 0  # episodes since np_random was last seeded
        self._network_stream = self.traffic_stream = None
        self.equipped = np.ones(len(self.possible_agents), dtype=bool)  # who has V2X this episode
        self.steps = 0
        self._live = np.zeros(0, dtype=np.int64)
        self._viewer = None

    agent_names = staticmethod(cards.agent_names)

    # Pickled (and deep-copied), the step's compiled entry and its views of the world's and
    # the network's arrays are left behind and made anew for the copies.
    _REBOUND = ("_kernel", "_args", "_bound_to", "_lanes_on_road")

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._REBOUND}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._kernel, self._args, self._bound_to = None, None, None
        if self.world is not None:
            self._bind_step()

    @property
    def config(self) -> MappingProxyType:
        """The scenario as a read-only nested mapping (highway-env's ``env.unwrapped.config``)."""
        return _frozen(self.scenario.to_dict())

    @property
    def state_space(self) -> spaces.Box:
        """The space of ``state()``: x, v and lane of every vehicle (made when first asked:
        a Box this size takes longer to build than the env's other spaces)."""
        if self._state_space is None:
            sc, n = self.scenario, len(self.possible_agents)
            v_cap = sc.v_cap_mps
            x_hi = float(sc.road.length_m) + max(v_cap, 1.0) * sc.dt_s * (sc.episode.max_steps + 1)
            self._state_space = spaces.Box(np.tile(np.array([-x_hi, 0.0, 0.0], np.float32), (n, 1)),
                                           np.tile(np.array([x_hi, v_cap, sc.road.lanes], np.float32), (n, 1)),
                                           dtype=np.float32)
        return self._state_space

    def get_action_meanings(self) -> list[str]:
        """What each action code means (Table I), as Atari-style envs name them."""
        return list(self.action_meanings)

    def action_mask(self, agent: str) -> np.ndarray:
        """The agent's legal actions as int8 (what ``infos[agent]["action_mask"]`` holds): all, always."""
        if agent not in self.action_spaces:
            raise ValueError(f"agent {agent!r}: unknown; the agents are {', '.join(self.possible_agents)}")
        return self._action_mask

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    # -- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options = {options!r}: expected a dict (or None)")
        # A reset that is refused (a bad initial_state) leaves the env as it was: its
        # episode, world and random stream.
        if isinstance(seed, np.integer):  # numpy's integers are the integers they hold
            seed = int(seed)
        before = self.np_random, self.np_random.bit_generator.state, self._episodes_seeded
        world = self._next_world(seed)
        if options and "initial_state" in options:
            try:
                self._place(world, options["initial_state"])
            except ValueError:
                self.np_random, self._episodes_seeded = before[0], before[2]
                self.np_random.bit_generator.state = before[1]
                raise
        self._begin(world)
        self.agents = self.possible_agents[:]
        self._live = np.arange(len(self.agents))
        self.steps = 0
        self.start_x_m = self.world.x_m.copy()
        self._start_one()
        self._communicate()
        obs = self._observe(self._live)
        w, live = self.world, self._live
        infos = self._infos(self.agents, w.x_m[live].tolist(), w.v_mps[live].tolist(), (w.lane[live] + 1).tolist(),
                            [False] * live.size)
        return dict(zip(self.agents, obs)), infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended: call reset() first")
        w, net = self.world, self.network
        agents, live = self.agents, self._live
        n = live.size
        if self._scratch[0] is not agents:  # per-agent-list buffers, kept while nobody leaves
            self._scratch = (agents, np.empty((len(LiveFloat), n)), np.empty((len(LiveInt), n), dtype=np.int64),
                             dict.fromkeys(agents, False), dict.fromkeys(agents, True))
        _, fout, iout, all_false, all_true = self._scratch
        obs_buf = np.empty((n, self.observation_kind.width), dtype=np.int64)  # (handed out: fresh every step)
        if net is not None and net.step_arrays is not self._bound_to:  # (the network replaced some)
            self._bind_step()
        head = (live, self._action_array(actions), fout, iout, obs_buf)
        if self._kernel is None:  # (a first step compiles it: a run that only resets does not)
            self._kernel = compiled_for(step_live, head + self._args)
        while (code := self._kernel(*head, *self._args)) == GROW:  # a table row filled: it grows, the step goes on
            net.table.grow()
            self._bind_step()
        if code > BAD_NONE:  # (nothing was stepped)
            bad = self.possible_agents[code]
            raise ValueError(f"action for {bad!r} = {actions[bad]!r}: allowed values are integers "
                             f"0 .. {self.n_actions - 1} (Table I)")
        w.t_s += w.dt_s
        self.steps += 1
        # Plain Python values for the dicts, read out in one call each.
        rew, x, v = fout.tolist()
        term, hit, lane = iout.tolist()
        anyone_hit = any(hit)
        infos = self._infos(agents, x, v, lane, [c != 0 for c in hit] if anyone_hit else [False] * n)
        if anyone_hit:
            self._name_partners(infos, live[iout[LiveInt.COLLIDED] != 0])
        # The step that ends the episode truncates everyone in it, finishers too: wrappers
        # that test all(truncations), as RLlib's ParallelPettingZooEnv does, see the end.
        over = bool(self._one["ended"][0])
        truncations = (all_true if over else all_false).copy()  # copying is faster than building

        # A finisher's last observation is what it saw on the road; then it leaves, and
        # the others communicate and observe without it.
        if any(term):
            terminated = iout[LiveInt.TERMINATED] != 0
            terminations = dict(zip(agents, terminated.tolist()))
            gone = live[terminated]
            if self._mode == Comms.OUTSIDE:  # (the step left them on the road to the network's path)
                last = self._observe(gone)
                w.remove(gone)
                self._one["flags"][0, Flag.ALIVE, gone] = False
            else:
                last = obs_buf[terminated]
            if net is not None:
                net.forget(gone)
            self.agents = [a for a in agents if not terminations[a]]
            self._live = live[~terminated]
            obs = dict(zip([a for a in agents if terminations[a]], last))
            obs.update(zip(self.agents, self._delivered(code, self._live, obs_buf[~terminated])))
            obs = {a: obs[a] for a in agents}
        else:
            terminations = all_false.copy()
            obs = dict(zip(agents, obs_buf if self._mode == Comms.TRUTH else self._delivered(code, live, obs_buf)))
        if over:
            self.agents, self._live = [], live[:0]
        if self.render_mode == "human":
            self.render()
        return obs, dict(zip(agents, rew)), terminations, truncations, infos

    def _delivered(self, code: int, observers: np.ndarray, seen: np.ndarray) -> np.ndarray:
        """The observations of ``observers`` once the step's delivery is done: what the step
        saw (``seen``), its delivery booked; or, where it left the delivery to the network or
        could not finish it, the network's."""
        mode, net, w = self._mode, self.network, self.world
        if mode == Comms.OUTSIDE:
            self._communicate()
            return self._observe(observers)
        if net is not None:
            links = int(self._one["clock"][0, _LINKS])
            if code == COMMS_FAILED or links == ROOM_LOW:  # (its Status: a row or the queue filled)
                net.finish_step(links, w.t_s, w.x_m, w.v_mps, w.lane, w.a_mps2, self._on_road())
                if code == COMMS_FAILED:
                    return self._observe(observers)
            elif mode == Comms.DIRECT:
                net.record_direct(links, w.x_m, self._lanes_on_road)
            # (A beacon step has nothing to book: the queue keeps its counts and landed links.)
        return seen

    def _next_world(self, seed: int | None) -> World:
        """The next episode's world: from the stream ``seed`` starts (as the first episode's
        does, seeded or not), else on from the last episode's."""
        if seed is not None or self.world is None:
            self.np_random, _ = seeding.np_random(seed)
            self._episodes_seeded = 0
        return World.from_scenario(self.scenario, self.np_random)

    def _begin(self, world: World) -> None:
        """An episode on ``world``: its streams, who has V2X, its network and what the
        compiled step does with it (``comms_stage``); nothing delivered nor observed yet."""
        self.world = world
        # Two independent streams per episode, whether or not there is a network, so that
        # traffic meets the same draws under every channel: the network's, and the
        # scripted traffic's (``traffic_stream``, for ``policy.reset``). Each is a
        # function that makes its Generator, called only if something draws.
        seq, k = self.np_random.bit_generator.seed_seq, 2 * self._episodes_seeded
        self._network_stream, self.traffic_stream = partial(_stream, seq, k), partial(_stream, seq, k + 1)
        self.equipped = self._draw_equipped(partial(_stream, seq, k, EQUIPMENT))
        self._episodes_seeded += 1
        self.network = self._make_network()
        self._params[P.COMMS] = self._mode = self._step_mode()

    def _start_one(self) -> None:
        """The step's arrays as a batch of one highway (``engine.batch.step_batch``): the
        world's and the network's, viewed with a leading axis, and the env's own, made once
        for the road's size; its episode started."""
        n, one = self.world.n, self._one
        if one.get("n") != n:
            sc, width = self.scenario, self.observation_kind.width
            roles = np.zeros((len(Role), n), dtype=bool)
            roles[Role.OBSERVER] = True
            one.update(n=n, flags=np.zeros((1, len(Flag), n), bool), out=np.zeros((1, len(Out), n)),
                       clock=np.zeros((1, len(Clock)), np.int64), stages=np.zeros(1, np.int64),
                       ended=np.zeros(1, bool), t_s=np.zeros(1),
                       windows_f=np.zeros((1, comms.window.FLOAT_ROWS, n + 1)),
                       windows_i=np.zeros((1, comms.window.INT_ROWS, n + 1), np.int64),
                       actions=np.zeros((1, n), np.int64), obs=np.zeros((1, n, width), np.int64), roles=roles,
                       work=workspace(sc.road.lanes, sc.traffic.n_per_lane, n, width),
                       no_comms=(np.zeros((n, 1, comms.table.WIDTH)), np.zeros(n, np.int64), np.zeros(n, np.int64),
                                 np.zeros(n, bool), np.zeros((0, comms.flight.N_FIELDS)), np.zeros(0, np.int64),
                                 np.zeros(0)))
        one["flags"][:], one["clock"][:], one["ended"][:], one["t_s"][:] = False, 0, False, 0.0
        one["flags"][0, Flag.ALIVE] = True
        one["no_comms"][3][:] = False  # (with no network, the step marks who left)
        self._bind_step()

    def _bind_step(self) -> None:
        """The step's arguments: the world's arrays and the network's as they are now (whose
        rows are copied: ``windowed`` None)."""
        w, one = self.world, self._one
        # Who is on the road, for the network to work out its links from if asked: of this
        # world's lanes, and not a method of the env's, which the network would keep the env by.
        self._lanes_on_road = partial(np.not_equal, w.lane, OFF_ROAD)
        arrays = one["no_comms"] if self.network is None else self.network.step_arrays
        data, count, cursor, gone, flight, queue, uniforms = (a[None] for a in arrays)
        self._args = (w.f[None], w.i[None], w.sorted[None], data, one["windows_f"], one["windows_i"], flight, queue,
                      uniforms, count, cursor, gone, one["flags"], one["out"], one["clock"], one["stages"],
                      one["ended"], one["t_s"], one["roles"], self._params, None, *_NO_RESETS, one["actions"], False,
                      -1, one["obs"], _NO_FINAL_OBS, *one["work"], 0, 1)
        self._bound_to = arrays

    # -- helpers ---------------------------------------------------------------------------
    def _action_array(self, actions: dict[str, Any]) -> np.ndarray:
        """The live agents' actions as int64, in order; their range is checked in the kernel."""
        agents = self.agents
        try:
            values = [actions[a] for a in agents]
        except KeyError as err:
            raise ValueError(f"missing action for live agent {err.args[0]!r}") from None
        if len(actions) != len(agents):
            live = set(agents)
            for a in actions:
                if a not in live:
                    state = "finished" if a in self.agent_index else "unknown"
                    raise ValueError(f"action given for {state} agent {a!r}; live agents: "
                                     f"{len(agents)} (e.g. {agents[:3]})")
        arr = np.array(values)
        if arr.dtype != np.int64 or arr.ndim != 1:
            for a, v in zip(agents, values):
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < self.n_actions:
                    raise ValueError(f"action for {a!r} = {v!r}: allowed values are integers "
                                     f"0 .. {self.n_actions - 1} (Table I)")
            arr = arr.astype(np.int64)
        return arr

    def _observe(self, observers: np.ndarray) -> np.ndarray:
        if self.network is None:
            return self.observation_kind.observe_truth(self.world, observers)
        c = self.scenario.comms
        return self.observation_kind.observe_table(self.world, observers, self.network.table, self.world.t_s,
                                                    c.sensor_range_m, c.dead_reckoning)

    # -- communication ---------------------------------------------------------------------
    def _draw_equipped(self, stream) -> np.ndarray:
        """Who has V2X this episode: each vehicle with probability ``comms.penetration`` (from a
        stream of its own, so the rest of the episode draws the same), egos always unless
        ``comms.egos_equipped`` is false; everyone at penetration 1 (nothing drawn)."""
        c, n = self.scenario.comms, len(self.possible_agents)
        if c.penetration >= 1.0:
            return np.ones(n, dtype=bool)
        equipped = stream().random(n) < c.penetration
        if c.egos_equipped:
            equipped[:self.scenario.ego.count] = True
        return equipped

    def _make_network(self) -> comms.Network | None:
        c = self.scenario.comms
        if c.model == "ground_truth":
            return None
        channel = c.make_channel()
        load = comms.ChannelLoad(comms.load.airtime_s(c.packet_bytes, c.data_rate_mbps, c.phy_overhead_us),
                                 sense_range_m=c.sense_range_m, interference=c.interference,
                                 dcc=c.dcc == "reactive") if c.channel_load else None
        return comms.Network(self.world.n, channel, self.scenario.dt_s, self._network_stream,
                             latency_s=c.latency_s, jitter_s=c.jitter_s, beacon_hz=c.beacon_hz,
                             max_age_s=c.max_age_s, track_metrics=c.metrics, equipped=self.equipped,
                             aoi_range_m=self.scenario.observation.x_max_m,  # AoI of whom observations may use
                             load=load, keep_attempts=self.keep_attempts,
                             cpm_range_m=c.sensor_range_m if c.cpm else 0.0)

    def _step_mode(self) -> Comms:
        """What the step's compiled call does besides scoring: paper observations of the
        truth, or of tables it fills itself, from a direct channel or through the air.
        Large roads deliver through the network's own (multi-threaded) call instead."""
        if not self.observation_kind.in_step:
            return Comms.OUTSIDE
        if self.network is None:
            return Comms.TRUTH
        net, small = self.network, self.world.n < comms.window.PARALLEL_MIN_VEHICLES
        if net.every_step_beacons and small:
            p = self._params
            _, p[P.RECEIVE], p[P.DRAWS], p[P.LATENCY_S] = net.beacon_constants
            return Comms.BEACONS
        return Comms.DIRECT if net.every_step_direct and small else Comms.OUTSIDE

    @property
    def comms_stage(self) -> Comms:
        """What the step's compiled call does after scoring, as the first ``reset`` chose.
        Asked before any reset: as an unseeded first reset would choose, without the
        delivery and observations that follow it (which users of these constants alone, the
        batch and the training runs, would compile for nothing); ``step`` still wants a reset."""
        if self.world is None:
            self._begin(self._next_world(None))
        return self._mode

    @property
    def step_params(self) -> np.ndarray:
        """The compiled step's constants (``engine.fields.HighwayParam``) as the first
        ``reset`` set them: a copy."""
        self.comms_stage
        return self._params.copy()

    @property
    def comms_path(self) -> str:
        """How this scenario's steps deliver and observe, as the first ``reset`` chose:
        ``truth`` (no network), ``direct`` or ``beacons`` (inside the step's compiled call), or
        ``network`` (the network's own call)."""
        return PATHS[self.comms_stage]

    def _on_road(self) -> np.ndarray:
        return self.world.lane != OFF_ROAD

    def _communicate(self) -> None:
        if self.network is not None:
            w = self.world
            self.network.step(w.t_s, w.x_m, w.v_mps, w.lane, w.a_mps2, w.lane != OFF_ROAD)

    def neighbour_table(self, agent: str) -> dict[str, dict[str, Any]]:
        """What ``agent`` has heard: vehicle -> x [m], v [m/s], lane, a [m/s^2], t_sent [s] (when
        sent, or sensed), age [s] and source (whom it was heard from: the vehicle itself, or
        with ``comms.cpm`` one whose sensors saw it)."""
        if self.start_x_m is None:
            raise RuntimeError("neighbour_table() called before reset(): there are no tables yet")
        if self.network is None:
            raise RuntimeError("this scenario has comms.model = 'ground_truth': there are no neighbour tables")
        now = self.world.t_s
        names = self.possible_agents
        return {names[s]: {**e, "age": now - e["t_sent"], "source": names[e["source"]]}
                for s, e in self.network.table.entries(self.agent_index[agent]).items()}

    def comm_graph(self):
        """``networkx.DiGraph`` of the messages delivered in the last step (distance [m], latency [s])."""
        if self.network is None:
            raise RuntimeError("this scenario has comms.model = 'ground_truth': there is no network")
        return comms.delivered_graph(self.network.last_links, self.possible_agents)

    def comm_stats(self) -> dict[str, float]:
        """Counters since reset (sent, delivered, dropped, delivery ratio, the share of vehicles
        with V2X; AoI and position error too with ``comms.metrics = true``; the channel busy
        ratio and the DCC levels with ``comms.channel_load = true``)."""
        if self.network is None:
            return {}
        on, net = self._on_road() & self.equipped, self.network
        cpm = {"cpm_objects": net.cpm_objects} if net.cpm_range_m > 0 else {}
        return {**net.metrics.summary(), "equipped_share": float(self.equipped.mean()), **net.load_summary(on), **cpm}

    def _name_partners(self, infos: dict[str, dict], hit: np.ndarray) -> None:
        """``infos[a]["collided_with"]``: the agents ``a`` collided with in this step (from
        where the step left them: those done have left the road since)."""
        out, names = self._one["out"][0], self.possible_agents
        lane = out[Out.LANE].astype(np.int64)
        for i, partners in zip(hit.tolist(), collision_partners(lane, out[Out.X_BEFORE_M], out[Out.X_M],
                                                                self.world.length_m, hit)):
            infos[names[i]]["collided_with"] = [names[j] for j in partners.tolist()]

    def _infos(self, agents: list[str], x_m: list, v_mps: list, lane: list, collided: list) -> dict[str, dict]:
        """Per-agent x [m], v [m/s], lane (1-based), collision (and the action mask if asked), fresh dicts."""
        infos = {a: {"x": x, "v": v, "lane": ln, "collision": c} for a, x, v, ln, c in zip(agents, x_m, v_mps, lane,
                                                                                         collided)}
        if self._masks_in_infos:
            for info in infos.values():
                info["action_mask"] = self._action_mask
        return infos

    def _place(self, w: World, initial_state: dict[str, dict[str, float]]) -> None:
        """Apply ``reset(options={"initial_state": {agent: {"x", "v", "lane"}}})`` to the new world ``w``."""
        sc = self.scenario
        if not isinstance(initial_state, dict):
            raise ValueError(f"options['initial_state'] = {initial_state!r}: expected "
                             "{agent: {'x': .., 'v': .., 'lane': ..}}")
        for agent, state in initial_state.items():
            if agent not in self.agent_index:
                raise ValueError(f"initial_state: unknown agent {agent!r}")
            i = self.agent_index[agent]
            unknown = set(state) - {"x", "v", "lane"}
            if unknown:
                raise ValueError(f"initial_state[{agent!r}]: unknown keys {sorted(unknown)}; "
                                 "allowed keys are x, v, lane")
            if "x" in state:
                x = float(state["x"])
                if not np.isfinite(x):
                    raise ValueError(f"initial_state[{agent!r}]['x'] = {state['x']!r}: must be finite")
                w.x_m[i] = x
            if "v" in state:
                v = float(state["v"])
                if not 0.0 <= v <= w.v_max_mps[i]:
                    raise ValueError(f"initial_state[{agent!r}]['v'] = {state['v']!r}: allowed range "
                                     f"is [0, {w.v_max_mps[i]}] (its v_max)")
                w.v_mps[i] = v
            if "lane" in state:
                lane = state["lane"]
                if isinstance(lane, bool) or not (isinstance(lane, (int, np.integer)) and 1 <= lane <= sc.road.lanes):
                    raise ValueError(f"initial_state[{agent!r}]['lane'] = {lane!r}: allowed values "
                                     f"are 1 .. {sc.road.lanes}")
                w.lane[i] = lane - 1
        w.sort()
        pairs = w.overlapping_pairs()
        if len(pairs):
            a, b = (self.possible_agents[j] for j in pairs[0])
            raise ValueError(f"initial_state: {a!r} (x = {w.x_m[pairs[0][0]]:g} m) and {b!r} "
                             f"(x = {w.x_m[pairs[0][1]]:g} m) overlap in lane {w.lane[pairs[0][0]] + 1}")

    # -- rendering -------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            return None
        if self.start_x_m is None:
            raise RuntimeError("render() called before reset()")
        w, net = self.world, self.network
        lost = None
        if net is not None and net.last_attempts is not None:  # (kept with keep_attempts: traces' dropped=True)
            s, r, _, ok = net.last_attempts
            lost = (s[~ok], r[~ok])
        frame = rendering.frame(w.x_m, w.v_mps, w.lane, w.is_ego, w.length_m, self.possible_agents, self.scenario,
                                w.t_s, net.last_links if net is not None else None, lost)
        if self.render_mode == "rgb_array":
            return frame
        self._viewer = rendering.show(frame, self._viewer)
        return None

    def close(self) -> None:
        if self._viewer is not None:
            rendering.close(self._viewer)
            self._viewer = None

    def state(self) -> np.ndarray:
        """Global state: x, v and 1-based lane (0 off the road) of every vehicle."""
        w = self.world
        return np.stack([w.x_m, w.v_mps, np.where(w.lane == OFF_ROAD, 0, w.lane + 1)]).astype(np.float32).T


_LINKS = int(Clock.LINKS)  # (a plain int indexes faster)
# What only a batch that resets its episodes reads (placement, egos, seed; final observations).
_NO_RESETS = (np.zeros(10), np.zeros((3, 0)), np.uint64(0))
_NO_FINAL_OBS = np.zeros((1, 0, 0), np.int64)


def _frozen(data):
    """Nested dicts as read-only mappings (a scenario is frozen: its view should be too)."""
    if isinstance(data, dict):
        return MappingProxyType({k: _frozen(v) for k, v in data.items()})
    return data


def neighbour_table_bytes(sc: Scenario) -> int:
    """About what the neighbour tables of a scenario take: a 48-byte record per receiver
    for every sender in range, with the vehicles as dense as they start (spread over
    [spawn_start_m, finish_m], or a platoon of the mean gap)."""
    if sc.comms.model == "ground_truth":
        return 0
    t, n = sc.traffic, sc.n_vehicles
    if t.placement == "spread":
        span_m = sc.road.finish_m - t.spawn_start_m
    else:
        span_m = t.n_per_lane * (t.length_m + t.min_gap_m + t.gap_extra_max_m / 2)
    heard = n - 1 if 2 * sc.comms.range_m >= span_m else min(n - 1, math.ceil(n * 2 * sc.comms.range_m / span_m))
    return n * max(heard, 1) * 6 * 8


def memory_limit_bytes() -> int | None:
    """Half this machine's memory: what one env's tables may take (None: cannot tell here)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError, AttributeError):
        return None


def _check_memory(sc: Scenario) -> None:
    """Refuse, before anything is allocated, a scenario whose tables would not fit in half the memory."""
    limit = memory_limit_bytes()
    if limit is None:
        return
    need = neighbour_table_bytes(sc)
    if need > limit:
        raise ValueError(f"traffic.n_per_lane = {sc.traffic.n_per_lane}: the neighbour tables of {sc.n_vehicles} "
                         f"vehicles within comms.range_m = {sc.comms.range_m:g} of one another would take about "
                         f"{need / 2**30:.1f} GiB, more than half this machine's memory ({limit / 2**30:.1f} GiB); "
                         "use fewer vehicles, a shorter comms.range_m or comms.model = \"ground_truth\"")


def _stream(seq: np.random.SeedSequence, k: int, *branch: int) -> np.random.Generator:
    """Stream k of an env's seed (and a branch of it): a spawn-key branch of its own, apart from
    np_random.spawn's."""
    key = seq.spawn_key + (STREAMS, k, *branch)
    return np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=key, pool_size=seq.pool_size))


__doc__ = cards.module_doc()  # the env card of the default scenario, from its scenario file
