"""The package's shape, as docs/architecture.md draws it: folders by stage, each importing
only the folders before it, no cycles, no runtime module over 400 lines."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "azeec"
# Each folder may import itself and those before it, never one after it.
LAYERS = ("base", "language", "data", "pipeline", "gltf", "compiler", "view", "cli", "dev")
RUNTIME = ("base", "language", "data", "pipeline", "gltf", "compiler", "view", "cli")


def modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(("azeec", *parts))] = path
    return found


def imports(name: str, path: Path) -> set[str]:
    """Every azeec module `name` imports, at any depth of the file (a function-level import
    is still an edge of the graph)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("azeec")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("azeec"):
                out.add(target)
                out |= {f"{target}.{a.name}" for a in node.names}
    known = modules()
    return {m for m in out if m in known and m != name}


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "azeec"


def test_every_folder_is_a_package_that_says_what_it_is():
    folders = [p for p in PACKAGE.iterdir() if p.is_dir() and not p.is_symlink() and p.name != "__pycache__"]
    assert {f.name for f in folders} >= set(LAYERS) - {"compiler"}
    for folder in folders:
        if folder.name == "static":
            continue
        init = folder / "__init__.py"
        assert init.exists(), folder
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 80, f"{init}: a paragraph saying what the folder holds"


def test_imports_run_down_the_layers_only():
    known = modules()
    back = []
    for name, path in known.items():
        here = layer(name)
        if here not in LAYERS:    # azeec/__init__.py and __main__.py sit above them all
            continue
        for target in imports(name, path):
            there = layer(target)
            if there == "azeec":
                continue
            if LAYERS.index(there) > LAYERS.index(here):
                back.append(f"{name} -> {target}")
    assert not back, back
    assert len(known) > 40


def test_no_import_cycles():
    known = modules()
    graph = {name: imports(name, path) for name, path in known.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    # a package's __init__ importing its own modules is not a cycle of the pipeline
    cycles = [c for c in cycles if not all(m.startswith(c[0]) or c[0].startswith(m) for m in c)]
    assert not cycles, cycles


@pytest.mark.parametrize("folder", RUNTIME)
def test_runtime_modules_stay_small(folder):
    paths = [PACKAGE / "compiler.py"] if folder == "compiler" else sorted((PACKAGE / folder).rglob("*.py"))
    assert paths
    long = {p.name: n for p in paths if (n := len(p.read_text().splitlines())) > 400}
    assert not long, f"azeec/{folder}: over 400 lines: {long}"
