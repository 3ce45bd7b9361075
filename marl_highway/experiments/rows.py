"""The rows that runs write, with named fields: each table's columns are declared here once.

A row is a ``NamedTuple``: ``row.steps`` reads a field, and as a tuple it goes to CSV and
SQLite unchanged. ``return_`` is the column ``return`` (a Python keyword).
"""

from __future__ import annotations

from typing import NamedTuple


class Episode(NamedTuple):
    """One episode of a training run (``train.run``). ``phase``: "train", or "eval" for a greedy
    evaluation episode (``episode`` is then the number of training episodes before it);
    ``reached`` counts an episode once: a crash in the step that crosses the finish line is a
    collision, not a finish. The communication measures are None where nothing measures them."""

    label: str
    algorithm: str
    scenario: str
    n: int
    epsilon_schedule: str
    seed: int
    episode: int
    collision: int
    reached: int
    stalled: int
    distance_m: float
    travel_time_s: float
    steps: int
    return_: float
    epsilon: float
    mean_speed_mps: float
    min_ttc_s: float
    share_ttc_below_3s: float
    delivery_ratio: float | None
    aoi_mean_s: float | None
    position_error_m: float | None
    cbr_mean: float | None
    dcc_level_mean: float | None  # reactive DCC's level, 0 (relaxed) .. 6 (restrictive), over the steps
    phase: str


class Trace(NamedTuple):
    """One step of the ego in a traced episode."""

    label: str
    algorithm: str
    n: int
    seed: int
    episode: int
    step: int
    t_s: float
    x_m: float
    v_mps: float
    a_mps2: float
    lane: int


class AgentEpisode(NamedTuple):
    """One learning agent's episode in a multi-learner run (``multi.Trainer``)."""

    seed: int
    episode: int
    agent: str
    learner: str
    algorithm: str
    collision: int
    collided_with: str
    reached: int
    distance_m: float
    travel_time_s: float
    steps: int
    return_: float
    epsilon: float
    mean_speed_mps: float


def columns(row: type[NamedTuple]) -> tuple[str, ...]:
    """The column names of a row type, as files and databases spell them."""
    return tuple(name.removesuffix("_") for name in row._fields)


EPISODE_COLUMNS = columns(Episode)
TRACE_COLUMNS = columns(Trace)
AGENT_COLUMNS = columns(AgentEpisode)
