"""The README's commands are the ones CI runs, and its example works."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def bash_blocks() -> list[str]:
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", README, re.S)]


def test_readme_starts_with_demo_and_test_commands():
    blocks = bash_blocks()
    assert len(blocks) >= 2
    assert "swarm-des run" in blocks[0]
    assert "pytest" in blocks[1]


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    commands = [
        line
        for line in ci.splitlines()
        if line and not line.startswith(("#", "set ", "cd ", "bash .ci/"))  # set-up scripts
    ]
    assert commands == [bash_blocks()[1]]


def test_python_example_runs():
    code = re.findall(r"```python\n(.*?)```", README, re.S)[0]
    exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
