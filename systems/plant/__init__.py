"""The station's own systems: the hydraulic torque servo, the pushes and the
IMU's attitude."""
