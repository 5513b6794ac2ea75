"""Graphs from files for ``--network``: GraphML (with positions) and edge lists.

A GraphML file gives each node's position as ``x`` and ``y`` attributes (as a run folder's
``final_graph.graphml`` does) or as one ``pos`` attribute ``"x,y"``. An edge list (``.edges``,
``.edgelist``: ``u v`` per line; ``.csv``: ``u,v`` with an optional header) has no positions, so
the nodes are laid out by a seeded spring layout; either way the robots are then placed so
that their range graph is exactly the file's graph (:func:`swarm_des.networks.place_graph`),
which fails with a clear error when no single range can realise it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import networkx as nx
import numpy as np

from swarm_des.errors import DataFileError

__all__ = ["GRAPH_SUFFIXES", "is_graph_file", "read_graph_file"]

#: File name endings read as graphs rather than triangle-grid networks.
GRAPH_SUFFIXES = (".graphml", ".edges", ".edgelist", ".csv")


def is_graph_file(spec: str | Path) -> bool:
    """Whether ``--network SPEC`` names a GraphML or edge-list file."""
    return Path(spec).suffix.lower() in GRAPH_SUFFIXES


def _relabel(graph: nx.Graph, path: Path) -> nx.Graph:
    try:
        nodes = sorted(int(v) for v in graph.nodes)
    except (TypeError, ValueError):
        raise DataFileError(f"{path}:0: node ids must be integers 0..N-1") from None
    if nodes != list(range(len(nodes))):
        raise DataFileError(f"{path}:0: node ids must be the integers 0..{len(nodes) - 1}")
    return nx.relabel_nodes(graph, {v: int(v) for v in graph.nodes})


def _read_graphml(path: Path) -> nx.Graph:
    try:
        g = nx.Graph(nx.read_graphml(path))
    except Exception as exc:  # networkx raises several types for a malformed file
        raise DataFileError(f"{path}:0: not a GraphML graph: {exc}") from None
    g = _relabel(g, path)
    for i, data in g.nodes(data=True):
        if "x" in data and "y" in data:
            pos = (float(data["x"]), float(data["y"]))
        elif "pos" in data:
            try:
                x, y = (float(v) for v in str(data["pos"]).strip("()[] ").split(","))
            except ValueError:
                raise DataFileError(f"{path}:0: node {i}: pos must be 'x,y'") from None
            pos = (x, y)
        else:
            raise DataFileError(f"{path}:0: node {i} has no x, y (or pos) attribute")
        g.nodes[i].clear()
        g.nodes[i]["pos"] = pos
    return g


def _read_edges(path: Path) -> nx.Graph:
    g = nx.Graph()
    with open(path, encoding="utf-8", newline="") as fh:
        rows = csv.reader(fh) if path.suffix.lower() == ".csv" else (ln.split() for ln in fh)
        for n, row in enumerate(rows, 1):
            if not row or row[0].startswith("#"):
                continue
            try:
                u, v = int(row[0]), int(row[1])
            except (ValueError, IndexError):
                if n == 1:
                    continue  # a header line
                raise DataFileError(f"{path}:{n}: expected two node ids; got {row!r}") from None
            g.add_edge(u, v)
    if not g.number_of_nodes():
        raise DataFileError(f"{path}:0: no edges")
    g = _relabel(g, path)
    # No positions in an edge list: a spring layout with a fixed seed, so a file always gives
    # the same placement.
    layout = nx.spring_layout(g, seed=0)
    for i in g.nodes:
        g.nodes[i]["pos"] = tuple(float(c) for c in np.asarray(layout[i]))
    return g


def read_graph_file(path: str | Path) -> nx.Graph:
    """Read a GraphML or edge-list file into a graph with nodes ``0..N-1`` and ``pos``.

    Raises
    ------
    DataFileError
        If the file is missing or malformed.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}:0: no such graph file")
    if p.suffix.lower() == ".graphml":
        return _read_graphml(p)
    return _read_edges(p)
