"""Plug-ins by name: the classes a scenario field names (``observation.kind``, ``traffic.policy``)."""

from __future__ import annotations

from typing import Any


class Registry(dict):
    """The classes ``field`` may name, by name. ``choices`` is that field's list of allowed
    names in the scenario config (``scenarios.config``), which each registration extends."""

    def __init__(self, field: str, choices: list[str]):
        super().__init__()
        self.field, self.choices = field, choices

    def register(self, name: str):
        """Class decorator: ``field = name`` builds this class (its ``name`` from then on)."""
        def add(cls: type) -> type:
            if name in self and self[name] is not cls:
                raise ValueError(f"{self.field} {name!r} is registered already (by {self[name].__module__})")
            cls.name = name
            self[name] = cls
            if name not in self.choices:
                self.choices.append(name)
            return cls
        return add

    def build(self, name: str, *args: Any) -> Any:
        """An instance of the class ``name``, made with ``args``."""
        if name not in self:
            raise ValueError(f"{self.field} = {name!r}: allowed values are {', '.join(self)} (a class of your own "
                             "registers when its module is imported)")
        return self[name](*args)
