"""Tabular learners of the paper (Q-learning, Sarsa, Dyna-Q) and beyond (Expected Sarsa, Double Q)."""

from __future__ import annotations

from .base import TabularLearner
from .double_q import DoubleQLearning
from .dyna_q import DynaQ
from .expected_sarsa import ExpectedSarsa
from .q_learning import QLearning
from .sarsa import Sarsa
from .schedules import PAPER_EPSILON, Epsilon

LEARNERS: dict[str, type[TabularLearner]] = {
    cls.name: cls for cls in (QLearning, Sarsa, DynaQ, ExpectedSarsa, DoubleQLearning)}


def make(name: str, n_actions: int, **kwargs) -> TabularLearner:
    """A learner by name: qlearning, sarsa, dyna_q, expected_sarsa, double_q."""
    if name not in LEARNERS:
        raise ValueError(f"algorithm = {name!r}: allowed values are {', '.join(LEARNERS)}")
    return LEARNERS[name](n_actions, **kwargs)


__all__ = ["LEARNERS", "PAPER_EPSILON", "DoubleQLearning", "DynaQ", "Epsilon", "ExpectedSarsa", "QLearning", "Sarsa",
           "TabularLearner", "make"]
