"""The code's shape: imports point one way (``hyon`` -> ``systems`` ->
pydrake/numpy, and between hyon's folders as ``MAY_IMPORT`` says), no import
cycle, no module reaching into another's private names, small files and
folders (docs/architecture.md, "The house")."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

PACKAGES = ("hyon", "systems")
MAX_LINES = 400
MAX_MODULES_PER_FOLDER = 12  # .py files, __init__.py included
MAX_TOP_LEVEL_MODULES = 6  # in hyon/ besides its subpackages, __init__.py included

# Which part of the application may import which (besides itself and systems):
# the scenario is read first, the model loaded from it, the simulation built
# from both, measured and viewed; the commands drive all of it. The one pair
# that goes both ways: reading a scenario checks that its model's files and
# packages exist (hyon.model.packages), and the model reads the scenario's keys.
BASE = {"hyon.scenario", "hyon.outputs", "hyon.progress"}
MAY_IMPORT = {
    "hyon.scenario": {"hyon.model"},
    "hyon.outputs": {"hyon.scenario"},
    "hyon.progress": set(),
    "hyon.model": BASE,
    "hyon.measure": BASE | {"hyon.model"},
    "hyon.view": BASE | {"hyon.model", "hyon.measure"},
    "hyon.sim": BASE | {"hyon.model", "hyon.measure", "hyon.view"},
    "hyon.sweep": BASE | {"hyon.model", "hyon.measure", "hyon.sim"},
    "hyon.hardware": BASE | {"hyon.model", "hyon.measure", "hyon.view", "hyon.sim"},
    "hyon.commands": BASE | {"hyon.model", "hyon.measure", "hyon.view", "hyon.sim",
                             "hyon.sweep"},
    "hyon.cli": BASE | {"hyon", "hyon.model", "hyon.measure", "hyon.view", "hyon.sim",
                        "hyon.sweep", "hyon.commands", "hyon.hardware"},
    "hyon.__main__": {"hyon.cli"},
    "hyon": set(),
}


def part(module: str) -> str:
    """The part of the application a module belongs to: ``systems``, a
    subpackage of hyon (``hyon.sim``) or a top-level module (``hyon.cli``)."""
    parts = module.split(".")
    return "systems" if parts[0] == "systems" else ".".join(parts[:2])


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
            source_part, target_part = part(name), part(target)
            if name.startswith("hyon") and target_part not in (source_part, "systems") \
                    and target_part not in MAY_IMPORT[source_part]:
                problems.append(f"{name} imports {target} ({source_part} may import "
                                f"{sorted(MAY_IMPORT[source_part])})")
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


def test_folders_stay_small():
    top = [p.name for p in (ROOT / "hyon").glob("*.py")]
    assert len(top) <= MAX_TOP_LEVEL_MODULES, sorted(top)
    for package in PACKAGES:
        for folder in [ROOT / package, *(p for p in (ROOT / package).rglob("*") if p.is_dir()
                                         and p.name != "__pycache__")]:
            files = list(folder.glob("*.py"))
            assert len(files) <= MAX_MODULES_PER_FOLDER, (str(folder), len(files))


def test_every_part_of_hyon_has_its_rule():
    parts = {part(name) for name in _modules() if name.startswith("hyon")}
    assert parts == set(MAY_IMPORT), sorted(parts ^ set(MAY_IMPORT))
