"""Corrections to a copy of a model where Drake refuses it as written.

Each kind is detected on the model's XML and fixed in a copy (the loader
parses the user's own file whenever none applies): URDF/SDFormat collision
meshes Drake cannot load for contact (dropped in ``collision:
contact_points`` mode, where they would be dropped anyway), ``package:///``
URIs, URDF materials redefined or used before their definition, ``<mimic>``
tags on joints that cannot be coupled (not one-dof, or welded), and MJCF
``.stl`` meshes (hyon.model.mjcf_meshes). Each kind is reported in one phrase.
"""

from __future__ import annotations

import fnmatch
import xml.etree.ElementTree as ET
from pathlib import Path

from pydrake.multibody.parsing import PackageMap

from hyon.model.checks.files import file_references, reference
from hyon.model.mjcf_meshes import convert_stl_meshes, has_stl_meshes
from hyon.model.packages import resolve_uri, resolved

# Mesh formats Drake can make a contact (convex hull) geometry of.
CONTACT_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")
ONE_DOF_JOINTS = ("revolute", "continuous", "prismatic")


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
    welds, or whose multiplier or offset is not a number. Returns (refused
    (joint, mimic) pairs, kept couplers (joint, mimicked, multiplier,
    offset) to re-add after welding: Drake removes no joint while couplers
    exist)."""
    types = {j.get("name"): j.get("type") for j in tree.iter("joint")}
    welded = {n for n, kind in types.items() if kind in ONE_DOF_JOINTS
              and any(fnmatch.fnmatchcase(n, p) for p in welds)}
    refused, kept = [], []
    for joint in tree.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name, other = joint.get("name"), mimic.get("joint")
        try:
            gear = (float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
        except ValueError:
            gear = None
        if types.get(name) not in ONE_DOF_JOINTS or types.get(other) not in ONE_DOF_JOINTS \
                or name in welded or other in welded or gear is None:
            refused.append((joint, mimic))
        elif welded:
            joint.remove(mimic)
            kept.append((name, other, *gear))
    return refused, kept


def _set(element: ET.Element, attribute: str | None, value: str) -> None:
    if attribute:
        element.set(attribute, value)
    else:
        element.text = value


def _material_key(material: ET.Element) -> tuple:
    color, texture = material.find("color"), material.find("texture")
    return (color.get("rgba") if color is not None else None,
            texture.get("filename") if texture is not None else None)


def _fix_materials(tree: ET.ElementTree) -> tuple[int, int]:
    """URDF materials as Drake takes them: a material used by name before
    its definition gets that definition's colour; a visual's own material
    whose name an earlier, different definition took keeps its colour under
    a new name (a visual's own colour is local to it anyway). Returns how
    many were filled in and renamed."""
    first = {}
    for material in tree.iter("material"):
        if material.get("name") and _material_key(material) != (None, None):
            first.setdefault(material.get("name"), material)
    seen: set[str] = set()
    filled = 0
    for material in tree.iter("material"):  # a reference before the definition
        name = material.get("name")
        if _material_key(material) == (None, None) and name not in seen and name in first:
            for child in first[name]:
                material.append(child)
            filled += 1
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
    return filled, renamed


def _absolute(uri: str, model_path: Path) -> str:
    if "://" in uri or uri.startswith("/") or not uri:
        return uri
    return str(resolved(model_path.parent / uri))


def make_references_absolute(tree: ET.ElementTree, fmt: str, model_path: Path) -> None:
    """URDF and SDFormat (an MJCF copy is made self-contained by
    hyon.model.mjcf_meshes: its files are relative to its compiler's folders)."""
    for element, attribute in file_references(tree, fmt):
        _set(element, attribute, _absolute(reference(element, attribute), model_path))


def corrections(tree: ET.ElementTree, fmt: str, package_map: PackageMap, model_path: Path,
                 drop_collision: bool, welds: list[str], where: str) -> tuple[list[str], list]:
    """Edits ``tree`` where Drake would refuse it: one phrase per kind, and
    the couplers to re-add."""
    phrases, couplers = [], []
    malformed = [(e, a) for e, a in file_references(tree, fmt)
                 if fmt != "mjcf" and reference(e, a).startswith("package:///")]
    for element, attribute in malformed:  # package:///name/... names no package
        uri = reference(element, attribute)
        _set(element, attribute, "package://" + uri[len("package:///"):])
    if malformed:
        phrases.append(f"filled the empty host of {len(malformed)} package:/// URIs")
    filled, renamed = _fix_materials(tree) if fmt == "urdf" else (0, 0)
    if filled:
        phrases.append(f"filled in the colour of {filled} materials used before their "
                       "definition")
    if renamed:
        phrases.append(f"renamed {renamed} visual materials redefined with another colour "
                       "(each keeps its colour)")
    if drop_collision and fmt in ("urdf", "sdf"):
        meshes = _unloadable_collision_meshes(tree, fmt, package_map, model_path)
        for parent, collision in meshes:
            parent.remove(collision)
        if meshes:
            phrases.append(f"dropped {len(meshes)} collision meshes Drake cannot load for "
                           "contact")
    if fmt == "mjcf" and has_stl_meshes(tree, model_path.parent):
        converted = convert_stl_meshes(tree, model_path, where)
        phrases.append(f"read {converted} .stl meshes as .obj (Drake's MJCF parser reads "
                       ".obj only)")
    if fmt == "urdf":
        mimics, couplers = _mimics(tree, welds)
        for joint, mimic in mimics:
            joint.remove(mimic)
        if mimics:
            names = ", ".join(j.get("name") for j, _ in mimics)
            phrases.append(f"dropped <mimic> on {len(mimics)} joints that cannot be coupled "
                           f"(not one-dof, or welded): {names}")
    return phrases, couplers
