"""What ``swarm-des run ... --out`` writes beside the trace: run data, messages, plug-ins."""

from __future__ import annotations

import json

import swarm_des
from swarm_des.cli import main
from swarm_des.run_outputs import output_plugins


def test_out_writes_run_data_and_with_messages_the_message_log(tmp_path, capsys):
    out = tmp_path / "g"
    rc = main(
        [
            "run",
            "gossip",
            "--robots",
            "15",
            "--seed",
            "3",
            "--loss",
            "0.2",
            "--duplication",
            "0.1",
            "--out",
            str(out),
            "--messages",
            "--json",
            "--quiet",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    run = swarm_des.load_run(out)
    assert run.messages is not None and len(run.messages)
    counts = run.messages["outcome"].value_counts()
    assert counts["lost"] > 0 and run.messages["duplicate"].any()
    sent = run.messages["msg_id"].nunique()
    assert sent <= summary.get("messages_sent", sent)
    assert run.robots == 15
    assert set(run.graph["layer"].unique()) <= {"range", "link"}


def test_without_messages_no_message_log_is_written(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["run", "gossip", "--robots", "8", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert (out / "graph.parquet").is_file() and not (out / "messages.parquet").exists()
    assert swarm_des.load_run(out).messages is None


def test_the_animation_and_the_replay_are_registered_output_plugins():
    names = [name for name, _ in output_plugins()]
    assert names == ["animation", "replay"]
