"""Simulation: wires the environment, world, radio, robots, faults and records together.

Examples
--------
>>> from swarm_des.config import SwarmConfig
>>> class Idle:
...     pass
>>> sim = Simulation(SwarmConfig(robots=3, dormant=(0.0, 0.0)), lambda i: Idle(), seed=1)
>>> sim.run(until=1.0).stop_reason
'until'
"""

from __future__ import annotations

import gc
import math
import os
import time as wallclock
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from heapq import heappop
from typing import Any

import numpy as np
import simpy
from simpy.core import EmptySchedule
from simpy.events import URGENT

import swarm_des
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.events import ScheduledEvent
from swarm_des.graph import CommGraph
from swarm_des.radio import Radio
from swarm_des.resources import BYTES_PER_ROBOT, check_memory
from swarm_des.rng import RngTree
from swarm_des.robot import RobotContext
from swarm_des.schedule import Schedule, ScheduleSource, load_schedule
from swarm_des.stall import StallWatch
from swarm_des.trace import JsonlWriter, Observer, RunResult, Snapshot, TraceEvent
from swarm_des.world import World

__all__ = ["Simulation", "logging_messages"]

# Whether simulations log every message copy when their caller does not say. A context
# variable, not a module global, so a command can switch it on for the scenario it runs
# (``swarm-des run ... --messages``) without every scenario passing a flag down, and
# nothing leaks into other threads or later runs.
_MESSAGE_LOG: ContextVar[bool] = ContextVar("swarm_des_message_log", default=False)


@contextmanager
def logging_messages(on: bool = True) -> Iterator[None]:
    """Make simulations created inside the block keep a message log by default.

    Examples
    --------
    >>> from swarm_des.config import SwarmConfig
    >>> with logging_messages():
    ...     sim = Simulation(SwarmConfig(robots=2), lambda i: object())
    >>> sim.radio.log
    []
    """
    token = _MESSAGE_LOG.set(on)
    try:
        yield
    finally:
        _MESSAGE_LOG.reset(token)


class _Stop(Exception):
    """Raised by the stop events of a run to end its loop."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


ProgressFn = Callable[[float, float], None]


class Simulation:
    """One run of a swarm.

    Parameters
    ----------
    config : SwarmConfig
    protocol_factory : callable
        ``protocol_factory(robot_id)`` returns that robot's protocol instance.
    seed : int
        Root seed; every random stream of the run derives from it.
    positions : array_like, shape (robots, 2), optional
        Initial positions; by default uniform in the arena (from the ``placement`` stream).
    observers : sequence of Observer
        Read-only hooks on events, snapshots and the end of the run.
    keep_trace : bool
        Keep the trace in memory for the :class:`RunResult` (turn off for long streamed runs).
    writer : JsonlWriter, optional
        Stream every event and snapshot to it as it happens.
    message_log : bool, optional
        Keep a record of every message copy's fate (``sim.radio.log``, and
        ``RunResult.messages``). By default off, unless inside :func:`logging_messages`.
    schedule : ScheduleSource, Schedule or path, optional
        Perturb chosen message copies (lose, delay, duplicate): a source the radio asks
        about every copy, a fixed :class:`~swarm_des.schedule.Schedule`, or the path of a
        schedule file to replay (see :mod:`swarm_des.schedule`).
    """

    def __init__(
        self,
        config: SwarmConfig,
        protocol_factory: Callable[[int], Any],
        *,
        seed: int = 0,
        positions: Any = None,
        observers: Sequence[Observer] = (),
        keep_trace: bool = True,
        writer: JsonlWriter | None = None,
        message_log: bool | None = None,
        schedule: ScheduleSource | Schedule | str | os.PathLike[str] | None = None,
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"Simulation.seed: must be an integer >= 0; got {seed!r}")
        check_memory("SwarmConfig.robots", config.robots, BYTES_PER_ROBOT)
        self.config = config
        self.seed = int(seed)
        self.rngs = RngTree(self.seed)
        self.env = simpy.Environment()
        self.world = World(
            self._initial_positions(positions),
            config.arena,
            config.speed,
            max(config.sensing_range, config.comm_range),
        )
        receivers: list[Any] = []  # filled once the robots exist
        self.radio = Radio(
            self.env,
            self.world,
            config,
            self.rngs.subsystem("radio"),
            receivers,
            log=_MESSAGE_LOG.get() if message_log is None else message_log,
            schedule=_schedule_source(schedule),
        )
        self.graph = CommGraph(self.world, config.comm_range, clock=lambda: self.env.now)
        self.observers = tuple(observers)
        self.trace: list[TraceEvent] = []
        self.snapshots: list[Snapshot] = []
        self._keep = keep_trace
        self._run_token = 0
        # Housekeeping events (run stops, predicate checks, snapshots) pending in the queue;
        # when only they are left, nothing can happen any more: the run is quiescent.
        self._housekeeping = 0
        self._writer = writer
        self.robots = [
            RobotContext(
                self,
                i,
                protocol_factory(i),
                self.rngs.robot(i),
                self.rngs.subsystem(f"clock/{i}"),
                self.rngs.sensing(i),
            )
            for i in range(config.robots)
        ]
        self.protocols = [r.protocol for r in self.robots]
        receivers.extend(r._deliver for r in self.robots)
        self._start()

    def _initial_positions(self, positions: Any) -> np.ndarray:
        cfg = self.config
        w, h = cfg.arena
        if positions is None:
            rng = self.rngs.subsystem("placement")
            return rng.uniform((0.0, 0.0), (w, h), size=(cfg.robots, 2))
        pos = np.asarray(positions, dtype=float)
        if pos.shape != (cfg.robots, 2):
            raise ConfigError(
                f"Simulation.positions: must have shape ({cfg.robots}, 2); got {pos.shape}"
            )
        outside = np.flatnonzero(
            (pos[:, 0] < 0)
            | (pos[:, 0] > w)
            | (pos[:, 1] < 0)
            | (pos[:, 1] > h)
            | ~np.isfinite(pos).all(axis=1)
        )
        if len(outside):
            i = int(outside[0])
            raise ConfigError(
                f"Simulation.positions: robot {i} at {tuple(pos[i].tolist())} is outside "
                f"the arena [0, {w:g}] x [0, {h:g}]"
            )
        return pos

    def _start(self) -> None:
        lo, hi = self.config.dormant
        wake = self.rngs.subsystem("dormant").uniform(lo, hi, self.config.robots)
        for robot, delay in zip(self.robots, wake.tolist(), strict=True):
            robot._begin(delay)
        for crash in self.config.faults.crashes:
            robot = self.robots[crash.robot]
            ScheduledEvent(self.env, crash.time, lambda _e, r=robot: r._crash())
        if self.config.snapshot_interval is not None:
            self._snapshot_loop(self.config.snapshot_interval)

    # -- records -----------------------------------------------------------------------
    @property
    def now(self) -> float:
        """Current simulated time."""
        return self.env.now

    @property
    def counters(self) -> Any:
        """The radio's message counters."""
        return self.radio.counters

    def record(self, robot: int, kind: str, data: dict[str, Any]) -> None:
        """Append a trace event (called through ``ctx.record`` and by the kernel)."""
        event = TraceEvent(self.env.now, robot, kind, tuple(sorted(data.items())))
        if self._keep:
            self.trace.append(event)
        if self._writer is not None:
            self._writer.write(event)
        for obs in self.observers:
            obs.on_event(self, event)

    def _check_horizon(self, until: float) -> None:
        """Refuse a run whose typical message would arrive after it ends.

        Such a run is legal but meaningless: every robot waits for messages that never
        come and the run reports a plain time-out (``--latency const:1e308`` did that).
        """
        typical = self.radio.latency.median
        horizon = until - self.env.now
        if typical > horizon > 0 and math.isfinite(horizon):
            raise ConfigError(
                f"RadioConfig.latency: typical (median) latency {typical:.6g} s is longer than "
                f"the run's horizon of {horizon:.6g} s, so most messages would never arrive; "
                f"got {self.config.radio.latency!r}"
            )

    def snapshot(self) -> Snapshot:
        """Positions and states of all robots now."""
        pos = self.world.positions(self.env.now)
        return Snapshot(
            self.env.now, tuple(map(tuple, pos.tolist())), tuple(r.state for r in self.robots)
        )

    def _snapshot_loop(self, interval: float) -> None:
        def take(_e: Any) -> None:
            self._housekeeping -= 1
            snap = self.snapshot()
            if self._keep:
                self.snapshots.append(snap)
            if self._writer is not None:
                self._writer.write(snap)
            for obs in self.observers:
                obs.on_snapshot(self, snap)
            self._housekeep(interval, take)

        self._housekeep(0.0, take)

    # -- running -----------------------------------------------------------------------
    def run(
        self,
        until: float | None = None,
        stop_when: Callable[[Simulation], bool] | None = None,
        check_interval: float | None = None,
        progress: ProgressFn | None = None,
        stall: StallWatch | None = None,
    ) -> RunResult:
        """Run until ``until``, until ``stop_when(sim)`` holds, or until nothing is left.

        Parameters
        ----------
        until : float, optional
            Simulated time limit.
        stop_when : callable, optional
            Observer predicate, checked every ``check_interval`` (default: one control
            period). It may read everything; it must not change the run.
        progress : callable, optional
            ``progress(sim_time, wall_s)``, called about once per wall second.
        stall : StallWatch, optional
            Checked with ``stop_when``: ends the run with ``stop_reason: stalled`` once its
            progress key has not changed for its time (:mod:`swarm_des.stall`). With it,
            ``until`` may be infinite.
        """
        if until is not None and not until >= self.env.now:
            raise ConfigError(
                f"Simulation.run.until: must be >= now ({self.env.now}); got {until!r}"
            )
        if until is not None:
            self._check_horizon(until)
        self._run_token += 1
        token = self._run_token
        if until is not None and math.isfinite(until):
            self._stop_at(until, token)
        elif until is not None and stall is None:
            raise ConfigError(
                "Simulation.run.until: an infinite run needs a stall detector (stall=); "
                f"got {until!r}"
            )
        if stop_when is not None or stall is not None:
            self._check_loop(stop_when, check_interval or self.config.control_period, token, stall)
        env, step = self.env, self.env.step
        events, start = 0, wallclock.perf_counter()
        next_report = start + 1.0
        reason = "quiescent"
        queue = env._queue  # simpy's event heap: its length tells when only housekeeping is left
        # A run allocates small short-lived objects at a high rate and frees them by
        # reference counting. With the default thresholds the cyclic collector then runs
        # every few hundred allocations and keeps rescanning thousands of robots: sensing
        # at 10,000 robots cost 2.5x that at 100 (bench/kernel.py). Freezing what exists
        # and collecting the young generation less often brings it to about 1.3x.
        thresholds = gc.get_threshold()
        gc.set_threshold(max(thresholds[0], 10_000), *thresholds[1:])
        gc.freeze()
        counted = [0]  # events processed, kept where the loop can leave it when it raises
        try:
            if progress is None:
                self._loop(counted)
            else:
                while len(queue) > self._housekeeping:
                    step()
                    events += 1
                    if not events & 1023:
                        wall = wallclock.perf_counter()
                        if wall >= next_report:
                            progress(env.now, wall - start)
                            next_report = wall + 1.0
        except EmptySchedule:
            pass
        except _Stop as stop:
            events += 1
            reason = stop.reason
        finally:
            events += counted[0]
            gc.unfreeze()
            gc.set_threshold(*thresholds)
        after = getattr(self.radio.schedule, "after_run", None)
        if after is not None:  # a schedule source may raise only outside the event loop
            after()
        wall_s = wallclock.perf_counter() - start
        result = RunResult(
            config=self.config,
            seed=self.seed,
            version=swarm_des.__version__,
            stop_reason=reason,
            sim_time=env.now,
            wall_s=wall_s,
            events=events,
            metrics=self.metrics(events),
            trace=tuple(self.trace),
            snapshots=tuple(self.snapshots),
            links=tuple(self.graph.link_log),
            messages=() if self.radio.log is None else tuple(self.radio.log),
        )
        for obs in self.observers:
            obs.on_end(self, result)
        return result

    def _loop(self, counted: list[int]) -> None:
        """``env.step()`` until only housekeeping is left, inlined: the same pops in the
        same order, without a method call and its look-ups per event (about a tenth of
        a cheap event's cost).  ``counted[0]`` holds the events fully processed, also
        when a callback raises (a stop does: the caller counts that one)."""
        env = self.env
        queue = env._queue
        pop = heappop
        n = 0
        try:
            while len(queue) > self._housekeeping:
                env._now, _, _, event = pop(queue)
                callbacks, event.callbacks = event.callbacks, None
                for callback in callbacks:
                    callback(event)
                if not event._ok and not hasattr(event, "_defused"):
                    # simpy's crash of the environment on a failed, undefused event
                    exc = type(event._value)(*event._value.args)
                    exc.__cause__ = event._value
                    raise exc
                n += 1
        finally:
            counted[0] = n

    def _stop_at(self, until: float, token: int) -> None:
        def stop(_e: Any) -> None:
            self._housekeeping -= 1
            if token == self._run_token:  # a stale stop of an earlier run does nothing
                raise _Stop("until")

        # URGENT: the run ends before anything else scheduled at exactly ``until``.
        self._housekeeping += 1
        ScheduledEvent(self.env, until - self.env.now, stop, priority=URGENT)

    def _check_loop(
        self,
        stop_when: Callable[[Simulation], bool] | None,
        interval: float,
        token: int,
        stall: StallWatch | None = None,
    ) -> None:
        def check(_e: Any) -> None:
            self._housekeeping -= 1
            if token != self._run_token:
                return
            if stop_when is not None and stop_when(self):
                raise _Stop("stop_when")
            if stall is not None and stall(self):
                raise _Stop("stalled")
            self._housekeep(interval, check)

        self._housekeep(0.0, check)

    def _housekeep(self, delay: float, callback: Callable[[Any], None]) -> None:
        """Schedule a housekeeping callback, unless only housekeeping is left to do."""
        if delay > 0 and len(self.env._queue) <= self._housekeeping:
            return
        self._housekeeping += 1
        ScheduledEvent(self.env, delay, callback)

    def metrics(self, events: int = 0) -> dict[str, Any]:
        """Kernel metrics: message counters, events, spatial-index rebuilds, crashes."""
        c = self.radio.counters
        return {
            "events": events,
            "messages_sent": c.sent,
            "messages_copies": c.copies,
            "messages_delivered": c.delivered,
            "messages_lost": c.lost,
            "messages_duplicated": c.duplicated,
            "messages": c.as_dict(),
            "index_rebuilds": self.world.rebuilds,
            "crashed": sum(r.crashed for r in self.robots),
        }


def _schedule_source(
    schedule: ScheduleSource | Schedule | str | os.PathLike[str] | None,
) -> ScheduleSource | None:
    """The source the radio asks: a schedule (or its file) is replayed exactly."""
    if schedule is None:
        return None
    if isinstance(schedule, str | os.PathLike):
        schedule = load_schedule(schedule)
    if isinstance(schedule, Schedule):
        return schedule.source()
    if not isinstance(schedule, ScheduleSource):
        raise ConfigError(
            "Simulation.schedule: must be a ScheduleSource (with a fate(info) method), a "
            f"Schedule or a schedule file; got {type(schedule).__name__}"
        )
    return schedule
