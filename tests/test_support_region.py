"""Tests of the static support region (systems.contacts.support_region):
closed forms where the statics give one (flat ground: the hull; frictionless
contacts with a share: a shrunk hull; a frictionless wall: the feet's friction
times its height), and on random non-coplanar sets every vertex balanced and
every edge's outside unbalanced by the whole-wrench allocation, which solves
the equilibrium by another method."""

from __future__ import annotations

import numpy as np
import pytest

from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    Pyramids,
    WrenchStatus,
    pyramids_from_normals,
    whole_wrench_allocation,
)
from systems.contacts.support_region import static_support_region
from systems.support_polygon import convex_hull

MASS = 93.7
WEIGHT = MASS * 9.81
UP = np.array([0.0, 0.0, 1.0])


def region(points: np.ndarray, pyramids: Pyramids, **kw) -> tuple[np.ndarray, float]:
    return static_support_region(points, pyramids.n_W, pyramids.t1_W, pyramids.t2_W,
                                 pyramids.mu, MASS, **kw)


def feet(z: float = 0.0) -> np.ndarray:
    """Two 0.22 m x 0.10 m soles side by side, centres 0.2 m apart."""
    return np.array([[sx, yc + sy, z] for yc in (0.1, -0.1) for sx in (0.11, -0.11)
                     for sy in (0.05, -0.05)])


def same_polygon(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """The same vertices (ccw, any start) to ``tol``."""
    if len(a) != len(b):
        return False
    start = int(np.argmin(np.linalg.norm(b - a[0], axis=1)))
    return bool(np.abs(np.roll(b, -start, axis=0) - a).max() <= tol)


def inside(polygon: np.ndarray, q: np.ndarray, tol: float = 1e-9) -> bool:
    """q in the ccw convex polygon, to ``tol``."""
    e = np.roll(polygon, -1, axis=0) - polygon
    r = q - polygon
    return bool((e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0] >= -tol * np.hypot(*e.T)).all())


def area(polygon: np.ndarray) -> float:
    x, y = polygon.T
    return 0.5 * float(x @ np.roll(y, -1) - y @ np.roll(x, -1))


def test_flat_ground_gives_the_convex_hull_whatever_the_friction():
    rng = np.random.default_rng(3)
    for _ in range(12):
        k = int(rng.integers(3, 13))
        p = np.column_stack([rng.uniform(-0.4, 0.4, (k, 2)), np.full(k, rng.uniform(-1, 1))])
        mu = rng.choice([0.0, rng.uniform(0.05, 1.5)], size=k)
        vertices, gap = region(p, pyramids_from_normals(np.tile(UP, (k, 1)), mu))
        assert same_polygon(vertices, np.array(convex_hull(p[:, :2])), 1e-6)
        assert gap <= 1e-6
    # Degenerate: two points give their segment, one point itself.
    two = feet()[:2]
    vertices, _ = region(two, pyramids_from_normals(np.tile(UP, (2, 1)), 0.5))
    assert len(vertices) == 2 and np.allclose(sorted(map(tuple, vertices)),
                                              sorted(map(tuple, two[:, :2])), atol=1e-9)
    vertices, _ = region(two[:1], pyramids_from_normals(UP[None], 0.5))
    assert np.allclose(vertices, two[:1, :2], atol=1e-9)


def _feet_and_table(mu_hand: float) -> tuple[np.ndarray, Pyramids]:
    """The feet and a hand 0.45 m in front on a table top 0.82 m up, pushing down."""
    p = np.vstack([feet(), [[0.45, 0.0, 0.82]]])
    mu = np.r_[np.full(8, 0.6), mu_hand]
    return p, pyramids_from_normals(np.tile(UP, (9, 1)), mu)


def test_a_hand_on_a_table_extends_the_region_toward_it():
    p, frictionless = _feet_and_table(0.0)
    hull = np.array(convex_hull(p[:, :2]))
    feet_hull = np.array(convex_hull(feet()[:, :2]))
    # Vertical forces only: heights do not matter, the hull of every point.
    vertices, _ = region(p, frictionless)
    assert same_polygon(vertices, hull, 1e-6)
    # With friction the moment of the hand's friction 0.82 m up adds to it.
    p, rough = _feet_and_table(0.5)
    vertices, _ = region(p, rough)
    assert all(inside(vertices, q) for q in hull)
    assert all(inside(vertices, q) for q in feet_hull)
    assert vertices[:, 0].max() >= 0.45 - 1e-9 > feet_hull[:, 0].max() + 0.3
    assert area(vertices) > area(hull) * 1.01
    # The hand carrying exactly 30 % (frictionless): the CoM is 0.3 of the way
    # from the feet's CoP to the hand, so the region is the feet's hull
    # shrunk by 0.7 toward the hand; at least 30 %: that and up to the hand.
    share = (LoadShare((8,), 0.3),)
    exact, _ = region(p, frictionless, shares=share)
    shrunk = 0.7 * feet_hull + 0.3 * p[8, :2]
    assert same_polygon(exact, shrunk, 1e-6)
    at_least, _ = region(p, frictionless, min_shares=share)
    expected = np.array(convex_hull(np.vstack([shrunk, p[8:, :2]])))
    assert same_polygon(at_least, expected, 1e-6)


def _feet_and_wall(mu_feet: float, mu_wall: float, height: float
                   ) -> tuple[np.ndarray, Pyramids]:
    """The feet and a hand on a wall 0.8 m in front (normal -x), ``height`` up."""
    p = np.vstack([feet(), [[0.8, 0.0, height]]])
    n = np.vstack([np.tile(UP, (8, 1)), [[-1.0, 0.0, 0.0]]])
    return p, pyramids_from_normals(n, np.r_[np.full(8, mu_feet), mu_wall])


def test_a_wall_lets_the_com_lean_toward_it_by_the_feet_friction_times_its_height():
    """A frictionless wall pushes back along -x only; the feet's friction, at
    most mu m g, balances it, and the couple F h holds the CoM up to
    mu h past the toes (F h = m g dx). Never away from the wall."""
    feet_hull = np.array(convex_hull(feet()[:, :2]))
    for mu, h in ((0.3, 1.1), (0.6, 0.9)):
        vertices, _ = region(*_feet_and_wall(mu, 0.0, h))
        assert vertices[:, 0].max() == pytest.approx(0.11 + mu * h, abs=1e-6)
        assert vertices[:, 0].min() == pytest.approx(-0.11, abs=1e-6)
        assert all(inside(vertices, q) for q in feet_hull)
        with_friction, _ = region(*_feet_and_wall(mu, 0.5, h))
        assert all(inside(with_friction, q) for q in vertices)
        assert area(with_friction) > area(vertices) * 1.01
    # Frictionless feet cannot hold any push on the wall: the feet's hull.
    vertices, _ = region(*_feet_and_wall(0.0, 0.5, 1.1))
    assert same_polygon(vertices, feet_hull, 1e-6)


def _body(rng: np.random.Generator, ground: bool) -> tuple[np.ndarray, Pyramids]:
    """4 corners of a rectangle: a sole on the ground, or a palm on a face
    tilted up to 89 deg from up, 0.3 to 1.2 m high."""
    if ground:
        n = UP
        centre = np.array([*rng.uniform(-0.3, 0.3, 2), 0.0])
    else:
        tilt, azimuth = rng.uniform(0.0, np.radians(89.0)), rng.uniform(-np.pi, np.pi)
        n = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                      np.cos(tilt)])
        centre = np.array([*rng.uniform(-0.6, 0.6, 2), rng.uniform(0.3, 1.2)])
    pyramids = pyramids_from_normals(np.tile(n, (4, 1)), rng.uniform(0.2, 1.0))
    hx, hy = rng.uniform(0.02, 0.12, 2)
    t1, t2 = pyramids.t1_W[0], pyramids.t2_W[0]
    return np.array([centre + sx * hx * t1 + sy * hy * t2 for sx in (1, -1)
                     for sy in (1, -1)]), pyramids


def contact_set(rng: np.random.Generator, bodies: int) -> tuple[np.ndarray, Pyramids]:
    """Two soles and ``bodies`` - 2 palms."""
    parts = [_body(rng, k < 2) for k in range(bodies)]
    return np.vstack([p for p, _ in parts]), Pyramids(
        *(np.concatenate([getattr(y, f) for _, y in parts]) for f in Pyramids._fields))


def _balance(p: np.ndarray, pyramids: Pyramids, c: np.ndarray, shares) -> tuple[bool, float]:
    """Whether the whole-wrench allocation balances the weight with the CoM
    over c (0.9 m up), and the produced wrench's error as a CoM shift [m]."""
    result = whole_wrench_allocation(p, pyramids, np.r_[c, 0.9], [0.0, 0.0, -WEIGHT],
                                     np.zeros(3), shares=shares)
    error = max(np.linalg.norm(result.f_P - [0.0, 0.0, -WEIGHT]),
                np.linalg.norm(result.N_C)) / WEIGHT
    return result.status is WrenchStatus.EXACT, error


def test_random_sets_every_vertex_balances_and_a_millimetre_outside_does_not():
    """Vertices: the allocation's EXACT, or its nearest wrench within 1e-9 m
    of the CoM (a vertex is on the boundary, where the allocation's own
    1e-11 tolerance decides; 1e-10 seen). 1 mm outward of each edge's
    midpoint: no forces in the pyramids balance (its NEAREST_WRENCH)."""
    rng = np.random.default_rng(11)
    for trial in range(8):
        bodies = 2 + trial % 3
        p, pyramids = contact_set(rng, bodies)
        shares = (LoadShare((8, 9, 10, 11), 0.15),) if bodies > 2 and trial % 2 else ()
        vertices, gap = region(p, pyramids, shares=shares)
        if len(vertices) < 3:
            continue
        assert gap <= 1e-6
        assert np.abs(vertices - p[:, :2].mean(axis=0)).max() < 10.0 - 1e-6  # bounded
        for c in vertices:
            exact, error = _balance(p, pyramids, c, shares)
            assert exact or error < 1e-9, (trial, c, error)
        for a, b in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
            outward = np.array([b[1] - a[1], a[0] - b[0]]) / np.linalg.norm(b - a)
            exact, error = _balance(p, pyramids, 0.5 * (a + b) + 1e-3 * outward, shares)
            assert not exact and error > 1e-5, (trial, a, b)


def test_no_balance_is_empty_and_squeezing_contacts_reach_the_bound():
    wall = np.array([[0.5, 0.1, 1.0], [0.5, -0.1, 1.0], [0.5, 0.0, 1.2]])
    pyramids = pyramids_from_normals(np.tile([-1.0, 0.0, 0.0], (3, 1)), 0.5)
    vertices, gap = region(wall, pyramids)
    assert vertices.shape == (0, 2) and gap == 0.0
    # Two walls facing each other, gripped at two heights: squeezing holds any
    # moment, so every CoM position balances: the region is the bound's square.
    p = np.vstack([wall, wall * [-1.0, 1.0, 1.0]])
    n = np.vstack([np.tile([-1.0, 0.0, 0.0], (3, 1)), np.tile([1.0, 0.0, 0.0], (3, 1))])
    vertices, _ = region(p, pyramids_from_normals(n, 0.8), bound=3.0)
    square = np.array([[3.0, 3.0], [-3.0, 3.0], [-3.0, -3.0], [3.0, -3.0]])
    assert same_polygon(vertices, square + p[:, :2].mean(axis=0), 1e-6)
    with pytest.raises(ValueError, match="orthonormal"):
        static_support_region(wall, pyramids.n_W, pyramids.t2_W, pyramids.t2_W, 0.5, MASS)
