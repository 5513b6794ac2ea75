"""Architecture rules that hold for the whole code base."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _typing_only(tree: ast.AST) -> set[int]:
    """Ids of the import nodes inside ``if TYPE_CHECKING:`` blocks (never run)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return skip


def modules_imported(path: Path) -> set[str]:
    """Every absolute module a file imports when run, at any depth (function-level too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _typing_only(tree)
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


def imports_of(path: Path) -> set[str]:
    return {m.split(".")[0] for m in modules_imported(path)}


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


# ---- the stage packages of protocols/ ------------------------------------------------------

STAGES = ("gossip", "aggregation", "consensus", "roles", "loop_formation", "reshape", "missions")
SHARED = ("base", "blocks", "rules", "oracles")


def protocol_parts(path: Path) -> set[str]:
    """The second-level names of ``protocols`` a file imports (``consensus``, ``blocks``...)."""
    return {
        m.split(".")[1]
        for m in modules_imported(path)
        if m.startswith("protocols.") and m.count(".") >= 1
    }


def package_of(path: Path) -> str:
    rel = path.relative_to(ROOT / "protocols")
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def test_protocols_is_made_of_the_stage_and_shared_packages():
    found = {
        p.name for p in (ROOT / "protocols").iterdir() if p.is_dir() and p.name != "__pycache__"
    }
    assert found == set(STAGES) | {"blocks", "rules", "oracles"}
    loose = {p.name for p in (ROOT / "protocols").glob("*.py")}
    assert loose == {"__init__.py", "base.py"}, f"modules outside the packages: {loose}"


def test_stage_packages_import_only_blocks_rules_and_the_kernel():
    for path in sources("protocols"):
        own = package_of(path)
        if own not in STAGES or own == "missions":
            continue
        other = protocol_parts(path) - {own, "base", "blocks", "rules"}
        assert not other, f"{path.relative_to(ROOT)} imports protocols.{sorted(other)}"


def test_blocks_rules_and_oracles_import_no_stage():
    allowed = {
        "blocks": {"base", "blocks", "rules"},
        "rules": {"rules"},
        "oracles": {"oracles", "rules"},
    }
    for path in sources("protocols"):
        own = package_of(path)
        if own in allowed:
            bad = protocol_parts(path) - allowed[own]
            assert not bad, f"{path.relative_to(ROOT)} imports protocols.{sorted(bad)}"


def test_no_protocol_module_imports_a_runner():
    for path in sources("protocols"):
        if path.stem.endswith("run") or path.stem in ("cli", "stage", "__init__"):
            continue
        runners = {m for m in modules_imported(path) if re.search(r"\.\w*run$", m)}
        assert not runners, f"{path.relative_to(ROOT)} imports the runner {sorted(runners)}"


def test_the_kernel_has_no_import_cycle():
    import networkx as nx

    graph = nx.DiGraph()
    for path in sources("swarm_des"):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        graph.add_node(name)
        for m in modules_imported(path):
            if m.startswith("swarm_des."):
                target = (
                    m if (ROOT / (m.replace(".", "/") + ".py")).exists() else m.rsplit(".", 1)[0]
                )
                if target != name and target != "swarm_des":
                    graph.add_edge(name, target)
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import cycles in the kernel: {cycles}"


def test_every_stage_package_has_its_parts():
    for stage in STAGES:
        folder = ROOT / "protocols" / stage
        assert (folder / "protocol.py").exists(), f"protocols/{stage} has no protocol.py"
        if stage != "missions":
            assert (folder / "cli.py").exists(), f"protocols/{stage} has no cli.py"
    for stage in ("aggregation", "consensus", "roles", "loop_formation", "reshape"):
        assert (ROOT / "protocols" / stage / "stage.py").exists(), f"{stage} has no stage.py"
