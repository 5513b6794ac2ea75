"""Bad input gets one line on stderr and exit code 2, saying what is out of range."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from swarm_des.cli import main
from swarm_des.config import (
    SwarmConfig,
    count_flag,
    parse_crash,
    parse_partition,
    positive_flag,
)
from swarm_des.errors import ConfigError, DataFileError
from swarm_des.latency import parse_latency
from swarm_des.networks import (
    check_network_path,
    generate_network,
    read_network,
    write_network,
)
from swarm_des.resources import available_memory, check_memory
from swarm_des.simulation import Simulation


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit code and stderr of the command run in this process."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse errors exit from inside main
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def one_line_error(code: int, err: str, message: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("swarm-des: error:"), err
    assert message in lines[0], err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robots", "-5"], "argument --robots: must be an integer >= 1; got '-5'"),
        (["--robots", "0"], "argument --robots: must be an integer >= 1"),
        (["--degree", "0"], "argument --degree: must be a finite number > 0; got '0'"),
        (["--degree", "-1"], "argument --degree: must be a finite number > 0"),
        (["--degree", "nan"], "argument --degree: must be a finite number > 0"),
        (["--rto", "-1"], "argument --rto: must be a finite number > 0; got '-1'"),
        (["--crash", "3@-1"], "--crash: TIME must be a finite time >= 0 (seconds); got '3@-1'"),
        (["--crash", "3@inf"], "--crash: TIME must be a finite time >= 0"),
        (["--crash", "x@1"], "--crash: ROBOT must be an integer; got 'x@1'"),
        (["--crash=-2@1"], "--crash: ROBOT must be an id >= 0"),
        (["--partition", "1,2@5:3"], "--partition: END must be a finite time after START (5)"),
        (["--partition", "1,2@-1:3"], "--partition: START must be a finite time >= 0"),
        (["--partition", "1,a@1:3"], "--partition: IDS must be an integer"),
        (["--latency", "lognormal:1000,1"], "exp(mu + 6 sigma) overflows a float"),
        (["--latency", "const:1e308"], "longer than the run's horizon of 60 s"),
        (["--latency", "lognormal:10,0.1"], "longer than the run's horizon of 60 s"),
        (["--robots", "10000000000"], "SwarmConfig.robots: 10000000000 needs about"),
    ],
)
def test_run_flags_out_of_range(argv, message, capsys) -> None:
    code, err = cli(["run", "gossip", "--quiet", *argv], capsys)
    one_line_error(code, err, message)


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ('faults = "x"', '[swarm] faults: must be a table; got \'x\''),
        ("radio = 5", "[swarm] radio: must be a table; got 5"),
        ("[swarm.faults]\ncrashes = 5", "[swarm] faults.crashes: must be a list of tables"),
        ("[swarm.faults]\npartitions = [1]", "[swarm] faults.partitions: must be a list of"),
        ("[swarm.faults]\ncrashes = [5]", "[swarm] faults.crashes: must be a list of tables"),
    ],
)
def test_toml_values_of_the_wrong_kind(toml, message, tmp_path, capsys) -> None:
    path = tmp_path / "c.toml"
    path.write_text(f"[swarm]\nrobots = 30\n{toml}\n")
    code, err = cli(["run", "gossip", "--config", str(path)], capsys)
    one_line_error(code, err, message)
    with pytest.raises(ConfigError, match="must be a"):
        SwarmConfig.from_dict(_toml(path)["swarm"])


def _toml(path: Path) -> dict:
    import tomllib

    return tomllib.loads(path.read_text())


def test_flag_parsers_accept_good_values() -> None:
    assert parse_crash("3@1.5").time == 1.5
    part = parse_partition("2,1@0:3")
    assert (part.robots, part.start, part.end) == ((1, 2), 0.0, 3.0)
    assert count_flag("7") == 7 and positive_flag("0.25") == 0.25
    with pytest.raises(argparse.ArgumentTypeError):
        count_flag("1.5")


def test_a_latency_whose_median_outlasts_the_run_is_refused_by_the_kernel() -> None:
    assert parse_latency("exp:2").median == pytest.approx(2 * 0.6931471805599453)
    config = SwarmConfig(robots=2, radio={"latency": "const:5"})
    with pytest.raises(ConfigError, match="median.*5 s is longer than the run's horizon of 4 s"):
        Simulation(config, lambda i: object(), seed=0).run(until=4.0)
    Simulation(config, lambda i: object(), seed=0).run(until=6.0)  # long enough: runs


def test_memory_estimate_refuses_what_cannot_fit() -> None:
    with pytest.raises(ConfigError, match=r"robots: 1000 needs about 32 MB .* than the 1 MB"):
        check_memory("robots", 1000, 32_000, available=1_000_000)
    check_memory("robots", 10, 32_000, available=1_000_000)
    check_memory("robots", 10**12, 32_000, available=None)  # unknown: not refused
    avail = available_memory()
    assert avail is None or avail > 0


def test_a_huge_network_is_refused_before_any_work() -> None:
    with pytest.raises(ConfigError, match="size: 100000000000 needs about 20 TB"):
        generate_network(10**11, seed=1)


def test_network_generate_into_a_folder_names_the_file_after_its_size(tmp_path, capsys) -> None:
    (tmp_path / "30-1.txt").write_text("0 0\n")
    code, _ = cli(["network", "generate", "--size", "30", "-o", str(tmp_path)], capsys)
    assert code == 0
    assert read_network(tmp_path / "30-2.txt").size == 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["30-1.txt", "30-2.txt"]  # no .tmp


@pytest.mark.parametrize(
    ("output", "message"),
    [
        ("nosuch/dir/x.txt", "folder {tmp}/nosuch/dir does not exist"),
        ("50-1.txt", "name says 50 nodes but the network has 30"),
        ("afile/x.txt", "folder {tmp}/afile is not a folder"),
    ],
)
def test_network_generate_bad_destination(output, message, tmp_path, capsys) -> None:
    (tmp_path / "afile").write_text("")
    code, err = cli(["network", "generate", "--size", "30", "-o", str(tmp_path / output)], capsys)
    one_line_error(code, err, message.format(tmp=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_write_network_failure_names_the_path_and_leaves_no_temporary(tmp_path) -> None:
    net = generate_network(5, seed=1)
    with pytest.raises(DataFileError, match="it is a folder"):
        write_network(net, tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:  # root writes anywhere; /proc below covers it
        ro.chmod(0o500)
        with pytest.raises(DataFileError, match="cannot write network"):
            write_network(net, ro / "5-1.txt")
    if Path("/proc/self").is_dir():
        with pytest.raises(DataFileError, match="/proc/x.txt: cannot write network"):
            write_network(net, "/proc/x.txt")
    assert list(ro.iterdir()) == []
    assert check_network_path(tmp_path, 5) == tmp_path / "5-1.txt"


@pytest.mark.parametrize(
    ("output", "message"),
    [
        ("p.xyz", "Format 'xyz' is not supported (supported formats: "),
        ("nosuch/p.png", "folder {tmp}/nosuch does not exist"),
    ],
)
def test_network_plot_bad_destination(output, message, tmp_path, capsys) -> None:
    code, err = cli(["network", "plot", "30-1", "-o", str(tmp_path / output)], capsys)
    one_line_error(code, err, message.format(tmp=tmp_path))


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a /proc file system")
def test_network_plot_to_an_unwritable_place_is_one_line(capsys) -> None:
    code, err = cli(["network", "plot", "30-1", "-o", "/proc/p.png"], capsys)
    one_line_error(code, err, "-o /proc/p.png: cannot write")
