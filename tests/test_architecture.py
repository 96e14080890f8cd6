"""The shape of the code, read from its source (AST): one-way stages, CLI-only argparse, no prints.

Oracle: DESIGN.md's data flow as declared by the registry -- a stage package may import only the
packages of its upstream stages (directly or transitively) and the leaf modules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import cavityrom
from cavityrom.registry import STAGES

ROOT = Path(cavityrom.__file__).parent


def _package_of(stage) -> str:
    return stage.compute.__module__.split(".")[1]


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        yield rel, ast.parse(path.read_text(encoding="utf-8"))


def _imported(rel: Path, tree: ast.AST) -> set[str]:
    """Top-level cavityrom subpackages/modules that ``rel`` imports (absolute or relative)."""
    parts = list(rel.parent.parts)
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = parts[: len(parts) - node.level + 1] if node.level > 1 else parts
                target = base + (node.module.split(".") if node.module else [])
                if not target and node.module is None:
                    target = [a.name for a in node.names]
                if target:
                    out.add(target[0])
                elif node.module is None:
                    out.update(a.name for a in node.names)
            elif node.module and node.module.startswith("cavityrom."):
                out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("cavityrom."))
    return out


def _allowed() -> dict[str, set[str]]:
    pkg = {st.name: _package_of(st) for st in STAGES}
    closure: dict[str, set[str]] = {}
    for st in STAGES:
        up = set()
        for u in st.upstream:
            up |= {pkg[u]} | closure[pkg[u]]
        closure[pkg[st.name]] = up
    return closure


def test_stage_packages_import_only_their_upstream():
    allowed = _allowed()
    stage_packages = set(allowed)
    bad = []
    for rel, tree in _modules():
        if len(rel.parts) < 2 or rel.parts[0] not in stage_packages:
            continue
        own = rel.parts[0]
        for name in _imported(rel, tree):
            if name in stage_packages and name != own and name not in allowed[own]:
                bad.append(f"{rel} imports {name}")
    assert not bad, bad
    assert allowed["control"] >= {"rom"} and "compare" not in allowed["control"]


def test_import_graph_reader_sees_a_cross_import():
    """The reader itself: a relative import of a sibling stage is found (else the test above could
    pass vacuously)."""
    tree = ast.parse("from ..compare.lines import x\nfrom .design import y\n")
    assert _imported(Path("control/disturbance.py"), tree) == {"compare", "control"}


def test_argparse_only_in_the_cli():
    users = [rel.as_posix() for rel, tree in _modules()
             if any(isinstance(n, ast.Import) and any(a.name == "argparse" for a in n.names)
                    for n in ast.walk(tree))]
    assert users, "argparse must be imported somewhere (the CLI)"
    assert all(u == "cli.py" or u.endswith("command.py") for u in users), users


def test_library_never_prints():
    printing = [rel.as_posix() for rel, tree in _modules() if rel.as_posix() != "cli.py"
                and any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                        and n.func.id == "print" for n in ast.walk(tree))]
    assert printing == []


def test_package_init_declares_all():
    for path in [ROOT / "__init__.py", *ROOT.glob("*/__init__.py")]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        assert any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "__all__" for t in n.targets)
                   for n in tree.body), path
