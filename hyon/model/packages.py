"""Packages and ``dist://`` in every direction: the package names of a
model's package:// URLs mapped to folders, and an installed Python
distribution's files named as ``dist://DISTRIBUTION/PATH`` (PATH relative to
where pip installed it).

A package name is mapped from, in this order: the scenario's
``robot.packages`` (a folder, or ``dist://DISTRIBUTION/PATH``), the
package.xml files in the folders above the scenario and above the model
file, every package.xml under ``robot.package_paths``, and, for a name none
of those map, the nearest folder of that name above the model file, else
the folder of that name in the installed distribution of that name (a
package installed without a package.xml of its name, as example-robot-data
is). Drake's own PackageMap does the resolving.
"""

from __future__ import annotations

import importlib.metadata
import os
import posixpath
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from pydrake.multibody.parsing import PackageMap

from hyon.scenario.errors import ScenarioError, choices, key_error, located, model_error
from hyon.scenario.schema import Robot

DIST_SCHEME = "dist://"
PACKAGE_SCHEME = "package://"
# The pip command that installs the distributions the shipped scenarios use.
INSTALL_HINTS = {"example-robot-data": "pip install 'hyon[robots]'"}
MODEL_SUFFIXES = (".urdf", ".sdf", ".xml")
# A ROS workspace's source folder holds a few thousand folders.
MAX_CRAWLED_FOLDERS = 20_000


def distribution_folder(value: str, where: str, key: str) -> Path:
    """The folder a ``dist://DISTRIBUTION/PATH`` value names."""
    where = located(where, key)
    name, _, rest = value[len(DIST_SCHEME):].partition("/")
    if not name.strip():
        raise ScenarioError(f"{where}: key '{key}': {value!r} names no distribution; give "
                            f"{DIST_SCHEME}DISTRIBUTION/PATH")
    try:
        distribution = importlib.metadata.distribution(name)
    except importlib.metadata.PackageNotFoundError:
        hint = INSTALL_HINTS.get(name, f"pip install {name}")
        raise ScenarioError(f"{where}: key '{key}': the Python distribution {name!r} is not "
                            f"installed; install it with: {hint}") from None
    inside = _inside(distribution, rest)
    if inside is None:
        raise ScenarioError(f"{where}: key '{key}': {value!r} leaves the files of {name}; "
                            f"give a folder {name} installed ({DIST_SCHEME}{name}/PATH)")
    folder = Path(str(distribution.locate_file(inside)))
    if not folder.is_dir():
        raise ScenarioError(f"{where}: key '{key}': {name} {distribution.version} has no "
                            f"folder {rest!r} (looked in {folder})")
    return folder


def _inside(distribution: importlib.metadata.Distribution, rest: str) -> str | None:
    """``rest`` with its ``..`` resolved where it names the distribution's
    install folder or a folder holding some of its files, else None (a
    ``dist://`` path never reaches a file the distribution did not install)."""
    rest = posixpath.normpath(rest.replace("\\", "/") or ".")
    if rest.startswith("/"):
        return None
    files = [posixpath.normpath(f.as_posix()) for f in distribution.files or []]
    if rest == ".":
        return rest if not files or any(not f.startswith("../") for f in files) else None
    if not files:  # no record of its files: at least below where it installed
        return None if rest == ".." or rest.startswith("../") else rest
    return rest if any(f.startswith(rest + "/") for f in files) else None


def package_escape(uri: str) -> bool:
    """Whether a package:// URL's path climbs out of its package's folder."""
    rest = posixpath.normpath(_split(uri)[1] or ".")
    return rest == ".." or rest.startswith("../") or rest.startswith("/")


def check_package_uris(uris: Iterable[str], model_path: Path, where: str) -> None:
    """The model's package:// URLs stay inside their packages' folders."""
    for uri in uris:
        if uri.startswith(PACKAGE_SCHEME) and package_escape(uri):
            raise model_error(model_path, where, f"{uri!r} climbs out of its package's "
                              "folder; name a file inside the package")


def distribution_package(name: str, rest: str) -> str | None:
    """``dist://NAME/PATH`` for the shallowest folder called ``name`` holding
    the file ``rest`` that an installed Python distribution of the same name
    installed, else None: where package ``name`` is when nothing maps it."""
    if not name.strip():  # importlib refuses an empty name with ValueError
        return None
    try:
        files = importlib.metadata.distribution(name).files or []
    except importlib.metadata.PackageNotFoundError:
        return None
    paths = {f.as_posix() for f in files}
    folders = [Path(*f.parts[:i + 1]) for f in files for i, part in enumerate(f.parts[:-1])
               if part == name and f"{Path(*f.parts[:i + 1]).as_posix()}/{rest}" in paths]
    if not folders:
        return None
    return f"{DIST_SCHEME}{name}/{min(folders, key=lambda f: len(f.parts)).as_posix()}"


def distribution_uri(folder: Path, names: Iterable[str] = ()) -> str | None:
    """``dist://DISTRIBUTION/PATH`` for a folder an installed Python
    distribution holds (the distributions ``names`` tried first), else None:
    a folder written so names no machine path."""
    folder = folder.resolve()
    candidates = [*names, *(d.metadata["Name"] for d in importlib.metadata.distributions())]
    for name in dict.fromkeys(candidates):
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            continue
        root = Path(str(dist.locate_file(""))).resolve()
        if not folder.is_relative_to(root):
            continue
        rel = folder.relative_to(root).as_posix()
        if any(str(f).startswith(rel + "/") for f in dist.files or []):
            return f"{DIST_SCHEME}{name}/{rel}"
    return None


def package_folder(value: str, base_dir: Path, where: str, key: str) -> Path:
    if value.startswith(DIST_SCHEME):
        return distribution_folder(value, where, key)
    where = located(where, key)
    if "://" in value:
        raise ScenarioError(f"{where}: key '{key}': {value!r} is neither a folder nor "
                            f"{DIST_SCHEME}DISTRIBUTION/PATH")
    folder = resolved(base_dir / value)
    if not folder.is_dir():
        raise ScenarioError(f"{where}: key '{key}': no such folder {folder}")
    return folder


def _package_name(package_xml: Path) -> str | None:
    try:
        return ET.parse(package_xml).getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None


def populate_packages(package_map: PackageMap, robot: Robot, base_dir: Path, where: str,
                      model_path: Path | None = None) -> None:
    """Fills ``package_map`` from the scenario and the package.xml files
    found upstream of the scenario and of the model."""
    for name, value in robot.packages.items():
        folder = package_folder(value, base_dir, where, f"robot.packages.{name}")
        if package_map.Contains(name):
            package_map.Remove(name)  # the scenario's mapping wins
        package_map.Add(name, str(folder))
    starts = [base_dir.resolve()] + ([model_path.parent] if model_path else [])
    for start in starts:
        for folder in [start, *start.parents]:
            xml = folder / "package.xml"
            if xml.is_file():
                name = _package_name(xml)
                if name and not package_map.Contains(name):
                    package_map.AddPackageXml(str(xml))
    for folder in robot.package_paths:
        path = resolved(base_dir / folder)
        if not path.is_dir():
            raise key_error(where, "robot.package_paths", f"no such folder {path}")
        _crawl_packages(package_map, path, where)


def _crawl_packages(package_map: PackageMap, top: Path, where: str) -> None:
    """Every package.xml under ``top``, as Drake's PopulateFromFolder finds
    them (the first of a name wins), but without following symbolic links
    (Drake's crawl fails in a link loop, /proc holds many) and through at
    most MAX_CRAWLED_FOLDERS folders (a crawl of / would not end in time)."""
    seen = 0
    for folder, subfolders, files in os.walk(top, onerror=lambda e: None):
        seen += 1
        if seen > MAX_CRAWLED_FOLDERS:
            raise key_error(where, "robot.package_paths", f"{top} holds more than "
                            f"{MAX_CRAWLED_FOLDERS} folders; give the folder your packages "
                            "are in")
        subfolders.sort()
        if "package.xml" in files:
            xml = Path(folder) / "package.xml"
            name = _package_name(xml)
            if name and not package_map.Contains(name):
                package_map.Add(name, folder)


def _split(uri: str) -> tuple[str, str]:
    """(package, path in it) of a package:// URI (``package:///name/...``
    too, whose empty host the loader fills)."""
    package, _, rest = uri[len(PACKAGE_SCHEME):].lstrip("/").partition("/")
    return package, rest


def package_names(uris: Iterable[str]) -> list[str]:
    """The package names the package:// URIs in ``uris`` use, in order."""
    names = (_split(u)[0] for u in uris if u.startswith(PACKAGE_SCHEME))
    return list(dict.fromkeys(n for n in names if n))


def discover_packages(package_map: PackageMap, uris: Iterable[str],
                      model_path: Path) -> dict[str, str]:
    """Maps each package ``uris`` use that ``package_map`` lacks to the
    nearest folder of that name above the model, else to the folder of that
    name an installed distribution of that name holds the URI's file in.
    Package name -> where it was found, for the loader's note."""
    first = {}
    for uri in uris:
        if uri.startswith(PACKAGE_SCHEME):
            package, rest = _split(uri)
            first.setdefault(package, rest)
    found = {}
    for name in sorted(first):
        if not name or package_map.Contains(name):
            continue
        folder = next((f for f in model_path.parents if f.name == name), None)
        if folder is not None:
            package_map.Add(name, str(folder))
            found[name] = f"the folder above the model named so ({folder})"
            continue
        uri = distribution_package(name, first[name])
        if uri is not None:
            package_map.Add(name, str(distribution_folder(uri, str(model_path), "robot.packages")))
            found[name] = f"the installed distribution {name} ({uri})"
    return found


def found_packages_note(found: dict[str, str]) -> str | None:
    """The one line saying where the packages nothing mapped were found."""
    if not found:
        return None
    return "; ".join(f"package {name}: {how}" for name, how in found.items())


def resolve_model_path(robot: Robot, base_dir: Path, where: str) -> Path:
    """The model file ``robot.model`` names: a path; a package:// URL, its
    package mapped from the scenario's side (the model is not yet known),
    else the installed distribution of its name; or a dist:// file."""
    model_where = located(where, "robot.model")
    if robot.model.startswith(PACKAGE_SCHEME):
        package_map = PackageMap.MakeEmpty()
        populate_packages(package_map, robot, base_dir, where)
        package, rest = _split(robot.model)
        if not package:
            raise ScenarioError(f"{model_where}: key 'robot.model': {robot.model!r} names no "
                                "package; give package://NAME/PATH")
        if package_escape(robot.model):
            raise ScenarioError(f"{model_where}: key 'robot.model': {robot.model!r} climbs out "
                                f"of the package {package!r}; name a file inside it")
        if package_map.Contains(package):
            path = Path(package_map.GetPath(package)) / rest
        elif (found := distribution_package(package, rest)) is not None:
            path = distribution_folder(found, where, "robot.model") / rest
        else:
            raise ScenarioError(
                f"{model_where}: key 'robot.model': unknown package {package!r}; map it in "
                f"robot.packages; known packages: {choices(package_map.GetPackageNames())}")
    elif robot.model.startswith(DIST_SCHEME):
        distribution, _, rest = robot.model[len(DIST_SCHEME):].partition("/")
        folder = distribution_folder(f"{DIST_SCHEME}{distribution}/{Path(rest).parent}",
                                     where, "robot.model")
        path = folder / Path(rest).name
    elif "://" in robot.model:
        raise ScenarioError(f"{model_where}: key 'robot.model': {robot.model!r}: valid choices: "
                            "a file path or a package:// URL")
    else:
        path = base_dir / robot.model
    try:
        path = path.resolve()
        is_file, is_dir, exists = path.is_file(), path.is_dir(), path.exists()
    except (OSError, RuntimeError, ValueError) as e:  # a symlink loop, a name too long
        why = getattr(e, "strerror", None) or e
        raise ScenarioError(f"{model_where}: key 'robot.model': cannot open {path}: {why}") \
            from None
    if is_dir:
        raise ScenarioError(f"{model_where}: key 'robot.model': {path} is a folder; valid "
                            f"choices: a model file ({choices(MODEL_SUFFIXES)})")
    if exists and not is_file:
        raise ScenarioError(f"{model_where}: key 'robot.model': {path} is not a regular file; "
                            f"valid choices: a model file ({choices(MODEL_SUFFIXES)})")
    if not is_file:
        raise ScenarioError(f"{model_where}: key 'robot.model': no such file {path}")
    if path.suffix.lower() not in MODEL_SUFFIXES:
        raise ScenarioError(f"{model_where}: key 'robot.model': {path.name} is not a model file; "
                            f"valid choices: {choices(MODEL_SUFFIXES)}")
    return path


def resolve_uri(uri: str, package_map: PackageMap, model_path: Path) -> Path | None:
    """The file a URI inside the model names, or None where it does not resolve."""
    if uri.startswith(PACKAGE_SCHEME):
        package, _, rest = uri[len(PACKAGE_SCHEME):].partition("/")
        if not package_map.Contains(package):
            return None
        return Path(package_map.GetPath(package)) / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    if "://" in uri:
        return None
    return resolved(model_path.parent / uri)


def resolved(path: Path) -> Path:
    """``path`` with its symbolic links resolved where they can be (a link
    loop, or a name with a NUL byte, stays as written: opening it fails)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError, ValueError):
        return path.absolute()


def check_model_sources(robot: Robot, base_dir: Path, where: str) -> Path:
    """Before any parsing: each ``robot.packages`` folder and the model file
    exist; errors name the layer (file or --scenario-text) that set the key.
    The model file."""
    for name, value in robot.packages.items():
        package_folder(value, base_dir, where, f"robot.packages.{name}")
    return resolve_model_path(robot, base_dir, where)


def validate_robot_keys(robot: Robot, where: str) -> None:
    """The loading keys' checks that are not ranges (those are declared in
    hyon.scenario.schema; the model-dependent checks come at load)."""
    for name, value in robot.packages.items():
        if not name or not value:
            raise key_error(where, f"robot.packages.{name}", "give a package name and a "
                            f"folder or {DIST_SCHEME}DISTRIBUTION/PATH")
    for i, pattern in enumerate(robot.welds):
        if not pattern:
            raise key_error(where, f"robot.welds[{i}]",
                            "must be a joint name or pattern, got an empty string")
