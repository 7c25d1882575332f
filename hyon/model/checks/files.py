"""The limits on a model file before anything parses it: what a hostile or
broken file could do to the XML parser, to Drake's parser or to the
loader's own walks over the tree.

A model file and each file it includes is a regular file of at most
MAX_FILE_BYTES, well-formed XML without entity declarations (no entity is
ever expanded), nested at most MAX_DEPTH elements deep; the whole model has at most
MAX_BODIES bodies and MAX_GEOMETRIES visual and collision geometries. MJCF ``<include
file>`` and SDFormat ``<include><uri>`` are followed before Drake does: an
include loop, a missing include or more than MAX_INCLUDES included files in
all is one line naming the files (Drake would recurse without end).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

from pydrake.multibody.parsing import PackageMap

from hyon.model.packages import resolve_uri
from hyon.scenario.errors import model_error

MAX_FILE_BYTES = 16 * 2**20  # the largest shipped humanoid models are below 1 MiB
MAX_DEPTH = 500  # XML nesting; the loader's walks recurse once per level
MAX_INCLUDES = 200  # included files after expansion (a file included twice counts twice)
# The survey's time grows faster than the square of the bodies (6 s at 300);
# the largest robots example-robot-data ships have 130 links, 250 geometries.
MAX_BODIES = 300
MAX_GEOMETRIES = 1000


class _EntityError(Exception):
    pass


def _refuse_entity(name, *args) -> None:
    raise _EntityError(name)


def _no_entities(data: bytes) -> str | None:
    """The first entity the file declares (a billion-laughs file declares
    them), else None; the file's XML errors are left to ElementTree."""
    parser = expat.ParserCreate()
    parser.EntityDeclHandler = _refuse_entity
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        parser.Parse(data, True)
    except _EntityError as e:
        return str(e.args[0])
    except expat.ExpatError:
        return None
    return None


def _depth(root: ET.Element) -> int:
    deepest, stack = 0, [(root, 1)]
    while stack:
        element, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > MAX_DEPTH:
            return deepest
        stack.extend((child, depth + 1) for child in element)
    return deepest


def parse_xml(path: Path) -> ET.ElementTree:
    """``path`` as XML within the limits of the module doc; ValueError
    says what is wrong."""
    try:
        if not path.is_file():
            what = "does not exist" if not path.exists() else "is not a regular file"
            raise ValueError(f"{what}; give a model file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(f"is {size / 2**20:.1f} MiB, above the {MAX_FILE_BYTES // 2**20} "
                             "MiB a model file may be; give the robot's own model")
        with path.open("rb") as f:  # the size read, not the size stat said
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ValueError(f"cannot read it: {e.strerror or e}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ValueError(f"is above the {MAX_FILE_BYTES // 2**20} MiB a model file may be")
    entity = _no_entities(data)
    if entity is not None:
        raise ValueError(f"declares the XML entity {entity!r}; model files may not declare "
                         "entities (none is expanded): write the values out")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        raise ValueError(f"not valid XML: {e}") from None
    if _depth(root) > MAX_DEPTH:
        raise ValueError(f"nests elements more than {MAX_DEPTH} deep; no robot model does")
    return ET.ElementTree(root)


def read_xml(path: Path, model_path: Path, where: str) -> ET.ElementTree:
    """parse_xml of the model or of a file it includes; the error names
    ``model_path`` and, if another, ``path``."""
    try:
        return parse_xml(path)
    except ValueError as e:
        label = "" if path == model_path else f"included file {path}: "
        raise model_error(model_path, where, f"{label}{e}") from None


def include_targets(tree: ET.ElementTree, fmt: str, path: Path, model_path: Path,
                    package_map: PackageMap) -> list[tuple[str, Path | None]]:
    """(as written, the file it resolves to or None) of each include in ``tree``
    (read from ``path``): MJCF's relative to the main model's folder, as
    MuJoCo reads them; SDFormat's as Drake resolves a URI, a model folder
    standing for its model.config's (else its model.sdf) file."""
    found: list[tuple[str, Path | None]] = []
    if fmt == "mjcf":
        for include in tree.getroot().iter("include"):
            file = include.get("file")
            if file:
                found.append((file, (model_path.parent / file).resolve()))
    elif fmt == "sdf":
        for include in tree.getroot().iter("include"):
            uri = (include.findtext("uri") or "").strip()
            if not uri:
                continue
            uri = "package://" + uri[len("model://"):] if uri.startswith("model://") else uri
            target = resolve_uri(uri, package_map, path)
            if target is not None and target.is_dir():
                target = _model_folder_file(target)
            found.append((uri, target))
    return found


def _model_folder_file(folder: Path) -> Path:
    try:
        config = ET.parse(folder / "model.config").getroot()
        sdf = (config.findtext("sdf") or "").strip()
        if sdf:
            return (folder / sdf).resolve()
    except (ET.ParseError, OSError):
        pass
    return (folder / "model.sdf").resolve()


def _counts(root: ET.Element, fmt: str) -> tuple[int, int]:
    """(bodies, geometries) one file writes (a URDF's links are its root's)."""
    if fmt == "urdf":
        links = root.findall("link")
        return len(links), sum(len(link.findall("visual")) + len(link.findall("collision"))
                               for link in links)
    body, geometry = ("link", ("visual", "collision")) if fmt == "sdf" else ("body", ("geom",))
    tags = [e.tag for e in root.iter()]
    return tags.count(body), sum(tags.count(g) for g in geometry)


def check_includes(tree: ET.ElementTree, fmt: str, model_path: Path, package_map: PackageMap,
                   where: str) -> None:
    """Follows every include (include_targets) through the files it names:
    each within the limits of read_xml, none including itself again, at most
    MAX_INCLUDES in all; then the whole model at most MAX_BODIES bodies and
    MAX_GEOMETRIES geometries (Drake's parse slows down with the square of
    them). An include that does not resolve is left to Drake."""
    expanded: dict[Path, tuple[int, int, int]] = {}  # file -> its includes, bodies, geometries

    def follow(current: ET.ElementTree, path: Path, chain: list[Path]) -> tuple[int, int, int]:
        includes, (bodies, geometries) = 0, _counts(current.getroot(), fmt)
        for written, target in include_targets(current, fmt, path, model_path, package_map):
            if target is None:
                continue
            if target in chain:
                loop = " -> ".join(p.name for p in [*chain[chain.index(target):], target])
                raise model_error(model_path, where, f"include loop: {loop} ({written!r} in "
                                  f"{path.name}); remove the include that closes it")
            if target not in expanded:
                if not target.exists():
                    raise model_error(model_path, where, f"{path.name} includes {written!r}: "
                                      f"no such file {target}; give a file that exists")
                expanded[target] = follow(read_xml(target, model_path, where), target,
                                          [*chain, target])
            more = expanded[target]
            includes, bodies, geometries = (includes + 1 + more[0], bodies + more[1],
                                            geometries + more[2])
            if includes > MAX_INCLUDES:
                raise model_error(model_path, where, f"includes expand to more than "
                                  f"{MAX_INCLUDES} files; no robot model needs so many")
        return includes, bodies, geometries

    _, bodies, geometries = follow(tree, model_path, [model_path.resolve()])
    if bodies > MAX_BODIES:
        raise model_error(model_path, where, f"has {bodies} bodies, above the {MAX_BODIES} "
                          "hyon loads; give the robot's own model")
    if geometries > MAX_GEOMETRIES:
        raise model_error(model_path, where, f"has {geometries} visual and collision "
                          f"geometries, above the {MAX_GEOMETRIES} hyon loads; give the "
                          "robot's own model")
