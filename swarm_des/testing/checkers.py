"""Ready-made checks of the guarantees of consensus and role assignment.

Each check takes what the observer saw (commit events from the trace, final roles and
views, the radio's counters) and returns ``None`` when the guarantee holds, else a
message that names the robots and times involved. :func:`require` turns the messages
into one assertion, so a property reads as a list of guarantees::

    commits = commits_from_trace(result.trace)
    require(
        check_agreement(commits, live),
        check_integrity(commits),
        check_termination(commits, live, by=60.0),
        watch.check(),
    )

Examples
--------
>>> commits = {0: [(1.5, 2)], 1: [(1.7, 3)]}
>>> print(check_agreement(commits, [0, 1]))
agreement: robots committed different values: 2 by robot 0 (t=1.500000); 3 by robot 1 (t=1.700000)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import networkx as nx

from swarm_des.radio import MessageCounters
from swarm_des.trace import Observer, TraceEvent

__all__ = [
    "CommitWatch",
    "check_agreement",
    "check_counters",
    "check_integrity",
    "check_messages",
    "check_roles",
    "check_termination",
    "check_validity",
    "commits_from_trace",
    "require",
]

Commits = Mapping[int, Sequence[tuple[float, Any]]]


def _robots(ids: Iterable[int], most: int = 8) -> str:
    ids = sorted(ids)
    more = f" and {len(ids) - most} more" if len(ids) > most else ""
    return ", ".join(map(str, ids[:most])) + more


def require(*results: str | None) -> None:
    """Raise one AssertionError with every failure message given (None means it held)."""
    failed = [r for r in results if r is not None]
    if failed:
        raise AssertionError("\n".join(failed))


def commits_from_trace(
    trace: Iterable[TraceEvent], kind: str = "commit", field: str = "decision"
) -> dict[int, list[tuple[float, Any]]]:
    """Every robot's commits ``(time, value)`` from the trace events of ``kind``."""
    found: dict[int, list[tuple[float, Any]]] = {}
    for e in trace:
        if e.kind == kind:
            found.setdefault(e.robot, []).append((e.time, e.get(field)))
    return found


def check_agreement(commits: Commits, robots: Iterable[int]) -> str | None:
    """Agreement: the ``robots`` that committed all committed the same value."""
    first: dict[Any, tuple[int, float]] = {}
    for r in sorted(robots):
        for t, v in commits.get(r, ())[:1]:
            first.setdefault(v, (r, t))
    if len(first) <= 1:
        return None
    parts = [f"{v!r} by robot {r} (t={t:.6f})" for v, (r, t) in sorted(first.items(), key=str)]
    return "agreement: robots committed different values: " + "; ".join(parts)


def check_validity(commits: Commits, options: Mapping[int, Any]) -> str | None:
    """Validity: every committed value is some robot's option.

    ``options[i]`` is robot ``i``'s option (its initial proposal), or a set of them (for
    example every preference it held during the run, for protocols that average).
    """
    allowed: set[Any] = set()
    for value in options.values():
        if isinstance(value, set | frozenset | list | tuple):
            allowed.update(value)
        else:
            allowed.add(value)
    bad = [(t, r, v) for r, cs in commits.items() for t, v in cs if v not in allowed]
    if not bad:
        return None
    t, r, v = min(bad)
    return (
        f"validity: robot {r} committed {v!r} at t={t:.6f}, nobody's option "
        f"(options: {sorted(allowed, key=str)})"
    )


def check_integrity(commits: Commits) -> str | None:
    """Integrity: every robot commits at most once."""
    twice = {r: cs for r, cs in commits.items() if len(cs) > 1}
    if not twice:
        return None
    r = min(twice)
    times = ", ".join(f"{v!r} at t={t:.6f}" for t, v in twice[r])
    return f"integrity: robots {_robots(twice)} committed more than once (robot {r}: {times})"


def check_termination(
    commits: Commits, robots: Iterable[int], *, by: float, verb: str = "committed"
) -> str | None:
    """Termination by ``by``: every one of ``robots`` committed at or before that time
    (``verb`` names the event in the message, e.g. ``"knew it was final"``)."""
    robots = list(robots)
    late = {r: commits[r][0][0] for r in robots if r in commits and commits[r][0][0] > by}
    never = [r for r in robots if r not in commits]
    if not late and not never:
        return None
    parts = []
    if never:
        parts.append(f"robots {_robots(never)} never {verb}")
    if late:
        r = max(late, key=late.__getitem__)
        parts.append(f"robots {_robots(late)} {verb} late (robot {r} at t={late[r]:.6f})")
    return f"termination by t={by:g}: " + "; ".join(parts)


class CommitWatch(Observer):
    """No commit before agreement, checked at the instant of every commit event.

    At each commit, every live robot the committer can still reach through live robots of
    ``graph`` (all live robots without a graph) must hold the committed value as its
    current value (``value_of(sim, i)``); robots that already committed count with their
    commit. Reads the simulation only to check, never to inform robots.

    Parameters
    ----------
    value_of : callable
        ``value_of(sim, i)``: robot ``i``'s current value (its argmax, its choice...).
    graph : networkx.Graph, optional
        The communication graph, to leave out robots that crashes cut off for good.
    kind, field : str
        The trace events of commits and their value's field.
    """

    def __init__(
        self,
        value_of: Callable[[Any, int], Any],
        graph: nx.Graph | None = None,
        *,
        kind: str = "commit",
        field: str = "decision",
    ) -> None:
        self.value_of = value_of
        self.graph = graph
        self.kind = kind
        self.field = field
        self.violations: list[str] = []
        self.commits = 0

    def on_event(self, sim: Any, event: TraceEvent) -> None:
        if event.kind != self.kind:
            return
        self.commits += 1
        value = event.get(self.field)
        live = [i for i, r in enumerate(sim.robots) if not r.crashed]
        if self.graph is not None:
            sub = self.graph.subgraph(live)
            live = (
                sorted(nx.node_connected_component(sub, event.robot)) if event.robot in sub else []
            )
        differ = [i for i in live if self.value_of(sim, i) != value]
        if differ:
            shown = ", ".join(f"{i}: {self.value_of(sim, i)!r}" for i in differ[:8])
            self.violations.append(
                f"no commit before agreement: robot {event.robot} committed {value!r} at "
                f"t={event.time:.6f} while robots {_robots(differ)} held another value ({shown})"
            )

    def check(self) -> str | None:
        """The first violation (and how many there were), or None."""
        if not self.violations:
            return None
        more = f" (and {len(self.violations) - 1} later)" if len(self.violations) > 1 else ""
        return self.violations[0] + more


def check_roles(
    own: Sequence[int], views: Mapping[int, Sequence[int]], out: Iterable[int] = ()
) -> str | None:
    """One-to-one roles with consistent views.

    ``own[i]`` is robot ``i``'s role; ``views[i]`` robot ``i``'s view of everyone's role
    (give only the live robots' views). Roles must be a permutation of ``0..N-1`` and
    every view must equal ``own``.

    ``out`` are robots that crashed. The live robots' views may have released a crashed
    robot's claim (-1: it holds no role, so its role may stay free) or still hold the claim
    it made (it crashed after the assignment settled); the views must agree on which, and
    the roles held (released ones aside) must still be one-to-one.
    """
    n = len(own)
    role = [int(r) for r in own]
    first = min(views) if views else None
    outs = set(out)
    problems = []
    for j in sorted(outs):
        seen = role[j] if first is None else int(views[first][j])
        if seen not in (-1, role[j]):
            problems.append(f"crashed robot {j} holds {seen} in the views, it claimed {role[j]}")
        role[j] = seen
    holders: dict[int, list[int]] = {}
    none = [i for i, r in enumerate(role) if r == -1 and i not in outs]
    if none:
        problems.append(f"live robots {_robots(none)} hold no role")
    for i, r in enumerate(role):
        if r != -1:
            holders.setdefault(r, []).append(i)
    shared = {r: h for r, h in holders.items() if len(h) > 1}
    if shared:
        r = min(shared)
        problems.append(f"role {r} held by robots {_robots(shared[r])}")
        if len(shared) > 1:
            problems[-1] += f" ({len(shared)} roles shared)"
    free = sorted(set(range(n)) - set(holders))
    if len(free) > role.count(-1):  # a robot without a role leaves one free, no more
        problems.append(f"role(s) {_robots(free)} held by nobody")
    bad = [r for r in holders if not 0 <= r < n]
    if bad:
        problems.append(f"roles {sorted(bad)} out of range 0..{n - 1}")
    wrong = {}
    for i, view in views.items():
        diff = [j for j in range(n) if int(view[j]) != role[j]]
        if diff:
            wrong[i] = diff
    if wrong:
        i = min(wrong)
        j = wrong[i][0]
        problems.append(
            f"views of robots {_robots(wrong)} differ from the roles (robot {i} thinks robot "
            f"{j} holds {int(views[i][j])}, it holds {role[j]})"
        )
    return "roles: " + "; ".join(problems) if problems else None


def check_messages(c: MessageCounters) -> str | None:
    """Message accounting: ``copies + duplicated == delivered + lost + in_flight``, the
    loss reasons add up to ``lost``, and per kind the same (and sends add up)."""
    problems = []
    if c.copies + c.duplicated != c.delivered + c.lost + c.in_flight:
        problems.append(
            f"copies {c.copies} + duplicated {c.duplicated} != delivered {c.delivered} + "
            f"lost {c.lost} + in flight {c.in_flight}"
        )
    if c.in_flight < 0:
        problems.append(f"in flight is negative ({c.in_flight})")
    if sum(c.lost_by_reason.values()) != c.lost:
        problems.append(f"loss reasons {c.lost_by_reason} do not add up to lost {c.lost}")
    flight = sum(
        k["copies"] + k["duplicated"] - k["delivered"] - k["lost"] for k in c.by_kind.values()
    )
    if flight != c.in_flight:
        problems.append(f"per kind, {flight} in flight; in total {c.in_flight}")
    sent = sum(k["sent"] for k in c.by_kind.values())
    if sent != c.sent:
        problems.append(f"per kind, {sent} sent; in total {c.sent}")
    return "messages: " + "; ".join(problems) if problems else None


def check_counters(c: MessageCounters) -> None:
    """Assert :func:`check_messages` (the accounting identities of the radio)."""
    require(check_messages(c))
