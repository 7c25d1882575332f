"""What a model file names, followed before Drake does, once its packages
are known: MJCF ``<include file>`` and SDFormat ``<include><uri>`` through
the files they name, each within the limits of hyon.model.checks.files (an
include loop, a missing include or more than MAX_INCLUDES included files in
all is one line naming the files: Drake would recurse without end); the
whole model at most MAX_BODIES bodies and MAX_GEOMETRIES visual and
collision geometries; every mesh or texture a file names, where it exists,
a regular file of at most MAX_REFERENCED_BYTES (Drake would block for ever
on a FIFO).
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

from pydrake.multibody.parsing import PackageMap

from hyon.model.checks.files import read_xml
from hyon.model.packages import resolve_uri, resolved
from hyon.scenario.errors import model_error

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
