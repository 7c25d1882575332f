"""Tests of the whole-wrench allocation (systems.allocation.wrench.whole_wrench) on
random non-coplanar contact sets (2 to 4 bodies of 4 points, normals within
90 deg of up, mu 0.3 to 1), against the same stated problem solved by Clarabel
through MathematicalProgram; and the ground-foot sets' path, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolutionResult, SolverOptions

from systems.allocation.allocator import allocate
from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    Pyramids,
    WrenchStatus,
    allocate_whole_wrench,
    face_rows,
    pyramids_from_normals,
    whole_wrench_allocation,
    wrench_rows,
)

MASS = 93.7
WEIGHT = MASS * 9.81
_SOLVER = ClarabelSolver()
_OPTIONS = SolverOptions()
for _name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
    _OPTIONS.SetOption(ClarabelSolver.id(), _name, 1e-12)
_OPTIONS.SetOption(ClarabelSolver.id(), "max_iter", 500)

pytestmark = pytest.mark.skipif(not _SOLVER.available(), reason="Clarabel not available")


def body(rng: np.random.Generator, max_tilt: float = 89.0, max_mu: float = 1.0
         ) -> tuple[np.ndarray, Pyramids]:
    """4 corners of a rectangle on a face tilted up to ``max_tilt`` deg from up."""
    tilt = rng.uniform(0.0, np.radians(max_tilt))
    azimuth = rng.uniform(-np.pi, np.pi)
    n = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
    pyramids = pyramids_from_normals(np.tile(n, (4, 1)), rng.uniform(0.3, max_mu))
    centre = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.0, 1.0)])
    hx, hy = rng.uniform(0.03, 0.12, 2)
    t1, t2 = pyramids.t1_W[0], pyramids.t2_W[0]
    points = [centre + sx * hx * t1 + sy * hy * t2 for sx in (1, -1) for sy in (1, -1)]
    return np.array(points), pyramids


def contact_set(rng: np.random.Generator, bodies: int | None = None, max_tilt: float = 89.0,
                max_mu: float = 1.0) -> tuple[np.ndarray, Pyramids, np.ndarray]:
    parts = [body(rng, max_tilt, max_mu) for _ in range(bodies or int(rng.integers(2, 5)))]
    p = np.vstack([q for q, _ in parts])
    pyramids = Pyramids(*(np.concatenate([getattr(y, f) for _, y in parts])
                          for f in Pyramids._fields))
    p_WC = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.7, 1.0)])
    return p, pyramids, p_WC



def inside_margin(f_S: np.ndarray, p: Pyramids) -> float:
    """The least of each point's push and pyramid faces (>= 0: all inside)."""
    load = -np.sum(p.n_W * f_S, axis=1)
    a = np.abs(np.sum(p.t1_W * f_S, axis=1))
    b = np.abs(np.sum(p.t2_W * f_S, axis=1))
    return float(min(load.min(), (p.mu * load - a).min(), (p.mu * load - b).min()))


def wrench(p: np.ndarray, p_WC: np.ndarray, f_S: np.ndarray) -> np.ndarray:
    return np.concatenate([f_S.sum(axis=0), np.cross(p - p_WC, f_S).sum(axis=0)])


def random_feasible_forces(rng: np.random.Generator, p: Pyramids) -> np.ndarray:
    """Forces strictly inside the pyramids carrying about the robot's weight."""
    k = len(p.mu)
    load = rng.uniform(0.05, 1.0, k)
    load *= WEIGHT / load.sum()
    u = rng.uniform(-0.95, 0.95, (k, 2)) * p.mu[:, None]
    return -(load[:, None] * (p.n_W + u[:, :1] * p.t1_W + u[:, 1:] * p.t2_W))


def _program(p: np.ndarray, pyr: Pyramids, p_WC: np.ndarray, fixed: dict, shares, f_Pz: float):
    """Variables f (k x 3, fixed points pinned), the pyramids, the shares."""
    prog = MathematicalProgram()
    k = len(p)
    f = prog.NewContinuousVariables(k, 3)
    for i in range(k):
        if i in fixed:
            prog.AddLinearEqualityConstraint(np.eye(3), fixed[i], f[i])
            continue
        n, t1, t2, mu = pyr.n_W[i], pyr.t1_W[i], pyr.t2_W[i], pyr.mu[i]
        rows = np.array([-mu * n - t1, -mu * n + t1, -mu * n - t2, -mu * n + t2])
        prog.AddLinearConstraint(rows, np.zeros(4), np.full(4, np.inf), f[i])
    for share in shares:
        coeffs = np.concatenate([pyr.n_W[i] for i in share.points])
        variables = np.concatenate([f[i] for i in share.points])
        prog.AddLinearEqualityConstraint(coeffs[None, :], [share.share * f_Pz], variables)
    A = np.zeros((6, 3 * k))
    for i in range(k):
        A[:3, 3 * i:3 * i + 3] = np.eye(3)
        d = p[i] - p_WC
        A[3:, 3 * i:3 * i + 3] = [[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]]
    return prog, f, A


def reference_cost(p, pyr, p_WC, f_P, N_C, weights, fixed=None, shares=()) -> float | None:
    """Clarabel's optimum of min sum w |f|^2 s.t. the wrench rows, pyramids,
    shares (forces in units of the weight); None when infeasible."""
    fixed = {i: f / WEIGHT for i, f in (fixed or {}).items()}
    prog, f, A = _program(p, pyr, p_WC, fixed, shares, f_P[2] / WEIGHT)
    prog.AddLinearEqualityConstraint(A, np.concatenate([f_P, N_C]) / WEIGHT, f.reshape(-1))
    free = [i for i in range(len(p)) if i not in fixed]
    Q = np.diag(np.repeat(2.0 * weights[free], 3))
    prog.AddQuadraticCost(Q, np.zeros(len(Q)), f[free].reshape(-1), is_convex=True)
    result = _SOLVER.Solve(prog, None, _OPTIONS)
    if not result.is_success():
        return None
    return float(result.get_optimal_cost()) * WEIGHT**2


def reference_fraction(p, pyr, p_WC, f_P, N_C, shares=()) -> float | None:
    """Clarabel: the largest s in [0, 1] with (s f_Pxy, f_Pz, N_C) producible;
    None when not even s = 0 is."""
    prog, f, A = _program(p, pyr, p_WC, {}, shares, f_P[2] / WEIGHT)
    s = prog.NewContinuousVariables(1)[0]
    horizontal = np.array([f_P[0], f_P[1], 0, 0, 0, 0]) / WEIGHT
    rhs = np.concatenate([[0, 0, f_P[2]], N_C]) / WEIGHT
    prog.AddLinearEqualityConstraint(np.hstack([A, -horizontal[:, None]]), rhs,
                                     np.concatenate([f.reshape(-1), [s]]))
    prog.AddBoundingBoxConstraint(0.0, 1.0, s)
    prog.AddLinearCost(-s)
    result = _SOLVER.Solve(prog, None, _OPTIONS)
    if not result.is_success():
        assert result.get_solution_result() == SolutionResult.kInfeasibleConstraints
        return None
    return float(result.GetSolution(s))


def reference_distance(p, pyr, p_WC, b0, length, shares) -> float:
    """Clarabel: min |df|^2 + |dN|^2 / L^2 from b0 over producible wrenches."""
    prog, f, A = _program(p, pyr, p_WC, {}, shares, b0[2] / WEIGHT)
    scale = np.concatenate([np.ones(3), np.full(3, 1.0 / length)])
    Ah = A * scale[:, None]
    bh = b0 * scale / WEIGHT
    prog.AddQuadraticCost(2 * Ah.T @ Ah, -2 * Ah.T @ bh, bh @ bh, f.reshape(-1), is_convex=True)
    result = _SOLVER.Solve(prog, None, _OPTIONS)
    assert result.is_success()
    return float(result.get_optimal_cost()) * WEIGHT**2


def rms_length(p: np.ndarray, p_WC: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((p - p_WC) ** 2, axis=1))))


@pytest.mark.parametrize("seed", range(6))
def test_feasible_wrench_is_produced_at_clarabel_optimum(seed: int) -> None:
    """Wrenches some pushing forces produce: produced to 1e-9 |f_P|, every
    force pushing and in its pyramid, cost Clarabel's to 1e-6."""
    rng = np.random.default_rng(seed)
    worst_residual = worst_gap = 0.0
    for _ in range(50):
        p, pyr, p_WC = contact_set(rng)
        k = len(p)
        w = rng.uniform(0.5, 2.0, k) if rng.random() < 0.5 else np.ones(k)
        f_true = random_feasible_forces(rng, pyr)
        target = wrench(p, p_WC, f_true)
        fixed = {int(i): f_true[i] for i in rng.choice(k, int(rng.integers(0, 3)), False)}
        shares = ()
        if rng.random() < 0.4:
            members = tuple(range(4))  # the first body's normal load, as f_true has it
            if not set(members) & set(fixed):
                share = float(np.sum(pyr.n_W[:4] * f_true[:4])) / target[2]
                shares = (LoadShare(members, share),)
        result = whole_wrench_allocation(p, pyr, p_WC, target[:3], target[3:], w, fixed=fixed,
                                         shares=shares)
        assert result.status is WrenchStatus.EXACT and not result.fault
        scale = np.linalg.norm(target[:3])
        residual = np.abs(wrench(p, p_WC, result.f_S) - target).max() / scale
        assert residual <= 1e-9
        assert inside_margin(result.f_S, pyr) >= -1e-9 * scale
        for i, f in fixed.items():
            assert np.array_equal(result.f_S[i], f)
        for share in shares:
            normal = np.sum(pyr.n_W[list(share.points)] * result.f_S[list(share.points)])
            assert abs(normal - share.share * target[2]) <= 1e-9 * scale
        free = [i for i in range(k) if i not in fixed]
        cost = float(np.sum(w[free] * np.sum(result.f_S[free] ** 2, axis=1)))
        reference = reference_cost(p, pyr, p_WC, target[:3], target[3:], w, fixed, shares)
        assert reference is not None
        gap = abs(cost - reference) / reference
        assert gap <= 1e-6
        worst_residual, worst_gap = max(worst_residual, residual), max(worst_gap, gap)
    print(f"max residual {worst_residual:.1e}, max cost gap {worst_gap:.1e}")


@pytest.mark.parametrize("seed", range(3))
def test_requests_reduce_horizontal_force_as_d9(seed: int) -> None:
    """Standing requests with large horizontal forces and moments: exact where
    Clarabel can produce them; else the horizontal force is cut to Clarabel's
    largest fraction (1e-6) and the rest of the wrench produced exactly."""
    rng = np.random.default_rng(100 + seed)
    statuses = set()
    for _ in range(40):
        p, pyr, p_WC = contact_set(rng)
        f_P = np.array([*rng.uniform(-0.6, 0.6, 2) * WEIGHT, -WEIGHT])
        N_C = rng.uniform(-0.05, 0.05, 3) * WEIGHT
        result = whole_wrench_allocation(p, pyr, p_WC, f_P, N_C)
        statuses.add(result.status)
        s_ref = reference_fraction(p, pyr, p_WC, f_P, N_C)
        produced = wrench(p, p_WC, result.f_S)
        assert inside_margin(result.f_S, pyr) >= -1e-9 * WEIGHT
        if result.status is WrenchStatus.NEAREST_WRENCH:
            assert result.fault and s_ref is None
            continue
        assert not result.fault and s_ref is not None
        assert abs(result.s - s_ref) <= 1e-6
        goal = np.concatenate([[result.s * f_P[0], result.s * f_P[1], f_P[2]], N_C])
        assert np.abs(produced - goal).max() <= 1e-9 * np.linalg.norm(f_P)
        if result.status is WrenchStatus.EXACT:
            assert result.s == 1.0
    assert WrenchStatus.REDUCED_HORIZONTAL in statuses and WrenchStatus.EXACT in statuses


@pytest.mark.parametrize("seed", range(3))
def test_too_large_share_gives_nearest_wrench_with_fault(seed: int) -> None:
    """Faces within 20 deg of level, mu 0.3, so every push has a downward
    GAF of at least 0.84 of its normal load; a body asked to carry 1.5 times
    the weight along its normal then needs the others to pull. The forces
    produce the wrench nearest the zero-horizontal request, at Clarabel's
    distance, the share held."""
    rng = np.random.default_rng(200 + seed)
    for _ in range(10):
        p, pyr, p_WC = contact_set(rng, max_tilt=20.0, max_mu=0.3)
        f_P = np.array([*rng.uniform(-0.2, 0.2, 2) * WEIGHT, -WEIGHT])
        N_C = rng.uniform(-0.02, 0.02, 3) * WEIGHT
        shares = (LoadShare((0, 1, 2, 3), 1.5),)
        result = whole_wrench_allocation(p, pyr, p_WC, f_P, N_C, shares=shares)
        assert result.status is WrenchStatus.NEAREST_WRENCH and result.fault and result.s == 0.0
        assert inside_margin(result.f_S, pyr) >= -1e-9 * WEIGHT
        normal = np.sum(pyr.n_W[:4] * result.f_S[:4])
        assert abs(normal - 1.5 * f_P[2]) <= 1e-9 * WEIGHT
        length = rms_length(p, p_WC)
        b0 = np.concatenate([[0.0, 0.0, f_P[2]], N_C])
        delta = wrench(p, p_WC, result.f_S) - b0
        distance = float(delta[:3] @ delta[:3] + delta[3:] @ delta[3:] / length**2)
        reference = reference_distance(p, pyr, p_WC, b0, length, shares)
        assert abs(distance - reference) <= 1e-6 * reference + 1e-12 * WEIGHT**2


@pytest.mark.parametrize("seed", range(4))
def test_ground_feet_take_todays_path_bit_for_bit(seed: int) -> None:
    """Normals +z, pyramid axes x and y, one mu, points at any heights: the
    forces of today's allocator law (``allocate``, method feasible) exactly."""
    rng = np.random.default_rng(300 + seed)
    for _ in range(50):
        k = int(rng.integers(2, 5)) * 4
        p = np.column_stack([rng.uniform(-0.3, 0.3, (k, 2)), rng.uniform(0.0, 0.04, k)])
        mu = float(rng.uniform(0.3, 1.0))
        pyr = pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (k, 1)), mu)
        p_WC = np.array([0.0, 0.0, 0.9])
        f_P = np.array([*rng.uniform(-0.2, 0.2, 2) * WEIGHT, -WEIGHT])
        r_P = np.array([*rng.uniform(-0.3, 0.3, 2), float(p[:, 2].mean())])
        moment = rng.uniform(-20.0, 20.0, 3) if rng.random() < 0.5 else None
        weights = rng.uniform(0.5, 2.0, k) if rng.random() < 0.5 else None
        fixed = {0: np.array([1.0, -2.0, -30.0])} if rng.random() < 0.3 else None
        result = allocate_whole_wrench(p, pyr, p_WC, f_P, r_P, moment, weights, fixed=fixed)
        today, kind, _ = allocate("feasible", p, f_P, r_P, mu, weights, fixed, moment)
        assert result.status is WrenchStatus.GROUND and result.kind == kind
        assert np.array_equal(result.f_S, today)


def test_non_ground_set_takes_the_whole_wrench() -> None:
    """One tilted normal, a second mu, or a load share leaves today's path;
    the request is f_P at r_P plus the couple: N_C = (r_P - p_C) x f_P + N."""
    k = 8
    p = np.column_stack([np.tile([0.1, -0.1], 4), np.repeat([-0.2, -0.1, 0.1, 0.2], 2),
                         np.zeros(k)])
    p_WC = np.array([0.0, 0.0, 0.9])
    f_P = np.array([10.0, -5.0, -WEIGHT])
    r_P = np.array([0.01, 0.02, 0.0])
    N = np.array([0.0, 0.0, 3.0])
    ground = pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (k, 1)), 0.6)
    assert allocate_whole_wrench(p, ground, p_WC, f_P, r_P, N).status is WrenchStatus.GROUND
    n = np.tile([0.0, 0.0, 1.0], (k, 1))
    n[0] = [0.0, np.sin(0.2), np.cos(0.2)]
    mixed_mu = ground._replace(mu=np.r_[0.5, np.full(k - 1, 0.6)])
    for pyr, shares in ((pyramids_from_normals(n, 0.6), ()), (mixed_mu, ()),
                        (ground, (LoadShare((0, 1), 0.2),))):
        result = allocate_whole_wrench(p, pyr, p_WC, f_P, r_P, N, shares=shares)
        assert result.status is WrenchStatus.EXACT
        N_C = np.cross(r_P - p_WC, f_P) + N
        assert np.abs(wrench(p, p_WC, result.f_S) - np.r_[f_P, N_C]).max() <= 1e-9 * WEIGHT


def test_reduces_to_eq_22_on_ground_points() -> None:
    """Coplanar ground points, the QP path forced, no pyramid active: the
    vertical forces are eq (22)'s for the CoP the moment rows imply."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        k = 8
        p = np.column_stack([rng.uniform(-0.15, 0.15, (k, 2)), np.full(k, 0.02)])
        pyr = pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (k, 1)), 1.0)
        p_WC = np.array([0.0, 0.0, 0.9])
        f_P = np.array([*rng.uniform(-0.02, 0.02, 2) * WEIGHT, -WEIGHT])
        r_P = np.array([*rng.uniform(-0.02, 0.02, 2), 0.02])
        N_C = np.cross(r_P - p_WC, f_P)
        result = whole_wrench_allocation(p, pyr, p_WC, f_P, N_C)
        closed = pseudo_inverse_allocation(p[:, :2], f_P, r_P[:2])
        if closed[:, 2].max() > 0.0 or inside_margin(result.f_S, pyr) <= 1e-6 * WEIGHT:
            continue  # eq (22) pulls somewhere or a pyramid is active
        assert np.abs(result.f_S[:, 2] - closed[:, 2]).max() <= 1e-9 * WEIGHT


def _slow_nnls(E: np.ndarray, e: np.ndarray, stop: float) -> np.ndarray:
    """Lawson and Hanson's NNLS with a fresh ``lstsq`` at every step: the
    law's first form, kept as the reference of its faster solver."""
    m, n = E.shape
    x, passive = np.zeros(n), np.zeros(n, dtype=bool)
    tol = 10.0 * np.finfo(float).eps * max(m, n) * (np.abs(E).sum(axis=0).max() + 1.0)
    w, residual = E.T @ e, np.linalg.norm(e)
    for _ in range(3 * n + 10):
        candidates = np.where(passive, -np.inf, w)
        j = int(np.argmax(candidates))
        if residual <= stop or candidates[j] <= tol:
            break
        passive[j] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(E[:, passive], e, rcond=None)[0]
            if np.all(z[passive] > tol):
                break
            bad = passive & (z <= tol)
            x = x + np.min(x[bad] / (x[bad] - z[bad])) * (z - x)
            passive &= x > tol
            x[~passive] = 0.0
            if not passive.any():
                z = x
                break
        r = e - E @ z
        previous, residual = residual, float(np.linalg.norm(r))
        if residual >= previous:
            break
        x, w = z, E.T @ r
    return x


def _slow_least_norm(A: np.ndarray, b: np.ndarray, D: np.ndarray, sqrt_v: np.ndarray
                     ) -> np.ndarray:
    """The least-distance problem as the law first solved it: an SVD
    elimination, the dual NNLS, the active faces re-solved by ``lstsq``."""
    Ay, Dy = A * sqrt_v, D * sqrt_v
    U, sigma, Vt = np.linalg.svd(Ay)
    rank = int(np.sum(sigma > 1e-12 * sigma[0]))
    y0 = Vt[:rank].T @ ((U[:, :rank].T @ b) / sigma[:rank])
    g = Dy @ y0
    if g.min() >= -1e-11:
        return sqrt_v * y0
    E = np.vstack([(Dy @ Vt[rank:].T).T, -g])
    e = np.zeros(len(E))
    e[-1] = 1.0
    active = _slow_nnls(E, e, 1e-8) > 0.0
    rows = np.vstack([Ay, Dy[active]])
    rhs = np.concatenate([b, np.zeros(int(active.sum()))])
    return sqrt_v * np.linalg.lstsq(rows, rhs, rcond=None)[0]


@pytest.mark.parametrize("seed", range(3))
def test_fast_solver_gives_the_slow_forces(seed: int) -> None:
    """The random exact sets (weights, load shares): the forces of the slow
    reference (fresh ``lstsq`` per NNLS step) to 1e-9 |f_P|, and the same
    again when started from the previous result's active faces."""
    rng = np.random.default_rng(400 + seed)
    previous = None
    for _ in range(40):
        p, pyr, p_WC = contact_set(rng, int(rng.integers(2, 4)))
        k = len(p)
        w = rng.uniform(0.5, 2.0, k) if rng.random() < 0.5 else np.ones(k)
        f_true = random_feasible_forces(rng, pyr)
        target = wrench(p, p_WC, f_true)
        shares = ()
        if rng.random() < 0.4:
            shares = (LoadShare((0, 1, 2, 3),
                                float(np.sum(pyr.n_W[:4] * f_true[:4])) / target[2]),)
        result = whole_wrench_allocation(p, pyr, p_WC, target[:3], target[3:], w, shares=shares)
        length = rms_length(p, p_WC)
        scale = max(np.linalg.norm(target[:3]), np.linalg.norm(target[3:]) / length)
        A = wrench_rows(p, p_WC, length)
        B = np.zeros((len(shares), 3 * k))
        B[:, :12] = np.concatenate(pyr.n_W[:4])
        b = np.concatenate([target[:3], target[3:] / length, [s.share * target[2] for s in shares]])
        slow = scale * _slow_least_norm(np.vstack([A, B]), b / scale, face_rows(pyr),
                                        np.repeat(1.0 / np.sqrt(w), 3))
        assert np.abs(result.f_S - slow.reshape(k, 3)).max() <= 1e-9 * np.linalg.norm(target[:3])
        warm = whole_wrench_allocation(p, pyr, p_WC, target[:3], target[3:], w, shares=shares,
                                       active_faces=result.active_faces)
        assert np.abs(warm.f_S - result.f_S).max() <= 1e-9 * np.linalg.norm(target[:3])
        if previous is not None and previous.shape == result.active_faces.shape:
            # A stale start (another set's faces) is ignored or corrected.
            other = whole_wrench_allocation(p, pyr, p_WC, target[:3], target[3:], w,
                                            shares=shares, active_faces=previous)
            assert np.abs(other.f_S - result.f_S).max() <= 1e-9 * np.linalg.norm(target[:3])
        previous = result.active_faces
