"""What each agent observes: observation kinds as plug-ins over one view of the road.

A kind is one module of this package: a subclass of ``ObservationKind`` that declares its
space (hence width and dtype) and encodes an observer's ``Slots`` (the front and rear
vehicle of each lane, ``slots.py``) with a compiled function; ``@register("name")`` makes
``observation.kind = "name"`` a scenario's choice. Every module here is imported with the
package, so a new kind is a new file. A kind defined elsewhere registers when its module
is imported, before a scenario names it (as Gymnasium's ``register``).

Built in: ``paper`` (eq. (1), (4), (5), ``paper.py``) and ``kinematic`` (``kinematic.py``).
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import KINDS, ObservationKind, observation_factory, register
from .slots import Slots, table_slots, truth_slots

for _module in pkgutil.iter_modules(__path__):  # every kind of this package registers itself
    if _module.name not in ("base", "slots"):
        importlib.import_module(f"{__name__}.{_module.name}")

__all__ = ["KINDS", "ObservationKind", "Slots", "observation_factory", "register", "table_slots", "truth_slots"]
