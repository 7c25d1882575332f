"""The CoP clamp (D.6, D.9) over the static support region of the active
contacts, for a diagram with contacts on scene faces (a hand on a table, a
wall or a rail).

While a face contact is active and carries load (its load share is free, or
positive), the polygon the desired CoP r_P is held in is the active
contacts' static support region (Bretl and Lall,
systems.contacts.support_region): the CoM ground positions at which forces
in the contacts' friction pyramids, the shares held, balance the weight.
Otherwise it is the active ground feet's polygon, exactly as
systems.cop_clamp (``ground_points``). The ground height of D.6 is the
active feet's mean height either way.

    Delta_xy = -h f_Pxy / f_Pz                        D.6
    r_P = p_WCm,xy + s Delta_xy,  s in [0, 1] largest with r_P in R (shrunk)   D.9

R costs milliseconds (a few dozen LPs), so it is computed once per change of
its key: the active points and the shares, each rounded to ``share_step``
(a reach ramping its hand's share in changes the region 1 / share_step times,
not every tick). The region and its key are abstract state of the Context,
stored at initialization and, where the contacts can change during the run,
by a per-tick update; a tick whose key differs from the stored one computes
the region afresh (one cache entry, read by the output and by the update
alike, depending on the active contacts, the shares' input and the stored
region only), so the region always belongs to the tick's contacts. It is
taken at the contact positions of the tick it is computed on: contacts in
stance do not move.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem

from systems import support_polygon as sp
from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
from systems.contacts.support_region import static_support_region
from systems.cop_clamp import CopClamp, clamp_signals, fault_signals, inward_planes
from systems.leaf_utils import SplitStage, all_finite, declare_cached, declare_signals_output

# The shares' rounding in the region's key, a fraction of the weight.
SHARE_STEP = 0.01


@dataclass(frozen=True)
class RegionMemo:
    """A support polygon and the key it was computed for (None: never)."""

    key: tuple | None
    polygon: tuple[sp.Point, ...]
    # Whether it is the static support region (a face contact carrying load),
    # rather than the active feet's polygon.
    from_region: bool
    # The points D.6's ground height is taken over (the active feet's, or
    # every active point while no foot is), and the feet's polygon.
    points: np.ndarray = dc_field(default_factory=lambda: np.zeros(0, dtype=int))
    # The region's edges moved inward by the clamp's margin (empty: not the region).
    planes: tuple[tuple[float, float, float], ...] = ()

    def __deepcopy__(self, memo: dict) -> RegionMemo:
        # Immutable: the Context's copies of its state (every tick, for the
        # update event) share it rather than copy its vertices.
        return self


# No region: before the first tick, or an input not finite.
NO_REGION = RegionMemo(None, (), False)


def region_key(active: np.ndarray, share_values: Sequence[float | None],
               step: float) -> tuple:
    """What the region depends on besides the (stationary) contact positions:
    the active points (``active``'s bytes: compared every tick, so cheap) and
    each share in units of ``step`` (-1: free)."""
    return ((active > 0.5).tobytes(),
            tuple(-1 if v is None else int(round(v / step)) for v in share_values))


def support_polygon_of(
    p_WS: np.ndarray,
    active: np.ndarray,
    ground: np.ndarray,
    pyramids: Pyramids,
    shares: Sequence[LoadShare],
    share_values: Sequence[float | None],
    step: float,
    margin: float = 0.0,
) -> RegionMemo:
    """The polygon the CoP is held in for the contacts ``active`` (per point)
    at ``p_WS`` (alpha x 3): the static support region of the active points
    (their ``pyramids``, the ``shares`` over global point indices with the
    values ``share_values``, None: free, each rounded to ``step``) while an
    active point that is not ``ground`` belongs to a contact that carries
    load; otherwise the convex hull of the active ground feet's points (of
    every active point while none is a foot), as systems.cop_clamp. An empty
    region (no CoM position balances) gives the feet's polygon too. ``margin``:
    the clamp's, for the region's inward half-planes."""
    key = region_key(active, share_values, step)
    on = active > 0.5
    feet = on & ground
    points = np.flatnonzero(feet if feet.any() else on)
    feet_polygon = RegionMemo(key, tuple(sp.convex_hull(p_WS[points].tolist())), False, points)
    faces = on & ~ground
    if not faces.any():
        return feet_polygon
    index = np.flatnonzero(on)
    position = {int(j): i for i, j in enumerate(index)}
    exact, unloaded = [], np.zeros(len(on), dtype=bool)
    for share, value, units in zip(shares, share_values, key[1], strict=True):
        held = tuple(position[j] for j in share.points if j in position)
        if value is None or not held:
            continue
        if units <= 0:
            unloaded[list(share.points)] = True
        exact.append(LoadShare(held, max(units, 0) * step))
    if not (faces & ~unloaded).any():  # every active face contact carries nothing
        return feet_polygon
    n, t1, t2, mu = (a[index] for a in pyramids)
    vertices, _ = static_support_region(p_WS[index], n, t1, t2, mu, 1.0, shares=exact)
    if len(vertices) < 3:
        return feet_polygon
    polygon = [(float(x), float(y)) for x, y in vertices]
    return RegionMemo(key, tuple(polygon), True, points,
                      tuple(sp.inward_half_planes(polygon, margin)))


class RegionCopClampLaw(LeafSystem):
    """The clamp's law over the support region: inputs and output as
    systems.cop_clamp.CopClampLaw's ([f_P (3); r_P (3); fault (1)]), plus
    ``face_shares`` (one value per share, the allocator's) with
    ``dynamic_shares``. ``ground`` (per point, a foot on the ground),
    ``pyramids`` (per point) and ``shares`` (global point indices; their
    ``share`` None for a free contact) describe the contacts; ``period`` is
    the control tick at which the stored region is brought up to date, None
    where the active contacts and the shares are the same at every tick: the
    region is then stored at initialization only (a per-tick update writes
    the state, and so recomputes the cache entry, every tick)."""

    def __init__(self, mass: float, gravity: np.ndarray, num_contacts: int, margin: float,
                 ground: np.ndarray, pyramids: Pyramids, shares: Sequence[LoadShare],
                 period: float | None, with_moment: bool = False,
                 dynamic_shares: bool = False, share_step: float = SHARE_STEP):
        super().__init__()
        self._mass = float(mass)
        self._gravity = np.asarray(gravity, dtype=float).copy()
        self._margin = float(margin)
        self._ground = np.asarray(ground, dtype=bool).copy()
        self._pyramids = Pyramids(*(np.asarray(a, dtype=float).copy() for a in pyramids))
        self._shares = tuple(shares)
        self._step = float(share_step)
        self._fixed_values = [None if s.share is None else float(s.share) for s in self._shares]
        self._user_force = self.DeclareVectorInputPort("user_force", 3)
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._contact_positions = self.DeclareVectorInputPort(
            "contact_positions", 3 * num_contacts)
        self._active = self.DeclareVectorInputPort("active_contacts", num_contacts)
        self._moment = self.DeclareVectorInputPort("desired_moment", 3) if with_moment \
            else None
        self._face_shares = self.DeclareVectorInputPort("face_shares", len(self._shares)) \
            if dynamic_shares and self._shares else None
        self.memo_index = self.DeclareAbstractState(AbstractValue.Make(NO_REGION))
        # Recomputed when the active set or the shares' input changes (the
        # positions are read then, not followed: contacts in stance stay put).
        prerequisites = {self._active.ticket(), self.abstract_state_ticket(self.memo_index)}
        if self._face_shares is not None:
            prerequisites.add(self._face_shares.ticket())
        self._region = declare_cached(self, "support_region", NO_REGION, self._calc_region,
                                      prerequisites)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._store_region)
        if period is not None:
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._store_region)
        declare_signals_output(self, 7, self._calc)

    def region(self, context) -> RegionMemo:
        """The region of ``context``'s contacts and shares (the cache entry)."""
        return self._region.Eval(context)

    def _share_values(self, context) -> list[float | None]:
        if self._face_shares is not None:
            return [float(v) for v in self._face_shares.Eval(context)]
        return self._fixed_values

    def _calc_region(self, context) -> RegionMemo:
        """The stored region while its key holds, else the region afresh."""
        memo = context.get_abstract_state(self.memo_index).get_value()
        active = self._active.Eval(context)
        values = self._share_values(context)
        if not (all_finite(active) and all(v is None or math.isfinite(v) for v in values)):
            return NO_REGION  # the output's fault
        if memo.key == region_key(active, values, self._step):
            return memo
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        if not all_finite(p_WS):
            return NO_REGION
        return support_polygon_of(p_WS, active, self._ground, self._pyramids, self._shares,
                                  values, self._step, self._margin)

    def _store_region(self, context, state) -> EventStatus:
        memo = self._region.Eval(context)
        if memo.key is None:  # an input was not finite when the contacts changed: retry
            memo = self._calc_region(context)
        if memo is context.get_abstract_state(self.memo_index).get_value():
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self.memo_index).set_value(memo)
        return EventStatus.Succeeded()

    def _calc(self, context) -> np.ndarray:
        f_u = self._user_force.Eval(context)
        p_WCm = self._com_position.Eval(context)
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        memo = self._region.Eval(context)
        points = p_WS[memo.points] if len(memo.points) else p_WS
        if not (memo.key is not None and memo.polygon and len(memo.points)
                and all_finite(f_u, p_WCm, points)):
            return fault_signals(points, self._mass, self._gravity)
        rows = points.tolist()
        z_ground = sum(p[2] for p in rows) / len(rows)  # D.6: the feet's ground
        if memo.from_region:
            hull, planes = list(memo.polygon), list(memo.planes)
        else:  # the feet's polygon as systems.cop_clamp takes it, at this tick's positions
            hull = sp.convex_hull(rows)
            planes = inward_planes(hull, self._margin)
        N = None if self._moment is None else self._moment.Eval(context)
        return clamp_signals(f_u, p_WCm, hull, planes, z_ground, self._mass, self._gravity,
                             self._margin, N)


class RegionCopClamp(CopClamp):
    """The CoP clamp stage over the support region (``RegionCopClampLaw``):
    the ports (and their getters) of systems.cop_clamp.CopClamp, plus
    ``face_shares`` with ``dynamic_shares``."""

    def __init__(self, mass: float, gravity: np.ndarray, num_contacts: int, margin: float,
                 ground: np.ndarray, pyramids: Pyramids, shares: Sequence[LoadShare],
                 period: float | None, with_moment: bool = False,
                 dynamic_shares: bool = False):
        SplitStage.__init__(self, "cop_clamp_law",
                         RegionCopClampLaw(mass, gravity, num_contacts, margin, ground,
                                           pyramids, shares, period, with_moment,
                                           dynamic_shares),
                         {"desired_gaf": 3, "desired_cop": 3, "fault": 1})

    def support_polygon(self, context) -> tuple[sp.Point, ...]:
        """The polygon the law's Context holds (stored at the last tick)."""
        law = self.GetSubsystemContext(self.law, context)
        return law.get_abstract_state(self.law.memo_index).get_value().polygon

    def current_polygon(self, context) -> tuple[sp.Point, ...]:
        """The polygon of the contacts and shares ``context``'s inputs give
        now (the stored one while its key holds, else computed afresh)."""
        law = self.GetSubsystemContext(self.law, context)
        return self.law.region(law).polygon
