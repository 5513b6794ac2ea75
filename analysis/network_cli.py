"""``swarm-des network generate|stats|plot``: triangle-grid network tools."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import networkx as nx

from analysis.topology import topology_stats
from swarm_des.errors import ConfigError
from swarm_des.graph_files import is_graph_file, read_graph_file
from swarm_des.networks import (
    check_network_path,
    generate_network,
    load_network,
    write_network,
)
from swarm_des.rundata import load_run
from swarm_des.scenario import Command

__all__ = ["NetworkCommand"]


class NetworkCommand(Command):
    """Generate random triangle-grid networks, print their topology, plot them."""

    name = "network"
    help = "networks: generate triangle grids; stats and plot of a network, graph or run"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
        gen = sub.add_parser("generate", help="grow a random network and write it")
        gen.add_argument("--size", type=int, required=True, help="number of nodes")
        gen.add_argument("--seed", type=int, default=0, help="seed (default 0)")
        gen.add_argument("-o", "--output", type=Path, required=True, help="file to write")
        stats = sub.add_parser("stats", help="topology record of a network")
        stats.add_argument("network", help=_WHAT)
        stats.add_argument("--json", action="store_true", help="print JSON")
        plot = sub.add_parser("plot", help="draw a network to a PNG")
        plot.add_argument("network", help=_WHAT)
        for p in (stats, plot):
            p.add_argument(
                "--at",
                type=float,
                help="of a run folder: the graph at time T (default: its last snapshot)",
            )
            p.add_argument(
                "--layer",
                choices=("range", "link"),
                default="range",
                help="of a run folder: range graph or declared links (default range)",
            )
        plot.add_argument("-o", "--output", type=Path, required=True, help="PNG to write")
        plot.add_argument("--source", type=int, default=0, help="gradient source (default 0)")
        plot.add_argument("--labels", action="store_true", help="draw node ids")

    def run(self, args: argparse.Namespace) -> int:
        if args.action == "generate":
            if args.seed < 0:
                raise ConfigError(f"--seed: must be >= 0; got {args.seed}")
            if args.size < 1:
                raise ConfigError(f"--size: must be >= 1; got {args.size}")
            output = check_network_path(args.output, args.size)  # before the work
            net = generate_network(args.size, seed=args.seed, progress=_report)
            write_network(net, output)
            print(f"wrote {output} ({net.size} nodes, {len(net.edges())} edges)")
            return 0
        graph = _graph(args)
        if args.action == "stats":
            record = topology_stats(graph).to_dict()
            record = {"network": args.network, **record}
            if args.json:
                print(json.dumps(_jsonable(record), sort_keys=True))
            else:
                width = max(map(len, record))
                for key, value in record.items():
                    print(f"{key:<{width}}  {value}")
            return 0
        from analysis.plots import plot_network, save_figure  # matplotlib only when plotting

        size = graph.number_of_nodes()
        if not 0 <= args.source < size:
            raise ConfigError(f"--source: must be a node 0..{size - 1}; got {args.source}")
        _check_picture_path(args.output)
        ax = plot_network(graph, color_by="gradient", source=args.source, labels=args.labels)
        try:
            save_figure(ax, str(args.output))
        except OSError as exc:
            raise ConfigError(f"-o {args.output}: cannot write: {exc.strerror or exc}") from None
        except ValueError as exc:  # matplotlib: "Format 'xyz' is not supported (...)"
            raise ConfigError(f"-o {args.output}: {exc}") from None
        print(f"wrote {args.output}")
        return 0


_WHAT = "shipped name (e.g. 30-1), network or graph file, or a run folder (--out)"


def _graph(args: argparse.Namespace) -> nx.Graph:
    """The graph ``args.network`` names: a run folder's at ``--at``, a graph file, a network."""
    spec = Path(args.network)
    if spec.is_dir():
        run = load_run(spec)
        t = float(run.times[-1]) if args.at is None and len(run.times) else args.at
        if t is None:
            raise ConfigError(f"--at: {spec} has no snapshots; give a time")
        g = run.graph_at(t, args.layer)
        for _, data in g.nodes(data=True):
            if "x" in data:
                data["pos"] = (data["x"], data["y"])
        return g
    if args.at is not None:
        raise ConfigError("--at: only for a run folder")
    if is_graph_file(spec):
        return read_graph_file(spec)
    return load_network(args.network).to_graph()


def _report(placed: int, size: int) -> None:
    """Progress of a large network on stderr (small ones finish before the first call)."""
    end = "\n" if placed == size else "\r"
    print(f"[swarm-des] {placed} of {size} nodes", end=end, file=sys.stderr, flush=True)


def _check_picture_path(path: Path) -> None:
    """Refuse a missing folder before drawing (the format is checked by matplotlib)."""
    if not path.parent.is_dir():
        raise ConfigError(f"-o {path}: folder {path.parent} does not exist")


def _jsonable(record: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in record.items()}
