"""Parsing the user's model file into a plant, as its authors ship it (the
file is read before, hyon.model.checks.files).

The model is parsed from its own file (relative meshes, MJCF includes and
Drake's error labels stay right wherever it is installed). Only where Drake
would refuse the file as written (hyon.model.corrections) is a corrected
copy parsed, with every relative file reference made absolute so it
resolves as from the original; one line says what was corrected. Drake's
parser warnings are summarised in one line (all of them at DEBUG level:
``--verbose``, hyon.model.notes). The collision geometry the scenario does
not keep is dropped after parsing, before the plant is finalized.

The effort limits are read as the model writes them, before Drake reads it:
URDF and SDFormat joints' ``<limit effort>`` (0, or SDFormat's -1: not
given), and MJCF actuators' ``forcerange`` or ``ctrlrange`` times ``gear``
(through the model's default classes): Drake's actuators keep only the
control range.
"""

from __future__ import annotations

import contextlib
import logging
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.geometry import Role
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from hyon.model.checks.files import ModelFile, file_references, reference
from hyon.model.corrections import corrections, make_references_absolute
from hyon.model.packages import DIST_SCHEME, package_names
from hyon.scenario.errors import model_error

log = logging.getLogger("hyon.model")

# How a scenario maps a package the model uses that nothing else maps.
PACKAGE_HINT = f"map each in robot.packages (a folder or {DIST_SCHEME}DISTRIBUTION/PATH)"


@dataclass
class ParsedModel:
    instance: ModelInstanceIndex
    warnings: list[str] = field(default_factory=list)
    # One phrase per correction made to a copy before parsing ("dropped ...").
    dropped: list[str] = field(default_factory=list)
    # Proximity geometries the parse registered (the robot's and the world's).
    collision_ids: list = field(default_factory=list)
    # Joint name -> the effort limit the model writes (joint_efforts).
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


def _one_line(text: str, limit: int = 300) -> str:
    return " ".join(text.split())[:limit]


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
            # 0 or absent: not given; SDFormat writes -1 for "no limit"
            value = float(text) if text is not None else 0.0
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
    """Joint -> the torque an MJCF actuator can give: the joint torque is
    gear x actuator force, the force limited by ``forcerange`` and, for a
    ``motor`` (force = control), by ``ctrlrange``."""
    classes = _mjcf_defaults(tree)
    efforts = {}
    for group in tree.getroot().iter("actuator"):
        for actuator in group:
            attrs = {**classes.get(actuator.get("class", "main"), {}).get(actuator.tag, {}),
                     **actuator.attrib}
            limits = []
            force = _numbers(attrs.get("forcerange"))
            if force and attrs.get("forcelimited") != "false":
                limits.append(max(force))
            ctrl = _numbers(attrs.get("ctrlrange"))
            if actuator.tag == "motor" and ctrl and attrs.get("ctrllimited") != "false":
                limits.append(max(ctrl))
            gear = (_numbers(attrs.get("gear")) or [1.0])[0]
            joint = attrs.get("joint")
            if joint and limits and min(limits) * gear > 0.0:
                efforts[joint] = min(limits) * gear
    return efforts


def parse_model(plant: MultibodyPlant, package_map: PackageMap, model: ModelFile,
                where: str, drop_collision: bool, welds: list[str],
                package_hint: str = PACKAGE_HINT) -> ParsedModel:
    """Parses the model into ``plant`` (with its scene graph). Raises
    ScenarioError on a model Drake cannot take, on one using a package
    ``package_map`` lacks (``package_hint``: how to map it), or holding
    other than one model."""
    model_path, tree, fmt = model.path, model.tree, model.fmt
    efforts = joint_efforts(tree, fmt)  # as the model's authors wrote them
    dropped, couplers = corrections(tree, fmt, package_map, model_path, drop_collision,
                                     welds, where)
    unknown = [n for n in package_names(reference(e, a) for e, a in file_references(tree, fmt))
               if not package_map.Contains(n)]
    if unknown:
        raise model_error(model_path, where, f"uses unknown packages {', '.join(unknown)}; "
                          f"{package_hint}")
    parser = Parser(plant)
    has_geometry = parser.scene_graph() is not None
    inspector = parser.scene_graph().model_inspector() if has_geometry else None
    before = set(inspector.GetAllGeometryIds(Role.kProximity)) if has_geometry else set()
    parser.package_map().AddMap(package_map)
    with drake_warnings() as warnings, tempfile.TemporaryDirectory() as folder:
        source = model_path
        if dropped or couplers:  # a corrected copy, its references made absolute
            make_references_absolute(tree, fmt, model_path)
            source = Path(folder) / model_path.name
            tree.write(source, encoding="unicode", xml_declaration=True)
        joints_before = plant.num_joints()
        try:
            instances = parser.AddModels(str(source))
        except SystemExit as e:  # a failed Drake condition (a joint's limits)
            joint = _failed_joint(plant, tree, fmt, joints_before)
            raise model_error(model_path, where, f"Drake refused {model_path.name}"
                              f"{f' at joint {joint!r}' if joint else ''}: "
                              f"{_one_line(_condition(str(e.code)))}; fix the model") from None
        except Exception as e:  # Drake's parser raises RuntimeError or ValueError
            message = str(e).replace(str(source), model_path.name) \
                .replace(str(model_path), model_path.name)
            hint = f"; {package_hint}" if "unknown package" in message \
                else "; or use robot.collision: contact_points" if "MakeConvexHull" in message \
                else ""
            raise model_error(model_path, where, f"Drake cannot parse {model_path.name}: "
                              f"{_one_line(message)}{hint}") from None
        warnings[:] = [m.replace(str(source), str(model_path)) for m in warnings]
    if len(instances) != 1:
        raise model_error(model_path, where, f"holds {len(instances)} models; exactly one "
                          "robot is expected")
    new = [g for g in inspector.GetAllGeometryIds(Role.kProximity) if g not in before] \
        if has_geometry else []
    return ParsedModel(instances[0], list(warnings), dropped, new, efforts, couplers)


def _condition(message: str) -> str:
    """Drake's failed condition without its source path."""
    _, _, after = message.partition(" in ")
    return after or message


def _failed_joint(plant: MultibodyPlant, tree: ET.ElementTree, fmt: str,
                  joints_before: int) -> str | None:
    """The model's first joint the plant did not get: where Drake stopped."""
    added = {plant.get_joint(j).name() for j in plant.GetJointIndices()[joints_before:]}
    tag = ".//joint" if fmt != "urdf" else "joint"
    names = [j.get("name") for j in tree.getroot().findall(tag) if j.get("name")]
    return next((n for n in names if n not in added), None)


def add_couplers(plant: MultibodyPlant, parsed: ParsedModel) -> None:
    """Re-adds the model's mimics (q = multiplier q_other + offset) where the
    plant supports couplers, as Drake's parser would have."""
    if plant.time_step() == 0.0 or plant.get_discrete_contact_solver() != \
            DiscreteContactSolver.kSap:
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


# Drake's warnings that a part of the model is left out of the simulation:
# the robot simulated is then not the one its authors wrote, so the note says
# which parts (the element, or the element that gave the ignored attribute).
_IGNORED = (re.compile(r"The tag '([^']+)' found as a child of '([^']+)' is currently "
                       r"unsupported and will be ignored"),
            re.compile(r"The (\w+) '([^']+)' specified .*? will be ignored"))


def _ignored_parts(warnings: list[str]) -> list[str]:
    parts = []
    for message in warnings:
        for k, pattern in enumerate(_IGNORED):
            if (m := pattern.search(message)) is not None:
                part = f"<{m[2]}><{m[1]}>" if k == 0 else f"the limits of {m[1]} {m[2]!r}"
                if part not in parts:
                    parts.append(part)
    return parts


def parse_notes(parsed: ParsedModel, model_path: Path) -> list[str]:
    """One line per correction, one naming the parts Drake leaves out of the
    simulation, and one for Drake's warnings."""
    notes = [f"{model_path.name}: {phrase}" for phrase in parsed.dropped]
    ignored = _ignored_parts(parsed.warnings)
    if ignored:
        shown = ", ".join(ignored[:6]) + (f" and {len(ignored) - 6} more" if len(ignored) > 6
                                          else "")
        notes.append(f"{model_path.name}: Drake leaves out of the simulation {shown}: the "
                     "robot simulated lacks them")
    if parsed.warnings:
        notes.append(f"{model_path.name}: {len(parsed.warnings)} parser warnings; "
                     "--verbose shows them")
    return notes


def log_parser_warnings(parsed: ParsedModel) -> None:
    """Each of Drake's parser warnings at DEBUG level (``--verbose``)."""
    for message in parsed.warnings:
        log.debug(f"drake: {_one_line(message, 10_000)}")
