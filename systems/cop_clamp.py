"""Appendix D (D.6, D.9) with P3: desired GAF and desired CoP.

P3 gravity compensation: f_P = f_u + M g (force on the ground, z up, so
standing still f_P = [0, 0, -m g]).

D.6, the simplified ZMP (rate of change of angular momentum ignored): the
ground reaction -f_P must point from the CoP to the CoM, so relative to the
CoM's ground projection the desired ZMP sits at

    Delta_xy = -h f_Pxy / f_Pz,         h = z_C - z_ground

which is the paper's x'_P = z_P f_ux / (m g + f_uz), z_P = -z_C, in this sign
convention. Without this shift the horizontal balancing force leaves a moment
about the CoM and the robot topples.

D.9: if that ZMP leaves the support polygon (shrunk by a margin), the
horizontal GAF is scaled down until the ZMP lies on the boundary; that point
is the desired CoP r_P. If the CoM's projection itself is outside, r_P is the
polygon's nearest point and the horizontal GAF is zero.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import InputPort, LeafSystem, OutputPort

from systems import support_polygon as sp
from systems.leaf_utils import (
    ActiveSet,
    Digest,
    SplitStage,
    all_finite,
    declare_signals_output,
)


def desired_gaf_and_cop(
    f_u: np.ndarray,
    p_WCm: np.ndarray,
    p_WS: np.ndarray,
    mass: float,
    gravity: np.ndarray,
    margin: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Returns (f_P, r_P, s): desired GAF, desired CoP [x, y, z_ground] and the
    fraction s in [0, 1] of the horizontal GAF kept by the clamp. ``p_WS``
    holds the active contact points only."""
    points = p_WS.tolist()
    z_ground = sum(p[2] for p in points) / len(points)
    return gaf_and_cop_in_polygon(f_u, p_WCm, sp.convex_hull(points), z_ground, mass,
                                  gravity, margin)


def gaf_and_cop_in_polygon(
    f_u: np.ndarray,
    p_WCm: np.ndarray,
    hull: list[sp.Point],
    z_ground: float,
    mass: float,
    gravity: np.ndarray,
    margin: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """``desired_gaf_and_cop`` with the support polygon given: ``hull``, its
    counter-clockwise vertices (x, y), and the ground height ``z_ground`` of
    D.6. The polygon may be any convex region the CoP is to stay in (the
    static support region of feet and a hand, systems.contacts.region_clamp)."""
    return gaf_and_cop_in_planes(f_u, p_WCm, hull, inward_planes(hull, margin), z_ground, mass,
                                 gravity, margin)


def inward_planes(hull: list[sp.Point], margin: float) -> list:
    """The hull's edges moved inward by the margin (none for fewer than three
    vertices)."""
    return sp.inward_half_planes(hull, margin) if len(hull) >= 3 else []


def gaf_and_cop_in_planes(
    f_u: np.ndarray,
    p_WCm: np.ndarray,
    hull: list[sp.Point],
    planes: list[tuple[float, float, float]],
    z_ground: float,
    mass: float,
    gravity: np.ndarray,
    margin: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """``gaf_and_cop_in_polygon`` with the polygon's half-planes moved inward
    by the margin given too (``sp.inward_half_planes(hull, margin)``; empty
    for fewer than 3 vertices), for a polygon that outlasts the tick."""
    # Plain floats: a handful of scalars, where numpy's per-call cost dominates.
    fx, fy, fz = (float(f_u[i] + mass * gravity[i]) for i in range(3))  # P3
    h = float(p_WCm[2]) - z_ground
    cx, cy = float(p_WCm[0]), float(p_WCm[1])
    if fz >= 0.0 or not planes or any(ax * cx + ay * cy > b for ax, ay, b in planes):
        x, y = sp.nearest_point(sp.shrink(hull, margin), (cx, cy))
        return np.array([0.0, 0.0, min(fz, 0.0)]), np.array([x, y, z_ground]), 0.0
    dx, dy = -h * fx / fz, -h * fy / fz  # D.6
    s = sp.ray_exit_fraction_planes(planes, (cx, cy), (dx, dy))  # D.9
    return (np.array([s * fx, s * fy, fz]), np.array([cx + s * dx, cy + s * dy, z_ground]),
            s)


def moment_fraction(f_P: np.ndarray, r_P: np.ndarray, N: np.ndarray,
                    support: np.ndarray, margin: float) -> float:
    """How much (t in [0, 1]) of the ground-applied moment N's roll and pitch
    about the CoM the CoP of f_P can give: N moves the CoP from r_P by
    (-N_y, N_x) / f_Pz (GAF sign: (r - r_P) x f_P = N in its x and y rows),
    and the CoP stays in the polygon of the ``support`` points (x, y first)
    shrunk by ``margin``. 0 when f_P has no vertical push or the support no
    area."""
    hull = sp.convex_hull(support.tolist())
    return moment_fraction_in_planes(f_P, r_P, N, inward_planes(hull, margin))


def moment_fraction_in_planes(f_P: np.ndarray, r_P: np.ndarray, N: np.ndarray,
                              planes: list) -> float:
    """``moment_fraction`` with the support polygon given by its half-planes
    moved inward (``inward_planes``: none for a support with no area)."""
    fz = float(f_P[2])
    if fz >= 0.0 or not planes:
        return 0.0
    return sp.ray_exit_fraction_planes(planes, (float(r_P[0]), float(r_P[1])),
                                       (-float(N[1]) / fz, float(N[0]) / fz))


def cop_for_moment(f_P: np.ndarray, r_P: np.ndarray, N: np.ndarray, p_WS: np.ndarray,
                   margin: float) -> np.ndarray:
    """The desired CoP moved so that f_P there also gives the ground-applied
    moment N's roll and pitch about the CoM. Force first: the shift is cut
    where it would leave the support polygon (shrunk by the margin), and
    dropped when f_P has no vertical push (``moment_fraction``)."""
    hull = sp.convex_hull(p_WS.tolist())
    return cop_for_moment_in_planes(f_P, r_P, N, inward_planes(hull, margin))


def cop_for_moment_in_planes(f_P: np.ndarray, r_P: np.ndarray, N: np.ndarray,
                             planes: list) -> np.ndarray:
    """``cop_for_moment`` with the support polygon given by its half-planes
    moved inward (``inward_planes``)."""
    t = moment_fraction_in_planes(f_P, r_P, N, planes)
    if t == 0.0:
        return r_P
    fz = float(f_P[2])
    return np.array([r_P[0] - t * float(N[1]) / fz, r_P[1] + t * float(N[0]) / fz, r_P[2]])


def centroidal_moment_pivot(f_P: np.ndarray, p_WCm: np.ndarray, z_ground: float) -> np.ndarray:
    """The CMP [x, y, z_ground]: where the line through the CoM along the
    ground reaction -f_P meets the ground. On it p_WCm + t f_P with
    z = z_ground, so t = -h / f_Pz (h = z_C - z_ground) and CMP_xy =
    p_WCm,xy - h f_Pxy / f_Pz, D.6's ZMP: without a moment the CMP is the
    desired CoP; a moment N about the CoM moves the CoP away from it. NaN
    when f_P has no vertical push (no such point on the ground). Elementwise:
    columns of (3, N) arrays give the (3, N) CMPs of N samples."""
    fz = np.asarray(f_P[2], dtype=float)
    t = np.divide(-(np.asarray(p_WCm[2], dtype=float) - z_ground), fz,
                  out=np.full(fz.shape, np.nan), where=fz < 0.0)
    return np.array([p_WCm[0] + t * f_P[0], p_WCm[1] + t * f_P[1], z_ground + 0.0 * t])


def fault_signals(points: np.ndarray, mass: float, gravity: np.ndarray) -> np.ndarray:
    """A clamp's safe output, its fault raised: gravity compensation with the
    CoP at the centre of the finite ``points`` (rows; the origin with none)."""
    finite = points[np.isfinite(points).all(axis=1)]
    r_P = finite.mean(axis=0) if len(finite) else np.zeros(3)
    return np.concatenate([mass * gravity, r_P, [1.0]])


def clamp_signals(f_u: np.ndarray, p_WCm: np.ndarray, hull: list[sp.Point], planes: list,
                  z_ground: float, mass: float, gravity: np.ndarray, margin: float,
                  N: np.ndarray | None) -> np.ndarray:
    """A clamp's output [f_P; r_P; fault]: D.6 and D.9 in the polygon ``hull``
    (its ``planes``, ``inward_planes``), the CoP then moved for the moment N's
    roll and pitch (N None: no moment input); a moment that is not finite is
    dropped and raises the fault."""
    f_P, r_P, _ = gaf_and_cop_in_planes(f_u, p_WCm, hull, planes, z_ground, mass, gravity,
                                        margin)
    if N is None:
        return np.concatenate([f_P, r_P, [0.0]])
    if not all_finite(N):
        return np.concatenate([f_P, r_P, [1.0]])  # the moment dropped; fault
    return np.concatenate([f_P, cop_for_moment_in_planes(f_P, r_P, N, planes), [0.0]])


def ground_points(active: np.ndarray, ground: np.ndarray | None) -> np.ndarray:
    """The points the support polygon is taken over: the active ground feet's
    (``ground``: a foot on the ground, per point), or every active point
    while no ground foot is active or ``ground`` is None. A contact on a scene
    face then changes neither the polygon nor the ground height of D.6: the
    CoP is the feet's, and the whole-wrench allocation shares it out."""
    if ground is None or not all_finite(active):  # a non-finite input stays one
        return active
    feet = np.where(ground, active, 0.0)
    return feet if (feet > 0.5).any() else active


class CopClampLaw(LeafSystem):
    """The clamp's law: inputs as ``CopClamp``'s; output ``signals`` =
    [f_P (3); r_P (3); fault (1)]. ``with_moment`` adds the input
    ``desired_moment`` N (see ``cop_for_moment``); ``ground`` (a foot on
    the ground, per point) limits the polygon to the feet (``ground_points``)."""

    def __init__(self, mass: float, gravity: np.ndarray, num_contacts: int,
                 margin: float, with_moment: bool = False, ground: np.ndarray | None = None):
        super().__init__()
        ground = None if ground is None or np.all(ground) else np.asarray(ground, dtype=bool)
        self._mass = float(mass)
        self._gravity = np.asarray(gravity, dtype=float).copy()
        self._margin = float(margin)
        self._user_force = self.DeclareVectorInputPort("user_force", 3)
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._contact_positions = self.DeclareVectorInputPort(
            "contact_positions", 3 * num_contacts)
        self._active = self.DeclareVectorInputPort("active_contacts", num_contacts)
        self._moment = self.DeclareVectorInputPort("desired_moment", 3) if with_moment \
            else None
        # The active set changes with the support phase only, not every tick.
        self._active_set = Digest(
            self, "active_set", ActiveSet.of(np.ones(num_contacts)), [self._active],
            lambda active: ActiveSet.of(ground_points(active, ground)))
        declare_signals_output(self, 7, self._calc)

    def _calc(self, context) -> np.ndarray:
        f_u = self._user_force.Eval(context)
        p_WCm = self._com_position.Eval(context)
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        active = self._active_set.Eval(context)
        if active.index is not None:
            p_WS = p_WS[active.index]
        if not (active.finite and all_finite(f_u, p_WCm, p_WS)):
            return fault_signals(p_WS, self._mass, self._gravity)
        points = p_WS.tolist()
        z_ground = sum(p[2] for p in points) / len(points)  # D.6
        hull = sp.convex_hull(points)  # once a tick, for the clamp and the moment
        N = None if self._moment is None else self._moment.Eval(context)
        return clamp_signals(f_u, p_WCm, hull, inward_planes(hull, self._margin), z_ground,
                             self._mass, self._gravity, self._margin, N)


class CopClamp(SplitStage):
    """Inputs ``user_force``, ``com_position``, ``contact_positions``,
    ``active_contacts`` (P4: the support polygon is that of the active points);
    outputs ``desired_gaf`` f_P (3), ``desired_cop`` r_P (3, on the mean
    contact height) and ``fault``; ``with_moment``: also the input
    ``desired_moment`` N, carried by moving the CoP; ``ground``: the points
    that are feet on the ground, the only ones the polygon is taken over
    while one is active (``ground_points``). The upper-body strategy, past
    D.9's cut, is the next stage (systems.upper_body.UpperBodyStrategy)."""

    def __init__(self, mass: float, gravity: np.ndarray, num_contacts: int,
                 margin: float, with_moment: bool = False, ground: np.ndarray | None = None):
        super().__init__("cop_clamp_law",
                         CopClampLaw(mass, gravity, num_contacts, margin, with_moment, ground),
                         {"desired_gaf": 3, "desired_cop": 3, "fault": 1})

    def get_user_force_input_port(self) -> InputPort:
        return self.GetInputPort("user_force")

    def get_com_position_input_port(self) -> InputPort:
        return self.GetInputPort("com_position")

    def get_contact_positions_input_port(self) -> InputPort:
        return self.GetInputPort("contact_positions")

    def get_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("active_contacts")

    def get_desired_gaf_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_gaf")

    def get_desired_cop_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_cop")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
