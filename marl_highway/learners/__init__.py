"""Tabular learners of the paper (Q-learning, Sarsa, Dyna-Q) and beyond (Expected Sarsa, Double Q)."""

from __future__ import annotations

from .base import TabularLearner
from .double_q import DoubleQLearning
from .dyna_q import DynaQ
from .expected_sarsa import ExpectedSarsa
from . import options
from .options import Options
from .q_learning import QLearning
from .sarsa import Sarsa
from .schedules import PAPER_EPSILON, Epsilon

LEARNERS: dict[str, type[TabularLearner]] = {
    cls.name: cls for cls in (QLearning, Sarsa, DynaQ, ExpectedSarsa, DoubleQLearning)}


def learner_class(name: str) -> type[TabularLearner]:
    if name not in LEARNERS:
        raise ValueError(f"algorithm = {name!r}: allowed values are {', '.join(LEARNERS)}")
    return LEARNERS[name]


def make(name: str, n_actions: int, **kwargs) -> TabularLearner:
    """A learner by name: qlearning, sarsa, dyna_q, expected_sarsa, double_q."""
    return learner_class(name)(n_actions, **kwargs)


def options_for(name: str, values: dict | Options | None = None, strict: bool = True) -> Options:
    """Learner ``name``'s options from option values by name (or another learner's options);
    ``strict = False`` leaves out values it has no option for (settings shared by learners)."""
    if isinstance(values, Options):
        values = values.values()
    return options.build(learner_class(name).Options, dict(values or {}), strict)


OPTION_CLASSES = tuple(dict.fromkeys(cls.Options for cls in LEARNERS.values()))  # every learner's, once


__all__ = ["LEARNERS", "OPTION_CLASSES", "PAPER_EPSILON", "DoubleQLearning", "DynaQ", "Epsilon", "ExpectedSarsa",
           "Options", "QLearning", "Sarsa", "TabularLearner", "learner_class", "make", "options_for"]
