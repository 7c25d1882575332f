"""State estimation: the robot's state [q; v], floating base included, from an
IMU and the joint encoders, with the feet in stance as the position reference."""
