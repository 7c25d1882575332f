"""P5 (eqs 22-24): distribute the desired GAF f_P over the contact points.

``pseudo_inverse`` is the paper's norm-minimal closed form; ``feasible`` is
the same objective constrained to push-only forces inside a friction pyramid
(see ``systems.allocation.feasible`` and docs/allocation.md). Points that are
not ground feet (a hand on a face, with its own normal and pyramid) take the
whole wrench (``systems.allocation.wrench.whole_wrench``) whenever one of them is
active; while only ground feet are active, the law above runs unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import InputPort, LeafSystem, OutputPort

from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, feasible_allocation
from systems.allocation.wrench.request import allocate_any_normals
from systems.allocation.wrench.warm_start import WarmWrench
from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
from systems.leaf_utils import (
    ActiveSet,
    Digest,
    SplitStage,
    all_finite,
    declare_signals_output,
)

ALLOCATION_METHODS = ("pseudo_inverse", "feasible")


def allocate(
    method: str,
    p_WS: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    mu: float,
    weights: np.ndarray | None = None,
    fixed: dict[int, np.ndarray] | None = None,
    moment: np.ndarray | None = None,
) -> tuple[np.ndarray, int, float]:
    """Returns (f_S (alpha x 3), AllocationKind, the closed form's largest
    vertical GAF, positive meaning a point would have to pull). ``fixed``
    points get the given forces; the rest share what remains. ``moment``: the
    desired ground-applied moment, whose yaw ``feasible`` carries (its roll
    and pitch are in r_P); ``pseudo_inverse`` keeps the paper's rule."""
    p_xy = p_WS[:, :2]
    if method == "pseudo_inverse":
        f_S = pseudo_inverse_allocation(p_xy, f_P, r_P[:2], weights, fixed=fixed)
        return f_S, int(AllocationKind.CLOSED_FORM), float(f_S[:, 2].max())
    result = feasible_allocation(p_xy, f_P, r_P[:2], mu, weights, fixed=fixed, moment=moment)
    return result.f_S, int(result.kind), float(result.min_closed_form_fz)


class ActiveSettings(NamedTuple):
    """The active set and its share of the per-point settings (re-indexed to
    the active points), digested once per change of ``active_contacts``;
    ``pyramids`` of the active points when one of them is not a ground foot
    (None: every active point is, today's law)."""

    active: ActiveSet
    weights: np.ndarray | None
    fixed: dict[int, np.ndarray] | None
    pyramids: Pyramids | None = None
    shares: tuple[LoadShare, ...] = ()  # of the active points, re-indexed
    tangential_weights: np.ndarray | None = None
    share_index: tuple[int, ...] = ()  # each share's in the stage's list
    warm: WarmWrench | None = None  # with a period: the last tick's faces tried first


# Pyramid faces per point in ``active_faces``: four, and a push row where
# mu = 0 (whole_wrench.face_rows).
_FACES = 5


class AllocatorLaw(LeafSystem):
    """The allocator's law: inputs as ``Allocator``'s; output ``signals`` =
    [f_S (3 alpha); allocation_status (3); fault (1)]. ``with_moment`` adds
    the input ``desired_moment``; ``pyramids`` with a point that is not
    ``ground`` the input ``com_position``, and with a ``period`` (and no
    ``fixed`` forces) the input ``last_active_faces`` (alpha x 5, 0/1): the
    whole wrench's active pyramid faces at the last tick, tried first at this
    one (warm_start.py); ``signals`` then ends with this tick's, which the
    ``Allocator`` stage holds for the next (``SplitStage``'s ``held``)."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None,
                 fixed: dict[int, np.ndarray] | None = None, with_moment: bool = False,
                 pyramids: Pyramids | None = None, ground: np.ndarray | None = None,
                 shares: Sequence[LoadShare] = (),
                 tangential_weights: np.ndarray | None = None, dynamic_shares: bool = False,
                 period: float | None = None):
        super().__init__()
        if method not in ALLOCATION_METHODS:
            raise ValueError(f"allocation method {method!r}; valid: {ALLOCATION_METHODS}")
        self._ground = None if ground is None or np.all(ground) else \
            np.asarray(ground, dtype=bool)
        if self._ground is not None and (pyramids is None or method != "feasible"):
            raise ValueError("points that are not ground feet need their pyramids and the "
                             "feasible allocation")
        self._pyramids = pyramids
        # For the whole wrench only: the feet's own law has no shares.
        self._shares = tuple(shares)
        self._tangential = None if tangential_weights is None else \
            np.asarray(tangential_weights, dtype=float)
        self._method = method
        self._mu = float(friction_coefficient)
        self._weights = None if weights is None else np.asarray(weights, dtype=float)
        self._fixed = dict(fixed or {})
        alpha = num_contacts
        self._alpha = alpha
        self._desired_gaf = self.DeclareVectorInputPort("desired_gaf", 3)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
        self._contact_positions = self.DeclareVectorInputPort("contact_positions", 3 * alpha)
        self._active = self.DeclareVectorInputPort("active_contacts", alpha)
        self._moment = self.DeclareVectorInputPort("desired_moment", 3) if with_moment \
            else None
        # The whole wrench's moments are about the CoM: only a diagram with
        # contacts besides the feet reads it.
        self._com_position = None if self._ground is None else \
            self.DeclareVectorInputPort("com_position", 3)
        # Each share's value per tick (a reach ramping its hand's in).
        self._face_shares = self.DeclareVectorInputPort("face_shares", len(self._shares)) \
            if dynamic_shares and self._shares else None
        # The last tick's active faces start the next tick's whole wrench: an
        # input the stage feeds from this law's own output through a C++ hold.
        self._faces = None
        if self._ground is not None and period is not None and not self._fixed:
            if not period > 0.0:
                raise ValueError("the allocator's period must be positive")
            self._faces = self.DeclareVectorInputPort("last_active_faces", alpha * _FACES)
        # The active set and its share of the settings change with the support
        # phase only, not every tick.
        self._settings = Digest(self, "active_settings", self.active_settings(np.ones(alpha)),
                                [self._active], self.active_settings)
        if self._faces is None:
            declare_signals_output(self, 3 * alpha + 4, lambda c: self._calc(c)[0])
        else:  # the active faces after this tick, last
            declare_signals_output(self, 3 * alpha + 4 + alpha * _FACES,
                                   lambda c: np.concatenate(self._calc(c)))

    def active_settings(self, active_in: np.ndarray) -> ActiveSettings:
        active = ActiveSet.of(active_in)
        weights, fixed = self._weights, self._fixed
        if active.index is not None:
            position = {int(j): i for i, j in enumerate(active.index)}
            weights = None if weights is None else weights[active.index]
            fixed = {position[j]: f for j, f in fixed.items() if j in position}
        if self._ground is None or not active.any_active:
            return ActiveSettings(active, weights, fixed or None)
        index = slice(None) if active.index is None else active.index
        if self._ground[index].all():
            return ActiveSettings(active, weights, fixed or None)
        pyramids = Pyramids(*(np.ascontiguousarray(a[index]) for a in self._pyramids))
        shares, kept = self._shares, tuple(range(len(self._shares)))
        if active.index is not None:  # a share's active points; none active: no share
            mapped = [(r, tuple(position[j] for j in s.points if j in position))
                      for r, s in enumerate(shares)]
            kept = tuple(r for r, points in mapped if points)
            shares = tuple(LoadShare(points, shares[r].share) for r, points in mapped if points)
        tangential = None if self._tangential is None else self._tangential[index]
        warm = None if self._faces is None else WarmWrench(pyramids, weights, tangential, shares)
        return ActiveSettings(active, weights, fixed or None, pyramids, shares, tangential,
                              kept, warm)

    def _signals(self, f_S: np.ndarray, kind: int, worst: float, fault: bool,
                 commanded: float | None = None) -> np.ndarray:
        """[f_S; kind, the closed form's max f_z, the commanded max f_z; fault]
        (``commanded``: the largest normal GAF, where not every point is a foot)."""
        commanded = f_S[:, 2].max() if commanded is None else commanded
        return np.concatenate([f_S.reshape(-1), [kind, worst, commanded, float(fault)]])

    def _calc(self, context) -> tuple[np.ndarray, np.ndarray | None]:
        """(signals, the active faces after this tick: the last tick's where
        the whole wrench did not run; None without them)."""
        faces = None if self._faces is None else self._faces.Eval(context)
        signals, active_faces, index = self._signals_of(context, faces)
        if active_faces is None:
            return signals, faces
        table = np.zeros((self._alpha, _FACES))
        if index is None:
            table[:, :active_faces.shape[1]] = active_faces
        else:  # the inactive points' rows as they were
            table[:] = faces.reshape(self._alpha, _FACES)
            table[index] = 0.0
            table[index, :active_faces.shape[1]] = active_faces
        return signals, table.reshape(-1)

    def _signals_of(self, context, faces: np.ndarray | None
                    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(signals, the whole wrench's active faces (None: it did not run),
        the active points' indices (None: every point))."""
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        f_P = self._desired_gaf.Eval(context)
        r_P = self._desired_cop.Eval(context)
        settings = self._settings.Eval(context)
        active = settings.active
        none = np.zeros((self._alpha, 3))
        finite = active.finite and all_finite(p_WS, f_P, r_P)
        if not finite or not active.any_active:
            return self._signals(none, 0, 0.0, not finite), None, None  # safe: no force
        if active.index is not None:  # distribute over the active points only
            p_WS = p_WS[active.index]
        moment = None if self._moment is None else self._moment.Eval(context)
        if moment is not None and not all_finite(moment):
            return self._signals(none, 0, 0.0, True), None, None
        commanded, active_faces = None, None
        if settings.pyramids is None:
            f_S, kind, worst = allocate(self._method, p_WS, f_P, r_P, self._mu,
                                        settings.weights, settings.fixed, moment)
        else:
            p_WC = self._com_position.Eval(context)
            if not all_finite(p_WC):
                return self._signals(none, 0, 0.0, True), None, None
            shares = settings.shares
            if self._face_shares is not None and shares:
                values = self._face_shares.Eval(context)
                shares = tuple(LoadShare(s.points, float(values[r]))
                               for s, r in zip(shares, settings.share_index, strict=True))
            warm, last = settings.warm, None
            if warm is not None:
                index = slice(None) if active.index is None else active.index
                last = faces.reshape(self._alpha, _FACES)[index, :warm.faces] > 0.5
            f_S, kind, worst, commanded, active_faces = allocate_any_normals(
                p_WS, settings.pyramids, p_WC, f_P, r_P, settings.weights, settings.fixed,
                moment, shares, settings.tangential_weights, warm, last)
            if warm is None:
                active_faces = None
            commanded = max(commanded, 0.0) if active.index is not None else commanded
        if not all_finite(f_S):
            return self._signals(none, kind, worst, True), None, None
        if active.index is not None:
            none[active.index] = f_S
            f_S = none
        return self._signals(f_S, kind, worst, False, commanded), active_faces, \
            active.index


class Allocator(SplitStage):
    """Inputs ``desired_gaf``, ``desired_cop``, ``contact_positions`` and
    ``active_contacts`` (P4: inactive points carry no force); outputs
    ``contact_forces`` f_S (3 alpha, point-major), ``allocation_status``
    [kind, the closed form's max f_z, the commanded max f_z] (positive: a point
    pulls) and ``fault``.

    ``weights`` (alpha) give the weighted pseudo-inverse W; ``fixed`` maps
    point indices to explicitly given forces; ``with_moment`` adds the input
    ``desired_moment``. ``pyramids`` (alpha: normal, axes, mu) and ``ground``
    (alpha, bool: a foot on the ground) for contacts besides the feet: with a
    point that is not ``ground`` the input ``com_position`` is added, and
    while such a point is active the whole wrench over the active points
    gives the forces (``allocate_any_normals``); the status then holds
    ``wrench_kind``, the largest normal GAF of the least-norm forces and of
    the commanded ones. ``shares`` (point indices) and ``tangential_weights``
    (alpha) go to the whole wrench (``whole_wrench_allocation``), over the
    active points; ``dynamic_shares`` adds the input ``face_shares`` (one
    value per share, read every tick in place of the shares' own). ``period``
    (the control period), with such points and no ``fixed``, keeps the whole
    wrench's active faces in the Context from tick to tick (a ZeroOrderHold
    of the law's ``active_faces``, ``AllocatorLaw``): the same forces, to
    rounding, at a fraction of the cost."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None,
                 fixed: dict[int, np.ndarray] | None = None, with_moment: bool = False,
                 pyramids: Pyramids | None = None, ground: np.ndarray | None = None,
                 shares: Sequence[LoadShare] = (),
                 tangential_weights: np.ndarray | None = None, dynamic_shares: bool = False,
                 period: float | None = None):
        law = AllocatorLaw(num_contacts, method, friction_coefficient, weights, fixed,
                           with_moment, pyramids, ground, shares, tangential_weights,
                           dynamic_shares, period)
        outputs = {"contact_forces": 3 * num_contacts, "allocation_status": 3, "fault": 1}
        held = {}
        if law.HasInputPort("last_active_faces"):  # each tick's faces held for the next
            outputs["active_faces"] = num_contacts * _FACES
            held["last_active_faces"] = ("active_faces", period)
        super().__init__("allocator_law", law, outputs, held)

    def get_desired_gaf_input_port(self) -> InputPort:
        return self.GetInputPort("desired_gaf")

    def get_desired_cop_input_port(self) -> InputPort:
        return self.GetInputPort("desired_cop")

    def get_contact_positions_input_port(self) -> InputPort:
        return self.GetInputPort("contact_positions")

    def get_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("active_contacts")

    def get_com_position_input_port(self) -> InputPort:
        """Only where some point is not a ground foot."""
        return self.GetInputPort("com_position")

    def get_contact_forces_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_forces")

    def get_allocation_status_output_port(self) -> OutputPort:
        return self.GetOutputPort("allocation_status")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
