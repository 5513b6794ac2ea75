"""docs/writing-a-protocol.md builds a working protocol: the guide's own code, run."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "writing-a-protocol.md"
BLOCK = re.compile(r"```(\w+)\n(.*?)```", re.S)


def guide_blocks() -> list[tuple[str, str]]:
    return BLOCK.findall(GUIDE.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def package(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The guide's package, written from its code blocks, with its entry point declared."""
    home = tmp_path_factory.mktemp("guide")
    files = 0
    for lang, body in guide_blocks():
        first = body.splitlines()[0]
        if lang == "python" and first.startswith("# file: "):
            path = home / first.removeprefix("# file: ").strip()
            path.parent.mkdir(parents=True, exist_ok=True)
            (path.parent / "__init__.py").touch()
            path.write_text(body, encoding="utf-8")
            files += 1
        elif lang == "toml":
            groups = tomllib.loads(body)["project"]["entry-points"]
            info = home / "gradient_guide-0.1.dist-info"  # what pip install would write
            info.mkdir()
            (info / "METADATA").write_text("Metadata-Version: 2.1\nName: gradient-guide\n")
            lines = []
            for group, eps in groups.items():
                lines.append(f"[{group}]")
                lines += [f"{name} = {target}" for name, target in eps.items()]
            (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    assert files == 4, f"the guide should hold four files; found {files}"
    return home


def _run(package: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(package), str(ROOT)]))
    return subprocess.run(
        [sys.executable, *args], cwd=package, env=env, capture_output=True, text=True, timeout=300
    )


def test_the_guides_unit_test_passes(package: Path) -> None:
    out = _run(package, "-m", "pytest", "-q", "-p", "no:cacheprovider", "gradient")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "1 passed" in out.stdout


def test_the_guides_scenario_runs_from_the_command_line(package: Path) -> None:
    cli = ("-m", "swarm_des.cli", "run", "gradient")
    out = _run(package, *cli, "--robots", "30", "--seed", "1", "--loss", "0.2", "--json")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["correct"] is True and summary["reached"] >= 2
    assert summary["stop_reason"] == "stop_when"
    again = _run(package, *cli, "--robots", "30", "--seed", "1", "--loss", "0.2", "--json")
    assert json.loads(again.stdout)["messages_sent"] == summary["messages_sent"]
    listed = _run(package, "-m", "swarm_des.cli", "run", "--help")
    assert "gradient" in listed.stdout


def test_the_guide_uses_only_public_names() -> None:
    code = "\n".join(body for lang, body in guide_blocks() if lang == "python")
    private = re.findall(r"from (?:swarm_des|protocols)[\w.]* import [^\n]*\b_\w+", code)
    assert not private, private
