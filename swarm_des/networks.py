"""Triangle-grid networks: coordinates, the random generator, file I/O and robot placement.

A node of a triangle-grid network is a cell ``(x, y)`` of integers on a skewed lattice: the
x axis points right and the y axis 60 degrees counter-clockwise from it, with spacing 1.
Two cells are neighbours when their difference is one of the six :data:`NEIGHBOUR_OFFSETS`,
so every edge has Euclidean length 1 and the next-closest cells are sqrt(3) apart.

The network file format (one ``x y`` line per node, line i = node i, N taken from the file
name ``<N>-<k>``) is read strictly: any malformed input raises
:class:`~swarm_des.errors.DataFileError` naming the file and the (1-based) line.

Examples
--------
>>> net = load_network("30-1")
>>> net.size, len(net.edges())
(30, 55)
>>> placement = place_network(net)
>>> placement.positions.shape
(30, 2)
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import networkx as nx
import numpy as np

from swarm_des.errors import ConfigError, DataFileError
from swarm_des.resources import BYTES_PER_NODE, check_memory

if TYPE_CHECKING:  # the kernel's config is only needed to build a config on request
    from swarm_des.config import SwarmConfig

Cell = tuple[int, int]

#: The six neighbour offsets in the reference's fixed order (the growth rule depends on it).
NEIGHBOUR_OFFSETS: tuple[Cell, ...] = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1))

_SQRT3 = math.sqrt(3.0)
_NAME_RE = re.compile(r"^(\d+)-(\d+)$")
_LINE_RE = re.compile(r"^\s*(-?\d+)\s+(-?\d+)\s*$")


def grid_neighbours(cell: Cell) -> tuple[Cell, ...]:
    """Return the six neighbour cells of ``cell`` in the fixed reference order.

    Examples
    --------
    >>> grid_neighbours((0, 0))
    ((1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1))
    """
    x, y = cell
    return tuple((x + dx, y + dy) for dx, dy in NEIGHBOUR_OFFSETS)


def grid_adjacent(a: Cell, b: Cell) -> bool:
    """Whether two cells are grid neighbours (``|dx|+|dy| = 1`` or ``dx*dy = -1``)."""
    dx, dy = a[0] - b[0], a[1] - b[1]
    return abs(dx) + abs(dy) == 1 or dx * dy == -1


def to_cartesian(cells: Iterable[Cell]) -> np.ndarray:
    """Cartesian positions ``(x + y/2, y*sqrt(3)/2)`` of cells, as an ``(N, 2)`` array.

    Examples
    --------
    >>> to_cartesian([(0, 1)]).round(3).tolist()
    [[0.5, 0.866]]
    """
    arr = np.array(list(cells), dtype=float).reshape(-1, 2)
    return np.column_stack((arr[:, 0] + 0.5 * arr[:, 1], arr[:, 1] * (_SQRT3 / 2.0)))


@dataclass(frozen=True)
class TrigridNetwork:
    """A network of cells on the triangle grid; node id = index in ``cells``.

    Parameters
    ----------
    cells : tuple of (int, int)
        Cell of every node, in growth order (node 0 first).
    name : str
        Name such as ``"30-1"``; empty for unnamed networks.
    """

    cells: tuple[Cell, ...]
    name: str = ""

    @property
    def size(self) -> int:
        """Number of nodes."""
        return len(self.cells)

    def positions(self) -> np.ndarray:
        """Cartesian positions at unit spacing, ``(N, 2)``."""
        return to_cartesian(self.cells)

    def edges(self) -> list[tuple[int, int]]:
        """Sorted edge list ``(i, j)`` with ``i < j``."""
        index = {c: i for i, c in enumerate(self.cells)}
        out = []
        for i, c in enumerate(self.cells):
            for q in grid_neighbours(c):
                j = index.get(q)
                if j is not None and j > i:
                    out.append((i, j))
        return sorted(out)

    def to_graph(self) -> nx.Graph:
        """Undirected graph with node attributes ``pos`` (Cartesian) and ``cell``."""
        g = nx.Graph(name=self.name)
        pos = self.positions()
        for i, c in enumerate(self.cells):
            g.add_node(i, pos=(float(pos[i, 0]), float(pos[i, 1])), cell=c)
        g.add_edges_from(self.edges())
        return g


def _as_generator(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def generate_network(
    size: int,
    seed: int | np.random.Generator,
    *,
    name: str = "",
    progress: Callable[[int, int], None] | None = None,
) -> TrigridNetwork:
    """Grow a random connected network by the reference's Eden-type rule.

    Starting from ``(0, 0)``, each step picks a frontier cell uniformly (not weighted by
    contacts), places it, and appends its unseen neighbours to the frontier in the fixed
    neighbour order.

    Parameters
    ----------
    size : int
        Number of nodes, at least 1.
    seed : int or numpy.random.Generator
        Seed of the only random stream used.
    name : str, optional
        Name to attach to the result.
    progress : callable, optional
        ``progress(placed, size)``, called after every 2**18 nodes (large sizes take
        minutes: about 20 us per node).

    Returns
    -------
    TrigridNetwork

    Examples
    --------
    >>> generate_network(5, seed=1).size
    5
    """
    if not isinstance(size, int) or isinstance(size, bool) or size < 1:
        raise ConfigError(f"size: must be an integer >= 1, got {size!r}")
    check_memory("size", size, BYTES_PER_NODE)
    rng = _as_generator(seed)
    placed: list[Cell] = [(0, 0)]
    seen: set[Cell] = {(0, 0)}
    frontier: list[Cell] = list(grid_neighbours((0, 0)))
    seen.update(frontier)
    chunk = 1 << 18  # progress between chunks keeps the per-node loop as it was
    for done in range(0, size - 1, chunk):
        for _ in range(min(chunk, size - 1 - done)):
            cell = frontier.pop(int(rng.integers(len(frontier))))
            placed.append(cell)
            for q in grid_neighbours(cell):
                if q not in seen:  # membership test only; order comes from the lists
                    seen.add(q)
                    frontier.append(q)
        if progress is not None:
            progress(len(placed), size)
    return TrigridNetwork(tuple(placed), name)


def _expected_size(path: Path) -> int | None:
    stem = path.name[:-4] if path.name.endswith(".txt") else path.name
    m = _NAME_RE.match(stem)
    return int(m.group(1)) if m else None


def parse_network(text: str, path: str | Path = "<string>") -> TrigridNetwork:
    """Parse network text strictly; see :func:`read_network` for the rules.

    Raises
    ------
    DataFileError
        On a bad line, a duplicate cell, a disconnected network or an empty file.
    """
    path = Path(path)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # the final newline ends the last line, it does not start a new one
    if not lines:
        raise DataFileError(f"{path}:1: empty network file")
    cells: list[Cell] = []
    first_line: dict[Cell, int] = {}
    for lineno, line in enumerate(lines, start=1):
        m = _LINE_RE.match(line)
        if m is None:
            raise DataFileError(f"{path}:{lineno}: expected two integers 'x y', got {line!r}")
        cell = (int(m.group(1)), int(m.group(2)))
        if cell in first_line:
            raise DataFileError(
                f"{path}:{lineno}: duplicate cell {cell} (first on line {first_line[cell]})"
            )
        first_line[cell] = lineno
        cells.append(cell)
    net = TrigridNetwork(tuple(cells), _display_name(path))
    _check_connected(net, path)
    return net


def _display_name(path: Path) -> str:
    return path.name[:-4] if path.name.endswith(".txt") else path.name


def _check_connected(net: TrigridNetwork, path: Path) -> None:
    g = nx.Graph()
    g.add_nodes_from(range(net.size))
    g.add_edges_from(net.edges())
    reached = nx.node_connected_component(g, 0)
    if len(reached) != net.size:
        first = min(set(range(net.size)) - reached)
        raise DataFileError(
            f"{path}:{first + 1}: network is disconnected: node {first} at {net.cells[first]} "
            f"is not reachable from node 0 ({len(reached)} of {net.size} nodes reachable)"
        )


def read_network(path: str | Path) -> TrigridNetwork:
    """Read a network file strictly.

    Each line must be two integers separated by whitespace; a missing final newline is
    accepted. If the file name has the form ``<N>-<k>`` (optionally ``.txt``), N must equal the
    number of lines.

    Parameters
    ----------
    path : str or Path
        File to read.

    Returns
    -------
    TrigridNetwork

    Raises
    ------
    DataFileError
        Naming the file and line: bad line, duplicate cell, disconnected network, or a name
        whose N differs from the number of nodes.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{path}:1: not an ASCII network file ({exc.reason})") from exc
    except OSError as exc:
        raise DataFileError(f"{path}:0: cannot read network file: {exc.strerror}") from exc
    net = parse_network(text, path)
    expected = _expected_size(path)
    if expected is not None and expected != net.size:
        raise DataFileError(
            f"{path}:{net.size}: name says {expected} nodes but the file has {net.size} lines"
        )
    return net


def format_network(net: TrigridNetwork) -> str:
    """The file text of a network: ``x y`` per line, every line ending with a newline."""
    return "".join(f"{x} {y}\n" for x, y in net.cells)


def check_network_path(path: str | Path, size: int) -> Path:
    """Where a ``size``-node network given ``path`` goes; refuse what cannot work.

    Checked before a network is grown, so a bad destination costs nothing. An existing
    folder gets the next free ``<size>-<k>.txt`` in it. A file name of the form
    ``<N>-<k>`` must say ``size``, because :func:`read_network` rejects any other.

    Raises
    ------
    DataFileError
        For a missing parent folder, a parent that is not a folder, or a name whose N is
        not ``size``.
    """
    path = Path(path)
    if path.is_dir():
        return next_free_path(path, size)
    parent = path.parent
    if not parent.is_dir():
        why = "does not exist" if not parent.exists() else "is not a folder"
        raise DataFileError(f"{path}: cannot write network: folder {parent} {why}")
    expected = _expected_size(path)
    if expected is not None and expected != size:
        raise DataFileError(
            f"{path}: name says {expected} nodes but the network has {size}; "
            f"name it {size}-<k>.txt (read_network checks the name)"
        )
    return path


def write_network(net: TrigridNetwork, path: str | Path) -> Path:
    """Write ``net`` to ``path`` atomically (temporary file beside it, then rename).

    Raises
    ------
    DataFileError
        If the file cannot be written (the message names path and reason); no temporary
        file is left behind.
    """
    path = Path(path)
    if path.is_dir():
        raise DataFileError(f"{path}: cannot write network: it is a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise DataFileError(f"{path}: cannot write network: {exc.strerror}") from None
    try:
        os.fchmod(fd, 0o644)
        with os.fdopen(fd, "w", encoding="ascii") as fh:
            fh.write(format_network(net))
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp)
        raise DataFileError(f"{path}: cannot write network: {exc.strerror}") from None
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def next_free_path(folder: str | Path, size: int, *, suffix: str = ".txt") -> Path:
    """``folder/<size>-<k><suffix>`` with the smallest k >= 1 not yet taken."""
    folder = Path(folder)
    k = 1
    while (folder / f"{size}-{k}{suffix}").exists():
        k += 1
    return folder / f"{size}-{k}{suffix}"


def _shipped_dir() -> Any:
    return resources.files("swarm_des.data") / "trigrid_networks"


def shipped_networks() -> tuple[str, ...]:
    """Names of the networks shipped with the package, sorted by (N, k)."""
    names = [p.name[:-4] for p in _shipped_dir().iterdir() if p.name.endswith(".txt")]
    return tuple(sorted(names, key=lambda n: tuple(int(v) for v in n.split("-"))))


def load_network(name_or_path: str | Path) -> TrigridNetwork:
    """Load a shipped network by name (``"100-1"``) or a network file by path.

    Raises
    ------
    DataFileError
        If the name is neither a shipped network nor an existing file, or the file is bad.
    """
    text = str(name_or_path)
    if _NAME_RE.match(text):
        res = _shipped_dir() / f"{text}.txt"
        if res.is_file():
            with resources.as_file(res) as p:
                net = read_network(p)
            return TrigridNetwork(net.cells, text)
    path = Path(name_or_path)
    if not path.is_file():
        raise DataFileError(
            f"{path}:0: no such network file, and not a shipped network "
            f"(shipped: {', '.join(shipped_networks()[:6])}, ...)"
        )
    return read_network(path)


# ---- placement ------------------------------------------------------------------------


@dataclass(frozen=True)
class Placement:
    """Robot positions that realise a graph as the communication range graph.

    Attributes
    ----------
    positions : numpy.ndarray
        ``(N, 2)`` positions inside the arena; row i is robot i.
    comm_range : float
        Range for which the pairs within range are exactly the graph's edges.
    arena : tuple of float
        Arena size ``(width, height)`` that holds every robot with a margin.
    graph : networkx.Graph
        The graph, with ``pos`` set to the placed positions.
    """

    positions: np.ndarray
    comm_range: float
    arena: tuple[float, float]
    graph: nx.Graph

    def swarm_config(self, *, awake: bool = False, **overrides: Any) -> SwarmConfig:
        """A :class:`~swarm_des.config.SwarmConfig` with robots, arena and ranges set.

        Sensing range equals communication range, so what a robot senses is what it can
        talk to. With ``awake`` every robot starts at t = 0 (no dormant timers), as the
        stages that run on a fixed network assume. ``overrides`` replace any field (for
        example ``radio=...``).
        """
        from swarm_des.config import SwarmConfig  # the kernel config, only when asked for

        fields: dict[str, Any] = {
            "robots": len(self.positions),
            "arena": self.arena,
            "comm_range": self.comm_range,
            "sensing_range": self.comm_range,
        }
        if awake:
            fields["dormant"] = (0.0, 0.0)
        fields.update(overrides)
        return SwarmConfig(**fields)


def _fit_into_arena(pos: np.ndarray, margin: float) -> tuple[np.ndarray, tuple[float, float]]:
    lo = pos.min(axis=0)
    span = pos.max(axis=0) - lo
    shifted = pos - lo + margin
    return shifted, (float(span[0] + 2 * margin), float(span[1] + 2 * margin))


def place_network(
    net: TrigridNetwork, *, spacing: float = 0.52, comm_range: float = 0.65
) -> Placement:
    """Place robots on a triangle-grid network so that exactly grid neighbours are in range.

    Grid neighbours end up ``spacing`` apart and the next-closest cells ``sqrt(3)*spacing``,
    so the range must satisfy ``spacing <= comm_range < sqrt(3)*spacing`` (0.52 and 0.65 do:
    0.65 < 0.9007).

    Raises
    ------
    ConfigError
        If ``comm_range`` does not separate neighbours from non-neighbours.
    """
    if not spacing > 0 or not (spacing * (1 + 1e-9) <= comm_range < _SQRT3 * spacing * (1 - 1e-9)):
        raise ConfigError(
            f"comm_range: must satisfy spacing <= comm_range < sqrt(3)*spacing, got "
            f"spacing={spacing!r}, comm_range={comm_range!r} (hint: 0.52 and 0.65)"
        )
    pos, arena = _fit_into_arena(net.positions() * spacing, margin=comm_range)
    g = net.to_graph()
    for i in g.nodes:
        g.nodes[i]["pos"] = (float(pos[i, 0]), float(pos[i, 1]))
    return Placement(pos, float(comm_range), arena, g)


def place_graph(graph: nx.Graph, *, comm_range: float = 0.65) -> Placement:
    """Place robots so that the range graph equals ``graph`` (which carries ``pos``).

    The positions are scaled so that the midpoint between the longest edge and the shortest
    non-edge maps to ``comm_range``. A random geometric graph always qualifies.

    Parameters
    ----------
    graph : networkx.Graph
        Connected graph with nodes ``0..N-1`` and a ``pos`` attribute on every node.
    comm_range : float
        Communication range to use.

    Raises
    ------
    ConfigError
        If the graph is disconnected, its nodes are not ``0..N-1``, a position is missing, or
        no single range separates its edges from its non-edges.
    """
    n = graph.number_of_nodes()
    if n == 0 or sorted(graph.nodes) != list(range(n)):
        raise ConfigError(
            "graph: nodes must be the integers 0..N-1 "
            "(hint: networkx.convert_node_labels_to_integers)"
        )
    if not nx.is_connected(graph):
        raise ConfigError("graph: must be connected")
    try:
        raw = np.array([graph.nodes[i]["pos"] for i in range(n)], dtype=float).reshape(n, 2)
    except KeyError as exc:
        raise ConfigError("graph: every node needs a 'pos' attribute (x, y)") from exc
    threshold = _separating_range(graph, raw)
    scale = comm_range / threshold
    pos, arena = _fit_into_arena(raw * scale, margin=comm_range)
    g = nx.Graph(graph)
    for i in range(n):
        g.nodes[i]["pos"] = (float(pos[i, 0]), float(pos[i, 1]))
    return Placement(pos, float(comm_range), arena, g)


def _separating_range(graph: nx.Graph, pos: np.ndarray) -> float:
    n = len(pos)
    dist = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(axis=-1))
    adj = nx.to_numpy_array(graph, nodelist=range(n), dtype=bool)
    upper = np.triu(np.ones((n, n), dtype=bool), k=1)
    longest_edge = float(dist[adj & upper].max()) if n > 1 else 1.0
    non_edges = dist[~adj & upper]
    shortest_gap = float(non_edges.min()) if non_edges.size else 2.0 * longest_edge
    # the margin on both sides keeps float round-off of the kernel's distance test harmless
    if not longest_edge < shortest_gap * (1 - 1e-6) or longest_edge <= 0:
        raise ConfigError(
            f"graph: no communication range yields exactly its edges (longest edge "
            f"{longest_edge:.6g} >= shortest non-edge {shortest_gap:.6g})"
        )
    return 0.5 * (longest_edge + shortest_gap)


def placement_for(network: TrigridNetwork | nx.Graph, **kwargs: Any) -> Placement:
    """Dispatch to :func:`place_network` or :func:`place_graph` by type."""
    if isinstance(network, TrigridNetwork):
        return place_network(network, **kwargs)
    return place_graph(network, **kwargs)


def random_geometric_network(
    size: int, seed: int | np.random.Generator, *, radius: float | None = None
) -> nx.Graph:
    """A connected random geometric graph in the unit square with ``pos`` (resampled until
    connected), for property tests beyond the triangle grid.

    Parameters
    ----------
    size : int
        Number of nodes (>= 1).
    seed : int or numpy.random.Generator
        Seed of the positions.
    radius : float, optional
        Connection radius; default ``1.8 * sqrt(log(size+1)/size)``.
    """
    if size < 1:
        raise ConfigError(f"size: must be >= 1, got {size!r}")
    rng = _as_generator(seed)
    r = radius if radius is not None else min(1.5, 1.8 * math.sqrt(math.log(size + 1) / size))
    while True:
        pts = rng.random((size, 2))
        g = nx.random_geometric_graph(size, r, pos={i: tuple(p) for i, p in enumerate(pts)})
        if nx.is_connected(g):
            return g
