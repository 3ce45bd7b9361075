"""Learner options: each learner's hyper-parameters as one frozen dataclass.

A learner class names its ``Options``; a subclass's options extend its parent's (Dyna-Q
adds ``planning_steps``). Each field carries its help text and allowed range, and
everything else is derived from the fields: validation, the CLI flags of ``marl-highway
train`` (``--planning-steps``), the ``--variant`` keys of ``replicate``, what run records
say. A new hyper-parameter is one field, whose default keeps the learner as it was: the
compiled training run, which packs only the options it knows, is used while the others
are at their defaults (``engine.training.unsupported``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any

from .schedules import PAPER_EPSILON, Epsilon


def option(default: Any, help: str, lo: float = -math.inf, hi: float = math.inf) -> Any:
    """A hyper-parameter with its help text and inclusive allowed range."""
    return field(default=default, metadata={"help": help, "range": (lo, hi)})


@dataclass(frozen=True)
class Options:
    """What every tabular learner takes; the defaults are the paper's (Section III.B)."""

    alpha: float = option(0.9, "learning rate of eq. (8)-(11)", 0.0, 1.0)
    discount: float = option(0.2, "discount factor", 0.0, 1.0)
    epsilon: Epsilon = option(PAPER_EPSILON, "exploration: a number or START*DECAY^t, t in steps")
    q_init: float = option(0.0, "initial Q value of every table row (0 as the MDP toolbox; negative is "
                                "pessimistic)")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value, kind = getattr(self, f.name), _types(type(self))[f.name]
            if kind is Epsilon:  # (a number, START*DECAY^t, an Epsilon, or its fields as JSON keep them)
                object.__setattr__(self, f.name, Epsilon(**value) if isinstance(value, dict) else Epsilon.parse(value))
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or (kind is int and
                                                                                 not float(value).is_integer()):
                raise ValueError(f"{f.name} = {value!r}: expected {'an integer' if kind is int else 'a number'}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name} = {value!r}: expected a finite number")
            lo, hi = f.metadata["range"]
            if not lo <= value <= hi:
                raise ValueError(f"{f.name} = {value!r}: allowed range is [{lo:g}, {hi:g}]")
            object.__setattr__(self, f.name, kind(value))

    def to_json(self) -> dict[str, Any]:
        return {k: dataclasses.asdict(v) if isinstance(v, Epsilon) else v for k, v in self.values().items()}

    def values(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


_TYPES: dict[type, dict[str, type]] = {}


def _types(cls: type) -> dict[str, type]:
    if cls not in _TYPES:
        _TYPES[cls] = typing.get_type_hints(cls)
    return _TYPES[cls]


def fields_of(classes) -> dict[str, tuple[type, dataclasses.Field]]:
    """Every option of the given Options classes by name (the first class to declare one wins)."""
    out: dict[str, tuple[type, dataclasses.Field]] = {}
    for cls in classes:
        for f in dataclasses.fields(cls):
            out.setdefault(f.name, (cls, f))
    return out


def build(cls: type[Options], values: dict[str, Any], strict: bool = True) -> Options:
    """``cls`` from ``values``; with ``strict``, a value ``cls`` has no field for is an error,
    else it is left to the learners that have it."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if strict and unknown:
        raise ValueError(f"{unknown[0]} = {values[unknown[0]]!r}: not an option of this learner; its options are "
                         f"{', '.join(sorted(names))}")
    return cls(**{k: v for k, v in values.items() if k in names})


def add_flags(parser: argparse.ArgumentParser, classes) -> None:
    """One ``--name`` flag per option (underscores as dashes), defaulting to None: not given."""
    for name, (cls, f) in fields_of(classes).items():
        kind = _types(cls)[name]
        default = f.default.label if isinstance(f.default, Epsilon) else f.default
        parser.add_argument(f"--{name.replace('_', '-')}", dest=f"option_{name}", default=None, metavar=name.upper(),
                            type=str if kind is Epsilon else kind, help=f"{f.metadata['help']} (default {default})")


def given(args: argparse.Namespace) -> dict[str, Any]:
    """The options given on the command line, by name."""
    return {k.removeprefix("option_"): v for k, v in vars(args).items() if k.startswith("option_") and v is not None}
