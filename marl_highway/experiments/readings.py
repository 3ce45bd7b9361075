"""Readings of the paper: the choices it leaves open (``scenarios/data/readings/paper.toml``),
the rule that picks the default among them, and the map of how the claims move with them.

A reading gives every choice one of its alternatives. Its *departure* is the sum of its
alternatives' departures from the text (0 what the text says, 1 allowed, 2 against it).
The *literal order* sorts readings by departure, then by the departures choice by choice
in the file's order (firmest first), so that of two equally far readings the one that
keeps the firmer choices literal comes first. The rule (README, "Choosing the default
reading"): the default is the first reading in literal order whose baseline shows the
behaviour of Fig. 2 (``fig2_behaviour``). It never looks at the comparative claims.
"""

from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any

import numpy as np

import scenarios

from .. import __version__
from .claims import convergence_episode
from .replicate import RUN_OPTIONS, apply_variants, configurations
from ..stats import ALPHA, compare_paired
from .rows import EPISODE_COLUMNS, Episode
from .train import RunSpec

FILE = "readings/paper.toml"
BASELINE = "sarsa-n5"      # the configuration the rule judges (Sarsa, n = 5, epsilon 0.1*0.99^t)
MOST = 0.5                 # "most seeds": more than half converge


@dataclass(frozen=True)
class Alternative:
    name: str
    departure: int
    set: dict[str, Any]
    why: str
    default: bool = False


@dataclass(frozen=True)
class Choice:
    name: str
    paper: str
    alternatives: tuple[Alternative, ...]

    @property
    def default(self) -> Alternative:
        return next(a for a in self.alternatives if a.default)

    def alternative(self, name: str) -> Alternative:
        for a in self.alternatives:
            if a.name == name:
                return a
        raise ValueError(f"reading {self.name} = {name!r}: allowed values are "
                         f"{', '.join(a.name for a in self.alternatives)}")


def load(text: str | None = None) -> list[Choice]:
    """The choices of ``readings.toml`` (or of ``text``), validated: every setting is a run
    option or a scenario field with an allowed value, and each choice has one default."""
    if text is None:
        text = (resources.files("scenarios") / "data" / FILE).read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{FILE} is not valid TOML: {err}") from None
    choices = []
    for c in data.get("choice", []):
        alternatives = tuple(Alternative(a["name"], int(a["departure"]), dict(a["set"]), a.get("why", ""),
                                         bool(a.get("default", False))) for a in c["alternative"])
        choice = Choice(c["name"], c.get("paper", ""), alternatives)
        if sum(a.default for a in alternatives) != 1:
            raise ValueError(f"{FILE}: choice {choice.name!r} must mark exactly one alternative default = true")
        for a in alternatives:
            if a.departure not in (0, 1, 2):
                raise ValueError(f"{FILE}: {choice.name}.{a.name} departure = {a.departure}: "
                                 "allowed values are 0, 1, 2")
            for key, value in a.set.items():
                if key in RUN_OPTIONS:
                    continue
                scenarios.load("paper-n5", **{key: value})  # names the field, the value and what is allowed
        choices.append(choice)
    return choices


Reading = dict[str, str]  # choice name -> alternative name


def default_reading(choices: list[Choice]) -> Reading:
    return {c.name: c.default.name for c in choices}


def reading_name(reading: Reading, choices: list[Choice]) -> str:
    """``default``, or the choices that differ from it: ``placement=platoon,dt=0.5s``."""
    diff = [f"{c.name}={reading[c.name]}" for c in choices if reading[c.name] != c.default.name]
    return ",".join(diff) or "default"


def parse_reading(name: str, choices: list[Choice]) -> Reading:
    reading = default_reading(choices)
    if name == "default":
        return reading
    by_name = {c.name: c for c in choices}
    for pair in name.split(","):
        key, eq, value = pair.partition("=")
        if not eq or key not in by_name:
            raise ValueError(f"reading {pair!r}: expected CHOICE=ALTERNATIVE with CHOICE one of "
                             f"{', '.join(by_name)}")
        reading[key] = by_name[key].alternative(value).name
    return reading


def variants(reading: Reading, choices: list[Choice]) -> dict[str, Any]:
    """What a reading sets, as ``replicate --variant`` takes it."""
    out: dict[str, Any] = {}
    for c in choices:
        out.update(c.alternative(reading[c.name]).set)
    return out


def scenario_fields(reading: Reading, choices: list[Choice]) -> dict[str, Any]:
    """What a reading sets in the scenario (its variants less the run options)."""
    return {k: v for k, v in variants(reading, choices).items() if k not in RUN_OPTIONS}


def departure(reading: Reading, choices: list[Choice]) -> int:
    return sum(c.alternative(reading[c.name]).departure for c in choices)


def literal_order(choices: list[Choice]) -> list[Reading]:
    """Every reading, most literal first (see the module docstring)."""
    def key(combo):
        deps = [a.departure for a in combo]
        return sum(deps), deps, [c.alternatives.index(a) for c, a in zip(choices, combo)]
    combos = sorted(itertools.product(*(c.alternatives for c in choices)), key=key)
    return [{c.name: a.name for c, a in zip(choices, combo)} for combo in combos]


def windows(episodes: int) -> int:
    """Episodes in the early and in the late window: 50, or a quarter of a shorter run."""
    return max(1, min(50, episodes // 4))


def fig2_behaviour(collision: np.ndarray) -> dict[str, Any]:
    """Does a (seeds, episodes) collision matrix show Fig. 2's behaviour? Its collisions fall
    (the late window's rate below the early one's, paired over seeds, p < ALPHA), and most
    seeds learn to avoid them (more than MOST of them reach WINDOW collision-free episodes
    in a row)."""
    w = windows(collision.shape[1])
    early, late = collision[:, :w].mean(axis=1), collision[:, -w:].mean(axis=1)
    c = compare_paired(late, early)
    converged = float(np.mean(convergence_episode(collision) <= collision.shape[1]))
    checks = {"collisions_fall": bool(c.difference < 0 and c.p < ALPHA), "most_seeds_converge": bool(converged > MOST)}
    return {"early": float(early.mean()), "late": float(late.mean()), "difference": c.difference,
            "difference_lo": c.difference_lo, "difference_hi": c.difference_hi, "p": c.p,
            "converged": converged, **checks, "passes": all(checks.values())}


def specs(reading: Reading, choices: list[Choice], episodes: int, only: str | None = None) -> list[RunSpec]:
    """The replication's configurations under a reading (``only``: one of them)."""
    out = apply_variants(configurations(episodes), variants(reading, choices))
    return [s for s in out if only is None or s.label == only]


def cells(name: str, run_specs: list[RunSpec], seeds: int, episodes: int) -> list[dict]:
    """Sweep-store cells of one reading: every spec x seed."""
    out = []
    for spec in run_specs:
        config = json.dumps(scenarios.load(spec.scenario, **spec.overrides).to_dict(), default=str)
        for seed in range(seeds):
            key = json.dumps({"reading": name, "label": spec.label, "seed": seed, "episodes": episodes},
                             sort_keys=True)
            out.append({"cell_key": key, "algorithm": spec.algorithm, "seed": seed, "params": {"reading": name},
                        "config": config, "package_version": __version__, "spec": replace(spec, seed=seed)})
    return out


def rows_by_reading(columns: list[str], rows: list[tuple]) -> dict[str, list[tuple]]:
    """Store rows grouped by reading, each an ``Episode``."""
    idx = [columns.index(c) for c in EPISODE_COLUMNS]
    r_idx = columns.index("reading")
    out: dict[str, list[tuple]] = {}
    for r in rows:
        out.setdefault(r[r_idx], []).append(Episode(*(r[i] for i in idx)))
    return out
