"""The model's content checked before the build, in one place: what Drake's
parser would take silently (it warns and substitutes an inertia, takes a
negative or zero mass as given), fail on with no name (a joint's limits), or
leave for Finalize or the controller to trip over (a kinematic loop, two
robots in one file, nothing actuated).

``check_model_content`` reads the XML before Drake does: masses,
inertias (Drake's RotationalInertia.CouldBePhysicallyValid), joint limits
and axes, mimic targets, actuator names (the file's size is
hyon.model.checks.files's).
``check_parsed`` checks what the plant holds after the parse (the inertias
Drake computed, one tree of bodies, a joint to drive), ``check_actuated``
that a joint is left to drive once the scenario's welds are made. Each
failure is one line naming the link or joint.
"""

from __future__ import annotations

import difflib
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex, RotationalInertia

from hyon.model.checks.includes import MAX_BODIES
from hyon.model.checks.magnitudes import check_magnitudes
from hyon.scenario.errors import key_error, model_error

ONE_DOF = ("revolute", "continuous", "prismatic")
_PRODUCTS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


class _FaultError(Exception):
    """One content fault: the element (``link 'x'``) and what is wrong."""


def _number(text: str | None, default: float | None = None) -> float | None:
    if text is None or not text.strip():
        return default
    try:
        return float(text)
    except ValueError:
        return None  # Drake's parser names what it cannot read


def _numbers(text: str | None) -> list[float] | None:
    try:
        return [float(v) for v in (text or "").split()]
    except ValueError:
        return None


def inertia_fault(values: dict[str, float]) -> str | None:
    """What makes a rotational inertia (moments and products about the
    centre of mass) physically impossible, else None; the verdict is Drake's."""
    bad = [k for k in _PRODUCTS if not math.isfinite(values[k])]
    if bad:
        return f"{bad[0]} is {values[bad[0]]:g}, not a finite number"
    inertia = RotationalInertia(*(values[k] for k in _PRODUCTS))
    if inertia.CouldBePhysicallyValid():
        return None
    negative = [k for k in ("ixx", "iyy", "izz") if values[k] < 0.0]
    if negative:
        return f"negative diagonal entry {negative[0]}={values[negative[0]]:g}"
    moments = np.linalg.eigvalsh(inertia.CopyToFullMatrix3())
    shown = " ".join(f"{m:.4g}" for m in moments)
    if moments[0] < 0.0:
        return f"not positive definite (principal moments {shown})"
    return (f"principal moments {shown} violate the triangle inequality "
            f"({moments[0]:.4g} + {moments[1]:.4g} < {moments[2]:.4g})")


def _inertias(tree: ET.ElementTree, fmt: str) -> list[tuple[str, dict[str, float]]]:
    """(link, moments and products) of each inertia the file writes out."""
    found = []
    root = tree.getroot()
    if fmt == "urdf":
        for link in root.findall("link"):
            element = link.find("inertial/inertia")
            if element is not None:
                values = {k: _number(element.get(k), 0.0) for k in _PRODUCTS}
                found.append((link.get("name", "?"), values))
    elif fmt == "sdf":
        for link in root.iter("link"):
            element = link.find("inertial/inertia")
            if element is not None:
                values = {k: _number(element.findtext(k), 1.0 if k in _PRODUCTS[:3] else 0.0)
                          for k in _PRODUCTS}
                found.append((link.get("name", "?"), values))
    else:
        for body in root.iter("body"):
            for inertial in body.findall("inertial"):
                full, diagonal = _numbers(inertial.get("fullinertia")), \
                    _numbers(inertial.get("diaginertia"))
                if full is not None and len(full) == 6:
                    found.append((body.get("name", "?"), dict(zip(_PRODUCTS, full, strict=True))))
                elif diagonal is not None and len(diagonal) == 3:
                    found.append((body.get("name", "?"),
                                  dict(zip(_PRODUCTS, [*diagonal, 0.0, 0.0, 0.0], strict=True))))
    return [(name, v) for name, v in found if all(x is not None for x in v.values())]


def declared_masses(tree: ET.ElementTree, fmt: str) -> dict[str, float]:
    """Each link's mass as the model file declares it (URDF ``<mass value>``,
    SDFormat ``<mass>``, MJCF ``mass=`` of a body's inertial or geom); links
    that declare none, or a mass that is not a number, are left out."""
    if fmt == "urdf":
        found = ((link.get("name", "?"), link.find("inertial/mass"))
                 for link in tree.getroot().findall("link"))
        items = [(name, m.get("value")) for name, m in found if m is not None]
    elif fmt == "sdf":
        found = ((link.get("name", "?"), link.find("inertial/mass"))
                 for link in tree.iter("link"))
        items = [(name, m.text) for name, m in found if m is not None]
    else:  # MJCF: explicit masses only (the rest come from geometry and density)
        items = [(body.get("name", "?"), e.get("mass")) for body in tree.iter("body")
                 for e in [*body.findall("inertial"), *body.findall("geom")]
                 if e.get("mass") is not None]
    masses: dict[str, float] = {}
    for name, text in items:
        value = _number(text)
        if value is not None:
            masses[name] = masses.get(name, 0.0) + value
    return masses


def _check_masses(tree: ET.ElementTree, fmt: str) -> None:
    """A negative or non-finite mass, or a model whose every declared mass
    is zero: Drake would take each as given, or as 1 kg."""
    masses = declared_masses(tree, fmt)
    for name, m in masses.items():
        if not math.isfinite(m):
            raise _FaultError(f"link {name!r}: mass {m:g} is not a finite number; give its "
                              "mass in kg")
    negative = [f"{name} ({m:g} kg)" for name, m in masses.items() if m < 0.0]
    if negative:
        more = f" and {len(negative) - 5} more" if len(negative) > 5 else ""
        raise _FaultError(f"declares negative masses: {', '.join(negative[:5])}{more}")
    if masses and fmt != "mjcf" and all(m == 0.0 for m in masses.values()):
        raise _FaultError(f"every link declares zero mass ({len(masses)} links): there is no "
                     "robot to balance")


def _joints(tree: ET.ElementTree, fmt: str) -> list[ET.Element]:
    root = tree.getroot()
    if fmt == "urdf":
        return root.findall("joint")  # not a <transmission>'s <joint>
    if fmt == "sdf":
        return [j for j in root.iter("joint") if j.get("type") is not None]
    return list(root.iter("joint"))


def _check_joint(joint: ET.Element, fmt: str) -> None:
    name = joint.get("name")
    label = f"joint {name!r}" if name else "a <default> class's <joint>"
    kind = joint.get("type", "hinge" if fmt == "mjcf" else "")
    if fmt == "mjcf":
        axes = [joint.get("axis")] if kind in ("hinge", "slide") else []
        limits = [(_numbers(joint.get("range")) or [], joint.get("limited") != "false")]
        limits = [(r[0], r[1], None, None) for r, on in limits if len(r) == 2 and on]
    elif fmt == "urdf":
        axes = [a.get("xyz") for a in joint.findall("axis")]
        limit = joint.find("limit")
        limits = [] if limit is None or kind not in ("revolute", "prismatic") else [
            (_number(limit.get("lower"), 0.0), _number(limit.get("upper"), 0.0),
             _number(limit.get("velocity"), 0.0), _number(limit.get("effort"), 0.0))]
    else:  # SDFormat: -1 velocity or effort means no limit
        axes = [joint.findtext(f"{a}/xyz") for a in ("axis", "axis2") if joint.find(a)
                is not None]
        limits = [(_number(joint.findtext(f"{a}/limit/lower"), -1e16),
                   _number(joint.findtext(f"{a}/limit/upper"), 1e16), None, None)
                  for a in ("axis", "axis2") if joint.find(a) is not None]
    if fmt != "mjcf" and not (name or "").strip():  # Drake drops it without a word
        raise _FaultError("a <joint> has no name; give each joint a name of its own")
    if fmt == "urdf" and not kind.strip():
        raise _FaultError(f"{label}: no type; give one of revolute, continuous, prismatic, "
                          "fixed, floating, planar")
    if kind in ("fixed", "floating", "free", "ball", "weld"):
        return
    for text in axes:
        values = _numbers(text) if text is not None else None
        if values is None or len(values) != 3:
            continue  # absent (the format's default) or unreadable (Drake says)
        if not all(math.isfinite(v) for v in values) or not any(values):
            raise _FaultError(f"{label}: axis {text.strip()!r} is not a direction; give a "
                         "non-zero, finite axis")
    for lower, upper, velocity, effort in limits:
        if lower is None or upper is None:
            continue
        if math.isnan(lower) or math.isnan(upper):
            raise _FaultError(f"{label}: limit {lower:g} .. {upper:g} is not a number; give "
                         "finite limits")
        if lower > upper:
            raise _FaultError(f"{label}: lower limit {lower:g} is above its upper limit "
                         f"{upper:g}; swap them")
        for what, value in (("velocity", velocity), ("effort", effort)):
            if value is not None and not value >= 0.0:
                raise _FaultError(f"{label}: {what} limit {value:g} is negative; give a "
                             "positive limit, or 0 for none")


def _closest(name: str, names) -> str:
    close = difflib.get_close_matches(name, sorted(names), n=3, cutoff=0.0)
    return ", ".join(close) or "(none)"


def _check_references(tree: ET.ElementTree, fmt: str, joints: set[str]) -> None:
    """Mimic targets and actuator joints exist; actuator names are unique."""
    root = tree.getroot()
    if fmt == "urdf":
        for joint in root.findall("joint"):
            mimic = joint.find("mimic")
            if mimic is None:
                continue
            name, other = joint.get("name", "?"), mimic.get("joint", "")
            if other not in joints:
                raise _FaultError(f"joint {name!r}: <mimic joint={other!r}> names no joint of the "
                             f"model; closest: {_closest(other, joints)}; fix the name or "
                             "remove the <mimic>")
            if other == name:
                raise _FaultError(f"joint {name!r}: <mimic> names the joint itself; remove it")
        # Drake makes an actuator of a SimpleTransmission only (it warns of the others)
        simple = [t for t in root.findall("transmission")
                  if "SimpleTransmission" in (t.findtext("type") or t.get("type") or "")]
        actuators = [(t.get("name", "?"), j.get("name", ""), [a.get("name") for a in
                                                              t.findall("actuator")])
                     for t in simple for j in t.findall("joint")[:1]]
        where = "transmission"
    elif fmt == "mjcf":
        actuators = [(a.get("name") or a.tag, a.get("joint"), [a.get("name")])
                     for group in root.iter("actuator") for a in group]
        actuators = [(n, j, names) for n, j, names in actuators if j is not None]
        where = "actuator"
    else:
        return
    seen: set[str] = set()
    for label, joint, names in actuators:
        if joint not in joints:
            raise _FaultError(f"{where} {label!r}: names the joint {joint!r}, which the model does "
                         f"not have; closest: {_closest(joint, joints)}; fix the name")
        for name in names:
            if name and name in seen:
                raise _FaultError(f"{where} {label!r}: actuator name {name!r} is used twice; give "
                             "each actuator a name of its own")
            seen.add(name or "")


def check_model_content(tree: ET.ElementTree, fmt: str, model_path: Path, where: str) -> None:
    """The checks on the file (module doc), before Drake parses it."""
    try:
        if fmt == "urdf" and not (tree.getroot().get("name") or "").strip():
            raise _FaultError("the <robot> has no name; give it one (<robot name=\"...\">)")
        _check_masses(tree, fmt)
        for name, values in _inertias(tree, fmt):
            fault = inertia_fault(values)
            if fault is not None:
                raise _FaultError(f"link {name!r}: inertia not physically valid: {fault}; give "
                                  "the link's real inertia about its centre of mass")
        joints = _joints(tree, fmt)
        for joint in joints:
            _check_joint(joint, fmt)
        _check_references(tree, fmt, {j.get("name") for j in joints if j.get("name")})
    except _FaultError as e:
        raise model_error(model_path, where, str(e)) from None


def check_parsed(plant: MultibodyPlant, instance: ModelInstanceIndex, model_path: Path,
                 where: str) -> None:
    """What the plant holds after the parse (before Finalize): bodies, each
    of a valid inertia, forming one tree with one root."""
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
    if not bodies:
        raise model_error(model_path, where, "holds no links: there is no robot; give a "
                          "model with links and joints")
    if len(bodies) > MAX_BODIES:
        raise model_error(model_path, where, f"has {len(bodies)} bodies, above the "
                          f"{MAX_BODIES} hyon loads; give the robot's own model")
    check_magnitudes(plant, instance, model_path, where)  # finite: the test below can run
    for body in bodies:
        inertia = body.default_spatial_inertia()
        mass = body.default_mass()
        if mass < 0.0 or not inertia.IsPhysicallyValid():
            raise model_error(model_path, where, f"link {body.name()!r}: its inertia (mass "
                              f"{mass:g} kg) is not physically valid; give its real mass and "
                              "inertia")
    if sum(body.default_mass() for body in bodies) <= 0.0:
        raise model_error(model_path, where, f"its {len(bodies)} links have no mass (none "
                          "declares an inertial): there is nothing to balance; give each "
                          "link its real mass and inertia")
    parents: dict[str, list[str]] = {}
    for j in plant.GetJointIndices(instance):
        joint = plant.get_joint(j)
        parents.setdefault(joint.child_body().name(), []).append(joint.parent_body().name())
    twice = [f"{b} ({', '.join(p)})" for b, p in parents.items() if len(p) > 1]
    if twice:
        raise model_error(model_path, where, f"the joints form a loop: link {twice[0]} is the "
                          "child of more than one joint; hyon loads trees only, remove one")
    names = {b.name() for b in bodies}
    roots = sorted(n for n in names if n not in parents)
    reached, stack = set(roots), list(roots)
    children: dict[str, list[str]] = {}
    for child, (parent,) in parents.items():
        children.setdefault(parent, []).append(child)
    anchored = sorted(children.get(plant.world_body().name(), []))
    # Part of the robot floating, part moving on a joint to the world: the
    # controller would drive that joint as the robot's.
    swinging = [j.name() for j in map(plant.get_joint, plant.GetJointIndices(instance))
                if j.parent_body().index() == plant.world_body().index()
                and j.num_velocities() > 0]
    if roots and swinging:
        raise model_error(model_path, where, f"joint {swinging[0]!r} moves a link on the "
                          f"world while {roots[0]!r} floats free: a robot that balances is "
                          "one free tree; join that link to the robot instead of the world")
    # A prop welded to the world beside a free robot would count in the
    # robot's mass and CoM (they are the model instance's) though nothing
    # carries it: the balancer would aim a CoM the robot does not have.
    scenery, props = list(anchored), []
    while roots and scenery:
        name = scenery.pop()
        if plant.GetBodyByName(name, instance).default_mass() > 0.0:
            props.append(name)
        scenery += children.get(name, [])
    if props:
        mass = sum(plant.GetBodyByName(n, instance).default_mass() for n in props)
        raise model_error(model_path, where, f"link {sorted(props)[0]!r} is welded to the "
                          f"world beside the free robot ({len(props)} such links, {mass:g} kg): "
                          "it would count in the robot's mass and CoM; remove it from the "
                          "model (a static box can be a scene.boxes entry)")
    reached.update(anchored)
    stack += children.get(plant.world_body().name(), [])
    while stack:
        for child in children.get(stack.pop(), []):
            if child not in reached:
                reached.add(child)
                stack.append(child)
    looped = sorted(names - reached)
    if looped:
        raise model_error(model_path, where, f"the joints form a loop through links "
                          f"{', '.join(looped[:5])}; hyon loads trees only, remove one joint")
    if not any(plant.get_joint(j).num_velocities() == 1 for j in plant.GetJointIndices(instance)):
        # the controller's Jacobians and allocation need a joint to drive
        raise model_error(model_path, where, "has no joint to actuate (none, or only fixed "
                          "joints): there is nothing to balance with; give a model with leg "
                          "joints")
    if len(roots) > 1:
        raise model_error(model_path, where, f"holds {len(roots)} separate bodies or trees "
                          f"(roots: {', '.join(roots[:5])}); a robot is one tree: join them "
                          "by joints, or remove the others")


def check_actuated(plant: MultibodyPlant, instance: ModelInstanceIndex, where: str,
                   welded: list[str]) -> None:
    """A joint is left to drive once ``welded`` (robot.welds) are welded."""
    actuated = [k for k in plant.GetJointActuatorIndices()
                if plant.get_joint_actuator(JointActuatorIndex(k)).model_instance() == instance]
    if not actuated:
        raise key_error(where, "robot.welds", f"welds every joint of the model ({len(welded)}): "
                        "there is nothing left to balance with; weld fewer")
