"""networkx at the boundary: the links delivered in the last step as a graph, and helpers."""

from __future__ import annotations

import networkx as nx


def delivered_graph(last_links, names=None) -> nx.DiGraph:
    """Directed sender -> receiver graph with ``distance`` [m] and ``latency`` [s] on each edge."""
    s, r, d, lat = last_links
    g = nx.DiGraph()
    label = (lambda i: names[i]) if names is not None else int
    g.add_edges_from((label(a), label(b), {"distance": float(dd), "latency": float(ll)})
                     for a, b, dd, ll in zip(s.tolist(), r.tolist(), d.tolist(), lat.tolist()))
    return g


def components(graph: nx.DiGraph) -> list[set]:
    """Groups of vehicles connected by links in either direction."""
    return [set(c) for c in nx.weakly_connected_components(graph)]


def reachable(graph: nx.DiGraph, source, hops: int) -> set:
    """Vehicles a message from ``source`` reaches within ``hops`` relays."""
    return set(nx.single_source_shortest_path_length(graph, source, cutoff=hops)) - {source}
