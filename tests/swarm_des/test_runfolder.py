"""The run-folder contract: a header that says what made the run, a config that re-runs it."""

import json
import tomllib

import pytest

from swarm_des.cli import main
from swarm_des.commands import replay

SCENARIOS = {
    "gossip": ["--robots", "20", "--loss", "0.1"],
    "consensus": ["--network", "30-1", "--decisions", "2", "--latency", "exp:0.02"],
    "roles": ["--network", "30-1", "--relay", "flood", "--gossip", "7"],
    "aggregate": ["--robots", "10", "--until", "200"],
    "reshape": ["--robots", "10", "--shape", "square"],
    "full": ["--robots", "10", "--shapes", "square,triangle"],
    "loop-first": ["--robots", "10", "--shapes", "square,triangle", "--loop-roles", "wave"],
    "loop-formation": ["--robots", "8"],
}


def test_every_installed_scenario_is_covered():
    from importlib.metadata import entry_points

    assert set(SCENARIOS) == {ep.name for ep in entry_points(group="swarm_des.scenarios")}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_folder_replays_to_the_same_digest(name, tmp_path, capsys):
    out = tmp_path / name
    assert main(["run", name, *SCENARIOS[name], "--seed", "3", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    head = doc["header"]
    assert list(doc)[0] == "header"
    assert head["scenario"] == name and head["seed"] == 3 and len(head["digest"]) == 64
    assert {"swarm_des", "python", "simpy", "numpy"} <= set(head["versions"])
    assert head["config"]["swarm"]["radio"]["latency"]
    config = tomllib.loads((out / "config.toml").read_text())
    assert config["run"] == {"scenario": name, "seed": 3}
    assert config["protocol"]  # the scenario's own settings, read back by --config
    got = replay(out)
    assert got["matches"], got
    if name in ("consensus", "roles", "aggregate", "reshape", "loop-formation"):
        assert head["config"]["protocol_params"]  # every field of the protocol's parameters
    assert main(["replay", str(out)]) == 0
    assert "digest matches" in capsys.readouterr().out


def test_protocol_table_is_read_back(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["run", "consensus", "--network", "30-2", "--decisions", "2", "--out", str(out),
                 "--json", "--seed", "5"]) == 0  # fmt: skip
    first = json.loads(capsys.readouterr().out)
    assert main(["run", "consensus", "--config", str(out / "config.toml"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["decisions"] == 2 and again["network"] == "30-2" and again["seed"] == 5
    assert again["digest"] == first["digest"]
    # a flag still wins over the file
    assert main(["run", "consensus", "--config", str(out / "config.toml"), "--decisions", "3",
                 "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["decisions"] == 3


def test_roles_settings_survive_the_config(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["run", "roles", "--relay", "flood", "--gossip", "7", "--out", str(out), "--json"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(["run", "roles", "--config", str(out / "config.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["message_copies"] == first["message_copies"]


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("[protocol]\ndecisons = 2\n", "[protocol] has unknown key 'decisons'"),
        ("[protocol]\ndecisions = 'two'\n", "[protocol] decisions: must be an integer"),
        ("[protocol]\nmode = 'lockstep'\n", "[protocol] mode: must be one of async, rounds"),
        ("[swarn]\nrobots = 3\n", "unknown table [swarn]"),
        ("robots = 3\n", "unknown top-level key 'robots'"),
        ("[swarm]\nrobot = 3\n", "[swarm] has unknown key 'robot'"),
        ("[swarm]\nfaults = 'x'\n", "[swarm] faults: must be a table"),
        ("[run]\nseed = 'x'\n", "[run] seed: must be an integer"),
        ("[run]\nscenario = 'gossip'\n", "[run] scenario is 'gossip', not 'consensus'"),
    ],
)
def test_config_errors_are_one_line_naming_file_table_and_key(tmp_path, capsys, toml, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    assert main(["run", "consensus", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swarm-des: error:")
    assert str(cfg) in err[0] and message in err[0]


def test_swarm_robots_reach_the_scenario(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[swarm]\nrobots = 14\n")
    assert main(["run", "gossip", "--config", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robots"] == 14


def test_summary_floats_are_rounded_config_exact(tmp_path):
    out = tmp_path / "g"
    assert main(["run", "gossip", "--robots", "12", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    for key in ("sim_time", "wall_s", "done_time"):
        assert round(doc[key], 6) == doc[key]
    config = tomllib.loads((out / "config.toml").read_text())
    side = config["swarm"]["arena"][0]
    assert round(side, 6) != side  # the exact arena a re-run needs


def test_shape_file_is_copied_and_named_by_hash(tmp_path, capsys):
    from swarm_des.shapes import catalogue_shape

    shape = catalogue_shape("square", 10)
    csv = tmp_path / "my shape.csv"
    csv.write_text("x,y\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in shape.points))
    out = tmp_path / "run"
    argv = ["run", "reshape", "--robots", "10", "--shape", str(csv), "--until", "60"]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    head = json.loads((out / "summary.json").read_text())["header"]
    assert head["inputs"]["shape"]["file"] == "my shape.csv"
    assert len(head["inputs"]["shape"]["sha256"]) == 64
    assert str(tmp_path) not in (out / "config.toml").read_text()  # no absolute path
    csv.unlink()  # the folder alone re-runs
    assert replay(out)["matches"]
