"""Channel models: who receives a beacon, as a probability of the sender-receiver distance.

Every model is a dataclass whose fields are its parameters, each with its allowed range
(``param``); ``@model("name")`` registers it, and ``make_channel(name, **params)`` builds
it, so a model and its parameters are declared once, in its module. A scenario's
``[comms.channel]`` table is passed through as ``params``. Every module of this package
is imported with it, so a new model is a new file here (a model defined elsewhere
registers when its module is imported).

One small interface: ``reception_probability(d_m)`` (the analytic curve, numpy in and
out) and ``receive(d_m, link_keys, rng)`` (one Bernoulli draw per link, from the
model's curve, or from its per-link state for Gilbert-Elliott). A range cut-off
(``range_m``) multiplies every model: beyond it, nothing is received.

Reference parameter values are the public ones of ns-3 and Veins, Sepulcre et al. (IEEE
TVT 2021: WINNER+ B1), Killat & Hartenstein (2009: Nakagami-m) and Blazek & Mecklenbrauker
(IEEE T-ITS 2019: Gilbert-Elliott fitted to 802.11p traces).
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import CHANNELS, MODELS, Channel, UnitDisk, make_channel, model, param

for _module in pkgutil.iter_modules(__path__):  # every model of this package registers itself
    if _module.name != "base":
        importlib.import_module(f"{__name__}.{_module.name}")

from .bernoulli import Bernoulli  # noqa: E402  (each registered above; named here for imports)
from .gilbert_elliott import GilbertElliott  # noqa: E402
from .path_loss import LogDistance, Nakagami, WinnerB1  # noqa: E402

__all__ = ["CHANNELS", "MODELS", "Bernoulli", "Channel", "GilbertElliott", "LogDistance", "Nakagami", "UnitDisk",
           "WinnerB1", "make_channel", "model", "param"]
