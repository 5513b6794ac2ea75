"""Properties of consensus and roles written with swarm_des.testing, shared by the
project's property tests and the planted-bug tests (which run them on broken variants)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from protocols.consensus.protocol import ConsensusParams, ConsensusRobot
from protocols.roles.protocol import ClaimLedger, RolesParams, RolesRobot
from swarm_des.config import RadioConfig
from swarm_des.networks import Placement
from swarm_des.schedule import ScheduleSource, load_schedule, save_schedule
from swarm_des.simulation import Simulation
from swarm_des.testing import (
    CommitWatch,
    check_agreement,
    check_integrity,
    check_messages,
    check_roles,
    check_termination,
    check_validity,
    commits_from_trace,
    placements,
)

CAP = 200.0  # simulated seconds: the stated termination cap of the properties
#: triangle grids up to 150 robots, geometric graphs up to 60, lines and loops up to 30
NETWORKS = st.one_of(
    placements(("trigrid",), max_size=150),
    placements(("geometric",), max_size=60),
    placements(("line", "loop"), max_size=30),
)


@dataclass
class Outcome:
    """One checked run: the failure messages (empty if every guarantee held)."""

    failures: list[str]
    sim: Simulation
    result: Any

    @property
    def message(self) -> str | None:
        return "\n".join(self.failures) or None


def _live(sim: Simulation) -> list[int]:
    return [i for i, r in enumerate(sim.robots) if not r.crashed]


def consensus_outcome(
    pl: Placement,
    *,
    seed: int,
    params: ConsensusParams,
    schedule: ScheduleSource | None = None,
    radio: RadioConfig | None = None,
    faults: Any = None,
    robot: Callable[[ConsensusParams], ConsensusRobot] = ConsensusRobot,
    until: float = CAP,
) -> Outcome:
    """Run consensus on ``pl`` and check agreement, validity, integrity, termination by
    ``until``, no commit before agreement (at every commit) and the message accounting."""
    extra = {} if faults is None else {"faults": faults}
    cfg = pl.swarm_config(awake=True, radio=radio or RadioConfig(), **extra)

    def value(sim: Simulation, i: int) -> int:
        p = sim.protocols[i]
        return p.committed if p.committed >= 0 else p.decision

    watch = CommitWatch(value, pl.graph)
    sim = Simulation(
        cfg,
        lambda i: robot(params),
        seed=seed,
        positions=pl.positions,
        observers=(watch,),
        schedule=schedule,
    )

    def all_committed(s: Simulation) -> bool:
        return all(s.protocols[i].committed >= 0 for i in _live(s))

    result = sim.run(until=until, stop_when=all_committed)
    live = _live(sim)
    commits = commits_from_trace(result.trace)
    # the robots average distributions, so a decision need not be anyone's first argmax;
    # it must be an argmax some robot held (a "d<k>" state) before the first commit
    first = min((t for cs in commits.values() for t, _ in cs), default=math.inf)
    options: dict[int, set[int]] = {}
    for e in result.trace:
        label = str(e.get("state", ""))
        if e.kind == "state" and label.startswith("d") and e.time <= first:
            options.setdefault(e.robot, set()).add(int(label[1:]))
    checks = [
        check_agreement(commits, live),
        check_validity(commits, options),
        check_integrity(commits),
        check_termination(commits, live, by=until),
        watch.check(),
        check_messages(sim.counters),
    ]
    return Outcome([c for c in checks if c is not None], sim, result)


def roles_outcome(
    pl: Placement,
    *,
    seed: int,
    params: RolesParams,
    preferences: Any = None,
    schedule: ScheduleSource | None = None,
    radio: RadioConfig | None = None,
    faults: Any = None,
    robot: Callable[..., RolesRobot] = RolesRobot,
    until: float = CAP,
) -> Outcome:
    """Run the role assignment and check one-to-one roles with consistent views, that every
    live robot knows it is final by ``until`` and at most once, and the message accounting."""
    extra = {} if faults is None else {"faults": faults}
    cfg = pl.swarm_config(awake=True, radio=radio or RadioConfig(), **extra)
    claims = ClaimLedger()
    sim = Simulation(
        cfg,
        lambda i: robot(params, None if preferences is None else preferences[i], claims),
        seed=seed,
        positions=pl.positions,
        schedule=schedule,
    )

    def all_final(s: Simulation) -> bool:
        return all(s.protocols[i].final for i in _live(s))

    result = sim.run(until=until, stop_when=all_final)
    live = _live(sim)
    robots = sim.protocols
    own = [r.role_of(r.me) if r.me >= 0 else -1 for r in robots]  # -1: crashed at 0
    finals = commits_from_trace(result.trace, kind="final", field="role")
    crashed = sorted(set(range(len(robots))) - set(live))
    checks = [
        check_roles(own, {i: robots[i].role for i in live}, out=crashed),
        check_termination(finals, live, by=until, verb="knew it was final"),
        check_integrity(finals),
        check_messages(sim.counters),
    ]
    return Outcome([c for c in checks if c is not None], sim, result)


def preference_rows(n: int) -> Any:
    """Strategy of ``n`` preference rows with many ties (values from a small set)."""
    return st.lists(
        st.lists(st.sampled_from((0.25, 0.5, 0.75)), min_size=n, max_size=n),
        min_size=n,
        max_size=n,
    )


@dataclass
class Hunt:
    """What a search for a failing example found."""

    examples_to_first_failure: int | None
    examples: int
    message: str | None  # the shrunk example's failure
    schedule: Any  # its HypothesisSchedule
    case: dict[str, Any]  # its placement, seed and whatever else the property needs again


def hunt(
    prop: Callable[..., tuple[Outcome, Any, dict[str, Any]]],
    strategies: dict[str, Any],
    *,
    max_examples: int = 200,
) -> Hunt:
    """Run ``prop`` under Hypothesis until it fails, shrink, and keep the shrunk example.

    ``prop(**drawn)`` returns ``(outcome, schedule source, case)``. Derandomised and with
    no example database, so the search is the same on every run of the suite.
    """
    seen = {"n": 0, "first": None}
    last: dict[str, Any] = {}

    @settings(
        max_examples=max_examples,
        deadline=None,
        derandomize=True,
        database=None,
        phases=(Phase.generate, Phase.shrink),
        suppress_health_check=list(HealthCheck),
        report_multiple_bugs=False,
    )
    @given(**strategies)
    def run(**drawn: Any) -> None:
        seen["n"] += 1
        outcome, source, case = prop(**drawn)
        if outcome.message is not None:
            if seen["first"] is None:
                seen["first"] = seen["n"]
            last.update(message=outcome.message, source=source, case=case)
            raise AssertionError(outcome.message)

    try:
        run()
    except AssertionError:
        pass
    return Hunt(
        seen["first"], seen["n"], last.get("message"), last.get("source"), last.get("case", {})
    )


def cases() -> dict[str, Any]:
    """The strategies of the planted-bug searches: a placement, a seed, the schedule's data."""
    return {"pl": placements(max_size=12), "seed": st.integers(0, 1000), "data": st.data()}


def found_and_shrunk(
    name: str,
    prop: Callable[..., tuple[Outcome, Any, dict[str, Any]]],
    expected: str,
    replay: Callable[[Hunt, Any], Outcome],
    folder: Any,
) -> Hunt:
    """Search for the planted bug ``name``; assert it is found within 200 examples, shrunk
    to at most 10 perturbed copies on at most 10 robots, and that its schedule, saved to a
    file, replays (``replay(hunt, path)``) to the same failure. Prints the figures."""
    h = hunt(prop, cases(), max_examples=200)
    assert h.examples_to_first_failure is not None, f"{name}: not found in 200 examples"
    assert expected in h.message, h.message
    print(  # shown with -s: the figures of the closing note
        f"\n[{name}] first failure at example {h.examples_to_first_failure}; {h.examples} "
        f"examples in all; shrunk to {len(h.case['pl'].positions)} robots, seed "
        f"{h.case['seed']}\n{h.message}\n{h.schedule.format()}"
    )
    schedule = h.schedule.schedule()
    assert len(schedule) <= 10 and len(h.case["pl"].positions) <= 10
    path = save_schedule(folder / f"{name}.json", schedule)
    assert load_schedule(path).format() == h.schedule.format()
    assert replay(h, path).message == h.message
    return h
