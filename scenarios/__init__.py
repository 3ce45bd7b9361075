"""What is simulated: typed scenario configs and the built-in scenario files (TOML data)."""

from __future__ import annotations

import copy
import functools
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from .config import (
    MAX_LANES,
    SECTIONS,
    Comms,
    Ego,
    Episode,
    Idm,
    Mobil,
    Observation,
    Reward,
    Road,
    Scenario,
    Traffic,
    merge_overrides,
)

__all__ = ["MAX_LANES", "SECTIONS", "Comms", "Ego", "Episode", "Idm", "Mobil", "Observation", "Reward", "Road",
           "Scenario", "Traffic", "describe", "load", "names", "parse_sets", "parse_value"]

_DATA = resources.files(__package__) / "data"
TOP_LEVEL_FIELDS = ("dt_s",)  # the one scenario field outside the sections that --set may change


def names() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    return list(_names())


@functools.lru_cache(maxsize=None)
def _names() -> tuple[str, ...]:
    return tuple(sorted(p.name.removesuffix(".toml") for p in _DATA.iterdir() if p.name.endswith(".toml")))


@functools.lru_cache(maxsize=None)
def _builtin(name: str) -> dict[str, Any]:
    """A built-in scenario's data, parsed once (the package's files do not change under it)."""
    return _parse((_DATA / f"{name}.toml").read_text(encoding="utf-8"), name, name)


def _read(name_or_path: str | Path, seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """A scenario file's data, over its ``base`` scenario's when it names one: ``base =
    "paper-n5"`` makes a variant that differs from paper-n5 only in what the file sets."""
    data = _read_file(name_or_path)
    base = data.pop("base", None)
    if base is None:
        return data
    where = str(name_or_path)
    if not isinstance(base, str):
        raise ValueError(f"scenario file {where!r}: base = {base!r}: expected the name of a built-in scenario")
    if base in seen or base == where:
        raise ValueError(f"scenario file {where!r}: base = {base!r} leads back to itself "
                         f"({' -> '.join((*seen, where, base))})")
    under = _read(base, (*seen, where))
    under.pop("description", None)  # a variant says what it is; it never inherits its base's words
    return merge_overrides(under, data)


def _read_file(name_or_path: str | Path) -> dict[str, Any]:
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as err:
            raise ValueError(f"scenario file {str(name_or_path)!r} is not UTF-8 text ({err.reason} at byte "
                             f"{err.start})") from None
    elif str(name_or_path) in names():
        return copy.deepcopy(_builtin(str(name_or_path)))
    else:
        raise ValueError(f"scenario = {str(name_or_path)!r}: not a built-in scenario "
                         f"({', '.join(names())}) nor an existing .toml file")
    return _parse(text, str(name_or_path), path.stem)


def _parse(text: str, where: str, name: str) -> dict[str, Any]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"scenario file {where!r} is not valid TOML: {err}") from err
    except RecursionError:
        raise ValueError(f"scenario file {where!r}: nested too deeply to be a scenario") from None
    data.setdefault("name", name)
    return data


def load(name_or_path: str | Path | Scenario = "paper-n5", **overrides: Any) -> Scenario:
    """A validated Scenario from a built-in name or a TOML path, with overrides applied.

    Overrides are ``section={field: value}`` or ``**{"section.field": value}``, e.g.
    ``load("paper-n5", traffic={"n_per_lane": 10})``.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path.with_overrides(**overrides)
    return Scenario.from_dict(merge_overrides(_read(name_or_path), overrides))


def describe(name: str) -> str:
    """The one-line description of a built-in scenario."""
    return load(name).description


def parse_value(raw: str) -> object:
    """A value given as text (``--set``, ``--variant``) read as a TOML scalar (number, boolean,
    quoted string); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def parse_sets(pairs: list[str]) -> dict[str, object]:
    """``section.field=value`` pairs (``--set``) as overrides for ``load``."""
    out: dict[str, object] = {}
    for pair in pairs or []:
        key, eq, raw = pair.partition("=")
        if not eq or ("." not in key and key not in TOP_LEVEL_FIELDS):
            raise ValueError(f"--set {pair!r}: expected section.field=value, e.g. traffic.n_per_lane=10, "
                             f"or a top-level field ({', '.join(TOP_LEVEL_FIELDS)})")
        if key in out:
            raise ValueError(f"--set {key}: given twice ({out[key]!r} and {raw!r}); give each field once")
        out[key] = parse_value(raw)
    return out
