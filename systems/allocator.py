"""P5 (eqs 22-24): distribute the desired GAF f_P over the contact points.

``pseudo_inverse`` is the paper's norm-minimal closed form; ``feasible`` is
the same objective constrained to push-only forces inside a friction pyramid
(see ``systems.allocation`` and docs/allocation.md).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from systems.allocation_closed_form import pseudo_inverse_allocation
from systems.allocation_feasible import AllocationKind, feasible_allocation
from systems.leaf_utils import ActiveSet, all_finite, declare_cached, declare_cached_output

ALLOCATION_METHODS = ("pseudo_inverse", "feasible")


def allocate(
    method: str,
    p_WS: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    mu: float,
    weights: np.ndarray | None = None,
    fixed: dict[int, np.ndarray] | None = None,
) -> tuple[np.ndarray, int, float]:
    """Returns (f_S (alpha x 3), AllocationKind, the closed form's largest
    vertical GAF, positive meaning a point would have to pull). ``fixed``
    points get the given forces; the rest share what remains."""
    p_xy = p_WS[:, :2]
    if method == "pseudo_inverse":
        f_S = pseudo_inverse_allocation(p_xy, f_P, r_P[:2], weights, fixed=fixed)
        return f_S, int(AllocationKind.CLOSED_FORM), float(f_S[:, 2].max())
    result = feasible_allocation(p_xy, f_P, r_P[:2], mu, weights, fixed=fixed)
    return result.f_S, int(result.kind), float(result.min_closed_form_fz)


def _status(value: tuple[np.ndarray, int, float, bool]) -> list[float]:
    """[kind, the closed form's max f_z, the commanded max f_z] of a result."""
    f_S, kind, worst, _ = value
    return [kind, worst, f_S[:, 2].max()]


class Allocator(LeafSystem):
    """Inputs ``desired_gaf``, ``desired_cop``, ``contact_positions`` and
    ``active_contacts`` (P4: inactive points carry no force); outputs
    ``contact_forces`` f_S (3 alpha, point-major), ``allocation_status``
    [kind, the closed form's max f_z, the commanded max f_z] (positive: a point
    pulls) and ``fault``.

    ``weights`` (alpha) give the weighted pseudo-inverse W; ``fixed`` maps
    point indices to explicitly given forces."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None,
                 fixed: dict[int, np.ndarray] | None = None):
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
        # The active set and its share of the settings change with the support
        # phase only, not every tick.
        self._settings = declare_cached(
            self, "active_settings", self._active_settings(np.ones(alpha)),
            lambda c: self._active_settings(self._active.Eval(c)), {self._active.ticket()})
        cache = declare_cached(self, "allocation", (np.zeros((alpha, 3)), 0, 0.0, False),
                               self._calc, {self.all_input_ports_ticket()})
        self._contact_forces = declare_cached_output(self, "contact_forces", 3 * alpha, cache,
                                                     lambda v: v[0].reshape(-1))
        self._status = declare_cached_output(self, "allocation_status", 3, cache, _status)
        self._fault = declare_cached_output(self, "fault", 1, cache, lambda v: [float(v[3])])

    def _active_settings(self, active_in: np.ndarray
                         ) -> tuple[ActiveSet, np.ndarray | None, dict | None]:
        """The active set, and the weights and fixed forces of its points
        (re-indexed to the active points)."""
        active = ActiveSet.of(active_in)
        weights, fixed = self._weights, self._fixed
        if active.index is not None:
            position = {int(j): i for i, j in enumerate(active.index)}
            weights = None if weights is None else weights[active.index]
            fixed = {position[j]: f for j, f in fixed.items() if j in position}
        return active, weights, fixed or None

    def _calc(self, context):
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        f_P = self._desired_gaf.Eval(context)
        r_P = self._desired_cop.Eval(context)
        active, weights, fixed = self._settings.Eval(context)
        none = np.zeros((self._alpha, 3))
        finite = active.finite and all_finite(p_WS, f_P, r_P)
        if not finite or not active.any_active:
            return none, 0, 0.0, not finite  # safe: no contact force
        if active.index is not None:  # distribute over the active points only
            p_WS = p_WS[active.index]
        f_S, kind, worst = allocate(self._method, p_WS, f_P, r_P, self._mu, weights, fixed)
        if not all_finite(f_S):
            return none, kind, worst, True
        if active.index is not None:
            none[active.index] = f_S
            f_S = none
        return f_S, kind, worst, False

    def get_desired_gaf_input_port(self):
        return self._desired_gaf

    def get_desired_cop_input_port(self):
        return self._desired_cop

    def get_contact_positions_input_port(self):
        return self._contact_positions

    def get_active_contacts_input_port(self):
        return self._active

    def get_contact_forces_output_port(self):
        return self._contact_forces

    def get_allocation_status_output_port(self):
        return self._status

    def get_fault_output_port(self):
        return self._fault
