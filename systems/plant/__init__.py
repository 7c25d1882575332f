"""The station's own systems: the hydraulic torque servo and the pushes."""
