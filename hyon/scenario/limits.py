"""Bounds shared by the scenario's dataclasses (``hyon.scenario.schema``,
``hyon.scenario.controller_config``) and the sweep spec: the longest
simulated time a key may give, one day, and the largest angle, one turn. A
module of their own so that the dataclass modules read the same numbers
without importing one another.
"""

import math

MAX_DURATION_S = 86_400.0  # one day
MAX_ANGLE = 2.0 * math.pi  # [rad]
