"""A model file read before anything parses it, within the limits on a
file: what a hostile or broken file could do to the XML parser, to Drake's
parser or to the loader's own walks over the tree. A model file and each
file it includes is a regular file of at most MAX_FILE_BYTES, well-formed
XML without entity declarations (no entity is ever expanded), nested at most
MAX_DEPTH elements deep. The model file as read (ModelFile) carries its file
references; what they name is followed once its packages are known
(hyon.model.checks.includes).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from xml.parsers import expat

from hyon.scenario.errors import model_error

MAX_FILE_BYTES = 16 * 2**20  # the largest shipped humanoid models are below 1 MiB
MAX_DEPTH = 500  # XML nesting; the loader's walks recurse once per level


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


@dataclass
class ModelFile:
    """A model file as read before parsing."""

    path: Path
    tree: ET.ElementTree
    fmt: str  # "urdf", "sdf" or "mjcf"
    uris: list[str]  # its file references, package:// URLs among them


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".xml":
        return "mjcf"
    return suffix.lstrip(".")


def read_model(model_path: Path, where: str) -> ModelFile:
    """The model file's XML, within the limits of read_xml, with its file
    references (the packages it needs are found from these before it is
    parsed; its content is hyon.model.checks.content's)."""
    fmt = _format(model_path)
    tree = read_xml(model_path, model_path, where)
    uris = [reference(e, a) for e, a in file_references(tree, fmt)]
    return ModelFile(model_path, tree, fmt, uris)


def file_references(tree: ET.ElementTree, fmt: str) -> list[tuple[ET.Element, str | None]]:
    """(element, attribute) of every file reference (None: the element's text)."""
    found = []
    for element in tree.iter():
        if fmt == "urdf" and element.tag == "mesh" and "filename" in element.attrib:
            found.append((element, "filename"))
        elif fmt == "sdf" and element.tag == "uri" and element.text:
            found.append((element, None))
        elif fmt == "mjcf" and "file" in element.attrib:
            found.append((element, "file"))
    return found


def reference(element: ET.Element, attribute: str | None) -> str:
    return (element.get(attribute, "") if attribute else element.text or "").strip()
