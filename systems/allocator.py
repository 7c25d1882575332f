"""P5 (eqs 22-24): distribute the desired GAF f_P over the contact points.

``pseudo_inverse`` is the paper's norm-minimal closed form; ``feasible`` is
the same objective constrained to push-only forces inside a friction pyramid
(see ``systems.allocation`` and docs/allocation.md).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from systems.allocation import (
    AllocationKind,
    feasible_allocation,
    pseudo_inverse_allocation,
)
from systems.leaf_utils import all_finite, declare_cached

ALLOCATION_METHODS = ("pseudo_inverse", "feasible")


def allocate(
    method: str,
    p_WS: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    mu: float,
    weights: np.ndarray | None = None,
) -> tuple[np.ndarray, int, float]:
    """Returns (f_S (alpha x 3), AllocationKind, the closed form's largest
    vertical GAF, positive meaning a point would have to pull)."""
    p_xy = p_WS[:, :2]
    if method == "pseudo_inverse":
        f_S = pseudo_inverse_allocation(p_xy, f_P, r_P[:2], weights)
        return f_S, int(AllocationKind.CLOSED_FORM), float(f_S[:, 2].max())
    result = feasible_allocation(p_xy, f_P, r_P[:2], mu, weights)
    return result.f_S, int(result.kind), float(result.min_closed_form_fz)


class Allocator(LeafSystem):
    """Inputs ``desired_gaf``, ``desired_cop``, ``contact_positions``; outputs
    ``contact_forces`` f_S (3 alpha, point-major) and ``allocation_status``
    [kind, closed-form max f_z]."""

    def __init__(self, num_contacts: int, method: str, friction_coefficient: float,
                 weights: np.ndarray | None = None):
        super().__init__()
        if method not in ALLOCATION_METHODS:
            raise ValueError(f"allocation method {method!r}; valid: {ALLOCATION_METHODS}")
        self._method = method
        self._mu = float(friction_coefficient)
        self._weights = None if weights is None else np.asarray(weights, dtype=float)
        alpha = num_contacts
        self._desired_gaf = self.DeclareVectorInputPort("desired_gaf", 3)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
        self._contact_positions = self.DeclareVectorInputPort("contact_positions", 3 * alpha)
        cache = declare_cached(self, "allocation", (np.zeros((alpha, 3)), 0, 0.0, False),
                               self._calc, {self.all_input_ports_ticket()})
        deps = {cache.ticket()}
        self._contact_forces = self.DeclareVectorOutputPort(
            "contact_forces", 3 * alpha,
            lambda c, o: o.SetFromVector(cache.Eval(c)[0].reshape(-1)),
            prerequisites_of_calc=deps)
        self._status = self.DeclareVectorOutputPort(
            "allocation_status", 2,
            lambda c, o: o.SetFromVector(np.array(cache.Eval(c)[1:3], dtype=float)),
            prerequisites_of_calc=deps)
        self._fault = self.DeclareVectorOutputPort(
            "fault", 1, lambda c, o: o.SetFromVector([float(cache.Eval(c)[3])]),
            prerequisites_of_calc=deps)
        self._alpha = alpha

    def _calc(self, context):
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        f_P = self._desired_gaf.Eval(context)
        r_P = self._desired_cop.Eval(context)
        if not all_finite(p_WS, f_P, r_P):
            return np.zeros((self._alpha, 3)), 0, 0.0, True  # safe: no contact force
        f_S, kind, worst = allocate(self._method, p_WS, f_P, r_P, self._mu, self._weights)
        if not all_finite(f_S):
            return np.zeros((self._alpha, 3)), kind, worst, True
        return f_S, kind, worst, False

    def get_desired_gaf_input_port(self):
        return self._desired_gaf

    def get_desired_cop_input_port(self):
        return self._desired_cop

    def get_contact_positions_input_port(self):
        return self._contact_positions

    def get_contact_forces_output_port(self):
        return self._contact_forces

    def get_allocation_status_output_port(self):
        return self._status

    def get_fault_output_port(self):
        return self._fault
