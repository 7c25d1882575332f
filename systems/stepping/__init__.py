"""The capture-point step stage: its planner and its torque laws."""
