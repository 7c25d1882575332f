"""Convex support polygon of the contact points, in the horizontal plane.

Small-array geometry in plain Python floats: these run every tick on 4-16
points, where numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Point = tuple[float, float]


def convex_hull(points: Sequence[Sequence[float]]) -> list[Point]:
    """Counter-clockwise hull vertices (Andrew's monotone chain); collinear
    points are dropped. Degenerate inputs give 1 or 2 vertices."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) <= 2:
        return pts

    def cross(o: Point, a: Point, b: Point) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def half_planes(hull: Sequence[Point]) -> list[tuple[float, float, float]]:
    """Outward unit normals and offsets (a_x, a_y, b): inside iff a.p <= b."""
    planes = []
    n = len(hull)
    for i in range(n):
        (x0, y0), (x1, y1) = hull[i], hull[(i + 1) % n]
        ax, ay = y1 - y0, x0 - x1
        norm = math.hypot(ax, ay)
        ax, ay = ax / norm, ay / norm
        planes.append((ax, ay, ax * x0 + ay * y0))
    return planes


def inward_half_planes(hull: Sequence[Point], margin: float
                       ) -> list[tuple[float, float, float]]:
    """``half_planes`` with every edge moved inward by ``margin``."""
    return [(ax, ay, b - margin) for ax, ay, b in half_planes(hull)]


def shrink(hull: Sequence[Point], margin: float) -> list[Point]:
    """The hull with every edge moved inward by ``margin``; if that empties the
    polygon (or it has fewer than 3 vertices) the hull is returned unchanged."""
    if len(hull) < 3 or margin <= 0.0:
        return list(hull)
    planes = inward_half_planes(hull, margin)
    out: list[Point] = []
    n = len(planes)
    for i in range(n):
        a1x, a1y, b1 = planes[i - 1]
        a2x, a2y, b2 = planes[i]
        det = a1x * a2y - a1y * a2x
        if abs(det) < 1e-12:
            continue
        out.append(((b1 * a2y - b2 * a1y) / det, (a1x * b2 - a2x * b1) / det))
    if len(out) < 3 or polygon_area(out) <= 0.0:
        return list(hull)
    # An edge may vanish; every vertex must still satisfy all planes.
    if any(ax * x + ay * y > b + 1e-9 for x, y in out for ax, ay, b in planes):
        return list(hull)
    return out


def polygon_area(hull: Sequence[Point]) -> float:
    n = len(hull)
    return 0.5 * sum(hull[i][0] * hull[(i + 1) % n][1] - hull[(i + 1) % n][0] * hull[i][1]
                     for i in range(n))


def contains(hull: Sequence[Point], p: Sequence[float], tol: float = 1e-12) -> bool:
    if len(hull) < 3:
        return nearest_point(hull, p) == (float(p[0]), float(p[1]))
    return all(ax * p[0] + ay * p[1] <= b + tol for ax, ay, b in half_planes(hull))


def nearest_point(hull: Sequence[Point], p: Sequence[float]) -> Point:
    """Euclidean projection of p onto the (closed) convex polygon."""
    px, py = float(p[0]), float(p[1])
    if len(hull) >= 3 and all(ax * px + ay * py <= b
                              for ax, ay, b in half_planes(hull)):
        return (px, py)
    if len(hull) == 1:
        return hull[0]
    best, best_d2 = hull[0], math.inf
    n = len(hull)
    for i in range(n if n > 2 else 1):
        (x0, y0), (x1, y1) = hull[i], hull[(i + 1) % n]
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        s = 0.0 if L2 == 0.0 else min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / L2))
        cx, cy = x0 + s * dx, y0 + s * dy
        d2 = (cx - px) ** 2 + (cy - py) ** 2
        if d2 < best_d2:
            best, best_d2 = (cx, cy), d2
    return best


def ray_exit_fraction(hull: Sequence[Point], origin: Sequence[float],
                      delta: Sequence[float]) -> float:
    """Largest s in [0, 1] with origin + s delta inside the polygon (origin
    inside). Used by D.9 to scale the horizontal GAF back to the boundary."""
    return ray_exit_fraction_planes(half_planes(hull), origin, delta)


def ray_exit_fraction_planes(planes: Sequence[tuple[float, float, float]],
                             origin: Sequence[float], delta: Sequence[float]) -> float:
    """``ray_exit_fraction`` for a polygon given by its half-planes."""
    s = 1.0
    ox, oy, dx, dy = float(origin[0]), float(origin[1]), float(delta[0]), float(delta[1])
    for ax, ay, b in planes:
        rate = ax * dx + ay * dy
        if rate > 0.0:
            s = min(s, max(0.0, (b - ax * ox - ay * oy) / rate))
    return s
