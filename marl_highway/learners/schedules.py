"""Exploration schedules: epsilon as a function of the episode or step count t."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Epsilon:
    """epsilon(t) = start * decay^t, with t counting episodes or steps (``per``).

    decay = 1 is a constant epsilon. The paper's schedule is ``Epsilon(0.1, 0.99)``, t
    counting steps as its text says (the default reading, ``readings.toml``).
    """

    start: float = 0.1
    decay: float = 0.99
    per: str = "step"

    def __post_init__(self) -> None:
        if not 0.0 <= self.start <= 1.0:
            raise ValueError(f"epsilon start = {self.start!r}: allowed range is [0, 1]")
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"epsilon decay = {self.decay!r}: allowed range is (0, 1]")
        if self.per not in ("episode", "step"):
            raise ValueError(f"epsilon per = {self.per!r}: allowed values are episode, step")

    def __call__(self, episode: int, step: int) -> float:
        return self.start * self.decay ** (episode if self.per == "episode" else step)

    @property
    def label(self) -> str:
        if self.decay == 1.0:
            return f"{self.start:g}"
        return f"{self.start:g}*{self.decay:g}^t ({self.per})"

    @classmethod
    def parse(cls, value: float | str | Epsilon, per: str = "step") -> Epsilon:
        """A number (constant) or ``"0.1*0.99^t"``."""
        if isinstance(value, Epsilon):
            return value
        if isinstance(value, (int, float)):
            return cls(float(value), 1.0, per)
        text = value.replace(" ", "")
        try:
            if "^t" in text:
                start, decay = text.removesuffix("^t").split("*")
                return cls(float(start), float(decay), per)
            return cls(float(text), 1.0, per)
        except ValueError:
            raise ValueError(f"epsilon = {value!r}: expected a number or START*DECAY^t, "
                             "e.g. 0.1*0.99^t") from None


PAPER_EPSILON = Epsilon(0.1, 0.99, "step")  # Section III.B: epsilon = 0.1 * 0.99^t, t in steps
