"""One rounding of every output, numpy values made plain, folders that appear whole."""

import json

import numpy as np
import pytest

from swarm_des.outputs import FLOAT_DIGITS, OutputError, RunFolder, tidy


def test_tidy_rounds_and_makes_numpy_plain():
    got = tidy({"n": np.int64(3), "x": np.float64(0.1 + 0.2), "a": np.arange(2), "t": (1, 2.5)})
    assert got == {"n": 3, "x": 0.3, "a": [0, 1], "t": [1, 2.5]}
    assert type(got["n"]) is int and json.dumps(got)
    assert tidy(-1e-9) == 0.0 and str(tidy(-1e-9)) == "0.0"  # no "-0.0"
    assert tidy(float("inf")) is None
    assert tidy(1.23456789, None) == 1.23456789  # configs stay exact
    assert tidy(1.23456789) == round(1.23456789, FLOAT_DIGITS)


def test_folder_appears_only_on_commit(tmp_path):
    folder = RunFolder(tmp_path / "run")
    (folder.tmp / "a.txt").write_text("x")
    assert not (tmp_path / "run").exists()
    folder.commit()
    assert (tmp_path / "run" / "a.txt").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    with pytest.raises(OutputError, match="is not empty"):
        RunFolder(tmp_path / "run")
    again = RunFolder(tmp_path / "run", force=True)
    (again.tmp / "b.txt").write_text("y")
    again.discard()  # an interrupted run: the old folder is untouched
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
