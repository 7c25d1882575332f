"""Contact point sets that cannot hold a CoP: refused before a run.

The CoP clamp (D.9) keeps the desired CoP in the support polygon of the
active points; a polygon of no area (one point, or points on one line) leaves
it no region, so the robot cannot balance on it. Whether the points of
several bodies span an area depends on the posture, but a count of each
body's own dimension bounds it from above whatever the posture: k bodies
whose points span affine dimensions d_i span at most sum(d_i + 1) - 1, so one
body on a line or two bodies on one point each never span an area.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hyon.scenario.errors import choices, key_error
from hyon.scenario.schema import Scenario

# Spread below this fraction of the largest (or of the coordinates'
# magnitude, for one location) is rounding: the allocator's tolerances.
RELATIVE_SPREAD = 1e-10
RELATIVE_MAGNITUDE = 1e-12

# The points of each contact body, and the scenario key and the phrase that name them.
Span = tuple[list[tuple[str, np.ndarray]], str, str]


def affine_dimension(points: np.ndarray) -> int:
    """0 for one location, 1 for points on a line, 2 for a plane, 3 otherwise."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return -1
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    tolerance = (RELATIVE_SPREAD * float(spread[0])
                 + RELATIVE_MAGNITUDE * float(np.abs(points).max()))
    return int(np.count_nonzero(spread > tolerance))


SHAPES = {0: "one point", 1: "a line"}


def _shape(points: np.ndarray) -> str:
    dimension = affine_dimension(points)
    return SHAPES.get(dimension, f"{len(points)} points")


def check_support_span(bodies: Sequence[tuple[str, np.ndarray]], where: str, key: str,
                       what: str) -> None:
    """Refuses ``bodies`` ((label, p_BS) of the bodies that support at once)
    when their points can span no area in any posture (module docstring).
    ``key`` is the key the line blames, ``what`` names the set in it."""
    bodies = [(label, p) for label, p in bodies if len(p)]
    if not bodies:
        return
    span = sum(affine_dimension(p) + 1 for _, p in bodies) - 1
    if span >= 2:
        return
    shapes = ", ".join(f"{label} is {_shape(p)}" for label, p in bodies)
    raise key_error(where, key, f"{what} span no area ({shapes}), so no CoP can be held "
                    "inside them and the robot cannot balance; give a foot at least three "
                    "points not on one line (its sole's corners), or two feet a line each")


def check_support_spans(spans: Sequence[Span], where: str) -> None:
    """``check_support_span`` of each (bodies, key, what), in order."""
    for bodies, key, what in spans:
        check_support_span(bodies, where, key, what)


def check_contact_faces(scenario: Scenario, where: str) -> None:
    """Each contact's ``face`` names a scene box; a face contact needs the
    allocation that takes any normal (``feasible``, through the whole wrench)
    and a controller without the step stage, which plans for feet."""
    boxes = [box.name for box in scenario.scene.boxes]
    faced = [i for i, c in enumerate(scenario.robot.contacts) if c.face is not None]
    for i in faced:
        key, box = f"robot.contacts[{i}].face.box", scenario.robot.contacts[i].face.box
        if box not in boxes:
            what = f"unknown box {box!r}" if box else "is required"
            raise key_error(where, key, f"{what}: the name of a scene.boxes entry; valid "
                            f"choices: {choices(boxes)}")
    if not faced:
        return
    contact = scenario.robot.contacts[faced[0]]
    label = f"robot.contacts[{faced[0]}] ({contact.name or contact.body!r})"
    c = scenario.controller
    if c.allocation != "feasible":
        raise key_error(where, "controller.allocation",
                        f"is {c.allocation!r}, the paper's rule for feet on the ground, but "
                        f"{label} presses on a scene face; valid choices with a face: feasible")
    if c.stepping.enabled:
        raise key_error(where, "controller.stepping.enabled",
                        f"the step stage plans for feet on the ground, but {label} presses on "
                        "a scene face; set it false, or leave out the contact's face")
