"""The package's shape: no import cycle, no module over 500 lines, no private name imported
across modules (docs/design.md#package-layout).
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
MAX_LINES = 500


def _module_files(root: Path) -> dict[str, Path]:
    """Module name -> source file of every module and package under ``root``."""
    files = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path
    return files


def _imported(module: str, path: Path, known: Iterable[str]) -> set[str]:
    """The known modules that ``module`` imports anywhere in its source (functions too)."""
    known = set(known)
    base = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                head = base[: len(base) - node.level + 1]
                source = ".".join(head + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            names = [source] + [f"{source}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(n for n in names if n in known and n != module)
    return found


def _cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan's algorithm)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _import_graph(root: Path) -> dict[str, set[str]]:
    files = _module_files(root)
    return {m: _imported(m, p, files) for m, p in files.items()}


class TestCycleFinder:
    def test_finds_a_hand_built_cycle(self):
        graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
        assert _cycles(graph) == [["a", "b", "c"]]

    def test_a_tree_has_none(self):
        assert _cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []

    def test_reads_function_level_and_relative_imports(self, tmp_path):
        pkg = tmp_path / "pkg"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        (pkg / "one.py").write_text("def f():\n    from pkg import two\n")
        (pkg / "two.py").write_text("from .one import f\n")
        assert _cycles(_import_graph(tmp_path)) == [["pkg.one", "pkg.two"]]


def test_no_import_cycle():
    """No module of giwt imports, even lazily, a module that imports it back."""
    assert _cycles(_import_graph(SRC)) == []


@pytest.mark.parametrize("path", sorted(SRC.rglob("*.py")), ids=lambda p: str(p.relative_to(SRC)))
def test_module_size(path):
    """Modules stay small enough to read in one sitting."""
    assert len(path.read_text().splitlines()) <= MAX_LINES


def test_no_private_name_imported_across_modules():
    """A name with a leading underscore (not a dunder) is used only in its own module."""
    roots = [SRC, SRC.parent / "workflow", SRC.parent / "tests"]
    offenders = []
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("giwt"):
                    for alias in node.names:
                        private = alias.name.startswith("_") and not alias.name.endswith("__")
                        if private:
                            offenders.append(f"{path}:{node.lineno} {node.module}.{alias.name}")
    assert offenders == []
