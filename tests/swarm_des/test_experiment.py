"""Sweeps: results by key, resume after interruption, seeds independent of scheduling."""

from concurrent.futures import ThreadPoolExecutor

import pytest

from protocols.gossip.protocol import EchoMax
from swarm_des.config import SwarmConfig
from swarm_des.errors import ConfigError
from swarm_des.experiment import RunSpec, run_many, sweep_seeds
from swarm_des.simulation import Simulation

CALLS: list[str] = []


def gossip_task(spec: RunSpec) -> dict:
    CALLS.append(spec.key)
    if spec.params.get("fail"):
        raise RuntimeError("injected failure")
    cfg = SwarmConfig(robots=spec.params["robots"], arena=(2.0, 2.0), dormant=(0.0, 0.2))
    r = Simulation(cfg, lambda i: EchoMax(), seed=spec.seed).run(until=30.0)
    return {"digest": r.digest(), "events": r.events}


def specs(n=4, fail_at=None):
    return [
        RunSpec(key=f"g{i}", seed=s, params={"robots": 12, "fail": i == fail_at})
        for i, s in enumerate(sweep_seeds(3, n))
    ]


def test_results_do_not_depend_on_scheduling(tmp_path):
    a = run_many(gossip_task, specs(), tmp_path / "a", executor=ThreadPoolExecutor(1))
    b = run_many(gossip_task, specs(), tmp_path / "b", executor=ThreadPoolExecutor(3), batch=2)
    assert a == b
    assert len({r["result"]["digest"] for r in a.values()}) == 4


def test_interrupted_sweep_resumes(tmp_path):
    CALLS.clear()
    with pytest.raises(RuntimeError, match="injected"):
        run_many(gossip_task, specs(fail_at=2), tmp_path, executor=ThreadPoolExecutor(1))
    done = sorted(p.name for p in tmp_path.iterdir())
    assert {"g0.json", "g1.json"} <= set(done) and "g2.json" not in done
    assert all(name.endswith(".json") and not name.startswith(".") for name in done)
    CALLS.clear()
    got = run_many(gossip_task, specs(), tmp_path, executor=ThreadPoolExecutor(1))
    expect = [k for k in ("g0", "g1", "g2", "g3") if f"{k}.json" not in done]
    assert CALLS == expect  # only the runs that had not finished
    assert sorted(got) == ["g0", "g1", "g2", "g3"]


def test_process_pool_default(tmp_path):
    got = run_many(gossip_task, specs(2), tmp_path, max_workers=2)
    assert len(got) == 2


def test_bad_specs():
    with pytest.raises(ConfigError, match=r"RunSpec.key: must be a plain file name"):
        RunSpec(key="a/b", seed=1)
    with pytest.raises(ConfigError, match=r"keys must be unique; 'x' repeats"):
        run_many(gossip_task, [RunSpec(key="x", seed=1), RunSpec(key="x", seed=2)], "/tmp")
