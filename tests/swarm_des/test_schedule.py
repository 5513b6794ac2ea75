"""Message schedules: the radio's schedule hook, Simulation(schedule=...), schedule files."""

from __future__ import annotations

import argparse
import json

import pytest

from protocols.gossip.protocol import EchoMax
from swarm_des.config import RadioConfig
from swarm_des.errors import ConfigError
from swarm_des.schedule import (
    CopyInfo,
    Perturbation,
    Schedule,
    format_schedule,
    load_schedule,
    save_schedule,
)
from swarm_des.schedule_cli import ReplayScheduleCommand, replay
from swarm_des.simulation import Simulation
from swarm_des.testing import check_messages, make_placement

PL = make_placement("trigrid", 12, 3)


def _sim(radio=None, **kw):
    cfg = PL.swarm_config(awake=True, radio=radio or RadioConfig())
    return Simulation(cfg, lambda i: EchoMax(), seed=1, positions=PL.positions, **kw)


class EveryNth:
    """A deterministic source: perturbs every n-th copy with ``action``."""

    def __init__(self, n, action, delay=0.0):
        self.n, self.action, self.delay = n, action, delay
        self.applied = []

    def fate(self, info):
        if info.copy % self.n:
            return None
        p = Perturbation(info.copy, self.action, self.delay).applied_to(info)
        self.applied.append(p)
        return p


def test_an_empty_schedule_without_loss_is_the_run_without_one():
    plain = _sim().run(until=20.0)
    scheduled = _sim(schedule=Schedule()).run(until=20.0)
    assert plain.digest() == scheduled.digest()
    assert plain.metrics == {**scheduled.metrics, "events": plain.metrics["events"]}


@pytest.mark.parametrize("action", ["lose", "delay", "duplicate"])
def test_each_action_reaches_the_copies_it_names(action):
    src = EveryNth(5, action, delay=0.3)
    sim = _sim(schedule=src, message_log=True)
    result = sim.run(until=30.0)
    assert src.applied and check_messages(sim.counters) is None
    log = {(r.msg_id, r.receiver, r.duplicate): r for r in sim.radio.log}
    for p in src.applied:
        assert p.kind in ("Data", "Ack") and p.sender != p.receiver
        copies = [r for r in sim.radio.log if r.sender == p.sender and r.receiver == p.receiver]
        assert any(abs(r.sent_at - p.time) < 1e-12 for r in copies)
    if action == "lose":
        assert sim.counters.lost_by_reason["loss"] == len(src.applied)
    if action == "duplicate":
        assert sim.counters.duplicated == len(src.applied)
        assert any(key[2] for key in log)
    if action == "delay":
        lat = [r.time - r.sent_at for r in sim.radio.log]
        assert max(lat) >= 0.3
    # the reliable links mask every perturbation: the election still ends
    assert all(p.done for p in sim.protocols) and result.stop_reason == "quiescent"


def test_a_saved_schedule_replays_the_run_exactly(tmp_path):
    src = EveryNth(7, "lose")
    first = _sim(radio=RadioConfig(loss=0.1, duplication=0.1), schedule=src).run(until=30.0)
    path = save_schedule(tmp_path / "s.json", Schedule(tuple(src.applied)))
    assert json.loads(path.read_text())["format"] == "swarm-des-schedule"
    sim = _sim(radio=RadioConfig(loss=0.1, duplication=0.1), schedule=path)
    again = sim.run(until=30.0)
    assert again.digest() == first.digest()
    assert sim.radio.schedule.applied == src.applied
    # ... and differs from the run without those losses
    assert _sim(radio=RadioConfig(loss=0.1, duplication=0.1)).run(until=30.0).digest() != (
        first.digest()
    )


def test_a_schedule_of_another_run_is_refused_by_name():
    wrong = Schedule((Perturbation(0, "lose", kind="Claim", sender=5, receiver=6),))
    with pytest.raises(ConfigError, match=r"copy 0 was Claim 5->6 when recorded but is Data"):
        _sim(schedule=wrong).run(until=5.0)


def test_bad_schedules_and_files_say_what_is_wrong(tmp_path):
    with pytest.raises(ConfigError, match="Perturbation.action: must be one of lose"):
        Perturbation(1, "drop")
    with pytest.raises(ConfigError, match="Perturbation.delay: must be a number >= 0"):
        Perturbation(1, "delay", -1.0)
    with pytest.raises(ConfigError, match="one per copy at most"):
        Schedule((Perturbation(1, "lose"), Perturbation(1, "delay")))
    with pytest.raises(ConfigError, match="Simulation.schedule: must be a ScheduleSource"):
        _sim(schedule=42)
    bad = tmp_path / "bad.json"
    bad.write_text("{\n  nope")
    with pytest.raises(ConfigError, match=r"bad.json:2: not JSON"):
        load_schedule(bad)
    bad.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ConfigError, match="not a swarm-des schedule"):
        load_schedule(bad)
    bad.write_text(json.dumps({"format": "swarm-des-schedule", "perturbations": [{"cp": 1}]}))
    with pytest.raises(ConfigError, match="bad.json: perturbations"):
        load_schedule(bad)
    with pytest.raises(ConfigError, match="cannot read schedule"):
        load_schedule(tmp_path / "missing.json")


def test_the_printed_schedule_is_in_time_order():
    perts = [
        Perturbation(9, "delay", 0.25).applied_to(CopyInfo(9, "State", 3, 4, 0.5, 0.01)),
        Perturbation(2, "lose").applied_to(CopyInfo(2, "Commit", 1, 2, 0.125, 0.01)),
        Perturbation(4, "duplicate", 0.1).applied_to(CopyInfo(4, "Ack", 2, 1, 0.25, 0.01)),
    ]
    assert format_schedule(perts) == (
        "3 perturbed message copies on robots [1, 2, 3, 4]:\n"
        "  t=0.125000  copy 2  Commit 1->2  lost\n"
        "  t=0.250000  copy 4  Ack 2->1  duplicated, again 0.1 s later\n"
        "  t=0.500000  copy 9  State 3->4  delayed by 0.25 s"
    )
    assert format_schedule([]) == "(no perturbed copies)"
    assert Schedule(tuple(perts)).robots == (1, 2, 3, 4)


def test_replay_schedule_command_runs_the_file(tmp_path, capsys):
    src = EveryNth(3, "lose")
    first = _sim(schedule=src).run(until=30.0)
    cfg = PL.swarm_config(awake=True)
    run = {
        "config": cfg.to_dict(),
        "seed": 1,
        "positions": PL.positions.tolist(),
        "until": 30.0,
        "protocol": "protocols.gossip.protocol:EchoMax",
    }
    path = save_schedule(tmp_path / "s.json", Schedule(tuple(src.applied), run))
    _, result, failure = replay(load_schedule(path), path)
    assert result.digest() == first.digest() and failure is None
    parser = argparse.ArgumentParser()
    command = ReplayScheduleCommand()
    command.add_arguments(parser)
    assert command.run(parser.parse_args([str(path), "--json"])) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["digest"] == first.digest() and summary["perturbed"] == len(src.applied)
    # a run table that cannot build the robots is one clear error
    broken = Schedule((), {**run, "protocol": "protocols.gossip.protocol:Nope"})
    with pytest.raises(
        ConfigError, match=r"run.protocol: cannot load 'protocols.gossip.protocol:Nope'"
    ):
        replay(broken, path)
    with pytest.raises(ConfigError, match="run.config: missing"):
        replay(Schedule(), path)
