"""The robot model: the one loader, packages and ``dist://``, parsing and
corrections, effort limits, feet, standing checks, the survey and the starter."""
