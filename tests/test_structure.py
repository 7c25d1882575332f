"""The code's shape: imports point one way (``hyon`` -> ``systems`` ->
pydrake/numpy), no import cycle, no module reaching into another's private
names, and small files."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

PACKAGES = ("hyon", "systems")
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(path: Path, modules: dict[str, Path]) -> list[tuple[str, list[str]]]:
    """(imported project module, names taken from it) for every import, at any
    depth (a lazy import inside a function counts too)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, []) for a in node.names if a.name.split(".")[0] in PACKAGES]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] not in PACKAGES:
                continue
            names = []
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                if sub in modules:  # ``from hyon import run``: a module
                    found.append((sub, []))
                else:
                    names.append(alias.name)
            if names:
                found.append((node.module, names))
    return found


def test_imports_point_one_way_without_cycles_or_private_names():
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    problems = []
    for name, path in modules.items():
        for target, names in _imports(path, modules):
            if name.startswith("systems") and target.startswith("hyon"):
                problems.append(f"{name} imports {target} (systems must not import hyon)")
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private and target != name:
                problems.append(f"{name} imports private {private} from {target}")
            if target in modules and target != name:
                graph[name].add(target)
    assert not problems, problems

    def cycle_from(start: str) -> list[str] | None:
        stack = [[start]]
        while stack:
            trail = stack.pop()
            for nxt in graph[trail[-1]]:
                if nxt == start:
                    return [*trail, nxt]
                if nxt not in trail:
                    stack.append([*trail, nxt])
        return None

    for name in graph:
        assert cycle_from(name) is None, cycle_from(name)


def test_no_file_over_the_size_limit():
    long = {str(p.relative_to(ROOT)): n for p in _modules().values()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long
