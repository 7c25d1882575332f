"""The limits on a model file before anything parses it: what a hostile or
broken file could do to the XML parser, to Drake's parser or to the
loader's own walks over the tree.

A model file and each file it includes is a regular file of at most
MAX_FILE_BYTES, well-formed XML without entity declarations (no entity is
ever expanded), nested at most MAX_DEPTH elements deep; the whole model has at most
MAX_BODIES bodies and MAX_GEOMETRIES visual and collision geometries. MJCF ``<include
file>`` and SDFormat ``<include><uri>`` are followed before Drake does: an
include loop, a missing include or more than MAX_INCLUDES included files in
all is one line naming the files (Drake would recurse without end). Every
mesh or texture a file names, where it exists, is a regular file of at most
MAX_REFERENCED_BYTES (Drake would block for ever on a FIFO).
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

from pydrake.multibody.parsing import PackageMap

from hyon.model.packages import resolve_uri, resolved
from hyon.scenario.errors import model_error

MAX_FILE_BYTES = 16 * 2**20  # the largest shipped humanoid models are below 1 MiB
MAX_DEPTH = 500  # XML nesting; the loader's walks recurse once per level
MAX_INCLUDES = 200  # included files after expansion (a file included twice counts twice)
# The model's text after expansion, every include counted as often as it is
# included: Drake's parser expands each one.
MAX_EXPANDED_BYTES = 32 * 2**20
# The survey's time grows faster than the square of the bodies (6 s at 300);
# the largest robots example-robot-data ships have 130 links, 250 geometries.
MAX_BODIES = 300
MAX_GEOMETRIES = 1000
# The largest meshes of the shipped humanoids are a few MiB; Drake reads a
# 24 MiB OBJ in seconds.
MAX_REFERENCED_BYTES = 64 * 2**20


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
                found.append((file, resolved(model_path.parent / file)))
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


def _referenced_files(tree: ET.ElementTree, fmt: str, path: Path, model_path: Path,
                      package_map: PackageMap, compilers: list[ET.Element]
                      ) -> list[tuple[str, Path]]:
    """(as written, the path it names) of each file reference in ``tree`` (read
    from ``path``) other than an include: URDF and SDFormat meshes and
    textures as Drake resolves a URI, MJCF assets relative to the folders of
    ``compilers`` (the model's, whichever file they are in) below the main
    model's folder, as MuJoCo reads them."""
    found = []
    if fmt == "mjcf":
        folders = {}
        for compiler in compilers:
            folders.update({k: compiler.get(k) for k in ("meshdir", "texturedir", "assetdir")
                            if compiler.get(k) is not None})
        for element in tree.getroot().iter():
            file = element.get("file")
            if not file or element.tag == "include":
                continue
            sub = folders.get("meshdir" if element.tag in ("mesh", "skin") else "texturedir",
                              folders.get("assetdir", ""))
            found.append((file, resolved(model_path.parent / sub / file)))
        return found
    for parent in tree.getroot().iter():
        for element in parent:
            if fmt == "urdf" and element.get("filename"):
                written = element.get("filename", "").strip()
            elif fmt == "sdf" and element.tag == "uri" and parent.tag != "include":
                written = (element.text or "").strip()
            else:
                continue
            uri = "package://" + written[len("model://"):] if written.startswith("model://") \
                else written
            target = resolve_uri(uri, package_map, path) if uri else None
            if target is not None:
                found.append((written, target))
    return found


def check_referenced_files(tree: ET.ElementTree, fmt: str, path: Path, model_path: Path,
                           package_map: PackageMap, where: str,
                           compilers: list[ET.Element]) -> None:
    """Each mesh or texture the file names that exists is a regular file of at
    most MAX_REFERENCED_BYTES: Drake blocks for ever reading a FIFO or
    /dev/zero, fails on a folder or a link loop with no name to go by. A
    missing file is left to the parse (or dropped, a collision mesh in
    ``collision: contact_points`` mode, hyon.model.corrections)."""
    for written, target in _referenced_files(tree, fmt, path, model_path, package_map,
                                             compilers):
        try:
            status = os.stat(target)
        except FileNotFoundError:
            continue
        except (OSError, ValueError) as e:
            why = getattr(e, "strerror", None) or e
            raise model_error(model_path, where, f"{path.name} names the file {written!r}: "
                              f"cannot open it: {why}; give a mesh file that exists") from None
        what = "a folder" if stat.S_ISDIR(status.st_mode) else None if \
            stat.S_ISREG(status.st_mode) else "not a regular file (a device, FIFO or socket)"
        if what is None and status.st_size > MAX_REFERENCED_BYTES:
            what = (f"{status.st_size / 2**20:.0f} MiB, above the "
                    f"{MAX_REFERENCED_BYTES // 2**20} MiB a mesh file may be")
        if what:
            raise model_error(model_path, where, f"{path.name} names the file {written!r} "
                              f"({target}), which is {what}; give a mesh file")


def _model_folder_file(folder: Path) -> Path:
    try:
        config = ET.parse(folder / "model.config").getroot()
        sdf = (config.findtext("sdf") or "").strip()
        if sdf:
            return resolved(folder / sdf)
    except (ET.ParseError, OSError):
        pass
    return resolved(folder / "model.sdf")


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
    # file -> its includes, bodies, geometries and text after expansion [bytes]
    expanded: dict[Path, tuple[int, int, int, int]] = {}
    files: list[tuple[ET.ElementTree, Path]] = []  # each file read, once

    def follow(current: ET.ElementTree, path: Path,
               chain: list[Path]) -> tuple[int, int, int, int]:
        files.append((current, path))
        includes, (bodies, geometries) = 0, _counts(current.getroot(), fmt)
        size = path.stat().st_size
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
            includes, bodies, geometries, size = (includes + 1 + more[0], bodies + more[1],
                                                  geometries + more[2], size + more[3])
            if includes > MAX_INCLUDES:
                raise model_error(model_path, where, f"includes expand to more than "
                                  f"{MAX_INCLUDES} files; no robot model needs so many")
            if size > MAX_EXPANDED_BYTES:
                raise model_error(model_path, where, f"its includes expand to more than "
                                  f"{MAX_EXPANDED_BYTES // 2**20} MiB of text; no robot "
                                  "model needs so much")
        return includes, bodies, geometries, size

    _, bodies, geometries, _ = follow(tree, model_path, [resolved(model_path)])
    compilers = [c for current, _ in files for c in current.getroot().iter("compiler")]
    for current, path in files:
        check_referenced_files(current, fmt, path, model_path, package_map, where, compilers)
    if bodies > MAX_BODIES:
        raise model_error(model_path, where, f"has {bodies} bodies, above the {MAX_BODIES} "
                          "hyon loads; give the robot's own model")
    if geometries > MAX_GEOMETRIES:
        raise model_error(model_path, where, f"has {geometries} visual and collision "
                          f"geometries, above the {MAX_GEOMETRIES} hyon loads; give the "
                          "robot's own model")
