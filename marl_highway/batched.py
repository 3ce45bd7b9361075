"""
# marl_highway_batched_v0: B highways of one scenario as arrays, stepped in one compiled call

| | |
|---|---|
| Agents | ``agents``: the N names of ``HighwayEnv.possible_agents``, in slot order |
| Actions | ``step(actions)``: int (B, N), Table I codes; ignored for scripted and finished agents |
| Observations | int64 (B, N, 4L): the paper's, as ``HighwayEnv`` gives them (``single_observation_space``) |
| Rewards, terminations, truncations | (B, N), as ``HighwayEnv`` defines them; 0 / False for agents not alive |
| Infos | ``x_m``, ``v_mps``, ``lane`` (1-based), ``collision`` (B, N); ``final_obs`` (B, N, 4L), ``_final_obs`` (B,) |
| Autoreset | same step: an ended episode's highway starts the next inside the call; ``final_obs`` keeps its last look |
| Neighbour tables | ``table_row(b, agent)``: one whole, as the env's network would hold it |
| Version | v0: initial release |

Finished agents keep their slot under ``alive`` (B, N); who has V2X in each episode
(``comms.penetration``) is ``equipped`` (B, N). Agents named in ``scripted`` are
driven inside the call by the scenario's random-speed policy (their actions are ignored).
Episode k of highway b is placed from the counter-based stream (seed, b, k), and a lossy
channel's losses in its step t from (seed, b, k, t), so results do not depend on
``threads``. The arrays returned are the batch's own buffers, overwritten by the next call:
copy what you keep.
"""

from __future__ import annotations

import statistics
import time
from collections import deque
from typing import Any

import numpy as np

from comms.flight import N_FIELDS, N_STATE
from comms.table import WIDTH, grown, initial_capacity
from comms.window import BOOL_ROWS, FLOAT_ROWS, INT_ROWS, delivery_views, window_row

from .engine.batch import (BAD_NONE, COMMS_FAILED, GROW, Clock, Flag, Out, Role, Stage, compiled_for, first_bad_action,
                           reset_batch, step_batch, workspace)
from .engine.crew import Crew, Job
from .engine.fields import Comms
from .engine.fields import HighwayParam as P
from .engine.highway import uncovered, windowed_rows
from .engine.load import OtherLoad
from .env import HighwayEnv, memory_limit_bytes
from .world.placement import place_egos, placement_params
from .world.world import World, fixed_rows

MAX_SEED = 2**64 - 1
INT64 = np.dtype(np.int64)  # (the actions' dtype; numpy's dtypes of the native order are singletons)
TUNE_EVERY, TRIAL, SAMPLES = 128, 4, 32  # every 128 steps, 4 of the mode (threads or one) behind; 32 times kept
SELDOM_EVERY = 8192  # a trial that changed nothing comes half as often, down to once in this many steps
PREFER_ONE = 0.9  # the threads go on only while their step takes under 90 % of one thread's
# A region's slices shrink towards its back (``slice_bounds``), down to this many
# highways: a thread that comes late (its core taken) leaves the others its slices, and a
# slice under way is all a step can wait for.
MIN_SLICE = 8


def slice_bounds(num_envs: int, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the slices of a step of ``num_envs`` highways on ``threads`` threads start,
    then the end; and the first slice of each thread's region (an equal share of the
    batch), then the slices' number (``engine.crew.claim``). Within a region each slice
    takes half of what is left of it, and at least ``MIN_SLICE`` highways: its thread claims
    few while much is left, and one that finished its own region takes the least from the
    back, so that neither waits long for the other at the end."""
    bounds, first = [0], [0]
    for r in range(threads):
        end = (r + 1) * num_envs // threads
        while bounds[-1] < end:
            left = end - bounds[-1]
            bounds.append(bounds[-1] + min(left, max(MIN_SLICE, left // 2)))
        first.append(len(bounds) - 1)
    return np.array(bounds, np.int64), np.array(first, np.int64)


class BatchedEnv:
    """See the module docstring (env card)."""

    metadata = {"name": "marl_highway_batched_v0", "autoreset_mode": "SameStep"}

    def __init__(self, scenario: Any = "paper-n5", num_envs: int = 1, scripted: tuple[str, ...] | list[str] = (),
                 observers: tuple[str, ...] | list[str] | None = None, focus: str | None = None, threads: int = 1,
                 **overrides: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: must be an integer >= 1")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads:
            raise ValueError(f"threads = {threads!r}: must be an integer >= 1")
        env = HighwayEnv(scenario, **overrides)  # the scenario, names and spaces, and its comms choice
        why = uncovered(env)
        if why:
            raise ValueError(f"scenario {env.scenario.name!r}: the batched engine does not cover {why}; "
                             "use parallel_env")
        self.scenario, self.agents = env.scenario, list(env.possible_agents)
        self.num_envs, n = int(num_envs), len(self.agents)
        index = {a: i for i, a in enumerate(self.agents)}
        self.roles = np.zeros((len(Role), n), dtype=bool)
        self.roles[Role.SCRIPTED, [self._slot(index, a, "scripted") for a in scripted]] = True
        self.roles[Role.OBSERVER] = True if observers is None else False
        if observers is not None:
            self.roles[Role.OBSERVER, [self._slot(index, a, "observers") for a in observers]] = True
        self.focus = -1 if focus is None else self._slot(index, focus, "focus")
        self.single_observation_space = env.observation_space(self.agents[0])
        self.single_action_space = env.action_space(self.agents[0])
        self.n_actions = env.n_actions
        self._p = env.step_params
        self._p[P.NETWORK_QUEUE], self._p[P.AUTORESET] = False, True  # the batch's own queue, and it resets
        if env.comms_path == "network":  # a large road the env delivers with threads: here straight, highway by highway
            self._p[P.COMMS] = Comms.DIRECT
        # Straight into the tables, their rows are windowed (``table_row`` reads one whole);
        # any other way, None compiles the windowed rows' code out of the kernels.
        self._windowed = windowed_rows(self._p)
        self._placement = placement_params(self.scenario)
        self._egos = np.stack(place_egos(self.scenario)).astype(np.float64)
        self._state = self._allocate(env)
        self._threads = int(min(threads, self.num_envs))
        # The calling thread is one of the crew: it claims slices as the others do.
        self._crew = Crew(self._threads - 1, *slice_bounds(self.num_envs, self._threads)) if self._threads > 1 else None
        # The last step times on one thread and on the crew (see _step).
        self._times, self._k, self._last = (deque(maxlen=SAMPLES), deque(maxlen=SAMPLES)), 0, None
        self._every, self._ahead = TUNE_EVERY, None  # steps between trials; whether the threads led, once timed
        # Whether the other processes leave no second core free (None: not known yet; see _step).
        load = OtherLoad() if self._crew is not None else None
        self._load = load if load is not None and load.known else None  # (None: the timing decides alone)
        self._crowded = None if self._load is not None else False
        self._act = np.zeros((self.num_envs, n), np.int64)
        self._shape, self._one_thread = self._act.shape, None  # (``step``'s fast path: see _bound)
        st = self._state
        out, flags = st["out"], st["flags"]
        self._obs, self._reward = st["obs"], out[:, Out.REWARD]
        self._terminated, self._truncated = flags[:, Flag.TERMINATED], flags[:, Flag.TRUNCATED]
        self._info = {"x_m": out[:, Out.X_M], "v_mps": out[:, Out.V_MPS], "lane": out[:, Out.LANE],
                      "collision": flags[:, Flag.COLLIDED], "final_obs": st["final_obs"],
                      "_final_obs": st["ended"]}
        # What every step returns: the same buffers each time.
        self._returned = self._obs, self._reward, self._terminated, self._truncated, self._info
        self.seed: int | None = None

    @staticmethod
    def _slot(index: dict[str, int], agent: str, field: str) -> int:
        if agent not in index:
            names = list(index)
            raise ValueError(f"{field}: unknown agent {agent!r}; agents are {names[0]} .. {names[-1]}")
        return index[agent]

    def _allocate(self, env: HighwayEnv) -> dict[str, np.ndarray]:
        """Every highway's arrays, (B, ...) each; refused, before anything is allocated, if
        they would take more than half this machine's memory."""
        b, n, w = self.num_envs, len(self.agents), env.observation_kind.width
        one = World(self.scenario, np.zeros(n), np.zeros(n), np.zeros(n, np.int64), *fixed_rows(self.scenario)[3:])
        comms = self._p[P.COMMS]
        links = n * (n - 1) if comms == Comms.BEACONS else 0  # (at most, a step)
        # A row holds one entry per sender: through the air never more than n (the queue lands
        # into rows that cannot grow); straight into the tables rows grow as the env's do.
        capacity = {Comms.TRUTH: 1, Comms.BEACONS: n}.get(comms, initial_capacity(n))
        # A message is in the air for ceil(latency / dt) steps: room for as many steps' links, and one more.
        in_air_steps = int(np.ceil(self._p[P.LATENCY_S] / self._p[P.DT_S] - 1e-9)) + 2
        layout = {"f": (one.f.shape, float), "ints": (one.i.shape, np.int64), "sorted": (one.sorted.shape, float),
                  "data": ((n, capacity, WIDTH), float),
                  "windows_f": ((FLOAT_ROWS, n + 1), float), "windows_i": ((INT_ROWS, n + 1), np.int64),
                  "flight": ((links * in_air_steps, N_FIELDS), float),
                  "queue": ((N_STATE + 3 * n if links else 0,), np.int64), "uniforms": ((links,), float),
                  "count": ((n,), np.int64), "cursor": ((n,), np.int64), "gone": ((n,), bool),
                  "flags": ((len(Flag), n), bool), "out": ((len(Out), n), float),
                  "clock": ((len(Clock),), np.int64), "stage": ((), np.int64), "ended": ((), bool),
                  "t_s": ((), float),
                  "obs": ((n, w), np.int64), "final_obs": ((n, w), np.int64)}
        need = b * sum(int(np.prod(shape)) * np.dtype(dtype).itemsize for shape, dtype in layout.values())
        limit = memory_limit_bytes()
        if limit is not None and need > limit:
            raise ValueError(f"num_envs = {b}: the batch's arrays would take about {need / 2**30:.1f} GiB, more "
                             f"than half this machine's memory ({limit / 2**30:.1f} GiB); use fewer highways")
        state = {k: np.zeros((b, *shape), dtype) for k, (shape, dtype) in layout.items()}
        state["f"][:], state["ints"][:], state["sorted"][:] = one.f, one.i, one.sorted
        return state

    # -- the batch -----------------------------------------------------------------------
    @property
    def alive(self) -> np.ndarray:
        """(B, N): who is still on the road in each highway's episode."""
        return self._state["flags"][:, Flag.ALIVE]

    @property
    def equipped(self) -> np.ndarray:
        """(B, N): who has V2X in each highway's episode (``comms.penetration``)."""
        return self._state["flags"][:, Flag.EQUIPPED]

    @property
    def episodes(self) -> np.ndarray:
        """(B,): each highway's episode number since the last seeded reset."""
        return self._state["clock"][:, Clock.EPISODE]

    def table_row(self, env: int, agent: str) -> np.ndarray:
        """Agent ``agent``'s neighbour table in highway ``env``, as records (``comms.table.Record``
        without the source: sender slot, x, v, 0-based lane, a, t_sent), in the order the
        env's network would hold them: the entries of senders it no longer hears, then those
        it heard at the last delivery. Empty for an agent that does not observe (its table
        is not kept)."""
        if isinstance(env, bool) or not isinstance(env, (int, np.integer)) or not 0 <= env < self.num_envs:
            raise ValueError(f"env = {env!r}: must be an integer 0 .. {self.num_envs - 1}")
        r = self._slot({a: i for i, a in enumerate(self.agents)}, agent, "agent")
        s, n = self._state, len(self.agents)
        data, count = s["data"][env], s["count"][env]
        if not self.roles[Role.OBSERVER, r]:
            return data[r, :0].copy()
        if not self._windowed:
            return data[r, :count[r]].copy()
        window = delivery_views(s["windows_f"][env], s["windows_i"][env], np.zeros((BOOL_ROWS, n + 1), bool), n)
        return window_row(data, count, window, r)

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start episode 0 of every highway from ``seed`` (None: a fresh random seed)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"seed = {seed!r}: must be an integer in 0 .. 2^64 - 1, or None")
        self.seed = int(seed)
        self._state["stage"][:] = Stage.TO_STEP
        self._args = [self._bind() for _ in range(self._threads)]  # (a workspace for each thread)
        self._bound()
        self._kernel = compiled_for(step_batch, self._whole_step)
        self._reset_kernel = compiled_for(reset_batch, self._whole_reset)
        self._check(self._run(Job.RESET))
        return self._obs, self._info

    def step(self, actions):
        # The common case, in the fewest Python steps (they were a quarter of a step at B = 1):
        # on one thread, an array the kernel can read as it is (int64, C-contiguous, aligned),
        # not even copied (a copy took a tenth of a step at B = 1).
        as_is = (type(actions) is np.ndarray and actions.dtype is INT64 and actions.shape == self._shape
                 and actions.flags.carray)
        call = self._one_thread  # (None before the first reset, and with a crew)
        if as_is and call is not None:
            call[self._actions_at] = actions
            if (code := self._kernel(*call)) == BAD_NONE:
                return self._returned
            if code == GROW:  # (the step goes on where it stopped, once the tables grew)
                self._grow_tables()
                code = self._whole_batch(actions)
        else:
            actions, code = self._step_any(actions, as_is)
        if code != BAD_NONE:  # (nothing stepped)
            self._check(code)
            b, k = divmod(code, len(self.agents))
            raise ValueError(f"actions[{b}, {k}] (agent {self.agents[k]!r}) = {int(actions[b, k])}: allowed values "
                             f"are integers 0 .. {self.n_actions - 1} (Table I)")
        return self._returned

    def _step_any(self, actions, as_is: bool) -> tuple[np.ndarray, int]:
        """``step`` of actions of any layout (``as_is``: ones the kernel reads as they are),
        or on a crew: the actions as stepped (the batch's own array, where they had to be
        copied), and the step's code."""
        if self.seed is None:
            raise RuntimeError("step() called before reset()")
        if not as_is:
            self._act[...] = self._actions(actions)
            actions = self._act
        return actions, (self._whole_batch(actions) if self._crew is None else self._step(actions))

    def _actions(self, actions) -> np.ndarray:
        arr = np.asarray(actions)
        if arr.shape != self._act.shape:
            raise ValueError(f"actions: shape {arr.shape}; this batch takes (num_envs, agents) = {self._act.shape}")
        if arr.dtype.kind not in "iu":
            raise ValueError(f"actions: dtype {arr.dtype}; expected integers 0 .. {self.n_actions - 1} (Table I)")
        return arr

    @staticmethod
    def _check(code: int) -> int:
        if code == COMMS_FAILED:  # (the buffers are sized so that this cannot happen)
            raise RuntimeError("batched_env: a delivery found no room in the batch's buffers")
        return code

    def _bind(self) -> tuple[tuple, tuple, tuple]:
        """The compiled reset's and step's arguments but the highways' bounds (the batch's
        arrays, and a workspace of their own: bound once): the reset's, the step's of actions
        checked before, and the step's that checks them itself (one call of the whole batch)."""
        s, sc, n = self._state, self.scenario, len(self.agents)
        head = (s["f"], s["ints"], s["sorted"], s["data"], s["windows_f"], s["windows_i"], s["flight"], s["queue"],
                s["uniforms"], s["count"], s["cursor"], s["gone"], s["flags"], s["out"], s["clock"], s["stage"],
                s["ended"], s["t_s"], self.roles, self._p, self._windowed, self._placement, self._egos,
                np.uint64(self.seed))
        work = workspace(sc.road.lanes, sc.traffic.n_per_lane, n, self._obs.shape[2])
        def step(checked: bool) -> tuple:
            return head + (self._act, checked, self.focus, s["obs"], s["final_obs"]) + work
        return head + (s["obs"],) + work, step(True), step(False)

    def _bound(self) -> None:
        """The calls' arguments changed: those of the whole batch on this thread, kept, and
        the crew's."""
        resets, _, steps = self._args[0]
        # The whole step's arguments as a list: each step puts its actions in (``_whole_batch``).
        self._whole_reset, self._whole_step = resets + (0, self.num_envs), [*steps, 0, self.num_envs]
        self._actions_at = next(k for k, a in enumerate(steps) if a is self._act)
        self._one_thread = self._whole_step if self._crew is None else None
        if self._crew is not None:
            self._crew.bind([(resets, steps) for resets, steps, _ in self._args])

    def _step(self, actions: np.ndarray) -> int:
        """One step of the batch under ``actions`` (as ``_whole_batch`` takes them), on the
        threads or on this one, whichever has been faster.
        While the other processes leave no second core free (``OtherLoad``, every
        ``WINDOW_S``; until it is known, too), all steps go to one thread, untimed: the
        threads could only lose, and a trial of them would be the slowest steps. With the
        cores free, each mode keeps its last ``SAMPLES`` step times; the first steps time both (one
        thread's, then the threads', until their mean can no longer come under the bar).
        Every ``TUNE_EVERY`` steps the mode behind runs ``TRIAL`` steps, timed afresh (its
        first not counted: it wakes the threads or sends them to sleep), and a trial that
        leaves the same mode ahead makes the next come twice as late (up to
        ``SELDOM_EVERY``). Between trials the steps go to the mode ahead, until its own
        times say it lost: then a trial comes at once, for the other mode's times are old
        (the machine's load may have changed both). So a hiccup of the machine costs a
        trial, not the threads, and a core taken by a process the count does not show
        (another machine's, on a shared host) costs ever fewer trials while it stays taken.
        The split changes no result. On one thread the kernel checks the actions itself; for
        the threads they are checked before any slice steps. Returns BAD_NONE, the first
        bad action's flat index (nothing stepped) or COMMS_FAILED."""
        self._k += 1
        serial, threads = self._times
        free = None if self._load is None else self._load.free_cores(time.perf_counter())
        if self._load is not None and not self._load.known:  # (the count stopped: the timing decides alone)
            self._load, free = None, float("inf")
        if free is not None:
            crowded = free < 1.5  # (no second core free, within half a core: the threads could only wait)
            if self._crowded is not False and not crowded:  # (cores free again: time both afresh)
                serial.clear(), threads.clear()
                self._ahead, self._every, self._k = None, TUNE_EVERY, 0
            self._crowded = crowded
        if self._crowded is not False:
            pooled = False
        elif self._ahead is None:  # (the first steps)
            pooled = len(serial) == SAMPLES
        else:
            phase = self._k % self._every
            if phase > TRIAL and self._threads_ahead() != self._ahead:  # (the mode ahead's own times say it lost)
                self._k = phase = 0
            if phase == 0:  # a trial of the mode behind, timed afresh
                self._times[not self._ahead].clear()
            elif phase == TRIAL:  # a trial just ended
                ahead = self._threads_ahead()
                self._every = min(2 * self._every, SELDOM_EVERY) if ahead == self._ahead else TUNE_EVERY
                self._ahead = ahead
            pooled = (not self._ahead) if phase < TRIAL else self._ahead
        start = time.perf_counter()
        if pooled:  # (all checked before any slice steps)
            if actions is not self._act:  # (the crew's calls are bound to the batch's own array)
                self._act[...] = actions
            code = first_bad_action(self._state["flags"], self.roles, self._p, self._act, 0, self.num_envs)
            code = self._run(Job.STEP) if code == BAD_NONE else code
        else:  # (as a batch of one thread: the same work, when the threads lose)
            if self._last:
                self._crew.rest()
            code = self._whole_batch(actions)
        spent = time.perf_counter() - start
        if pooled == self._last and code == BAD_NONE and self._crowded is False:  # (a step refused: not timed)
            self._times[pooled].append(spent)
            # (The first verdict: both timed, or the threads' mean can no longer come under the bar.)
            if self._ahead is None and (len(threads) == SAMPLES or sum(threads) > self._bar() * SAMPLES):
                self._ahead = self._threads_ahead()
        self._last = pooled
        return code

    def _threads_ahead(self) -> bool:
        """Whether the threads' steps have taken clearly less time (by ``PREFER_ONE``:
        switching back and forth costs time of its own) than one thread's. One thread is
        judged by the median of its times: its outliers are the machine's, which would hit
        the threads as well. The threads are judged by their mean: with another process on
        a core their steps are bimodal, some as fast as on two free cores, some held for
        milliseconds by a slice under way on a thread the scheduler put off, and those
        stalls are what the threads cost. (With no times of a mode, as after a trial whose
        steps were all refused, the last verdict stands.)"""
        serial, threads = self._times
        if not serial or not threads:
            return bool(self._ahead)
        return sum(threads) / len(threads) <= self._bar()

    def _bar(self) -> float:
        """The most the threads' mean step time may be to lead: ``PREFER_ONE`` of one thread's median."""
        return PREFER_ONE * statistics.median(self._times[0])

    def _whole_batch(self, actions: np.ndarray) -> int:
        """The step of the whole batch under ``actions`` (int64, C-contiguous, aligned: read
        as they are) in one call on this thread (again, where it stopped, each time the
        tables had to grow). The call's arguments keep them until the next step."""
        while True:
            call = self._whole_step  # (growing the tables binds a new one)
            call[self._actions_at] = actions
            if (code := self._kernel(*call)) != GROW:
                return code
            self._grow_tables()

    def _run(self, job: Job) -> int:
        """The reset or the step of the batch: its slices shared by the crew and this thread,
        or one call (each highway is independent, so the split changes no result); the slices
        that stopped for room go on, here, once the tables grew. Returns BAD_NONE or
        COMMS_FAILED."""
        kernel = self._kernel if job == Job.STEP else self._reset_kernel
        if self._crew is None:
            whole = self._whole_step if job == Job.STEP else self._whole_reset
            bounds, results = np.array([0, self.num_envs]), [kernel(*whole)]
        else:
            bounds, results = self._crew.bounds, self._crew.run(job).tolist()
        while pending := [c for c, r in enumerate(results) if r == GROW]:
            self._grow_tables()  # (only once no slice runs: growing replaces the tables of all)
            for c in pending:
                resets, checked_steps, _ = self._args[0]
                results[c] = kernel(*(checked_steps if job == Job.STEP else resets), bounds[c], bounds[c + 1])
        return COMMS_FAILED if COMMS_FAILED in results else BAD_NONE

    def _grow_tables(self) -> None:
        """Every highway's table rows with twice the room (a receiver heard more senders than
        fit), and every bound call given the new ones. (The kernel stays compiled for them:
        the same type, C-contiguous float64 of four dimensions.)"""
        old = self._state["data"]
        limit = memory_limit_bytes()
        if limit is not None and 2 * old.nbytes > limit:
            raise RuntimeError(f"batched_env: the neighbour tables would take {2 * old.nbytes / 2**30:.1f} GiB, "
                               f"more than half this machine's memory; use fewer highways (num_envs = "
                               f"{self.num_envs})")
        data = self._state["data"] = grown(old)

        def rebound(args: tuple) -> tuple:  # (the old tables, wherever _bind put them)
            return tuple(data if a is old else a for a in args)
        self._args = [tuple(rebound(a) for a in args) for args in self._args]
        self._bound()

    def close(self) -> None:
        if self._crew is not None:
            self._crew.close()
            self._crew = None
