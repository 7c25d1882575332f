"""How much of a run's horizontal ground impulse the CoP alone does not give.

    python scripts/angular_impulse.py RUN.npz x|y [FROM_S] [TIMES_S ...]

From a run's ``--log`` (.npz): the horizontal ground reaction on the robot is
m a_C - F_push (the CoM's acceleration by finite differences, the logged
pushes subtracted). Were the ground reaction to pass through the CoM (no
rate of change of angular momentum about it), the measured CoP would give
m g (x_C - x_CoP) / h (D.6 read the other way; h the CoM's height over the
mean contact point height, g = 9.81 m/s^2). The difference, integrated
from FROM_S (default 0.5 s), is the impulse paid by turning the robot's
angular momentum about its CoM: the centroidal moment pivot off the CoP.
Prints, at each of TIMES_S (default 0.6 0.7 0.8 0.9 1.0 1.2 1.5), that
excess and the whole ground impulse, both in N s.
"""

from __future__ import annotations

import json
import sys

import numpy as np

GRAVITY = 9.81


def ground_impulses(log, axis: str, start: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, excess, total): the cumulative impulses [N s] from ``start`` on."""
    t = np.asarray(log["t"], dtype=float)
    mass = json.loads(str(log["meta"]))["mass_kg"]
    x = np.asarray(log[f"com_{axis}"], dtype=float)
    ground = np.mean([log[k] for k in log.keys() if k.startswith("point_z.")], axis=0)
    h = np.asarray(log["com_z"], dtype=float) - ground
    push = sum((np.asarray(log[k], dtype=float) for k in log.keys()
                if k.startswith("push") and k.endswith(f".force_{axis}")), np.zeros_like(t))
    a = np.gradient(np.gradient(x, t), t)
    f_ground = mass * a - push
    cop = np.asarray(log[f"cop_{axis}"], dtype=float)
    f_cop = np.nan_to_num(mass * GRAVITY * (x - cop) / h)
    dt = np.gradient(t)
    after = t >= start
    excess = np.cumsum(np.where(after, (f_ground - f_cop) * dt, 0.0))
    total = np.cumsum(np.where(after, f_ground * dt, 0.0))
    return t, excess, total


def main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[1] not in ("x", "y"):
        print(__doc__.strip().splitlines()[2].strip())
        return 2
    start = float(argv[2]) if len(argv) > 2 else 0.5
    times = [float(a) for a in argv[3:]] or [0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5]
    with np.load(argv[0]) as log:
        t, excess, total = ground_impulses(log, argv[1], start)
    for when in times:
        i = min(int(np.searchsorted(t, when)), t.size - 1)
        print(f"{t[i]:6.3f} s  excess {excess[i]:+7.1f} N s  ground {total[i]:+7.1f} N s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
