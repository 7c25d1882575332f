"""hyon: passivity-based optimal contact force control of a simulated humanoid."""

__version__ = "0.1.0"
