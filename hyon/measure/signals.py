"""Robot signals beside the monitor's: joints, torques, pushed points, soles.

Like the monitor's, they come from the simulated plant (its logged state,
replayed by ``hyon.measure.monitor.Measurements``) and the torque actually delivered to
it by the torque servo; the only controller number among them is the desired
per-point force f_S, for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SignalLayout:
    """Rows of the signals' array (``hyon.measure.monitor.Measurements.signals``)."""

    num_joints: int
    num_pushes: int
    num_points: int  # alpha
    num_feet: int

    def _after(self, previous: slice, size: int) -> slice:
        return slice(previous.stop, previous.stop + size)

    @property
    def q(self) -> slice:  # joint angles, actuator order [rad]
        return slice(0, self.num_joints)

    @property
    def tau(self) -> slice:  # delivered joint torques [N m]
        return self._after(self.q, self.num_joints)

    @property
    def push_points(self) -> slice:  # each push's point of application, world [m]
        return self._after(self.tau, 3 * self.num_pushes)

    @property
    def contact_points(self) -> slice:  # preset contact points, world, point-major [m]
        return self._after(self.push_points, 3 * self.num_points)

    @property
    def desired_point_fz(self) -> slice:  # -f_Sz per point (reaction, up) [N]
        return self._after(self.contact_points, self.num_points)

    @property
    def foot_tilt(self) -> slice:  # angle of each contact body's z axis from vertical
        return self._after(self.desired_point_fz, self.num_feet)

    @property
    def desired_moment(self) -> slice:  # the controller's N, ground-applied [N m]
        return self._after(self.foot_tilt, 3)

    @property
    def cmp(self) -> slice:  # CMP (x, y) of the desired forces f_S and the CoM [m]
        return self._after(self.desired_moment, 2)

    @property
    def size(self) -> int:
        return self.cmp.stop
