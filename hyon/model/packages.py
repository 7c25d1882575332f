"""Package names of the model's package:// URLs, mapped to folders.

From, in this order: the scenario's ``robot.packages`` (a folder, or an
installed Python distribution's files as ``dist://DISTRIBUTION/PATH``), the
package.xml files in the folders above the scenario and above the model
file, and every package.xml under ``robot.package_paths``. Drake's own
PackageMap does the resolving.
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

from pydrake.multibody.parsing import PackageMap

from hyon.scenario.errors import ScenarioError, choices, located
from hyon.scenario.schema import Robot

DIST_SCHEME = "dist://"
# The pip command that installs the distributions the shipped scenarios use.
INSTALL_HINTS = {"example-robot-data": "pip install 'hyon[robots]'"}
MODEL_SUFFIXES = (".urdf", ".sdf", ".xml")


def distribution_folder(value: str, where: str, key: str) -> Path:
    """The folder a ``dist://DISTRIBUTION/PATH`` value names."""
    where = located(where, key)
    name, _, rest = value[len(DIST_SCHEME):].partition("/")
    try:
        distribution = importlib.metadata.distribution(name)
    except importlib.metadata.PackageNotFoundError:
        hint = INSTALL_HINTS.get(name, f"pip install {name}")
        raise ScenarioError(f"{where}: key '{key}': the Python distribution {name!r} is not "
                            f"installed; install it with: {hint}") from None
    folder = Path(str(distribution.locate_file(rest)))
    if not folder.is_dir():
        raise ScenarioError(f"{where}: key '{key}': {name} {distribution.version} has no "
                            f"folder {rest!r} (looked in {folder})")
    return folder


def package_folder(value: str, base_dir: Path, where: str, key: str) -> Path:
    if value.startswith(DIST_SCHEME):
        return distribution_folder(value, where, key)
    where = located(where, key)
    if "://" in value:
        raise ScenarioError(f"{where}: key '{key}': {value!r} is neither a folder nor "
                            f"{DIST_SCHEME}DISTRIBUTION/PATH")
    folder = (base_dir / value).resolve()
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
        path = (base_dir / folder).resolve()
        if not path.is_dir():
            raise ScenarioError(f"{located(where, 'robot.package_paths')}: key "
                                f"'robot.package_paths': no such folder {path}")
        package_map.PopulateFromFolder(str(path))


def resolve_model_path(robot: Robot, base_dir: Path, where: str) -> Path:
    """The model file ``robot.model`` names (a path or a package:// URL)."""
    model_where = located(where, "robot.model")
    if robot.model.startswith("package://"):
        package_map = PackageMap.MakeEmpty()
        populate_packages(package_map, robot, base_dir, where)
        package, _, rest = robot.model[len("package://"):].partition("/")
        if not package_map.Contains(package):
            raise ScenarioError(
                f"{model_where}: key 'robot.model': unknown package {package!r}; map it in "
                f"robot.packages; known packages: {choices(package_map.GetPackageNames())}")
        path = Path(package_map.GetPath(package)) / rest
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


def package_names(uris) -> set[str]:
    """The package names the package:// URIs in ``uris`` use."""
    return {u[len("package://"):].partition("/")[0] for u in uris if u.startswith("package://")}


def discover_by_folder_name(package_map: PackageMap, names: set[str], model_path: Path) -> None:
    """Maps each unknown package name to the nearest folder above the model
    of that name (a package installed without a package.xml of that name)."""
    for name in sorted(names):
        if not name or package_map.Contains(name):
            continue
        folder = next((f for f in model_path.parents if f.name == name), None)
        if folder is not None:
            package_map.Add(name, str(folder))


def resolve_uri(uri: str, package_map: PackageMap, model_path: Path) -> Path | None:
    """The file a URI inside the model names, or None where it does not resolve."""
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://"):].partition("/")
        if not package_map.Contains(package):
            return None
        return Path(package_map.GetPath(package)) / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    if "://" in uri:
        return None
    return (model_path.parent / uri).resolve()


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
            raise ScenarioError(f"{located(where, f'robot.packages.{name}')}: key "
                                f"'robot.packages.{name}': give a package name "
                                f"and a folder or {DIST_SCHEME}DISTRIBUTION/PATH")
    for i, pattern in enumerate(robot.welds):
        if not pattern:
            raise ScenarioError(f"{located(where, 'robot.welds')}: key 'robot.welds[{i}]': "
                                "must be a joint name or pattern, got an empty string")
