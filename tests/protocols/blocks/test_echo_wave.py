"""Unit tests of the echo wave: deferred votes and early failure."""

from __future__ import annotations

from typing import Any

import pytest

from protocols.blocks.echo_wave import EchoWave, Probe, WaveEcho
from protocols.blocks.reliable import ReliableLinks
from swarm_des.testing import FakeContext


class _Path:
    """Robots 0 - 1 - ... - n-1 on a path, each with its links and wave; messages are
    handed over in FIFO order by :meth:`pump` (no loss: the links' job is tested apart)."""

    def __init__(self, n: int, votes: dict[int, bool | None]) -> None:
        self.votes = votes
        self.decided: list[tuple[int, bool]] = []
        self.ctx = [FakeContext(id=i) for i in range(n)]
        self.waves = []
        for i in range(n):
            nbs = tuple(j for j in (i - 1, i + 1) if 0 <= j < n)
            wave = EchoWave(ReliableLinks(0.06), self._vote, self._decide, neighbours=nbs)
            self.waves.append(wave)
        self.voted: list[int] = []

    def _vote(self, ctx: Any, k: int, payload: Any) -> bool | None:
        self.voted.append(ctx.id)
        return self.votes.get(ctx.id, True)

    def _decide(self, ctx: Any, k: int, payload: Any, ok: bool) -> None:
        self.decided.append((k, ok))

    def pump(self) -> list[Any]:
        """Deliver every frame sent so far (and those they cause); return the payloads."""
        seen = []
        moved = True
        while moved:
            moved = False
            for i, ctx in enumerate(self.ctx):
                out, ctx.sent = ctx.sent, []
                for to, frame in out:
                    moved = True
                    payload = self.waves[to].links.receive(self.ctx[to], i, frame)
                    if payload is not None:
                        seen.append(payload)
                        self.waves[to].handle(self.ctx[to], i, payload)
        return seen


def test_immediate_votes_complete_the_wave():
    net = _Path(4, {})
    net.waves[0].start(net.ctx[0], 1, "x")
    net.pump()
    assert net.decided == [(1, True)]
    assert sorted(net.voted) == [0, 1, 2, 3]


def test_a_deferred_vote_holds_the_echo_but_not_the_probe():
    net = _Path(4, {1: None})
    net.waves[0].start(net.ctx[0], 1, "x")
    seen = net.pump()
    # the probe went past robot 1 to the end of the path and robots 2, 3 echoed
    assert sorted(net.voted) == [0, 1, 2, 3]
    assert any(isinstance(m, WaveEcho) and m.child for m in seen)
    assert net.decided == [] and net.waves[1].awaiting_vote
    net.waves[1].cast(net.ctx[1], True)
    net.pump()
    assert net.decided == [(1, True)]
    assert not net.waves[1].awaiting_vote


def test_a_no_goes_up_at_once_without_waiting_for_the_subtree():
    # robot 3 defers for ever; robot 2 says no: the root learns the wave failed anyway
    net = _Path(4, {2: False, 3: None})
    net.waves[0].start(net.ctx[0], 1, "x")
    net.pump()
    assert net.decided == [(1, False)]
    assert net.waves[3].awaiting_vote  # still in wave 1; a newer probe will take it along
    net.waves[0].start(net.ctx[0], 2, "x")
    net.votes.update({2: True, 3: True})
    net.pump()
    assert net.decided == [(1, False), (2, True)]


def test_casting_without_a_deferred_vote_is_an_error():
    net = _Path(2, {})
    net.waves[0].start(net.ctx[0], 1, "x")
    with pytest.raises(RuntimeError, match="no deferred vote"):
        net.waves[0].cast(net.ctx[0], True)


def test_probe_payload_is_forwarded_unchanged():
    net = _Path(3, {})
    net.waves[0].start(net.ctx[0], 7, ("decision", 3))
    probes = [m for m in net.pump() if isinstance(m, Probe)]
    assert {(p.k, p.payload) for p in probes} == {(7, ("decision", 3))}


def test_a_wave_refuses_to_start_without_neighbours() -> None:
    import pytest

    from swarm_des.testing import FakeContext

    wave = EchoWave(ReliableLinks(0.06), lambda c, k, p: True, lambda c, k, p, ok: None)
    with pytest.raises(RuntimeError, match="EchoWave.neighbours unknown"):
        wave.start(FakeContext(id=3), 1, None)
    alone = EchoWave(
        ReliableLinks(0.06), lambda c, k, p: True, lambda c, k, p, ok: None, neighbours=()
    )
    decided = []
    alone.decide = lambda c, k, p, ok: decided.append((k, ok, alone.count))
    alone.start(FakeContext(id=3), 1, None)
    assert decided == [(1, True, 1)]  # a robot that really is alone decides at once
