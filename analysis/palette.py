"""Colours of robots: one hue family per stage, one shade per state within it, grey asleep.

A state label means different things in different stages, so colour depends on the pair
(stage, state): each stage gets its own family (blues, oranges, purples, greens, reds ...)
and its states the family's shades in order of first appearance. Labels that differ only by
a trailing number (a decision ``d3``, a role ``r17``) share one shade, so the legend stays
short. Robots in a group state are coloured by their group instead (groups told apart).
Shared by the animation and the browser replay, so both look alike.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from analysis.frames import RunFrames

__all__ = ["DORMANT", "GROUP_COLOURS", "GroupColours", "Palette", "state_class"]

#: Hue families (stage k takes family k), shades alternating dark and light so neighbours differ.
FAMILIES: tuple[tuple[str, ...], ...] = (
    ("#08306b", "#6baed6", "#2171b5", "#c6dbef", "#4292c6"),
    ("#7f2704", "#fdae6b", "#e6550d", "#fee6ce", "#fd8d3c"),
    ("#3f007d", "#bcbddc", "#6a51a3", "#efedf5", "#9e9ac8"),
    ("#00441b", "#a1d99b", "#238b45", "#e5f5e0", "#74c476"),
    ("#67000d", "#fc9272", "#cb181d", "#fee0d2", "#fb6a4a"),
    ("#543005", "#dfc27d", "#8c510a", "#f6e8c3", "#bf812d"),
)

#: Grey of robots that sleep (not started yet).
DORMANT = "#b0b0b0"

#: Distinct colours for groups (cycled), far from any one stage family.
GROUP_COLOURS: tuple[str, ...] = (
    "#e41a1c",
    "#377eb8",
    "#4daf4a",
    "#984ea3",
    "#ff7f00",
    "#a65628",
    "#f781bf",
    "#1b9e77",
    "#d95f02",
    "#7570b3",
    "#e7298a",
    "#66a61e",
    "#e6ab02",
    "#17becf",
)

_NUMBER = re.compile(r"\d+$")


def state_class(label: str) -> str:
    """The legend's name for a state label: no ``stage:`` prefix, ``#`` for a trailing number."""
    base = label.rpartition(":")[2]
    return _NUMBER.sub("#", base) if _NUMBER.search(base) and base[:1].isalpha() else base


def hex_rgb(colour: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` as an RGB triple."""
    c = colour.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


@dataclass(frozen=True)
class Palette:
    """Colour of every (stage, state) pair of a run, and each stage's legend.

    Attributes
    ----------
    table : ndarray of str, shape (stages, states)
        Hex colour of a robot in stage code s and state code k.
    legends : list of list of (name, colour)
        Per stage code, its state classes in order of first appearance.
    grouped : ndarray of bool, shape (states,)
        State codes whose robots take their group's colour.
    """

    table: np.ndarray
    legends: list[list[tuple[str, str]]]
    grouped: np.ndarray

    @classmethod
    def build(
        cls,
        frames: RunFrames,
        group_states: tuple[str, ...] = ("in-group",),
        names: Mapping[str, str] | None = None,
    ) -> Palette:
        """The palette of a run's frames.

        ``names`` renames state classes in the legend (``{"d#": "deciding"}``).
        """
        names = dict(names or {})
        n_stage, n_state = len(frames.stage_names), len(frames.state_labels)
        table = np.full((max(n_stage, 1), max(n_state, 1)), DORMANT, dtype=object)
        legends: list[list[tuple[str, str]]] = [[] for _ in range(max(n_stage, 1))]
        grouped = np.array([s in group_states for s in frames.state_labels], dtype=bool)
        pairs = frames.stages.astype(np.int64) * max(n_state, 1) + frames.states
        # order of first appearance over time, then robot: stable across runs of one config
        _, first = np.unique(pairs.ravel(), return_index=True)
        ordered = pairs.ravel()[np.sort(first)]
        shades: dict[tuple[int, str], str] = {}
        for pair in ordered.tolist():
            s, k = divmod(pair, max(n_state, 1))
            label = frames.state_labels[k]
            cls_name = state_class(label)
            if cls_name in ("dormant", ""):
                colour = DORMANT
            else:
                family = FAMILIES[s % len(FAMILIES)]
                key = (s, cls_name)
                if key not in shades:
                    used = sum(1 for (ss, _) in shades if ss == s)
                    shades[key] = family[used % len(family)]
                colour = shades[key]
            table[s, k] = colour
            shown = names.get(cls_name, cls_name)
            entry = (shown + (" (by group)" if grouped[k] else ""), colour)
            if entry not in legends[s]:
                legends[s].append(entry)
        return cls(table=table, legends=legends, grouped=grouped)

    def colours(self, stages: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Hex colour per robot, for one snapshot's stage and state codes."""
        return self.table[stages, states]


class GroupColours:
    """Colours of groups (components of the link graph among grouped robots) over time.

    A group keeps its colour while it lives; it is known by its smallest member, and a new
    group takes a colour no living group has. Call :meth:`apply` frame after frame.
    """

    def __init__(self) -> None:
        self.colour: dict[int, str] = {}

    def apply(
        self, colours: np.ndarray, grouped: np.ndarray, links: Iterable[tuple[int, int]]
    ) -> None:
        """Overwrite ``colours[i]`` of each grouped robot in a group of two or more."""
        if not grouped.any():
            return
        parent = list(range(len(grouped)))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for u, v in links:
            if grouped[u] and grouped[v]:
                a, b = root(u), root(v)
                parent[max(a, b)] = min(a, b)
        members: dict[int, list[int]] = {}
        for i in np.flatnonzero(grouped).tolist():
            members.setdefault(root(i), []).append(i)
        alive = {r for r, m in members.items() if len(m) > 1}
        self.colour = {r: c for r, c in self.colour.items() if r in alive}
        for r in sorted(alive):
            if r not in self.colour:
                used = set(self.colour.values())
                free = [c for c in GROUP_COLOURS if c not in used] or list(GROUP_COLOURS)
                self.colour[r] = free[r % len(free)]
            for i in members[r]:
                colours[i] = self.colour[r]
