"""Trace records and atomic writers."""

import json

import pytest

from swarm_des.trace import (
    JsonlWriter,
    Snapshot,
    TraceEvent,
    atomic_write_text,
    read_jsonl,
    trace_digest,
)


def test_event_get_and_digest_is_order_sensitive():
    a = TraceEvent(1.0, 2, "state", (("state", "x"),))
    b = TraceEvent(2.0, 1, "state", (("state", "y"),))
    assert a.get("state") == "x" and a.get("nope", 5) == 5
    assert trace_digest([a, b]) == trace_digest([a, b])
    assert trace_digest([a, b]) != trace_digest([a])
    s = Snapshot(1.5, ((0.0, 1.0),), ("x",))
    assert trace_digest([a, b], [s]) != trace_digest([a, b])


def test_jsonl_writer_publishes_on_close(tmp_path):
    path = tmp_path / "t.jsonl"
    w = JsonlWriter(path)
    w.write(TraceEvent(0.5, 1, "wake"))
    assert not path.exists()  # nothing visible until complete
    w.close()
    rows = read_jsonl(path)
    assert rows == [{"t": 0.5, "robot": 1, "kind": "wake", "data": {}}]


def test_jsonl_writer_discards_on_error(tmp_path):
    path = tmp_path / "t.jsonl"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), JsonlWriter(path) as w:
        w.write(TraceEvent(0.5, 1, "wake"))
        raise RuntimeError
    assert path.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [path]


def test_atomic_write_replaces_whole_file(tmp_path):
    path = tmp_path / "a" / "s.json"
    atomic_write_text(path, json.dumps({"x": 1}))
    atomic_write_text(path, json.dumps({"x": 2}))
    assert json.loads(path.read_text()) == {"x": 2}
    assert len(list(path.parent.iterdir())) == 1
