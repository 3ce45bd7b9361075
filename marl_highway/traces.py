"""Episode traces: what happened in every step of an episode, as data, and SUMO's FCD format.

``recorded(env)`` wraps a ``parallel_env``; every ``reset`` starts a trace and every
``step`` adds to it: each vehicle's x, v, lane and acceleration, each agent's action and
reward, the messages delivered (sender, receiver, distance, latency), the step's message
counts, and every neighbour table (receiver, sender, x, v, lane, t_sent). ``save(path)``
writes ``path.npz`` (the arrays) and ``path.json`` (scenario, seed, agents, package
version); ``load(path)`` reads them back. ``write_fcd(trace, out)`` writes SUMO's floating
car data (``fcd-export``), which SUMO's own tools turn into ns-2/ns-3 mobility for V2X
simulators (Veins, Artery, ns-3).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from . import __version__
from comms.network import links_of

from .files import write_atomic
from .observations import observation_factory
from .world.world import A, V, X

KINEMATICS = max(X, V, A) + 1  # the world's float rows copied each step: x, x_prev, v, a
PAGE = Path(__file__).with_name("replay.html")  # the page's template: HTML, CSS and script; the data go in
LANE_WIDTH_M = 3.2  # where FCD puts lane k: y = (k + 0.5) * width (SUMO's default lane width)
TABLE_FIELDS = ("step", "receiver", "sender", "x_m", "v_mps", "lane", "t_sent_s")
LINK_FIELDS = ("step", "sender", "receiver", "distance_m", "latency_s")
ATTEMPT_FIELDS = ("step", "sender", "receiver", "distance_m", "received")  # every message sent, and its fate
TABLE_RECORD = [0, 1, 2, 3, 5]  # of comms.table.Record: sender, x, v, lane, t_sent


@dataclass
class Trace:
    """One episode: (steps + 1, N) per-vehicle arrays (row 0 is the state after ``reset``;
    lane -1: off the road), (steps + 1, N) actions (-1: none) and rewards (NaN: none), the
    observations, and the flat tables of delivered links and neighbour-table entries."""

    meta: dict[str, Any]
    t_s: np.ndarray
    x_m: np.ndarray
    v_mps: np.ndarray
    lane: np.ndarray
    a_mps2: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    obs: np.ndarray               # (steps + 1, N, width): what each agent observed (NaN: not an agent then)
    counts: np.ndarray            # (steps + 1, 3): sent, delivered, dropped in the step
    links: np.ndarray             # (k, 5): LINK_FIELDS
    tables: np.ndarray            # (k, 7): TABLE_FIELDS
    attempts: np.ndarray          # (k, 5): ATTEMPT_FIELDS, with ``recorded(env, dropped=True)``; else empty

    @property
    def agents(self) -> list[str]:
        return list(self.meta["agents"])

    @property
    def scenario(self):
        """The scenario the episode ran on (a ``scenarios.Scenario``)."""
        import scenarios

        return scenarios.Scenario.from_dict(self.meta["scenario"])

    @property
    def is_ego(self) -> np.ndarray:
        return np.array([a.startswith("ego_") for a in self.agents])

    @property
    def length_m(self) -> np.ndarray:
        """Every vehicle's length, as the scenario sets it for egos and for traffic."""
        sc = self.scenario
        return np.where(self.is_ego, sc.ego.length_m, sc.traffic.length_m)

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """``path.npz`` and ``path.json``, each written atomically."""
        arrays, meta = _paths(path)
        buf = io.BytesIO()
        np.savez_compressed(buf, **{k: getattr(self, k) for k in ARRAYS})
        write_atomic(arrays, buf.getvalue())
        write_atomic(meta, json.dumps(self.meta, indent=1, default=str) + "\n")
        return arrays, meta


_NOBODY = np.zeros(0, dtype=np.int64)
ARRAYS = ("t_s", "x_m", "v_mps", "lane", "a_mps2", "action", "reward", "obs", "counts", "links", "tables",
          "attempts")


def _paths(path: str | Path) -> tuple[Path, Path]:
    """PATH.npz and PATH.json, from PATH with or without either suffix (a dot in a name, as
    in ``sarsa-n5-eps0.9``, is kept)."""
    path = Path(path)
    if path.suffix in (".npz", ".json"):
        path = path.with_suffix("")
    return path.parent / f"{path.name}.npz", path.parent / f"{path.name}.json"


def load(path: str | Path) -> Trace:
    """A trace saved by ``Trace.save`` (``path`` with or without its suffix)."""
    arrays, meta = _paths(path)
    try:
        with np.load(arrays, allow_pickle=False) as data:
            got = {k: data[k] for k in ARRAYS}
        info = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"trace {str(path)!r}: not a trace this package wrote ({err})") from None
    if not isinstance(info, dict) or "agents" not in info or got["x_m"].shape[1:] != (len(info["agents"]),):
        raise ValueError(f"trace {str(path)!r}: its arrays do not match its agents")
    return Trace(info, **got)


class recorded(BaseParallelWrapper):
    """``env`` (a ``parallel_env``), recording every episode: ``trace`` is the one under way.
    ``dropped=True`` also records every attempted message with its fate (``attempts``); the
    network then takes its general path, which delivers the same messages, more slowly."""

    def __init__(self, env, dropped: bool = False):
        super().__init__(env)
        if dropped:
            env.unwrapped.keep_attempts = True  # (its networks are made at reset)
        self._rows: list | None = None
        self._built: Trace | None = None

    @property
    def trace(self) -> Trace | None:
        """The episode under way (or the last), as arrays; None before the first ``reset``."""
        if self._built is None and self._rows:
            self._built = self._build()
        return self._built

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        base = self._base = self.env.unwrapped  # (its world and network live until the next reset)
        net = self._net = base.network
        self._direct = net is not None and net.every_step_direct
        self._seed, self._rows, self._links, self._tables, self._attempts = seed, [], [], [], []
        self._add(_NOBODY, _NOBODY, np.zeros(0, np.int64), np.zeros(0), (base._live, obs))
        return obs, infos

    def step(self, actions):
        base = self._base
        live = base._live  # the agents of this step, in order (the env replaces it, never changes it)
        if list(actions) == base.agents:  # the usual call: every live agent, in order
            acting, acts = live, np.fromiter(actions.values(), dtype=np.int64, count=live.size)
        else:
            acting = np.array([base.agent_index[a] for a in actions], dtype=np.int64)
            acts = np.array([int(v) for v in actions.values()], dtype=np.int64)
        obs, rew, term, trunc, infos = self.env.step(actions)
        # (the observations are those of this step's agents, in order: ``live``)
        self._add(live, acting, acts, np.fromiter(rew.values(), dtype=float, count=live.size), (live, obs))
        return obs, rew, term, trunc, infos

    def _add(self, live, acting, acts, rewards, seen: tuple) -> None:
        """Keep what the step left, as it is; it is laid out as tables only when asked for."""
        w, net, k = self._base.world, self._net, len(self._rows)
        totals = (0, 0)
        if net is not None:
            m = net.metrics
            totals = (m.sent, m.delivered)  # (since reset: the step's own counts are found in _build)
            if not self._direct:  # (a direct step's links are the pairs in range: found in _build)
                landed = net.landed_records()  # (one copy now; read as links in _build)
                if landed is not None and len(landed):
                    self._links.append((k, landed))
            if net.keep_attempts and net.last_attempts is not None:
                self._attempts.append((k, net.last_attempts))
            t = net.table  # (whole: one plain copy costs less than finding and copying the rows in use)
            self._tables.append((k, t.count.copy(), t.data.copy()))
        self._rows.append((w.t_s, w.f[:KINEMATICS].copy(), w.lane.copy(), (live, acting, acts, rewards), totals,
                           (seen[0], _observations(seen[1]))))
        self._built = None

    def _build(self) -> Trace:
        base, rows = self.env.unwrapped, self._rows
        meta = {"scenario": base.scenario.to_dict(), "seed": self._seed, "agents": list(base.possible_agents),
                "dt_s": base.scenario.dt_s, "package_version": __version__, "lane_width_m": LANE_WIDTH_M,
                "link_fields": list(LINK_FIELDS), "table_fields": list(TABLE_FIELDS),
                "attempt_fields": list(ATTEMPT_FIELDS)}
        t_s, kinematics, lane, moves, counts, seen = zip(*rows)
        t_s, kinematics, lane, counts = np.array(t_s), np.stack(kinematics), np.stack(lane), np.array(counts)
        n = lane.shape[1]
        width = int(np.prod(base.observation_space(base.possible_agents[0]).shape))
        obs = np.full((len(rows), n, width), np.nan)
        for k, (who, values) in enumerate(seen):
            obs[k, who] = values.reshape(len(who), -1)
        action, reward = np.full((len(rows), n), -1, dtype=np.int64), np.full((len(rows), n), np.nan)
        for k, (live, acting, acts, rewards) in enumerate(moves):
            action[k, acting], reward[k, live] = acts, rewards
        x, v, a = kinematics[:, X], kinematics[:, V], kinematics[:, A]
        counts = np.diff(counts, axis=0, prepend=0)  # the totals since reset, step by step
        counts = np.column_stack([counts, counts[:, 0] - counts[:, 1]]).astype(np.int64)  # sent, delivered, dropped
        net, chunks = self._net, self._links
        if self._direct:  # every on-road, equipped sender heard in range, at once
            on = (lane >= 0) & base.equipped
            chunks = [(k, net.links_heard(x[k], on[k], on[k])) for k in range(len(rows))]
        else:
            chunks = [(k, links_of(landed)) for k, landed in chunks]
        tables = []
        for k, count, data in self._tables:
            e = data[np.arange(data.shape[1]) < count[:, None]]  # every row's entries in use
            tables.append((k, (np.repeat(np.arange(count.size), count), e[:, TABLE_RECORD])))
        return Trace(meta, t_s, x, v, lane, a, action, reward, obs, counts, _stamped(chunks, len(LINK_FIELDS)),
                     _stamped(tables, len(TABLE_FIELDS)), _stamped(self._attempts, len(ATTEMPT_FIELDS)))


def write_fcd(trace: Trace, out: str | Path) -> Path:
    """SUMO floating car data: a ``timestep`` per step, a ``vehicle`` per vehicle on the road
    (x along the road, y = (lane + 1/2) lane widths, angle 90: driving east, lane 0 the
    rightmost as in SUMO)."""
    width = trace.meta.get("lane_width_m", LANE_WIDTH_M)
    agents, is_ego = trace.agents, trace.is_ego
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fcd-export xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
             'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/fcd_file.xsd">']
    for k, t in enumerate(trace.t_s.tolist()):
        lines.append(f'    <timestep time="{t:.2f}">')
        for i in np.flatnonzero(trace.lane[k] >= 0).tolist():
            x, v, lane, a = trace.x_m[k, i], trace.v_mps[k, i], int(trace.lane[k, i]), trace.a_mps2[k, i]
            kind = "ego" if is_ego[i] else "traffic"
            lines.append(f'        <vehicle id={quoteattr(agents[i])} x="{x:.2f}" y="{(lane + 0.5) * width:.2f}" '
                         f'angle="90.00" type="{kind}" speed="{max(v, 0.0):.2f}" pos="{max(x, 0.0):.2f}" '
                         f'lane="road_{lane}" slope="0.00" acceleration="{a:.2f}"/>')
        lines.append("    </timestep>")
    lines.append("</fcd-export>")
    out = Path(out)
    write_atomic(out, "\n".join(lines) + "\n")
    return out


__all__ = ["Trace", "load", "recorded", "write_fcd"]


def frames(trace: Trace):
    """The trace's steps as RGB frames, drawn as ``HighwayEnv.render`` draws the live env."""
    from .render import frame

    sc, is_ego, length = trace.scenario, trace.is_ego, trace.length_m
    step_of, tried_at = trace.links[:, 0].astype(np.int64), trace.attempts[:, 0].astype(np.int64)
    lost = trace.attempts[:, 4] == 0
    for k in range(len(trace.t_s)):
        mine = trace.links[step_of == k]
        gone = trace.attempts[(tried_at == k) & lost]  # (recorded with dropped=True)
        yield frame(trace.x_m[k], trace.v_mps[k], trace.lane[k], is_ego, length, trace.agents, sc,
                    float(trace.t_s[k]), (mine[:, 1].astype(np.int64), mine[:, 2].astype(np.int64)),
                    (gone[:, 1].astype(np.int64), gone[:, 2].astype(np.int64)) if len(trace.attempts) else None)


def write_video(trace: Trace, out: str | Path, fps: float = 4.0) -> Path:
    """The trace as an animated GIF (Pillow), an MP4 (imageio with imageio-ffmpeg: the
    ``video`` extra) or an interactive page (``write_html``), chosen by ``out``'s suffix;
    written atomically."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix == ".html":
        return write_html(trace, out)
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"--out {str(out)!r}: allowed suffixes are .gif, .mp4 and .html")
    if not fps > 0:
        raise ValueError(f"--fps {fps!r}: must be > 0")
    buf = io.BytesIO()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames(trace)]
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps),
                       loop=0)
    else:
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise ValueError("an .mp4 needs imageio and imageio-ffmpeg: pip install -e '.[video]'") from None
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:  # (the encoder writes a file; it is then moved into place)
            path = Path(tmp) / "episode.mp4"
            with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8) as writer:
                for f in frames(trace):
                    writer.append_data(f)
            buf.write(path.read_bytes())
    write_atomic(out, buf.getvalue())
    return out


def _stamped(chunks: list[tuple], width: int) -> np.ndarray:
    """Per-step (step, columns) chunks as one (k, width) table, each row led by its step."""
    parts = [np.column_stack([np.full(len(cols[0]), float(k)), *cols]) for k, cols in chunks if len(cols[0])]
    return np.concatenate([np.zeros((0, width)), *parts])


def _observations(obs: dict) -> np.ndarray:
    """A step's observations as one array: the env hands out rows of one buffer, kept as it
    is when they are (no copy), stacked otherwise."""
    values = list(obs.values())
    base = values[0].base if values else None
    if base is not None and base.shape[:1] == (len(values),) and values[-1].base is base:
        return base
    return np.stack(values) if values else np.zeros((0, 0))


def write_html(trace: Trace, out: str | Path) -> Path:
    """The trace as one self-contained page (no network): the road around the first ego as
    SVG, a time slider, play and pause; clicking a vehicle shows its neighbour table (sender,
    age, position error against the sender's true position) and its observation."""
    sc, agents, steps = trace.scenario, trace.agents, len(trace.t_s)

    def clean(values):  # JSON has no NaN: missing values are null
        return [None if not np.isfinite(v) else round(float(v), 3) for v in values]

    table_at: list[dict] = [{} for _ in range(steps)]
    for k, r, s, x, v, lane, t_sent in trace.tables.tolist():
        table_at[int(k)].setdefault(str(int(r)), []).append([int(s), round(x, 3), round(v, 3), int(lane), t_sent])
    links_at: list[list] = [[] for _ in range(steps)]
    for k, s, r, _, _ in trace.links.tolist():
        links_at[int(k)].append([int(s), int(r)])
    lost_at: list[list] = [[] for _ in range(steps)]
    for k, s, r, _, ok in trace.attempts.tolist():
        if not ok:
            lost_at[int(k)].append([int(s), int(r)])
    labels = observation_factory(sc).feature_names
    data = {"agents": agents, "is_ego": trace.is_ego.tolist(), "lanes": sc.road.lanes,
            "finish_m": sc.road.finish_m, "length_m": trace.length_m.tolist(),
            "view_m": 200.0, "obs_labels": labels, "scenario": sc.name, "seed": trace.meta.get("seed"),
            "t": clean(trace.t_s), "x": [clean(r) for r in trace.x_m], "v": [clean(r) for r in trace.v_mps],
            "lane": trace.lane.astype(int).tolist(), "links": links_at, "lost": lost_at, "tables": table_at,
            "obs": [[clean(r) for r in step] for step in trace.obs]}
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")  # (no "</script>" inside)
    page = PAGE.read_text(encoding="utf-8").replace("__DATA__", payload)
    out = Path(out)
    write_atomic(out, page)
    return out
