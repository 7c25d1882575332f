"""P5 (eqs 22-24): distribute the desired GAF f_P over the contact points.

``pseudo_inverse`` is the paper's norm-minimal closed form; ``feasible`` is
the same objective constrained to push-only forces inside a friction pyramid
(see ``systems.allocation.feasible`` and docs/allocation.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import InputPort, LeafSystem, OutputPort

from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, feasible_allocation
from systems.leaf_utils import (
    ActiveSet,
    SplitStage,
    all_finite,
    declare_cached,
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
    the active points), digested once per change of ``active_contacts``."""

    active: ActiveSet
    weights: np.ndarray | None
    fixed: dict[int, np.ndarray] | None


class AllocatorLaw(LeafSystem):
    """The allocator's law: inputs as ``Allocator``'s; output ``signals`` =
    [f_S (3 alpha); allocation_status (3); fault (1)]. ``with_moment`` adds
    the input ``desired_moment``."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None,
                 fixed: dict[int, np.ndarray] | None = None, with_moment: bool = False):
        super().__init__()
        if method not in ALLOCATION_METHODS:
            raise ValueError(f"allocation method {method!r}; valid: {ALLOCATION_METHODS}")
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
        # The active set and its share of the settings change with the support
        # phase only, not every tick.
        self._settings = declare_cached(
            self, "active_settings", self._active_settings(np.ones(alpha)),
            lambda c: self._active_settings(self._active.Eval(c)), {self._active.ticket()})
        declare_signals_output(self, 3 * alpha + 4, self._calc)

    def _active_settings(self, active_in: np.ndarray) -> ActiveSettings:
        active = ActiveSet.of(active_in)
        weights, fixed = self._weights, self._fixed
        if active.index is not None:
            position = {int(j): i for i, j in enumerate(active.index)}
            weights = None if weights is None else weights[active.index]
            fixed = {position[j]: f for j, f in fixed.items() if j in position}
        return ActiveSettings(active, weights, fixed or None)

    def _signals(self, f_S: np.ndarray, kind: int, worst: float, fault: bool) -> np.ndarray:
        """[f_S; kind, the closed form's max f_z, the commanded max f_z; fault]."""
        return np.concatenate([f_S.reshape(-1), [kind, worst, f_S[:, 2].max(), float(fault)]])

    def _calc(self, context) -> np.ndarray:
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        f_P = self._desired_gaf.Eval(context)
        r_P = self._desired_cop.Eval(context)
        settings = self._settings.Eval(context)
        active = settings.active
        none = np.zeros((self._alpha, 3))
        finite = active.finite and all_finite(p_WS, f_P, r_P)
        if not finite or not active.any_active:
            return self._signals(none, 0, 0.0, not finite)  # safe: no contact force
        if active.index is not None:  # distribute over the active points only
            p_WS = p_WS[active.index]
        moment = None if self._moment is None else self._moment.Eval(context)
        if moment is not None and not all_finite(moment):
            return self._signals(none, 0, 0.0, True)
        f_S, kind, worst = allocate(self._method, p_WS, f_P, r_P, self._mu, settings.weights,
                                    settings.fixed, moment)
        if not all_finite(f_S):
            return self._signals(none, kind, worst, True)
        if active.index is not None:
            none[active.index] = f_S
            f_S = none
        return self._signals(f_S, kind, worst, False)


class Allocator(SplitStage):
    """Inputs ``desired_gaf``, ``desired_cop``, ``contact_positions`` and
    ``active_contacts`` (P4: inactive points carry no force); outputs
    ``contact_forces`` f_S (3 alpha, point-major), ``allocation_status``
    [kind, the closed form's max f_z, the commanded max f_z] (positive: a point
    pulls) and ``fault``.

    ``weights`` (alpha) give the weighted pseudo-inverse W; ``fixed`` maps
    point indices to explicitly given forces; ``with_moment`` adds the input
    ``desired_moment``."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None,
                 fixed: dict[int, np.ndarray] | None = None, with_moment: bool = False):
        super().__init__("allocator_law", AllocatorLaw(
            num_contacts, method, friction_coefficient, weights, fixed, with_moment),
            {"contact_forces": 3 * num_contacts, "allocation_status": 3, "fault": 1})

    def get_desired_gaf_input_port(self) -> InputPort:
        return self.GetInputPort("desired_gaf")

    def get_desired_cop_input_port(self) -> InputPort:
        return self.GetInputPort("desired_cop")

    def get_contact_positions_input_port(self) -> InputPort:
        return self.GetInputPort("contact_positions")

    def get_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("active_contacts")

    def get_contact_forces_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_forces")

    def get_allocation_status_output_port(self) -> OutputPort:
        return self.GetOutputPort("allocation_status")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
