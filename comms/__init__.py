"""Who hears whom, when: beacons, channel models, latency, neighbour tables, metrics.

Arrays in (positions, speeds, lanes, time), arrays out (deliveries, tables). Knows
nothing of the env, PettingZoo or scenarios.
"""

from .channel import MODELS, Bernoulli, Channel, GilbertElliott, LogDistance, Nakagami, WinnerB1, make_channel
from .graph import components, delivered_graph, reachable
from .links import links_in_range
from .metrics import Metrics
from .network import Network
from .table import NeighbourTable

__all__ = ["MODELS", "Bernoulli", "Channel", "GilbertElliott", "LogDistance", "Metrics", "Nakagami",
           "NeighbourTable", "Network", "WinnerB1", "components", "delivered_graph", "links_in_range",
           "make_channel", "reachable"]
