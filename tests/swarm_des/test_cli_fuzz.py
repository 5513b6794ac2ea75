"""Fuzz: generated flags and TOML files give a normal run or one line and exit 2, never a
traceback."""

import json
import string

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm_des.cli import main

NUMBER_WORDS = st.one_of(
    st.integers(-5, 40).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", "x", "1e308", "nan", "-0", "3@1", "0,1@0:1", "exp:0.01"]),
)
FLAGS = st.lists(
    st.tuples(
        st.sampled_from(
            [
                "--robots",
                "--seed",
                "--loss",
                "--duplication",
                "--latency",
                "--period",
                "--crash",
                "--partition",
                "--until",
                "--degree",
                "--rto",
                "--bogus",
            ]
        ),  # fmt: skip
        NUMBER_WORDS,
    ),
    max_size=4,
)
SCALARS = st.one_of(
    st.integers(-3, 30),
    st.floats(-1, 2, allow_nan=False),
    st.booleans(),
    st.text(string.ascii_letters + ":,.@0123456789", max_size=8),
    st.lists(st.integers(0, 5), max_size=2),
)
KEYS = st.sampled_from(
    ["robots", "loss", "latency", "radio", "faults", "moving", "rto", "until", "degree",
     "seed", "scenario", "comm_range", "dormant", "typo"]
)  # fmt: skip
TABLES = st.dictionaries(
    st.sampled_from(["swarm", "protocol", "run", "swarn"]),
    st.dictionaries(KEYS, SCALARS, max_size=3),
    max_size=3,
)


@pytest.mark.slow
@settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(flags=FLAGS, tables=TABLES, top=st.booleans())
def test_cli_never_tracebacks(tmp_path_factory, capsys, flags, tables, top):
    folder = tmp_path_factory.mktemp("fuzz")
    argv = ["run", "gossip", "--json"]
    for flag, word in flags:
        argv += [flag, word]
    if tables or top:
        doc = {**tables, **({"stray": 1} if top else {})}
        (folder / "c.toml").write_text(tomli_w.dumps(doc))
        argv += ["--config", str(folder / "c.toml")]
    robots = [w for f, w in flags if f == "--robots"]
    if not robots or not robots[-1].isdigit() or int(robots[-1]) > 40:
        argv += ["--robots", "12"]  # keep every run small
    argv += ["--until", "20"]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's --help / --version only
        code = exc.code
    out, err = capsys.readouterr()
    if code == 0:
        assert json.loads(out)["robots"] >= 1
    else:
        assert code == 2, (argv, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("swarm-des: error:"), (argv, err)
