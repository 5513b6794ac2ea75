"""Run data for analysis: the tables a run folder holds beside its trace, and :func:`load_run`.

With ``--out DIR`` a run writes, beside ``summary.json``, ``config.toml`` and ``trace.jsonl``:

- ``snapshots.parquet``: long form, one row per robot and snapshot (t, robot, x, y, state,
  stage);
- ``graph.parquet``: the range graph (who can hear whom, at every snapshot) and the declared
  link graph (exactly when it changes) as an edge table of changes (t, u, v, layer, change);
- ``final_graph.graphml``: the last snapshot's graph, positions as ``x``, ``y`` attributes;
- ``messages.parquet`` (with ``--messages``): every message copy's fate.

The simulator writes these as an observer: robots never see any of it.

Examples
--------
>>> from swarm_des.config import SwarmConfig
>>> from swarm_des.simulation import Simulation
>>> sim = Simulation(SwarmConfig(robots=4, snapshot_interval=1.0), lambda i: object(), seed=2)
>>> table = snapshot_table(sim.run(until=2.0))
>>> list(table.columns), len(table)
(['t', 'robot', 'x', 'y', 'state', 'stage'], 8)
"""

from __future__ import annotations

import json
import os
import tempfile
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from swarm_des.errors import DataFileError
from swarm_des.trace import RunResult

__all__ = [
    "FILES",
    "RunData",
    "atomic_write_file",
    "graph_table",
    "load_run",
    "message_table",
    "range_edges",
    "snapshot_table",
    "write_run_data",
]

#: File names of the run data in a run folder.
FILES = {
    "snapshots": "snapshots.parquet",
    "graph": "graph.parquet",
    "final_graph": "final_graph.graphml",
    "messages": "messages.parquet",
}

#: The radio's loss reasons as the message table names them.
OUTCOMES = {
    "delivered": "delivered",
    "loss": "lost",
    "partition": "partitioned",
    "range": "out_of_range",
    "crashed": "crashed",
    "asleep": "asleep",
}

_GRAPH_COLUMNS = ["t", "u", "v", "layer", "change"]


# ---- tables from a run's records ---------------------------------------------------------------


def _stage_lookup(result: RunResult) -> dict[int, tuple[list[float], list[str]]]:
    """Per robot, the times and names of its ``stage_start`` events (missions record them)."""
    out: dict[int, tuple[list[float], list[str]]] = {}
    for e in result.trace:
        if e.kind == "stage_start":
            times, names = out.setdefault(e.robot, ([], []))
            times.append(e.time)
            names.append(str(e.get("stage", "")))
    return out


def snapshot_table(result: RunResult) -> pd.DataFrame:
    """The run's snapshots in long form: one row per (snapshot, robot).

    ``stage`` is the robot's stage at that time: the last ``stage_start`` event it recorded
    at or before the snapshot (missions record them), else the prefix of a ``stage:state``
    label, else empty.
    """
    snaps = result.snapshots
    n = len(snaps[0].states) if snaps else 0
    times = np.repeat([s.time for s in snaps], n)
    pos = np.asarray([p for s in snaps for p in s.positions], dtype=float).reshape(-1, 2)
    states = [st for s in snaps for st in s.states]
    robots = np.tile(np.arange(n, dtype=np.int64), len(snaps))
    stages = [st.partition(":")[0] if ":" in st else "" for st in states]
    starts = _stage_lookup(result)
    snap_times = np.array([s.time for s in snaps])
    for robot, (ts, names) in starts.items():
        if robot < 0 or robot >= n:
            continue
        k = np.searchsorted(np.asarray(ts), snap_times, side="right") - 1
        for row, idx in enumerate(k.tolist()):
            if idx >= 0:
                stages[row * n + robot] = names[idx]
    return pd.DataFrame(
        {
            "t": times.astype(float),
            "robot": robots,
            "x": pos[:, 0],
            "y": pos[:, 1],
            "state": pd.Series(states, dtype="string"),
            "stage": pd.Series(stages, dtype="string"),
        }
    )


def range_edges(positions: np.ndarray, comm_range: float) -> set[tuple[int, int]]:
    """Pairs ``(u, v)``, ``u < v``, within ``comm_range`` of each other.

    The test is the radio's own, ``dx*dx + dy*dy <= range*range``, so the edges equal the
    simulation's range graph at that instant.
    """
    pos = np.asarray(positions, dtype=float)
    if len(pos) < 2:
        return set()
    # The tree finds candidates with a little slack; the exact test then decides, so a
    # pair at the boundary is judged as the radio judges it.
    pairs = cKDTree(pos).query_pairs(comm_range * (1 + 1e-9) + 1e-12, output_type="ndarray")
    d = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    keep = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= comm_range * comm_range
    return {(int(u), int(v)) for u, v in pairs[keep].tolist()}


def graph_table(result: RunResult) -> pd.DataFrame:
    """Edge changes of the range graph (per snapshot) and of the link graph (as they happen).

    Columns ``t, u, v, layer, change``: ``change`` is +1 when the edge ``u < v`` appears in
    ``layer`` (``"range"`` or ``"link"``) at ``t``, -1 when it goes. The graph at ``t`` is the
    sum of the changes at or before ``t`` (:meth:`RunData.graph_at`).
    """
    rows: list[tuple[float, int, int, str, int]] = []
    prev: set[tuple[int, int]] = set()
    r = result.config.comm_range
    for snap in result.snapshots:
        now = range_edges(np.asarray(snap.positions), r)
        rows.extend((snap.time, u, v, "range", -1) for u, v in sorted(prev - now))
        rows.extend((snap.time, u, v, "range", 1) for u, v in sorted(now - prev))
        prev = now
    rows.extend((t, u, v, "link", c) for t, u, v, c in result.links)
    table = pd.DataFrame(rows, columns=_GRAPH_COLUMNS)
    return table.astype({"t": float, "u": "int64", "v": "int64", "layer": "string"}).astype(
        {"change": "int8"}
    )


def message_table(records: Sequence[Any]) -> pd.DataFrame:
    """The message log as a table: one row per copy (a duplicate is a row of its own).

    Columns: ``msg_id, kind, sender, receiver, sent_at, resolved_at`` (delivery or loss
    time), ``delivered_at`` (NaN unless delivered), ``outcome`` (delivered, lost,
    partitioned, out_of_range, crashed, asleep), ``duplicate``.
    """
    cols = (
        list(
            zip(
                *[
                    (
                        r.msg_id,
                        r.kind,
                        r.sender,
                        r.receiver,
                        r.sent_at,
                        r.time,
                        r.outcome,
                        r.duplicate,
                    )
                    for r in records
                ],
                strict=True,
            )
        )
        or [[]] * 8
    )
    resolved = np.asarray(cols[5], dtype=float)
    outcome = [OUTCOMES.get(o, o) for o in cols[6]]
    delivered = np.where(np.asarray(outcome, dtype=object) == "delivered", resolved, np.nan)
    return pd.DataFrame(
        {
            "msg_id": np.asarray(cols[0], dtype=np.int64),
            "kind": pd.Series(cols[1], dtype="string"),
            "sender": np.asarray(cols[2], dtype=np.int64),
            "receiver": np.asarray(cols[3], dtype=np.int64),
            "sent_at": np.asarray(cols[4], dtype=float),
            "resolved_at": resolved,
            "delivered_at": delivered.astype(float),
            "outcome": pd.Series(outcome, dtype="string"),
            "duplicate": np.asarray(cols[7], dtype=bool),
        }
    )


def final_graph(result: RunResult) -> nx.Graph:
    """The last snapshot's graph: nodes with ``x, y, state``; edges flagged ``range``/``link``."""
    snap = result.snapshots[-1]
    g = nx.Graph()
    for i, ((x, y), st) in enumerate(zip(snap.positions, snap.states, strict=True)):
        g.add_node(i, x=float(x), y=float(y), state=st)
    ranged = range_edges(np.asarray(snap.positions), result.config.comm_range)
    links = _replay_links(result.links, float("inf"))
    for u, v in sorted(ranged | links):
        g.add_edge(u, v, range=(u, v) in ranged, link=(u, v) in links)
    return g


def _replay_links(log: Sequence[tuple[float, int, int, int]], t: float) -> set[tuple[int, int]]:
    edges: set[tuple[int, int]] = set()
    for when, u, v, change in log:
        if when > t:
            break
        if change > 0:
            edges.add((u, v))
        else:
            edges.discard((u, v))
    return edges


# ---- writing -----------------------------------------------------------------------------------


def atomic_write_file(path: Path, write: Callable[[str], None], suffix: str = ".tmp") -> None:
    """Call ``write(tmp_path)``, then move the file into place (readers never see half).

    ``suffix`` ends the temporary name, for writers that pick the format by extension.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _write_parquet(table: pd.DataFrame, path: Path) -> None:
    atomic_write_file(path, lambda tmp: table.to_parquet(tmp, index=False, engine="pyarrow"))


def write_run_data(out: str | os.PathLike[str], result: RunResult, *, messages: bool) -> list[Path]:
    """Write the run data tables of ``result`` into the folder ``out``; return the paths.

    Parameters
    ----------
    out : path
        The run folder (created if missing).
    result : RunResult
    messages : bool
        Write ``messages.parquet`` (the run must have kept a message log).
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    if result.snapshots:
        p = folder / FILES["snapshots"]
        _write_parquet(snapshot_table(result), p)
        written.append(p)
        p = folder / FILES["final_graph"]
        graph = final_graph(result)
        atomic_write_file(p, lambda tmp: nx.write_graphml(graph, tmp))
        written.append(p)
    p = folder / FILES["graph"]
    _write_parquet(graph_table(result), p)
    written.append(p)
    if messages:
        p = folder / FILES["messages"]
        _write_parquet(message_table(result.messages), p)
        written.append(p)
    return written


# ---- reading -----------------------------------------------------------------------------------


@dataclass
class RunData:
    """A run folder read back for analysis (see :func:`load_run`).

    Attributes
    ----------
    path : Path
    summary : dict
        ``summary.json`` (empty if absent).
    config : dict
        ``config.toml`` as tables (empty if absent).
    snapshots : DataFrame
        Long form: t, robot, x, y, state, stage.
    graph : DataFrame
        Edge changes: t, u, v, layer (``range`` or ``link``), change (+1 or -1).
    messages : DataFrame or None
        The message log, if the run wrote one (``--messages``).
    """

    path: Path
    summary: dict[str, Any]
    config: dict[str, Any]
    snapshots: pd.DataFrame
    graph: pd.DataFrame
    messages: pd.DataFrame | None

    @property
    def robots(self) -> int:
        """Number of robots."""
        n = self.config.get("swarm", {}).get("robots")
        if n is not None:
            return int(n)
        return int(self.snapshots["robot"].max()) + 1 if len(self.snapshots) else 0

    @property
    def times(self) -> np.ndarray:
        """The snapshot times."""
        return np.unique(self.snapshots["t"].to_numpy())

    def snapshot_at(self, t: float) -> pd.DataFrame:
        """The rows of the last snapshot at or before ``t`` (the first one if ``t`` is earlier)."""
        times = self.times
        if not len(times):
            raise DataFileError(f"{self.path}: the run has no snapshots")
        k = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
        rows = self.snapshots[self.snapshots["t"] == times[k]]
        return rows.sort_values("robot")

    def edges_at(self, t: float, layer: str = "range") -> set[tuple[int, int]]:
        """Edges ``(u, v)``, ``u < v``, of ``layer`` (``range`` or ``link``) at time ``t``."""
        if layer not in ("range", "link"):
            raise ValueError(f"RunData.edges_at.layer: must be 'range' or 'link'; got {layer!r}")
        g = self.graph
        rows = g[(g["layer"] == layer) & (g["t"] <= t)]
        total = rows.groupby(["u", "v"])["change"].sum()
        return {(int(u), int(v)) for (u, v), c in total.items() if c > 0}

    def graph_at(self, t: float, layer: str = "range") -> nx.Graph:
        """The ``layer`` graph at time ``t``; nodes carry ``x, y, state, stage`` of the last
        snapshot at or before ``t`` (when the run has snapshots)."""
        g = nx.Graph()
        g.add_nodes_from(range(self.robots))
        if len(self.snapshots):
            snap = self.snapshot_at(t)
            for row in snap.itertuples(index=False):
                g.add_node(
                    int(row.robot),
                    x=float(row.x),
                    y=float(row.y),
                    state=str(row.state),
                    stage=str(row.stage),
                )
        g.add_edges_from(sorted(self.edges_at(t, layer)))
        return g


def _read_parquet(path: Path, required: bool) -> pd.DataFrame | None:
    if not path.is_file():
        if required:
            raise DataFileError(f"{path}:0: missing (was the run written with --out?)")
        return None
    try:
        return pd.read_parquet(path, engine="pyarrow")
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise DataFileError(f"{path}:0: not a parquet table: {exc}") from None


def load_run(path: str | os.PathLike[str]) -> RunData:
    """Read a run folder written with ``--out``.

    Raises
    ------
    DataFileError
        If the folder or its graph table is missing or a file is damaged.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise DataFileError(f"{folder}:0: no such run folder")
    summary: dict[str, Any] = {}
    if (folder / "summary.json").is_file():
        try:
            summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DataFileError(f"{folder / 'summary.json'}:{exc.lineno}: {exc.msg}") from None
    config: dict[str, Any] = {}
    if (folder / "config.toml").is_file():
        try:
            config = tomllib.loads((folder / "config.toml").read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise DataFileError(f"{folder / 'config.toml'}:0: {exc}") from None
    graph = _read_parquet(folder / FILES["graph"], required=True)
    assert graph is not None
    snaps = _read_parquet(folder / FILES["snapshots"], required=False)
    if snaps is None:
        snaps = pd.DataFrame({c: [] for c in ("t", "robot", "x", "y", "state", "stage")})
    messages = _read_parquet(folder / FILES["messages"], required=False)
    return RunData(folder, summary, config, snaps, graph, messages)
