"""Parsing the user's model file into a plant, as its authors ship it.

The model is parsed from its own file (relative meshes, MJCF includes and
Drake's error labels stay right wherever it is installed). Only where Drake
would refuse the file as written -- collision meshes it cannot load in
``collision: contact_points`` mode (where they are dropped anyway), or
``<mimic>`` tags on joints that cannot mimic -- is a corrected copy parsed,
with every relative file reference made absolute so it resolves as from
the original; one line says what was dropped. Drake's parser warnings are
summarised in one line (all of them at the ``hyon`` logger's DEBUG level:
``hyon run --verbose``).
"""

from __future__ import annotations

import contextlib
import fnmatch
import logging
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.geometry import Role
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from hyon.errors import ScenarioError
from hyon.mjcf_meshes import convert_stl_meshes, has_stl_meshes
from hyon.packages import discover_by_folder_name, package_names, resolve_uri

log = logging.getLogger("hyon.model")

# Mesh formats Drake can make a contact (convex hull) geometry of.
CONTACT_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")
ONE_DOF_JOINTS = ("revolute", "continuous", "prismatic")


@dataclass
class ParsedModel:
    instance: ModelInstanceIndex
    warnings: list[str] = field(default_factory=list)
    # One phrase per correction made to a copy before parsing ("dropped ...").
    dropped: list[str] = field(default_factory=list)
    # Proximity geometries the parse registered (the robot's and the world's).
    collision_ids: list = field(default_factory=list)
    # Joint name -> <limit effort> as written in the model (URDF, SDFormat).
    efforts: dict[str, float] = field(default_factory=dict)
    # URDF mimics taken out of the parse to be re-added once joints are welded.
    couplers: list[tuple[str, str, float, float]] = field(default_factory=list)


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def drake_warnings() -> Iterator[list[str]]:
    """Collects Drake's log messages instead of printing them."""
    logger = logging.getLogger("drake")
    handler, propagate = _Collect(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".xml":
        return "mjcf"
    return suffix.lstrip(".")


def _read_xml(path: Path, where: str) -> ET.ElementTree:
    try:
        return ET.parse(path)
    except (ET.ParseError, OSError) as e:
        raise ScenarioError(f"{where}: key 'robot.model': {path} is not valid XML: {e}") \
            from None


def joint_efforts(tree: ET.ElementTree, fmt: str) -> dict[str, float]:
    """Each joint's effort limit as the model writes it (0 or absent: none)."""
    efforts = {}
    for joint in tree.iter("joint"):
        name = joint.get("name")
        if fmt == "urdf":
            limit = joint.find("limit")
            text = limit.get("effort") if limit is not None else None
        elif fmt == "sdf":
            text = joint.findtext("axis/limit/effort")
        else:
            continue
        try:
            value = abs(float(text)) if text is not None else 0.0
        except ValueError:
            value = 0.0
        if name and value > 0.0:
            efforts[name] = value
    if fmt == "mjcf":
        efforts.update(_mjcf_actuator_efforts(tree))
    return efforts


def _numbers(text: str | None) -> list[float]:
    try:
        return [abs(float(v)) for v in (text or "").split()]
    except ValueError:
        return []


def _mjcf_defaults(tree: ET.ElementTree) -> dict[str, dict[str, dict[str, str]]]:
    """Default class -> element tag -> attributes, each class holding its
    parents' defaults (the top <default> is class "main")."""
    classes: dict[str, dict[str, dict[str, str]]] = {}

    def visit(default: ET.Element, inherited: dict[str, dict[str, str]]) -> None:
        own = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in default:
            if child.tag != "default":
                own[child.tag] = {**own.get(child.tag, {}), **child.attrib}
        classes[default.get("class", "main")] = own
        for child in default:
            if child.tag == "default":
                visit(child, own)

    for top in tree.getroot().findall("default"):
        visit(top, {})
    return classes


def _mjcf_actuator_efforts(tree: ET.ElementTree) -> dict[str, float]:
    """Joint -> the torque an MJCF actuator can give: its forcerange, else
    its ctrlrange times its gear (the control is scaled by the gear)."""
    classes = _mjcf_defaults(tree)
    efforts = {}
    for group in tree.getroot().iter("actuator"):
        for actuator in group:
            attrs = {**classes.get(actuator.get("class", "main"), {}).get(actuator.tag, {}),
                     **actuator.attrib}
            force = _numbers(attrs.get("forcerange"))
            ctrl = _numbers(attrs.get("ctrlrange"))
            gear = (_numbers(attrs.get("gear")) or [1.0])[0]
            value = max(force) if force and attrs.get("forcelimited") != "false" \
                else max(ctrl) * gear if ctrl and attrs.get("ctrllimited") != "false" else 0.0
            joint = attrs.get("joint")
            if joint and value > 0.0:
                efforts[joint] = value
    return efforts


def _unloadable_collision_meshes(tree: ET.ElementTree, fmt: str, package_map: PackageMap,
                                 model_path: Path) -> list[tuple[ET.Element, ET.Element]]:
    """(parent, collision) pairs whose mesh Drake cannot load for contact."""
    found = []
    for parent in tree.iter():
        for child in list(parent):
            if child.tag != "collision":
                continue
            if fmt == "urdf":
                uris = [m.get("filename", "") for m in child.iter("mesh")]
            else:
                uris = [(m.findtext("uri") or "").strip() for m in child.iter("mesh")]
            for uri in uris:
                target = resolve_uri(uri, package_map, model_path)
                if target is None or not target.is_file() \
                        or target.suffix.lower() not in CONTACT_MESH_SUFFIXES:
                    found.append((parent, child))
                    break
    return found


def _mimics(tree: ET.ElementTree, welds: list[str]) -> tuple[list, list]:
    """URDF <mimic> tags Drake cannot take as written: on a joint, or of a
    joint, that does not have one degree of freedom or that the scenario
    welds. Returns (refused (joint, mimic) pairs, kept couplers (joint,
    mimicked, multiplier, offset) to re-add after welding: Drake removes no
    joint while couplers exist)."""
    types = {j.get("name"): j.get("type") for j in tree.iter("joint")}
    welded = {n for n, kind in types.items() if kind in ONE_DOF_JOINTS
              and any(fnmatch.fnmatchcase(n, p) for p in welds)}
    refused, kept = [], []
    for joint in tree.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name, other = joint.get("name"), mimic.get("joint")
        if types.get(name) not in ONE_DOF_JOINTS or types.get(other) not in ONE_DOF_JOINTS \
                or name in welded or other in welded:
            refused.append((joint, mimic))
        elif welded:
            joint.remove(mimic)
            kept.append((name, other, float(mimic.get("multiplier", 1.0)),
                         float(mimic.get("offset", 0.0))))
    return refused, kept


def _file_references(tree: ET.ElementTree, fmt: str) -> list[tuple[ET.Element, str | None]]:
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


def _get(element: ET.Element, attribute: str | None) -> str:
    return (element.get(attribute, "") if attribute else element.text or "").strip()


def _set(element: ET.Element, attribute: str | None, value: str) -> None:
    if attribute:
        element.set(attribute, value)
    else:
        element.text = value


def _material_key(material: ET.Element) -> tuple:
    color, texture = material.find("color"), material.find("texture")
    return (color.get("rgba") if color is not None else None,
            texture.get("filename") if texture is not None else None)


def _rename_redefined_materials(tree: ET.ElementTree) -> int:
    """A URDF visual's own material whose name an earlier, different
    definition took keeps its colour under a new name (Drake refuses the
    redefinition; a visual's own colour is local to it anyway)."""
    first = {}
    for material in tree.iter("material"):
        if material.get("name") and _material_key(material) != (None, None):
            first.setdefault(material.get("name"), material)
    seen: set[str] = set()
    for material in tree.iter("material"):  # a reference before the definition
        name = material.get("name")
        if _material_key(material) == (None, None) and name not in seen and name in first:
            for child in first[name]:
                material.append(child)
        seen.add(name)
    defined: dict[str, tuple] = {}
    renamed = 0
    for material in tree.iter("material"):
        name = material.get("name")
        if not name or (material.find("color") is None and material.find("texture") is None):
            continue
        key = _material_key(material)
        if name in defined and defined[name] != key:
            k = 2
            while f"{name}_{k}" in defined:
                k += 1
            material.set("name", f"{name}_{k}")
            defined[f"{name}_{k}"] = key
            renamed += 1
        else:
            defined.setdefault(name, key)
    return renamed


def _absolute(uri: str, model_path: Path) -> str:
    if "://" in uri or uri.startswith("/") or not uri:
        return uri
    return str((model_path.parent / uri).resolve())


def _make_references_absolute(tree: ET.ElementTree, fmt: str, model_path: Path) -> None:
    """URDF and SDFormat only (an MJCF model is never copied: its files are
    relative to its compiler's folders)."""
    for element, attribute in _file_references(tree, fmt):
        _set(element, attribute, _absolute(_get(element, attribute), model_path))


def _corrections(tree: ET.ElementTree, fmt: str, package_map: PackageMap, model_path: Path,
                 drop_collision: bool, welds: list[str], where: str) -> tuple[list[str], list]:
    """Edits ``tree`` where Drake would refuse it: one phrase per kind, and
    the couplers to re-add."""
    dropped, couplers = [], []
    malformed = [(e, a) for e, a in _file_references(tree, fmt)
                 if fmt != "mjcf" and _get(e, a).startswith("package:///")]
    for element, attribute in malformed:  # package:///name/... names no package
        _set(element, attribute, "package://" + _get(element, attribute)[len("package:///"):])
    if malformed:
        dropped.append(f"filled the empty host of {len(malformed)} package:/// URIs")
    if fmt == "urdf" and (renamed := _rename_redefined_materials(tree)):
        dropped.append(f"renamed {renamed} visual materials redefined with another colour "
                       "(each keeps its colour)")
    if drop_collision and fmt in ("urdf", "sdf"):
        meshes = _unloadable_collision_meshes(tree, fmt, package_map, model_path)
        for parent, collision in meshes:
            parent.remove(collision)
        if meshes:
            dropped.append(f"dropped {len(meshes)} collision meshes Drake cannot load for "
                           "contact")
    if fmt == "mjcf" and has_stl_meshes(tree, model_path.parent):
        converted = convert_stl_meshes(tree, model_path, where)
        dropped.append(f"read {converted} .stl meshes as .obj (Drake's MJCF parser reads "
                       ".obj only)")
    if fmt == "urdf":
        mimics, couplers = _mimics(tree, welds)
        for joint, mimic in mimics:
            joint.remove(mimic)
        if mimics:
            names = ", ".join(j.get("name") for j, _ in mimics)
            dropped.append(f"dropped <mimic> on {len(mimics)} joints that cannot be coupled "
                           f"(not one-dof, or welded): {names}")
    return dropped, couplers


def _one_line(text: str, limit: int = 300) -> str:
    return " ".join(text.split())[:limit]


def parse_model(plant: MultibodyPlant, package_map: PackageMap, model_path: Path,
                where: str, drop_collision: bool, welds: list[str]) -> ParsedModel:
    """Parses the model into ``plant`` (with its scene graph). Raises
    ScenarioError on a model Drake cannot take, or holding other than one
    model."""
    fmt = _format(model_path)
    tree = _read_xml(model_path, where)
    efforts = joint_efforts(tree, fmt)
    uris = [_get(e, a) for e, a in _file_references(tree, fmt)]
    discover_by_folder_name(package_map, package_names(
        "package://" + u[len("package:///"):] if u.startswith("package:///") else u
        for u in uris), model_path)
    dropped, couplers = _corrections(tree, fmt, package_map, model_path, drop_collision,
                                     welds, where)
    parser = Parser(plant)
    has_geometry = parser.scene_graph() is not None
    inspector = parser.scene_graph().model_inspector() if has_geometry else None
    before = set(inspector.GetAllGeometryIds(Role.kProximity)) if has_geometry else set()
    parser.package_map().AddMap(package_map)
    with drake_warnings() as warnings, tempfile.TemporaryDirectory() as folder:
        source = model_path
        if dropped or couplers:  # a corrected copy, its references made absolute
            _make_references_absolute(tree, fmt, model_path)
            source = Path(folder) / model_path.name
            tree.write(source, encoding="unicode", xml_declaration=True)
        try:
            instances = parser.AddModels(str(source))
        except Exception as e:  # Drake's parser raises RuntimeError or ValueError
            message = str(e).replace(str(source), model_path.name) \
                .replace(str(model_path), model_path.name)
            hint = "; map the package in robot.packages" if "unknown package" in message \
                else "; or use robot.collision: contact_points" if "MakeConvexHull" in message \
                else ""
            raise ScenarioError(f"{where}: key 'robot.model': Drake cannot parse "
                                f"{model_path}: {_one_line(message)}{hint}") from None
        warnings[:] = [m.replace(str(source), str(model_path)) for m in warnings]
    if len(instances) != 1:
        raise ScenarioError(f"{where}: key 'robot.model': {model_path} holds "
                            f"{len(instances)} models; exactly one robot is expected")
    new = [g for g in inspector.GetAllGeometryIds(Role.kProximity) if g not in before] \
        if has_geometry else []
    return ParsedModel(instances[0], list(warnings), dropped, new, efforts, couplers)


def add_couplers(plant: MultibodyPlant, parsed: ParsedModel) -> None:
    """Re-adds the model's mimics (q = multiplier q_other + offset) where the
    plant supports couplers, as Drake's parser would have."""
    if plant.time_step() == 0.0:
        return
    for name, other, multiplier, offset in parsed.couplers:
        plant.AddCouplerConstraint(plant.GetJointByName(name, parsed.instance),
                                   plant.GetJointByName(other, parsed.instance),
                                   multiplier, offset)


def drop_collision_geometry(plant: MultibodyPlant, parsed: ParsedModel,
                            world_only: bool) -> int:
    """Removes the proximity role of the geometry the model brought (all of
    it, or only what it put on the world, such as an MJCF floor), before the
    plant is finalized. Returns how many were dropped."""
    if not parsed.collision_ids:
        return 0
    scene_graph = Parser(plant).scene_graph()
    inspector = scene_graph.model_inspector()
    world = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    count = 0
    for geometry_id in parsed.collision_ids:
        if world_only and inspector.GetFrameId(geometry_id) != world:
            continue
        scene_graph.RemoveRole(plant.get_source_id(), geometry_id, Role.kProximity)
        if inspector.GetFrameId(geometry_id) == world:  # not drawn either
            for role in (Role.kIllustration, Role.kPerception):
                scene_graph.RemoveRole(plant.get_source_id(), geometry_id, role)
        count += 1
    return count


def report_parse(parsed: ParsedModel, model_path: Path) -> None:
    """One line per correction and one for Drake's warnings (each at DEBUG)."""
    for phrase in parsed.dropped:
        log.info(f"{model_path.name}: {phrase}")
    if parsed.warnings:
        log.info(f"{model_path.name}: {len(parsed.warnings)} parser warnings; "
                 "--verbose shows them")
        for message in parsed.warnings:
            log.debug(f"drake: {_one_line(message, 10_000)}")


class _NotesHandler(logging.Handler):
    """Writes ``hyon: ...`` lines to the sys.stderr of the moment, each line
    once (a sweep loads the same robot many times); while held, keeps them,
    so a load that ends in an error prints that one line."""

    def __init__(self) -> None:
        super().__init__()
        self.held: list[logging.LogRecord] | None = None
        self.printed: set[str] = set()

    def emit(self, record: logging.LogRecord) -> None:
        if self.held is not None:
            self.held.append(record)
            return
        line = f"hyon: {record.getMessage()}"
        if line not in self.printed:
            self.printed.add(line)
            sys.stderr.write(line + "\n")


def _notes_handler() -> _NotesHandler | None:
    return next((h for h in logging.getLogger("hyon").handlers
                 if isinstance(h, _NotesHandler)), None)


def hold_notes() -> None:
    """From now on the notes wait for release_notes (a new load starts)."""
    handler = _notes_handler()
    if handler is not None:
        handler.held = []


def release_notes() -> None:
    """Prints the held notes (the load went through its checks)."""
    handler = _notes_handler()
    if handler is not None and handler.held is not None:
        held, handler.held = handler.held, None
        for record in held:
            handler.emit(record)


def show_notes(verbose: bool = False) -> None:
    """The command line's handler: the loader's one-line notes on stderr,
    and with ``verbose`` every Drake parser warning too."""
    logger = logging.getLogger("hyon")
    handler = _notes_handler()
    if handler is None:
        handler = _NotesHandler()
        logger.addHandler(handler)
    handler.held, handler.printed = None, set()
    logger.setLevel(logging.DEBUG if verbose else logging.INFO)
    logger.propagate = False  # not again through a root handler (pydrake adds one)
