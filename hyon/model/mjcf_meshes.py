"""STL meshes of an MJCF model, as Drake's MuJoCo parser can read them.

Drake's MJCF parser reads .obj meshes only, while MuJoCo models usually ship
.stl. Where a model has any, the loader parses a copy whose includes are
inlined, whose compiler folders are absolute and whose .stl meshes point to
.obj conversions (same vertices, faces and names: the same visuals, contact
and mass properties). The conversions live in one temporary folder per
process, removed at exit: drawing reads a mesh file long after parsing.
"""

from __future__ import annotations

import atexit
import shutil
import struct
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from hyon.model.checks.files import parse_xml
from hyon.model.checks.includes import MAX_INCLUDES
from hyon.model.packages import resolved
from hyon.scenario.errors import model_error

_BINARY_HEADER = 80
_BINARY_TRIANGLE = 50  # normal, 3 vertices (12 float32) and a 2-byte attribute
_DIRECTORY_ATTRIBUTES = ("meshdir", "texturedir", "assetdir")
MAX_MESH_BYTES = 32 * 2**20  # a binary STL of 670 000 triangles
_converted: dict[tuple[Path, int], Path] = {}  # (.stl, its mtime) -> its .obj


def _conversion_folder() -> Path:
    global _folder
    if _folder is None:
        _folder = Path(tempfile.mkdtemp(prefix="hyon-meshes-"))
        atexit.register(shutil.rmtree, _folder, True)
    return _folder


_folder: Path | None = None


def converted_obj(source: Path) -> Path:
    """The .obj conversion of the .stl file ``source`` (made once)."""
    if not source.is_file():
        raise ValueError(f"{source} is not a regular file")
    if source.stat().st_size > MAX_MESH_BYTES:
        raise ValueError(f"{source} is above the {MAX_MESH_BYTES // 2**20} MiB a mesh may be")
    key = (source, source.stat().st_mtime_ns)
    if key not in _converted:
        target = _conversion_folder() / f"mesh_{len(_converted)}_{source.stem}.obj"
        write_obj(target, *read_stl(source))
        _converted[key] = target
    return _converted[key]


def read_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n x 3) and triangles (m x 3, vertex indices) of an ASCII or
    binary STL file, with shared vertices merged."""
    data = path.read_bytes()
    count = struct.unpack_from("<I", data, _BINARY_HEADER)[0] \
        if len(data) >= _BINARY_HEADER + 4 else -1
    if count >= 0 and len(data) == _BINARY_HEADER + 4 + count * _BINARY_TRIANGLE:
        records = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                      ("a", "<u2")]),
                                count=count, offset=_BINARY_HEADER + 4)
        corners = records["v"].reshape(-1, 3).astype(float)
    else:
        words = data.decode("ascii", errors="replace").split()
        corners = np.array([[float(w) for w in words[i + 1:i + 4]]
                            for i, word in enumerate(words) if word == "vertex"], dtype=float)
    if len(corners) == 0 or len(corners) % 3:
        raise ValueError(f"{path} holds no triangles")
    vertices, faces = np.unique(corners, axis=0, return_inverse=True)
    return vertices, faces.reshape(-1, 3)


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def _inline_includes(element: ET.Element, model_dir: Path, chain: tuple[Path, ...],
                     count: list[int]) -> None:
    """Replaces each <include file> by the included file's top-level children
    (paths relative to the main model's folder, as MuJoCo reads them);
    ``chain``: the files being inlined, a file among them is a loop."""
    for index, child in enumerate(list(element)):
        if child.tag == "include" and child.get("file"):
            path = resolved(model_dir / child.get("file"))
            if path in chain:
                raise ValueError(f"include loop: {' -> '.join(p.name for p in (*chain, path))}")
            count[0] += 1
            if count[0] > MAX_INCLUDES:
                raise ValueError(f"includes expand to more than {MAX_INCLUDES} files")
            included = _parse(path)
            _inline_includes(included, model_dir, (*chain, path), count)
            element.remove(child)
            for offset, grandchild in enumerate(list(included)):
                element.insert(index + offset, grandchild)
        else:
            _inline_includes(child, model_dir, chain, count)


def _parse(path: Path) -> ET.Element:
    """An included file, within the limits on a model file (ValueError)."""
    try:
        return parse_xml(path).getroot()
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def _mesh_folder(root: ET.Element, model_dir: Path) -> Path:
    meshdir = assetdir = None
    for compiler in root.iter("compiler"):
        meshdir = compiler.get("meshdir", meshdir)
        assetdir = compiler.get("assetdir", assetdir)
    return model_dir / (meshdir or assetdir or "")


def has_stl_meshes(tree: ET.ElementTree, model_dir: Path) -> bool:
    """Whether the model or a file it includes names an .stl mesh (each
    file read once: an include loop is refused where the loader follows
    the includes, hyon.model.checks.includes)."""
    pending, seen = [tree.getroot()], set()
    while pending:
        root = pending.pop()
        if any(m.get("file", "").lower().endswith(".stl") for m in root.iter("mesh")):
            return True
        for include in root.iter("include"):
            path = resolved(model_dir / include.get("file", ""))
            if path in seen or not path.is_file():
                continue
            seen.add(path)
            try:
                pending.append(_parse(path))
            except ValueError:
                continue  # said where the includes are followed
    return False


def convert_stl_meshes(tree: ET.ElementTree, model_path: Path, where: str) -> int:
    """Edits ``tree`` into a self-contained copy: includes inlined, compiler
    folders absolute, .stl meshes replaced by .obj conversions. Returns how
    many meshes were converted."""
    model_dir = model_path.parent
    root = tree.getroot()
    try:
        _inline_includes(root, model_dir, (model_path.resolve(),), [0])
    except (OSError, ValueError) as e:
        raise model_error(model_path, where, f"cannot read an included file: {e}") from None
    mesh_dir = _mesh_folder(root, model_dir)
    for compiler in root.iter("compiler"):
        for attribute in _DIRECTORY_ATTRIBUTES:
            if compiler.get(attribute) is not None:
                compiler.set(attribute, str(resolved(model_dir / compiler.get(attribute))))
    compilers = list(root.iter("compiler"))
    if not compilers:
        compilers = [ET.Element("compiler")]
        root.insert(0, compilers[0])
    for attribute in ("meshdir", "texturedir"):
        if not any(c.get(attribute) or c.get("assetdir") for c in compilers):
            compilers[0].set(attribute, str(model_dir.resolve()))  # was the model's folder
    sources = set()
    for mesh in root.iter("mesh"):
        file = mesh.get("file", "")
        if not file.lower().endswith(".stl"):
            continue
        source = resolved(mesh_dir / file)
        try:
            target = converted_obj(source)
        except (OSError, ValueError) as e:
            raise model_error(model_path, where, f"cannot read the mesh {file}: {e}") from None
        sources.add(source)
        if mesh.get("name") is None:  # MuJoCo names a mesh by its file's stem
            mesh.set("name", Path(file).stem)
        mesh.set("file", str(target))
    return len(sources)
