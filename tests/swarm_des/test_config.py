"""Config records: every field's bad values give a ConfigError with a pinned message."""

import pytest

from swarm_des.config import (
    Crash,
    FaultConfig,
    Partition,
    RadioConfig,
    SwarmConfig,
    load_toml,
    save_toml,
)
from swarm_des.errors import ConfigError, SwarmDESError

BAD_SWARM = [
    ({"robots": 0}, r"SwarmConfig.robots: must be an integer >= 1; got 0"),
    ({"robots": 2.5}, r"SwarmConfig.robots: must be an integer; got 2.5"),
    ({"robots": True}, r"SwarmConfig.robots: must be an integer; got True"),
    ({"arena": (0, 5)}, r"SwarmConfig.arena: must be two sizes > 0; got \(0, 5\)"),
    ({"arena": 5}, r"SwarmConfig.arena: must be a pair of numbers; got 5"),
    ({"arena": (1, float("nan"))}, r"SwarmConfig.arena: must be a finite number; got nan"),
    ({"sensing_range": 0}, r"SwarmConfig.sensing_range: must be > 0; got 0"),
    ({"comm_range": -1.0}, r"SwarmConfig.comm_range: must be > 0; got -1.0"),
    ({"speed": -0.1}, r"SwarmConfig.speed: must be >= 0; got -0.1"),
    ({"control_period": 0.0}, r"SwarmConfig.control_period: must be > 0; got 0.0"),
    ({"control_jitter": -1}, r"SwarmConfig.control_jitter: must be >= 0; got -1"),
    (
        {"control_jitter": 0.05},
        r"SwarmConfig.control_jitter: must be < control_period \(0.05\); got 0.05",
    ),
    (
        {"dormant": (3, 2)},
        r"SwarmConfig.dormant: must be \(t_min, t_max\) with 0 <= t_min <= t_max; got \(3, 2\)",
    ),
    ({"dormant": "2-6"}, r"SwarmConfig.dormant: must be a pair of numbers; got '2-6'"),
    ({"range_noise": -0.1}, r"SwarmConfig.range_noise: must be >= 0; got -0.1"),
    ({"bearing_noise": "x"}, r"SwarmConfig.bearing_noise: must be a finite number; got 'x'"),
    ({"snapshot_interval": 0}, r"SwarmConfig.snapshot_interval: must be > 0; got 0"),
    ({"radio": 3}, r"SwarmConfig.radio: must be a RadioConfig; got 3"),
    ({"faults": "none"}, r"SwarmConfig.faults: must be a FaultConfig; got 'none'"),
    (
        {"faults": FaultConfig(crashes=(Crash(robot=9, time=1.0),))},
        r"SwarmConfig.faults.crashes: must be robot ids < robots \(3\); got 9",
    ),
    (
        {"faults": FaultConfig(partitions=(Partition(robots=(1, 7), start=0, end=1),))},
        r"SwarmConfig.faults.partitions: must be robot ids < robots \(3\); got 7",
    ),
]


@pytest.mark.parametrize(("change", "message"), BAD_SWARM)
def test_swarm_config_bad_values(change, message):
    fields = {"robots": 3, **change}
    with pytest.raises(ConfigError, match=f"^{message}$"):
        SwarmConfig(**fields)


BAD_RADIO = [
    ({"latency": "gauss:1"}, r"RadioConfig.latency: must be one of const:x, uniform:a,b"),
    ({"latency": "uniform:0.2,0.1"}, r"RadioConfig.latency: uniform bounds must satisfy"),
    ({"latency": "exp:0"}, r"RadioConfig.latency: exp mean must be > 0; got 'exp:0'"),
    ({"latency": "exp:a"}, r"RadioConfig.latency: parameters of 'exp' must be numbers"),
    ({"latency": "const:1,2"}, r"RadioConfig.latency: 'const' takes 1 finite number"),
    ({"latency": "const:-1"}, r"RadioConfig.latency: const latency must be >= 0"),
    ({"latency": "lognormal:0,-1"}, r"RadioConfig.latency: lognormal sigma must be >= 0"),
    ({"latency": 5}, r"RadioConfig.latency: must be a latency spec string; got 5"),
    ({"loss": 1.0}, r"RadioConfig.loss: must be a probability in \[0, 1\); got 1.0"),
    ({"loss": -0.1}, r"RadioConfig.loss: must be >= 0; got -0.1"),
    ({"duplication": 2}, r"RadioConfig.duplication: must be a probability in \[0, 1\); got 2"),
]


@pytest.mark.parametrize(("change", "message"), BAD_RADIO)
def test_radio_config_bad_values(change, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        RadioConfig(**change)


BAD_FAULTS = [
    (lambda: Crash(robot=-1, time=1), r"Crash.robot: must be an integer >= 0; got -1"),
    (lambda: Crash(robot=1, time=-2), r"Crash.time: must be >= 0; got -2"),
    (
        lambda: Partition(robots=(), start=0, end=1),
        r"Partition.robots: must be a non-empty list of robot ids; got \(\)",
    ),
    (lambda: Partition(robots=(1,), start=2, end=1), r"Partition.end: must be > start \(2\)"),
    (lambda: Partition(robots=(1,), start=-1, end=1), r"Partition.start: must be >= 0; got -1"),
    (
        lambda: FaultConfig(crashes=(Crash(robot=1, time=1), Crash(robot=1, time=2))),
        r"FaultConfig.crashes: must be at most one crash per robot; got \[1, 1\]",
    ),
    (lambda: FaultConfig(crashes=(3,)), r"FaultConfig.crashes: must be a list of Crash; got 3"),
]


@pytest.mark.parametrize(("build", "message"), BAD_FAULTS)
def test_fault_config_bad_values(build, message):
    with pytest.raises(ConfigError, match=f"^{message}"):
        build()


def test_config_error_is_value_error_and_swarm_error():
    with pytest.raises(ValueError):
        SwarmConfig(robots=0)
    with pytest.raises(SwarmDESError):
        SwarmConfig(robots=0)


def test_records_are_frozen_and_keyword_only():
    cfg = SwarmConfig(robots=3)
    with pytest.raises(AttributeError):
        cfg.robots = 4  # type: ignore[misc]
    with pytest.raises(TypeError):
        SwarmConfig(3)  # type: ignore[misc]


def test_replace_validates():
    cfg = SwarmConfig(robots=3)
    assert cfg.replace(robots=5).robots == 5
    with pytest.raises(ConfigError, match="SwarmConfig.robots"):
        cfg.replace(robots=-5)


def test_toml_round_trip(tmp_path):
    cfg = SwarmConfig(
        robots=7,
        arena=(3.0, 4.0),
        dormant=(0.5, 1.5),
        snapshot_interval=0.25,
        radio=RadioConfig(latency="exp:0.05", loss=0.1, duplication=0.05),
        faults=FaultConfig(
            partitions=(Partition(robots=(1, 2), start=1.0, end=2.0),),
            crashes=(Crash(robot=3, time=0.5),),
        ),
    )
    path = tmp_path / "c.toml"
    save_toml(path, cfg, {"protocol": {"name": "x", "k": 3}})
    loaded, tables = load_toml(path)
    assert loaded == cfg
    assert tables["protocol"] == {"name": "x", "k": 3}


def test_toml_errors_name_file_and_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[swarm]\nrobots = 3\nspeeed = 2\n")
    with pytest.raises(ConfigError, match=r"bad.toml: \[swarm\] has unknown key 'speeed'"):
        load_toml(p)
    p.write_text("[swarm]\nrobots = -3\n")
    with pytest.raises(ConfigError, match=r"bad.toml: SwarmConfig.robots: must be an integer"):
        load_toml(p)
    p.write_text("[swarm\nrobots = 3\n")
    with pytest.raises(ConfigError, match=r"bad.toml: not valid TOML"):
        load_toml(p)
    with pytest.raises(ConfigError, match=r"missing.toml: config file not found"):
        load_toml(tmp_path / "missing.toml")
    p.write_text("[swarm.radio]\nloss = 2\n[swarm]\nrobots = 3\n")
    with pytest.raises(ConfigError, match=r"RadioConfig.loss: must be a probability"):
        load_toml(p)
