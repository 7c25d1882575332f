"""Effort limits as a model writes them, before Drake reads it.

URDF and SDFormat joints' ``<limit effort>`` (0, or SDFormat's -1: not
given), and MJCF
actuators' ``forcerange`` or ``ctrlrange`` times ``gear`` (through the
model's default classes): Drake's actuators keep only the control range.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET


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
