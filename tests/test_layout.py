"""Architecture rules that hold for the whole code base."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found


def sources(package: str) -> list[Path]:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no sources found in {package}"
    return files


def test_kernel_imports_no_protocol_or_analysis():
    for path in sources("swarm_des"):
        bad = imports_of(path) & {"protocols", "analysis"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_protocols_never_import_simpy():
    for path in sources("protocols"):
        assert "simpy" not in imports_of(path), f"{path.relative_to(ROOT)} imports simpy"


def test_analysis_never_imports_protocols_or_simpy():
    for path in sources("analysis"):
        bad = imports_of(path) & {"protocols", "simpy"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


GLOBAL_RANDOM = re.compile(
    r"(^|[^.\w])(random\.(random|randint|choice|uniform|seed|shuffle|gauss|sample)\("
    r"|np\.random\.(rand|randn|randint|random|seed|choice|uniform|normal|shuffle|permutation"
    r"|exponential|lognormal|poisson)\()"
)


def test_no_global_random_state():
    offenders = []
    for package in ("swarm_des", "protocols", "analysis", "bench"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if GLOBAL_RANDOM.search(line) or re.search(r"^\s*import random\b", line):
                    offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not offenders, "global random state used:\n" + "\n".join(offenders)


def test_the_grep_catches_what_it_should():
    assert GLOBAL_RANDOM.search("x = np.random.uniform(0, 1)")
    assert GLOBAL_RANDOM.search("random.choice(xs)")
    assert not GLOBAL_RANDOM.search("ctx.rng.uniform(0, 1)")
    assert not GLOBAL_RANDOM.search("np.random.default_rng(3)")


def test_only_plot_modules_import_matplotlib():
    for package in ("swarm_des", "protocols", "analysis"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if "matplotlib" in imports_of(path):
                assert path.parent.name == "analysis" and (
                    path.stem.startswith("plots") or path.stem == "animation"
                ), f"{path.relative_to(ROOT)} imports matplotlib"
