"""A robot's life on the event heap and :class:`RobotContext`, the only surface protocols touch.

A robot's life: asleep for a dormant time drawn from ``config.dormant`` (its protocol's
``on_init`` runs at t=0 and may already set a velocity), then awake: ``on_start``, then a
control tick every period at its own random phase with jitter. Messages and timers call
their handlers as they arrive. A crash stops everything at once: no more handlers, no
motion, messages to it are lost.

Protocols are duck-typed: any object with some of ``on_init``, ``on_start``, ``on_tick``,
``on_message``, ``on_timer``, ``on_neighbours_changed``. The kernel never imports them.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from heapq import heappush
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from simpy.events import NORMAL, URGENT

from swarm_des.errors import ProtocolError
from swarm_des.guards import trace_value
from swarm_des.world import Neighbour, Wall

if TYPE_CHECKING:
    import simpy

    from swarm_des.config import SwarmConfig
    from swarm_des.simulation import Simulation

__all__ = ["RobotContext", "Timer"]


def _noop(*_args: Any) -> None:
    return None


class Timer:
    """Handle of a pending timer; :meth:`cancel` stops it from firing.

    The handle is itself the scheduled entry on simpy's heap, so a timer costs one event
    and no closure.  Like the radio's deliveries it is not a simpy ``Event``:
    ``Environment.step`` reads only ``callbacks`` (then sets it to None) and ``_ok`` of
    what it pops, and nothing ever waits on a timer, so a slotted object pushed with
    the key ``env.schedule`` would build (``(now + delay, NORMAL, next id)``, hence the
    same order) is enough and costs a fraction of an Event (simpy >= 4.1).
    """

    __slots__ = ("callbacks", "name", "data", "due", "cancelled")
    _ok = True  # (read by Environment.step: a timer never fails)

    def __init__(
        self,
        env: simpy.Environment,
        name: str,
        data: Any,
        delay: float,
        callback: Callable[[Timer], None],
    ) -> None:
        self.name = name
        self.data = data
        self.due = due = env._now + delay
        self.cancelled = False
        self.callbacks = [callback]
        heappush(env._queue, (due, NORMAL, next(env._eid), self))

    def cancel(self) -> None:
        """Stop the timer from firing (idempotent)."""
        self.cancelled = True


class _Step:
    """One step of a robot's life on simpy's heap (slotted, like :class:`Timer`)."""

    __slots__ = ("callbacks",)
    _ok = True

    def __init__(self, callbacks: list[Callable[[Any], None]]) -> None:
        self.callbacks = callbacks


def _step(
    env: simpy.Environment,
    delay: float,
    callback: Callable[[Any], None] | None,
    priority: int = NORMAL,
) -> None:
    """Push a step as ``env.schedule`` would (same key; ``delay`` 0 stays an int)."""
    step = _Step([] if callback is None else [callback])
    heappush(env._queue, (env._now + delay, priority, next(env._eid), step))


class RobotContext:
    """One robot as its protocol sees it.

    Attributes
    ----------
    id : int
        The robot's id.
    rng : numpy.random.Generator
        The robot's own random stream.
    config : SwarmConfig
        Design parameters every robot is built with (ranges, period, swarm size).
    protocol : object
        The robot's protocol instance (read by observers, never by other robots).
    """

    __slots__ = (
        "id",
        "rng",
        "config",
        "protocol",
        "asleep",
        "crashed",
        "state",
        "_sim",
        "_env",
        "_world",
        "_radio",
        "_clock",
        "_noise",
        "_timers",
        "_paused",
        "_resume",
        "_draws",
        "_wake_delay",
        "_sense_t",
        "_sense_val",
        "_found",
        "_found_val",
        "_last_ids",
        "_on_tick",
        "_on_message",
        "_on_timer",
        "_on_changed",
        "_period",
        "_jitter",
        "_n",
    )

    def __init__(
        self,
        sim: Simulation,
        robot_id: int,
        protocol: Any,
        rng: np.random.Generator,
        clock: np.random.Generator,
        noise: np.random.Generator,
    ) -> None:
        self.id = robot_id
        self.rng = rng
        self.config: SwarmConfig = sim.config
        self.protocol = protocol
        self.asleep = True
        self.crashed = False
        self.state = ""
        self._sim = sim
        self._env: simpy.Environment = sim.env
        self._world = sim.world
        self._radio = sim.radio
        self._clock = clock
        self._noise = noise
        self._timers: dict[str, Timer] = {}
        self._paused = False
        self._resume = False  # the tick is paused and waits for resume_ticks
        self._draws: list[float] = []  # tick intervals drawn ahead, next last
        self._wake_delay = 0.0
        self._sense_t = -math.inf
        self._sense_val: tuple[Neighbour, ...] = ()
        self._found: list[tuple[int, float, float, float]] | None = None  # and its tuple:
        self._found_val: tuple[Neighbour, ...] = ()  # the world's answers are not changed
        self._last_ids: frozenset[int] = frozenset()
        self._on_tick = getattr(protocol, "on_tick", _noop)
        self._on_message = getattr(protocol, "on_message", _noop)
        self._on_timer = getattr(protocol, "on_timer", _noop)
        self._on_changed = _overridden(protocol, "on_neighbours_changed")
        self._period = self.config.control_period
        self._jitter = self.config.control_jitter
        self._n = self.config.robots

    # -- what the protocol may use -----------------------------------------------------
    @property
    def now(self) -> float:
        """Current simulated time."""
        return self._env.now

    @property
    def period(self) -> float:
        """Nominal control period."""
        return self._period

    def sense(self) -> tuple[Neighbour, ...]:
        """Robots within sensing range: ids (sorted) and relative positions, maybe noisy."""
        now = self._env.now
        if now == self._sense_t:
            return self._sense_val
        found = self._world.within(self.id, now, self.config.sensing_range)
        cfg = self.config
        if found and (cfg.range_noise or cfg.bearing_noise):
            val = self._noisy(found)
        elif found is self._found:  # the world's cached answer again (a robot at rest)
            val = self._found_val
        else:
            val = tuple(map(Neighbour._make, found))
            self._found, self._found_val = found, val
        self._sense_t, self._sense_val = now, val
        return val

    def sense_robot(self, j: int) -> Neighbour | None:
        """Robot ``j`` if it is within sensing range: its entry of :meth:`sense`, or None.

        The same answer as looking ``j`` up in :meth:`sense` (with noise, exactly that),
        for a robot that needs one or two robots it knows by id: it costs no search."""
        now = self._env.now
        if now == self._sense_t:
            return next((nb for nb in self._sense_val if nb.id == j), None)
        cfg = self.config
        if cfg.range_noise or cfg.bearing_noise:  # (the noise draws follow sense())
            return next((nb for nb in self.sense() if nb.id == j), None)
        rel = self._world.relative(self.id, j, now, cfg.sensing_range)
        return None if rel is None else Neighbour(j, *rel)

    def _noisy(self, found: list[tuple[int, float, float, float]]) -> tuple[Neighbour, ...]:
        n = len(found)
        ids = [f[0] for f in found]
        rel = np.array([(f[1], f[2]) for f in found])
        d = np.hypot(rel[:, 0], rel[:, 1])
        a = np.arctan2(rel[:, 1], rel[:, 0])
        d = np.maximum(d + self._noise.normal(0.0, self.config.range_noise, n), 0.0)
        a = a + self._noise.normal(0.0, self.config.bearing_noise, n)
        dx, dy = (d * np.cos(a)).tolist(), (d * np.sin(a)).tolist()
        return tuple(map(Neighbour, ids, dx, dy, d.tolist()))

    def sense_walls(self) -> tuple[Wall, ...]:
        """Walls within sensing range: inward unit normals and distances."""
        return self._world.walls_near(self.id, self._env.now, self.config.sensing_range)

    @property
    def velocity(self) -> tuple[float, float]:
        """The robot's actual velocity (walls may have reflected it)."""
        return self._world.velocity(self.id, self._env.now)

    def set_velocity(self, vx: float, vy: float) -> None:
        """Move at ``(vx, vy)`` from now on; the norm is clipped to ``config.speed``."""
        if self.crashed:
            return
        self._world.set_velocity(self.id, self._env.now, float(vx), float(vy))

    def send(self, to: int, msg: Any) -> bool:
        """Unicast ``msg`` to robot ``to``; False if it was out of range at send time.

        Raises
        ------
        ProtocolError
            If ``to`` is not an integer id ``0 <= to < config.robots`` (a negative id
            would otherwise index from the end of the robot list and reach a wrong robot).
        """
        if self.crashed:
            return False
        if type(to) is not int:
            to = self._robot_id(to)
        if not 0 <= to < self._n:
            self._misuse("send", f"no robot {to}: ids are 0..{self._n - 1}")
        return self._radio.unicast(self.id, to, msg)

    def _robot_id(self, to: Any) -> int:
        try:
            return operator.index(to)  # numpy ints yes; 2.7 or "3" no (int() would round)
        except TypeError:
            self._misuse("send", f"robot id must be an integer; got {to!r}")

    def _misuse(self, call: str, why: str) -> NoReturn:
        now = self._env.now
        raise ProtocolError(f"robot {self.id} at t={now:.6g}: {call}: {why}", self.id, now, call)

    def broadcast(self, msg: Any) -> int:
        """Send ``msg`` to every robot in communication range; return the copy count."""
        if self.crashed:
            return 0
        return self._radio.broadcast(self.id, msg)

    def set_timer(self, name: str, delay: float, data: Any = None) -> Timer:
        """Fire ``on_timer(ctx, name, data)`` after ``delay``; replaces a timer of that name."""
        if not delay >= 0:
            raise ValueError(f"robot {self.id}: timer {name!r} delay must be >= 0; got {delay!r}")
        old = self._timers.get(name)
        if old is not None:
            old.cancel()
        timer = Timer(self._env, name, data, delay, self._fire)
        self._timers[name] = timer
        return timer

    def cancel_timer(self, name: str) -> bool:
        """Cancel the pending timer ``name``; return whether there was one."""
        timer = self._timers.pop(name, None)
        if timer is None:
            return False
        timer.cancel()
        return True

    def has_timer(self, name: str) -> bool:
        """Whether a timer of that name is pending."""
        return name in self._timers

    def record(self, kind: str, **data: Any) -> None:
        """Add an event to the run's trace.

        Values are None, bools, ints, finite floats, strs and tuples of those; numpy
        scalars are converted to the Python scalar and lists to tuples.

        Raises
        ------
        ProtocolError
            For any other value (NaN, a dict, an array ...), naming the key; checked here
            so the error names this robot and time rather than failing in the trace writer.
        """
        if not isinstance(kind, str):
            self._misuse("record", f"kind must be a str; got {kind!r}")
        for key, value in data.items():
            try:
                data[key] = trace_value(value)
            except ValueError as exc:
                self._misuse("record", f"{kind} {key}={value!r}: {exc}")
        self._sim.record(self.id, kind, data)

    def set_state(self, label: str) -> None:
        """Set the observable state label (snapshots, animation); records a change."""
        if label != self.state:
            if type(label) is not str:
                self._misuse("set_state", f"label must be a str; got {label!r}")
            self.state = label
            self._sim.record(self.id, "state", {"state": label})

    def link(self, other: int) -> None:
        """Declare a protocol link to ``other`` (for the link graph; observers only)."""
        self._sim.graph.declare(self.id, int(other))

    def unlink(self, other: int) -> None:
        """Withdraw this robot's declaration of the link to ``other``."""
        self._sim.graph.withdraw(self.id, int(other))

    def pause_ticks(self) -> None:
        """Stop the control tick (until :meth:`resume_ticks`)."""
        self._paused = True

    def resume_ticks(self) -> None:
        """Restart a paused control tick."""
        self._paused = False
        if self._resume:  # waiting: the next step now (as a succeeded resume event)
            self._resume = False
            _step(self._env, 0, self._life_tick)

    # -- kernel side: the simulation calls these; protocols never do ---------------------
    # A robot's life (sleep, start, then tick until crashed) is a chain of heap entries,
    # each pushed at the moment, with the key, that the simpy process it replaces would
    # have scheduled its event (Initialize, Timeout, the resume event, the process's end),
    # so the order of events and their count are the process's; a tick then costs one
    # callback instead of a Timeout and a generator resume.
    def _begin(self, wake_delay: float) -> None:
        """Start the robot's life (as ``env.process`` would: an urgent step now)."""
        self._wake_delay = wake_delay
        _step(self._env, 0, self._life_init, URGENT)

    def _life_init(self, _e: Any) -> None:
        self._call("on_init", getattr(self.protocol, "on_init", _noop))
        _step(self._env, self._wake_delay, self._life_wake)

    def _life_wake(self, _e: Any) -> None:
        if self.crashed:
            _step(self._env, 0, None)  # the process's end (an event nobody waits on)
            return
        self.asleep = False
        self._sim.record(self.id, "wake", {})
        self._call("on_start", getattr(self.protocol, "on_start", _noop))
        _step(self._env, self._clock.random() * self._period, self._life_tick)

    def _life_tick(self, _e: Any) -> None:
        if self.crashed:
            _step(self._env, 0, None)
            return
        if self._paused:
            self._resume = True  # :meth:`resume_ticks` takes the next step
            return
        self._tick()
        draws = self._draws
        if not draws:
            jitter = self._jitter
            draws = self._draws = (
                self._clock.uniform(-jitter, jitter, 256) + self._period
            ).tolist()[::-1]
        _step(self._env, draws.pop(), self._life_tick)

    def _tick(self) -> None:
        if self._on_changed is not None:
            ids = frozenset(n.id for n in self.sense())
            if ids != self._last_ids:
                added = tuple(sorted(ids - self._last_ids))
                removed = tuple(sorted(self._last_ids - ids))
                self._last_ids = ids
                self._call("on_neighbours_changed", self._on_changed, added, removed)
                if self.crashed:
                    return
        self._call("on_tick", self._on_tick)

    def _call(self, name: str, fn: Callable[..., Any], *args: Any) -> None:
        try:
            fn(self, *args)
        except ProtocolError:
            raise
        except Exception as exc:
            raise ProtocolError.from_handler(self.id, self._env.now, name, exc) from exc

    def _deliver(self, sender: int, msg: Any) -> str | None:
        """Hand a message to the protocol, or return why it could not be taken."""
        if self.crashed:
            return "crashed"
        if self.asleep:
            return "asleep"
        try:
            self._on_message(self, sender, msg)
        except ProtocolError:
            raise  # already names its robot and time (a misuse of send, record ...)
        except Exception as exc:
            raise ProtocolError.from_handler(self.id, self._env.now, "on_message", exc) from exc
        return None

    def _fire(self, timer: Timer) -> None:
        if timer.cancelled or self.crashed:
            return
        name = timer.name
        if self._timers.get(name) is timer:
            del self._timers[name]
        try:  # :meth:`_call`, inlined: timers are a third of a run's events
            self._on_timer(self, name, timer.data)
        except ProtocolError:
            raise
        except Exception as exc:
            raise ProtocolError.from_handler(self.id, self._env.now, "on_timer", exc) from exc

    def _crash(self) -> None:
        """Crash-stop now: cancel timers, stop moving, ignore everything from here on."""
        if self.crashed:
            return
        self._world.set_velocity(self.id, self._env.now, 0.0, 0.0)
        self.crashed = True
        for timer in self._timers.values():
            timer.cancel()
        self._timers.clear()
        self._sim.record(self.id, "crash", {})


def _overridden(protocol: Any, name: str) -> Callable[..., Any] | None:
    """The bound handler ``name`` if the protocol defines a non-default one, else None."""
    method = getattr(protocol, name, None)
    if method is None:
        return None
    func = getattr(method, "__func__", None)
    if func is not None and getattr(func, "__swarm_default__", False):
        return None
    return method
