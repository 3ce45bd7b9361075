"""Who hears whom, when: beacons, channel models, latency, neighbour tables, metrics.

Arrays in (positions, speeds, lanes, time), arrays out (deliveries, tables). Knows
nothing of the env, PettingZoo or scenarios.
"""

from pathlib import Path

from ._cache import drop_stale

drop_stale(Path(__file__).parent, [Path(__file__).parent])  # before any module compiles or loads

# ruff: noqa: E402 (the imports below come after the cache check)
from .channels import MODELS, Bernoulli, Channel, GilbertElliott, LogDistance, Nakagami, WinnerB1, make_channel
from .graph import components, delivered_graph, reachable
from . import load, window
from .links import links_in_range
from .load import ChannelLoad, ReactiveDcc
from .metrics import Metrics
from .network import Network
from .table import NeighbourTable

__all__ = ["MODELS", "Bernoulli", "Channel", "ChannelLoad", "GilbertElliott", "LogDistance", "Metrics", "Nakagami",
           "NeighbourTable", "Network", "ReactiveDcc", "WinnerB1", "components", "delivered_graph", "links_in_range",
           "load", "make_channel", "reachable", "window"]
